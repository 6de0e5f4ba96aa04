//! Factoring sums: `a*x*sin(q) + b*y*sin(q)` becomes `sin(q)*(a*x + b*y)`, greedily, the
//! factor shared by the most terms first. Expanded Lie derivatives repeat the same
//! factors in many terms; pulling them out is what brings the generated step's operation
//! count below the usual tools'. The result is an ordinary canonical expression (a product
//! may hold a sum), equal to the input for every value of its symbols.
//!
//! Before that, each sum's perfect squares are completed: the terms `c_jk x_j x_k` of a
//! quadratic form of rank one, `c (v . x)^2` with `v_1 = 1`, become that square. The chain
//! rule produces them wherever a velocity is squared (`(omega1 + omega2)^2` expands to three
//! terms, five operations, against two for the square of the sum the first derivative
//! already computed). Only exact coefficients are compared, so a square is never guessed.

use super::expr::{ExprId, Exprs, Node};
use super::number::Number;
use rustc_hash::FxHashMap as HashMap;

/// Sums of at most this many terms try every factor tied for the most terms, and keep the
/// cheapest result; larger ones take the first (the search is exponential in the depth).
const SEARCH_TERMS: usize = 24;
/// How deep in a sum's factoring the search goes.
const SEARCH_DEPTH: usize = 3;
/// How many of the tied factors are tried at each level (so at most 4^3 results).
const SEARCH_WIDTH: usize = 4;

impl Exprs {
    /// `e` with common factors pulled out of every sum in it.
    pub fn factor(&mut self, e: ExprId) -> ExprId {
        let mut memo = HashMap::default();
        self.factor_memo(e, &mut memo, false)
    }

    /// [`factor`](Self::factor), but where several factors are shared by the most terms of
    /// a small sum, each is tried and the result with the fewest operations after CSE
    /// kept (`x*(a + c) + y*(a + b)`-like ties decide whether the other factors still
    /// group). Slower; meant for the few sums of a control law, not for every
    /// derivative.
    pub fn factor_searching(&mut self, e: ExprId) -> ExprId {
        let mut memo = HashMap::default();
        self.factor_memo(e, &mut memo, true)
    }

    /// [`factor`](Self::factor) with the memo kept by the caller, for several expressions
    /// that share nodes.
    pub(crate) fn factor_shared(&mut self, e: ExprId, memo: &mut HashMap<ExprId, ExprId>) -> ExprId {
        self.factor_memo(e, memo, false)
    }

    /// Every node of `e` not in `memo`, children first: its sums factored.
    fn factor_memo(&mut self, e: ExprId, memo: &mut HashMap<ExprId, ExprId>, search: bool) -> ExprId {
        let order = self.postorder(&[e], |id| !memo.contains_key(&id));
        for id in order {
            if memo.contains_key(&id) {
                continue;
            }
            let node = self.node(id).map_children(|c| memo[&c]);
            let result = match node {
                Node::Num(_) | Node::Pi | Node::Sym(_) => id,
                Node::Add(terms) => self.factor_sum(terms.to_vec(), 0, search),
                other => self.make(other),
            };
            memo.insert(id, result);
        }
        memo[&e]
    }

    /// The factors of a term as (base, exponent), numbers left out.
    fn term_factors(&self, t: ExprId) -> Vec<(ExprId, Number)> {
        self.factor_list(t)
            .into_iter()
            .filter(|&f| self.as_number(f).is_none())
            .map(|f| self.base_exponent(f))
            .collect()
    }

    fn factor_list(&self, t: ExprId) -> Vec<ExprId> {
        match self.node(t) {
            Node::Mul(fs) => fs.to_vec(),
            _ => vec![t],
        }
    }

    /// A factor as (base, integer exponent): `x^3` is (x, 3); anything else is itself to
    /// the power 1.
    fn base_exponent(&self, f: ExprId) -> (ExprId, Number) {
        match self.node(f) {
            Node::Pow(b, x) => match self.as_number(*x) {
                Some(n) if n.as_integer().is_some() => (*b, n),
                _ => (f, Number::ONE),
            },
            _ => (f, Number::ONE),
        }
    }

    /// `t` with `base^power` divided out of its factor of that base, exactly: the exponent
    /// lowered, or the factor removed. Multiplying by `base^-power` instead would not cancel
    /// where the inverse is a base of its own (`exp(2)^-1` is `exp(-2)`).
    fn divide_out(&mut self, t: ExprId, base: ExprId, power: Number) -> ExprId {
        let mut factors = self.factor_list(t);
        if let Some(i) = factors.iter().position(|&f| self.as_number(f).is_none() && self.base_exponent(f).0 == base) {
            let (_, exponent) = self.base_exponent(factors[i]);
            let rest = exponent.sub(power);
            factors[i] = {
                let p = self.num(rest);
                self.pow(base, p)
            };
        }
        self.mul(&factors)
    }

    /// A term as `c x y` (or `c x^2`) with `c` an exact number and `x`, `y` non-numeric
    /// factors of exponent 1: `(c, x, y)` with `x <= y`.
    fn quadratic_term(&mut self, t: ExprId) -> Option<(Number, ExprId, ExprId)> {
        let (c, rest) = self.split_coefficient(t);
        if !c.is_exact() || c.is_zero() {
            return None;
        }
        let factors = self.term_factors(rest);
        match factors[..] {
            [(x, e)] if e.as_integer() == Some(2) => Some((c, x, x)),
            [(x, a), (y, b)] if a.is_one() && b.is_one() && a.is_exact() && b.is_exact() && x != y => {
                Some((c, x.min(y), x.max(y)))
            }
            _ => None,
        }
    }

    /// `terms` with the perfect squares among them completed (see the module doc): for an
    /// atom `x` with a `c x^2` term, every atom `y` with `2 c v x y` and `c v^2 y^2` terms
    /// (and the cross terms with the atoms already taken) joins `c (x + v y + ...)^2`.
    fn complete_squares(&mut self, mut terms: Vec<ExprId>) -> Vec<ExprId> {
        'again: loop {
            let mut quadratic: HashMap<(ExprId, ExprId), (usize, Number)> = HashMap::default();
            let mut atoms: Vec<ExprId> = Vec::new();
            for (i, &t) in terms.iter().enumerate() {
                if let Some((c, x, y)) = self.quadratic_term(t) {
                    quadratic.entry((x, y)).or_insert((i, c));
                    for a in [x, y] {
                        if !atoms.contains(&a) {
                            atoms.push(a);
                        }
                    }
                }
            }
            let coefficient = |a: ExprId, b: ExprId| quadratic.get(&(a.min(b), a.max(b))).map(|&(_, c)| c);
            let same = |a: Number, b: Number| a.cmp_value(b).is_eq();
            for &x in &atoms {
                let Some(cxx) = coefficient(x, x) else { continue };
                let mut group: Vec<(ExprId, Number)> = vec![(x, Number::ONE)];
                for &y in &atoms {
                    let (Some(cxy), Some(cyy)) = (coefficient(x, y), coefficient(y, y)) else { continue };
                    if y == x {
                        continue;
                    }
                    let v = cxy.div(cxx.mul(Number::int(2)));
                    let fits = v.is_exact()
                        && same(cyy, cxx.mul(v).mul(v))
                        && group[1..].iter().all(|&(z, vz)| {
                            coefficient(y, z).is_some_and(|cyz| same(cyz, cxx.mul(v).mul(vz).mul(Number::int(2))))
                        });
                    if fits {
                        group.push((y, v));
                    }
                }
                if group.len() < 2 {
                    continue;
                }
                let mut used: Vec<usize> = Vec::new();
                for (j, &(a, _)) in group.iter().enumerate() {
                    for &(b, _) in &group[j..] {
                        used.push(quadratic[&(a.min(b), a.max(b))].0);
                    }
                }
                let linear: Vec<ExprId> = group
                    .iter()
                    .map(|&(a, v)| {
                        let v = self.num(v);
                        self.mul2(v, a)
                    })
                    .collect();
                let linear = self.add(&linear);
                let two = self.num(Number::int(2));
                let square = self.pow(linear, two);
                let c = self.num(cxx);
                let completed = self.mul2(c, square);
                let mut kept: Vec<ExprId> =
                    terms.iter().enumerate().filter(|(i, _)| !used.contains(i)).map(|(_, &t)| t).collect();
                kept.push(completed);
                terms = kept;
                continue 'again;
            }
            return terms;
        }
    }

    fn factor_sum(&mut self, terms: Vec<ExprId>, depth: usize, search: bool) -> ExprId {
        if terms.len() < 2 || depth > 64 {
            return self.add(&terms);
        }
        let terms = self.complete_squares(terms);
        if terms.len() < 2 {
            return self.add(&terms);
        }
        // For each base and sign of exponent: in how many terms, and the smallest power.
        let mut seen: Vec<(ExprId, bool)> = Vec::new();
        let mut count: HashMap<(ExprId, bool), (usize, Number)> = HashMap::default();
        for &t in &terms {
            for (base, exponent) in self.term_factors(t) {
                let key = (base, exponent.is_negative());
                let magnitude = exponent.abs();
                match count.get_mut(&key) {
                    Some((n, min)) => {
                        *n += 1;
                        if magnitude.cmp_value(*min).is_lt() {
                            *min = magnitude;
                        }
                    }
                    None => {
                        count.insert(key, (1, magnitude));
                        seen.push(key);
                    }
                }
            }
        }
        let order = |a: &(ExprId, bool), b: &(ExprId, bool)| {
            // Most terms first; then the costlier factor (a call before a symbol); then the
            // first seen.
            let (ca, cb) = (count[a].0, count[b].0);
            ca.cmp(&cb).then(self.tree_size(a.0).cmp(&self.tree_size(b.0))).then(std::cmp::Ordering::Greater)
        };
        let Some(best) = seen.iter().copied().filter(|k| count[k].0 >= 2).max_by(order) else {
            return self.add(&terms);
        };
        let most = count[&best].0;
        let mut tied: Vec<(ExprId, bool)> = seen.iter().copied().filter(|k| count[k].0 == most).collect();
        if search && tied.len() > 1 && terms.len() <= SEARCH_TERMS && depth < SEARCH_DEPTH {
            // The greedy choice first, then the next ones in its order (a stable sort: the
            // first seen first among equals).
            tied.sort_by_key(|k| std::cmp::Reverse(self.tree_size(k.0)));
            tied.truncate(SEARCH_WIDTH);
            let results: Vec<ExprId> =
                tied.iter().map(|&key| self.pull_factor(&terms, key, count[&key].1, depth, search)).collect();
            let cost = |e: &ExprId| {
                let mut builder = super::Builder::new(self);
                builder.lower(*e);
                builder.program().operation_count()
            };
            // The first of the cheapest (`min_by_key` keeps the first): the greedy choice on a tie.
            return results.into_iter().min_by_key(cost).unwrap_or_else(|| self.add(&terms));
        }
        let power = count[&best].1;
        self.pull_factor(&terms, best, power, depth, search)
    }

    /// `terms` with `base^power` (`base^-power` for a negative key) pulled out of those
    /// that have it, both parts factored further.
    fn pull_factor(
        &mut self,
        terms: &[ExprId],
        (base, negative): (ExprId, bool),
        power: Number,
        depth: usize,
        search: bool,
    ) -> ExprId {
        let power = if negative { power.neg() } else { power };
        let factor = {
            let p = self.num(power);
            self.pow(base, p)
        };
        let (with, without): (Vec<ExprId>, Vec<ExprId>) = terms
            .iter()
            .partition(|&&t| self.term_factors(t).iter().any(|&(b, x)| b == base && x.is_negative() == negative));
        let quotients: Vec<ExprId> = with.iter().map(|&t| self.divide_out(t, base, power)).collect();
        let inner = self.factor_sum(quotients, depth + 1, search);
        let factored = self.mul2(factor, inner);
        let rest = self.factor_sum(without, depth + 1, search);
        self.add2(factored, rest)
    }
}

#[cfg(test)]
mod tests {
    use crate::check::parse_expression;
    use crate::sym::Exprs;

    #[track_caller]
    fn check(input: &str, expected: &str) {
        let mut ex = Exprs::new();
        for n in ["x", "y", "z", "a", "b"] {
            ex.symbol(n);
        }
        let e = parse_expression(&mut ex, input).unwrap();
        let f = ex.factor(e);
        assert_eq!(ex.print(f), expected);
        // Equal everywhere: the expansion of both is the same node.
        let (ee, fe) = (ex.expand(e), ex.expand(f));
        assert_eq!(ee, fe, "{input}");
    }

    #[test]
    fn pulls_out_shared_factors() {
        check("a*x*sin(z) + b*y*sin(z)", "sin(z)*(x*a + y*b)");
        check("x*y + x*z + y*z", "x*(y + z) + y*z");
        check("x^2*y + x^3", "x^2*(x + y)");
        check("a/x + b/x", "(a + b)/x");
        check("x + y", "x + y");
    }

    #[test]
    fn searching_the_ties_finds_the_cheaper_grouping() {
        let mut ex = Exprs::new();
        for n in ["x", "y", "z", "a", "b"] {
            ex.symbol(n);
        }
        // The paper's law in miniature: x a velocity sum, cos(b) a cosine, z an angle, a a
        // sine; x, cos(b) and a each in three terms. The greedy choice takes the call.
        let e =
            parse_expression(&mut ex, "2*x + 3*cos(b)*x + 5*z - 7*cos(b)*z + 11*a - 13*a*cos(b) - 17*a*x^2").unwrap();
        let ops = |ex: &Exprs, e| ex.program(&[e]).operation_count();
        let greedy = ex.factor(e);
        let searched = ex.factor_searching(e);
        assert_eq!(ex.expand(searched), ex.expand(e));
        assert_eq!(ex.print(searched), "x*(3*cos(b) - 17*x*a + 2) + z*(-7*cos(b) + 5) + a*(-13*cos(b) + 11)");
        assert!(ops(&ex, searched) < ops(&ex, greedy), "{} against {}", ex.print(searched), ex.print(greedy));
    }

    #[test]
    fn completes_perfect_squares() {
        check("x^2 + 2*x*y + y^2", "(x + y)^2");
        check("3*x^2 - 6*x*y + 3*y^2 + z", "z + 3*(x - y)^2");
        check("x^2 + 4*x*y + 4*y^2 + 2*x*z + 4*y*z + z^2", "(x + 2*y + z)^2");
        check("a*sin(z)*x^2 + 2*a*sin(z)*x*y + a*sin(z)*y^2", "a*sin(z)*(x + y)^2");
        // Not a square: the cross term does not fit.
        check("x^2 + 3*x*y + y^2", "y^2 + x*(x + 3*y)");
    }

    #[test]
    fn factors_that_do_not_cancel_by_division_stay_in_their_terms() {
        // exp(2)^-1 is exp(-2), a base of its own: pulling exp(2) out of a term would leave
        // exp(2)*exp(-2) in it, and the next level exp(4) (exp(2)^2 is exp(4)).
        check("exp(2)*x + exp(2)*y", "exp(2)*(x + y)");
        check("2^z*x + 2^z*y", "2^z*(x + y)");
    }
}
