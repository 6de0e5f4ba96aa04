//! Straight-line programs: what lowering ([`Builder`](super::Builder)) makes of
//! expressions, what code generation emits and what the interpreter runs. Each
//! instruction is one machine-level operation (`+ - * /`, negation, square root, a
//! call) on constants, symbols (states, inputs, parameters) and earlier results.

use super::expr::{Func, SymbolId};
use super::number::Number;
use rustc_hash::FxHashMap as HashMap;

/// An operand: a constant, a symbol (state, input, parameter), or an earlier result.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Operand {
    /// A constant.
    Const(Number),
    /// A symbol's value.
    Symbol(SymbolId),
    /// The result of instruction `i`.
    Temp(u32),
}

/// One instruction of a [`Program`]: a machine-level operation on operands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Op {
    /// `a + b`
    Add(Operand, Operand),
    /// `a - b`
    Sub(Operand, Operand),
    /// `a * b`
    Mul(Operand, Operand),
    /// `a / b`
    Div(Operand, Operand),
    /// `-a`
    Neg(Operand),
    /// `sqrt(a)`
    Sqrt(Operand),
    /// `a^b` for a non-integer, non-half exponent.
    Powf(Operand, Operand),
    /// A function of the model language at `a`.
    Call(Func, Operand),
}

impl Op {
    /// The operands, in order.
    pub fn operands(&self) -> Vec<Operand> {
        match *self {
            Op::Add(a, b) | Op::Sub(a, b) | Op::Mul(a, b) | Op::Div(a, b) | Op::Powf(a, b) => vec![a, b],
            Op::Neg(a) | Op::Sqrt(a) | Op::Call(_, a) => vec![a],
        }
    }

    /// The same operation on operands mapped by `f`.
    pub fn map_operands(self, mut f: impl FnMut(Operand) -> Operand) -> Op {
        match self {
            Op::Add(a, b) => Op::Add(f(a), f(b)),
            Op::Sub(a, b) => Op::Sub(f(a), f(b)),
            Op::Mul(a, b) => Op::Mul(f(a), f(b)),
            Op::Div(a, b) => Op::Div(f(a), f(b)),
            Op::Powf(a, b) => Op::Powf(f(a), f(b)),
            Op::Neg(a) => Op::Neg(f(a)),
            Op::Sqrt(a) => Op::Sqrt(f(a)),
            Op::Call(func, a) => Op::Call(func, f(a)),
        }
    }
}

/// Whether `o` is fixed when the `invariant` symbols are: a constant, such a symbol, or a
/// temporary that `fixed` (the earlier instructions' verdicts) marks.
fn fixed_operand(o: Operand, invariant: &impl Fn(SymbolId) -> bool, fixed: &[bool]) -> bool {
    match o {
        Operand::Const(_) => true,
        Operand::Symbol(s) => invariant(s),
        Operand::Temp(t) => fixed[t as usize],
    }
}

/// A straight-line program: `instructions[i]` computes temporary `i` from symbols,
/// constants and earlier temporaries; `outputs` are the roots it was built for.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Program {
    /// The instructions; the result of `instructions[i]` is [`Operand::Temp`] `i`.
    pub instructions: Vec<Op>,
    /// The values the program computes, one per root.
    pub outputs: Vec<Operand>,
}

impl Program {
    /// The first constant, in the instructions or the outputs, that is not a finite f64.
    pub fn non_finite_constant(&self) -> Option<f64> {
        let operands = self.instructions.iter().flat_map(Op::operands).chain(self.outputs.iter().copied());
        operands
            .filter_map(|o| if let Operand::Const(n) = o { Some(n.to_f64()) } else { None })
            .find(|v| !v.is_finite())
    }

    /// Which instructions depend only on constants and on the symbols `invariant` accepts
    /// (the parameters): those can be computed once, when the parameters are set, rather
    /// than at every step.
    pub fn invariant_instructions(&self, invariant: impl Fn(SymbolId) -> bool) -> Vec<bool> {
        let mut out: Vec<bool> = Vec::with_capacity(self.instructions.len());
        for op in &self.instructions {
            let fixed = op.operands().into_iter().all(|o| fixed_operand(o, &invariant, &out));
            out.push(fixed);
        }
        out
    }

    /// How many operations depend on a symbol `invariant` does not accept: what a step
    /// computes when the invariant part is computed once.
    pub fn varying_operation_count(&self, invariant: impl Fn(SymbolId) -> bool) -> usize {
        self.invariant_instructions(invariant).iter().filter(|fixed| !**fixed).count()
    }

    /// The number of operations (each instruction is one).
    pub fn operation_count(&self) -> usize {
        self.instructions.len()
    }

    /// Counts by kind: (add/sub, mul, div, neg, sqrt, powf, calls).
    pub fn operation_counts(&self) -> OperationCounts {
        let mut c = OperationCounts::default();
        for op in &self.instructions {
            match op {
                Op::Add(..) | Op::Sub(..) => c.add += 1,
                Op::Mul(..) => c.mul += 1,
                Op::Div(..) => c.div += 1,
                Op::Neg(..) => c.neg += 1,
                Op::Sqrt(..) => c.sqrt += 1,
                Op::Powf(..) => c.powf += 1,
                Op::Call(..) => c.call += 1,
            }
        }
        c
    }

    /// Evaluates the program; `symbols[i]` is the value of symbol `i`. `temps` is scratch
    /// space (reused across calls, so repeated evaluation does not allocate once warm).
    pub fn eval_into(&self, symbols: &[f64], temps: &mut Vec<f64>, outputs: &mut [f64]) {
        temps.clear();
        let get = |temps: &Vec<f64>, o: Operand| match o {
            Operand::Const(n) => n.to_f64(),
            Operand::Symbol(s) => symbols.get(s.0 as usize).copied().unwrap_or(f64::NAN),
            Operand::Temp(i) => temps[i as usize],
        };
        for op in &self.instructions {
            let v = match *op {
                Op::Add(a, b) => get(temps, a) + get(temps, b),
                Op::Sub(a, b) => get(temps, a) - get(temps, b),
                Op::Mul(a, b) => get(temps, a) * get(temps, b),
                Op::Div(a, b) => get(temps, a) / get(temps, b),
                Op::Neg(a) => -get(temps, a),
                Op::Sqrt(a) => get(temps, a).sqrt(),
                Op::Powf(a, b) => libm::pow(get(temps, a), get(temps, b)),
                Op::Call(f, a) => f.eval(get(temps, a)),
            };
            temps.push(v);
        }
        for (out, &o) in outputs.iter_mut().zip(&self.outputs) {
            *out = get(temps, o);
        }
    }

    /// The same values with shared divisors turned into reciprocals: a division costs
    /// several multiplications (13 to 20 cycles against 3 to 4 on x86-64, 14 against 1 on
    /// the Cortex-M4F), so `a/d`, `b/d`, `c/d` become `r = 1/d`, `a*r`, `b*r`, `c*r`. Done
    /// for a divisor that varies when two or more varying divisions share it (one
    /// operation more per step, the rest as many as before), for one the `invariant`
    /// symbols alone fix whenever a varying division uses it (its reciprocal is computed
    /// when they are set, so a step does the same count), and for a constant always (the
    /// reciprocal is exact at build time, rounded once). Each result is within a rounding
    /// of the quotient it replaces. Returns the program and where each old instruction's
    /// value now is (`map[i]`).
    pub fn with_reciprocals(&self, invariant: impl Fn(SymbolId) -> bool) -> (Program, Vec<u32>) {
        let fixed = self.invariant_instructions(&invariant);
        let is_fixed = |o: Operand| fixed_operand(o, &invariant, &fixed);
        // Varying divisions by each non-constant divisor.
        let mut uses: HashMap<Operand, usize> = HashMap::default();
        for (i, op) in self.instructions.iter().enumerate() {
            if let Op::Div(a, d) = *op
                && !fixed[i]
                && !matches!(d, Operand::Const(_))
                && a != Operand::Const(Number::ONE)
            {
                *uses.entry(d).or_default() += 1;
            }
        }
        let chosen = |d: &Operand| uses.get(d).is_some_and(|&n| if is_fixed(*d) { n >= 1 } else { n >= 2 });
        let mut out = Program::default();
        let mut map: Vec<u32> = Vec::with_capacity(self.instructions.len());
        let mut reciprocal: HashMap<Operand, Operand> = HashMap::default();
        let remap = |map: &[u32], o: Operand| match o {
            Operand::Temp(t) => Operand::Temp(map[t as usize]),
            o => o,
        };
        // Appends `op`, returning its index.
        let push = |out: &mut Program, op: Op| {
            out.instructions.push(op);
            out.instructions.len() as u32 - 1
        };
        // Symbols first: their reciprocals come before everything.
        let mut symbols: Vec<Operand> = uses.keys().copied().filter(|d| matches!(d, Operand::Symbol(_))).collect();
        symbols.sort_by_key(|d| key(*d));
        for d in symbols.into_iter().filter(chosen) {
            let r = push(&mut out, Op::Div(Operand::Const(Number::ONE), d));
            reciprocal.insert(d, Operand::Temp(r));
        }
        for (i, op) in self.instructions.iter().enumerate() {
            if let Op::Div(Operand::Const(one), d) = *op
                && let Some(&Operand::Temp(r)) = reciprocal.get(&d).filter(|_| one == Number::ONE)
            {
                map.push(r);
                continue;
            }
            let op = match *op {
                Op::Div(a, Operand::Const(c)) if !c.is_zero() => Op::Mul(remap(&map, a), Operand::Const(c.recip())),
                Op::Div(a, d) if reciprocal.contains_key(&d) && a != Operand::Const(Number::ONE) => {
                    Op::Mul(remap(&map, a), reciprocal[&d])
                }
                other => other.map_operands(|o| remap(&map, o)),
            };
            let new = push(&mut out, op);
            map.push(new);
            let old = Operand::Temp(i as u32);
            if chosen(&old) {
                // A later `1/d` of the program's own is this one.
                let r = push(&mut out, Op::Div(Operand::Const(Number::ONE), Operand::Temp(new)));
                reciprocal.insert(old, Operand::Temp(r));
            }
        }
        out.outputs = self.outputs.iter().map(|&o| remap(&map, o)).collect();
        (out, map)
    }

    /// Evaluates the program into a new vector of outputs.
    pub fn eval(&self, symbols: &[f64]) -> Vec<f64> {
        let mut outputs = vec![0.0; self.outputs.len()];
        self.eval_into(symbols, &mut Vec::with_capacity(self.instructions.len()), &mut outputs);
        outputs
    }
}

/// A program's operations by kind ([`Program::operation_counts`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct OperationCounts {
    /// Additions and subtractions.
    pub add: usize,
    /// Multiplications.
    pub mul: usize,
    /// Divisions.
    pub div: usize,
    /// Negations.
    pub neg: usize,
    /// Square roots.
    pub sqrt: usize,
    /// Other powers ([`Op::Powf`]).
    pub powf: usize,
    /// Function calls.
    pub call: usize,
}

/// A sort key for operands, for the canonical order of commutative operations.
pub(super) fn key(o: Operand) -> (u8, u64) {
    match o {
        Operand::Const(n) => (0, n.to_f64().to_bits()),
        Operand::Symbol(s) => (1, s.0 as u64),
        Operand::Temp(t) => (2, t as u64),
    }
}
