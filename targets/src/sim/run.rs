//! The simulation loop: a digital controller sampling a continuous plant.
//!
//! Per control sample `k`, at `t_k = k dt` (`k = 0..=samples`):
//!
//! ```text
//! sample   = SliceLoop::step(SimBoard(x(t_k)), controller)   the runtime's loop (board.rs):
//!            sense, ref = [y_i*(t_k), ..., y_i*^(r_i)(t_k)], u = saturate(step(x_seen, ref, dt)),
//!            the trip to the safe output, u_plant = dac(u)
//! record     t_k, y*(t_k), y(x(t_k)), u_plant, x(t_k); ISI_k with e = y - y*
//! x(t_k+1) = RK4 over [t_k, t_k + dt] in `substeps` steps, u_plant held, d(t) at every stage
//! ```
//!
//! so the row at `t_k` holds the input applied over `[t_k, t_k+1)`. The run stops early,
//! with [`Summary::diverged_at`] set, if the plant's state stops being finite; a tripped
//! loop goes on, with the safe output.
//!
//! Invariant: once [`Simulation::run`] has allocated its trace (one preallocated column
//! per signal) and its loop's buffers, the loop allocates nothing.

use super::SimError;
use super::board::{Law, LoopBuffers, SimBoard, Wiring};
use super::controller::SimController;
use super::figures::{Recorder, output_references};
use super::plant::Plant;
use super::scenario::{self, MAX_MOVES, Scenario};
use liectl_dsl::Analyzed;
use liectl_dsl::diag::Diagnostic;
use liectl_dsl::model::{Model, Variable};
use liectl_dsl::source::{SourceFile, Span};
use liectl_runtime::{SliceLoop, Status};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use std::path::Path;

/// A scenario ready to run on a plant, for any number of controllers.
#[derive(Clone, Debug)]
pub struct Simulation {
    pub scenario: Scenario,
    plant: Plant,
    /// The names the trace's columns use.
    pub output_names: Vec<String>,
    pub input_names: Vec<String>,
    /// The plant's states (the CSV records the plant's true state).
    pub state_names: Vec<String>,
    /// The plant's name (its model's).
    pub plant_name: String,
    /// Each plant state's declared range (`state x in [lo, hi]`), if it has one.
    pub state_ranges: Vec<Option<(f64, f64)>>,
    /// `state_map[i]`: the plant state the controller model's state `i` is.
    state_map: Vec<usize>,
    /// `input_map[j]`: the plant input the controller model's input `j` drives.
    input_map: Vec<usize>,
    /// `output_map[i]`: the plant output the controller model's output `i` is.
    output_map: Vec<usize>,
    relative_degrees: Vec<usize>,
    /// The controller model's states.
    controller_states: Vec<Variable>,
}

/// Everything one run recorded, one entry per control sample in each column.
#[derive(Clone, Debug)]
pub struct Trace {
    pub controller: String,
    pub time: Vec<f64>,
    /// `references[i]` is output `i`'s `y*`; `outputs[i]` its `y`.
    pub references: Vec<Vec<f64>>,
    pub outputs: Vec<Vec<f64>>,
    /// The inputs as applied (after saturation and the DAC).
    pub inputs: Vec<Vec<f64>>,
    /// The plant's true state.
    pub states: Vec<Vec<f64>>,
    /// The running ISI (eq. 20), summed over the outputs.
    pub isi: Vec<f64>,
    /// The controller's logged signals, by name.
    pub log: Vec<(String, Vec<f64>)>,
    pub summary: Summary,
}

/// The figures of one run.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Summary {
    pub controller: String,
    /// ISI at the end of the run, summed over the outputs (rad^2 s for angles).
    pub isi: f64,
    /// The largest |y - y*| over the run and over the outputs.
    pub max_abs_error: f64,
    /// The largest |u| applied over the run and over the inputs.
    pub peak_input: f64,
    /// Every status flag seen (controller, sensors, actuator, ISI), in bit order.
    pub status: Vec<&'static str>,
    /// The time the plant's state stopped being finite, if it did (the run ends there).
    pub diverged_at: Option<f64>,
    /// The first sample at which a plant state was outside its declared range (the run
    /// goes on; the status has `OUT_OF_RANGE`).
    pub out_of_range: Option<RangeExit>,
    /// The fault that tripped the loop, if one did: from then on it applied the safe
    /// output (each input's 0 clamped into its limits), as on a rig.
    pub fault: Option<Trip>,
    pub outputs: Vec<OutputSummary>,
    pub inputs: Vec<InputSummary>,
}

/// Where a state first left its declared range.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RangeExit {
    pub state: String,
    pub time: f64,
    pub value: f64,
    pub range: [f64; 2],
}

/// When the loop tripped, and why.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Trip {
    pub time: f64,
    pub reason: String,
    /// The flags of the sample that tripped it.
    pub status: Vec<&'static str>,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct OutputSummary {
    pub name: String,
    pub isi: f64,
    pub max_abs_error: f64,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct InputSummary {
    pub name: String,
    pub peak: f64,
    /// Samples at which the command was clamped to the limits.
    pub saturated_samples: usize,
}

impl Simulation {
    /// Reads the scenario `file` (its `plant.model` relative to `base`, the scenario's
    /// folder) and checks it against the controller's model.
    pub fn load(controller: &Analyzed, file: &SourceFile, base: &Path) -> Result<Simulation, SimError> {
        let parsed = scenario::parse(file)?;
        let plant_file = match parsed.plant_model(base) {
            None => None,
            Some((path, key)) => Some(load_plant_model(&path, key, file)?),
        };
        let plant_model = plant_file.as_ref().map(|(_, m)| m).unwrap_or(&controller.model);
        let relative_degrees = controller.analysis.relative_degree.clone();
        let scenario = scenario::resolve(&parsed, &controller.model, &relative_degrees, plant_model)?;
        Simulation::new(&controller.model, relative_degrees, plant_model, scenario).map_err(|mut d| {
            // Point at the `plant.model` key that chose the plant.
            if let (Some((_, key)), Some(label)) = (parsed.plant_model(base), d.labels.first_mut()) {
                label.span = key;
            }
            SimError::single(file.clone(), d)
        })
    }

    /// A simulation of `scenario` (checked against these models) on `plant`, for
    /// controllers designed on `controller` (outputs of relative degree
    /// `relative_degrees`). The error is about how the two models fit together.
    pub fn new(
        controller: &Model,
        relative_degrees: Vec<usize>,
        plant: &Model,
        scenario: Scenario,
    ) -> Result<Simulation, Diagnostic> {
        let missing = |what: &str, name: &str| {
            // error: the plant model `arm` has no state `theta2`
            Diagnostic::error(format!("the plant model `{}` has no {what} `{name}`", plant.name))
                .at(Span::new(0, 0), "the plant model is chosen here (`plant.model`)")
                .note(format!(
                    "the controllers are designed on `{}`, whose {what}s the plant must have",
                    controller.name
                ))
        };
        let mut state_map = Vec::new();
        for s in &controller.states {
            state_map.push(plant.state_index(&s.name).ok_or_else(|| missing("state", &s.name))?);
        }
        let mut input_map = Vec::new();
        for u in &controller.inputs {
            input_map
                .push(plant.inputs.iter().position(|p| p.name == u.name).ok_or_else(|| missing("input", &u.name))?);
        }
        if let Some(extra) = plant.inputs.iter().find(|p| !controller.inputs.iter().any(|u| u.name == p.name)) {
            return Err(Diagnostic::error(format!(
                "the plant's input `{}` is not an input of `{}`, so nothing would drive it",
                extra.name, controller.name
            ))
            .at(Span::new(0, 0), "the plant model is chosen here (`plant.model`)"));
        }
        let mut output_map = Vec::new();
        for o in &controller.outputs {
            output_map
                .push(plant.outputs.iter().position(|p| p.name == o.name).ok_or_else(|| missing("output", &o.name))?);
        }
        let simulation = Simulation {
            controller_states: controller.states.clone(),
            plant: Plant::new(plant, &scenario.plant_params),
            output_names: controller.outputs.iter().map(|o| o.name.clone()).collect(),
            input_names: controller.inputs.iter().map(|u| u.name.clone()).collect(),
            state_names: plant.states.iter().map(|s| s.name.clone()).collect(),
            plant_name: plant.name.clone(),
            state_ranges: plant.states.iter().map(|s| s.range).collect(),
            state_map,
            input_map,
            output_map,
            relative_degrees,
            scenario,
        };
        let wiring = simulation.wiring();
        if let Err(e) = simulation.loop_buffers(&wiring).control(wiring.config(&simulation.relative_degrees)) {
            return Err(Diagnostic::error(format!("the runtime's loop refuses this scenario: {e:?}"))
                .at(Span::new(0, 0), "in this scenario"));
        }
        Ok(simulation)
    }

    /// The plant's parameters, in file order.
    pub fn plant_param_names(&self) -> impl Iterator<Item = &str> {
        self.plant.param_names()
    }

    /// A plant parameter's value in its model file.
    pub fn plant_file_value(&self, name: &str) -> Option<f64> {
        self.plant.file_value(name)
    }

    /// The plant's parameters: the file's, overridden by `params`.
    pub(super) fn set_plant_params(&mut self, params: &[(String, f64)]) {
        self.plant.set_params(params);
    }

    /// The runtime loop's configuration for the scenario as it is now (sensors, limits,
    /// ranges, references).
    fn wiring(&self) -> Wiring {
        let initial: Vec<f64> = self.state_map.iter().map(|&p| self.scenario.initial[p]).collect();
        Wiring::new(&self.scenario, &self.controller_states, &initial)
    }

    /// Room for one run's loop.
    fn loop_buffers(&self, wiring: &Wiring) -> LoopBuffers {
        LoopBuffers::new(&wiring.encoders, self.state_map.len(), self.input_map.len(), self.reference_len())
    }

    /// `sum_i (r_i + 1)`: the length of the reference vector a controller gets.
    pub fn reference_len(&self) -> usize {
        self.relative_degrees.iter().map(|r| r + 1).sum()
    }

    /// Runs the scenario with each of `controllers`, on up to `threads` cores side by side:
    /// the controllers are split into one group per thread, and each group runs in
    /// lockstep (up to [`MAX_LANES`] runs whose plants are integrated as the lanes of one
    /// tape, [`Plant::advance_lanes`]). The traces come in the controllers' order, each the
    /// same, bit for bit, as [`run`](Self::run) gives.
    pub fn run_all(&self, controllers: &mut [Box<dyn SimController>], threads: usize) -> Vec<Trace> {
        let threads = threads.clamp(1, controllers.len().max(1));
        // Even groups, one per thread, each split again past MAX_LANES.
        let per_thread = controllers.len().div_ceil(threads).max(1);
        let mut groups: Vec<&mut [Box<dyn SimController>]> = Vec::new();
        for chunk in controllers.chunks_mut(per_thread) {
            groups.extend(chunk.chunks_mut(MAX_LANES));
        }
        if threads == 1 {
            return groups.into_iter().flat_map(|g| self.run_group(g)).collect();
        }
        let work = std::sync::Mutex::new(groups.into_iter().enumerate());
        let mut traces: Vec<(usize, Vec<Trace>)> = std::thread::scope(|scope| {
            let workers: Vec<_> = (0..threads)
                .map(|_| {
                    scope.spawn(|| {
                        let mut done = Vec::new();
                        loop {
                            let next = work.lock().unwrap_or_else(|e| e.into_inner()).next();
                            let Some((index, group)) = next else { break done };
                            done.push((index, self.run_group(group)));
                        }
                    })
                })
                .collect();
            workers.into_iter().flat_map(|w| w.join().unwrap_or_else(|e| std::panic::resume_unwind(e))).collect()
        });
        traces.sort_by_key(|(i, _)| *i);
        traces.into_iter().flat_map(|(_, t)| t).collect()
    }

    /// Up to [`MAX_LANES`] runs in lockstep.
    fn run_group(&self, group: &mut [Box<dyn SimController>]) -> Vec<Trace> {
        let mut runs: Vec<LaneRun> = group.iter_mut().map(|c| -> LaneRun { (self, c.as_mut()) }).collect();
        Simulation::run_lanes(&mut runs)
    }

    /// Runs the scenario with `controller` (reset first): the lockstep code with one lane.
    ///
    /// Panics if [`scenario`](Self::scenario) was changed, since [`new`](Self::new), into
    /// one the runtime's loop refuses (a mistake in the program, not a signal); so do the
    /// other `run` functions.
    pub fn run(&self, controller: &mut dyn SimController) -> Trace {
        let mut trace = Simulation::lockstep::<1>(&mut [(self, controller)]);
        trace.pop().expect("one run, one trace")
    }

    /// Up to [`MAX_LANES`] runs in lockstep, each a simulation (its plant, parameters,
    /// initial state, sensing) and a controller: the lanes of one tape, so their plants
    /// must be one model and their scenarios differ only in what a
    /// [`Perturbation`](super::Perturbation) other than a disturbance's factor changes (the
    /// disturbances are evaluated once for all the lanes). Each trace is, bit for bit,
    /// what [`run`](Self::run) gives on its simulation.
    ///
    /// Panics if the simulations' plants are of different shapes, their timing or
    /// disturbances differ, or there are more than [`MAX_LANES`] runs (mistakes in the
    /// program, not signals).
    pub fn run_lanes(runs: &mut [LaneRun]) -> Vec<Trace> {
        if let Some((first, _)) = runs.first() {
            for (sim, _) in runs.iter() {
                assert!(first.shares_lanes_with(sim), "runs in lockstep on plants or timing that differ");
            }
        }
        match runs.len() {
            0 => Vec::new(),
            1 => Simulation::lockstep::<1>(runs),
            2 => Simulation::lockstep::<2>(runs),
            3 => Simulation::lockstep::<3>(runs),
            4 => Simulation::lockstep::<MAX_LANES>(runs),
            n => panic!("{n} runs in lockstep, more than MAX_LANES"),
        }
    }

    /// Whether runs of `self` and `other` can be the lanes of one tape: one plant model,
    /// the same timing and the same disturbances.
    pub fn shares_lanes_with(&self, other: &Simulation) -> bool {
        let (a, b) = (&self.scenario, &other.scenario);
        self.plant_name == other.plant_name
            && self.plant.shape() == other.plant.shape()
            && (a.sample_time, a.samples, a.substeps) == (b.sample_time, b.samples, b.substeps)
            && a.disturbances == b.disturbances
    }

    /// `L` runs in lockstep: each sample, every run still going samples and steps its
    /// controller, then all the plants advance together as lanes (each lane with its own
    /// parameters).
    fn lockstep<const L: usize>(runs: &mut [LaneRun]) -> Vec<Trace> {
        let first = runs[0].0;
        let sc = &first.scenario;
        let plants: Vec<&Plant> = runs.iter().map(|(sim, _)| &sim.plant).collect();
        let mut group = Plant::lanes_of::<L>(&plants);
        let (n, m) = (first.plant.states(), first.plant.inputs());
        let mut x = vec![[0.0; L]; n];
        let mut u = vec![[0.0; L]; m];
        Simulation::drive(runs, |lanes, t, disturbances| {
            for (l, lane) in lanes.iter().enumerate() {
                (0..n).for_each(|i| x[i][l] = lane.x[i]);
                (0..m).for_each(|j| u[j][l] = lane.u_plant[j]);
            }
            let mut d = |t: f64, d: &mut [f64]| disturbances.write(t, d);
            first.plant.advance_lanes(&mut group, t, sc.sample_time, sc.substeps, &mut x, &u, &mut d);
            for (l, lane) in lanes.iter_mut().enumerate().filter(|(_, l)| !l.stopped) {
                (0..n).for_each(|i| lane.x[i] = x[i][l]);
            }
        })
    }

    /// Runs the scenario with `controller` on a plant integrated by `plant` (a `model!`
    /// module's `Plant`, [`GeneratedPlant`](super::native::GeneratedPlant)) instead of
    /// the interpreted model; the outputs y = h(x) are still the interpreted model's.
    pub fn run_native(&self, controller: &mut dyn SimController, plant: &mut dyn NativePlant) -> Trace {
        let mut traces = self.run_native_lockstep(&mut [controller], &mut [plant]);
        traces.pop().expect("one run, one trace")
    }

    /// [`run_native`](Self::run_native) for each `(controller, plant)` pair, on up to
    /// `threads` cores side by side, each core's share in lockstep. The traces come in the
    /// runs' order, each the same, bit for bit, as `run_native` gives.
    pub fn run_all_native(&self, runs: &mut [NativeRun], threads: usize) -> Vec<Trace> {
        let threads = threads.clamp(1, runs.len().max(1));
        let per_thread = runs.len().div_ceil(threads).max(1);
        let run_chunk = |chunk: &mut [NativeRun]| {
            let (mut controllers, mut plants): (Vec<&mut dyn SimController>, Vec<&mut dyn NativePlant>) = chunk
                .iter_mut()
                .map(|(c, p)| -> (&mut dyn SimController, &mut dyn NativePlant) { (c.as_mut(), p.as_mut()) })
                .unzip();
            self.run_native_lockstep(&mut controllers, &mut plants)
        };
        let mut traces: Vec<Trace> = Vec::with_capacity(runs.len());
        std::thread::scope(|scope| {
            let workers: Vec<_> =
                runs.chunks_mut(per_thread).map(|chunk| scope.spawn(move || run_chunk(chunk))).collect();
            for w in workers {
                traces.extend(w.join().unwrap_or_else(|e| std::panic::resume_unwind(e)));
            }
        });
        traces
    }

    /// Native runs in lockstep, one RK4 step of every run after the other (2 to 4% faster
    /// than one run after the other, docs/performance.md).
    ///
    /// Panics, before the run, if a plant's shape is not this simulation's plant's: a
    /// generated plant of another model (a mistake in the program, not a signal).
    fn run_native_lockstep(
        &self,
        controllers: &mut [&mut dyn SimController],
        plants: &mut [&mut dyn NativePlant],
    ) -> Vec<Trace> {
        let sc = &self.scenario;
        let shape = self.plant.shape();
        for plant in plants.iter() {
            assert_eq!(
                plant.shape(),
                shape,
                "a native plant of another shape (states, inputs, disturbances) than `{}`",
                self.plant_name
            );
        }
        let substeps = sc.substeps.max(1);
        // The substeps' times as `Dynamics::advance` computes them.
        let h = sc.sample_time / substeps as f64;
        let mut runs: Vec<LaneRun> = controllers.iter_mut().map(|c| -> LaneRun { (self, &mut **c) }).collect();
        Simulation::drive(&mut runs, |lanes, t, disturbances| {
            let mut d = |t: f64, d: &mut [f64]| disturbances.write(t, d);
            for i in 0..substeps {
                for (lane, plant) in lanes.iter_mut().zip(plants.iter_mut()) {
                    plant.rk4_step(t + i as f64 * h, h, &mut lane.x, &lane.u_plant, &mut d);
                }
            }
        })
    }

    /// The sampled loop around a way to advance the plants: each sample, every run still
    /// going samples and steps its controller; then `advance(lanes, t, d)` moves every
    /// lane's `x` from `t` to `t + dt` under its `u_plant` (`d` gives the disturbances at
    /// a time; the first run's, which every run shares). A run whose plant state stops
    /// being finite stops there (its lane keeps being advanced, unread); the loop ends
    /// when every run has.
    fn drive(runs: &mut [LaneRun], mut advance: impl FnMut(&mut [Lane], f64, &mut Disturbances)) -> Vec<Trace> {
        let sc = &runs[0].0.scenario;
        let wirings: Vec<Wiring> = runs.iter().map(|(sim, _)| sim.wiring()).collect();
        let mut buffers: Vec<LoopBuffers> =
            runs.iter().zip(&wirings).map(|((sim, _), wiring)| sim.loop_buffers(wiring)).collect();
        let mut lanes: Vec<Lane> = runs
            .iter_mut()
            .zip(&wirings)
            .zip(&mut buffers)
            .map(|(((sim, c), wiring), b)| Lane::start(sim, wiring, &mut **c, b))
            .collect();
        let mut disturbances = Disturbances { scenario: sc, buffer: [0.0; DISTURBANCE_BUFFER] };
        for k in 0..=sc.samples {
            for lane in lanes.iter_mut().filter(|l| !l.stopped) {
                lane.sample(k);
            }
            if k == sc.samples || lanes.iter().all(|l| l.stopped) {
                break;
            }
            let t = k as f64 * sc.sample_time;
            advance(&mut lanes, t, &mut disturbances);
            for lane in lanes.iter_mut().filter(|l| !l.stopped) {
                lane.advanced(t + sc.sample_time);
            }
        }
        lanes.into_iter().map(Lane::finish).collect()
    }
}

/// One run of a lockstep group ([`Simulation::run_lanes`]): its simulation and controller.
pub type LaneRun<'a> = (&'a Simulation, &'a mut dyn SimController);

/// A controller and the plant it runs on, for [`Simulation::run_all_native`].
pub type NativeRun = (Box<dyn SimController>, Box<dyn NativePlant>);

/// A plant that integrates itself (the generated-code path of the simulator).
pub trait NativePlant: Send {
    /// Its numbers of states, inputs and disturbances.
    fn shape(&self) -> (usize, usize, usize);

    /// One classic RK4 step of length `h` from `t` of the plant's state `x` (plant order),
    /// `u` held; `d(time, out)` writes the disturbances at a stage time.
    fn rk4_step(&mut self, t: f64, h: f64, x: &mut [f64], u: &[f64], d: &mut dyn FnMut(f64, &mut [f64]));
}

/// The most runs [`Simulation::run_all`] integrates in lockstep on one thread.
pub const MAX_LANES: usize = 4;

/// Room for one disturbance profile's values (a value and its derivatives).
const DISTURBANCE_BUFFER: usize = 2 * liectl_runtime::trajectory::MAX_SMOOTHNESS + 2;

/// The scenario's disturbance profiles, evaluated into plant order.
struct Disturbances<'s> {
    scenario: &'s Scenario,
    buffer: [f64; DISTURBANCE_BUFFER],
}

impl Disturbances<'_> {
    /// Writes every disturbance at time `t` into `d` (by plant disturbance index).
    fn write(&mut self, t: f64, d: &mut [f64]) {
        for drive in &self.scenario.disturbances {
            let out = &mut self.buffer[..drive.targets.len()];
            drive.profile.eval(t, out);
            for (&target, &v) in drive.targets.iter().zip(out.iter()) {
                d[target] = drive.scale * v;
            }
        }
    }
}

/// One run in progress: the runtime's loop over its controller and buffers (allocated
/// once, in [`Lane::start`]), the plant's state and the trace so far.
struct Lane<'c> {
    sim: &'c Simulation,
    /// The run's plant, for its outputs y = h(x) (which may read its parameters).
    plant: Plant,
    wiring: &'c Wiring,
    control: SliceLoop<'c, f64, MAX_MOVES>,
    law: Law<'c>,
    record: Recorder,
    /// The controller's logged signals, by name.
    log: Vec<(String, Vec<f64>)>,
    summary: Summary,
    /// The plant's state (plant order).
    x: Vec<f64>,
    /// The same, in the controller model's order.
    x_true: Vec<f64>,
    /// The inputs as the plant receives them (controller order, then plant order).
    u_applied: Vec<f64>,
    u_plant: Vec<f64>,
    /// Each output's `y` and `y*` at the sample.
    y: Vec<f64>,
    y_ref: Vec<f64>,
    /// The scenario's measurement noise: its standard deviation and its sequence.
    noise: Option<(f64, ChaCha8Rng)>,
    saturated: Vec<usize>,
    status: Status,
    /// The plant's state stopped being finite: nothing more is recorded.
    stopped: bool,
}

impl<'c> Lane<'c> {
    fn start(
        sim: &'c Simulation,
        wiring: &'c Wiring,
        controller: &'c mut dyn SimController,
        buffers: &'c mut LoopBuffers,
    ) -> Lane<'c> {
        let sc = &sim.scenario;
        let rows = sc.samples + 1;
        let (n_in, n_out) = (sim.input_map.len(), sim.output_map.len());
        let record = Recorder::new(n_out, n_in, sim.plant.states(), rows);
        let summary = Summary {
            controller: controller.name().to_string(),
            isi: 0.0,
            max_abs_error: 0.0,
            peak_input: 0.0,
            status: Vec::new(),
            diverged_at: None,
            out_of_range: None,
            fault: None,
            outputs: Vec::new(),
            inputs: Vec::new(),
        };
        let x = sc.initial.clone();
        let x_true: Vec<f64> = sim.state_map.iter().map(|&p| x[p]).collect();
        let mut u_applied = vec![0.0; n_in];
        // Simulation::new checked this loop; a scenario changed since into one the runtime
        // refuses is a mistake in the program.
        let refused = |e| panic!("the runtime's loop refuses the scenario as changed: {e:?}");
        let mut control = buffers.control(wiring.config(&sim.relative_degrees)).unwrap_or_else(refused);
        let mut law = Law::new(controller, n_in);
        control.start(&mut SimBoard { wiring, x: &x_true, applied: &mut u_applied }, &mut law);
        Lane {
            sim,
            plant: sim.plant.clone(),
            wiring,
            control,
            law,
            record,
            log: Vec::new(),
            summary,
            x,
            x_true,
            u_applied,
            u_plant: vec![0.0; sim.plant.inputs()],
            y: vec![0.0; n_out],
            y_ref: vec![0.0; n_out],
            noise: sc.noise.map(|n| (n.std, ChaCha8Rng::seed_from_u64(n.seed))),
            saturated: vec![0; n_in],
            status: Status::empty(),
            stopped: false,
        }
    }

    /// Control sample `k`: the loop's sample (sense, reference, step, saturate, actuate)
    /// on the plant's state, and the record of it (the plant's outputs from `plant`).
    fn sample(&mut self, k: usize) {
        let sim = self.sim;
        let sc = &sim.scenario;
        let dt = sc.sample_time;
        let t = k as f64 * dt;
        for (i, &p) in sim.state_map.iter().enumerate() {
            self.x_true[i] = self.x[p];
        }
        self.check_ranges(t);
        if let Some((std, rng)) = &mut self.noise {
            for v in &mut self.x_true {
                let z: f64 = StandardNormal.sample(rng);
                *v += *std * z;
            }
        }
        let mut board = SimBoard { wiring: self.wiring, x: &self.x_true, applied: &mut self.u_applied };
        let sample = self.control.step(&mut board, &mut self.law);
        self.status |= sample.status;
        for (j, &applied) in self.u_applied.iter().enumerate() {
            self.saturated[j] += usize::from(!sample.tripped && self.wiring.saturates(j, self.law.commanded[j]));
            self.u_plant[sim.input_map[j]] = applied;
        }
        let log = self.law.controller.log();
        if k == 0 {
            let rows = sc.samples + 1;
            self.log = log.iter().map(|(name, _)| (name.to_string(), Vec::with_capacity(rows))).collect();
        }
        for ((_, values), (_, v)) in self.log.iter_mut().zip(log) {
            values.push(*v);
        }
        let y = self.plant.outputs(&self.x);
        for (yi, &o) in self.y.iter_mut().zip(&sim.output_map) {
            *yi = y[o];
        }
        output_references(self.control.reference(), &sim.relative_degrees, &mut self.y_ref);
        self.status |= self.record.record(t, &self.y, &self.y_ref, &self.u_applied, &self.x, dt);
    }

    /// Flags `OUT_OF_RANGE` and records where, the first time a plant state at `t` is
    /// outside its declared range.
    fn check_ranges(&mut self, t: f64) {
        let sim = self.sim;
        if self.summary.out_of_range.is_some() {
            return;
        }
        let outside =
            self.x.iter().zip(&sim.state_ranges).position(|(v, r)| r.is_some_and(|(lo, hi)| !(lo..=hi).contains(v)));
        if let Some(i) = outside {
            let (lo, hi) = sim.state_ranges[i].unwrap_or_default();
            let exit = RangeExit { state: sim.state_names[i].clone(), time: t, value: self.x[i], range: [lo, hi] };
            self.summary.out_of_range = Some(exit);
            self.status |= Status::OUT_OF_RANGE;
        }
    }

    /// After the plant advanced to `t`: if its state is no longer finite, the run stops,
    /// diverged at `t`.
    fn advanced(&mut self, t: f64) {
        if !self.x.iter().all(|v| v.is_finite()) {
            self.summary.diverged_at = Some(t);
            self.status |= Status::NON_FINITE;
            self.stopped = true;
        }
    }

    /// The trace, with its summary.
    fn finish(self) -> Trace {
        let sim = self.sim;
        let record = self.record;
        let figures = &record.figures;
        let mut s = self.summary;
        s.fault = self.control.fault().map(|fault| Trip {
            time: fault.time,
            reason: self.wiring.fault_text(fault.reason),
            status: fault.status.names().collect(),
        });
        s.outputs = (0..sim.output_map.len())
            .map(|i| OutputSummary {
                name: sim.output_names[i].clone(),
                isi: figures.isi(i),
                max_abs_error: figures.max_error(i),
            })
            .collect();
        s.inputs = (0..sim.input_map.len())
            .map(|j| InputSummary {
                name: sim.input_names[j].clone(),
                peak: figures.peak(j),
                saturated_samples: self.saturated[j],
            })
            .collect();
        (s.isi, s.max_abs_error, s.peak_input) = figures.totals();
        s.status = self.status.names().collect();
        Trace {
            controller: s.controller.clone(),
            time: record.time,
            references: record.references,
            outputs: record.outputs,
            inputs: record.inputs,
            states: record.states,
            isi: record.isi,
            log: self.log,
            summary: s,
        }
    }
}

/// Reads, parses and checks a plant model named by a scenario. A file that cannot be
/// read is an error at the scenario's `plant.model` key; a model with errors reports
/// them in its own file.
fn load_plant_model(path: &Path, key: Span, scenario: &SourceFile) -> Result<(SourceFile, Model), SimError> {
    let file = SourceFile::read(path).map_err(|e| match e.diagnostic() {
        Some((file, d)) => SimError::single(file.clone(), d),
        // error: cannot read the plant model `../arm.lie`: No such file or directory
        None => SimError::single(
            scenario.clone(),
            Diagnostic::error(format!("cannot read the plant model `{}`: {e}", path.display()))
                .at(key, "`plant.model` names it here")
                .help("the path is relative to the scenario file's folder"),
        ),
    })?;
    let mut diags = liectl_dsl::diag::Diagnostics::default();
    let ast = liectl_dsl::syntax::parse(&file, &mut diags);
    let model = if diags.has_errors() { None } else { Some(liectl_dsl::check::model(&ast, &mut diags)) };
    match model {
        Some(m) if !diags.has_errors() => Ok((file, m)),
        _ => {
            let errors: Vec<Diagnostic> = diags.errors().cloned().collect();
            Err(SimError { files: vec![(file, errors)] })
        }
    }
}
