//! Canonical simplification: the smart constructors every node is built through, and the
//! `expand` pass.
//!
//! The constructors apply only rules that hold for all real values where both sides are
//! defined and that make the form canonical: flattening, constant folding, collecting like
//! terms (`2x + 3x = 5x`) and powers (`x * x^2 = x^3`), dropping `x*0`, `x^1`, `x^0`, a
//! fixed order of terms and factors (see [`Exprs::order`]), and the function identities
//! of [`FUNCTION_RULES`]. `expand` distributes products over sums so that terms which
//! cancel only after distribution do; Lie derivatives are kept expanded, which is what
//! stops expression swell under repeated differentiation.

use super::expr::{ExprId, Exprs, Func, Node};
use super::number::Number;
use rustc_hash::FxHashMap as HashMap;
use std::cmp::Ordering;

/// Integer powers of a sum up to this exponent are multiplied out by `expand` (a
/// polynomial of degree 30 is `(s + 1)^30`; the work budget bounds what it costs).
const MAX_EXPANDED_POWER: i128 = 64;

/// How a function treats a negated argument.
#[derive(Clone, Copy, Debug)]
pub enum Symmetry {
    /// `f(-x) = -f(x)`
    Odd,
    /// `f(-x) = f(x)`
    Even,
    /// Neither: a negated argument is kept inside.
    None,
}

/// One function's identities, as data: `("sin", Odd, value at 0, inverse)`.
#[derive(Clone, Copy, Debug)]
pub struct FunctionRule {
    /// The function.
    pub func: Func,
    /// How it treats a negated argument.
    pub symmetry: Symmetry,
    /// `f(0)`, if it is a rational number.
    pub at_zero: Option<Number>,
    /// `g` with `f(g(x)) = x` wherever `g(x)` is defined (`exp(ln(x)) = x` for `x > 0`,
    /// `ln(exp(x)) = x` for every real `x`).
    pub inverse: Option<Func>,
    /// `f(pi)`, if it is a rational number.
    pub at_pi: Option<Number>,
}

/// The identities of every [`Func`], one rule each.
pub const FUNCTION_RULES: &[FunctionRule] = &[
    rule(Func::Sin, Symmetry::Odd, Some(Number::ZERO), None, Some(Number::ZERO)),
    rule(Func::Cos, Symmetry::Even, Some(Number::ONE), None, Some(Number::MINUS_ONE)),
    rule(Func::Tan, Symmetry::Odd, Some(Number::ZERO), None, Some(Number::ZERO)),
    rule(Func::Exp, Symmetry::None, Some(Number::ONE), Some(Func::Ln), None),
    rule(Func::Ln, Symmetry::None, None, Some(Func::Exp), None),
    rule(Func::Sinh, Symmetry::Odd, Some(Number::ZERO), None, None),
    rule(Func::Cosh, Symmetry::Even, Some(Number::ONE), None, None),
    rule(Func::Tanh, Symmetry::Odd, Some(Number::ZERO), None, None),
    rule(Func::Atan, Symmetry::Odd, Some(Number::ZERO), None, None),
    rule(Func::Abs, Symmetry::Even, Some(Number::ZERO), None, None),
    rule(Func::Sign, Symmetry::Odd, Some(Number::ZERO), None, None),
];

const fn rule(
    func: Func,
    symmetry: Symmetry,
    at_zero: Option<Number>,
    inverse: Option<Func>,
    at_pi: Option<Number>,
) -> FunctionRule {
    FunctionRule { func, symmetry, at_zero, inverse, at_pi }
}

fn function_rule(func: Func) -> &'static FunctionRule {
    FUNCTION_RULES.iter().find(|r| r.func == func).expect("every function has a rule")
}

impl Exprs {
    /// The number `n`.
    pub fn num(&mut self, n: Number) -> ExprId {
        self.intern(Node::Num(n))
    }

    /// The integer `n`.
    pub fn int(&mut self, n: i64) -> ExprId {
        self.num(Number::int(n))
    }

    /// The number 0.
    pub fn zero(&mut self) -> ExprId {
        self.num(Number::ZERO)
    }

    /// The number 1.
    pub fn one(&mut self) -> ExprId {
        self.num(Number::ONE)
    }

    /// π.
    pub fn pi(&mut self) -> ExprId {
        self.intern(Node::Pi)
    }

    /// The symbol `symbol` as an expression.
    pub fn sym(&mut self, symbol: super::expr::SymbolId) -> ExprId {
        self.intern(Node::Sym(symbol))
    }

    /// The symbol called `name` as an expression.
    pub fn var(&mut self, name: &str) -> ExprId {
        let s = self.symbol(name);
        self.sym(s)
    }

    /// `-a`, built as `-1 * a`.
    pub fn neg(&mut self, a: ExprId) -> ExprId {
        let m = self.num(Number::MINUS_ONE);
        self.mul(&[m, a])
    }

    /// `a - b`, built as `a + -1 * b`.
    pub fn sub(&mut self, a: ExprId, b: ExprId) -> ExprId {
        let nb = self.neg(b);
        self.add(&[a, nb])
    }

    /// `a / b`, built as `a * b^-1`.
    pub fn div(&mut self, a: ExprId, b: ExprId) -> ExprId {
        let m = self.num(Number::MINUS_ONE);
        let inv = self.pow(b, m);
        self.mul(&[a, inv])
    }

    /// `sqrt(a)`, built as `a^(1/2)`.
    pub fn sqrt(&mut self, a: ExprId) -> ExprId {
        let half = self.num(Number::HALF);
        self.pow(a, half)
    }

    /// `a + b`.
    pub fn add2(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.add(&[a, b])
    }

    /// `a * b`.
    pub fn mul2(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.mul(&[a, b])
    }

    /// A term as (numeric coefficient, the rest): `3*x*y` is `(3, x*y)`.
    pub fn split_coefficient(&mut self, term: ExprId) -> (Number, ExprId) {
        match self.node(term) {
            Node::Num(n) => (*n, self.one()),
            Node::Mul(factors) => match self.node(factors[0]) {
                Node::Num(c) => {
                    let c = *c;
                    let rest: Vec<ExprId> = factors[1..].to_vec();
                    let rest = if rest.len() == 1 { rest[0] } else { self.intern(Node::Mul(rest.into())) };
                    (c, rest)
                }
                _ => (Number::ONE, term),
            },
            _ => (Number::ONE, term),
        }
    }

    /// A factor as (base, exponent): `x^2` is `(x, 2)`, `x` is `(x, 1)`.
    pub fn split_power(&mut self, factor: ExprId) -> (ExprId, ExprId) {
        match *self.node(factor) {
            Node::Pow(b, e) => (b, e),
            _ => (factor, self.one()),
        }
    }

    /// `coefficient * rest`, without re-collecting (`rest` is canonical and not a number).
    fn scale(&mut self, coefficient: Number, rest: ExprId) -> ExprId {
        if coefficient.is_one() && coefficient.is_exact() {
            return rest;
        }
        let c = self.num(coefficient);
        let mut factors = vec![c];
        match self.node(rest) {
            Node::Mul(fs) => factors.extend(fs.iter().copied()),
            Node::Add(_) => return self.mul(&[c, rest]),
            _ => factors.push(rest),
        }
        self.intern(Node::Mul(factors.into()))
    }

    /// The canonical sum of `terms`.
    pub fn add(&mut self, terms: &[ExprId]) -> ExprId {
        let mut flat = Vec::with_capacity(terms.len());
        for &t in terms {
            match self.node(t) {
                Node::Add(inner) => flat.extend(inner.iter().copied()),
                _ => flat.push(t),
            }
        }
        let mut constant = Number::ZERO;
        let mut order: Vec<ExprId> = Vec::new();
        let mut coefficients: HashMap<ExprId, Number> = HashMap::default();
        for t in flat {
            if let Node::Num(n) = self.node(t) {
                constant = constant.add(*n);
                continue;
            }
            let (c, rest) = self.split_coefficient(t);
            match coefficients.get_mut(&rest) {
                Some(sum) => *sum = sum.add(c),
                None => {
                    coefficients.insert(rest, c);
                    order.push(rest);
                }
            }
        }
        order.retain(|r| !coefficients[r].is_zero());
        order.sort_by(|&a, &b| self.order(a, b));
        let mut out = Vec::with_capacity(order.len() + 1);
        if !constant.is_zero() {
            out.push(self.num(constant));
        }
        for rest in order {
            let term = self.scale(coefficients[&rest], rest);
            out.push(term);
        }
        match out.len() {
            0 => self.num(constant),
            1 => out[0],
            _ => self.intern(Node::Add(out.into())),
        }
    }

    /// The canonical product of `factors`.
    pub fn mul(&mut self, factors: &[ExprId]) -> ExprId {
        let mut coefficient = Number::ONE;
        let mut order: Vec<ExprId> = Vec::new();
        let mut exponents: HashMap<ExprId, Vec<ExprId>> = HashMap::default();
        let mut stack: Vec<ExprId> = factors.iter().rev().copied().collect();
        while let Some(f) = stack.pop() {
            match self.node(f) {
                Node::Num(n) => coefficient = coefficient.mul(*n),
                Node::Mul(inner) => stack.extend(inner.iter().rev().copied()),
                _ => {
                    let (base, exponent) = self.split_power(f);
                    match exponents.get_mut(&base) {
                        Some(list) => list.push(exponent),
                        None => {
                            exponents.insert(base, vec![exponent]);
                            order.push(base);
                        }
                    }
                }
            }
        }
        if coefficient.is_zero() {
            return self.zero();
        }
        let mut out: Vec<ExprId> = Vec::with_capacity(order.len());
        let mut again = false;
        for base in order {
            let list = &exponents[&base];
            let factor = if list.len() == 1 {
                let e = list[0];
                self.pow(base, e)
            } else {
                let list = list.clone();
                let e = self.add(&list);
                self.pow(base, e)
            };
            match self.node(factor) {
                Node::Num(n) => coefficient = coefficient.mul(*n),
                Node::Mul(_) => {
                    again = true;
                    out.push(factor);
                }
                _ => out.push(factor),
            }
        }
        if again {
            let c = self.num(coefficient);
            out.push(c);
            return self.mul(&out);
        }
        if coefficient.is_zero() {
            return self.zero();
        }
        out.sort_by(|&a, &b| self.order_factors(a, b));
        if out.is_empty() {
            return self.num(coefficient);
        }
        let unit = coefficient.is_one() && coefficient.is_exact();
        if out.len() == 1 {
            if unit {
                return out[0];
            }
            // A number times a single sum is distributed: 2*(x + y) = 2*x + 2*y.
            if let Node::Add(terms) = self.node(out[0]) {
                let terms = terms.clone();
                let scaled: Vec<ExprId> = terms
                    .iter()
                    .map(|&t| {
                        let c = self.num(coefficient);
                        self.mul(&[c, t])
                    })
                    .collect();
                return self.add(&scaled);
            }
        }
        if !unit {
            out.insert(0, self.num(coefficient));
        }
        self.intern(Node::Mul(out.into()))
    }

    /// The canonical power `base^exponent`.
    pub fn pow(&mut self, base: ExprId, exponent: ExprId) -> ExprId {
        let e = self.as_number(exponent);
        if let Some(e) = e {
            if e.is_zero() && e.is_exact() {
                return self.one();
            }
            if e.is_one() && e.is_exact() {
                return base;
            }
        }
        match (self.node(base).clone(), e) {
            (Node::Num(b), Some(e)) => {
                if let Some(n) = e.as_integer() {
                    if b.is_zero() && n < 0 {
                        return self.intern(Node::Pow(base, exponent));
                    }
                    return self.num(b.powi(n));
                }
                if let Number::Rational(p, q) = e
                    && let Some(root) = u32::try_from(q).ok().and_then(|q| b.exact_root(q))
                {
                    return self.num(root.powi(p));
                }
                if !b.is_exact() || !e.is_exact() {
                    return self.num(Number::Float(b.to_f64().powf(e.to_f64())));
                }
                self.intern(Node::Pow(base, exponent))
            }
            (Node::Num(b), None) if b.is_one() && b.is_exact() => self.one(),
            (Node::Pow(inner_base, inner_exp), Some(e)) if e.as_integer().is_some() => {
                let product = self.mul2(inner_exp, exponent);
                self.pow(inner_base, product)
            }
            (Node::Mul(factors), Some(e)) if e.as_integer().is_some() => {
                let powered: Vec<ExprId> = factors.iter().map(|&f| self.pow(f, exponent)).collect();
                self.mul(&powered)
            }
            (Node::Call(Func::Exp, a), _) => {
                // exp(a)^e = exp(a*e) for every real a and e.
                let product = self.mul2(a, exponent);
                self.call(Func::Exp, product)
            }
            _ => self.intern(Node::Pow(base, exponent)),
        }
    }

    /// The canonical call `func(arg)`, after the identities of [`FUNCTION_RULES`].
    pub fn call(&mut self, func: Func, arg: ExprId) -> ExprId {
        let rule = function_rule(func);
        if self.is_zero(arg)
            && let Some(v) = rule.at_zero
        {
            return self.num(v);
        }
        if let Some(n) = self.as_number(arg) {
            match func {
                Func::Abs if n.is_negative() => return self.num(n.neg()),
                Func::Abs => return arg,
                Func::Sign => {
                    return self.int(if n.is_negative() {
                        -1
                    } else if n.is_zero() {
                        0
                    } else {
                        1
                    });
                }
                _ if !n.is_exact() => return self.num(Number::Float(func.eval(n.to_f64()))),
                _ => {}
            }
        }
        // ||x|| = |x|.
        if func == Func::Abs && matches!(self.node(arg), Node::Call(Func::Abs, _)) {
            return arg;
        }
        if matches!(self.node(arg), Node::Pi)
            && let Some(v) = rule.at_pi
        {
            return self.num(v);
        }
        if let (Some(inverse), Node::Call(inner, inner_arg)) = (rule.inverse, self.node(arg))
            && *inner == inverse
        {
            return *inner_arg;
        }
        match rule.symmetry {
            Symmetry::Odd if self.could_extract_minus(arg) => {
                let positive = self.neg(arg);
                let value = self.call(func, positive);
                self.neg(value)
            }
            Symmetry::Even if self.could_extract_minus(arg) => {
                let positive = self.neg(arg);
                self.call(func, positive)
            }
            _ => self.intern(Node::Call(func, arg)),
        }
    }

    /// Whether `e` reads as a negation: a negative number, a product with a negative
    /// coefficient, or a sum whose first non-constant term is one. Exactly one of `e` and
    /// `-e` answers yes (for `e != 0`), which makes `sin(-x) = -sin(x)` canonical.
    pub fn could_extract_minus(&self, e: ExprId) -> bool {
        match self.node(e) {
            Node::Num(n) => n.is_negative(),
            Node::Mul(factors) => self.as_number(factors[0]).is_some_and(Number::is_negative),
            Node::Add(terms) => {
                terms.iter().find(|&&t| self.as_number(t).is_none()).is_some_and(|&t| self.could_extract_minus(t))
            }
            _ => false,
        }
    }

    /// The canonical order of terms in a sum and of expressions in general: numbers, `pi`,
    /// symbols (in creation order), calls, powers, products, sums; within a kind, by
    /// children, lexicographically. Structural, so it does not depend on the order nodes
    /// were created in. Iterative: the pairs still to compare wait on a stack, so the
    /// depth of the expressions does not matter, and shared children (equal ids) end a
    /// branch at once.
    pub fn order(&self, a: ExprId, b: ExprId) -> Ordering {
        enum Pending<'n> {
            Pair(ExprId, ExprId),
            Lists(&'n [ExprId], &'n [ExprId]),
        }
        let rank = |n: &Node| match n {
            Node::Num(_) => 0,
            Node::Pi => 1,
            Node::Sym(_) => 2,
            Node::Call(..) => 3,
            Node::Pow(..) => 4,
            Node::Mul(_) => 5,
            Node::Add(_) => 6,
        };
        let mut stack = vec![Pending::Pair(a, b)];
        while let Some(next) = stack.pop() {
            let (a, b) = match next {
                Pending::Pair(a, b) => (a, b),
                Pending::Lists(x, y) => {
                    // The first unequal pair decides, then the length.
                    match x.iter().zip(y).position(|(p, q)| p != q) {
                        Some(i) => {
                            stack.push(Pending::Lists(&x[i + 1..], &y[i + 1..]));
                            (x[i], y[i])
                        }
                        None => match x.len().cmp(&y.len()) {
                            Ordering::Equal => continue,
                            other => return other,
                        },
                    }
                }
            };
            if a == b {
                continue;
            }
            let (na, nb) = (self.node(a), self.node(b));
            let by_rank = rank(na).cmp(&rank(nb));
            if by_rank != Ordering::Equal {
                return by_rank;
            }
            let here = match (na, nb) {
                (Node::Num(x), Node::Num(y)) => x.cmp_value(*y),
                (Node::Sym(x), Node::Sym(y)) => x.cmp(y),
                (Node::Call(f, x), Node::Call(g, y)) => {
                    stack.push(Pending::Pair(*x, *y));
                    f.cmp(g)
                }
                (Node::Pow(b1, e1), Node::Pow(b2, e2)) => {
                    stack.push(Pending::Pair(*e1, *e2));
                    stack.push(Pending::Pair(*b1, *b2));
                    Ordering::Equal
                }
                (Node::Mul(x), Node::Mul(y)) | (Node::Add(x), Node::Add(y)) => {
                    stack.push(Pending::Lists(x, y));
                    Ordering::Equal
                }
                _ => Ordering::Equal,
            };
            if here != Ordering::Equal {
                return here;
            }
        }
        Ordering::Equal
    }

    /// The order of factors in a product: by base, then by exponent, so that `x` and `x^2`
    /// sit where `x` does.
    fn order_factors(&self, a: ExprId, b: ExprId) -> Ordering {
        let split = |e: ExprId| match self.node(e) {
            Node::Pow(b, e) => (*b, Some(*e)),
            _ => (e, None),
        };
        let ((b1, e1), (b2, e2)) = (split(a), split(b));
        self.order(b1, b2).then_with(|| match (e1, e2) {
            (Some(x), Some(y)) => self.order(x, y),
            (None, Some(_)) => Ordering::Less,
            (Some(_), None) => Ordering::Greater,
            (None, None) => Ordering::Equal,
        })
    }

    /// Distributes products over sums and multiplies out small integer powers of sums,
    /// everywhere in `e` (inside function arguments too), so that like terms meet.
    /// Unbounded: for what the user wrote (outputs, polynomials) or a graph known to be
    /// small; derived expressions go through [`expand_within`](Self::expand_within).
    pub fn expand(&mut self, e: ExprId) -> ExprId {
        self.expand_within(e, usize::MAX).unwrap_or(e)
    }

    /// [`expand`](Self::expand), or `None` as soon as it would make more than `budget`
    /// new nodes (a product of sums multiplies their terms, so expanding can grow the
    /// graph exponentially where the tree does). The nodes expanded before giving up
    /// stay memoized. Iterative, children first.
    pub fn expand_within(&mut self, e: ExprId, budget: usize) -> Option<ExprId> {
        if let Some(&done) = self.expand_memo.get(&e) {
            return Some(done);
        }
        if self.expand_failed.get(&e).is_some_and(|&failed| budget <= failed) {
            return None;
        }
        let order = self.postorder(&[e], |id| !self.expand_memo.contains_key(&id));
        // An expansion whose work is over the budget even with no like terms to collect
        // is not started.
        if self.expansion_work(&order) > budget as u64 {
            self.note_failed(e, budget);
            return None;
        }
        let start = self.len();
        // Work done: nodes made, and products formed by distributing (each costs a node
        // lookup, and a sum of many terms costs its sorting).
        let mut products = 0usize;
        for id in order {
            if self.expand_memo.contains_key(&id) {
                continue;
            }
            let room = budget.saturating_sub(self.len() - start + products);
            let node = self.node(id).map_children(|c| self.expand_memo[&c]);
            let result = match node {
                Node::Num(_) | Node::Pi | Node::Sym(_) => Some(id),
                Node::Add(terms) => Some(self.add(&terms)),
                Node::Mul(factors) => self.distribute(&factors, room, &mut products),
                Node::Pow(base, exponent) => {
                    match (self.node(base), self.as_number(exponent).and_then(Number::as_integer)) {
                        (Node::Add(_), Some(n)) if (2..=MAX_EXPANDED_POWER).contains(&n) => {
                            let copies = vec![base; n as usize];
                            self.distribute(&copies, room, &mut products)
                        }
                        _ => Some(self.pow(base, exponent)),
                    }
                }
                Node::Call(func, arg) => Some(self.call(func, arg)),
            };
            let over = self.len() - start + products > budget;
            match result {
                Some(result) if !over => {
                    self.expand_memo.insert(id, result);
                }
                _ => {
                    self.note_failed(e, budget);
                    return None;
                }
            }
        }
        Some(self.expand_memo[&e])
    }

    /// Remembers that expanding `e` takes more than `budget`.
    fn note_failed(&mut self, e: ExprId, budget: usize) {
        let failed = self.expand_failed.entry(e).or_insert(budget);
        *failed = (*failed).max(budget);
    }

    /// An upper bound (saturating) on the products [`expand_within`](Self::expand_within)
    /// forms expanding the nodes of `order` (a postorder, in id order, that stops at
    /// expanded nodes): a product forms the products of its factors' terms one factor at a
    /// time, as many as if no like terms were collected; an expanded power of a sum is the
    /// product of its copies.
    fn expansion_work(&self, order: &[ExprId]) -> u64 {
        let mut terms: HashMap<ExprId, u64> = HashMap::default();
        terms.reserve(order.len());
        let mut work = 0u64;
        for &id in order {
            if let Some(&done) = self.expand_memo.get(&id) {
                let count = match self.node(done) {
                    Node::Add(ts) => ts.len() as u64,
                    _ => 1,
                };
                terms.insert(id, count);
                continue;
            }
            let mut distribute = |factors: &mut dyn Iterator<Item = u64>| {
                factors.fold(1u64, |product, t| {
                    let product = product.saturating_mul(t);
                    work = work.saturating_add(product);
                    product
                })
            };
            let count = match self.node(id) {
                Node::Add(ts) => ts.iter().fold(0u64, |a, t| a.saturating_add(terms[t])),
                Node::Mul(fs) => distribute(&mut fs.iter().map(|f| terms[f])),
                Node::Pow(base, x) => match self.as_number(*x).and_then(Number::as_integer) {
                    Some(n) if (2..=MAX_EXPANDED_POWER).contains(&n) => {
                        distribute(&mut std::iter::repeat_n(terms[base], n as usize))
                    }
                    _ => 1,
                },
                _ => 1,
            };
            terms.insert(id, count);
        }
        work
    }

    /// The expanded product of already expanded factors, or `None` if forming it takes
    /// more than `room` products; `products` counts those formed.
    fn distribute(&mut self, factors: &[ExprId], room: usize, products: &mut usize) -> Option<ExprId> {
        let mut terms = vec![self.one()];
        let mut made = 0usize;
        for &f in factors {
            let parts: Vec<ExprId> = match self.node(f) {
                Node::Add(ts) => ts.to_vec(),
                _ => vec![f],
            };
            made = made.saturating_add(terms.len().saturating_mul(parts.len()));
            if made > room {
                return None;
            }
            let mut next = Vec::with_capacity(terms.len() * parts.len());
            for &t in &terms {
                for &p in &parts {
                    next.push(self.mul2(t, p));
                }
            }
            // Like terms collected after each factor: (s + 1)^30 has 31 terms, not 2^30.
            let sum = self.add(&next);
            terms = match self.node(sum) {
                Node::Add(ts) => ts.to_vec(),
                _ => vec![sum],
            };
        }
        *products += made;
        Some(self.add(&terms))
    }

    /// The canonical node for `node`, whose children are canonical: what the constructor
    /// of its kind makes of it.
    pub fn make(&mut self, node: Node) -> ExprId {
        match node {
            Node::Num(n) => self.num(n),
            Node::Pi => self.pi(),
            Node::Sym(s) => self.sym(s),
            Node::Add(terms) => self.add(&terms),
            Node::Mul(factors) => self.mul(&factors),
            Node::Pow(b, x) => self.pow(b, x),
            Node::Call(f, a) => self.call(f, a),
        }
    }
}
