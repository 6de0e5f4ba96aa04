//! A fast interpreter for straight-line programs: a [`Program`] compiled once into
//! register form.
//!
//! [`Program::eval_into`] matches on every operand of every instruction (is it a
//! constant, a symbol or a temporary?) and converts exact constants to `f64` each time.
//! A [`Tape`] does that work once. It lays out one `f64` register file,
//!
//! ```text
//! registers = [constants ... | symbols 0..S ... | temporaries 0..T ...]
//! ```
//!
//! and turns instruction `i` into `(opcode, dst = temp_base + i, a, b)`, indices into
//! it. Evaluation is then a loop of loads, one arithmetic operation and a store.
//!
//! A tape also splits the instructions in two: those that depend only on constants and
//! on the symbols the caller calls invariant (the parameters), and the rest. The first
//! part runs when the parameters change ([`Tape::run_invariant`]), the second at every
//! evaluation ([`Tape::run`]), as the generated code hoists parameter-only work into
//! `new`/`set_params`.
//!
//! Invariant: a tape computes, for every output, the same `f64` bit for bit as
//! [`Program::eval_into`] on the same symbol values. Each instruction is the same IEEE
//! operation on the same operand values (constants are converted with
//! [`Number::to_f64`], functions go through [`Func::eval`]); the split only moves
//! instructions whose operands are all computed before them, so nothing is reordered
//! within an expression.

use super::expr::{Func, SymbolId};
use super::number::Number;
use super::program::{Op, Operand, Program};

/// A [`Program`] in register form (see the module doc).
#[derive(Clone, Debug, PartialEq)]
pub struct Tape {
    /// The instructions that depend only on constants and invariant symbols, in program
    /// order.
    invariant: Vec<Instruction>,
    /// The others, in program order.
    varying: Vec<Instruction>,
    /// A fresh register file: the constants in place, every symbol and temporary NaN.
    initial: Vec<f64>,
    symbol_base: usize,
    symbols: usize,
    /// The register each program output is read from.
    outputs: Vec<u32>,
}

/// One instruction: `registers[dst] = opcode(registers[a], registers[b])` (unary
/// operations ignore `b`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Instruction {
    opcode: Opcode,
    dst: u32,
    a: u32,
    b: u32,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Opcode {
    Add,
    Sub,
    Mul,
    Div,
    Neg,
    Sqrt,
    Powf,
    Sin,
    Cos,
    Tan,
    Exp,
    Ln,
    Sinh,
    Cosh,
    Tanh,
    Atan,
    Abs,
    Sign,
}

impl Opcode {
    fn call(f: Func) -> Opcode {
        match f {
            Func::Sin => Opcode::Sin,
            Func::Cos => Opcode::Cos,
            Func::Tan => Opcode::Tan,
            Func::Exp => Opcode::Exp,
            Func::Ln => Opcode::Ln,
            Func::Sinh => Opcode::Sinh,
            Func::Cosh => Opcode::Cosh,
            Func::Tanh => Opcode::Tanh,
            Func::Atan => Opcode::Atan,
            Func::Abs => Opcode::Abs,
            Func::Sign => Opcode::Sign,
        }
    }
}

impl Tape {
    /// The tape of `program`, with every symbol varying: [`Tape::run`] does all the work.
    pub fn new(program: &Program) -> Tape {
        Tape::with_invariant(program, |_| false)
    }

    /// The tape of `program`, with the instructions that depend only on constants and on
    /// the symbols `invariant` accepts set apart for [`Tape::run_invariant`].
    pub fn with_invariant(program: &Program, invariant: impl Fn(SymbolId) -> bool) -> Tape {
        // The layout: constants (each distinct value once, by its bits, so -0.0 and 0.0
        // stay apart and NaN finds itself), then one register per symbol id up to the
        // largest the program reads, then one per instruction.
        let mut initial: Vec<f64> = Vec::new();
        let mut constant = |n: Number| -> u32 {
            let v = n.to_f64();
            let at = initial.iter().position(|c| c.to_bits() == v.to_bits()).unwrap_or_else(|| {
                initial.push(v);
                initial.len() - 1
            });
            at as u32
        };
        let mut symbol_count = 0usize;
        let mut visit = |o: Operand| {
            if let Operand::Symbol(s) = o {
                symbol_count = symbol_count.max(s.0 as usize + 1);
            }
        };
        for op in &program.instructions {
            op.operands().into_iter().for_each(&mut visit);
        }
        program.outputs.iter().copied().for_each(&mut visit);

        // Give every constant its register before the symbols' base is fixed.
        for op in &program.instructions {
            for o in op.operands() {
                if let Operand::Const(n) = o {
                    constant(n);
                }
            }
        }
        for &o in &program.outputs {
            if let Operand::Const(n) = o {
                constant(n);
            }
        }
        let symbol_base = initial.len();
        let temp_base = symbol_base + symbol_count;
        let register = |initial: &[f64], o: Operand| -> u32 {
            match o {
                Operand::Const(n) => {
                    let v = n.to_f64();
                    initial.iter().position(|c| c.to_bits() == v.to_bits()).unwrap_or(0) as u32
                }
                Operand::Symbol(s) => (symbol_base + s.0 as usize) as u32,
                Operand::Temp(t) => (temp_base + t as usize) as u32,
            }
        };

        let fixed = program.invariant_instructions(&invariant);
        let (mut invariant_code, mut varying_code) = (Vec::new(), Vec::new());
        for (i, op) in program.instructions.iter().enumerate() {
            let (opcode, a, b) = match *op {
                Op::Add(a, b) => (Opcode::Add, a, b),
                Op::Sub(a, b) => (Opcode::Sub, a, b),
                Op::Mul(a, b) => (Opcode::Mul, a, b),
                Op::Div(a, b) => (Opcode::Div, a, b),
                Op::Powf(a, b) => (Opcode::Powf, a, b),
                Op::Neg(a) => (Opcode::Neg, a, a),
                Op::Sqrt(a) => (Opcode::Sqrt, a, a),
                Op::Call(f, a) => (Opcode::call(f), a, a),
            };
            let instruction =
                Instruction { opcode, dst: (temp_base + i) as u32, a: register(&initial, a), b: register(&initial, b) };
            if fixed[i] { invariant_code.push(instruction) } else { varying_code.push(instruction) }
        }
        let outputs = program.outputs.iter().map(|&o| register(&initial, o)).collect();
        // Symbols and temporaries start as NaN: a symbol the caller never sets reads as
        // NaN, as it does in `Program::eval_into` when `symbols` is too short. A small
        // file is padded to `SMALL` registers, so that `execute_small` can index it with
        // a `u8` and no bounds check.
        let used = temp_base + program.instructions.len();
        initial.resize(if used <= SMALL { SMALL } else { used }, f64::NAN);
        Tape { invariant: invariant_code, varying: varying_code, initial, symbol_base, symbols: symbol_count, outputs }
    }

    /// A fresh register file for this tape: constants in place, symbols and temporaries
    /// NaN. Set the symbols, then [`run_invariant`](Self::run_invariant) once and
    /// [`run`](Self::run) per evaluation (or [`eval`](Self::eval) for both).
    pub fn registers(&self) -> Vec<f64> {
        self.initial.clone()
    }

    /// The register that holds symbol `s`, or `None` if the program does not read it.
    pub fn symbol_register(&self, s: SymbolId) -> Option<usize> {
        ((s.0 as usize) < self.symbols).then(|| self.symbol_base + s.0 as usize)
    }

    /// Writes `symbols[i]` into symbol `i`'s register, for every symbol the program reads
    /// (those beyond `symbols` become NaN, as in [`Program::eval_into`]).
    pub fn set_symbols(&self, registers: &mut [f64], symbols: &[f64]) {
        let slots = &mut registers[self.symbol_base..self.symbol_base + self.symbols];
        for (i, slot) in slots.iter_mut().enumerate() {
            *slot = symbols.get(i).copied().unwrap_or(f64::NAN);
        }
    }

    /// The instructions that depend only on constants and invariant symbols: run them
    /// after setting (or changing) those symbols.
    pub fn run_invariant(&self, registers: &mut [f64]) {
        run_code(&self.invariant, registers);
    }

    /// The instructions that depend on the varying symbols: run them per evaluation.
    #[inline]
    pub fn run(&self, registers: &mut [f64]) {
        run_code(&self.varying, registers);
    }

    /// [`run`](Self::run) on `L` register files at once, interleaved register by register
    /// (`registers[r][lane]`, made with [`lanes`](Self::lanes)): one dispatch per
    /// instruction for all the lanes, whose dependency chains are independent and so
    /// overlap. Each lane computes, bit for bit, what `run` computes on its own file.
    #[inline]
    pub fn run_lanes<const L: usize>(&self, registers: &mut [[f64; L]]) {
        // A small file is indexed by `u8`, without bounds checks (as in `run_code`).
        if let Ok(r) = <&mut [[f64; L]; SMALL]>::try_from(&mut *registers) {
            for ins in &self.varying {
                apply_lanes(ins.opcode, r, ins.dst as u8 as usize, ins.a as u8 as usize, ins.b as u8 as usize);
            }
            return;
        }
        for ins in &self.varying {
            apply_lanes(ins.opcode, registers, ins.dst as usize, ins.a as usize, ins.b as usize);
        }
    }

    /// `L` copies of `registers` (a file set up for this tape), interleaved for
    /// [`run_lanes`](Self::run_lanes).
    pub fn lanes<const L: usize>(registers: &[f64]) -> Vec<[f64; L]> {
        registers.iter().map(|&v| [v; L]).collect()
    }

    /// Both parts, in order.
    pub fn eval(&self, registers: &mut [f64]) {
        self.run_invariant(registers);
        self.run(registers);
    }

    /// Output `i`'s value after a run.
    #[inline]
    pub fn output(&self, registers: &[f64], i: usize) -> f64 {
        registers[self.outputs[i] as usize]
    }

    /// The registers of the outputs, in order (for callers that read them in a loop).
    pub fn output_registers(&self) -> &[u32] {
        &self.outputs
    }

    /// Copies the outputs after a run.
    pub fn outputs_into(&self, registers: &[f64], outputs: &mut [f64]) {
        for (out, &r) in outputs.iter_mut().zip(&self.outputs) {
            *out = registers[r as usize];
        }
    }

    /// What [`Program::eval_into`] does, with the same arguments' meaning: `registers`
    /// is scratch space (made from [`registers`](Self::registers) if it is too short).
    pub fn eval_into(&self, symbols: &[f64], registers: &mut Vec<f64>, outputs: &mut [f64]) {
        if registers.len() != self.initial.len() {
            *registers = self.registers();
        }
        self.set_symbols(registers, symbols);
        self.eval(registers);
        self.outputs_into(registers, outputs);
    }

    /// The length of the register file (a small one is padded to 256 registers).
    pub fn register_count(&self) -> usize {
        self.initial.len()
    }

    /// How many instructions [`run`](Self::run) executes (the rest are invariant).
    pub fn varying_count(&self) -> usize {
        self.varying.len()
    }

    /// How many instructions [`run_invariant`](Self::run_invariant) executes.
    pub fn invariant_count(&self) -> usize {
        self.invariant.len()
    }
}

/// Register files of at most this many registers are evaluated without bounds checks.
const SMALL: usize = 256;

#[inline]
fn run_code(code: &[Instruction], r: &mut [f64]) {
    if r.len() == SMALL
        && let Ok(small) = <&mut [f64; SMALL]>::try_from(&mut *r)
    {
        return execute_small(code, small);
    }
    execute(code, r);
}

/// [`execute`] on a file of exactly [`SMALL`] registers, which every index of a tape
/// whose file was padded to it is below: indexing by `u8` needs no bounds check (the
/// casts drop no bits).
fn execute_small(code: &[Instruction], r: &mut [f64; SMALL]) {
    for ins in code {
        let a = r[ins.a as u8 as usize];
        let b = r[ins.b as u8 as usize];
        r[ins.dst as u8 as usize] = apply(ins.opcode, a, b);
    }
}

/// The evaluation loop: one load of each operand, one operation, one store.
fn execute(code: &[Instruction], r: &mut [f64]) {
    for ins in code {
        let a = r[ins.a as usize];
        let b = r[ins.b as usize];
        r[ins.dst as usize] = apply(ins.opcode, a, b);
    }
}

#[inline(always)]
fn apply(opcode: Opcode, a: f64, b: f64) -> f64 {
    {
        match opcode {
            Opcode::Add => a + b,
            Opcode::Sub => a - b,
            Opcode::Mul => a * b,
            Opcode::Div => a / b,
            Opcode::Neg => -a,
            Opcode::Sqrt => a.sqrt(),
            Opcode::Powf => libm::pow(a, b),
            Opcode::Sin => Func::Sin.eval(a),
            Opcode::Cos => Func::Cos.eval(a),
            Opcode::Tan => Func::Tan.eval(a),
            Opcode::Exp => Func::Exp.eval(a),
            Opcode::Ln => Func::Ln.eval(a),
            Opcode::Sinh => Func::Sinh.eval(a),
            Opcode::Cosh => Func::Cosh.eval(a),
            Opcode::Tanh => Func::Tanh.eval(a),
            Opcode::Atan => Func::Atan.eval(a),
            Opcode::Abs => Func::Abs.eval(a),
            Opcode::Sign => Func::Sign.eval(a),
        }
    }
}

/// [`apply`] on every lane, `r[dst] = opcode(r[a], r[b])`, the operation chosen once and
/// the result written in place. (Plain loops: a closure per lane, `array::from_fn` or
/// `for_each`, was not always inlined and put the operands on the stack.)
#[inline(always)]
fn apply_lanes<const L: usize>(opcode: Opcode, r: &mut [[f64; L]], dst: usize, a: usize, b: usize) {
    let (x, y) = (r[a], r[b]);
    let out = &mut r[dst];
    match opcode {
        Opcode::Add => {
            for l in 0..L {
                out[l] = x[l] + y[l];
            }
        }
        Opcode::Sub => {
            for l in 0..L {
                out[l] = x[l] - y[l];
            }
        }
        Opcode::Mul => {
            for l in 0..L {
                out[l] = x[l] * y[l];
            }
        }
        Opcode::Div => {
            for l in 0..L {
                out[l] = x[l] / y[l];
            }
        }
        Opcode::Neg => {
            for l in 0..L {
                out[l] = -x[l];
            }
        }
        Opcode::Sin => {
            for l in 0..L {
                out[l] = libm::sin(x[l]);
            }
        }
        Opcode::Cos => {
            for l in 0..L {
                out[l] = libm::cos(x[l]);
            }
        }
        other => {
            for l in 0..L {
                out[l] = apply(other, x[l], y[l]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::parse_expression;
    use crate::sym::Exprs;

    fn program(texts: &[&str]) -> (Exprs, Program) {
        let mut ex = Exprs::new();
        for name in ["x", "y", "p"] {
            ex.symbol(name);
        }
        let roots: Vec<_> = texts.iter().map(|t| parse_expression(&mut ex, t).unwrap()).collect();
        let p = ex.program(&roots);
        (ex, p)
    }

    #[track_caller]
    fn check_same(texts: &[&str], symbols: &[f64]) {
        let (_, p) = program(texts);
        let mut expected = vec![0.0; texts.len()];
        p.eval_into(symbols, &mut Vec::new(), &mut expected);
        let mut got = vec![0.0; texts.len()];
        Tape::new(&p).eval_into(symbols, &mut Vec::new(), &mut got);
        for (e, g) in expected.iter().zip(&got) {
            assert_eq!(e.to_bits(), g.to_bits(), "{texts:?} at {symbols:?}: {e} vs {g}");
        }
        // With the parameter `p` (symbol 2) invariant, run in two parts.
        let tape = Tape::with_invariant(&p, |s| s.0 == 2);
        let mut r = tape.registers();
        tape.set_symbols(&mut r, symbols);
        tape.run_invariant(&mut r);
        tape.run(&mut r);
        for (i, e) in expected.iter().enumerate() {
            assert_eq!(e.to_bits(), tape.output(&r, i).to_bits(), "{texts:?} output {i}");
        }
        // Three lanes, each with its own symbols (every symbol varying): each gives the
        // bits a tape of its own gives.
        let tape = Tape::new(&p);
        let values = |lane: usize| -> Vec<f64> { symbols.iter().map(|v| v * (1.0 - 0.5 * lane as f64)).collect() };
        let mut lanes = Tape::lanes::<3>(&tape.registers());
        for lane in 0..3 {
            let mut one = tape.registers();
            tape.set_symbols(&mut one, &values(lane));
            for (reg, v) in one.iter().enumerate() {
                lanes[reg][lane] = *v;
            }
        }
        tape.run_lanes(&mut lanes);
        for lane in 0..3 {
            let mut alone = vec![0.0; texts.len()];
            tape.eval_into(&values(lane), &mut Vec::new(), &mut alone);
            for (i, e) in alone.iter().enumerate() {
                let got = lanes[tape.output_registers()[i] as usize][lane];
                assert_eq!(e.to_bits(), got.to_bits(), "{texts:?} output {i}, lane {lane}");
            }
        }
    }

    #[test]
    fn every_operation_matches_the_program() {
        let at = [0.3, -1.7, 2.5];
        check_same(&["x + y", "x - y", "x*y", "x/y", "-x", "sqrt(p)", "p^x", "p^(1/3)"], &at);
        check_same(&["sin(x)", "cos(x)", "tan(x)", "exp(x)", "ln(p)", "sinh(y)", "cosh(y)", "tanh(y)", "atan(y)"], &at);
        check_same(&["x^2", "x^5", "y^(-3)", "p^(3/2)", "2/3*x + 0.1*y - 7"], &at);
        check_same(&["4", "x", "p*p/(x+p)", "sin(x+y)*p/(2*p) - p^2*y"], &at);
        check_same(&["ln(x - 10)", "1/(y + 1.7)", "sqrt(y)"], &at);
    }

    #[test]
    fn a_large_program_takes_the_checked_loop_and_matches_too() {
        let big: Vec<String> = (1..150).map(|k| format!("sin(x + {k})*y^{}", k % 7 + 1)).collect();
        let text = big.join(" + ");
        let (_, p) = program(&[&text]);
        assert!(Tape::new(&p).register_count() > SMALL, "{}", Tape::new(&p).register_count());
        check_same(&[&text, "x*y"], &[0.3, -1.7, 2.5]);
        let (_, small) = program(&["x*y"]);
        assert_eq!(Tape::new(&small).register_count(), SMALL);
    }

    #[test]
    fn missing_symbols_read_as_nan() {
        check_same(&["x + y + p"], &[1.0]);
        check_same(&["x + y + p"], &[]);
    }

    #[test]
    fn invariant_work_is_set_apart() {
        let (_, p) = program(&["x*p^2 + sin(p)/3"]);
        let tape = Tape::with_invariant(&p, |s| s.0 == 2);
        assert!(tape.invariant_count() >= 2, "{tape:?}");
        assert_eq!(tape.invariant_count() + tape.varying_count(), p.operation_count());
        let mut r = tape.registers();
        for x in [2.0, 4.0] {
            // Only the varying part runs again when x changes.
            tape.set_symbols(&mut r, &[x, 0.0, 3.0]);
            if x == 2.0 {
                tape.run_invariant(&mut r);
            }
            tape.run(&mut r);
            assert_eq!(tape.output(&r, 0).to_bits(), p.eval(&[x, 0.0, 3.0])[0].to_bits());
        }
    }

    /// Every program the example models lower to (dynamics, outputs, Lie derivatives,
    /// each controller's step), at states scattered around the operating point and the
    /// default parameters: the tape and `Program::eval_into` agree bit for bit.
    #[test]
    fn the_example_models_programs_match_bit_for_bit() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples");
        let mut paths: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "lie"))
            .collect();
        paths.sort();
        assert!(paths.len() >= 5, "{paths:?}");
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut random = move || {
            // xorshift64: deterministic, so a failure reproduces.
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 4.0 - 2.0
        };
        let mut checked = 0;
        for path in paths {
            let file = crate::source::SourceFile::read(&path).unwrap();
            let compiled = crate::compile(&file, &Default::default()).unwrap_or_else(|_| panic!("{path:?} compiles"));
            let model = &compiled.analyzed.model;
            let ir = &compiled.ir;
            let mut programs = vec![&ir.dynamics, &ir.output, &ir.lie];
            programs.extend(&ir.dynamics_with_disturbances);
            programs.extend(ir.controllers.iter().map(|c| &c.program));
            let params: Vec<usize> = model.params.iter().map(|p| p.symbol.0 as usize).collect();
            for program in programs {
                let tape = Tape::with_invariant(program, |s| params.contains(&(s.0 as usize)));
                let mut registers = tape.registers();
                for _ in 0..50 {
                    let mut symbols = model.default_symbol_values();
                    for (i, v) in symbols.iter_mut().enumerate() {
                        if !params.contains(&i) {
                            *v = random();
                        }
                    }
                    let mut expected = vec![0.0; program.outputs.len()];
                    program.eval_into(&symbols, &mut Vec::new(), &mut expected);
                    tape.set_symbols(&mut registers, &symbols);
                    tape.run_invariant(&mut registers);
                    tape.run(&mut registers);
                    for (i, e) in expected.iter().enumerate() {
                        let got = tape.output(&registers, i);
                        assert_eq!(e.to_bits(), got.to_bits(), "{path:?}: output {i}: {e:e} vs {got:e}");
                    }
                    checked += 1;
                }
            }
        }
        assert!(checked > 500, "{checked}");
    }
}
