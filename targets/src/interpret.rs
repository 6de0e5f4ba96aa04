//! The desktop interpreter of a compiled model's controllers: the same straight-line
//! program the generated code runs, evaluated by `dsl`'s interpreter, finished by the
//! same `liectl_runtime::control` functions. What `model!` generates and what this
//! computes agree to rounding (tested to 1e-12).
//!
//! The program runs as a [`Tape`] (register form), with the parameter-only work done
//! when a parameter changes rather than at every step, as the generated `set_params`
//! does; the tape gives bit for bit what `Program::eval_into` gives.

use liectl_dsl::Compiled;
use liectl_dsl::ir::{ControllerIr, Finish, StepOutputs};
use liectl_dsl::sym::{SymbolId, Tape};
use liectl_runtime::control::{self, Decoupling, Gains, InternalStates, LawState, StepValues};
use liectl_runtime::{Limits, Status, Telemetry};
use std::array::from_fn;

/// One controller block of a model, run without compiling anything.
#[derive(Clone, Debug)]
pub struct Interpreted {
    ir: ControllerIr,
    /// `ir.finish` and the least reciprocal condition number, converted to `f64` once.
    finish: FinishValues,
    /// Where the runtime's values are among the program's outputs.
    layout: StepOutputs,
    min_rcond: f64,
    name: String,
    /// The controller's program in register form.
    tape: Tape,
    /// Its register file: constants, parameters (set by `new` and `set_param`), then per
    /// step the states, the reference and the integral states.
    registers: Vec<f64>,
    /// Whether a parameter changed since the parameter-only instructions last ran.
    stale: bool,
    /// The registers of the states, the reference entries and each output's integral
    /// state (`None` for one the program does not read).
    state_registers: Vec<Option<usize>>,
    reference_registers: Vec<Option<usize>>,
    integral_registers: Vec<Option<usize>>,
    param_registers: Vec<(String, Option<usize>)>,
    /// Each input's limits.
    limits: Vec<Limits<f64>>,
    /// ∫e_i and ν_i, one per output.
    integral: Vec<f64>,
    twisting: Vec<f64>,
    status: Status,
    /// One per output.
    telemetry: Vec<Telemetry<f64>>,
    /// The last step's reciprocal condition number of the decoupling matrix (MIMO).
    rcond: f64,
    outputs: Vec<f64>,
    log: Vec<(&'static str, f64)>,
}

/// [`Finish`] with its exact gains as `f64`, per output (what the generated code has as
/// literals).
#[derive(Clone, Debug)]
enum FinishValues {
    Fl { integral: Option<Vec<f64>> },
    Sta { a: Vec<f64>, w: Vec<f64>, integral: Option<Vec<f64>> },
    Pid { ki: f64 },
}

impl FinishValues {
    fn new(finish: &Finish) -> FinishValues {
        let values = |v: &[liectl_dsl::sym::Number]| v.iter().map(|n| n.to_f64()).collect::<Vec<f64>>();
        match finish {
            Finish::Fl { integral } => FinishValues::Fl { integral: integral.as_deref().map(values) },
            Finish::Sta { a, w, integral } => {
                FinishValues::Sta { a: values(a), w: values(w), integral: integral.as_deref().map(values) }
            }
            Finish::Pid { ki } => FinishValues::Pid { ki: ki.to_f64() },
        }
    }

    /// The gains as the runtime takes them, for `M` outputs.
    fn gains<const M: usize>(&self) -> Gains<f64, M> {
        let array = |v: &[f64]| -> [f64; M] { from_fn(|i| v[i]) };
        match self {
            FinishValues::Fl { integral } => Gains::Fl { integral: integral.as_deref().map(array) },
            FinishValues::Sta { a, w, integral } => {
                Gains::Sta { a: array(a), w: array(w), integral: integral.as_deref().map(array) }
            }
            FinishValues::Pid { ki } => Gains::Pid { ki: *ki },
        }
    }
}

/// The most outputs the interpreter runs a MIMO law for (the runtime's functions are
/// generic over the count; the interpreter instantiates them up to this).
pub const MAX_OUTPUTS: usize = 6;

impl Interpreted {
    /// The controller block called `name`, with the model's default parameters (`None` if
    /// there is no such block, or it has more than [`MAX_OUTPUTS`] outputs).
    pub fn new(compiled: &Compiled, name: &str) -> Option<Interpreted> {
        let ir = compiled.ir.controllers.iter().find(|c| c.controller.name == name)?.clone();
        let model = &compiled.analyzed.model;
        let m = model.outputs.len();
        if m > MAX_OUTPUTS {
            return None;
        }
        let limits = model
            .inputs
            .iter()
            .map(|u| {
                let (lo, hi) = u.range.unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
                Limits { lo, hi }
            })
            .collect();
        let outputs = vec![0.0; ir.program.outputs.len()];
        let params: Vec<SymbolId> = model.fixed_symbols();
        let tape = Tape::with_invariant(&ir.program, |s| params.contains(&s));
        let mut registers = tape.registers();
        tape.set_symbols(&mut registers, &model.default_symbol_values());
        let register = |s: SymbolId| tape.symbol_register(s);
        Some(Interpreted {
            finish: FinishValues::new(&ir.finish),
            layout: ir.finish.outputs(m),
            min_rcond: ir.controller.min_rcond.to_f64(),
            name: name.to_string(),
            state_registers: model.states.iter().map(|s| register(s.symbol)).collect(),
            reference_registers: compiled.ir.reference_symbols.iter().map(|&s| register(s)).collect(),
            integral_registers: compiled.ir.integral_symbols.iter().map(|&s| register(s)).collect(),
            param_registers: model.params.iter().map(|p| (p.name.clone(), register(p.symbol))).collect(),
            registers,
            stale: true,
            tape,
            limits,
            integral: vec![0.0; m],
            twisting: vec![0.0; m],
            status: Status::empty(),
            telemetry: vec![Telemetry::default(); m],
            rcond: 0.0,
            outputs,
            log: {
                let mut log = Vec::new();
                log_into(&mut log, &vec![Telemetry::default(); m], 0.0);
                log
            },
            ir,
        })
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn type_name(&self) -> &str {
        &self.ir.controller.type_name
    }

    /// Sets a parameter (the controller's model, not the plant's); `false` if it has none
    /// of that name.
    pub fn set_param(&mut self, name: &str, value: f64) -> bool {
        match self.param_registers.iter().find(|(n, _)| n == name) {
            Some(&(_, register)) => {
                // A parameter the program does not read changes nothing.
                if let Some(r) = register {
                    self.registers[r] = value;
                    self.stale = true;
                }
                true
            }
            None => false,
        }
    }

    pub fn reset(&mut self) {
        self.integral.fill(0.0);
        self.twisting.fill(0.0);
        self.status = Status::empty();
        self.telemetry.iter_mut().for_each(|t| *t = Telemetry::default());
        self.rcond = 0.0;
    }

    pub fn status(&self) -> Status {
        self.status
    }

    /// The first output's telemetry (all of them: [`Interpreted::telemetries`]).
    pub fn telemetry(&self) -> Telemetry<f64> {
        self.telemetry[0]
    }

    /// Each output's telemetry, as the generated MIMO `telemetries` gives it.
    pub fn telemetries(&self) -> &[Telemetry<f64>] {
        &self.telemetry
    }

    /// The last step's reciprocal condition number of the decoupling matrix (0 for a
    /// one-output model), as the generated MIMO `rcond` gives it.
    pub fn rcond(&self) -> f64 {
        self.rcond
    }

    /// One control sample, as the generated `step` does it (`u` has one entry per input).
    pub fn step(&mut self, x: &[f64], reference: &[f64], dt: f64, u: &mut [f64]) -> Status {
        let faults = control::input_faults(x, reference, dt);
        if faults.is_empty() {
            self.run_program(x, reference);
        }
        self.status = match self.limits.len() {
            1 => self.finish::<1>(faults, dt, u),
            2 => self.finish::<2>(faults, dt, u),
            3 => self.finish::<3>(faults, dt, u),
            4 => self.finish::<4>(faults, dt, u),
            5 => self.finish::<5>(faults, dt, u),
            _ => self.finish::<MAX_OUTPUTS>(faults, dt, u),
        };
        log_into(&mut self.log, &self.telemetry, self.rcond);
        self.status
    }

    /// The program on the state, the reference and the integral states, into `outputs`.
    fn run_program(&mut self, x: &[f64], reference: &[f64]) {
        if self.stale {
            self.tape.run_invariant(&mut self.registers);
            self.stale = false;
        }
        let r = &mut self.registers;
        let inputs = [(&self.state_registers, x), (&self.reference_registers, reference)];
        for (registers, values) in inputs.into_iter().chain([(&self.integral_registers, &self.integral[..])]) {
            for (&register, &v) in registers.iter().zip(values) {
                if let Some(register) = register {
                    r[register] = v;
                }
            }
        }
        self.tape.run(r);
        self.tape.outputs_into(r, &mut self.outputs);
    }

    /// The end of a step with `M` outputs, as the generated code does it: the safe output
    /// on `faults`, else the program's outputs (laid out as [`StepOutputs`] says) through
    /// the runtime's `LawState::finish`.
    fn finish<const M: usize>(&mut self, faults: Status, dt: f64, u: &mut [f64]) -> Status {
        let mut law = LawState::<f64, M> {
            internal: InternalStates {
                integral: from_fn(|i| self.integral[i]),
                twisting: from_fn(|i| self.twisting[i]),
            },
            status: self.status,
            telemetry: from_fn(|i| self.telemetry[i]),
            rcond: self.rcond,
        };
        let limits: [Limits<f64>; M] = from_fn(|i| self.limits[i]);
        let value = if faults.is_empty() {
            let (o, layout) = (&self.outputs, &self.layout);
            let take = |r: &std::ops::Range<usize>| -> [f64; M] {
                from_fn(|i| if r.is_empty() { 0.0 } else { o[r.start + i] })
            };
            let at = layout.decoupling.start;
            let matrix: [[f64; M]; M] = from_fn(|i| from_fn(|j| o.get(at + i * M + j).copied().unwrap_or(0.0)));
            let decoupling = match (layout.decoupling.is_empty(), self.ir.inverse) {
                (true, _) => Decoupling::Identity,
                (false, true) => Decoupling::Inverse(matrix),
                (false, false) => Decoupling::Matrix(matrix),
            };
            let values = StepValues {
                sigma: take(&layout.sigma),
                numerator: take(&layout.numerator),
                decoupling,
                e0: take(&layout.e0),
            };
            law.finish(&self.finish.gains::<M>(), values, self.min_rcond, dt, limits)
        } else {
            law.fault(limits, faults)
        };
        self.integral.copy_from_slice(&law.internal.integral);
        self.twisting.copy_from_slice(&law.internal.twisting);
        self.telemetry.copy_from_slice(&law.telemetry);
        self.rcond = law.rcond;
        u[..M].copy_from_slice(&value);
        law.status
    }
}

impl crate::sim::SimController for Interpreted {
    fn name(&self) -> &str {
        &self.name
    }

    fn reset(&mut self) {
        Interpreted::reset(self);
    }

    fn step(&mut self, x: &[f64], reference: &[f64], dt: f64, u: &mut [f64]) -> Status {
        Interpreted::step(self, x, reference, dt, u)
    }

    fn log(&self) -> &[(&'static str, f64)] {
        &self.log
    }
}

/// The telemetry as the simulator logs it, written over `log` (which keeps its capacity,
/// so a step does not allocate): one output's as `sigma`, `integral`, `twisting`,
/// `unsaturated`; several outputs' with their index (`sigma0`, `sigma1`, ...) and `rcond`.
pub(crate) fn log_into(log: &mut Vec<(&'static str, f64)>, t: &[Telemetry<f64>], rcond: f64) {
    log.clear();
    if let [t] = t {
        log.extend([
            ("sigma", t.sigma),
            ("integral", t.integral),
            ("twisting", t.twisting),
            ("unsaturated", t.unsaturated),
        ]);
        return;
    }
    for (names, t) in CHANNEL_LOG_NAMES.iter().zip(t) {
        log.extend([(names[0], t.sigma), (names[1], t.integral), (names[2], t.twisting), (names[3], t.unsaturated)]);
    }
    log.push(("rcond", rcond));
}

/// The log's names of each output's telemetry (up to [`MAX_OUTPUTS`]).
const CHANNEL_LOG_NAMES: [[&str; 4]; MAX_OUTPUTS] = [
    ["sigma0", "integral0", "twisting0", "unsaturated0"],
    ["sigma1", "integral1", "twisting1", "unsaturated1"],
    ["sigma2", "integral2", "twisting2", "unsaturated2"],
    ["sigma3", "integral3", "twisting3", "unsaturated3"],
    ["sigma4", "integral4", "twisting4", "unsaturated4"],
    ["sigma5", "integral5", "twisting5", "unsaturated5"],
];
