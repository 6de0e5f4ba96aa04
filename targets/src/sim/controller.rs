//! The controller interface the simulator is generic over, and the place where the
//! controllers a model asks for are made.
//!
//! A [`SimController`] is a discrete-time law called once per control sample. It sees the
//! state as the sensors report it (true or quantized and estimated, in the controller
//! model's state order) and the reference with its derivatives, and writes the commanded
//! input; the runtime's loop saturates that command, the simulated DAC quantizes it, and
//! the plant holds it over the sample (zero-order hold).
//!
//! The reference layout, for outputs `y_0, y_1, ...` with relative degrees `r_0, r_1, ...`:
//!
//! ```text
//! reference = [y_0*, y_0*', ..., y_0*^(r_0), y_1*, ..., y_1*^(r_1), ...]
//! REF_LEN   = sum_i (r_i + 1)
//! ```
//!
//! [`controllers_for`] makes the controllers a run asks for: the model's `controller`
//! blocks, synthesized and run by the interpreter (`crate::interpret`), or the built-in
//! [`ZeroController`] (open loop, u = 0).

use liectl_dsl::{Analyzed, Compiled};
use liectl_runtime::Status;

/// A discrete-time controller as the simulator runs it. `Send`, so that runs of several
/// controllers can go on the machine's cores side by side ([`Simulation::run_all`]).
///
/// [`Simulation::run_all`]: super::Simulation::run_all
pub trait SimController: Send {
    /// The name the CSV file, the table, the JSON and the plot legend use.
    fn name(&self) -> &str;

    /// Back to the initial state (integrators, estimators, last safe output), before a run.
    fn reset(&mut self);

    /// One control sample: `x` is the measured or estimated state in the controller
    /// model's order, `reference` holds `y*, y*', ..., y*^(r_i)` for each output in turn
    /// (see the module doc), `dt` is the sample time in seconds. Writes the commanded
    /// input into `u` (model input order; it holds the loop's previous command on entry)
    /// and reports what happened.
    fn step(&mut self, x: &[f64], reference: &[f64], dt: f64, u: &mut [f64]) -> Status;

    /// Internal signals worth plotting or logging after the last `step` (a sliding
    /// variable, integrator states), by name. The names and their order must be the same
    /// after every step; the simulator reads the names once, after the first step.
    fn log(&self) -> &[(&'static str, f64)] {
        &[]
    }
}

/// The built-in open-loop controller: u = 0 whatever the state. It shows the plant's own
/// response (the arm hanging under gravity, say) and exercises a scenario without any
/// synthesis.
#[derive(Clone, Debug, Default)]
pub struct ZeroController;

/// The name of [`ZeroController`] on the command line.
pub const ZERO: &str = "zero";

impl SimController for ZeroController {
    fn name(&self) -> &str {
        ZERO
    }

    fn reset(&mut self) {}

    fn step(&mut self, _x: &[f64], _reference: &[f64], _dt: f64, u: &mut [f64]) -> Status {
        u.iter_mut().for_each(|v| *v = 0.0);
        Status::empty()
    }
}

/// What `--controller` named, resolved against the model: `all` is every `controller`
/// block of the model in file order; otherwise one block's name or [`ZERO`]. The error is
/// a usage error (a name the model does not have).
pub fn controller_names(analyzed: &Analyzed, selection: &str) -> Result<Vec<String>, String> {
    let model = &analyzed.model;
    let blocks: Vec<&str> = model.controllers.iter().map(|c| c.name.name.as_str()).collect();
    if selection == "all" {
        if blocks.is_empty() {
            return Err(format!(
                "`{}` has no `controller` blocks, so `--controller all` runs nothing (use `--controller {ZERO}` for the open-loop run)",
                model.name
            ));
        }
        return Ok(blocks.iter().map(|b| b.to_string()).collect());
    }
    if selection == ZERO || blocks.contains(&selection) {
        return Ok(vec![selection.to_string()]);
    }
    let mut known: Vec<&str> = blocks.clone();
    known.push(ZERO);
    let guess = liectl_dsl::check::nearest(selection, known.iter().copied())
        .map(|n| format!("; did you mean `{n}`?"))
        .unwrap_or_default();
    Err(format!(
        "`{selection}` is not a controller of `{}` (its controllers: {}, or `all`){guess}",
        model.name,
        known.iter().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(", ")
    ))
}

/// The warnings of the blocks named (see [`controller_names`]) whose gains do not fit a
/// loop sampled every `dt` s (`liectl_dsl::synth::sampling`).
pub fn sample_time_warnings(analyzed: &Analyzed, names: &[String], dt: f64) -> Vec<liectl_dsl::diag::Diagnostic> {
    let named = analyzed.controllers.iter().filter(|c| names.contains(&c.name));
    named.filter_map(|c| c.sample_time_warning(&analyzed.model, &analyzed.analysis, dt)).collect()
}

/// Makes the controllers named (see [`controller_names`]) for a compiled model: each
/// `controller` block interpreted (the same program and runtime functions as its
/// `model!`-generated code), or [`ZeroController`].
pub fn controllers_for(compiled: &Compiled, names: &[String]) -> Result<Vec<Box<dyn SimController>>, String> {
    let model = &compiled.analyzed.model;
    let mut controllers: Vec<Box<dyn SimController>> = Vec::new();
    for name in names {
        if name == ZERO {
            controllers.push(Box::new(ZeroController));
            continue;
        }
        match crate::interpret::Interpreted::new(compiled, name) {
            Some(c) => controllers.push(Box::new(c)),
            None => return Err(format!("`{name}` is not a controller of `{}`", model.name)),
        }
    }
    Ok(controllers)
}
