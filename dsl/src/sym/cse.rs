//! Common subexpression elimination into a straight-line program.
//!
//! The DAG already shares every repeated subexpression. Lowering turns each needed node
//! into machine-level operations (`+ - * /`, negation, square root, calls) and hash-conses
//! those operations too, so that `ks/Ja` computed for two terms, or `x^2` inside `x^3`, is
//! computed once. Integer powers become multiplications by repeated squaring; `x^(1/2)`
//! becomes a square root; a negative term of a sum becomes a subtraction, a negative power
//! a division. The program is what code generation emits and what the interpreter runs.

use super::expr::{ExprId, Exprs, Node, SymbolId};
use super::number::Number;
use super::program::{Op, Operand, Program, key};
use rustc_hash::FxHashMap as HashMap;

impl Program {
    /// Builds the program computing `roots`, sharing everything common to them.
    pub fn build(exprs: &Exprs, roots: &[ExprId]) -> Program {
        let mut builder = Builder::new(exprs);
        let outputs: Vec<Operand> = roots.iter().map(|&r| builder.lower(r)).collect();
        builder.finish(outputs)
    }
}

/// How many levels of an expression one lowering recursion may descend (see
/// [`Builder::lower`]).
const STAGE: u32 = 64;

/// Builds a program from expressions and from operations given directly (for the parts
/// of a control law that must keep their shape, such as `c_k * (z_k - y*^(k))`, which
/// the canonical form would distribute).
#[derive(Clone, Debug)]
pub struct Builder<'a> {
    exprs: &'a Exprs,
    state: Lowered,
}

/// What a [`Builder`] has built, apart from the arena it reads: it can be put aside while
/// the arena grows (nodes are never removed, so what it memoized stays valid) and taken
/// up again with [`Builder::resume`].
#[derive(Clone, Debug, Default)]
pub struct Lowered {
    /// The symbols that change between evaluations (states, references); products and
    /// sums group what does not depend on them, so that part can be computed once.
    varying: Vec<SymbolId>,
    program: Program,
    /// Per instruction: whether it depends on no varying symbol (computed as it is made).
    fixed: Vec<bool>,
    ops: HashMap<Op, Operand>,
    /// (node, lowered with its sign dropped) -> operand.
    memo: HashMap<(ExprId, bool), Operand>,
    /// While a [`Builder::trial`] runs: the keys it added, to take back.
    undo: Option<Undo>,
}

/// The operations and memo keys a trial added.
#[derive(Clone, Debug, Default)]
struct Undo {
    ops: Vec<Op>,
    memo: Vec<(ExprId, bool)>,
}

impl Lowered {
    /// Sets the symbols that vary, before anything is built.
    pub fn set_varying(&mut self, varying: Vec<SymbolId>) {
        self.varying = varying;
    }
}

impl<'a> Builder<'a> {
    /// A builder for which every symbol varies.
    pub fn new(exprs: &'a Exprs) -> Builder<'a> {
        let varying = (0..exprs.symbol_count() as u32).map(SymbolId).collect();
        Builder::with_fixed(exprs, varying)
    }

    /// A builder that groups, in products and sums, the parts that depend on none of
    /// `varying` (see [`Program::invariant_instructions`]).
    pub fn with_fixed(exprs: &'a Exprs, varying: Vec<SymbolId>) -> Builder<'a> {
        Builder { exprs, state: Lowered { varying, ..Lowered::default() } }
    }

    /// A builder that goes on from `state` (made by [`into_state`](Self::into_state)),
    /// over the same arena, grown since or not.
    pub fn resume(exprs: &'a Exprs, state: Lowered) -> Builder<'a> {
        Builder { exprs, state }
    }

    /// What this builder has built, to resume later.
    pub fn into_state(self) -> Lowered {
        self.state
    }

    fn is_fixed(&self, e: ExprId) -> bool {
        !self.exprs.depends_on_any(e, &self.state.varying)
    }

    /// The operand computing `e`, sharing what is already built.
    pub fn lower(&mut self, e: ExprId) -> Operand {
        if self.exprs.depth(e) > 2 * STAGE {
            self.lower_in_stages(e);
        }
        self.lower_signed(e, false)
    }

    /// Lowering recurses into an expression as deep as it is. For a deep one (a long chain
    /// of `let`s), the nodes every lowering of their parent computes as values (a call's
    /// argument, a power's base, a product's factors) are lowered first, children first,
    /// wherever their depth is within three levels of a multiple of [`STAGE`]: a descent
    /// from any node meets one within every `STAGE` levels (it never skips more than two
    /// levels between such nodes), and stops there, its value known.
    fn lower_in_stages(&mut self, e: ExprId) {
        let order = self.exprs.postorder(&[e], |id| !self.state.memo.contains_key(&(id, false)));
        let mut values: rustc_hash::FxHashSet<ExprId> = Default::default();
        for &p in &order {
            match self.exprs.node(p) {
                Node::Call(_, a) => {
                    values.insert(*a);
                }
                Node::Pow(b, x) => {
                    values.insert(*b);
                    if self.exprs.as_number(*x).is_none() {
                        values.insert(*x);
                    }
                }
                Node::Mul(factors) => values
                    .extend(factors.iter().filter(|&&f| !matches!(self.exprs.node(f), Node::Num(_) | Node::Pow(..)))),
                _ => {}
            }
        }
        for id in order {
            let depth = self.exprs.depth(id);
            if depth >= STAGE && depth % STAGE < 3 && values.contains(&id) {
                self.lower_signed(id, false);
            }
        }
    }

    /// What lowering `e` would add: (operations that depend on a varying symbol, all
    /// operations). The builder is left as it was.
    pub fn trial(&mut self, e: ExprId) -> (usize, usize) {
        let start = self.state.program.instructions.len();
        self.state.undo = Some(Undo::default());
        self.lower(e);
        let added = &self.state.fixed[start..];
        let cost = (added.iter().filter(|fixed| !**fixed).count(), added.len());
        let undo = self.state.undo.take().unwrap_or_default();
        for op in undo.ops {
            self.state.ops.remove(&op);
        }
        for key in undo.memo {
            self.state.memo.remove(&key);
        }
        self.state.program.instructions.truncate(start);
        self.state.fixed.truncate(start);
        cost
    }

    /// Appends `op` (or finds it already built).
    pub fn op(&mut self, op: Op) -> Operand {
        self.emit(op)
    }

    /// Makes `e` lower to `o` from now on (a stand-in symbol for a value already built).
    pub fn bind(&mut self, e: ExprId, o: Operand) {
        self.remember(e, false, o);
        self.remember(e, true, o);
    }

    fn remember(&mut self, e: ExprId, abs: bool, o: Operand) {
        if self.state.memo.insert((e, abs), o).is_none()
            && let Some(undo) = &mut self.state.undo
        {
            undo.memo.push((e, abs));
        }
    }

    /// The program so far.
    pub fn program(&self) -> &Program {
        &self.state.program
    }

    /// The program built, with `outputs` as its outputs.
    pub fn finish(mut self, outputs: Vec<Operand>) -> Program {
        self.state.program.outputs = outputs;
        self.state.program
    }
}

type Lowering<'a> = Builder<'a>;

impl Lowering<'_> {
    fn emit(&mut self, op: Op) -> Operand {
        if let Some(folded) = fold(op) {
            return Operand::Const(folded);
        }
        let op = match op {
            // Commutative operations in one operand order, so `a*b` and `b*a` are shared.
            Op::Add(a, b) if key(b) < key(a) => Op::Add(b, a),
            Op::Mul(a, b) if key(b) < key(a) => Op::Mul(b, a),
            op => op,
        };
        if let Some(&done) = self.state.ops.get(&op) {
            return done;
        }
        let state = &mut self.state;
        let result = Operand::Temp(state.program.instructions.len() as u32);
        let fixed = op.operands().into_iter().all(|o| match o {
            Operand::Const(_) => true,
            Operand::Symbol(s) => !state.varying.contains(&s),
            Operand::Temp(t) => state.fixed[t as usize],
        });
        state.program.instructions.push(op);
        state.fixed.push(fixed);
        state.ops.insert(op, result);
        if let Some(undo) = &mut state.undo {
            undo.ops.push(op);
        }
        result
    }

    /// Lowers `e`, or `|e|`'s form (`e` with its leading minus dropped) when `abs`.
    fn lower_signed(&mut self, e: ExprId, abs: bool) -> Operand {
        if let Some(&done) = self.state.memo.get(&(e, abs)) {
            return done;
        }
        let result = match self.exprs.node(e) {
            Node::Num(n) => Operand::Const(if abs { n.abs() } else { *n }),
            Node::Pi => Operand::Const(Number::Float(std::f64::consts::PI)),
            Node::Sym(s) => Operand::Symbol(*s),
            Node::Add(terms) => self.lower_sum(&terms.clone()),
            Node::Mul(factors) => self.lower_product(&factors.clone(), abs),
            Node::Pow(b, x) => self.lower_power(*b, *x),
            Node::Call(f, a) => {
                let a = self.lower(*a);
                self.emit(Op::Call(*f, a))
            }
        };
        self.remember(e, abs, result);
        result
    }

    /// A term of a sum (or a product) as its coefficient, its other factors, and the
    /// varying negative powers among them as (base, positive exponent).
    fn term(&self, t: ExprId) -> Term {
        let factors: &[ExprId] = match self.exprs.node(t) {
            Node::Mul(factors) => factors,
            _ => std::slice::from_ref(&t),
        };
        let mut term = self.term_of_factors(factors);
        term.original = Some(t);
        term
    }

    fn term_of_factors(&self, factors: &[ExprId]) -> Term {
        let mut term = Term { coefficient: Number::ONE, factors: Vec::new(), den: Vec::new(), original: None };
        for &f in factors {
            match *self.exprs.node(f) {
                Node::Num(n) => term.coefficient = n,
                Node::Pow(b, x) if !self.is_fixed(f) && self.exprs.as_number(x).is_some_and(Number::is_negative) => {
                    term.den.push((b, self.exprs.as_number(x).unwrap_or(Number::MINUS_ONE).neg()))
                }
                _ => term.factors.push(f),
            }
        }
        term
    }

    fn is_fixed_term(&self, t: &Term) -> bool {
        t.den.is_empty() && t.factors.iter().all(|&f| self.is_fixed(f))
    }

    fn lower_sum(&mut self, terms: &[ExprId]) -> Operand {
        let terms: Vec<Term> = terms.iter().map(|&t| self.term(t)).collect();
        self.lower_terms(terms)
    }

    fn lower_terms(&mut self, mut terms: Vec<Term>) -> Operand {
        let mut parts: Vec<(bool, bool, Operand)> = Vec::new(); // (fixed, negative, |value|)
        // Terms that share a varying denominator are summed first and divided once, the
        // denominator shared by the most terms first: a/d + b/d^2 - c/d is
        // (a - c + b/d)/d, two divisions instead of three.
        while let Some((base, _)) = self.most_shared_denominator(&terms) {
            let (mut members, rest): (Vec<Term>, Vec<Term>) =
                terms.into_iter().partition(|t| t.den.iter().any(|&(b, _)| b == base));
            terms = rest;
            let power = members
                .iter()
                .filter_map(|t| t.den.iter().find(|&&(b, _)| b == base).map(|&(_, n)| n))
                .min_by(|a, b| a.cmp_value(*b))
                .unwrap_or(Number::ONE);
            for t in &mut members {
                t.original = None;
                for d in &mut t.den {
                    if d.0 == base {
                        d.1 = d.1.sub(power);
                    }
                }
                t.den.retain(|&(_, n)| !n.is_zero());
            }
            // All negative: sum their magnitudes and subtract the quotient.
            let all_negative = members.iter().all(|t| t.coefficient.is_negative());
            if all_negative {
                members.iter_mut().for_each(|t| t.coefficient = t.coefficient.neg());
            }
            let inner = self.lower_terms(members);
            let d = self.lower_power_number(base, power);
            let v = self.emit(Op::Div(inner, d));
            parts.push((false, all_negative, v));
        }
        // Terms that share a numeric coefficient (up to sign) are summed first and
        // multiplied once: 29.4*a*s + 29.4*b*s - 29.4*c is 29.4*(a*s + b*s - c).
        let mut groups: Vec<(Number, bool, Vec<Term>)> = Vec::new();
        let mut single: Vec<Term> = Vec::new();
        for t in terms {
            match self.shared_coefficient(&t) {
                Some(c) => {
                    let fixed = self.is_fixed_term(&t);
                    match groups.iter_mut().find(|(g, f, _)| *g == c && *f == fixed) {
                        Some((_, _, members)) => members.push(t),
                        None => groups.push((c, fixed, vec![t])),
                    }
                }
                None => single.push(t),
            }
        }
        for (c, fixed, members) in groups {
            if members.len() < 2 {
                single.extend(members);
                continue;
            }
            let signed: Vec<(bool, Operand)> = members
                .into_iter()
                .map(|mut t| {
                    let negative = t.coefficient.is_negative();
                    t.coefficient = Number::ONE;
                    (negative, self.lower_term(&t, false))
                })
                .collect();
            // All negative: sum their magnitudes and subtract the product.
            let all_negative = signed.iter().all(|(n, _)| *n);
            let inner = self.signed_sum(signed.into_iter().map(|(n, v)| (n && !all_negative, v)));
            let v = self.emit(Op::Mul(Operand::Const(c), inner));
            parts.push((fixed, all_negative, v));
        }
        for t in single {
            let negative = t.coefficient.is_negative();
            let v = match t.original {
                Some(e) => self.lower_signed(e, negative),
                None => self.lower_term(&t, negative),
            };
            parts.push((self.is_fixed_term(&t), negative, v));
        }
        // The fixed parts first (their partial sum is computed once), then positive parts
        // before negative ones, so a sum starts with an addition rather than a negation.
        parts.sort_by_key(|&(fixed, negative, _)| (!fixed, negative));
        self.signed_sum(parts.into_iter().map(|(_, negative, v)| (negative, v)))
    }

    /// The varying denominator base in the most terms, if two or more share one (the
    /// first such in the terms' order on a tie).
    fn most_shared_denominator(&self, terms: &[Term]) -> Option<(ExprId, usize)> {
        let mut counts: Vec<(ExprId, usize)> = Vec::new();
        for t in terms {
            for &(b, _) in &t.den {
                match counts.iter_mut().find(|(c, _)| *c == b) {
                    Some((_, n)) => *n += 1,
                    None => counts.push((b, 1)),
                }
            }
        }
        let mut best: Option<(ExprId, usize)> = None;
        for (b, n) in counts {
            if n >= 2 && best.is_none_or(|(_, m)| n > m) {
                best = Some((b, n));
            }
        }
        best
    }

    /// `±a ± b ± ...` from (negative, magnitude) pairs, positive ones first.
    fn signed_sum(&mut self, parts: impl Iterator<Item = (bool, Operand)>) -> Operand {
        let mut parts: Vec<(bool, Operand)> = parts.collect();
        parts.sort_by_key(|&(negative, _)| negative);
        let mut acc: Option<Operand> = None;
        for (negative, v) in parts {
            acc = Some(match (acc, negative) {
                (None, false) => v,
                (None, true) => self.emit(Op::Neg(v)),
                (Some(a), false) => self.emit(Op::Add(a, v)),
                (Some(a), true) => self.emit(Op::Sub(a, v)),
            });
        }
        acc.unwrap_or(Operand::Const(Number::ZERO))
    }

    /// The magnitude of a term's numeric coefficient, if it is one other than ±1 and the
    /// term has no fixed factor (a coefficient next to fixed factors is folded into
    /// their part, computed once, which is cheaper still).
    fn shared_coefficient(&self, t: &Term) -> Option<Number> {
        let c = t.coefficient.abs();
        let fixed_factor = t.factors.iter().any(|&f| self.is_fixed(f));
        (!(fixed_factor || c.is_one() && c.is_exact())).then_some(c)
    }

    fn lower_product(&mut self, factors: &[ExprId], abs: bool) -> Operand {
        let term = self.term_of_factors(factors);
        self.lower_term(&term, abs)
    }

    /// `c * a * b / (d * e)`, as (fixed part) * (varying numerator) / (varying
    /// denominator), with the fixed part `c * (fixed numerator) / (fixed denominator)`.
    fn lower_term(&mut self, term: &Term, abs: bool) -> Operand {
        let coefficient = term.coefficient;
        let (mut fixed_num, mut fixed_den, mut num, mut den) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for &f in &term.factors {
            let fixed = self.is_fixed(f);
            match *self.exprs.node(f) {
                Node::Pow(b, x) if self.exprs.as_number(x).is_some_and(Number::is_negative) => {
                    let n = self.exprs.as_number(x).unwrap_or(Number::MINUS_ONE).neg();
                    let v = self.lower_power_number(b, n);
                    if fixed { fixed_den.push(v) } else { den.push(v) }
                }
                _ => {
                    let v = self.lower(f);
                    if fixed { fixed_num.push(v) } else { num.push(v) }
                }
            }
        }
        // Reuse what is already computed: a quotient `a/b` of a numerator factor (the
        // quotient rule's (n/d)*d'/d next to q = n/d), one power of `b` at a time.
        for &(b, mut n) in &term.den {
            if n.as_integer().is_some() {
                let base = self.lower(b);
                while n.as_integer().is_some_and(|k| k >= 1) {
                    let Some(i) = num.iter().position(|&v| self.state.ops.contains_key(&Op::Div(v, base))) else {
                        break;
                    };
                    num[i] = self.state.ops[&Op::Div(num[i], base)];
                    n = n.sub(Number::ONE);
                }
            }
            if !n.is_zero() {
                den.push(self.lower_power_number(b, n));
            }
        }
        let mut negative = coefficient.is_negative() && !abs;
        let mut magnitude = coefficient.abs();
        // A negative coefficient other than -1 is multiplied in as it is: -3*x is one
        // multiplication, not a multiplication and a negation.
        if negative && !(magnitude.is_one() && magnitude.is_exact()) {
            magnitude = coefficient;
            negative = false;
        }
        let unit = magnitude.is_one() && magnitude.is_exact();
        if !unit {
            fixed_num.insert(0, Operand::Const(magnitude));
        }
        let mut fixed = (!fixed_num.is_empty()).then(|| self.product_of(&fixed_num));
        if !fixed_den.is_empty() {
            let d = self.product_of(&fixed_den);
            fixed = Some(self.emit(Op::Div(fixed.unwrap_or(Operand::Const(Number::ONE)), d)));
        }
        let d = (!den.is_empty()).then(|| self.product_of(&den));
        self.reuse_products(&mut num);
        if let Some(f) = fixed.filter(|_| negative && (!num.is_empty() || d.is_some())) {
            // -(c x) as (-c) x: the negation is of the fixed part, computed once, not at
            // every step (and exact, so the value is the same bits).
            fixed = Some(self.emit(Op::Neg(f)));
            negative = false;
        }
        let mut acc = fixed;
        for v in num {
            acc = Some(match acc {
                None => v,
                Some(a) => self.emit(Op::Mul(a, v)),
            });
        }
        if let Some(d) = d {
            acc = Some(self.emit(Op::Div(acc.unwrap_or(Operand::Const(Number::ONE)), d)));
        }
        let acc = acc.unwrap_or(Operand::Const(Number::ONE));
        if negative { self.emit(Op::Neg(acc)) } else { acc }
    }

    /// Replaces two operands whose product is already computed by that product, while
    /// there are such pairs.
    fn reuse_products(&self, operands: &mut Vec<Operand>) {
        'again: loop {
            for i in 0..operands.len() {
                for j in i + 1..operands.len() {
                    let (a, b) = (operands[i], operands[j]);
                    let op = if key(b) < key(a) { Op::Mul(b, a) } else { Op::Mul(a, b) };
                    if let Some(&done) = self.state.ops.get(&op) {
                        operands[i] = done;
                        operands.remove(j);
                        continue 'again;
                    }
                }
            }
            return;
        }
    }

    fn product_of(&mut self, operands: &[Operand]) -> Operand {
        let mut acc = operands[0];
        for &o in &operands[1..] {
            acc = self.emit(Op::Mul(acc, o));
        }
        acc
    }

    fn lower_power(&mut self, b: ExprId, x: ExprId) -> Operand {
        match self.exprs.as_number(x) {
            Some(n) if n.is_negative() => {
                let den = self.lower_power_number(b, n.neg());
                self.emit(Op::Div(Operand::Const(Number::ONE), den))
            }
            Some(n) => self.lower_power_number(b, n),
            None => {
                let b = self.lower(b);
                let x = self.lower(x);
                self.emit(Op::Powf(b, x))
            }
        }
    }

    /// `b^n` for a positive number `n`.
    fn lower_power_number(&mut self, b: ExprId, n: Number) -> Operand {
        if let Some(k) = n.as_integer().filter(|&k| k <= 64) {
            let base = self.lower(b);
            return self.power_by_squaring(base, k as u32);
        }
        if let Number::Rational(k, 2) = n
            && k <= 64
        {
            let base = self.lower(b);
            let root = self.emit(Op::Sqrt(base));
            return self.power_by_squaring(root, k as u32);
        }
        let base = self.lower(b);
        self.emit(Op::Powf(base, Operand::Const(n)))
    }

    /// `base^k` with `k >= 1` by repeated squaring: x^2 = x*x, x^3 = x^2*x, x^4 = x^2*x^2.
    fn power_by_squaring(&mut self, base: Operand, k: u32) -> Operand {
        if k == 1 {
            return base;
        }
        let half = self.power_by_squaring(base, k / 2);
        let square = self.emit(Op::Mul(half, half));
        if k % 2 == 1 { self.emit(Op::Mul(square, base)) } else { square }
    }
}

/// A term of a sum being lowered: `coefficient * factors / den`, the varying negative
/// powers split out (`den` holds their bases and positive exponents) so that terms can
/// share one division; `original` is the term's node while it is unchanged.
#[derive(Clone, Debug)]
struct Term {
    coefficient: Number,
    factors: Vec<ExprId>,
    den: Vec<(ExprId, Number)>,
    original: Option<ExprId>,
}

/// The value of an operation on constants (exact where the operation is).
fn fold(op: Op) -> Option<Number> {
    let c = |o: Operand| match o {
        Operand::Const(n) => Some(n),
        _ => None,
    };
    let float = |v: f64| Number::Float(v);
    Some(match op {
        Op::Add(a, b) => c(a)?.add(c(b)?),
        Op::Sub(a, b) => c(a)?.sub(c(b)?),
        Op::Mul(a, b) => c(a)?.mul(c(b)?),
        Op::Div(a, b) => c(a)?.div(c(b)?),
        Op::Neg(a) => c(a)?.neg(),
        Op::Sqrt(a) => float(c(a)?.to_f64().sqrt()),
        Op::Powf(a, b) => float(c(a)?.to_f64().powf(c(b)?.to_f64())),
        Op::Call(f, a) => float(f.eval(c(a)?.to_f64())),
    })
}

impl Exprs {
    /// The straight-line program computing `roots`.
    pub fn program(&self, roots: &[ExprId]) -> Program {
        Program::build(self, roots)
    }
}
