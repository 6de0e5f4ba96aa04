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
//! For 3x3, adj(N) / d is not divided out (that would take polynomial division), so the
//! inverse is right but seldom cheaper than solving (`tests/models/three_inputs.lie`);
//! `ir` emits whichever costs less per step.

use crate::sym::{ExprId, Exprs, Node, SymbolId};
use std::collections::HashMap;

/// A^-1, row by row (`inverse[j][i]` = d u_j / d v_i), when it simplifies as the module
/// says; `fixed` are the symbols that do not change between steps (the parameters).
pub fn closed_form(exprs: &mut Exprs, a: &[Vec<ExprId>], fixed: &[SymbolId]) -> Option<Vec<Vec<ExprId>>> {
    let m = a.len();
    if !(2..=3).contains(&m) || a.iter().any(|row| row.len() != m) {
        return None;
    }
    let one = exprs.one();
    let mut candidates = common_denominators(exprs, a, fixed);
    candidates.push(one);
    candidates.into_iter().find_map(|d| over(exprs, a, d, fixed))
}

/// A^-1 = adj(N) / (c d^(m-2)) with N = d A, if det N = c d^(m-1) for a fixed c.
fn over(exprs: &mut Exprs, a: &[Vec<ExprId>], d: ExprId, fixed: &[SymbolId]) -> Option<Vec<Vec<ExprId>>> {
    let m = a.len();
    let n: Vec<Vec<ExprId>> = a.iter().map(|row| row.iter().map(|&e| exprs.mul2(e, d)).collect()).collect();
    let cofactors: Vec<Vec<ExprId>> = (0..m).map(|i| (0..m).map(|j| cofactor(exprs, &n, i, j)).collect()).collect();
    let terms: Vec<ExprId> = (0..m).map(|j| exprs.mul2(n[0][j], cofactors[0][j])).collect();
    let det = exprs.add(&terms);
    let power = exprs.int(m as i64 - 1);
    let d_power = exprs.pow(d, power);
    if exprs.tree_size(det).max(exprs.tree_size(d_power)) > crate::lie::EXPAND_LIMIT {
        return None;
    }
    let c = fixed_ratio(exprs, det, d_power, fixed)?;
    // 1 / (c d^(m-2)).
    let scale = {
        let power = exprs.int(m as i64 - 2);
        let d_rest = exprs.pow(d, power);
        let denominator = exprs.mul2(c, d_rest);
        let one = exprs.one();
        exprs.div(one, denominator)
    };
    Some((0..m).map(|j| (0..m).map(|i| exprs.mul2(cofactors[i][j], scale)).collect()).collect())
}

/// The signed cofactor C_ij of the 2x2 or 3x3 matrix `n`.
fn cofactor(exprs: &mut Exprs, n: &[Vec<ExprId>], i: usize, j: usize) -> ExprId {
    let m = n.len();
    if m == 2 {
        let minor = n[1 - i][1 - j];
        return if (i + j) % 2 == 0 { minor } else { exprs.neg(minor) };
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
    let num = groups(exprs, num, fixed);
    let den = groups(exprs, den, fixed);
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
        let difference = exprs.expand(difference);
        if !exprs.is_zero(difference) {
            return None;
        }
    }
    // Factored, a common sum of the two cancels (k1 k2 S / (J1 J2) over S).
    let (num0, den0) = (exprs.factor(num0), exprs.factor(den0));
    Some(exprs.div(num0, den0))
}

/// `e` expanded, as (varying part, sum of the fixed parts of its terms), in the order
/// the varying parts first appear.
fn groups(exprs: &mut Exprs, e: ExprId, fixed: &[SymbolId]) -> Vec<(ExprId, ExprId)> {
    let expanded = exprs.expand(e);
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
    order.into_iter().map(|v| (v, exprs.add(&parts[&v]))).collect()
}
