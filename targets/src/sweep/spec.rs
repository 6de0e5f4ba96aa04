//! The sweep file (TOML): what varies from run to run, and what a run must do to pass.
//! Every key is documented in docs/sweeps.md; every error points at its key.
//!
//! ```toml
//! runs = 1000                       # default for --runs
//! seed = 1                          # default for --seed
//! [params]                          # plant parameters
//! Ja = { kind = "uniform", spread = 0.2 }      # the plant's value (1 +- 20 %)
//! [initial]                         # initial states, around the scenario's
//! [disturbance]                     # factors on the scenario's disturbance profiles
//! [sensing]
//! counts_per_rev = { kind = "values", values = [4000, 1000] }
//! noise = { kind = "log_uniform", range = [1e-5, 1e-3] }
//! [pass]
//! max_abs_error = 0.05
//! ```
//!
//! Run `i` draws its factors, in the order [`Sweep::factors`] lists them, from a ChaCha8
//! generator seeded with the sweep's seed on stream `i`: its values depend on (seed, i)
//! alone, not on the other runs, the number of threads or the shard.

use crate::sim::scenario::{Noise, Sensing};
use crate::sim::{Perturbation, SimError, Simulation};
use crate::spanned::{Num, integer_in, number, parse, span};
use liectl_dsl::diag::Diagnostic;
use liectl_dsl::source::{SourceFile, Span};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{RngCore, SeedableRng};
use rand_distr::{Distribution as _, StandardNormal};
use std::collections::BTreeMap;
use toml::Spanned;

const DOCS: &str = "docs/sweeps.md";

/// A checked sweep file.
#[derive(Clone, Debug, PartialEq)]
pub struct Sweep {
    /// The number of runs and the seed when the command line gives none.
    pub runs: u64,
    pub seed: u64,
    pub factors: Vec<Factor>,
    pub pass: Pass,
}

/// One thing that varies.
#[derive(Clone, Debug, PartialEq)]
pub struct Factor {
    /// How reports name it: `Ja`, `theta1(0)`, `phi (factor)`, `counts_per_rev`, `noise`.
    pub label: String,
    pub target: Target,
    pub distribution: Distribution,
    /// The value it varies around (the plant's, the scenario's; 1 for a disturbance's
    /// factor; 0 for the noise).
    pub nominal: f64,
}

/// What a factor sets.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Target {
    Param(String),
    Initial(String),
    Disturbance(String),
    CountsPerRev,
    Noise,
}

/// How a factor's value is drawn.
#[derive(Clone, Debug, PartialEq)]
pub enum Distribution {
    /// Uniform on `[lo, hi]`.
    Uniform { lo: f64, hi: f64 },
    /// Normal, truncated to `mean +- truncate sigma` (redrawn until inside).
    Normal { mean: f64, sigma: f64, truncate: f64 },
    /// `exp` of a uniform on `[ln lo, ln hi]`.
    LogUniform { lo: f64, hi: f64 },
    /// One of the values, each as likely.
    Values(Vec<f64>),
}

/// What a run must do to pass: every bound given, and no fault (a trip, a plant state
/// that stopped being finite).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Pass {
    pub max_abs_error: Option<f64>,
    pub isi: Option<f64>,
    pub peak_input: Option<f64>,
    pub settling_time: Option<f64>,
    /// The band |y - y*| must stay within to count as settled (output units).
    pub settling_band: f64,
    /// A run that leaves a declared range fails (its status has `OUT_OF_RANGE`).
    pub allow_out_of_range: bool,
}

impl Pass {
    /// The bounds given, by figure name (`max_abs_error`, `isi`, `peak_input`,
    /// `settling_time`).
    pub fn bounds(&self) -> Vec<(String, f64)> {
        let all = [
            ("max_abs_error", self.max_abs_error),
            ("isi", self.isi),
            ("peak_input", self.peak_input),
            ("settling_time", self.settling_time),
        ];
        all.iter().filter_map(|&(n, b)| Some((n.to_string(), b?))).collect()
    }
}

/// The default settling band.
pub const DEFAULT_SETTLING_BAND: f64 = 0.01;

impl Distribution {
    /// One draw.
    fn draw(&self, rng: &mut ChaCha8Rng) -> f64 {
        match self {
            Distribution::Uniform { lo, hi } => lo + (hi - lo) * unit(rng),
            Distribution::LogUniform { lo, hi } => (lo.ln() + (hi.ln() - lo.ln()) * unit(rng)).exp(),
            Distribution::Normal { mean, sigma, truncate } => loop {
                let z: f64 = StandardNormal.sample(rng);
                if z.abs() <= *truncate {
                    break mean + sigma * z;
                }
            },
            Distribution::Values(values) => values[(rng.next_u64() % values.len() as u64) as usize],
        }
    }

    /// The smallest and largest value it can give.
    pub fn bounds(&self) -> (f64, f64) {
        match self {
            Distribution::Uniform { lo, hi } | Distribution::LogUniform { lo, hi } => (*lo, *hi),
            Distribution::Normal { mean, sigma, truncate } => (mean - truncate * sigma, mean + truncate * sigma),
            Distribution::Values(v) => {
                (v.iter().copied().fold(f64::INFINITY, f64::min), v.iter().copied().fold(f64::NEG_INFINITY, f64::max))
            }
        }
    }
}

/// A uniform draw on `[0, 1)` from the top 53 bits.
fn unit(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// One run's draws: each factor's value, in [`Sweep::factors`] order, and the noise's
/// seed when the noise varies.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Draw {
    pub run: u64,
    pub values: Vec<f64>,
    pub noise_seed: Option<u64>,
}

impl Sweep {
    /// Run `run`'s draws.
    pub fn draw(&self, seed: u64, run: u64) -> Draw {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(run);
        let values = self.factors.iter().map(|f| f.distribution.draw(&mut rng)).collect();
        let noise_seed = self.factors.iter().any(|f| f.target == Target::Noise).then(|| rng.next_u64());
        Draw { run, values, noise_seed }
    }

    /// What a draw changes in the scenario.
    pub fn perturbation(&self, draw: &Draw) -> Perturbation {
        perturbation(self.factors.iter().map(|f| &f.target), draw)
    }
}

/// What a draw of factors setting `targets` changes in the scenario.
pub fn perturbation<'t>(targets: impl Iterator<Item = &'t Target>, draw: &Draw) -> Perturbation {
    let mut p = Perturbation::default();
    for (target, &v) in targets.zip(&draw.values) {
        match target {
            Target::Param(name) => p.params.push((name.clone(), v)),
            Target::Initial(name) => p.initial.push((name.clone(), v)),
            Target::Disturbance(name) => p.disturbances.push((name.clone(), v)),
            // Checked to be whole and in range when read.
            Target::CountsPerRev => p.counts_per_rev = Some(v as u32),
            Target::Noise => p.noise = Some(Noise { std: v, seed: draw.noise_seed.unwrap_or(0) }),
        }
    }
    p
}

/// Reads and checks the sweep `file` against the simulation it perturbs.
pub fn load(file: &SourceFile, sim: &Simulation) -> Result<Sweep, SimError> {
    let raw: raw::File = parse(file, DOCS)?;
    let mut errors = Vec::new();
    let sweep = resolve(&raw, sim, &mut errors);
    match sweep {
        Some(s) if errors.is_empty() => Ok(s),
        _ => {
            errors.sort_by_key(|d: &Diagnostic| d.primary_span().map(|s| s.start).unwrap_or(u32::MAX));
            Err(SimError { files: vec![(file.clone(), errors)] })
        }
    }
}

fn resolve(raw: &raw::File, sim: &Simulation, errors: &mut Vec<Diagnostic>) -> Option<Sweep> {
    let runs = raw.runs.as_ref().map(|r| integer_in(r, "runs", 1, 1 << 40)).transpose().map_err(|d| errors.push(d));
    let seed = raw.seed.as_ref().map(|s| integer_in(s, "seed", 0, i64::MAX)).transpose().map_err(|d| errors.push(d));
    let pass = pass(&raw.pass, errors);
    let mut factors = Vec::new();
    // A factor: what it sets and its nominal value (or why the name is wrong), its
    // distribution, and a check beyond the distribution's own.
    let mut add = |key: String, spec: &Spanned<raw::Dist>, target: Result<(Target, f64), Diagnostic>, check: Check| {
        let checked = target.and_then(|(target, nominal)| {
            let d = distribution(&key, spec, nominal).and_then(|d| check(&key, spec, d))?;
            Ok(Factor { label: label(&target), target, distribution: d, nominal })
        });
        match checked {
            Ok(factor) => factors.push(factor),
            Err(d) => errors.push(d),
        }
    };
    let any: Check = |_, _, d| Ok(d);
    for (name, spec) in &raw.params {
        let key = format!("params.{}", name.get_ref());
        match sim.plant_file_value(name.get_ref()) {
            Some(v) => {
                let nominal = sim.scenario.plant_params.iter().find(|(n, _)| n == name.get_ref()).map_or(v, |p| p.1);
                add(key, spec, Ok((Target::Param(name.get_ref().clone()), nominal)), any);
            }
            None => {
                let what = format!("a parameter of the plant `{}`", sim.plant_name);
                add(key.clone(), spec, Err(unknown(&key, name, &what, sim.plant_param_names())), any);
            }
        }
    }
    for (name, spec) in &raw.initial {
        let key = format!("initial.{}", name.get_ref());
        match sim.state_names.iter().position(|s| s == name.get_ref()) {
            Some(i) => add(key, spec, Ok((Target::Initial(name.get_ref().clone()), sim.scenario.initial[i])), any),
            None => {
                let what = format!("a state of the plant `{}`", sim.plant_name);
                let known = sim.state_names.iter().map(String::as_str);
                add(key.clone(), spec, Err(unknown(&key, name, &what, known)), any);
            }
        }
    }
    for (name, spec) in &raw.disturbance {
        let key = format!("disturbance.{}", name.get_ref());
        if sim.scenario.disturbances.iter().any(|d| &d.name == name.get_ref()) {
            add(key, spec, Ok((Target::Disturbance(name.get_ref().clone()), 1.0)), any);
        } else {
            let known = sim.scenario.disturbances.iter().map(|d| d.name.as_str());
            add(key.clone(), spec, Err(unknown(&key, name, "a disturbance profile of the scenario", known)), any);
        }
    }
    if let Some(sensing) = &raw.sensing {
        let counts = match &sim.scenario.sensing {
            Sensing::Encoders(list) => list.first().map(|e| e.config.counts_per_rev),
            Sensing::Ideal => None,
        };
        if let Some(spec) = &sensing.get_ref().counts_per_rev {
            let key = "sensing.counts_per_rev".to_string();
            let target = counts.map(|c| (Target::CountsPerRev, c as f64)).ok_or_else(|| {
                Diagnostic::error(format!("`{key}` varies encoders, and the scenario has none"))
                    .at(span(spec), "no encoder to change")
                    .help("give the scenario `sensing.kind = \"encoders\"`, or drop this key")
            });
            add(key, spec, target, whole_counts);
        }
        if let Some(spec) = &sensing.get_ref().noise {
            add("sensing.noise".into(), spec, Ok((Target::Noise, 0.0)), |key, spec, d| {
                if d.bounds().0 < 0.0 {
                    return Err(Diagnostic::error(format!(
                        "`{key}` is a standard deviation, so it cannot be negative"
                    ))
                    .at(span(spec), "can draw a value below 0"));
                }
                Ok(d)
            });
        }
    }
    let (Ok(runs), Ok(seed), Some(pass)) = (runs, seed, pass) else { return None };
    Some(Sweep { runs: runs.unwrap_or(1000) as u64, seed: seed.unwrap_or(1) as u64, factors, pass })
}

/// A check of a factor's distribution beyond its own (whole counts, no negative noise).
type Check = fn(&str, &Spanned<raw::Dist>, Distribution) -> Result<Distribution, Diagnostic>;

/// error: `params.Jc` is not a parameter of the plant `flexible_joint`
fn unknown<'a>(key: &str, name: &Spanned<String>, what: &str, known: impl Iterator<Item = &'a str>) -> Diagnostic {
    let known: Vec<String> = known.map(|k| format!("`{k}`")).collect();
    let mut d = Diagnostic::error(format!("`{key}` is not {what}")).at(span(name), "unknown name");
    d = d.note(format!("the choices: {}", if known.is_empty() { "none".into() } else { known.join(", ") }));
    d
}

fn whole_counts(key: &str, spec: &Spanned<raw::Dist>, d: Distribution) -> Result<Distribution, Diagnostic> {
    let whole = |v: f64| v.fract() == 0.0 && (1.0..=u32::MAX as f64).contains(&v);
    if matches!(&d, Distribution::Values(v) if v.iter().all(|&x| whole(x))) {
        return Ok(d);
    }
    Err(Diagnostic::error(format!("`{key}` must be a list of whole numbers from 1 to 2^32 - 1"))
        .at(span(spec), "counts per revolution are counted")
        .help("use `kind = \"values\"`, such as `values = [4000, 1000]`"))
}

/// How reports name a factor.
fn label(target: &Target) -> String {
    match target {
        Target::Param(n) => n.clone(),
        Target::Initial(n) => format!("{n}(0)"),
        Target::Disturbance(n) => format!("{n} (factor)"),
        Target::CountsPerRev => "counts_per_rev".into(),
        Target::Noise => "noise".into(),
    }
}

fn pass(raw: &Option<Spanned<raw::Pass>>, errors: &mut Vec<Diagnostic>) -> Option<Pass> {
    let Some(spec) = raw else { return Some(Pass { settling_band: DEFAULT_SETTLING_BAND, ..Pass::default() }) };
    let p = spec.get_ref();
    let mut failed = false;
    let mut bound = |key: &str, v: &Option<Spanned<Num>>| -> Option<f64> {
        let v = v.as_ref()?;
        let value = number(&format!("pass.{key}"), v).and_then(|x| {
            if x > 0.0 {
                Ok(x)
            } else {
                Err(Diagnostic::error(format!("`pass.{key}` must be above 0")).at(span(v), format!("is {x}")))
            }
        });
        let value = value.map_err(|d| errors.push(d)).ok();
        failed |= value.is_none();
        value
    };
    let pass = Pass {
        max_abs_error: bound("max_abs_error", &p.max_abs_error),
        isi: bound("isi", &p.isi),
        peak_input: bound("peak_input", &p.peak_input),
        settling_time: bound("settling_time", &p.settling_time),
        settling_band: bound("settling_band", &p.settling_band).unwrap_or(DEFAULT_SETTLING_BAND),
        allow_out_of_range: p.allow_out_of_range.as_ref().is_some_and(|a| *a.get_ref()),
    };
    (!failed).then_some(pass)
}

/// A factor's distribution; `nominal` is the value `spread` and `factor` are relative to.
fn distribution(key: &str, spec: &Spanned<raw::Dist>, nominal: f64) -> Result<Distribution, Diagnostic> {
    let r = DistReader { key, spec, d: spec.get_ref(), nominal };
    match spec.get_ref().kind.get_ref().as_str() {
        "uniform" => r.uniform(),
        "log_uniform" => r.log_uniform(),
        "normal" => r.normal(),
        "values" => r.values(),
        other => {
            // error: `params.Ja.kind` is `gauss`, not a distribution liectl knows
            Err(Diagnostic::error(format!("`{key}.kind` is `{other}`, not a distribution liectl knows"))
                .at(span(&spec.get_ref().kind), "unknown kind")
                .help("the kinds: `uniform`, `normal`, `log_uniform`, `values`"))
        }
    }
}

/// One factor's distribution table, read kind by kind; every error is at its key.
struct DistReader<'a> {
    key: &'a str,
    spec: &'a Spanned<raw::Dist>,
    d: &'a raw::Dist,
    nominal: f64,
}

impl DistReader<'_> {
    fn kind(&self) -> &str {
        self.d.kind.get_ref()
    }

    fn error(&self, message: String, at: Span, label: impl Into<String>) -> Diagnostic {
        Diagnostic::error(message).at(at, label)
    }

    fn num(&self, field: &str, v: &Spanned<Num>) -> Result<f64, Diagnostic> {
        number(&format!("{}.{field}", self.key), v)
    }

    /// A number that must be above 0 (`at_least` for a bound of its own).
    fn positive(&self, field: &str, v: &Spanned<Num>, at_least: Option<f64>) -> Result<f64, Diagnostic> {
        let x = self.num(field, v)?;
        match at_least {
            Some(min) if x < min => {
                Err(self.error(format!("`{}.{field}` must be at least {min}", self.key), span(v), format!("is {x}")))
            }
            None if x <= 0.0 => {
                Err(self.error(format!("`{}.{field}` must be above 0", self.key), span(v), format!("is {x}")))
            }
            _ => Ok(x),
        }
    }

    /// `[lo, hi]` with lo <= hi.
    fn pair(&self, field: &str, v: &Spanned<Vec<Spanned<Num>>>) -> Result<(f64, f64), Diagnostic> {
        let key = self.key;
        let [lo, hi] = v.get_ref().as_slice() else {
            return Err(self.error(
                format!("`{key}.{field}` must be two numbers, [lo, hi]"),
                span(v),
                "expected [lo, hi]",
            ));
        };
        let (lo, hi) = (self.num(field, lo)?, self.num(field, hi)?);
        if lo > hi {
            return Err(self.error(
                format!("`{key}.{field}` runs from {lo} down to {hi}"),
                span(v),
                "expected [lo, hi] with lo <= hi",
            ));
        }
        Ok((lo, hi))
    }

    /// A relative key (`spread`, `factor`): above 0, and of a nominal value that is not 0.
    fn relative(&self, field: &str, v: &Option<Spanned<Num>>) -> Result<Option<f64>, Diagnostic> {
        let Some(v) = v else { return Ok(None) };
        if self.nominal == 0.0 {
            let message = format!("`{}.{field}` is relative to a nominal value of 0", self.key);
            return Err(self
                .error(message, span(v), "would vary nothing")
                .help("give an absolute `range` (or `sigma`) instead"));
        }
        self.positive(field, v, None).map(Some)
    }

    /// Exactly one of a relative form and an absolute one.
    fn one_of<T>(&self, relative: Option<T>, absolute: Option<T>, names: &str) -> Result<T, Diagnostic> {
        match (relative, absolute) {
            (Some(r), None) | (None, Some(r)) => Ok(r),
            _ => Err(self.error(
                format!("`{}` needs exactly one of {names}", self.key),
                span(self.spec),
                format!("a `{}` distribution", self.kind()),
            )),
        }
    }

    /// No key the kind does not take.
    fn only(&self, allowed: &[&str]) -> Result<(), Diagnostic> {
        let d = self.d;
        let given = [
            ("spread", d.spread.is_some()),
            ("range", d.range.is_some()),
            ("sigma", d.sigma.is_some()),
            ("truncate", d.truncate.is_some()),
            ("factor", d.factor.is_some()),
            ("values", d.values.is_some()),
        ];
        let Some((name, _)) = given.iter().find(|(name, set)| *set && !allowed.contains(name)) else { return Ok(()) };
        let takes: Vec<String> = allowed.iter().map(|a| format!("`{a}`")).collect();
        let kind = self.kind();
        Err(self
            .error(format!("`{}.{name}` does not apply to a `{kind}` distribution", self.key), span(self.spec), "here")
            .help(format!("a `{kind}` distribution takes {}", takes.join(", "))))
    }

    fn range(&self) -> Result<Option<(f64, f64)>, Diagnostic> {
        self.d.range.as_ref().map(|r| self.pair("range", r)).transpose()
    }

    fn uniform(&self) -> Result<Distribution, Diagnostic> {
        self.only(&["spread", "range"])?;
        let nominal = self.nominal;
        let spread = self.relative("spread", &self.d.spread)?.map(|s| {
            let (a, b) = (nominal * (1.0 - s), nominal * (1.0 + s));
            (a.min(b), a.max(b))
        });
        let names = "`spread` (relative: the nominal value (1 +- spread)) and `range` ([lo, hi])";
        let (lo, hi) = self.one_of(spread, self.range()?, names)?;
        Ok(Distribution::Uniform { lo, hi })
    }

    fn log_uniform(&self) -> Result<Distribution, Diagnostic> {
        self.only(&["factor", "range"])?;
        let nominal = self.nominal;
        let factor = self.relative("factor", &self.d.factor)?.map(|f| {
            let f = f.max(1.0 / f);
            let (a, b) = (nominal / f, nominal * f);
            (a.min(b), a.max(b))
        });
        let names = "`factor` (the nominal value divided or multiplied by it) and `range` ([lo, hi])";
        let (lo, hi) = self.one_of(factor, self.range()?, names)?;
        if lo <= 0.0 {
            let message = format!("`{}` is log-uniform, so its values must be above 0", self.key);
            return Err(self.error(message, span(self.spec), format!("reaches {lo}")));
        }
        Ok(Distribution::LogUniform { lo, hi })
    }

    fn normal(&self) -> Result<Distribution, Diagnostic> {
        self.only(&["sigma", "spread", "truncate"])?;
        let relative = self.relative("spread", &self.d.spread)?.map(|rel| rel * self.nominal.abs());
        let absolute = self.d.sigma.as_ref().map(|s| self.positive("sigma", s, None)).transpose()?;
        let names = "`sigma` (absolute) and `spread` (sigma relative to the nominal value)";
        let sigma = self.one_of(relative, absolute, names)?;
        let truncate = match &self.d.truncate {
            None => 3.0,
            // A narrower truncation would reject most draws.
            Some(t) => self.positive("truncate", t, Some(0.5))?,
        };
        Ok(Distribution::Normal { mean: self.nominal, sigma, truncate })
    }

    fn values(&self) -> Result<Distribution, Diagnostic> {
        self.only(&["values"])?;
        let key = self.key;
        let Some(list) = &self.d.values else {
            return Err(self.error(
                format!("`{key}` needs `values`, a list of numbers"),
                span(self.spec),
                "a `values` distribution",
            ));
        };
        if list.get_ref().is_empty() {
            return Err(self.error(format!("`{key}.values` is empty"), span(list), "expected at least one number"));
        }
        Ok(Distribution::Values(list.get_ref().iter().map(|v| self.num("values", v)).collect::<Result<_, _>>()?))
    }
}

/// The TOML schema, as serde reads it: every value keeps its span.
mod raw {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct File {
        pub runs: Option<Spanned<i64>>,
        pub seed: Option<Spanned<i64>>,
        #[serde(default)]
        pub params: BTreeMap<Spanned<String>, Spanned<Dist>>,
        #[serde(default)]
        pub initial: BTreeMap<Spanned<String>, Spanned<Dist>>,
        #[serde(default)]
        pub disturbance: BTreeMap<Spanned<String>, Spanned<Dist>>,
        pub sensing: Option<Spanned<Sensing>>,
        pub pass: Option<Spanned<Pass>>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Dist {
        pub kind: Spanned<String>,
        pub spread: Option<Spanned<Num>>,
        pub range: Option<Spanned<Vec<Spanned<Num>>>>,
        pub sigma: Option<Spanned<Num>>,
        pub truncate: Option<Spanned<Num>>,
        pub factor: Option<Spanned<Num>>,
        pub values: Option<Spanned<Vec<Spanned<Num>>>>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Sensing {
        pub counts_per_rev: Option<Spanned<Dist>>,
        pub noise: Option<Spanned<Dist>>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Pass {
        pub max_abs_error: Option<Spanned<Num>>,
        pub isi: Option<Spanned<Num>>,
        pub peak_input: Option<Spanned<Num>>,
        pub settling_time: Option<Spanned<Num>>,
        pub settling_band: Option<Spanned<Num>>,
        pub allow_out_of_range: Option<Spanned<bool>>,
    }
}
