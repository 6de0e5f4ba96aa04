//! What a control loop needs from hardware ([`Board`]), and the one sampled loop every
//! target runs over it ([`ControlLoop`]).
//!
//! Why: the simulator, the Cortex-M firmware (a plant integrated on the MCU, or a real
//! STM32F4 with timers in encoder mode and PWM to an H-bridge) and a data-acquisition
//! card differ only in how counts are read, commands written and ticks waited for. The
//! loop (unwrap the counters, estimate the velocities, evaluate the reference, call the
//! [`Controller`], saturate, write) and its reaction to faults are written once, here.
//!
//! Per sample `k`, at `t_k = k dt`:
//!
//! ```text
//! raw_j     = board.read_counters()[j]               hardware counters, wrapping
//! count_j   = Encoder::update(raw_j)                 unwrapped; |delta| > bound: ENCODER_JUMP
//! x[state_j]    = count_j 2 pi / counts_per_rev      rad
//! x[velocity_j] = estimator_j(x[state_j])            k = 0: 0 (the estimator starts at rest)
//! ref       = [y_i*(t_k), ..., y_i*^(r_i)(t_k)] for each output i (Profile)
//! u         = saturate(controller.step(x, ref, dt), limits)
//! board.write(u)                                     or the safe output, on a fault
//! board.wait_for_tick()                              late: DEADLINE_MISSED
//! ```
//!
//! A state no encoder reads or estimates is 0 (a board that measures more overrides
//! [`Board::read_states`] and [`Board::reads_state`]).
//!
//! **Sizes.** The loop is written once, in [`SliceLoop`], over slices the caller owns
//! ([`LoopStorage`]), with the hardware and the controller behind [`SliceBoard`] and
//! [`SliceController`]: a target that loads its model at run time (`liectl run` on a
//! data-acquisition card) allocates that storage once and runs it. [`ControlLoop`] is the
//! same loop over arrays it owns, its sizes const generics, for [`Board`] and
//! [`Controller`] (the firmware); each of its calls lends its arrays to a [`SliceLoop`].
//!
//! **Faults.** A sample whose status intersects [`LoopConfig::trip`] (by default:
//! [`Status::NON_FINITE`] in the measured state, the reference or the command,
//! [`Status::SINGULAR`] from the controller, [`Status::ENCODER_JUMP`],
//! [`Status::DEADLINE_MISSED`], [`Status::HARDWARE`] from a [`SliceBoard`] whose read or
//! write failed) *trips* the loop: it writes the safe output (each input's
//! 0 clamped into its limits), calls [`Board::safe_state`], and records the first
//! [`Fault`] (sample, time and reason). A tripped loop stays safe, writing the safe output
//! every sample and still reading the sensors, until [`ControlLoop::clear_fault`]: a rig
//! must not start moving again by itself after an encoder slipped or a deadline went by.
//!
//! Invariant: nothing here panics or allocates; every substituted value is reported.

use crate::control::{Controller, Limits};
use crate::estimator::{ImplicitLevant, Levant, LevantConfig, LowPassConfig, LowPassDifferentiator};
use crate::sensor::{Encoder, EncoderConfig, saturate_with_status};
use crate::trajectory::Profile;
use crate::{Real, Status};

/// The hardware a control loop runs on: `ENCODERS` position counters in, `INPUTS`
/// actuator commands out, a periodic tick.
pub trait Board<T: Real, const ENCODERS: usize, const INPUTS: usize> {
    /// The raw hardware counters, as they read now (they may wrap; see
    /// [`EncoderConfig::counter_bits`]).
    fn read_counters(&mut self) -> [u32; ENCODERS];

    /// Fills in states the board measures directly (not through an encoder); called after
    /// the encoders and estimators have written theirs. The default does nothing.
    fn read_states(&mut self, _x: &mut [T]) {}

    /// Whether [`read_states`](Self::read_states) measures state `i`, so that the loop
    /// checks it against its declared range. The default: none.
    fn reads_state(&self, _i: usize) -> bool {
        false
    }

    /// Applies the actuator commands (volts, or whatever unit the model's inputs have),
    /// already saturated to the loop's limits; held until the next write.
    fn write(&mut self, u: &[T; INPUTS]);

    /// Waits for the next tick of the sample clock. Returns `true` if the tick had
    /// already gone by when this was called (the sample took longer than its period).
    fn wait_for_tick(&mut self) -> bool;

    /// Puts every output in its safe state (amplifiers disabled, duty 0). Called once when
    /// the loop trips; the loop keeps writing the safe command after that.
    fn safe_state(&mut self);
}

/// A velocity estimator for one encoder (see [`crate::estimator`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EstimatorConfig<T> {
    /// Backward difference followed by a first-order low-pass with this cutoff, Hz.
    LowPass { cutoff_hz: T },
    /// Levant's first-order differentiator; `lipschitz` bounds the angle's second
    /// derivative, rad/s^2.
    Levant { lipschitz: T },
    /// The same differentiator discretized by implicit Euler.
    ImplicitLevant { lipschitz: T },
}

/// One position sensor: the counter it reads and the states it produces.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EncoderChannel<T> {
    pub config: EncoderConfig,
    /// The state (controller model index) that is this encoder's angle, rad.
    pub state: usize,
    /// The state that is this angle's rate, estimated, if any.
    pub velocity: Option<usize>,
    pub estimator: EstimatorConfig<T>,
    /// The count the axis is at when the loop starts (homing; 0 for an axis started at its
    /// zero).
    pub home_count: i64,
}

/// Why a loop tripped: the flags of the sample that tripped it, and where they came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaultReason {
    /// A measured state or the reference was not finite.
    NonFiniteMeasurement,
    /// The controller's command was not finite (or it reported `NON_FINITE`).
    NonFiniteCommand,
    /// The controller reported a vanishing decoupling term.
    Singular,
    /// This encoder's count changed by more than its bound in one sample.
    EncoderJump { encoder: usize },
    /// This measured state was outside its declared range.
    OutOfRange { state: usize },
    /// The sample ran past its tick.
    DeadlineMissed,
    /// A read from or a write to the hardware failed.
    Hardware,
    /// Another flag the configuration trips on.
    Other,
}

/// The first fault of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fault<T> {
    /// The sample `k` it happened at.
    pub sample: u32,
    /// `t_k`, s.
    pub time: T,
    pub reason: FaultReason,
    /// Every flag of that sample.
    pub status: Status,
}

/// Everything fixed about a loop.
#[derive(Clone, Copy, Debug)]
pub struct LoopConfig<T: 'static, const ENCODERS: usize, const INPUTS: usize> {
    /// The sample time, s.
    pub dt: T,
    pub encoders: [EncoderChannel<T>; ENCODERS],
    /// Each input's limits; the command is clamped to them ([`Status::SATURATED`]).
    pub limits: [Limits<T>; INPUTS],
    /// Each state's declared range (`state x in [lo, hi]`; infinite where none), by state
    /// index, or empty: a measured state (read by an encoder or estimated from one, or
    /// [`Board::reads_state`]) outside its range is [`Status::OUT_OF_RANGE`].
    pub state_ranges: &'static [Limits<T>],
    /// The flags that trip the loop (see the module doc); [`LoopConfig::DEFAULT_TRIP`].
    pub trip: Status,
}

impl<T: 'static, const ENCODERS: usize, const INPUTS: usize> LoopConfig<T, ENCODERS, INPUTS> {
    /// `NON_FINITE | SINGULAR | ENCODER_JUMP | DEADLINE_MISSED | HARDWARE | BAD_DT |
    /// OUT_OF_RANGE`. Saturation is normal operation and an estimator's reset is not a
    /// fault.
    pub const DEFAULT_TRIP: Status = Status::from_bits(
        Status::NON_FINITE.bits()
            | Status::BAD_DT.bits()
            | Status::OUT_OF_RANGE.bits()
            | Status::SINGULAR.bits()
            | Status::ENCODER_JUMP.bits()
            | Status::DEADLINE_MISSED.bits()
            | Status::HARDWARE.bits(),
    );
}

/// What one sample saw and did, for logging.
#[derive(Clone, Copy, Debug)]
pub struct Sample<T, const STATES: usize, const INPUTS: usize, const REF_LEN: usize> {
    /// `k`.
    pub index: u32,
    /// `t_k`, s.
    pub time: T,
    /// The state the controller saw.
    pub state: [T; STATES],
    pub reference: [T; REF_LEN],
    /// The command written (saturated; the safe output when tripped).
    pub command: [T; INPUTS],
    /// Every flag of this sample: sensors, reference, controller, saturation, deadline.
    pub status: Status,
    /// Whether the loop is tripped after this sample.
    pub tripped: bool,
}

#[derive(Clone, Copy, Debug)]
enum Estimator<T> {
    LowPass(LowPassDifferentiator<T>),
    Levant(Levant<T, 2>),
    ImplicitLevant(ImplicitLevant<T>),
}

impl<T: Real> Estimator<T> {
    fn new(config: EstimatorConfig<T>) -> Self {
        match config {
            EstimatorConfig::LowPass { cutoff_hz } => {
                Estimator::LowPass(LowPassDifferentiator::new(LowPassConfig { cutoff_hz }))
            }
            EstimatorConfig::Levant { lipschitz } => Estimator::Levant(Levant::new(LevantConfig::new(lipschitz))),
            EstimatorConfig::ImplicitLevant { lipschitz } => {
                Estimator::ImplicitLevant(ImplicitLevant::new(LevantConfig::new(lipschitz)))
            }
        }
    }

    fn reset(&mut self, position: T) {
        match self {
            Estimator::LowPass(d) => d.reset(position),
            Estimator::Levant(d) => d.reset(position),
            Estimator::ImplicitLevant(d) => d.reset(position),
        }
    }

    fn update(&mut self, position: T, dt: T) -> (T, Status) {
        let estimate = match self {
            Estimator::LowPass(d) => d.update(position, dt),
            Estimator::Levant(d) => d.update(position, dt),
            Estimator::ImplicitLevant(d) => d.update(position, dt),
        };
        (estimate.velocity(), estimate.status)
    }
}

/// One encoder's running state: its unwrapped count and its velocity estimator.
#[derive(Clone, Copy, Debug)]
pub struct Axis<T> {
    encoder: Encoder,
    estimator: Estimator<T>,
}

impl<T: Real> Axis<T> {
    /// `None` if the encoder's configuration is invalid ([`Encoder::new`]).
    pub fn new(channel: &EncoderChannel<T>) -> Option<Self> {
        Some(Axis { encoder: Encoder::new(channel.config)?, estimator: Estimator::new(channel.estimator) })
    }

    /// The encoder, with its unwrapped count.
    pub fn encoder(&self) -> &Encoder {
        &self.encoder
    }
}

/// Where a loop is: the next sample's index, the first fault, the flags seen.
#[derive(Clone, Copy, Debug)]
pub struct Progress<T> {
    sample: u32,
    fault: Option<Fault<T>>,
    seen: Status,
}

impl<T> Default for Progress<T> {
    fn default() -> Self {
        Progress { sample: 0, fault: None, seen: Status::empty() }
    }
}

/// The hardware as [`SliceLoop`] sees it: [`Board`] with its sizes known at run time (a
/// data-acquisition card configured from a file). The slices have the loop's lengths.
pub trait SliceBoard<T> {
    /// Fills `raw` (one entry per encoder) with the hardware counters
    /// ([`Board::read_counters`]). A counter that cannot be read keeps its last value and
    /// the result has [`Status::HARDWARE`].
    fn read_counters(&mut self, raw: &mut [u32]) -> Status;

    /// [`Board::read_states`].
    fn read_states(&mut self, _x: &mut [T]) {}

    /// [`Board::reads_state`].
    fn reads_state(&self, _i: usize) -> bool {
        false
    }

    /// [`Board::write`]: one command per input; [`Status::HARDWARE`] if a write failed.
    fn write(&mut self, u: &[T]) -> Status;

    /// [`Board::wait_for_tick`].
    fn wait_for_tick(&mut self) -> bool;

    /// [`Board::safe_state`].
    fn safe_state(&mut self);
}

/// A controller as [`SliceLoop`] runs it: [`Controller`] with its sizes known at run time
/// (an interpreted controller).
pub trait SliceController<T> {
    /// [`Controller::reset`].
    fn reset(&mut self);

    /// One control sample ([`Controller::step`]): writes the command into `u` and returns
    /// the step's status.
    fn step(&mut self, x: &[T], reference: &[T], dt: T, u: &mut [T]) -> Status;
}

/// Everything fixed about a [`SliceLoop`]: [`LoopConfig`] and the references, borrowed.
#[derive(Clone, Copy, Debug)]
pub struct SliceConfig<'a, T, const MOVES: usize> {
    /// The sample time, s.
    pub dt: T,
    pub encoders: &'a [EncoderChannel<T>],
    /// Each input's limits.
    pub limits: &'a [Limits<T>],
    /// [`LoopConfig::state_ranges`].
    pub state_ranges: &'a [Limits<T>],
    /// The flags that trip the loop ([`LoopConfig::DEFAULT_TRIP`]).
    pub trip: Status,
    /// Output `i`'s reference, of which the controller gets derivatives up to
    /// `relative_degrees[i]`.
    pub references: &'a [Profile<T, MOVES>],
    pub relative_degrees: &'a [usize],
}

/// What a [`SliceLoop`] works in: one [`Axis`] and one raw counter per encoder, the state,
/// reference and command of the current sample, and the loop's [`Progress`].
#[derive(Debug)]
pub struct LoopStorage<'a, T> {
    pub axes: &'a mut [Axis<T>],
    pub raw: &'a mut [u32],
    pub state: &'a mut [T],
    pub reference: &'a mut [T],
    pub command: &'a mut [T],
    pub progress: &'a mut Progress<T>,
}

/// What [`SliceLoop::step`] returns; the sample's state, reference and command are in
/// [`SliceLoop::state`], [`SliceLoop::reference`] and [`SliceLoop::command`].
#[derive(Clone, Copy, Debug)]
pub struct SliceSample<T> {
    /// `k`.
    pub index: u32,
    /// `t_k`, s.
    pub time: T,
    /// Every flag of this sample.
    pub status: Status,
    /// Whether the loop is tripped after this sample.
    pub tripped: bool,
}

/// The sampled control loop over borrowed storage, for sizes known only at run time: what
/// [`ControlLoop`] runs (it is this loop over its own arrays), and what a target that loads
/// its model at run time runs over storage it allocated once.
#[derive(Debug)]
pub struct SliceLoop<'a, T, const MOVES: usize> {
    config: SliceConfig<'a, T, MOVES>,
    storage: LoopStorage<'a, T>,
}

/// Why a loop cannot be built (checked before it runs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LoopError {
    /// `dt` is not finite and positive.
    SampleTime,
    /// An encoder's configuration is invalid ([`Encoder::new`]).
    Encoder { encoder: usize },
    /// An encoder names a state beyond the controller's.
    State { encoder: usize },
    /// `sum(r_i + 1)` is not the reference's length.
    ReferenceLength,
    /// A [`LoopStorage`] slice's length does not fit the configuration (one axis and raw
    /// counter per encoder, one command per limit, one reference per relative degree).
    Storage,
}

impl<'a, T: Real, const MOVES: usize> SliceLoop<'a, T, MOVES> {
    /// A loop over `storage`, whose axes are (re)made from `config.encoders`; the
    /// controller has `storage.state.len()` states, `storage.command.len()` inputs and
    /// a reference of `storage.reference.len()` values.
    pub fn new(config: SliceConfig<'a, T, MOVES>, storage: LoopStorage<'a, T>) -> Result<Self, LoopError> {
        let encoders = config.encoders.len();
        let lengths_fit = storage.axes.len() == encoders
            && storage.raw.len() == encoders
            && storage.command.len() == config.limits.len()
            && config.references.len() == config.relative_degrees.len();
        if !lengths_fit {
            return Err(LoopError::Storage);
        }
        if !(config.dt.is_finite() && config.dt > T::ZERO) {
            return Err(LoopError::SampleTime);
        }
        if config.relative_degrees.iter().map(|r| r + 1).sum::<usize>() != storage.reference.len() {
            return Err(LoopError::ReferenceLength);
        }
        let states = storage.state.len();
        for (j, (channel, axis)) in config.encoders.iter().zip(storage.axes.iter_mut()).enumerate() {
            *axis = Axis::new(channel).ok_or(LoopError::Encoder { encoder: j })?;
            if channel.state >= states || channel.velocity.is_some_and(|v| v >= states) {
                return Err(LoopError::State { encoder: j });
            }
        }
        Ok(SliceLoop { config, storage })
    }

    /// [`ControlLoop::start`].
    pub fn start<B, C>(&mut self, board: &mut B, controller: &mut C)
    where
        B: SliceBoard<T> + ?Sized,
        C: SliceController<T> + ?Sized,
    {
        let storage = &mut self.storage;
        // A failed read here homes at the held value; the first sample reports it.
        let _ = board.read_counters(storage.raw);
        for ((axis, channel), &raw) in storage.axes.iter_mut().zip(self.config.encoders).zip(storage.raw.iter()) {
            axis.encoder.reset(raw, channel.home_count);
            axis.estimator.reset(axis.encoder.counts_to_angle::<T>(channel.home_count));
        }
        controller.reset();
        *storage.progress = Progress::default();
    }

    /// [`ControlLoop::step`]: one sample (see the module doc).
    pub fn step<B, C>(&mut self, board: &mut B, controller: &mut C) -> SliceSample<T>
    where
        B: SliceBoard<T> + ?Sized,
        C: SliceController<T> + ?Sized,
    {
        let config = self.config;
        let s = &mut self.storage;
        let dt = config.dt;
        let index = s.progress.sample;
        let time = T::from_f64(index as f64 * dt.to_f64());
        let mut status = Status::empty();
        let mut reason = None;

        // Sensors.
        s.state.fill(T::ZERO);
        let hardware = board.read_counters(s.raw);
        if hardware.contains(Status::HARDWARE) {
            reason = Some(FaultReason::Hardware);
        }
        status |= hardware;
        let axes = s.axes.iter_mut().zip(config.encoders).zip(s.raw.iter());
        for (j, ((axis, channel), &raw)) in axes.enumerate() {
            let (count, flags) = axis.encoder.update(raw);
            if flags.contains(Status::ENCODER_JUMP) && reason.is_none() {
                reason = Some(FaultReason::EncoderJump { encoder: j });
            }
            status |= flags;
            let angle = axis.encoder.counts_to_angle::<T>(count);
            if let Some(x) = s.state.get_mut(channel.state) {
                *x = angle;
            }
            if let Some(v) = channel.velocity {
                let velocity = if index == 0 {
                    T::ZERO
                } else {
                    let (velocity, flags) = axis.estimator.update(angle, dt);
                    status |= flags;
                    velocity
                };
                if let Some(x) = s.state.get_mut(v) {
                    *x = velocity;
                }
            }
        }
        board.read_states(s.state);

        // Reference.
        s.reference.fill(T::ZERO);
        let mut offset = 0;
        for (profile, &degree) in config.references.iter().zip(config.relative_degrees) {
            let slot = s.reference.get_mut(offset..offset + degree + 1).unwrap_or(&mut []);
            status |= profile.eval(time, slot);
            offset += degree + 1;
        }
        if !(s.state.iter().all(|v| v.is_finite()) && s.reference.iter().all(|v| v.is_finite())) {
            status |= Status::NON_FINITE;
            reason = reason.or(Some(FaultReason::NonFiniteMeasurement));
        }
        // Declared ranges, on the states measured (the others are 0 here).
        for (i, (&x, range)) in s.state.iter().zip(config.state_ranges).enumerate() {
            let by_encoder = config.encoders.iter().any(|c| c.state == i || c.velocity == Some(i));
            let measured = by_encoder || board.reads_state(i);
            if measured && x.is_finite() && !(range.lo <= x && x <= range.hi) {
                status |= Status::OUT_OF_RANGE;
                reason = reason.or(Some(FaultReason::OutOfRange { state: i }));
            }
        }

        // Controller and saturation.
        let controller_status = controller.step(s.state, s.reference, dt, s.command);
        status |= controller_status;
        if controller_status.contains(Status::SINGULAR) {
            reason = reason.or(Some(FaultReason::Singular));
        }
        for (u, limits) in s.command.iter_mut().zip(config.limits) {
            if !u.is_finite() {
                reason = reason.or(Some(FaultReason::NonFiniteCommand));
            }
            let (v, flags) = saturate_with_status(*u, limits.lo, limits.hi);
            *u = v;
            status |= flags;
        }
        if controller_status.contains(Status::NON_FINITE) {
            reason = reason.or(Some(FaultReason::NonFiniteCommand));
        }

        let trips = |status: Status| status.intersects(config.trip);
        if s.progress.fault.is_none() && trips(status) {
            s.progress.fault =
                Some(Fault { sample: index, time, reason: reason.unwrap_or(FaultReason::Other), status });
            board.safe_state();
        }
        let write_safe = |command: &mut [T]| {
            for (u, limits) in command.iter_mut().zip(config.limits) {
                *u = limits.safe();
            }
        };
        if s.progress.fault.is_some() {
            write_safe(s.command);
        }
        let written = board.write(s.command);
        status |= written;
        if s.progress.fault.is_none() && trips(written) {
            s.progress.fault = Some(Fault { sample: index, time, reason: FaultReason::Hardware, status });
            board.safe_state();
            write_safe(s.command);
            let _ = board.write(s.command);
        }

        if board.wait_for_tick() {
            status |= Status::DEADLINE_MISSED;
            if s.progress.fault.is_none() && trips(status) {
                s.progress.fault = Some(Fault { sample: index, time, reason: FaultReason::DeadlineMissed, status });
                board.safe_state();
                write_safe(s.command);
                let _ = board.write(s.command);
            }
        }
        s.progress.seen |= status;
        s.progress.sample = s.progress.sample.saturating_add(1);
        SliceSample { index, time, status, tripped: s.progress.fault.is_some() }
    }

    /// [`ControlLoop::clear_fault`].
    pub fn clear_fault<C: SliceController<T> + ?Sized>(&mut self, controller: &mut C) {
        self.storage.progress.fault = None;
        controller.reset();
        for axis in self.storage.axes.iter_mut() {
            axis.estimator.reset(axis.encoder.angle::<T>());
        }
    }

    /// The state the controller saw at the last sample.
    pub fn state(&self) -> &[T] {
        self.storage.state
    }

    /// The last sample's reference.
    pub fn reference(&self) -> &[T] {
        self.storage.reference
    }

    /// The command the last sample wrote (saturated; the safe output when tripped).
    pub fn command(&self) -> &[T] {
        self.storage.command
    }

    /// The encoders, with their unwrapped counts.
    pub fn axes(&self) -> &[Axis<T>] {
        self.storage.axes
    }

    /// [`ControlLoop::fault`].
    pub fn fault(&self) -> Option<Fault<T>> {
        self.storage.progress.fault
    }

    /// [`ControlLoop::status_seen`].
    pub fn status_seen(&self) -> Status {
        self.storage.progress.seen
    }

    /// [`ControlLoop::samples`].
    pub fn samples(&self) -> u32 {
        self.storage.progress.sample
    }
}

/// The sampled control loop: `ENCODERS` encoders, a controller with `STATES` states,
/// `INPUTS` inputs and a reference of `REF_LEN` values for `OUTPUTS` outputs, each
/// output's reference a [`Profile`] of up to `MOVES` segments. It is a [`SliceLoop`] over
/// arrays it owns.
#[derive(Debug)]
pub struct ControlLoop<
    T: 'static,
    C,
    const ENCODERS: usize,
    const STATES: usize,
    const INPUTS: usize,
    const REF_LEN: usize,
    const OUTPUTS: usize,
    const MOVES: usize,
> {
    config: LoopConfig<T, ENCODERS, INPUTS>,
    controller: C,
    references: [Profile<T, MOVES>; OUTPUTS],
    relative_degrees: [usize; OUTPUTS],
    axes: [Axis<T>; ENCODERS],
    progress: Progress<T>,
}

/// Buffers for one sample of a [`ControlLoop`].
struct Buffers<T, const ENCODERS: usize, const STATES: usize, const INPUTS: usize, const REF_LEN: usize> {
    raw: [u32; ENCODERS],
    state: [T; STATES],
    reference: [T; REF_LEN],
    command: [T; INPUTS],
}

impl<T: Real, const ENCODERS: usize, const STATES: usize, const INPUTS: usize, const REF_LEN: usize>
    Buffers<T, ENCODERS, STATES, INPUTS, REF_LEN>
{
    fn new() -> Self {
        Buffers {
            raw: [0; ENCODERS],
            state: [T::ZERO; STATES],
            reference: [T::ZERO; REF_LEN],
            command: [T::ZERO; INPUTS],
        }
    }
}

/// A [`Board`] seen as a [`SliceBoard`].
struct FixedBoard<'b, B, const ENCODERS: usize, const INPUTS: usize>(&'b mut B);

impl<T: Real, B: Board<T, ENCODERS, INPUTS>, const ENCODERS: usize, const INPUTS: usize> SliceBoard<T>
    for FixedBoard<'_, B, ENCODERS, INPUTS>
{
    fn read_counters(&mut self, raw: &mut [u32]) -> Status {
        for (slot, value) in raw.iter_mut().zip(self.0.read_counters()) {
            *slot = value;
        }
        Status::empty()
    }

    fn read_states(&mut self, x: &mut [T]) {
        self.0.read_states(x);
    }

    fn reads_state(&self, i: usize) -> bool {
        self.0.reads_state(i)
    }

    fn write(&mut self, u: &[T]) -> Status {
        self.0.write(&padded(u));
        Status::empty()
    }

    fn wait_for_tick(&mut self) -> bool {
        self.0.wait_for_tick()
    }

    fn safe_state(&mut self) {
        self.0.safe_state();
    }
}

/// A [`Controller`] seen as a [`SliceController`].
struct FixedController<'c, C, const STATES: usize, const INPUTS: usize, const REF_LEN: usize>(&'c mut C);

impl<T: Real, C, const STATES: usize, const INPUTS: usize, const REF_LEN: usize> SliceController<T>
    for FixedController<'_, C, STATES, INPUTS, REF_LEN>
where
    C: Controller<T, STATES, INPUTS, REF_LEN>,
{
    fn reset(&mut self) {
        self.0.reset();
    }

    fn step(&mut self, x: &[T], reference: &[T], dt: T, u: &mut [T]) -> Status {
        let command = self.0.step(&padded(x), &padded(reference), dt);
        for (slot, value) in u.iter_mut().zip(command) {
            *slot = value;
        }
        self.0.status()
    }
}

/// `values` as an array (the loop's slices have the array's length; a missing entry is 0).
fn padded<T: Real, const N: usize>(values: &[T]) -> [T; N] {
    core::array::from_fn(|i| values.get(i).copied().unwrap_or(T::ZERO))
}

impl<
    T: Real,
    C: Controller<T, STATES, INPUTS, REF_LEN>,
    const ENCODERS: usize,
    const STATES: usize,
    const INPUTS: usize,
    const REF_LEN: usize,
    const OUTPUTS: usize,
    const MOVES: usize,
> ControlLoop<T, C, ENCODERS, STATES, INPUTS, REF_LEN, OUTPUTS, MOVES>
{
    /// A loop over `controller`, with the reference of output `i` given by
    /// `references[i]`, of which the controller gets derivatives up to
    /// `relative_degrees[i]`.
    pub fn new(
        config: LoopConfig<T, ENCODERS, INPUTS>,
        controller: C,
        references: [Profile<T, MOVES>; OUTPUTS],
        relative_degrees: [usize; OUTPUTS],
    ) -> Result<Self, LoopError> {
        // Any valid axis; SliceLoop::new makes each from its channel.
        let placeholder = EncoderChannel {
            config: EncoderConfig { counts_per_rev: 1, counter_bits: 32, max_jump_counts: 0 },
            state: 0,
            velocity: None,
            estimator: EstimatorConfig::LowPass { cutoff_hz: T::ONE },
            home_count: 0,
        };
        let mut axes = [Axis::new(&placeholder).ok_or(LoopError::Encoder { encoder: 0 })?; ENCODERS];
        let mut progress = Progress::default();
        let mut buffers = Buffers::<T, ENCODERS, STATES, INPUTS, REF_LEN>::new();
        let slice_config = slice_config(&config, &references, &relative_degrees);
        SliceLoop::new(slice_config, storage(&mut axes, &mut progress, &mut buffers))?;
        Ok(ControlLoop { config, controller, references, relative_degrees, axes, progress })
    }

    /// Homes the encoders at the board's current counters (each at its
    /// [`EncoderChannel::home_count`]), starts the estimators at rest there, resets the
    /// controller and the sample clock, and clears any fault.
    pub fn start<B: Board<T, ENCODERS, INPUTS>>(&mut self, board: &mut B) {
        let mut buffers = Buffers::<T, ENCODERS, STATES, INPUTS, REF_LEN>::new();
        let mut controller = FixedController::<C, STATES, INPUTS, REF_LEN>(&mut self.controller);
        let config = slice_config(&self.config, &self.references, &self.relative_degrees);
        let storage = storage(&mut self.axes, &mut self.progress, &mut buffers);
        SliceLoop { config, storage }.start(&mut FixedBoard(board), &mut controller);
    }

    /// One sample: read, estimate, reference, step, saturate, write, then wait for the
    /// next tick (see the module doc).
    pub fn step<B: Board<T, ENCODERS, INPUTS>>(&mut self, board: &mut B) -> Sample<T, STATES, INPUTS, REF_LEN> {
        let mut buffers = Buffers::<T, ENCODERS, STATES, INPUTS, REF_LEN>::new();
        let mut controller = FixedController::<C, STATES, INPUTS, REF_LEN>(&mut self.controller);
        let config = slice_config(&self.config, &self.references, &self.relative_degrees);
        let storage = storage(&mut self.axes, &mut self.progress, &mut buffers);
        let sample = SliceLoop { config, storage }.step(&mut FixedBoard(board), &mut controller);
        Sample {
            index: sample.index,
            time: sample.time,
            state: buffers.state,
            reference: buffers.reference,
            command: buffers.command,
            status: sample.status,
            tripped: sample.tripped,
        }
    }

    /// The first fault since [`start`](Self::start) or the last
    /// [`clear_fault`](Self::clear_fault).
    pub fn fault(&self) -> Option<Fault<T>> {
        self.progress.fault
    }

    /// Resumes control after a fault: the controller starts over (integrals zero), and the
    /// estimators at rest at the current angles. The encoders keep their counts.
    pub fn clear_fault(&mut self) {
        let mut buffers = Buffers::<T, ENCODERS, STATES, INPUTS, REF_LEN>::new();
        let mut controller = FixedController::<C, STATES, INPUTS, REF_LEN>(&mut self.controller);
        let config = slice_config(&self.config, &self.references, &self.relative_degrees);
        let storage = storage(&mut self.axes, &mut self.progress, &mut buffers);
        SliceLoop { config, storage }.clear_fault(&mut controller);
    }

    /// Every flag seen since [`start`](Self::start).
    pub fn status_seen(&self) -> Status {
        self.progress.seen
    }

    /// The controller (for its telemetry, or to retune it).
    pub fn controller(&self) -> &C {
        &self.controller
    }

    /// The controller, mutably.
    pub fn controller_mut(&mut self) -> &mut C {
        &mut self.controller
    }

    /// The next sample's index `k`.
    pub fn samples(&self) -> u32 {
        self.progress.sample
    }
}

fn slice_config<'a, T: Copy + 'static, const ENCODERS: usize, const INPUTS: usize, const MOVES: usize>(
    config: &'a LoopConfig<T, ENCODERS, INPUTS>,
    references: &'a [Profile<T, MOVES>],
    relative_degrees: &'a [usize],
) -> SliceConfig<'a, T, MOVES> {
    SliceConfig {
        dt: config.dt,
        encoders: &config.encoders,
        limits: &config.limits,
        state_ranges: config.state_ranges,
        trip: config.trip,
        references,
        relative_degrees,
    }
}

fn storage<'a, T, const ENCODERS: usize, const STATES: usize, const INPUTS: usize, const REF_LEN: usize>(
    axes: &'a mut [Axis<T>],
    progress: &'a mut Progress<T>,
    buffers: &'a mut Buffers<T, ENCODERS, STATES, INPUTS, REF_LEN>,
) -> LoopStorage<'a, T> {
    LoopStorage {
        axes,
        raw: &mut buffers.raw,
        state: &mut buffers.state,
        reference: &mut buffers.reference,
        command: &mut buffers.command,
        progress,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::Telemetry;
    use core::f64::consts::TAU;

    /// A double integrator `theta'' = u` behind a 12-bit wrapping counter: the board is
    /// the plant, integrated exactly over each tick with the command held.
    struct SimBoard {
        theta: f64,
        omega: f64,
        u: f64,
        dt: f64,
        counts_per_rev: f64,
        /// Counts added to the reading from this sample on (a slipping encoder).
        glitch: Option<(u32, i64)>,
        late_at: Option<u32>,
        ticks: u32,
        safe_calls: u32,
        writes: [f64; 512],
        /// The board measures the rate itself (`read_states`), not the loop's estimator.
        reads_rate: bool,
    }

    impl SimBoard {
        fn new() -> Self {
            SimBoard {
                theta: 0.0,
                omega: 0.0,
                u: 0.0,
                dt: 1e-3,
                counts_per_rev: 4000.0,
                glitch: None,
                late_at: None,
                ticks: 0,
                safe_calls: 0,
                writes: [0.0; 512],
                reads_rate: false,
            }
        }
    }

    impl Board<f64, 1, 1> for SimBoard {
        fn read_counters(&mut self) -> [u32; 1] {
            let mut count = libm::floor(self.theta / TAU * self.counts_per_rev) as i64;
            if let Some((from, extra)) = self.glitch
                && self.ticks >= from
            {
                count += extra;
            }
            [(count as u64 & 0xfff) as u32]
        }

        fn read_states(&mut self, x: &mut [f64]) {
            if self.reads_rate {
                x[1] = self.omega;
            }
        }

        fn reads_state(&self, i: usize) -> bool {
            self.reads_rate && i == 1
        }

        fn write(&mut self, u: &[f64; 1]) {
            self.u = u[0];
            if let Some(slot) = self.writes.get_mut(self.ticks as usize) {
                *slot = u[0];
            }
        }

        fn wait_for_tick(&mut self) -> bool {
            let h = self.dt;
            self.theta += self.omega * h + 0.5 * self.u * h * h;
            self.omega += self.u * h;
            self.ticks += 1;
            self.late_at == Some(self.ticks - 1)
        }

        fn safe_state(&mut self) {
            self.safe_calls += 1;
        }
    }

    /// PD on theta with the reference's acceleration fed forward; `bad_at` makes the
    /// command NaN or the status SINGULAR at that sample.
    struct Pd {
        status: Status,
        steps: u32,
        nan_at: Option<u32>,
        singular_at: Option<u32>,
    }

    impl Controller<f64, 2, 1, 3> for Pd {
        fn reset(&mut self) {
            self.steps = 0;
        }

        fn step(&mut self, x: &[f64; 2], r: &[f64; 3], _dt: f64) -> [f64; 1] {
            let k = self.steps;
            self.steps += 1;
            self.status = Status::empty();
            if self.singular_at == Some(k) {
                self.status = Status::SINGULAR;
                return [0.0];
            }
            if self.nan_at == Some(k) {
                return [f64::NAN];
            }
            [r[2] - 400.0 * (x[0] - r[0]) - 40.0 * (x[1] - r[1])]
        }

        fn status(&self) -> Status {
            self.status
        }

        fn telemetry(&self) -> Telemetry<f64> {
            Telemetry::default()
        }
    }

    fn control_loop(controller: Pd) -> ControlLoop<f64, Pd, 1, 2, 1, 3, 1, 2> {
        let config = LoopConfig {
            dt: 1e-3,
            encoders: [EncoderChannel {
                config: EncoderConfig { counts_per_rev: 4000, counter_bits: 12, max_jump_counts: 100 },
                state: 0,
                velocity: Some(1),
                estimator: EstimatorConfig::LowPass { cutoff_hz: 50.0 },
                home_count: 0,
            }],
            limits: [Limits { lo: -50.0, hi: 50.0 }],
            state_ranges: &[],
            trip: LoopConfig::<f64, 1, 1>::DEFAULT_TRIP,
        };
        let mut reference = Profile::new(2, 0.0).unwrap();
        reference.push_move(0.1, 0.5, 3.0).unwrap();
        ControlLoop::new(config, controller, [reference], [2]).unwrap()
    }

    fn pd() -> Pd {
        Pd { status: Status::empty(), steps: 0, nan_at: None, singular_at: None }
    }

    fn run(board: &mut SimBoard, lp: &mut ControlLoop<f64, Pd, 1, 2, 1, 3, 1, 2>, samples: u32) -> f64 {
        lp.start(board);
        let mut max_error = 0.0f64;
        for _ in 0..samples {
            let s = lp.step(board);
            max_error = max_error.max((board.theta - s.reference[0]).abs());
        }
        max_error
    }

    #[test]
    fn tracks_through_counter_wraps() {
        // Homed at one revolution (raw 4000 of the 12-bit counter's 4096), the move of
        // 1 rad (637 counts) wraps the counter.
        let mut board = SimBoard::new();
        board.theta = 4000.0 / 4000.0 * TAU; // one revolution: raw 4000, near the wrap
        let mut lp = control_loop(pd());
        lp.config.encoders[0].home_count = 4000;
        let mut reference = Profile::new(2, TAU).unwrap();
        reference.push_move(0.1, 1.0, TAU + 1.0).unwrap();
        lp.references = [reference];
        let max_error = run(&mut board, &mut lp, 2000);
        assert!(lp.fault().is_none(), "{:?}", lp.fault());
        assert!(max_error < 0.05, "{max_error}");
        assert!((board.theta - (TAU + 1.0)).abs() < 3e-3, "{}", board.theta);
        assert_eq!(lp.samples(), 2000);
        assert!(!lp.status_seen().intersects(LoopConfig::<f64, 1, 1>::DEFAULT_TRIP));
    }

    #[test]
    fn an_encoder_jump_trips_to_the_safe_output() {
        let mut board = SimBoard::new();
        board.glitch = Some((300, 500));
        let mut lp = control_loop(pd());
        run(&mut board, &mut lp, 400);
        let fault = lp.fault().expect("tripped");
        assert_eq!(fault.sample, 300);
        assert_eq!(fault.reason, FaultReason::EncoderJump { encoder: 0 });
        assert!(fault.status.contains(Status::ENCODER_JUMP));
        assert!((fault.time - 0.3).abs() < 1e-12);
        assert_eq!(board.safe_calls, 1);
        // Safe from the faulty sample on, though the reading is plausible again.
        assert!(board.writes[150..300].iter().all(|&u| u != 0.0));
        assert!(board.writes[300..400].iter().all(|&u| u == 0.0));
        assert_eq!(board.u, 0.0);
    }

    #[test]
    fn a_measured_state_out_of_its_range_trips() {
        // The move to 3 rad leaves the declared [-1, 2] of the angle.
        let mut board = SimBoard::new();
        let mut lp = control_loop(pd());
        lp.config.state_ranges = &[Limits { lo: -1.0, hi: 2.0 }, Limits { lo: f64::NEG_INFINITY, hi: f64::INFINITY }];
        run(&mut board, &mut lp, 600);
        let fault = lp.fault().expect("tripped");
        assert_eq!(fault.reason, FaultReason::OutOfRange { state: 0 });
        assert!(fault.status.contains(Status::OUT_OF_RANGE));
        assert!(fault.time > 0.1 && fault.time < 0.6, "{}", fault.time);
        assert_eq!(board.u, 0.0);
        assert_eq!(board.safe_calls, 1);
    }

    #[test]
    fn a_state_the_board_reads_out_of_its_range_trips_and_an_unread_one_does_not() {
        // The move to 3 rad in 0.5 s goes faster than the declared 1 rad/s.
        let ranges = &[Limits { lo: f64::NEG_INFINITY, hi: f64::INFINITY }, Limits { lo: -1.0, hi: 1.0 }];
        let unmeasured = |lp: &mut ControlLoop<f64, Pd, 1, 2, 1, 3, 1, 2>| {
            lp.config.encoders[0].velocity = None;
            lp.config.state_ranges = ranges;
        };
        // Nothing measures the rate: it is 0 to the loop, and nothing trips.
        let mut board = SimBoard::new();
        let mut lp = control_loop(pd());
        unmeasured(&mut lp);
        run(&mut board, &mut lp, 600);
        assert!(lp.fault().is_none() && board.omega > 1.0);
        // The board reads it: the loop checks it.
        let mut board = SimBoard { reads_rate: true, ..SimBoard::new() };
        let mut lp = control_loop(pd());
        unmeasured(&mut lp);
        run(&mut board, &mut lp, 600);
        let fault = lp.fault().expect("tripped");
        assert_eq!(fault.reason, FaultReason::OutOfRange { state: 1 });
        assert_eq!(board.safe_calls, 1);
    }

    #[test]
    fn a_non_finite_command_trips() {
        let mut board = SimBoard::new();
        let mut lp = control_loop(Pd { nan_at: Some(200), ..pd() });
        run(&mut board, &mut lp, 300);
        let fault = lp.fault().expect("tripped");
        assert_eq!((fault.sample, fault.reason), (200, FaultReason::NonFiniteCommand));
        assert!(fault.status.contains(Status::NON_FINITE));
        assert_eq!(board.u, 0.0);
    }

    #[test]
    fn singular_trips_and_clear_fault_resumes() {
        let mut board = SimBoard::new();
        let mut lp = control_loop(Pd { singular_at: Some(10), ..pd() });
        lp.start(&mut board);
        for _ in 0..20 {
            let s = lp.step(&mut board);
            assert_eq!(s.tripped, s.index >= 10);
            if s.index >= 10 {
                assert_eq!(s.command, [0.0]);
            }
        }
        assert_eq!(lp.fault().map(|f| (f.sample, f.reason)), Some((10, FaultReason::Singular)));
        lp.clear_fault();
        let s = lp.step(&mut board);
        assert!(!s.tripped);
        assert_eq!(board.safe_calls, 1);
    }

    #[test]
    fn a_missed_deadline_trips() {
        let mut board = SimBoard::new();
        board.late_at = Some(50);
        let mut lp = control_loop(pd());
        lp.start(&mut board);
        for _ in 0..60 {
            let s = lp.step(&mut board);
            assert_eq!(s.status.contains(Status::DEADLINE_MISSED), s.index == 50);
        }
        let fault = lp.fault().expect("tripped");
        assert_eq!((fault.sample, fault.reason), (50, FaultReason::DeadlineMissed));
        assert_eq!(board.u, 0.0);
    }

    #[test]
    fn a_trip_mask_without_deadline_keeps_going() {
        let mut board = SimBoard::new();
        board.late_at = Some(50);
        let mut lp = control_loop(pd());
        lp.config.trip.remove(Status::DEADLINE_MISSED);
        run(&mut board, &mut lp, 100);
        assert!(lp.fault().is_none());
        assert!(lp.status_seen().contains(Status::DEADLINE_MISSED));
    }

    #[test]
    fn a_slice_loop_runs_what_the_control_loop_runs() {
        // The same run through ControlLoop and through a SliceLoop over caller storage,
        // with a glitch that trips both: every sample agrees bit for bit.
        let (mut fixed_board, mut slice_board) = (SimBoard::new(), SimBoard::new());
        fixed_board.glitch = Some((700, 400));
        slice_board.glitch = fixed_board.glitch;
        let mut fixed = control_loop(pd());
        let mut law = pd();
        let config = fixed.config;
        let references = fixed.references;
        let (mut axes, mut progress) = ([Axis::new(&config.encoders[0]).unwrap()], Progress::default());
        let mut buffers = Buffers::<f64, 1, 2, 1, 3>::new();
        let storage = storage(&mut axes, &mut progress, &mut buffers);
        let slice_config = slice_config(&config, &references, &[2]);
        let mut sliced = SliceLoop::new(slice_config, storage).unwrap();
        fixed.start(&mut fixed_board);
        let mut controller = FixedController::<Pd, 2, 1, 3>(&mut law);
        sliced.start(&mut FixedBoard(&mut slice_board), &mut controller);
        for _ in 0..1000 {
            let a = fixed.step(&mut fixed_board);
            let b = sliced.step(&mut FixedBoard(&mut slice_board), &mut controller);
            assert_eq!((a.index, a.status, a.tripped), (b.index, b.status, b.tripped));
            assert_eq!(a.command.map(f64::to_bits), [sliced.command()[0].to_bits()]);
            for (x, y) in a.state.iter().zip(sliced.state()) {
                assert_eq!(x.to_bits(), y.to_bits());
            }
        }
        assert_eq!(fixed.fault(), sliced.fault());
        assert_eq!(sliced.fault().map(|f| f.reason), Some(FaultReason::EncoderJump { encoder: 0 }));
        assert_eq!(fixed_board.theta.to_bits(), slice_board.theta.to_bits());
    }

    /// A board whose counters fail to read from one sample on.
    struct FailingBoard {
        inner: SimBoard,
        fail_from: u32,
    }

    impl SliceBoard<f64> for FailingBoard {
        fn read_counters(&mut self, raw: &mut [u32]) -> Status {
            if self.inner.ticks >= self.fail_from {
                return Status::HARDWARE;
            }
            FixedBoard(&mut self.inner).read_counters(raw)
        }

        fn write(&mut self, u: &[f64]) -> Status {
            FixedBoard(&mut self.inner).write(u)
        }

        fn wait_for_tick(&mut self) -> bool {
            self.inner.wait_for_tick()
        }

        fn safe_state(&mut self) {
            self.inner.safe_state();
        }
    }

    #[test]
    fn a_failed_read_trips_to_the_safe_output() {
        let fixed = control_loop(pd());
        let (config, references) = (fixed.config, fixed.references);
        let (mut axes, mut progress) = ([Axis::new(&config.encoders[0]).unwrap()], Progress::default());
        let mut buffers = Buffers::<f64, 1, 2, 1, 3>::new();
        let storage = storage(&mut axes, &mut progress, &mut buffers);
        let mut sliced = SliceLoop::new(slice_config(&config, &references, &[2]), storage).unwrap();
        let mut board = FailingBoard { inner: SimBoard::new(), fail_from: 400 };
        let mut law = pd();
        let mut controller = FixedController::<Pd, 2, 1, 3>(&mut law);
        sliced.start(&mut board, &mut controller);
        for _ in 0..450 {
            sliced.step(&mut board, &mut controller);
        }
        let fault = sliced.fault().expect("tripped");
        assert_eq!((fault.sample, fault.reason), (400, FaultReason::Hardware));
        assert!(fault.status.contains(Status::HARDWARE));
        assert_eq!((board.inner.u, board.inner.safe_calls), (0.0, 1));
    }

    #[test]
    fn slice_storage_must_fit_the_configuration() {
        let fixed = control_loop(pd());
        let config = fixed.config;
        let references = fixed.references;
        let (mut axes, mut progress) = ([Axis::new(&config.encoders[0]).unwrap()], Progress::default());
        // Two raw counters for one encoder.
        let (mut raw, mut state, mut reference, mut command) = ([0u32; 2], [0.0; 2], [0.0; 3], [0.0; 1]);
        let storage = LoopStorage {
            axes: &mut axes,
            raw: &mut raw,
            state: &mut state,
            reference: &mut reference,
            command: &mut command,
            progress: &mut progress,
        };
        let result = SliceLoop::new(slice_config(&config, &references, &[2]), storage);
        assert_eq!(result.err(), Some(LoopError::Storage));
    }

    #[test]
    fn bad_configurations_are_refused() {
        let config = control_loop(pd()).config;
        let reference = || [Profile::<f64, 2>::new(2, 0.0).unwrap()];
        let bad_dt = LoopConfig { dt: 0.0, ..config };
        assert_eq!(ControlLoop::new(bad_dt, pd(), reference(), [2]).err(), Some(LoopError::SampleTime));
        assert_eq!(ControlLoop::new(config, pd(), reference(), [3]).err(), Some(LoopError::ReferenceLength));
        let mut bad_state = config;
        bad_state.encoders[0].state = 2;
        assert_eq!(ControlLoop::new(bad_state, pd(), reference(), [2]).err(), Some(LoopError::State { encoder: 0 }));
        let mut bad_encoder = config;
        bad_encoder.encoders[0].config.counter_bits = 0;
        assert_eq!(
            ControlLoop::new(bad_encoder, pd(), reference(), [2]).err(),
            Some(LoopError::Encoder { encoder: 0 })
        );
    }
}
