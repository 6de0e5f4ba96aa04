//! `liectl run`: a model's controller driving real hardware, a data-acquisition card behind
//! comedilib (the Sensoray 626 of the seed paper), in real time.
//!
//! ```text
//! liectl run MODEL.lie --controller NAME --rig RIG.toml --scenario SCENARIO.toml [--csv OUT.csv]
//! ```
//!
//! - [`config`]: the rig file (device, counter and output channels, counts per revolution,
//!   signs, amplifier gains, limits, real-time settings), checked against the model.
//! - [`ffi`]: comedilib (loaded at run time) and libc's real-time calls; the only `unsafe`.
//! - [`card`]: the card as a [`liectl_runtime::SliceBoard`], and the sample clock.
//! - here: the card opened and its subdevices found by type, the scenario's encoders and
//!   limits joined with the rig's wiring, the runtime's loop ([`liectl_runtime::SliceLoop`],
//!   the one every target runs) with the simulator's interpreted controller, SCHED_FIFO
//!   and `mlockall` when allowed, and the run: one sample per period until the scenario's
//!   end, a fault, or SIGINT/SIGTERM; then 0 V, the lateness figures, and the CSV.
//!
//! Invariant: every way out of a run writes 0 V to every output (the card's drop), and
//! once the loop runs nothing allocates (the trace and the lateness record are reserved).

pub mod card;
pub mod config;
pub mod ffi;

use crate::sim;
use crate::sim::board::{Law, LoopBuffers};
use crate::sim::figures::{Recorder, output_references};
use card::{Card, Clock, Counter, Lateness, Output, Wiring};
use config::Rig;
use liectl_dsl::Compiled;
use liectl_runtime::sensor::Encoder;
use liectl_runtime::{EncoderChannel, EncoderConfig, Limits, LoopConfig, SliceConfig, Status};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

/// What can stop `liectl run` before or during the run, with the message to print.
#[derive(Debug)]
pub enum RunError {
    /// The rig file, or the rig against the scenario or the card: errors in the files.
    Files(sim::SimError),
    /// The card, comedilib or the run itself.
    Message(String),
}

/// The summary of a run.
#[derive(Clone, Debug)]
pub struct Report {
    pub samples: usize,
    pub planned: usize,
    pub max_abs_error: f64,
    pub isi: f64,
    pub peak_input: f64,
    pub status: Status,
    pub fault: Option<liectl_runtime::Fault<f64>>,
    /// The signal that stopped the run, if one did.
    pub interrupted: Option<i32>,
    pub lateness: Lateness,
    /// The codes left on the outputs, with each output's zero code.
    pub final_codes: Vec<(u32, u32)>,
    /// What tripped the loop, in the model's terms, if it tripped.
    pub fault_reason: Option<String>,
}

impl Report {
    /// Whether the run went to the scenario's end without a fault.
    pub fn completed(&self) -> bool {
        self.fault.is_none() && self.interrupted.is_none() && self.samples == self.planned
    }
}

/// The trace of a run, one entry per sample in each column, reserved before it starts:
/// the simulator's columns (the inputs are the commands; the outputs and states are what
/// the loop measured), and the card's own.
struct Trace {
    record: Recorder,
    codes: Vec<Vec<u32>>,
    status: Vec<Status>,
    lateness: Vec<f64>,
}

/// Runs `controller` of `compiled` on the rig, with `simulation`'s scenario (timing,
/// initial state, references, sensing, limits). Prints progress notes to stderr.
pub fn run(
    compiled: &Compiled,
    controller: &str,
    rig: &Rig,
    simulation: &sim::Simulation,
    csv: Option<&Path>,
) -> Result<Report, RunError> {
    let model = &compiled.analyzed.model;
    let scenario = &simulation.scenario;
    let sensors = rig_sensors(compiled, simulation)?;
    let mut made = sim::controllers_for(compiled, &[controller.to_string()]).map_err(RunError::Message)?;
    let interpreted = made.first_mut().ok_or_else(|| RunError::Message(format!("no controller `{controller}`")))?;

    let comedi = ffi::Comedi::load().map_err(|e| {
        RunError::Message(format!(
            "cannot load comedilib ({e}): `liectl run` needs {} (Debian and Ubuntu: `apt-get install libcomedi0`; another build of it: name it in {})",
            ffi::library_name().to_string_lossy(),
            ffi::LIBRARY_VARIABLE
        ))
    })?;
    let (mut card, channels, limits) = open_card(&comedi, rig, model, sensors, scenario)?;
    let rows = scenario.samples + 1;
    let dt = scenario.sample_time;

    // The loop: the runtime's, over storage allocated here, once.
    // The card reports DEADLINE_MISSED only for a stall longer than the rig allows.
    let trip = LoopConfig::<f64, 0, 0>::DEFAULT_TRIP;
    let relative_degrees = compiled.analyzed.analysis.relative_degree.clone();
    let references: Vec<_> = scenario.references.iter().map(|r| r.profile).collect();
    let state_ranges = sim::board::state_ranges(&model.states);
    let slice_config = SliceConfig {
        dt,
        encoders: &channels,
        limits: &limits,
        state_ranges: &state_ranges,
        trip,
        references: &references,
        relative_degrees: &relative_degrees,
    };
    let reference_len = relative_degrees.iter().map(|r| r + 1).sum();
    let mut buffers = LoopBuffers::new(&channels, model.states.len(), model.inputs.len(), reference_len);
    let mut control =
        buffers.control(slice_config).map_err(|e| RunError::Message(format!("the loop is refused: {e:?}")))?;

    let mut plant = sim::Plant::new(model, &[]);
    let mut trace = Trace {
        record: Recorder::new(relative_degrees.len(), model.inputs.len(), model.states.len(), rows),
        codes: model.inputs.iter().map(|_| Vec::with_capacity(rows)).collect(),
        status: Vec::with_capacity(rows),
        lateness: Vec::with_capacity(rows),
    };
    let mut y_ref = vec![0.0; relative_degrees.len()];

    realtime_setup(rig.timing.priority);
    ffi::catch_stop_signals();
    let mut law = Law::new(interpreted.as_mut(), model.inputs.len());
    control.start(&mut card, &mut law);
    card.clock.start();
    let mut interrupted = None;
    for _ in 0..rows {
        if let Some(signal) = ffi::stop_signal() {
            interrupted = Some(signal);
            break;
        }
        let lateness = card.clock.last_lateness();
        let sample = control.step(&mut card, &mut law);
        trace.lateness.push(lateness);
        trace.status.push(sample.status);
        let y = plant.outputs(control.state());
        output_references(control.reference(), &relative_degrees, &mut y_ref);
        let _ = trace.record.record(sample.time, y, &y_ref, control.command(), control.state(), dt);
        for (codes, &code) in trace.codes.iter_mut().zip(card.codes()) {
            codes.push(code);
        }
        if sample.tripped {
            break;
        }
    }
    // 0 V at once, before anything else (the card's drop writes it again).
    let zeroed = card.write_zero();
    let (isi, max_abs_error, peak_input) = trace.record.figures.totals();
    let report = Report {
        samples: trace.record.time.len(),
        planned: rows,
        max_abs_error,
        isi,
        peak_input,
        status: control.status_seen() | zeroed,
        fault: control.fault(),
        interrupted,
        lateness: card.clock.lateness(),
        final_codes: card.codes().iter().zip(card.outputs()).map(|(&c, o)| (c, o.zero_code)).collect(),
        fault_reason: control.fault().map(|f| {
            let names: Vec<String> = model.states.iter().map(|s| s.name.clone()).collect();
            sim::board::fault_text(f.reason, &names, &state_ranges, &channels)
        }),
    };
    drop(card);
    if let Some(path) = csv {
        write_csv(path, compiled, &trace, &report)
            .map_err(|e| RunError::Message(format!("cannot write `{}`: {e}", path.display())))?;
    }
    Ok(report)
}

/// The scenario's encoders, or why the scenario cannot run on a rig (another plant, ideal
/// sensing); a note where the rig ignores what the scenario says.
fn rig_sensors<'s>(
    compiled: &Compiled,
    simulation: &'s sim::Simulation,
) -> Result<&'s [sim::scenario::EncoderSensor], RunError> {
    let model = &compiled.analyzed.model;
    let scenario = &simulation.scenario;
    if simulation.plant_name != model.name || scenario.initial.len() != model.states.len() {
        return Err(RunError::Message(format!(
            "the scenario simulates another plant (`{}`, its `plant.model`); on a rig the plant is the hardware: use a scenario without `plant.model`",
            simulation.plant_name
        )));
    }
    if !scenario.disturbances.is_empty() || !scenario.plant_params.is_empty() {
        eprintln!("note: the scenario's disturbances and plant parameters are the simulator's; the rig ignores them");
    }
    match &scenario.sensing {
        sim::scenario::Sensing::Encoders(list) => Ok(list),
        sim::scenario::Sensing::Ideal => Err(RunError::Message(
            "the scenario's sensing is ideal; on a rig the controller sees what the encoders read: give the scenario `[sensing] kind = \"encoders\"` and a `[[sensing.encoders]]` per encoder (docs/scenarios.md)".into(),
        )),
    }
}

/// A card ready to run, with the loop's encoder channels and each input's limits.
type OpenCard<'c> = (Card<'c>, Vec<EncoderChannel<f64>>, Vec<Limits<f64>>);

/// The card behind `rig.device`, its subdevices found by type and wired to the scenario's
/// encoders and the model's inputs: the card, the loop's encoder channels and each input's
/// limits.
fn open_card<'c>(
    comedi: &'c ffi::Comedi,
    rig: &Rig,
    model: &liectl_dsl::model::Model,
    sensors: &[sim::scenario::EncoderSensor],
    scenario: &sim::scenario::Scenario,
) -> Result<OpenCard<'c>, RunError> {
    let device = comedi.open(&rig.device).map_err(|e| {
        RunError::Message(format!(
            "cannot open the comedi device `{}`: {e}\n  check that the card's driver is loaded (`modprobe s626`; `dmesg` shows it attach), that `{}` exists and this user may read and write it (the `iocard` group, or a udev rule), and the `device` in `{}`",
            rig.device.display(),
            rig.device.display(),
            rig.file.name
        ))
    })?;
    let driver = device.driver_name();
    let board = device.board_name();
    let find = |kind: ffi::SubdeviceKind, key| {
        device.find_subdevice(kind).ok_or_else(|| {
            RunError::Files(rig.error(
                key,
                format!("the card `{board}` (driver `{driver}`) has no {} subdevice", kind.describe()),
                "this device",
            ))
        })
    };
    let counter_subdevice = find(ffi::SubdeviceKind::Counter, rig.device_key)?;
    let output_subdevice = find(ffi::SubdeviceKind::AnalogOutput, rig.device_key)?;

    let Counters { channels, counters, maxdata: counter_max } =
        wire_counters(&device, counter_subdevice, rig, model, sensors, scenario)?;
    let (outputs, limits) = wire_outputs(comedi, &device, output_subdevice, rig, scenario)?;
    let counter_bits = 32 - counter_max.leading_zeros();
    let clock = Clock::new(scenario.sample_time, scenario.samples + 1, rig.timing.max_missed_periods);
    let wiring = Wiring { counter_subdevice, counters, counter_mask: counter_max, output_subdevice, outputs };
    let card = Card::new(comedi, device, wiring, clock)
        .map_err(|e| RunError::Message(format!("cannot set up the card `{board}`: {e}")))?;
    eprintln!(
        "card: `{board}` (driver `{driver}`) on `{}`: counters on subdevice {counter_subdevice} ({counter_bits}-bit), analog outputs on subdevice {output_subdevice}",
        rig.device.display()
    );
    Ok((card, channels, limits))
}

/// SCHED_FIFO and locked memory when this process may have them; says so when not.
fn realtime_setup(priority: i32) {
    match ffi::lock_memory() {
        Ok(()) => eprintln!("real time: memory locked (mlockall)"),
        Err(e) => eprintln!(
            "note: mlockall failed ({}): page faults may add latency (raise `ulimit -l` or run with CAP_IPC_LOCK)",
            ffi::describe_errno(e)
        ),
    }
    match ffi::set_fifo_priority(priority) {
        Ok(()) => eprintln!("real time: SCHED_FIFO priority {priority}"),
        Err(e) => eprintln!(
            "note: SCHED_FIFO priority {priority} not allowed ({}): running at normal priority (give the user an `rtprio` limit, or CAP_SYS_NICE)",
            ffi::describe_errno(e)
        ),
    }
}

/// The counters: one per scenario encoder, on the rig's channel, as the loop's encoder
/// channels (homed at the scenario's initial state).
fn wire_counters(
    device: &ffi::Device<'_>,
    counter_subdevice: u32,
    rig: &Rig,
    model: &liectl_dsl::model::Model,
    sensors: &[sim::scenario::EncoderSensor],
    scenario: &sim::Scenario,
) -> Result<Counters, RunError> {
    let board = device.board_name();
    // The counters: one per scenario encoder, on the rig's channel.
    let counter_channels = device.channels(counter_subdevice).unwrap_or(0);
    let counter_max = device.maxdata(counter_subdevice, 0);
    let counter_bits = 32 - counter_max.leading_zeros();
    if counter_max == 0 || counter_max.checked_add(1).is_some_and(|m| !m.is_power_of_two()) {
        return Err(RunError::Message(format!(
            "the counters of `{board}` have maxdata {counter_max:#x}, not 2^bits - 1: not an up/down counter liectl can unwrap"
        )));
    }
    let mut channels = Vec::new();
    let mut counters = Vec::new();
    for sensor in sensors {
        let state_name = &model.states[sensor.state].name;
        let wired = rig.encoders.iter().find(|e| e.state == sensor.state).ok_or_else(|| {
            RunError::Files(rig.error(
                rig.device_key,
                format!(
                    "the scenario reads `{state_name}` by an encoder, but the rig has no `[encoders.{state_name}]`"
                ),
                "in this rig",
            ))
        })?;
        if wired.channel >= counter_channels {
            return Err(RunError::Files(rig.error(
                wired.channel_key,
                format!(
                    "`encoders.{state_name}.channel` is {}: the card has counters 0..{counter_channels}",
                    wired.channel
                ),
                "no such counter",
            )));
        }
        if wired.counts_per_rev != sensor.config.counts_per_rev {
            eprintln!(
                "note: the scenario simulates {} counts per revolution for `{state_name}`; the rig counts {}",
                sensor.config.counts_per_rev, wired.counts_per_rev
            );
        }
        let half = (1u32 << (counter_bits - 1)) - 1;
        let max_jump_counts = wired.max_jump_counts.unwrap_or(wired.counts_per_rev / 4).clamp(1, half);
        let config = EncoderConfig { counts_per_rev: wired.counts_per_rev, counter_bits, max_jump_counts };
        let home_count = Encoder::new(config).map_or(0, |e| e.angle_to_counts(scenario.initial[sensor.state]));
        channels.push(EncoderChannel {
            config,
            state: sensor.state,
            velocity: sensor.velocity,
            estimator: sensor.estimator,
            home_count,
        });
        counters.push(Counter { channel: wired.channel, sign: wired.sign });
    }
    for unused in rig.encoders.iter().filter(|e| !sensors.iter().any(|s| s.state == e.state)) {
        eprintln!("note: the scenario does not measure `{}`; its counter is not read", unused.name);
    }
    Ok(Counters { channels, counters, maxdata: counter_max })
}

/// What [`wire_counters`] found: the loop's encoder channels, the card's counters for
/// them, and the counters' maxdata (2^bits - 1).
struct Counters {
    channels: Vec<EncoderChannel<f64>>,
    counters: Vec<Counter>,
    maxdata: u32,
}

/// The analog outputs: range 0 of each rig output's channel, the driver's zero code
/// (checked to be 0 V), and each input's limits (the rig's, the scenario's and what the
/// DAC reaches, the tightest).
fn wire_outputs(
    comedi: &ffi::Comedi,
    device: &ffi::Device<'_>,
    output_subdevice: u32,
    rig: &Rig,
    scenario: &sim::Scenario,
) -> Result<(Vec<Output>, Vec<Limits<f64>>), RunError> {
    let (driver, board) = (device.driver_name(), device.board_name());
    // The outputs: range 0 of each channel, the driver's zero, the limits.
    let output_channels = device.channels(output_subdevice).unwrap_or(0);
    let mut outputs = Vec::new();
    let mut limits = Vec::new();
    for (i, wired) in rig.outputs.iter().enumerate() {
        if wired.channel >= output_channels {
            return Err(RunError::Files(rig.error(
                wired.channel_key,
                format!(
                    "`outputs.{}.channel` is {}: the card has analog outputs 0..{output_channels}",
                    wired.name, wired.channel
                ),
                "no such output",
            )));
        }
        let maxdata = device.maxdata(output_subdevice, wired.channel);
        let range =
            device.range(output_subdevice, wired.channel, 0).filter(|r| r.unit == ffi::UNIT_VOLT && r.min < r.max);
        let Some(range) = range else {
            return Err(RunError::Message(format!(
                "analog output {} of `{board}` has no range in volts",
                wired.channel
            )));
        };
        // `s626_ao_insn_write`: `dacdata -= (0x1fff)`, so code 8191 is 0 V on the s626.
        let driver_zero = if driver == "s626" { 0x1fff } else { comedi.from_phys(0.0, &range, maxdata) };
        let zero_code = wired.zero_code.unwrap_or(driver_zero);
        // The zero must be 0 V to within a code: comedi_to_phys of the library's linear map.
        let lsb = (range.max - range.min) / f64::from(maxdata.max(1));
        let volts =
            if zero_code == 0 || zero_code >= maxdata { f64::NAN } else { comedi.to_phys(zero_code, &range, maxdata) };
        if !(volts.abs() <= lsb) {
            let key = wired.zero_code_key.unwrap_or(wired.key);
            return Err(RunError::Files(rig.error(
                key,
                format!(
                    "the zero code of `{}`, {zero_code}, is not 0 V on the card (range [{}, {}] V, maxdata {maxdata})",
                    wired.name, range.min, range.max
                ),
                "not within a code of 0 V",
            )));
        }
        // What the DAC can reach, in the input's unit, and the tighter of the limits.
        let (a, b) = (range.min * wired.gain, range.max * wired.gain);
        let (mut lo, mut hi) = (a.min(b), a.max(b));
        for (l, h) in [wired.limits, scenario.actuators.get(i).and_then(|a| a.limits)].into_iter().flatten() {
            lo = lo.max(l);
            hi = hi.min(h);
        }
        if lo >= hi {
            return Err(RunError::Files(rig.error(
                wired.key,
                format!("the limits of `{}` leave nothing: [{lo}, {hi}]", wired.name),
                "the rig's limits, the scenario's and the DAC's range times the gain",
            )));
        }
        limits.push(Limits { lo, hi });
        outputs.push(Output { channel: wired.channel, range, maxdata, zero_code, gain: wired.gain });
    }
    Ok((outputs, limits))
}

/// The summary as `liectl run` prints it.
pub fn render(report: &Report, dt: f64) -> String {
    let l = &report.lateness;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "samples        {} of {} ({:.3} s at {} ms)",
        report.samples,
        report.planned,
        report.samples as f64 * dt,
        dt * 1e3
    );
    let _ = writeln!(out, "max |y - y*|   {:.4} (measured)", report.max_abs_error);
    let _ = writeln!(out, "ISI            {:.4e}", report.isi);
    let _ = writeln!(out, "peak |u|       {:.4}", report.peak_input);
    let _ = writeln!(
        out,
        "lateness       median {:.3} ms, p99.9 {:.3} ms, max {:.3} ms; missed periods {} (in {} stalls, longest {})",
        l.median_s * 1e3,
        l.p999_s * 1e3,
        l.max_s * 1e3,
        l.missed_periods,
        l.stalls,
        l.longest_stall
    );
    let status = if report.status.is_empty() { "OK".to_string() } else { report.status.to_string() };
    let _ = writeln!(out, "status         {status}");
    match (&report.fault, report.interrupted) {
        (Some(f), _) => {
            let _ = writeln!(
                out,
                "fault          {} at sample {} (t = {:.3} s): {}",
                report.fault_reason.as_deref().unwrap_or_default(),
                f.sample,
                f.time,
                f.status
            );
        }
        (None, Some(signal)) => {
            let _ = writeln!(out, "stopped        by signal {signal}");
        }
        (None, None) => {
            let _ = writeln!(out, "fault          none");
        }
    }
    let codes: Vec<String> = report.final_codes.iter().map(|(c, z)| format!("{c} (zero {z})")).collect();
    let _ = writeln!(out, "final codes    {}", codes.join(", "));
    out
}

/// The CSV: the lateness figures as `#` comment lines, then a header and one row per
/// sample: `t`, each output's `NAME_ref` and `NAME` (of the measured state), each input
/// as commanded and its DAC code (`NAME_code`), the measured and estimated states, the
/// sample's flags and how late the sample started, s.
fn write_csv(path: &Path, compiled: &Compiled, trace: &Trace, report: &Report) -> std::io::Result<()> {
    let model = &compiled.analyzed.model;
    let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
    let l = &report.lateness;
    writeln!(
        out,
        "# lateness_median_s={} lateness_p999_s={} lateness_max_s={} missed_periods={} stalls={}",
        l.median_s, l.p999_s, l.max_s, l.missed_periods, l.stalls
    )?;
    let mut header = vec!["t".to_string()];
    for o in &model.outputs {
        header.push(format!("{}_ref", o.name));
        header.push(o.name.clone());
    }
    for u in &model.inputs {
        header.push(u.name.clone());
        header.push(format!("{}_code", u.name));
    }
    header.extend(model.states.iter().map(|s| s.name.clone()));
    header.push("status".into());
    header.push("late_s".into());
    writeln!(out, "{}", header.join(","))?;
    let mut line = String::new();
    let record = &trace.record;
    for k in 0..record.time.len() {
        line.clear();
        let _ = write!(line, "{}", record.time[k]);
        for (r, y) in record.references.iter().zip(&record.outputs) {
            let _ = write!(line, ",{},{}", r[k], y[k]);
        }
        for (u, c) in record.inputs.iter().zip(&trace.codes) {
            let _ = write!(line, ",{},{}", u[k], c[k]);
        }
        for x in &record.states {
            let _ = write!(line, ",{}", x[k]);
        }
        let status = if trace.status[k].is_empty() {
            "OK".to_string()
        } else {
            trace.status[k].names().collect::<Vec<_>>().join("|")
        };
        let _ = writeln!(line, ",{status},{}", trace.lateness[k]);
        out.write_all(line.as_bytes())?;
    }
    out.flush()
}
