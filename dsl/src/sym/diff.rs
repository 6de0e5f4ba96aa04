//! Symbolic differentiation: partial derivatives, memoized per (expression, symbol), and
//! derivatives along a vector field taken forward, memoized per (expression, field). Both
//! apply the same rules ([`Exprs::chain_rule`]) through the canonical constructors, so
//! like terms cancel as they appear, and both visit the graph children first, without
//! recursion: each node's derivative is one node, built from its children's.

use super::expr::{ExprId, Exprs, Func, Node, SymbolId};
use super::number::Number;

impl Exprs {
    /// `d e / d x`.
    pub fn diff(&mut self, e: ExprId, x: SymbolId) -> ExprId {
        self.forward(e, &[(x, None)], Memo::Partial(x))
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
        let entries: Vec<(SymbolId, Option<ExprId>)> = field.iter().map(|&(x, v)| (x, Some(v))).collect();
        self.forward(e, &entries, Memo::Field(key))
    }

    /// The derivative of `e` where each symbol `x` of `seeds` has derivative `v` (`None`
    /// for 1), every other symbol 0: the nodes that depend on a seed, children first.
    fn forward(&mut self, e: ExprId, seeds: &[(SymbolId, Option<ExprId>)], memo: Memo) -> ExprId {
        let symbols: Vec<SymbolId> = seeds.iter().map(|&(x, _)| x).collect();
        if !self.depends_on_any(e, &symbols) {
            return self.zero();
        }
        if let Some(d) = self.memoized(memo, e) {
            return d;
        }
        let zero = self.zero();
        let one = self.one();
        let order = self.postorder(&[e], |id| self.depends_on_any(id, &symbols) && self.memoized(memo, id).is_none());
        for id in order {
            if !self.depends_on_any(id, &symbols) || self.memoized(memo, id).is_some() {
                continue;
            }
            let mut inner = Vec::new();
            self.node(id).for_each_child(|c| {
                inner.push(if self.depends_on_any(c, &symbols) { self.memoized(memo, c).unwrap_or(zero) } else { zero })
            });
            let d = match *self.node(id) {
                Node::Sym(s) => seeds.iter().find(|&&(x, _)| x == s).map_or(zero, |&(_, v)| v.unwrap_or(one)),
                Node::Pow(_, exponent) => {
                    let varies = self.depends_on_any(exponent, &symbols);
                    self.chain_rule(id, &inner, varies)
                }
                _ => self.chain_rule(id, &inner, false),
            };
            match memo {
                Memo::Partial(x) => self.diff_memo.insert((id, x), d),
                Memo::Field(key) => self.directional_memo.insert((id, key), d),
            };
        }
        self.memoized(memo, e).unwrap_or(zero)
    }

    fn memoized(&self, memo: Memo, e: ExprId) -> Option<ExprId> {
        match memo {
            Memo::Partial(x) => self.diff_memo.get(&(e, x)).copied(),
            Memo::Field(key) => self.directional_memo.get(&(e, key)).copied(),
        }
    }

    /// One step of differentiation at the compound node `e`, whatever is differentiated:
    /// `inner` holds the derivatives of its children (in [`Node::for_each_child`] order),
    /// `exponent_varies` whether a power's exponent can have a nonzero one.
    fn chain_rule(&mut self, e: ExprId, inner: &[ExprId], exponent_varies: bool) -> ExprId {
        match self.node(e).clone() {
            Node::Num(_) | Node::Pi | Node::Sym(_) => self.zero(),
            Node::Add(_) => self.add(inner),
            Node::Mul(factors) => {
                // Product rule: sum over i of f_i' * (product of the others).
                let mut parts = Vec::new();
                for (i, &di) in inner.iter().enumerate() {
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
                let (db, de) = (inner[0], inner[1]);
                if !exponent_varies {
                    // (b^n)' = n * b^(n-1) * b'
                    let one = self.one();
                    let reduced = self.sub(exponent, one);
                    let p = self.pow(base, reduced);
                    self.mul(&[exponent, p, db])
                } else {
                    // (b^e)' = b^e * (e' * ln(b) + e * b' / b)
                    let ln = self.call(Func::Ln, base);
                    let t1 = self.mul2(de, ln);
                    let inv = self.div(db, base);
                    let t2 = self.mul2(exponent, inv);
                    let s = self.add2(t1, t2);
                    self.mul2(e, s)
                }
            }
            Node::Call(func, arg) => {
                let outer = self.derivative_of(func, arg);
                self.mul2(outer, inner[0])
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
            Func::Abs => self.call(Func::Sign, a),
            // 0 wherever it exists: not where the argument is 0 (`lie` says so).
            Func::Sign => self.zero(),
        }
    }

    /// The gradient of `e` with respect to `vars`.
    pub fn gradient(&mut self, e: ExprId, vars: &[SymbolId]) -> Vec<ExprId> {
        vars.iter().map(|&v| self.diff(e, v)).collect()
    }
}

/// Which memo table a derivative goes to: d/dx's, or one vector field's.
#[derive(Clone, Copy)]
enum Memo {
    Partial(SymbolId),
    Field(u32),
}
