//! The generated-code path of the simulator: a `model!` module's controller and plant
//! behind the simulator's traits, to run, and compare with, the interpreted ones.

use super::{NativePlant, SimController};
use crate::interpret::log_into;
use liectl_runtime::{Status, Telemetry};

/// A `model!`-generated controller as the simulator runs it (to compare the two).
#[derive(Debug)]
pub struct GeneratedController<C, const N: usize, const M: usize, const R: usize> {
    pub name: String,
    pub controller: C,
    log: Vec<(&'static str, f64)>,
}

impl<C, const N: usize, const M: usize, const R: usize> GeneratedController<C, N, M, R> {
    pub fn new(name: &str, controller: C) -> Self {
        let mut log = Vec::new();
        log_into(&mut log, &[Telemetry::default()], 0.0);
        GeneratedController { name: name.to_string(), controller, log }
    }
}

impl<C: liectl_runtime::Controller<f64, N, M, R> + Send, const N: usize, const M: usize, const R: usize> SimController
    for GeneratedController<C, N, M, R>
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
        log_into(&mut self.log, &[self.controller.telemetry()], 0.0);
        self.controller.status()
    }

    fn log(&self) -> &[(&'static str, f64)] {
        &self.log
    }
}

/// A `model!` module's `Plant` as the simulator integrates it
/// ([`Simulation::run_native`](super::Simulation::run_native)): the generated-code
/// path, whose runs are the interpreted ones bit for bit, in about half the time.
///
/// ```ignore
/// liectl_runtime::model!("examples/flexible_joint.lie");
/// use flexible_joint as fj;
/// let plant = fj::Plant::new(fj::Params::<f64>::default());
/// let mut plant = GeneratedPlant::<_, { fj::STATES }, { fj::INPUTS }, { fj::DISTURBANCES }> { plant };
/// let mut controller = GeneratedController::<_, 4, 1, 5>::new("fl", fj::Fl::new(fj::Params::default()));
/// let trace = simulation.run_native(&mut controller, &mut plant);
/// ```
#[derive(Debug)]
pub struct GeneratedPlant<P, const N: usize, const M: usize, const D: usize> {
    pub plant: P,
}

impl<P: liectl_runtime::Dynamics<f64, N, M, D> + Send, const N: usize, const M: usize, const D: usize> NativePlant
    for GeneratedPlant<P, N, M, D>
{
    fn shape(&self) -> (usize, usize, usize) {
        (N, M, D)
    }

    fn rk4_step(&mut self, t: f64, h: f64, x: &mut [f64], u: &[f64], d: &mut dyn FnMut(f64, &mut [f64])) {
        // The simulation checked the shape before the run.
        let (Ok(state), Ok(u)) = (<&mut [f64; N]>::try_from(x), <&[f64; M]>::try_from(u)) else { return };
        if D == 0 {
            // Nothing to read: no call through `d` at each stage.
            return self.plant.rk4_step(t, h, state, u, |_| [0.0; D]);
        }
        let disturbances = |time: f64| {
            let mut v = [0.0; D];
            d(time, &mut v);
            v
        };
        self.plant.rk4_step(t, h, state, u, disturbances);
    }
}
