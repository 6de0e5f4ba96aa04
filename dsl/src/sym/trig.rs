//! sin^2 + cos^2 = 1, where it pays: on an expanded sum, for the checks that ask
//! whether an expression is a constant (the determinant of the decoupling matrix, the
//! identities of its closed-form inverse). It is not part of the canonical form: a sum
//! is left as built everywhere else, so the programs keep whichever form is cheaper.

use super::expr::{ExprId, Exprs, Func, Node};

impl Exprs {
    /// `e`, an expanded sum, with every pair of terms `R sin(a)^2` and `R cos(a)^2` (the
    /// same `R`, coefficient included) replaced by `R`, until no pair is left.
    pub fn pythagorean(&mut self, e: ExprId) -> ExprId {
        let Node::Add(terms) = self.node(e) else { return e };
        let mut terms = terms.to_vec();
        while let Some((i, j, rest)) = self.pythagorean_pair(&terms) {
            let (first, second) = (i.max(j), i.min(j));
            terms.remove(first);
            terms.remove(second);
            terms.push(rest);
        }
        self.add(&terms)
    }

    /// Terms `i` and `j` of `terms` that are `R sin(a)^2` and `R cos(a)^2`, with `R`.
    fn pythagorean_pair(&mut self, terms: &[ExprId]) -> Option<(usize, usize, ExprId)> {
        let two = self.int(2);
        let minus_two = self.int(-2);
        for (i, &t) in terms.iter().enumerate() {
            let factors: Vec<ExprId> = match self.node(t) {
                Node::Mul(fs) => fs.to_vec(),
                _ => vec![t],
            };
            for f in factors {
                let (base, exponent) = self.split_power(f);
                let Node::Call(Func::Sin, a) = *self.node(base) else { continue };
                if self.as_number(exponent).and_then(|n| n.as_integer()).is_none_or(|n| n < 2) {
                    continue;
                }
                let sin_minus_two = self.pow(base, minus_two);
                let rest = self.mul2(t, sin_minus_two);
                let cos = self.call(Func::Cos, a);
                let cos_two = self.pow(cos, two);
                let partner = self.mul2(rest, cos_two);
                if let Some(j) = terms.iter().position(|&u| u == partner) {
                    return Some((i, j, rest));
                }
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use crate::check::parse_expression;
    use crate::sym::Exprs;

    #[track_caller]
    fn check(input: &str, expected: &str) {
        let mut ex = Exprs::new();
        for n in ["x", "y", "z"] {
            ex.symbol(n);
        }
        let e = parse_expression(&mut ex, input).unwrap();
        let e = ex.expand(e);
        let p = ex.pythagorean(e);
        assert_eq!(ex.print(p), expected, "{input}");
    }

    #[test]
    fn pairs_of_squares_become_their_common_factor() {
        check("-0.1*sin(x)^2 - 0.1*cos(x)^2", "-0.1");
        check("3*y*sin(x)^2 + 3*y*cos(x)^2 + z", "3*y + z");
        check("sin(x)^4 + sin(x)^2*cos(x)^2", "sin(x)^2");
        // Only pairs with the same rest and the same argument.
        check("2*sin(x)^2 + cos(x)^2", "2*sin(x)^2 + cos(x)^2");
        check("sin(x)^2 + cos(y)^2", "sin(x)^2 + cos(y)^2");
    }
}
