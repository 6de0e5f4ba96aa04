//! The decoupling matrix's inverse in closed form, when it simplifies.
//!
//! For a mechanism driven through springs the decoupling matrix is the inverse of the
//! link inertia matrix times constants: A(x) = D(q)^-1 K J^-1, and A^-1 = J K^-1 D(q) is a
//! handful of products of entries the step computes anyway, where solving with A's values
//! costs a determinant, a division and the adjugate at every step. Here A is written as
//! N / d, N its entries times one common varying denominator d, and
//! A^-1 = d adj(N) / det N; when det N = c d^(m-1) with c of the parameters alone (an
//! exact identity of expanded polynomials, checked here), A^-1 = adj(N) / (c d^(m-2)),
//! and the step computes it instead of A (`ir`, `Finish`). For the two-link arm the
//! identity is det(adj D) = det D: A^-1 = diag(J1/k1, J2/k2) D(q2).
//!
//! Only 2x2 and 3x3 (the closed forms the runtime has too); a failed identity is `None`,
//! never a wrong inverse: expanded polynomials that cancel to zero are equal, and what
//! does not cancel (an identity only a trigonometric rule would show) is left numerical.
//! For 3x3, each entry of adj(N) is divided by d as a polynomial in the varying atoms
//! (pseudo-division, exact or not at all): for links driven through springs adj(N) =
//! det(D) adj(K') D, so A^-1 is again a few products of D's entries
//! (`tests/models/three_inputs.lie`); an entry d does not divide stays over d, and `ir`
//! emits whichever of A and A^-1 costs less per step.

use crate::sym::cost::EXPAND_BUDGET;
use crate::sym::{ExprId, Exprs, Node, SymbolId};
use std::collections::HashMap;

/// A^-1, row by row (`inverse[j][i]` = d u_j / d v_i), when it simplifies as the module
/// says; `fixed` are the symbols that do not change between steps (the parameters).
pub fn closed_form(exprs: &mut Exprs, a: &[Vec<ExprId>], fixed: &[SymbolId]) -> Result<Vec<Vec<ExprId>>, NoClosedForm> {
    let m = a.len();
    if !(2..=3).contains(&m) || a.iter().any(|row| row.len() != m) {
        return Err(NoClosedForm::Size(m));
    }
    let one = exprs.one();
    let mut candidates = common_denominators(exprs, a, fixed);
    candidates.push(one);
    let mut largest = None;
    for d in candidates {
        match over(exprs, a, d, fixed) {
            Ok(inverse) => return Ok(inverse),
            Err(Some(nodes)) => largest = largest.max(Some(nodes)),
            Err(None) => {}
        }
    }
    Err(largest.map_or(NoClosedForm::NoIdentity, |nodes| NoClosedForm::TooLarge { nodes }))
}

/// Why [`closed_form`] found none.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NoClosedForm {
    /// Closed forms are tried for 2x2 and 3x3 only (the runtime inverts larger ones).
    Size(usize),
    /// The determinant to check is larger (as a tree) than [`EXPAND_LIMIT`](crate::sym::cost::EXPAND_LIMIT).
    TooLarge {
        /// The determinant's size as a tree, in nodes.
        nodes: u64,
    },
    /// No identity det N = c d^(m-1) holds (or none shows with sin^2 + cos^2 = 1, the one
    /// trigonometric rule used).
    NoIdentity,
}

impl std::fmt::Display for NoClosedForm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let limit = crate::sym::cost::EXPAND_LIMIT;
        match self {
            NoClosedForm::Size(m) => write!(
                f,
                "not tried: the decoupling matrix is {m}x{m}, closed forms are tried up to 3x3; the runtime inverts it (LU)"
            ),
            NoClosedForm::TooLarge { nodes } => {
                write!(f, "not tried: its determinant has {nodes} nodes as a tree, over the budget of {limit}")
            }
            NoClosedForm::NoIdentity => write!(f, "none found: A^-1 does not simplify"),
        }
    }
}

/// A^-1 = adj(N) / (c d^(m-2)) with N = d A, if det N = c d^(m-1) for a fixed c; else
/// the determinant's size as a tree if that is what stopped the check.
fn over(exprs: &mut Exprs, a: &[Vec<ExprId>], d: ExprId, fixed: &[SymbolId]) -> Result<Vec<Vec<ExprId>>, Option<u64>> {
    let m = a.len();
    let n: Vec<Vec<ExprId>> = a.iter().map(|row| row.iter().map(|&e| exprs.mul2(e, d)).collect()).collect();
    let cofactors: Vec<Vec<ExprId>> = (0..m).map(|i| (0..m).map(|j| cofactor(exprs, &n, i, j)).collect()).collect();
    let terms: Vec<ExprId> = (0..m).map(|j| exprs.mul2(n[0][j], cofactors[0][j])).collect();
    let det = exprs.add(&terms);
    let power = exprs.int(m as i64 - 1);
    let d_power = exprs.pow(d, power);
    let nodes = exprs.tree_size(det).max(exprs.tree_size(d_power));
    if nodes > crate::sym::cost::EXPAND_LIMIT {
        return Err(Some(nodes));
    }
    let c = fixed_ratio(exprs, det, d_power, fixed).ok_or(None)?;
    let one = exprs.one();
    let inverse_c = exprs.div(one, c);
    // 3x3: each cofactor of N divided by d exactly where it can be (polynomial division;
    // for links driven through springs adj(N) = det(D) adj(K') D), else over d.
    let entry = |exprs: &mut Exprs, cofactor: ExprId| -> ExprId {
        if m == 2 || d == one {
            return exprs.mul2(cofactor, inverse_c);
        }
        match exact_quotient(exprs, cofactor, d, fixed) {
            Some(q) => exprs.mul2(q, inverse_c),
            None => {
                let over_d = exprs.div(cofactor, d);
                exprs.mul2(over_d, inverse_c)
            }
        }
    };
    Ok((0..m).map(|j| (0..m).map(|i| entry(exprs, cofactors[i][j])).collect()).collect())
}

/// A monomial of the varying atoms: (atom, positive exponent), sorted by atom.
type Monomial = Vec<(ExprId, i64)>;

/// `e` expanded as a polynomial in its varying factors (each a positive integer power of
/// an atom), coefficients of the fixed symbols; `None` for a negative or fractional power
/// of a varying factor (not a polynomial).
fn polynomial(exprs: &mut Exprs, e: ExprId, fixed: &[SymbolId]) -> Option<Vec<(Monomial, ExprId)>> {
    let mut out = Vec::new();
    for (v, c) in groups(exprs, e, fixed)? {
        let factors: Vec<ExprId> = match exprs.node(v) {
            Node::Mul(fs) => fs.to_vec(),
            Node::Num(_) => Vec::new(),
            _ => vec![v],
        };
        if exprs.is_zero(c) {
            continue;
        }
        let mut monomial = Vec::new();
        for f in factors {
            let (base, exponent) = exprs.split_power(f);
            let k = exprs.as_number(exponent).and_then(|n| n.as_integer()).filter(|&k| k > 0)?;
            monomial.push((base, i64::try_from(k).ok()?));
        }
        monomial.sort();
        out.push((monomial, c));
    }
    Some(out)
}

/// Graded lexicographic (a monomial order: compatible with products): the total degree
/// first, then the exponents atom by atom, in the atoms' order, a missing atom's being 0.
fn graded(a: &Monomial, b: &Monomial) -> std::cmp::Ordering {
    let degree = |m: &Monomial| m.iter().map(|&(_, k)| k).sum::<i64>();
    degree(a).cmp(&degree(b)).then_with(|| {
        let mut atoms: Vec<ExprId> = a.iter().chain(b).map(|&(x, _)| x).collect();
        atoms.sort();
        atoms.dedup();
        let exponent = |m: &Monomial, x: ExprId| m.iter().find(|&&(y, _)| y == x).map_or(0, |&(_, k)| k);
        atoms
            .iter()
            .map(|&x| exponent(a, x).cmp(&exponent(b, x)))
            .find(|o| o.is_ne())
            .unwrap_or(std::cmp::Ordering::Equal)
    })
}

/// `a / b` for monomials, if `b` divides `a`.
fn monomial_quotient(a: &Monomial, b: &Monomial) -> Option<Monomial> {
    let mut out = a.clone();
    for &(atom, k) in b {
        let entry = out.iter_mut().find(|(x, _)| *x == atom)?;
        if entry.1 < k {
            return None;
        }
        entry.1 -= k;
    }
    out.retain(|&(_, k)| k > 0);
    Some(out)
}

fn monomial_product(a: &Monomial, b: &Monomial) -> Monomial {
    let mut out = a.clone();
    for &(atom, k) in b {
        match out.iter_mut().find(|(x, _)| *x == atom) {
            Some(entry) => entry.1 += k,
            None => out.push((atom, k)),
        }
    }
    out.sort();
    out
}

/// At most this many division steps (each removes a leading term of the remainder).
const MAX_DIVISION_STEPS: usize = 64;

/// p / d when d divides p exactly as polynomials in the varying atoms: pseudo-division,
/// c_d^k p = q d with c_d d's leading coefficient, so that the coefficients stay free of
/// divisions until the end, and the remainder's coefficients tested for zero expanded.
fn exact_quotient(exprs: &mut Exprs, p: ExprId, d: ExprId, fixed: &[SymbolId]) -> Option<ExprId> {
    let divisor = polynomial(exprs, d, fixed)?;
    let (lead, lead_c) = divisor.iter().max_by(|a, b| graded(&a.0, &b.0))?.clone();
    let mut remainder = polynomial(exprs, p, fixed)?;
    let mut quotient: Vec<(Monomial, ExprId)> = Vec::new();
    // After k steps: c_d^k p = quotient d + remainder.
    for k in 0..MAX_DIVISION_STEPS {
        if remainder.is_empty() {
            let one = exprs.one();
            let power = exprs.int(k as i64);
            let lead_power = exprs.pow(lead_c, power);
            let scale = exprs.div(one, lead_power);
            let terms: Vec<ExprId> = quotient
                .iter()
                .map(|(m, c)| {
                    let mut factors = vec![*c, scale];
                    for &(atom, e) in m {
                        let e = exprs.int(e);
                        factors.push(exprs.pow(atom, e));
                    }
                    exprs.mul(&factors)
                })
                .collect();
            let q = exprs.add(&terms);
            return Some(exprs.factor(q));
        }
        let (top, top_c) = remainder.iter().max_by(|a, b| graded(&a.0, &b.0))?.clone();
        let t = monomial_quotient(&top, &lead)?;
        // remainder <- c_d remainder - top_c t d;  quotient <- c_d quotient + top_c t.
        let mut next: Vec<(Monomial, ExprId)> =
            remainder.iter().map(|(m, c)| (m.clone(), exprs.mul2(lead_c, *c))).collect();
        for (m, c) in &divisor {
            let product = monomial_product(&t, m);
            let term = exprs.mul2(top_c, *c);
            let term = exprs.neg(term);
            match next.iter_mut().find(|(x, _)| *x == product) {
                Some(entry) => entry.1 = exprs.add2(entry.1, term),
                None => next.push((product, term)),
            }
        }
        remainder = Vec::with_capacity(next.len());
        for (m, c) in next {
            let c = expanded(exprs, c)?;
            if !exprs.is_zero(c) {
                remainder.push((m, c));
            }
        }
        quotient = quotient.into_iter().map(|(m, c)| (m, exprs.mul2(lead_c, c))).collect();
        match quotient.iter_mut().find(|(x, _)| *x == t) {
            Some(entry) => entry.1 = exprs.add2(entry.1, top_c),
            None => quotient.push((t, top_c)),
        }
    }
    None
}

/// The signed cofactor C_ij of the 2x2 or 3x3 matrix `n`.
fn cofactor(exprs: &mut Exprs, n: &[Vec<ExprId>], i: usize, j: usize) -> ExprId {
    let m = n.len();
    if m == 2 {
        let minor = n[1 - i][1 - j];
        return if (i + j).is_multiple_of(2) { minor } else { exprs.neg(minor) };
    }
    // 3x3: indices mod 3 carry the sign.
    let (i1, i2, j1, j2) = ((i + 1) % 3, (i + 2) % 3, (j + 1) % 3, (j + 2) % 3);
    let p = exprs.mul2(n[i1][j1], n[i2][j2]);
    let q = exprs.mul2(n[i1][j2], n[i2][j1]);
    exprs.sub(p, q)
}

/// The varying bases that every nonzero entry of `a` divides by (a factor `b^-1`).
fn common_denominators(exprs: &Exprs, a: &[Vec<ExprId>], fixed: &[SymbolId]) -> Vec<ExprId> {
    let varying = |e: ExprId| exprs.free_symbols(e).iter().any(|s| !fixed.contains(s));
    let denominators = |e: ExprId| -> Vec<ExprId> {
        let factors: &[ExprId] = match exprs.node(e) {
            Node::Mul(fs) => fs,
            _ => std::slice::from_ref(&e),
        };
        factors
            .iter()
            .filter_map(|&f| match *exprs.node(f) {
                Node::Pow(b, p) if exprs.as_number(p).is_some_and(|p| p == crate::sym::Number::int(-1)) => Some(b),
                _ => None,
            })
            .filter(|&b| varying(b))
            .collect()
    };
    let mut entries = a.iter().flatten().copied().filter(|&e| !exprs.is_zero(e));
    let Some(first) = entries.next() else { return Vec::new() };
    let mut common = denominators(first);
    for e in entries {
        let of_e = denominators(e);
        common.retain(|d| of_e.contains(d));
    }
    common
}

/// c with `num` = c `den` identically and c of the `fixed` symbols alone: both expanded
/// and their terms grouped by their varying part, c is the ratio of one group's fixed
/// parts, and every other group must have the same ratio (checked by expanding the cross
/// products' difference to zero).
fn fixed_ratio(exprs: &mut Exprs, num: ExprId, den: ExprId, fixed: &[SymbolId]) -> Option<ExprId> {
    let num = groups(exprs, num, fixed)?;
    let den = groups(exprs, den, fixed)?;
    if num.len() != den.len() {
        return None;
    }
    let (v0, den0) = *den.first()?;
    let num0 = num.iter().find(|(v, _)| *v == v0)?.1;
    for &(v, den_v) in &den {
        let num_v = num.iter().find(|(w, _)| *w == v)?.1;
        let p = exprs.mul2(num_v, den0);
        let q = exprs.mul2(num0, den_v);
        let difference = exprs.sub(p, q);
        let difference = expanded(exprs, difference)?;
        if !exprs.is_zero(difference) {
            return None;
        }
    }
    // Factored, a common sum of the two cancels (k1 k2 S / (J1 J2) over S).
    let (num0, den0) = (exprs.factor(num0), exprs.factor(den0));
    Some(exprs.div(num0, den0))
}

/// `e` expanded within the budget of [`EXPAND_BUDGET`] new nodes (`None` beyond: no
/// closed form is found through it), with sin^2 + cos^2 = 1.
fn expanded(exprs: &mut Exprs, e: ExprId) -> Option<ExprId> {
    let e = exprs.expand_within(e, EXPAND_BUDGET)?;
    Some(exprs.pythagorean(e))
}

/// `e` expanded, as (varying part, sum of the fixed parts of its terms), in the order
/// the varying parts first appear; `None` if the expansion is over budget.
fn groups(exprs: &mut Exprs, e: ExprId, fixed: &[SymbolId]) -> Option<Vec<(ExprId, ExprId)>> {
    let expanded = expanded(exprs, e)?;
    let terms: Vec<ExprId> = match exprs.node(expanded) {
        Node::Add(ts) => ts.to_vec(),
        _ => vec![expanded],
    };
    let mut order: Vec<ExprId> = Vec::new();
    let mut parts: HashMap<ExprId, Vec<ExprId>> = HashMap::new();
    for t in terms {
        let factors: Vec<ExprId> = match exprs.node(t) {
            Node::Mul(fs) => fs.to_vec(),
            _ => vec![t],
        };
        let (fixed_part, varying_part): (Vec<ExprId>, Vec<ExprId>) =
            factors.into_iter().partition(|&f| exprs.free_symbols(f).iter().all(|s| fixed.contains(s)));
        let v = exprs.mul(&varying_part);
        let c = exprs.mul(&fixed_part);
        if !parts.contains_key(&v) {
            order.push(v);
        }
        parts.entry(v).or_default().push(c);
    }
    Some(order.into_iter().map(|v| (v, exprs.add(&parts[&v]))).collect())
}
