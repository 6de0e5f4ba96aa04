//! The desktop interpreter of a compiled model's controllers: the same straight-line
//! program the generated code runs, evaluated by `dsl`'s interpreter, finished by the
//! same `liectl_runtime::control` functions. What `model!` generates and what this
//! computes agree to rounding (tested to 1e-12).
//!
//! The program runs as a [`Tape`] (register form), with the parameter-only work done
//! when a parameter changes rather than at every step, as the generated `set_params`
//! does; the tape gives bit for bit what `Program::eval_into` gives.

use liectl_dsl::Compiled;
use liectl_dsl::ir::{ControllerIr, Finish};
use liectl_dsl::sym::{SymbolId, Tape};
use liectl_runtime::control::{self, InternalState, Twisting};
use liectl_runtime::{Limits, Status, Telemetry};

/// One controller block of a model, run without compiling anything.
#[derive(Clone, Debug)]
pub struct Interpreted {
    ir: ControllerIr,
    name: String,
    /// The controller's program in register form.
    tape: Tape,
    /// Its register file: constants, parameters (set by `new` and `set_param`), then per
    /// step the states, the reference and the integral state.
    registers: Vec<f64>,
    /// Whether a parameter changed since the parameter-only instructions last ran.
    stale: bool,
    /// The registers of the states, the reference entries and the integral state (`None`
    /// for one the program does not read).
    state_registers: Vec<Option<usize>>,
    reference_registers: Vec<Option<usize>>,
    integral_register: Option<usize>,
    param_registers: Vec<(String, Option<usize>)>,
    limits: Limits<f64>,
    state: InternalState<f64>,
    status: Status,
    telemetry: Telemetry<f64>,
    outputs: Vec<f64>,
    log: [(&'static str, f64); 4],
}

impl Interpreted {
    /// The controller block called `name`, with the model's default parameters.
    pub fn new(compiled: &Compiled, name: &str) -> Option<Interpreted> {
        let ir = compiled.ir.controllers.iter().find(|c| c.controller.name == name)?.clone();
        let model = &compiled.analyzed.model;
        let (lo, hi) = model.inputs[0].range.unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
        let outputs = vec![0.0; ir.program.outputs.len()];
        let params: Vec<SymbolId> = model.params.iter().map(|p| p.symbol).collect();
        let tape = Tape::with_invariant(&ir.program, |s| params.contains(&s));
        let mut registers = tape.registers();
        tape.set_symbols(&mut registers, &model.default_symbol_values());
        let register = |s: SymbolId| tape.symbol_register(s);
        Some(Interpreted {
            name: name.to_string(),
            state_registers: model.states.iter().map(|s| register(s.symbol)).collect(),
            reference_registers: compiled.ir.reference_symbols.iter().map(|&s| register(s)).collect(),
            integral_register: register(compiled.ir.integral_symbol),
            param_registers: model.params.iter().map(|p| (p.name.clone(), register(p.symbol))).collect(),
            registers,
            stale: true,
            tape,
            limits: Limits { lo, hi },
            state: InternalState::default(),
            status: Status::empty(),
            telemetry: Telemetry::default(),
            outputs,
            log: log_entries(Telemetry::default()),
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
        self.state = InternalState::default();
        self.status = Status::empty();
        self.telemetry = Telemetry::default();
    }

    pub fn status(&self) -> Status {
        self.status
    }

    pub fn telemetry(&self) -> Telemetry<f64> {
        self.telemetry
    }

    /// One control sample, as the generated `step` does it (`u` has one entry per input).
    pub fn step(&mut self, x: &[f64], reference: &[f64], dt: f64, u: &mut [f64]) -> Status {
        let limits = self.limits;
        if !(control::all_finite(x) && control::all_finite(reference) && dt.is_finite()) {
            let out = control::fault(limits, Status::NON_FINITE);
            self.status = out.status;
            self.telemetry.unsaturated = out.unsaturated;
            self.log = log_entries(self.telemetry);
            u[0] = out.value;
            return self.status;
        }
        if self.stale {
            self.tape.run_invariant(&mut self.registers);
            self.stale = false;
        }
        let r = &mut self.registers;
        for (&register, &v) in self.state_registers.iter().zip(x) {
            if let Some(register) = register {
                r[register] = v;
            }
        }
        for (&register, &v) in self.reference_registers.iter().zip(reference) {
            if let Some(register) = register {
                r[register] = v;
            }
        }
        if let Some(register) = self.integral_register {
            r[register] = self.state.integral;
        }
        self.tape.run(r);
        self.tape.outputs_into(r, &mut self.outputs);
        let o = &self.outputs;
        let mut sigma = 0.0;
        let out = match &self.ir.finish {
            Finish::Fl { integral } => {
                let integral = integral.map(|c0| (&mut self.state.integral, c0.to_f64()));
                control::finish_fl(o[0], o[1], o[2], integral, dt, limits)
            }
            Finish::Sta { a, w, integral } => {
                sigma = o[0];
                let twisting = Twisting {
                    a: a.to_f64(),
                    w: w.to_f64(),
                    nu: &mut self.state.twisting,
                    integral: integral.map(|alpha0| (&mut self.state.integral, alpha0.to_f64())),
                };
                control::finish_sta(o[0], o[1], o[2], o[3], twisting, dt, limits)
            }
            Finish::Pid { ki } => control::finish_pid(o[0], o[1], &mut self.state.integral, ki.to_f64(), dt, limits),
        };
        self.status = out.status;
        self.telemetry = Telemetry {
            sigma,
            integral: self.state.integral,
            twisting: self.state.twisting,
            unsaturated: out.unsaturated,
        };
        u[0] = out.value;
        self.status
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

/// A `model!`-generated controller as the simulator runs it (to compare the two).
#[derive(Debug)]
pub struct Generated<C, const N: usize, const M: usize, const R: usize> {
    pub name: String,
    pub controller: C,
    log: [(&'static str, f64); 4],
}

impl<C, const N: usize, const M: usize, const R: usize> Generated<C, N, M, R> {
    pub fn new(name: &str, controller: C) -> Self {
        Generated { name: name.to_string(), controller, log: log_entries(Telemetry::default()) }
    }
}

impl<C: liectl_runtime::Controller<f64, N, M, R> + Send, const N: usize, const M: usize, const R: usize>
    crate::sim::SimController for Generated<C, N, M, R>
{
    fn name(&self) -> &str {
        &self.name
    }

    fn reset(&mut self) {
        self.controller.reset();
    }

    fn step(&mut self, x: &[f64], reference: &[f64], dt: f64, u: &mut [f64]) -> Status {
        let (Ok(x), Ok(reference)) = (<&[f64; N]>::try_from(x), <&[f64; R]>::try_from(reference)) else {
            u.iter_mut().for_each(|v| *v = 0.0);
            return Status::NON_FINITE;
        };
        let out = self.controller.step(x, reference, dt);
        u.copy_from_slice(&out);
        self.log = log_entries(self.controller.telemetry());
        self.controller.status()
    }

    fn log(&self) -> &[(&'static str, f64)] {
        &self.log
    }
}

/// The telemetry as the simulator logs it.
fn log_entries(t: Telemetry<f64>) -> [(&'static str, f64); 4] {
    [("sigma", t.sigma), ("integral", t.integral), ("twisting", t.twisting), ("unsaturated", t.unsaturated)]
}
