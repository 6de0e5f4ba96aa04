//! `liectl sim`: the desktop simulator. It runs a model's controllers on a plant, as the
//! seed paper's rig runs them, with nothing compiled: the plant's `f` and `g` are the
//! `dsl` crate's straight-line [`Program`](liectl_dsl::sym::Program), interpreted.
//!
//! The pipeline, in the order it runs:
//!
//! - [`scenario`]: the TOML file (timing, initial state, references, disturbances,
//!   sensing, actuator, plant), parsed with serde and checked against the models; errors
//!   point at the key.
//! - [`plant`]: the plant model's dynamics as one program, integrated with RK4 at
//!   `substeps` per control sample.
//! - [`board`]: the plant as the hardware of the runtime's loop
//!   ([`liectl_runtime::SliceLoop`], the one the rig and the firmware run: encoders,
//!   velocity estimators, saturation, declared ranges, the trip to the safe output), and
//!   the DAC between the loop and the plant.
//! - [`controller`]: the [`SimController`] trait the loop is generic over, and
//!   [`controllers_for`], which makes the model's synthesized controllers.
//! - [`run`]: the sampled loop ([`Simulation::run`]) producing a [`Trace`] and its
//!   [`Summary`] (ISI, largest error, peak input, status flags, the fault that tripped
//!   the loop), its columns and figures recorded by [`figures::Recorder`], the rig's
//!   recorder too.
//! - [`report`]: the CSV, the JSON summary and the comparison table; [`plot`]: the
//!   paper's figure set as SVG or PNG.
//! - [`perturb`]: a scenario changed as one run of a robustness sweep changes it (plant
//!   parameters, initial state, disturbance amplitudes, encoders, measurement noise).
//! - [`native`]: a `model!` module's controller and plant as the simulator runs them (the
//!   generated-code path, bit for bit the interpreted one).
//!
//! **Architecture invariant:** the controller sees only what a real one would: the
//! sensed state, the reference and the sample time. The plant may be another model than
//! the controllers' (a scenario's `plant.model`), with disturbances they never see.

pub mod board;
pub mod controller;
pub mod figures;
pub mod native;
pub mod perturb;
pub mod plant;
pub mod plot;
pub mod report;
pub mod run;
pub mod scenario;

pub use controller::{SimController, ZERO, ZeroController, controller_names, controllers_for};
pub use perturb::Perturbation;
pub use plant::Plant;
pub use run::{NativePlant, NativeRun, Simulation, Summary, Trace};
pub use scenario::Scenario;

use liectl_dsl::diag::{self, Diagnostic};
use liectl_dsl::source::SourceFile;

/// Errors in the scenario or in a plant model it names, each with the file it points
/// into.
#[derive(Debug)]
pub struct SimError {
    pub files: Vec<(SourceFile, Vec<Diagnostic>)>,
}

impl SimError {
    pub fn single(file: SourceFile, diagnostic: Diagnostic) -> SimError {
        SimError { files: vec![(file, vec![diagnostic])] }
    }

    /// How many errors in all.
    pub fn count(&self) -> usize {
        self.files.iter().map(|(_, d)| d.len()).sum()
    }

    /// The errors as plain text, in rustc's layout.
    pub fn render_plain(&self) -> String {
        self.files.iter().map(|(file, d)| diag::render_plain(file, d.iter())).collect()
    }

    /// Prints the errors to standard error, in colour on a terminal.
    pub fn eprint(&self) {
        for (file, d) in &self.files {
            diag::eprint(file, d.iter());
        }
    }
}
