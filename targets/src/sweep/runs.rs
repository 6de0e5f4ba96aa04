//! The sweep's runs, on every core: run `i` draws its perturbation from (seed, i), runs
//! the scenario on the perturbed plant with every controller (in lockstep, as
//! `liectl sim --controller all` does), and reduces each trace at once to its
//! [`Outcome`] and its contribution to the error [`Envelope`]; no trace outlives its
//! run.
//!
//! What a part of a sweep keeps grows with its runs only by their [`Record`]s (the draws
//! and each controller's few figures, for the exact percentiles, the worst run and the
//! ranking); the envelope is a fixed set of histograms, and both merge exactly, so a
//! sweep split into shards and merged reports what the whole sweep reports.

use super::spec::{Draw, Pass, Sweep};
use crate::sim::run::{LaneRun, MAX_LANES};
use crate::sim::{SimController, Simulation, Summary, Trace};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use std::ops::Range;

/// One controller's figures in one run.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Outcome {
    #[serde(with = "json_f64")]
    pub isi: f64,
    #[serde(with = "json_f64")]
    pub max_abs_error: f64,
    #[serde(with = "json_f64")]
    pub peak_input: f64,
    /// The longest time, over the reference's holds and the outputs, from the start of a
    /// hold until |y - y*| stays within the settling band to its end (the hold's length
    /// if it never does).
    #[serde(with = "json_f64")]
    pub settling_time: f64,
    /// What stopped the controller doing its job, if anything: the loop's trip, the plant
    /// state no longer finite.
    pub fault: Option<String>,
    /// The criteria it failed (empty: it passed), in a fixed order: `fault`, `diverged`,
    /// `out_of_range`, `max_abs_error`, `isi`, `peak_input`, `settling_time`.
    pub failed: Vec<String>,
}

impl Outcome {
    pub fn passed(&self) -> bool {
        self.failed.is_empty()
    }
}

/// An `f64` in JSON with its non-finite values as the strings `"NaN"`, `"inf"` and
/// `"-inf"`: JSON has no such numbers, and serde_json writes them as `null`, which reads
/// back as no number at all (a diverging run's ISI can overflow to infinity).
pub mod json_f64 {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        match *v {
            v if v.is_finite() => s.serialize_f64(v),
            v if v.is_nan() => s.serialize_str("NaN"),
            v if v > 0.0 => s.serialize_str("inf"),
            _ => s.serialize_str("-inf"),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Value {
            Number(f64),
            Text(String),
        }
        match Value::deserialize(d)? {
            Value::Number(v) => Ok(v),
            Value::Text(t) => match t.as_str() {
                "NaN" => Ok(f64::NAN),
                "inf" => Ok(f64::INFINITY),
                "-inf" => Ok(f64::NEG_INFINITY),
                other => Err(serde::de::Error::custom(format!("`{other}` is not a number"))),
            },
        }
    }
}

/// One run: its draws, and each controller's outcome (in the sweep's controller order).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Record {
    pub draw: Draw,
    pub outcomes: Vec<Outcome>,
}

/// The tracking error's distribution over the runs at fixed times: for each controller,
/// output and time point, a histogram of y - y* over signed logarithmic bins
/// ([`BINS_PER_DECADE`] per decade from [`SMALLEST`] to [`LARGEST`], one bin for
/// |e| < SMALLEST, and the ends open). Counts add, so envelopes merge exactly.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Envelope {
    pub controllers: usize,
    pub outputs: usize,
    /// The sample indices the points are at.
    pub samples: Vec<usize>,
    /// The sample time, s.
    pub dt: f64,
    /// `counts[((c * outputs + o) * points + p) * BINS + b]`.
    pub counts: Vec<u32>,
}

/// The time points an envelope keeps, at most.
pub const POINTS: usize = 400;
pub const BINS_PER_DECADE: usize = 10;
pub const SMALLEST: f64 = 1e-8;
pub const LARGEST: f64 = 1e2;
const DECADES: usize = 10;
const SIDE: usize = BINS_PER_DECADE * DECADES;
/// The bins of one histogram: the negative side, the zero bin, the positive side.
pub const BINS: usize = 2 * SIDE + 1;

impl Envelope {
    pub fn new(controllers: usize, outputs: usize, rows: usize, dt: f64) -> Envelope {
        let stride = rows.div_ceil(POINTS).max(1);
        let samples: Vec<usize> = (0..rows).step_by(stride).collect();
        let counts = vec![0; controllers * outputs * samples.len() * BINS];
        Envelope { controllers, outputs, samples, dt, counts }
    }

    fn index(&self, c: usize, o: usize, p: usize) -> usize {
        ((c * self.outputs + o) * self.samples.len() + p) * BINS
    }

    /// The bin of an error (a non-finite one in the outermost bins).
    pub fn bin(e: f64) -> usize {
        if e.is_nan() {
            return BINS - 1;
        }
        let a = e.abs();
        if a < SMALLEST {
            return SIDE;
        }
        let k = (((a / SMALLEST).log10() * BINS_PER_DECADE as f64) as usize).min(SIDE - 1);
        if e < 0.0 { SIDE - 1 - k } else { SIDE + 1 + k }
    }

    /// The middle of a bin, geometrically: the value a quantile in it reads as.
    pub fn bin_value(b: usize) -> f64 {
        if b == SIDE {
            return 0.0;
        }
        let k = if b > SIDE { b - SIDE - 1 } else { SIDE - 1 - b };
        let v = SMALLEST * 10f64.powf((k as f64 + 0.5) / BINS_PER_DECADE as f64);
        if b > SIDE { v } else { -v }
    }

    /// Takes in controller `c`'s trace.
    fn add(&mut self, c: usize, trace: &Trace) {
        for o in 0..self.outputs {
            for p in 0..self.samples.len() {
                let k = self.samples[p];
                // A run that diverged has no samples past it: nothing to count there.
                let (Some(y), Some(r)) = (trace.outputs[o].get(k), trace.references[o].get(k)) else { continue };
                let at = self.index(c, o, p) + Envelope::bin(y - r);
                self.counts[at] += 1;
            }
        }
    }

    /// Adds another part's counts (of the same shape).
    pub fn merge(&mut self, other: &Envelope) {
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            *a += b;
        }
    }

    /// Controller `c`'s `q`-quantile of output `o`'s error at point `p` (None if no run
    /// reached it).
    pub fn quantile(&self, c: usize, o: usize, p: usize, q: f64) -> Option<f64> {
        let at = self.index(c, o, p);
        let bins = &self.counts[at..at + BINS];
        let total: u64 = bins.iter().map(|&n| n as u64).sum();
        if total == 0 {
            return None;
        }
        let target = (q * total as f64).ceil().max(1.0) as u64;
        let mut seen = 0;
        for (b, &n) in bins.iter().enumerate() {
            seen += n as u64;
            if seen >= target {
                return Some(Envelope::bin_value(b));
            }
        }
        Some(Envelope::bin_value(BINS - 1))
    }
}

/// The runs of a part of a sweep, in run order, and their envelope.
#[derive(Clone, Debug, PartialEq)]
pub struct Results {
    pub records: Vec<Record>,
    pub envelope: Envelope,
}

/// Runs `runs` of `sweep` (controllers made by `make_controllers`) on up to `jobs`
/// threads (0: every core), with a progress bar on standard error when it is a terminal.
pub fn run(
    sim: &Simulation,
    sweep: &Sweep,
    seed: u64,
    make_controllers: &(dyn Fn() -> Vec<Box<dyn SimController>> + Sync),
    runs: Range<u64>,
    jobs: usize,
) -> Result<Results, String> {
    let controllers = make_controllers().len();
    let rows = sim.scenario.samples + 1;
    let outputs = sim.output_names.len();
    let empty = || Envelope::new(controllers, outputs, rows, sim.scenario.sample_time);
    let progress = progress_bar(runs.end - runs.start);
    let batches = (runs.end - runs.start).div_ceil(BATCH);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(jobs).build().map_err(|e| e.to_string())?;
    let parts: Vec<(Vec<Record>, Envelope)> = pool.install(|| {
        (0..batches)
            .into_par_iter()
            .map_init(
                || (0..BATCH).map(|_| make_controllers()).collect::<Vec<_>>(),
                |sets, b| {
                    let start = runs.start + b * BATCH;
                    let done = batch(sim, sweep, seed, start..(start + BATCH).min(runs.end), sets);
                    progress.inc(done.len() as u64);
                    done
                },
            )
            .fold(
                || (Vec::new(), empty()),
                |(mut records, mut envelope), done| {
                    for (record, traces) in done {
                        for (c, trace) in traces.iter().enumerate() {
                            envelope.add(c, trace);
                        }
                        records.push(record);
                    }
                    (records, envelope)
                },
            )
            .collect()
    });
    progress.finish_and_clear();
    let mut envelope = empty();
    let mut records = Vec::with_capacity((runs.end - runs.start) as usize);
    for (part, e) in parts {
        envelope.merge(&e);
        records.extend(part);
    }
    records.sort_by_key(|r| r.draw.run);
    Ok(Results { records, envelope })
}

/// The runs a thread takes at a time: their (run, controller) pairs go in lockstep, up
/// to [`MAX_LANES`] at once, so a sweep of one controller fills the lanes too.
pub const BATCH: u64 = MAX_LANES as u64;

fn progress_bar(total: u64) -> ProgressBar {
    use std::io::IsTerminal;
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    let style = ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {rate} runs/s, {eta} left")
        .map(|s| {
            s.with_key("rate", |state: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = write!(w, "{:.0}", state.per_sec());
            })
        })
        .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style);
    bar
}

/// Runs `runs` (at most [`BATCH`]), `sets[i]` the controllers of the `i`-th: each run's
/// record, and its traces (kept only until the caller has reduced them). The (run,
/// controller) pairs go in lockstep, [`MAX_LANES`] at a time, where their perturbed
/// scenarios allow ([`Simulation::shares_lanes_with`]: not where the disturbances'
/// factors differ); each trace is what `liectl sim` gives on the run's perturbation.
pub fn batch(
    sim: &Simulation,
    sweep: &Sweep,
    seed: u64,
    runs: Range<u64>,
    sets: &mut [Vec<Box<dyn SimController>>],
) -> Vec<(Record, Vec<Trace>)> {
    let draws: Vec<Draw> = runs.map(|run| sweep.draw(seed, run)).collect();
    let sims: Vec<Result<Simulation, String>> = draws.iter().map(|d| sim.perturbed(&sweep.perturbation(d))).collect();
    let controllers = sets.first().map_or(0, Vec::len);
    // Every controller of every run that could be set up, in order.
    let pairs: Vec<(usize, usize)> =
        (0..draws.len()).filter(|&i| sims[i].is_ok()).flat_map(|i| (0..controllers).map(move |c| (i, c))).collect();
    let mut slots: Vec<Option<&mut dyn SimController>> =
        sets.iter_mut().flat_map(|set| set.iter_mut().map(|c| Some(c.as_mut() as &mut dyn SimController))).collect();
    let mut traces: Vec<Vec<Option<Trace>>> = (0..draws.len()).map(|_| vec![None; controllers]).collect();
    let mut rest = &pairs[..];
    while let Some(&(first, _)) = rest.first() {
        let lead = sims[first].as_ref().expect("a pair of a run that was set up");
        let shares = |&&(i, _): &&(usize, usize)| sims[i].as_ref().is_ok_and(|s| lead.shares_lanes_with(s));
        let size = rest.iter().take(MAX_LANES).take_while(shares).count();
        let (group, later) = rest.split_at(size);
        let mut lanes: Vec<LaneRun> = group
            .iter()
            .map(|&(i, c)| -> LaneRun {
                let controller = slots[i * controllers + c].take().expect("each controller runs once");
                (sims[i].as_ref().expect("set up"), controller)
            })
            .collect();
        for (&(i, c), trace) in group.iter().zip(Simulation::run_lanes(&mut lanes)) {
            traces[i][c] = Some(trace);
        }
        rest = later;
    }
    draws
        .into_iter()
        .zip(sims)
        .zip(traces)
        .map(|((draw, sim), traces)| match sim {
            Ok(sim) => {
                let traces: Vec<Trace> = traces.into_iter().map(|t| t.expect("every pair ran")).collect();
                let outcomes = traces.iter().map(|t| outcome(&sim, t, &sweep.pass)).collect();
                (Record { draw, outcomes }, traces)
            }
            // The sweep file was checked against the scenario: a draw it cannot apply is
            // reported as that run's fault, for every controller.
            Err(e) => {
                let outcome = Outcome {
                    isi: f64::NAN,
                    max_abs_error: f64::NAN,
                    peak_input: f64::NAN,
                    settling_time: f64::NAN,
                    fault: Some(e),
                    failed: vec!["fault".into()],
                };
                (Record { draw, outcomes: vec![outcome; controllers] }, Vec::new())
            }
        })
        .collect()
}

/// A trace's figures, judged against the sweep's bounds.
pub fn outcome(sim: &Simulation, trace: &Trace, pass: &Pass) -> Outcome {
    let s: &Summary = &trace.summary;
    let settling_time = settling_time(sim, trace, pass.settling_band);
    let fault = match (&s.fault, s.diverged_at) {
        (Some(trip), _) => Some(format!("tripped at t = {} s: {}", trip.time, trip.reason)),
        (None, Some(t)) => Some(format!("the plant's state stopped being finite at t = {t} s")),
        (None, None) => None,
    };
    let mut failed = Vec::new();
    let mut check = |name: &str, bad: bool| {
        if bad {
            failed.push(name.to_string());
        }
    };
    check("fault", s.fault.is_some());
    check("diverged", s.diverged_at.is_some());
    check("out_of_range", !pass.allow_out_of_range && s.out_of_range.is_some());
    // `!(v <= bound)` fails a NaN too.
    let over = |v: f64, bound: Option<f64>| bound.is_some_and(|b| !(v <= b));
    check("max_abs_error", over(s.max_abs_error, pass.max_abs_error));
    check("isi", over(s.isi, pass.isi));
    check("peak_input", over(s.peak_input, pass.peak_input));
    check("settling_time", over(settling_time, pass.settling_time));
    Outcome { isi: s.isi, max_abs_error: s.max_abs_error, peak_input: s.peak_input, settling_time, fault, failed }
}

/// The settling time of a trace (see [`Outcome::settling_time`]): the holds are the
/// intervals between the references' moves (from the start, to the end), and a hold
/// settles at the first sample from which every later sample of it is within `band`.
pub fn settling_time(sim: &Simulation, trace: &Trace, band: f64) -> f64 {
    let dt = sim.scenario.sample_time;
    let last = sim.scenario.samples;
    // Every time a move ends starts a hold, and every move's start ends one.
    let mut starts = vec![0.0];
    let mut ends = Vec::new();
    for r in &sim.scenario.references {
        for seg in r.profile.segments() {
            ends.push(seg.t0);
            starts.push(seg.end());
        }
    }
    let sample_at = |t: f64| ((t / dt).ceil().max(0.0) as usize).min(last + 1);
    let mut worst: f64 = 0.0;
    for &start in &starts {
        let end = ends.iter().copied().filter(|&e| e >= start).fold(last as f64 * dt + dt, f64::min);
        let (a, b) = (sample_at(start), sample_at(end).min(trace.time.len()));
        if a >= b {
            continue;
        }
        // The last sample of the hold outside the band; settled at the next.
        let outside = (0..sim.output_names.len())
            .filter_map(|o| (a..b).rev().find(|&k| !((trace.outputs[o][k] - trace.references[o][k]).abs() <= band)))
            .max();
        let settled_at = match outside {
            None => a,
            Some(k) => k + 1,
        };
        worst = worst.max((settled_at - a) as f64 * dt);
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::Outcome;

    #[test]
    fn non_finite_figures_read_back() {
        let o = Outcome {
            isi: f64::INFINITY,
            max_abs_error: f64::NAN,
            peak_input: f64::NEG_INFINITY,
            settling_time: 0.25,
            fault: None,
            failed: vec!["isi".into()],
        };
        let text = serde_json::to_string(&o).unwrap();
        assert!(text.contains("\"isi\":\"inf\"") && text.contains("\"max_abs_error\":\"NaN\""), "{text}");
        let back: Outcome = serde_json::from_str(&text).unwrap();
        assert_eq!((back.isi, back.peak_input, back.settling_time), (o.isi, o.peak_input, o.settling_time));
        assert!(back.max_abs_error.is_nan());
        assert!(serde_json::from_str::<Outcome>(&text.replace("\"NaN\"", "\"many\"")).is_err());
    }
}
