//! Symbolic differentiation: partial derivatives, memoized per (expression, symbol), and
//! derivatives along a vector field taken forward, memoized per (expression, field). Both
//! apply the same rules ([`Exprs::chain_rule`]) through the canonical constructors, so
//! like terms cancel as they appear.

use super::expr::{ExprId, Exprs, Func, Node, SymbolId};
use super::number::Number;

impl Exprs {
    /// `d e / d x`.
    pub fn diff(&mut self, e: ExprId, x: SymbolId) -> ExprId {
        if !self.depends_on(e, x) {
            return self.zero();
        }
        if let Some(&d) = self.diff_memo.get(&(e, x)) {
            return d;
        }
        let d = self.chain_rule(
            e,
            &|ex, s| if s == x { ex.one() } else { ex.zero() },
            &|ex, t| ex.depends_on(t, x),
            &mut |ex, t| ex.diff(t, x),
        );
        self.diff_memo.insert((e, x), d);
        d
    }

    /// The derivative of `e` along the vector field `field` (`(x, v)`: the field's entry
    /// for the symbol `x` is `v`; symbols not listed have entry 0): sum over x of
    /// `d e/d x * v`, computed forward, node by node (D(a*b) = D(a)*b + a*D(b), and so
    /// on), memoized per (node, field). Each node's derivative is one node that every use
    /// shares, so the result grows with the DAG, not with the tree or with the number of
    /// symbols, the way forward-mode automatic differentiation grows.
    pub fn directional(&mut self, e: ExprId, field: &[(SymbolId, ExprId)]) -> ExprId {
        let field: Vec<(SymbolId, ExprId)> = field.iter().copied().filter(|&(_, v)| !self.is_zero(v)).collect();
        let next = self.fields.len() as u32;
        let key = *self.fields.entry(field.clone()).or_insert(next);
        self.directional_memoized(e, &field, key)
    }

    fn directional_memoized(&mut self, e: ExprId, field: &[(SymbolId, ExprId)], key: u32) -> ExprId {
        if !field.iter().any(|&(x, _)| self.depends_on(e, x)) {
            return self.zero();
        }
        if let Some(&d) = self.directional_memo.get(&(e, key)) {
            return d;
        }
        let d = self.chain_rule(
            e,
            &|ex, s| field.iter().find(|&&(x, _)| x == s).map(|&(_, v)| v).unwrap_or_else(|| ex.zero()),
            &|ex, t| field.iter().any(|&(x, _)| ex.depends_on(t, x)),
            &mut |ex, t| ex.directional_memoized(t, field, key),
        );
        self.directional_memo.insert((e, key), d);
        d
    }

    /// One step of differentiation at the node `e`, whatever is differentiated: `leaf` is
    /// a symbol's derivative, `depends` whether an expression can have a nonzero one, and
    /// `inner` the derivative of a child (recursing, memoized by the caller).
    fn chain_rule(
        &mut self,
        e: ExprId,
        leaf: &dyn Fn(&mut Exprs, SymbolId) -> ExprId,
        depends: &dyn Fn(&Exprs, ExprId) -> bool,
        inner: &mut dyn FnMut(&mut Exprs, ExprId) -> ExprId,
    ) -> ExprId {
        match self.node(e).clone() {
            Node::Num(_) | Node::Pi => self.zero(),
            Node::Sym(s) => leaf(self, s),
            Node::Add(terms) => {
                let parts: Vec<ExprId> = terms.iter().map(|&t| inner(self, t)).collect();
                self.add(&parts)
            }
            Node::Mul(factors) => {
                // Product rule: sum over i of f_i' * (product of the others).
                let mut parts = Vec::new();
                for i in 0..factors.len() {
                    let di = inner(self, factors[i]);
                    if self.is_zero(di) {
                        continue;
                    }
                    let mut rest: Vec<ExprId> =
                        factors.iter().enumerate().filter(|&(j, _)| j != i).map(|(_, &f)| f).collect();
                    rest.push(di);
                    parts.push(self.mul(&rest));
                }
                self.add(&parts)
            }
            Node::Pow(base, exponent) => {
                if !depends(self, exponent) {
                    // (b^n)' = n * b^(n-1) * b'
                    let one = self.one();
                    let reduced = self.sub(exponent, one);
                    let p = self.pow(base, reduced);
                    let db = inner(self, base);
                    self.mul(&[exponent, p, db])
                } else {
                    // (b^e)' = b^e * (e' * ln(b) + e * b' / b)
                    let de = inner(self, exponent);
                    let ln = self.call(Func::Ln, base);
                    let db = inner(self, base);
                    let t1 = self.mul2(de, ln);
                    let inv = self.div(db, base);
                    let t2 = self.mul2(exponent, inv);
                    let s = self.add2(t1, t2);
                    self.mul2(e, s)
                }
            }
            Node::Call(func, arg) => {
                let da = inner(self, arg);
                let outer = self.derivative_of(func, arg);
                self.mul2(outer, da)
            }
        }
    }

    /// `f'(a)` for a function of the language.
    fn derivative_of(&mut self, func: Func, a: ExprId) -> ExprId {
        let one = self.one();
        let two = self.int(2);
        match func {
            Func::Sin => self.call(Func::Cos, a),
            Func::Cos => {
                let s = self.call(Func::Sin, a);
                self.neg(s)
            }
            // tan' = 1 + tan^2: stays in terms of the one function already computed.
            Func::Tan => {
                let t = self.call(Func::Tan, a);
                let t2 = self.pow(t, two);
                self.add2(one, t2)
            }
            Func::Exp => self.call(Func::Exp, a),
            Func::Ln => {
                let m = self.num(Number::MINUS_ONE);
                self.pow(a, m)
            }
            Func::Sinh => self.call(Func::Cosh, a),
            Func::Cosh => self.call(Func::Sinh, a),
            Func::Tanh => {
                let t = self.call(Func::Tanh, a);
                let t2 = self.pow(t, two);
                self.sub(one, t2)
            }
            Func::Atan => {
                let a2 = self.pow(a, two);
                let d = self.add2(one, a2);
                let m = self.num(Number::MINUS_ONE);
                self.pow(d, m)
            }
        }
    }

    /// The gradient of `e` with respect to `vars`.
    pub fn gradient(&mut self, e: ExprId, vars: &[SymbolId]) -> Vec<ExprId> {
        vars.iter().map(|&v| self.diff(e, v)).collect()
    }
}
