//! Direct `f64` evaluation of expressions (for checks; hot loops use a compiled
//! [`Program`](super::Program)).

use super::expr::{ExprId, Exprs, Node, SymbolId};

impl Exprs {
    /// The value of `e` with each symbol's value from `value_of`.
    pub fn eval(&self, e: ExprId, value_of: &dyn Fn(SymbolId) -> f64) -> f64 {
        self.fold(&[e], |_, node, values: &[f64]| match node {
            Node::Num(n) => n.to_f64(),
            Node::Pi => std::f64::consts::PI,
            Node::Sym(s) => value_of(*s),
            Node::Add(_) => values.iter().sum(),
            Node::Mul(_) => values.iter().product(),
            Node::Pow(_, x) => match self.as_number(*x).and_then(|n| n.as_integer()) {
                Some(n) if n.unsigned_abs() <= i32::MAX as u128 => values[0].powi(n as i32),
                _ => values[0].powf(values[1]),
            },
            Node::Call(f, _) => f.eval(values[0]),
        })[0]
    }

    /// The value of `e` with symbol `i` set to `values[i]` (missing ones are NaN).
    pub fn eval_at(&self, e: ExprId, values: &[f64]) -> f64 {
        self.eval(e, &|s| values.get(s.0 as usize).copied().unwrap_or(f64::NAN))
    }
}
