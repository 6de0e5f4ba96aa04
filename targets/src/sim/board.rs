//! The simulated plant as the hardware of the runtime's loop
//! ([`liectl_runtime::SliceLoop`], the one the rig and the firmware run): what stands
//! between the plant and the controller is the loop's code, not the simulator's.
//!
//! Per control sample `t_k`, from the true state `x(t_k)` (controller model order):
//!
//! ```text
//! counter_j = floor(theta_j / q_j) mod 2^bits, q_j = 2 pi / counts_per_rev   (the encoder's)
//!             the loop unwraps it, scales it to an angle and estimates its rate
//! x_i       = x(t_k)_i   for every state no encoder reads or estimates       (read_states)
//! u_plant   = dac(u)     u as the loop saturated it, or its safe output       (write)
//! ```
//!
//! so the loop checks every state against its declared range, and a fault trips the
//! simulated rig as it trips a real one: the safe output from that sample on.
//!
//! Nothing here allocates after [`Wiring::new`].

use super::SimController;
use super::scenario::{MAX_MOVES, Scenario, Sensing, Trajectory};
use liectl_dsl::model::Variable;
use liectl_runtime::sensor::{Dac, Encoder};
use liectl_runtime::{
    Axis, EncoderChannel, FaultReason, Limits, LoopConfig, LoopError, LoopStorage, Progress, SliceBoard, SliceConfig,
    SliceController, SliceLoop, Status, saturate_with_status,
};

/// Everything fixed about a simulation's loop: its encoders (homed at the scenario's
/// initial state), limits, declared ranges and references, and the simulated hardware.
#[derive(Clone, Debug)]
pub struct Wiring {
    /// The sample time, s.
    pub dt: f64,
    pub encoders: Vec<EncoderChannel<f64>>,
    /// Each input's limits (unbounded where the scenario gives none).
    pub limits: Vec<Limits<f64>>,
    /// Each state's name and declared range in the controller's model (unbounded where
    /// none).
    pub state_names: Vec<String>,
    pub state_ranges: Vec<Limits<f64>>,
    pub references: Vec<Trajectory>,
    /// The counter each encoder simulates.
    counters: Vec<Encoder>,
    /// Whether an encoder reads or estimates each state.
    by_encoder: Vec<bool>,
    dacs: Vec<Option<Dac<f64>>>,
}

const UNBOUNDED: Limits<f64> = Limits { lo: f64::NEG_INFINITY, hi: f64::INFINITY };

impl Wiring {
    /// The loop's wiring for `scenario`, whose controllers are designed on a model with
    /// these `states`; `initial` is the initial state in that model's order.
    pub fn new(scenario: &Scenario, states: &[Variable], initial: &[f64]) -> Wiring {
        let sensors = match &scenario.sensing {
            Sensing::Ideal => &[][..],
            Sensing::Encoders(list) => list.as_slice(),
        };
        let mut encoders = Vec::new();
        let mut counters = Vec::new();
        let mut by_encoder = vec![false; states.len()];
        for sensor in sensors {
            // The resolver checked the configuration.
            let counter = Encoder::new(sensor.config).expect("a checked encoder configuration");
            encoders.push(EncoderChannel {
                config: sensor.config,
                state: sensor.state,
                velocity: sensor.velocity,
                estimator: sensor.estimator,
                home_count: counter.angle_to_counts(initial[sensor.state]),
            });
            counters.push(counter);
            for i in [Some(sensor.state), sensor.velocity].into_iter().flatten() {
                by_encoder[i] = true;
            }
        }
        let limits = scenario.actuators.iter().map(|a| a.limits.map_or(UNBOUNDED, |(lo, hi)| Limits { lo, hi }));
        let dacs = scenario.actuators.iter().map(|a| match (a.dac_bits, a.limits) {
            (Some(bits), Some((lo, hi))) => Dac::new(bits, lo, hi),
            _ => None,
        });
        Wiring {
            dt: scenario.sample_time,
            encoders,
            limits: limits.collect(),
            state_names: states.iter().map(|s| s.name.clone()).collect(),
            state_ranges: state_ranges(states),
            references: scenario.references.iter().map(|r| r.profile).collect(),
            counters,
            by_encoder,
            dacs: dacs.collect(),
        }
    }

    /// The loop's configuration, for outputs of these relative degrees.
    pub fn config<'a>(&'a self, relative_degrees: &'a [usize]) -> SliceConfig<'a, f64, MAX_MOVES> {
        SliceConfig {
            dt: self.dt,
            encoders: &self.encoders,
            limits: &self.limits,
            state_ranges: &self.state_ranges,
            trip: LoopConfig::<f64, 0, 0>::DEFAULT_TRIP,
            references: &self.references,
            relative_degrees,
        }
    }

    /// What tripped the loop, in the model's terms.
    pub fn fault_text(&self, reason: FaultReason) -> String {
        fault_text(reason, &self.state_names, &self.state_ranges, &self.encoders)
    }

    /// Whether the loop saturated command `j`.
    pub fn saturates(&self, j: usize, command: f64) -> bool {
        let limits = self.limits[j];
        saturate_with_status(command, limits.lo, limits.hi).1.contains(Status::SATURATED)
    }
}

/// Each state's declared range (`state x in [lo, hi]`), unbounded where it has none.
pub fn state_ranges(states: &[Variable]) -> Vec<Limits<f64>> {
    states.iter().map(|s| s.range.map_or(UNBOUNDED, |(lo, hi)| Limits { lo, hi })).collect()
}

/// The plant at one sample, as the loop's hardware.
#[derive(Debug)]
pub struct SimBoard<'a> {
    pub wiring: &'a Wiring,
    /// The true state, controller model order.
    pub x: &'a [f64],
    /// What the plant receives: the loop's command through the DAC, controller input
    /// order.
    pub applied: &'a mut [f64],
}

impl SliceBoard<f64> for SimBoard<'_> {
    fn read_counters(&mut self, raw: &mut [u32]) -> Status {
        for ((slot, counter), channel) in raw.iter_mut().zip(&self.wiring.counters).zip(&self.wiring.encoders) {
            *slot = counter.raw_counter(counter.angle_to_counts(self.x[channel.state]));
        }
        Status::empty()
    }

    fn read_states(&mut self, x: &mut [f64]) {
        for (i, seen) in x.iter_mut().enumerate() {
            if !self.wiring.by_encoder[i] {
                *seen = self.x[i];
            }
        }
    }

    fn reads_state(&self, i: usize) -> bool {
        !self.wiring.by_encoder.get(i).copied().unwrap_or(true)
    }

    fn write(&mut self, u: &[f64]) -> Status {
        let mut status = Status::empty();
        for ((applied, &u), dac) in self.applied.iter_mut().zip(u).zip(&self.wiring.dacs) {
            *applied = match dac {
                Some(dac) => {
                    let (q, s) = dac.quantize(u);
                    status |= s;
                    q
                }
                None => u,
            };
        }
        status
    }

    fn wait_for_tick(&mut self) -> bool {
        false
    }

    fn safe_state(&mut self) {}
}

/// A [`SimController`] as the loop runs it, keeping the command it gave (before the loop
/// saturates it).
pub struct Law<'a> {
    pub controller: &'a mut dyn SimController,
    pub commanded: Vec<f64>,
}

impl std::fmt::Debug for Law<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Law").field("controller", &self.controller.name()).field("commanded", &self.commanded).finish()
    }
}

impl<'a> Law<'a> {
    /// `controller`, with room for its `inputs` commands.
    pub fn new(controller: &'a mut dyn SimController, inputs: usize) -> Law<'a> {
        Law { controller, commanded: vec![0.0; inputs] }
    }
}

impl SliceController<f64> for Law<'_> {
    fn reset(&mut self) {
        self.controller.reset();
    }

    fn step(&mut self, x: &[f64], reference: &[f64], dt: f64, u: &mut [f64]) -> Status {
        let status = self.controller.step(x, reference, dt, u);
        self.commanded.copy_from_slice(u);
        status
    }
}

/// What one run's loop works in ([`LoopStorage`]), allocated once.
#[derive(Debug)]
pub struct LoopBuffers {
    axes: Vec<Axis<f64>>,
    raw: Vec<u32>,
    state: Vec<f64>,
    reference: Vec<f64>,
    command: Vec<f64>,
    progress: Progress<f64>,
}

impl LoopBuffers {
    /// Room for a loop over `encoders`, with a controller of `states` states, `inputs`
    /// inputs and a reference of `reference_len` values.
    pub fn new(encoders: &[EncoderChannel<f64>], states: usize, inputs: usize, reference_len: usize) -> LoopBuffers {
        LoopBuffers {
            // Any axis: SliceLoop::new makes each from its channel.
            axes: encoders.iter().filter_map(Axis::new).collect(),
            raw: vec![0; encoders.len()],
            state: vec![0.0; states],
            reference: vec![0.0; reference_len],
            command: vec![0.0; inputs],
            progress: Progress::default(),
        }
    }

    /// The loop of `config` over these buffers.
    pub fn control<'a>(
        &'a mut self,
        config: SliceConfig<'a, f64, MAX_MOVES>,
    ) -> Result<SliceLoop<'a, f64, MAX_MOVES>, LoopError> {
        let storage = LoopStorage {
            axes: &mut self.axes,
            raw: &mut self.raw,
            state: &mut self.state,
            reference: &mut self.reference,
            command: &mut self.command,
            progress: &mut self.progress,
        };
        SliceLoop::new(config, storage)
    }
}

/// What tripped a loop, in the model's terms: `names` and `ranges` are its states', by
/// index, `encoders` the loop's.
pub fn fault_text(
    reason: FaultReason,
    names: &[String],
    ranges: &[Limits<f64>],
    encoders: &[EncoderChannel<f64>],
) -> String {
    let name = |i: usize| names.get(i).map_or_else(|| format!("state {i}"), |n| format!("`{n}`"));
    match reason {
        FaultReason::NonFiniteMeasurement => "a measured state or the reference was not finite".to_string(),
        FaultReason::NonFiniteCommand => "the controller's command was not finite".to_string(),
        FaultReason::Singular => "the decoupling term vanished".to_string(),
        FaultReason::EncoderJump { encoder } => {
            let state = encoders.get(encoder).map_or(String::new(), |c| format!(" ({})", name(c.state)));
            format!("encoder {encoder}{state} moved more than its `max_jump_counts` in one sample")
        }
        FaultReason::OutOfRange { state } => match ranges.get(state) {
            Some(r) => format!("{} left its declared range [{}, {}]", name(state), r.lo, r.hi),
            None => format!("{} left its declared range", name(state)),
        },
        FaultReason::DeadlineMissed => {
            "a sample ran past its tick (on a rig: a stall longer than `timing.max_missed_periods` periods)".to_string()
        }
        FaultReason::Hardware => "a read from or a write to the hardware failed".to_string(),
        FaultReason::Other => "a flag the loop trips on".to_string(),
    }
}
