//! Scenarios: what one simulated experiment is, read from TOML and checked against the
//! models it runs on.
//!
//! A scenario file gives the timing, the initial state, a reference per output, the
//! disturbances' time profiles, the sensing, the actuator and the plant (a parameter
//! override or another model file). `docs/scenarios.md` documents every key. Reading is
//! two steps: serde turns the text into the `raw` structs below (every value keeps its
//! byte span), then [`resolve`] checks each name and number against the controller's
//! model and the plant's and builds a [`Scenario`] of indices and runtime objects.
//!
//! Invariant: every error names the TOML key it is about and points at its line and
//! column; all the errors of a file are reported together.

use super::SimError;
use crate::spanned::{integer_in, span};
use liectl_dsl::diag::Diagnostic;
use liectl_dsl::model::Model;
use liectl_dsl::source::{SourceFile, Span};
use liectl_runtime::EstimatorConfig;
use liectl_runtime::sensor::EncoderConfig;
use liectl_runtime::trajectory::{MAX_SMOOTHNESS, Profile, ProfileError};
use std::path::{Path, PathBuf};

/// The most moves one reference or disturbance profile may hold.
pub const MAX_MOVES: usize = 16;

/// A rest-to-rest profile as the simulator keeps it.
pub type Trajectory = Profile<f64, MAX_MOVES>;

/// The default number of RK4 steps per control sample.
pub const DEFAULT_SUBSTEPS: usize = 10;

/// The default width of a simulated encoder counter (the Sensoray 626 counts with 24 bits).
pub const DEFAULT_COUNTER_BITS: u32 = 24;

/// The default low-pass cutoff of a velocity estimate, Hz.
pub const DEFAULT_CUTOFF_HZ: f64 = 50.0;

/// An encoder's jump bound when the scenario gives none: a quarter turn per sample, far
/// beyond any real motion and short of aliasing, within what the counter's bits hold.
pub fn default_max_jump(counts_per_rev: u32, counter_bits: u32) -> u32 {
    (counts_per_rev / 4).clamp(1, (1u32 << (counter_bits - 1)) - 1)
}

/// A checked scenario: names resolved to indices, numbers checked.
#[derive(Clone, Debug)]
pub struct Scenario {
    pub title: Option<String>,
    /// Length of the run, s.
    pub duration: f64,
    /// Control sample time, s.
    pub sample_time: f64,
    /// Number of sample intervals: the run has `samples + 1` control samples, at
    /// `t_k = k sample_time`, `k = 0..=samples`.
    pub samples: usize,
    /// RK4 steps per sample.
    pub substeps: usize,
    /// The plant's initial state, in the plant model's order.
    pub initial: Vec<f64>,
    /// One reference per output of the controller's model, in its order.
    pub references: Vec<Reference>,
    /// Profiles driving the plant's disturbances (a disturbance no profile drives is 0).
    pub disturbances: Vec<DisturbanceDrive>,
    pub sensing: Sensing,
    /// One entry per input of the controller's model, in its order.
    pub actuators: Vec<Actuator>,
    /// Parameter overrides for the plant, by name (checked to exist).
    pub plant_params: Vec<(String, f64)>,
    /// Extra measurement noise (none from a file: `liectl sim --noise` and the sweeps
    /// set it, [`Perturbation`](super::perturb::Perturbation)).
    pub noise: Option<Noise>,
}

/// White Gaussian noise added to every state the sensors read, before they read it (so
/// an encoder counts the noisy angle): standard deviation `std` in each state's unit, the
/// sequence fixed by `seed`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Noise {
    pub std: f64,
    pub seed: u64,
}

/// The reference of one output: `y*` and its derivatives come from `profile`.
#[derive(Clone, Debug)]
pub struct Reference {
    pub output: String,
    pub profile: Trajectory,
}

/// One profile driving a disturbance and, optionally, others with its derivatives:
/// `targets[k]` is the plant disturbance (index) that receives the profile's `k`-th
/// derivative.
#[derive(Clone, Debug, PartialEq)]
pub struct DisturbanceDrive {
    /// The disturbance the profile is named after (its `[disturbance.NAME]` table).
    pub name: String,
    pub profile: Trajectory,
    pub targets: Vec<usize>,
    /// Every value the profile gives is multiplied by this (1 from a file; a sweep's
    /// amplitude factor).
    pub scale: f64,
}

/// How the controller sees the state.
#[derive(Clone, Debug, PartialEq)]
pub enum Sensing {
    /// The true state.
    Ideal,
    /// Position states through encoders, their velocities estimated from the quantized
    /// positions; every other state is seen as it is.
    Encoders(Vec<EncoderSensor>),
}

/// One encoder: which state (controller model index) it reads and which state's value
/// its estimator provides.
#[derive(Clone, Debug, PartialEq)]
pub struct EncoderSensor {
    pub state: usize,
    pub config: EncoderConfig,
    pub velocity: Option<usize>,
    pub estimator: EstimatorConfig<f64>,
}

/// One input's actuator: saturation limits and DAC resolution over them.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Actuator {
    pub limits: Option<(f64, f64)>,
    pub dac_bits: Option<u32>,
}

/// A parsed scenario file before its names are checked against the models.
#[derive(Debug)]
pub struct Parsed {
    raw: raw::File,
    /// The file's path, for resolving `plant.model`.
    file: SourceFile,
}

impl Parsed {
    /// The plant model file the scenario names (`plant.model`), resolved against the
    /// scenario file's folder `base`, with the span of the key.
    pub fn plant_model(&self, base: &Path) -> Option<(PathBuf, Span)> {
        let plant = self.raw.plant.as_ref()?;
        let model = plant.get_ref().model.as_ref()?;
        Some((base.join(model.get_ref()), span(model)))
    }

    pub fn file(&self) -> &SourceFile {
        &self.file
    }
}

/// Parses a scenario's TOML (syntax and the schema's keys and types).
pub fn parse(file: &SourceFile) -> Result<Parsed, SimError> {
    let raw = crate::spanned::parse(file, "docs/scenarios.md")?;
    Ok(Parsed { raw, file: file.clone() })
}

/// Checks a parsed scenario against the controller's model (with its outputs' relative
/// degrees) and the plant's (the same model when the scenario names no other),
/// collecting every error.
pub fn resolve(
    parsed: &Parsed,
    controller: &Model,
    relative_degrees: &[usize],
    plant: &Model,
) -> Result<Scenario, SimError> {
    let mut r = Resolver { errors: Vec::new(), controller, relative_degrees, plant };
    let scenario = r.scenario(&parsed.raw);
    if r.errors.is_empty() {
        Ok(scenario)
    } else {
        r.errors.sort_by_key(|d| d.primary_span().map(|s| s.start).unwrap_or(u32::MAX));
        Err(SimError { files: vec![(parsed.file.clone(), r.errors)] })
    }
}

struct Resolver<'a> {
    errors: Vec<Diagnostic>,
    controller: &'a Model,
    relative_degrees: &'a [usize],
    plant: &'a Model,
}

/// Which model a name is looked up in, for the messages.
#[derive(Clone, Copy)]
enum Kind {
    State,
    Output,
    Input,
    Param,
    Disturbance,
}

impl Kind {
    fn word(self) -> &'static str {
        match self {
            Kind::State => "state",
            Kind::Output => "output",
            Kind::Input => "input",
            Kind::Param => "parameter",
            Kind::Disturbance => "disturbance",
        }
    }

    fn article(self) -> &'static str {
        match self {
            Kind::Output | Kind::Input => "an",
            _ => "a",
        }
    }
}

fn names(model: &Model, kind: Kind) -> Vec<&str> {
    match kind {
        Kind::State => model.states.iter().map(|s| s.name.as_str()).collect(),
        Kind::Output => model.outputs.iter().map(|o| o.name.as_str()).collect(),
        Kind::Input => model.inputs.iter().map(|s| s.name.as_str()).collect(),
        Kind::Param => model.params.iter().map(|p| p.name.as_str()).collect(),
        Kind::Disturbance => model.disturbances.iter().map(|d| d.name.as_str()).collect(),
    }
}

impl Resolver<'_> {
    fn error(&mut self, d: Diagnostic) {
        self.errors.push(d);
    }

    /// The index of `name` among `model`'s items of `kind`, or an error at the key.
    fn lookup(&mut self, model: &Model, kind: Kind, key: &str, name: &toml::Spanned<String>) -> Option<usize> {
        let all = names(model, kind);
        if let Some(i) = all.iter().position(|n| n == name.get_ref()) {
            return Some(i);
        }
        // error: `initial.theta3` is not a state of `flexible_joint`
        let mut d = Diagnostic::error(format!("`{key}` is not {} {} of `{}`", kind.article(), kind.word(), model.name))
            .at(span(name), format!("unknown {}", kind.word()));
        d = match liectl_dsl::check::nearest(name.get_ref(), all.iter().copied()) {
            Some(near) => d.help(format!("{} {} with a similar name exists: `{near}`", kind.article(), kind.word())),
            None if all.is_empty() => d.note(format!("`{}` has no {}s", model.name, kind.word())),
            None => d.note(format!(
                "the {}s of `{}` are {}",
                kind.word(),
                model.name,
                all.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
            )),
        };
        self.error(d);
        None
    }

    fn number(&mut self, key: &str, value: &toml::Spanned<raw::Num>) -> Option<f64> {
        crate::spanned::number(key, value).map_err(|d| self.error(d)).ok()
    }

    fn positive(&mut self, key: &str, value: &toml::Spanned<raw::Num>) -> Option<f64> {
        let v = self.number(key, value)?;
        if v <= 0.0 {
            // error: `sample_time` must be positive
            self.error(Diagnostic::error(format!("`{key}` must be positive")).at(span(value), format!("is {v}")));
            return None;
        }
        Some(v)
    }

    fn integer(&mut self, key: &str, value: &toml::Spanned<i64>, lo: i64, hi: i64) -> Option<i64> {
        integer_in(value, key, lo, hi).map_err(|d| self.error(d)).ok()
    }

    fn scenario(&mut self, raw: &raw::File) -> Scenario {
        let duration = self.positive("duration", &raw.duration);
        let sample_time = self.positive("sample_time", &raw.sample_time);
        let substeps = match &raw.substeps {
            Some(s) => self.integer("substeps", s, 1, 100_000).map_or(DEFAULT_SUBSTEPS, |v| v as usize),
            None => DEFAULT_SUBSTEPS,
        };
        let samples = match (duration, sample_time) {
            (Some(d), Some(dt)) => self.samples(d, dt, &raw.duration),
            _ => 0,
        };
        let mut initial = self.initial(raw);
        let references = self.references(raw);
        let disturbances = self.disturbances(raw);
        let sensing = self.sensing(raw);
        let actuators = self.actuators(raw);
        let plant_params = self.plant_params(raw);
        if let Some(key) = raw.trim_initial.as_ref().filter(|k| *k.get_ref()) {
            self.trim_initial(raw, key, &plant_params, &mut initial);
        }
        Scenario {
            title: raw.title.clone(),
            duration: duration.unwrap_or(0.0),
            sample_time: sample_time.unwrap_or(1.0),
            samples,
            substeps,
            initial,
            references,
            disturbances,
            sensing,
            actuators,
            plant_params,
            noise: None,
        }
    }

    fn samples(&mut self, duration: f64, dt: f64, key: &toml::Spanned<raw::Num>) -> usize {
        let ratio = duration / dt;
        let samples = ratio.round();
        if samples < 1.0 || (ratio - samples).abs() > 1e-9 * ratio.max(1.0) {
            // error: `duration` is not a whole number of samples
            self.error(
                Diagnostic::error("`duration` is not a whole number of samples")
                    .at(span(key), format!("{duration} s is {ratio} samples of {dt} s"))
                    .help("make `duration` a multiple of `sample_time`"),
            );
            return 0;
        }
        if samples > 1e9 {
            self.error(
                Diagnostic::error("`duration` is more than 10^9 samples")
                    .at(span(key), format!("{samples} samples of {dt} s"))
                    .help("use a longer `sample_time` or a shorter run"),
            );
            return 0;
        }
        samples as usize
    }

    fn initial(&mut self, raw: &raw::File) -> Vec<f64> {
        let mut x = vec![0.0; self.plant.states.len()];
        let plant = self.plant;
        for (name, value) in &raw.initial {
            let key = format!("initial.{}", name.get_ref());
            let index = self.lookup(plant, Kind::State, &key, name);
            if let (Some(i), Some(v)) = (index, self.number(&key, value)) {
                x[i] = v;
            }
        }
        x
    }

    /// `trim_initial = true`: the initial state becomes the plant's equilibrium nearest its
    /// operating point with the states `[initial]` names held there (the others and the
    /// inputs free; `liectl_dsl::trim`), or an error at the key.
    fn trim_initial(
        &mut self,
        raw: &raw::File,
        key: &toml::Spanned<bool>,
        params: &[(String, f64)],
        initial: &mut [f64],
    ) {
        let plant = self.plant;
        let values = plant.symbol_values_with(params);
        let n = plant.states.len();
        let mut held = vec![false; n + plant.inputs.len()];
        let mut start = plant.operating_state(&values);
        for name in raw.initial.keys() {
            if let Some(i) = plant.state_index(name.get_ref()) {
                (held[i], start[i]) = (true, initial[i]);
            }
        }
        let inputs = vec![0.0; plant.inputs.len()];
        match liectl_dsl::trim::trim(plant, &values, &start, &inputs, &held) {
            Ok(t) => initial.copy_from_slice(&t.state),
            Err(e) => {
                let names: Vec<&str> = raw.initial.keys().map(|k| k.get_ref().as_str()).collect();
                // error: `trim_initial`: no equilibrium found: the residual ... stopped at ...
                self.error(
                    Diagnostic::error(format!("`trim_initial`: {e}"))
                        .at(span(key), "asks for the nearest equilibrium")
                        .note(if names.is_empty() {
                            "nothing was held (name states in `[initial]` to hold them)".to_string()
                        } else {
                            format!("held: {}", names.join(", "))
                        }),
                );
            }
        }
    }

    /// A profile from `start` and `moves`, with smoothness `order`.
    fn profile(
        &mut self,
        key: &str,
        order: usize,
        start: Option<&toml::Spanned<raw::Num>>,
        moves: &[toml::Spanned<raw::Move>],
    ) -> Option<Trajectory> {
        let start = match start {
            Some(s) => self.number(&format!("{key}.start"), s)?,
            None => 0.0,
        };
        let mut profile = Trajectory::new(order, start).ok()?;
        if moves.len() > MAX_MOVES {
            self.error(
                Diagnostic::error(format!("`{key}.moves` has {} moves, more than {MAX_MOVES}", moves.len()))
                    .at(span(&moves[MAX_MOVES]), "one too many")
                    .help("split the run into several scenarios"),
            );
            return None;
        }
        let mut ok = true;
        for (i, m) in moves.iter().enumerate() {
            let mkey = format!("{key}.moves[{i}]");
            let mv = m.get_ref();
            let at = self.number(&format!("{mkey}.at"), &mv.at);
            let duration = self.number(&format!("{mkey}.duration"), &mv.duration);
            let to = self.number(&format!("{mkey}.to"), &mv.to);
            let (Some(at), Some(duration), Some(to)) = (at, duration, to) else {
                ok = false;
                continue;
            };
            if duration < 0.0 {
                // error: `reference.y.moves[1].duration` is negative
                self.error(
                    Diagnostic::error(format!("`{mkey}.duration` is negative"))
                        .at(span(&mv.duration), format!("is {duration}"))
                        .help("a move lasts zero seconds (a step) or more"),
                );
                ok = false;
                continue;
            }
            if let Err(e) = profile.push_move(at, duration, to) {
                let previous_end = profile.end_time().unwrap_or(0.0);
                let d = match e {
                    // error: `reference.y.moves[1]` starts before the previous move ends
                    ProfileError::Overlap => {
                        Diagnostic::error(format!("`{mkey}` starts before the previous move ends"))
                            .at(span(&mv.at), format!("starts at {at} s; the previous move ends at {previous_end} s"))
                            .help("list the moves in time order, each starting after the last one ends")
                    }
                    other => Diagnostic::error(format!("`{mkey}` is not a valid move ({other:?})")).at(span(m), "here"),
                };
                self.error(d);
                ok = false;
            }
        }
        ok.then_some(profile)
    }

    fn order(&mut self, key: &str, order: Option<&toml::Spanned<i64>>, default: usize) -> Option<usize> {
        match order {
            None => Some(default),
            Some(o) => self.integer(key, o, 0, MAX_SMOOTHNESS as i64).map(|v| v as usize),
        }
    }

    fn references(&mut self, raw: &raw::File) -> Vec<Reference> {
        let controller = self.controller;
        let mut found: Vec<Option<Reference>> = vec![None; controller.outputs.len()];
        for (name, spec) in &raw.reference {
            let key = format!("reference.{}", name.get_ref());
            let Some(index) = self.lookup(controller, Kind::Output, &key, name) else { continue };
            let r = self.relative_degrees.get(index).copied().unwrap_or(0);
            let spec = spec.get_ref();
            let Some(order) = self.order(&format!("{key}.order"), spec.order.as_ref(), r.max(1)) else { continue };
            if order < r {
                // error: `reference.y.order` is below the relative degree of `y`
                let o = spec.order.as_ref().expect("an order below the default was given");
                self.error(
                    Diagnostic::error(format!("`{key}.order` is below the relative degree of `{}`", name.get_ref()))
                        .at(span(o), format!("order {order}, but `{}` has relative degree {r}", name.get_ref()))
                        .note(format!(
                            "the controllers need y* and its derivatives up to order {r}, continuous through every move"
                        ))
                        .help(format!("use `order = {r}` or more, or leave `order` out (it defaults to {r})")),
                );
                continue;
            }
            if let Some(profile) = self.profile(&key, order, spec.start.as_ref(), &spec.moves) {
                found[index] = Some(Reference { output: name.get_ref().clone(), profile });
            }
        }
        let mut references = Vec::new();
        for (i, slot) in found.into_iter().enumerate() {
            match slot {
                Some(r) => references.push(r),
                None => {
                    let output = &controller.outputs[i].name;
                    if !raw.reference.keys().any(|k| k.get_ref() == output) {
                        // error: no reference for the output `y`
                        self.error(
                            Diagnostic::error(format!("no reference for the output `{output}`"))
                                .at(Span::new(0, 0), "the scenario has no `[reference.".to_string() + output + "]`")
                                .help(format!(
                                    "add `[reference.{output}]` with `start` and `moves` (an empty `moves` holds `start`)"
                                )),
                        );
                    }
                }
            }
        }
        references
    }

    fn disturbances(&mut self, raw: &raw::File) -> Vec<DisturbanceDrive> {
        let plant = self.plant;
        let mut driven: Vec<Option<String>> = vec![None; plant.disturbances.len()];
        let mut drives = Vec::new();
        for (name, spec) in &raw.disturbance {
            let key = format!("disturbance.{}", name.get_ref());
            let spec = spec.get_ref();
            let mut targets = Vec::new();
            let mut ok = true;
            let mut claim =
                |this: &mut Self, k: &str, n: &toml::Spanned<String>| match this.lookup(plant, Kind::Disturbance, k, n)
                {
                    Some(i) => {
                        if let Some(first) = &driven[i] {
                            // error: `disturbance.phi.derivatives[0]` drives `dphi` a second time
                            this.error(
                                Diagnostic::error(format!("`{k}` drives `{}` a second time", n.get_ref()))
                                    .at(span(n), format!("already driven by `{first}`")),
                            );
                            None
                        } else {
                            driven[i] = Some(k.to_string());
                            Some(i)
                        }
                    }
                    None => None,
                };
            match claim(self, &key, name) {
                Some(i) => targets.push(i),
                None => ok = false,
            }
            let derivatives = spec.derivatives.as_ref().map(|d| d.get_ref().as_slice()).unwrap_or(&[]);
            for (k, d) in derivatives.iter().enumerate() {
                match claim(self, &format!("{key}.derivatives[{k}]"), d) {
                    Some(i) => targets.push(i),
                    None => ok = false,
                }
            }
            let default_order = derivatives.len().max(1);
            let Some(order) = self.order(&format!("{key}.order"), spec.order.as_ref(), default_order) else { continue };
            if order < derivatives.len() {
                let o = spec.order.as_ref().expect("an order below the default was given");
                // error: `disturbance.phi.order` is below the number of derivatives it drives
                self.error(
                    Diagnostic::error(format!("`{key}.order` is below the number of derivatives it drives"))
                        .at(span(o), format!("order {order}, but {} derivatives are driven", derivatives.len()))
                        .note("a profile of order r has continuous derivatives up to order r only")
                        .help(format!("use `order = {}` or more", derivatives.len())),
                );
                continue;
            }
            if let Some(profile) = self.profile(&key, order, spec.start.as_ref(), &spec.moves)
                && ok
            {
                drives.push(DisturbanceDrive { name: name.get_ref().clone(), profile, targets, scale: 1.0 });
            }
        }
        drives
    }

    fn sensing(&mut self, raw: &raw::File) -> Sensing {
        let Some(spec) = &raw.sensing else { return Sensing::Ideal };
        let spec = spec.get_ref();
        let kind = spec.kind.get_ref().as_str();
        match kind {
            "ideal" => {
                if let Some(first) = spec.encoders.first() {
                    // error: `sensing.encoders` given with `kind = "ideal"`
                    self.error(
                        Diagnostic::error("`sensing.encoders` given with `kind = \"ideal\"`")
                            .at(span(first), "ideal sensing reads no encoders")
                            .also(span(&spec.kind), "the sensing is ideal here")
                            .help("use `kind = \"encoders\"`, or remove the encoders"),
                    );
                }
                Sensing::Ideal
            }
            "encoders" => {
                if spec.encoders.is_empty() {
                    self.error(
                        Diagnostic::error("`sensing.kind = \"encoders\"` without any `[[sensing.encoders]]`")
                            .at(span(&spec.kind), "no encoder is described")
                            .help("add a `[[sensing.encoders]]` table per encoder, with `state` and `counts_per_rev`"),
                    );
                }
                let mut sensors = Vec::new();
                let mut used: Vec<Option<String>> = vec![None; self.controller.states.len()];
                for (i, e) in spec.encoders.iter().enumerate() {
                    if let Some(s) = self.encoder(&format!("sensing.encoders[{i}]"), e.get_ref(), &mut used) {
                        sensors.push(s);
                    }
                }
                Sensing::Encoders(sensors)
            }
            other => {
                // error: `sensing.kind` must be "ideal" or "encoders"
                let guess = liectl_dsl::check::nearest(other, ["ideal", "encoders"]);
                let mut d = Diagnostic::error("`sensing.kind` must be \"ideal\" or \"encoders\"")
                    .at(span(&spec.kind), format!("is \"{other}\""));
                if let Some(g) = guess {
                    d = d.help(format!("did you mean \"{g}\"?"));
                }
                self.error(d);
                Sensing::Ideal
            }
        }
    }

    fn claim_state(
        &mut self,
        key: &str,
        name: &toml::Spanned<String>,
        used: &mut [Option<String>],
        role: &str,
    ) -> Option<usize> {
        let controller = self.controller;
        let i = self.lookup(controller, Kind::State, key, name)?;
        if let Some(first) = &used[i] {
            // error: `sensing.encoders[1].state` measures `theta1` a second time
            self.error(
                Diagnostic::error(format!("`{key}` {role} `{}` a second time", name.get_ref()))
                    .at(span(name), format!("already set by `{first}`")),
            );
            return None;
        }
        used[i] = Some(key.to_string());
        Some(i)
    }

    fn encoder(&mut self, key: &str, e: &raw::Encoder, used: &mut [Option<String>]) -> Option<EncoderSensor> {
        let state = self.claim_state(&format!("{key}.state"), &e.state, used, "measures");
        let velocity = match &e.velocity {
            Some(v) => Some(self.claim_state(&format!("{key}.velocity"), v, used, "estimates")?),
            None => None,
        };
        let counts = self.integer(&format!("{key}.counts_per_rev"), &e.counts_per_rev, 1, u32::MAX as i64);
        let bits = match &e.counter_bits {
            Some(b) => self.integer(&format!("{key}.counter_bits"), b, 2, 32).map(|b| b as u32),
            None => Some(DEFAULT_COUNTER_BITS),
        };
        let (counts, bits) = (counts? as u32, bits?);
        let max_jump = match &e.max_jump_counts {
            Some(j) => self.integer(&format!("{key}.max_jump_counts"), j, 1, (1i64 << (bits - 1)) - 1)? as u32,
            None => default_max_jump(counts, bits),
        };
        let estimator = match (&e.estimator, velocity) {
            (Some(spec), Some(_)) => self.estimator(&format!("{key}.estimator"), spec)?,
            (Some(spec), None) => {
                // error: `sensing.encoders[0].estimator` without a `velocity` state to estimate
                self.error(
                    Diagnostic::error(format!("`{key}.estimator` without a `velocity` state to estimate"))
                        .at(span(spec), "estimates nothing")
                        .help(format!("name the state it estimates, such as `velocity = \"omega1\"`, in `{key}`")),
                );
                return None;
            }
            (None, _) => EstimatorConfig::LowPass { cutoff_hz: DEFAULT_CUTOFF_HZ },
        };
        let config = EncoderConfig { counts_per_rev: counts, counter_bits: bits, max_jump_counts: max_jump };
        Some(EncoderSensor { state: state?, config, velocity, estimator })
    }

    fn estimator(&mut self, key: &str, spec: &toml::Spanned<raw::Estimator>) -> Option<EstimatorConfig<f64>> {
        let e = spec.get_ref();
        let kind = e.kind.get_ref().as_str();
        let kinds = ["low_pass", "levant", "implicit_levant"];
        let needs = |this: &mut Self, field: &str, value: &Option<toml::Spanned<raw::Num>>| -> Option<f64> {
            match value {
                Some(v) => this.positive(&format!("{key}.{field}"), v),
                None => {
                    // error: `sensing.encoders[0].estimator` needs `lipschitz` for "levant"
                    this.error(
                        Diagnostic::error(format!("`{key}` needs `{field}` for \"{kind}\""))
                            .at(span(spec), format!("no `{field}`")),
                    );
                    None
                }
            }
        };
        let unused = |this: &mut Self, field: &str, value: &Option<toml::Spanned<raw::Num>>| {
            if let Some(v) = value {
                this.error(
                    Diagnostic::error(format!("`{key}.{field}` does not apply to \"{kind}\""))
                        .at(span(v), "not a setting of this estimator"),
                );
            }
        };
        match kind {
            "low_pass" => {
                unused(self, "lipschitz", &e.lipschitz);
                let cutoff_hz = match &e.cutoff_hz {
                    Some(v) => self.positive(&format!("{key}.cutoff_hz"), v)?,
                    None => DEFAULT_CUTOFF_HZ,
                };
                Some(EstimatorConfig::LowPass { cutoff_hz })
            }
            "levant" | "implicit_levant" => {
                unused(self, "cutoff_hz", &e.cutoff_hz);
                let lipschitz = needs(self, "lipschitz", &e.lipschitz)?;
                Some(if kind == "levant" {
                    EstimatorConfig::Levant { lipschitz }
                } else {
                    EstimatorConfig::ImplicitLevant { lipschitz }
                })
            }
            other => {
                // error: `sensing.encoders[0].estimator.kind` must be one of "low_pass", ...
                let mut d = Diagnostic::error(format!(
                    "`{key}.kind` must be one of {}",
                    kinds.iter().map(|k| format!("\"{k}\"")).collect::<Vec<_>>().join(", ")
                ))
                .at(span(&e.kind), format!("is \"{other}\""));
                if let Some(g) = liectl_dsl::check::nearest(other, kinds) {
                    d = d.help(format!("did you mean \"{g}\"?"));
                }
                self.error(d);
                None
            }
        }
    }

    fn actuators(&mut self, raw: &raw::File) -> Vec<Actuator> {
        let controller = self.controller;
        let plant = self.plant;
        // The declared limits: the plant's `input V in [lo, hi]`, else the controller
        // model's.
        let mut actuators: Vec<Actuator> = controller
            .inputs
            .iter()
            .map(|u| {
                let declared = plant.inputs.iter().find(|p| p.name == u.name).and_then(|p| p.range).or(u.range);
                Actuator { limits: declared, dac_bits: None }
            })
            .collect();
        for (name, spec) in &raw.actuator {
            let key = format!("actuator.{}", name.get_ref());
            let Some(i) = self.lookup(controller, Kind::Input, &key, name) else { continue };
            let spec = spec.get_ref();
            if let Some(limits) = &spec.limits {
                let values = limits.get_ref();
                if values.len() != 2 {
                    self.error(
                        Diagnostic::error(format!("`{key}.limits` must be `[lo, hi]`"))
                            .at(span(limits), format!("{} values", values.len())),
                    );
                    continue;
                }
                let lo = self.number(&format!("{key}.limits[0]"), &values[0]);
                let hi = self.number(&format!("{key}.limits[1]"), &values[1]);
                let (Some(lo), Some(hi)) = (lo, hi) else { continue };
                if lo >= hi {
                    // error: `actuator.V.limits` is empty
                    self.error(
                        Diagnostic::error(format!("`{key}.limits` is empty"))
                            .at(span(limits), format!("[{lo}, {hi}]: the lower limit must be below the upper")),
                    );
                    continue;
                }
                actuators[i].limits = Some((lo, hi));
            }
            if let Some(bits) = &spec.dac_bits {
                let Some(b) = self.integer(&format!("{key}.dac_bits"), bits, 1, 32) else { continue };
                if actuators[i].limits.is_none() {
                    // error: `actuator.V.dac_bits` without limits
                    self.error(
                        Diagnostic::error(format!("`{key}.dac_bits` without limits"))
                            .at(span(bits), "a DAC's codes span the actuator's range")
                            .help(format!(
                                "give `{key}.limits = [lo, hi]`, or declare them in the model (`input {} in [lo, hi]`)",
                                name.get_ref()
                            )),
                    );
                    continue;
                }
                actuators[i].dac_bits = Some(b as u32);
            }
        }
        actuators
    }

    fn plant_params(&mut self, raw: &raw::File) -> Vec<(String, f64)> {
        let Some(plant_spec) = &raw.plant else { return Vec::new() };
        let plant = self.plant;
        let mut params = Vec::new();
        for (name, value) in &plant_spec.get_ref().params {
            let key = format!("plant.params.{}", name.get_ref());
            let index = self.lookup(plant, Kind::Param, &key, name);
            if let (Some(_), Some(v)) = (index, self.number(&key, value)) {
                params.push((name.get_ref().clone(), v));
            }
        }
        params
    }
}

/// The TOML schema, as serde reads it: every value keeps its span.
mod raw {
    use serde::Deserialize;
    use std::collections::BTreeMap;
    use toml::Spanned;

    pub use crate::spanned::Num;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct File {
        pub title: Option<String>,
        pub duration: Spanned<Num>,
        pub sample_time: Spanned<Num>,
        pub substeps: Option<Spanned<i64>>,
        #[serde(default)]
        pub initial: BTreeMap<Spanned<String>, Spanned<Num>>,
        pub trim_initial: Option<Spanned<bool>>,
        #[serde(default)]
        pub reference: BTreeMap<Spanned<String>, Spanned<ReferenceProfile>>,
        #[serde(default)]
        pub disturbance: BTreeMap<Spanned<String>, Spanned<DisturbanceProfile>>,
        pub sensing: Option<Spanned<Sensing>>,
        #[serde(default)]
        pub actuator: BTreeMap<Spanned<String>, Spanned<Actuator>>,
        pub plant: Option<Spanned<Plant>>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct ReferenceProfile {
        pub start: Option<Spanned<Num>>,
        pub order: Option<Spanned<i64>>,
        #[serde(default)]
        pub moves: Vec<Spanned<Move>>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct DisturbanceProfile {
        pub start: Option<Spanned<Num>>,
        pub order: Option<Spanned<i64>>,
        #[serde(default)]
        pub moves: Vec<Spanned<Move>>,
        pub derivatives: Option<Spanned<Vec<Spanned<String>>>>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Move {
        pub at: Spanned<Num>,
        pub duration: Spanned<Num>,
        pub to: Spanned<Num>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Sensing {
        pub kind: Spanned<String>,
        #[serde(default)]
        pub encoders: Vec<Spanned<Encoder>>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Encoder {
        pub state: Spanned<String>,
        pub counts_per_rev: Spanned<i64>,
        pub counter_bits: Option<Spanned<i64>>,
        pub max_jump_counts: Option<Spanned<i64>>,
        pub velocity: Option<Spanned<String>>,
        pub estimator: Option<Spanned<Estimator>>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Estimator {
        pub kind: Spanned<String>,
        pub cutoff_hz: Option<Spanned<Num>>,
        pub lipschitz: Option<Spanned<Num>>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Actuator {
        pub limits: Option<Spanned<Vec<Spanned<Num>>>>,
        pub dac_bits: Option<Spanned<i64>>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Plant {
        pub model: Option<Spanned<String>>,
        #[serde(default)]
        pub params: BTreeMap<Spanned<String>, Spanned<Num>>,
    }
}
