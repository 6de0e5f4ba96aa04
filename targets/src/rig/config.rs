//! The rig file (`RIG.toml`): how a model's states and inputs are wired to a
//! data-acquisition card. `docs/rig.md` documents every key.
//!
//! The scenario says what the controller measures and estimates (its `[[sensing.encoders]]`
//! and their estimators) and the limits it may command; the rig says where each of those
//! signals is on the card: the counter channel of each encoder with its counts per
//! revolution and sign, the analog output of each input with the amplifier's gain from DAC
//! volts to the model's unit, and the real-time settings.
//!
//! Invariant: as for scenarios, every error names the TOML key and points at its line and
//! column, and all the errors of a file are reported together. Spans are kept in the
//! resolved [`Rig`], so what only the card can tell (a channel it does not have) is
//! reported at the key too.

use crate::sim::SimError;
use crate::spanned::{integer_in, span};
use liectl_dsl::diag::Diagnostic;
use liectl_dsl::model::Model;
use liectl_dsl::source::{SourceFile, Span};
use std::path::PathBuf;

/// The SCHED_FIFO priority used when the rig file gives none (of 1..=99; high, leaving the
/// top for the kernel's own real-time threads).
pub const DEFAULT_PRIORITY: i32 = 80;

/// How many consecutive periods one stall may skip before the loop trips, when the rig
/// file does not say (see [`Timing::max_missed_periods`]).
pub const DEFAULT_MAX_MISSED_PERIODS: u32 = 5;

/// A checked rig file.
#[derive(Clone, Debug)]
pub struct Rig {
    pub file: SourceFile,
    pub title: Option<String>,
    /// The comedi device, such as `/dev/comedi0`.
    pub device: PathBuf,
    pub device_key: Span,
    pub timing: Timing,
    /// One entry per `[encoders.STATE]`, in file order of the state names.
    pub encoders: Vec<RigEncoder>,
    /// One entry per input of the model, in the model's order.
    pub outputs: Vec<RigOutput>,
}

/// The `[timing]` table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Timing {
    /// The SCHED_FIFO priority asked for.
    pub priority: i32,
    /// A stall that skips more than this many consecutive sample periods trips the loop
    /// (`DEADLINE_MISSED`); shorter stalls are counted and the loop goes on. 0 trips on any
    /// missed period.
    pub max_missed_periods: u32,
}

/// `[encoders.STATE]`: the counter that reads a state.
#[derive(Clone, Debug, PartialEq)]
pub struct RigEncoder {
    /// The state (the controller model's index) and its name.
    pub state: usize,
    pub name: String,
    pub key: Span,
    /// The channel on the card's counter subdevice.
    pub channel: u32,
    pub channel_key: Span,
    /// Counts per revolution as the card counts them.
    pub counts_per_rev: u32,
    /// +1, or -1 when the counter counts down as the state increases.
    pub sign: i32,
    pub max_jump_counts: Option<u32>,
}

/// `[outputs.INPUT]`: the analog output that drives an input.
#[derive(Clone, Debug, PartialEq)]
pub struct RigOutput {
    pub name: String,
    pub key: Span,
    /// The channel on the card's analog-output subdevice.
    pub channel: u32,
    pub channel_key: Span,
    /// The input's unit (motor volts) per DAC volt: input = gain * v_dac.
    pub gain: f64,
    /// Limits on the input, in its unit; the loop uses the tighter of these, the
    /// scenario's (or the model's) and what the DAC range times the gain can reach.
    pub limits: Option<(f64, f64)>,
    /// The DAC code written for 0 (the safe output); by default the driver's zero.
    pub zero_code: Option<u32>,
    pub zero_code_key: Option<Span>,
}

/// Parses and checks a rig file against the controller's model.
pub fn load(file: &SourceFile, model: &Model) -> Result<Rig, SimError> {
    let raw: raw::File = crate::spanned::parse(file, "docs/rig.md")?;
    let mut errors = Vec::new();
    let rig = resolve(file, &raw, model, &mut errors);
    if errors.is_empty() {
        Ok(rig)
    } else {
        errors.sort_by_key(|d: &Diagnostic| d.primary_span().map(|s| s.start).unwrap_or(u32::MAX));
        Err(SimError { files: vec![(file.clone(), errors)] })
    }
}

impl Rig {
    /// An error pointing into the rig file.
    pub fn error(&self, span: Span, message: impl Into<String>, label: impl Into<String>) -> SimError {
        SimError::single(self.file.clone(), Diagnostic::error(message.into()).at(span, label.into()))
    }
}

fn integer(errors: &mut Vec<Diagnostic>, key: &str, value: &toml::Spanned<i64>, lo: i64, hi: i64) -> Option<i64> {
    // error: `encoders.theta1.channel` must be in 0..=65535
    integer_in(value, key, lo, hi).map_err(|d| errors.push(d)).ok()
}

fn number(errors: &mut Vec<Diagnostic>, key: &str, value: &toml::Spanned<raw::Num>) -> Option<f64> {
    crate::spanned::number(key, value).map_err(|d| errors.push(d)).ok()
}

/// The index of `name` among `names`, or an error at the key.
fn lookup(
    errors: &mut Vec<Diagnostic>,
    names: &[&str],
    what: &str,
    model: &str,
    key: &str,
    name: &toml::Spanned<String>,
) -> Option<usize> {
    if let Some(i) = names.iter().position(|n| n == name.get_ref()) {
        return Some(i);
    }
    // error: `encoders.theta3` is not a state of `flexible_joint`
    let mut d = Diagnostic::error(format!("`{key}` is not {what} of `{model}`")).at(span(name), "unknown name");
    d = match liectl_dsl::check::nearest(name.get_ref(), names.iter().copied()) {
        Some(near) => d.help(format!("a similar name exists: `{near}`")),
        None => {
            d.note(format!("the names are {}", names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")))
        }
    };
    errors.push(d);
    None
}

/// A channel number, refused if another entry of the same subdevice already uses it.
fn channel(
    errors: &mut Vec<Diagnostic>,
    key: &str,
    value: &toml::Spanned<i64>,
    used: &mut Vec<(u32, String)>,
) -> Option<u32> {
    let c = integer(errors, key, value, 0, 0xffff)? as u32;
    if let Some((_, first)) = used.iter().find(|(u, _)| *u == c) {
        // error: `outputs.V.channel` uses channel 0 a second time
        errors.push(
            Diagnostic::error(format!("`{key}` uses channel {c} a second time"))
                .at(span(value), format!("already used by `{first}`")),
        );
        return None;
    }
    used.push((c, key.to_string()));
    Some(c)
}

fn resolve(file: &SourceFile, raw: &raw::File, model: &Model, errors: &mut Vec<Diagnostic>) -> Rig {
    let states: Vec<&str> = model.states.iter().map(|s| s.name.as_str()).collect();
    let inputs: Vec<&str> = model.inputs.iter().map(|u| u.name.as_str()).collect();
    Rig {
        file: file.clone(),
        title: raw.title.clone(),
        device: PathBuf::from(raw.device.get_ref()),
        device_key: span(&raw.device),
        timing: timing(raw, errors),
        encoders: encoders(raw, model, &states, errors),
        outputs: outputs(raw, model, &inputs, errors),
    }
}

/// `[timing]`, or the defaults.
fn timing(raw: &raw::File, errors: &mut Vec<Diagnostic>) -> Timing {
    match &raw.timing {
        None => Timing { priority: DEFAULT_PRIORITY, max_missed_periods: DEFAULT_MAX_MISSED_PERIODS },
        Some(t) => {
            let t = t.get_ref();
            let priority = t.priority.as_ref().and_then(|p| integer(errors, "timing.priority", p, 1, 99));
            let missed = t
                .max_missed_periods
                .as_ref()
                .and_then(|m| integer(errors, "timing.max_missed_periods", m, 0, 1_000_000));
            Timing {
                priority: priority.map_or(DEFAULT_PRIORITY, |p| p as i32),
                max_missed_periods: missed.map_or(DEFAULT_MAX_MISSED_PERIODS, |m| m as u32),
            }
        }
    }
}

/// `[encoders.STATE]`, each on a channel of its own.
fn encoders(raw: &raw::File, model: &Model, states: &[&str], errors: &mut Vec<Diagnostic>) -> Vec<RigEncoder> {
    let mut used = Vec::new();
    let mut encoders = Vec::new();
    for (name, spec) in &raw.encoders {
        let key = format!("encoders.{}", name.get_ref());
        let state = lookup(errors, states, "a state", &model.name, &key, name);
        let e = spec.get_ref();
        let channel = channel(errors, &format!("{key}.channel"), &e.channel, &mut used);
        let counts = integer(errors, &format!("{key}.counts_per_rev"), &e.counts_per_rev, 1, u32::MAX as i64);
        let sign = match &e.sign {
            None => Some(1),
            Some(s) if *s.get_ref() == 1 || *s.get_ref() == -1 => Some(*s.get_ref() as i32),
            Some(s) => {
                // error: `encoders.theta2.sign` must be 1 or -1
                errors.push(
                    Diagnostic::error(format!("`{key}.sign` must be 1 or -1"))
                        .at(span(s), format!("is {}", s.get_ref())),
                );
                None
            }
        };
        let max_jump = match &e.max_jump_counts {
            Some(j) => integer(errors, &format!("{key}.max_jump_counts"), j, 1, (1 << 31) - 1).map(|j| Some(j as u32)),
            None => Some(None),
        };
        if let (Some(state), Some(channel), Some(counts), Some(sign), Some(max_jump_counts)) =
            (state, channel, counts, sign, max_jump)
        {
            encoders.push(RigEncoder {
                state,
                name: name.get_ref().clone(),
                key: span(name),
                channel,
                channel_key: span(&e.channel),
                counts_per_rev: counts as u32,
                sign,
                max_jump_counts,
            });
        }
    }
    encoders
}

/// `[outputs.INPUT]`, one for every input of the model, each on a channel of its own.
fn outputs(raw: &raw::File, model: &Model, inputs: &[&str], errors: &mut Vec<Diagnostic>) -> Vec<RigOutput> {
    let mut used = Vec::new();
    let mut outputs: Vec<Option<RigOutput>> = vec![None; inputs.len()];
    for (name, spec) in &raw.outputs {
        let key = format!("outputs.{}", name.get_ref());
        let input = lookup(errors, inputs, "an input", &model.name, &key, name);
        let o = spec.get_ref();
        let channel = channel(errors, &format!("{key}.channel"), &o.channel, &mut used);
        let gain = number(errors, &format!("{key}.gain"), &o.gain).filter(|g| {
            if *g == 0.0 {
                errors.push(Diagnostic::error(format!("`{key}.gain` is 0")).at(span(&o.gain), "nothing would move"));
            }
            *g != 0.0
        });
        let limits = match &o.limits {
            None => Some(None),
            Some(l) => limits(errors, &key, l).map(Some),
        };
        let zero_code = match &o.zero_code {
            Some(z) => integer(errors, &format!("{key}.zero_code"), z, 0, u32::MAX as i64).map(|z| Some(z as u32)),
            None => Some(None),
        };
        if let (Some(i), Some(channel), Some(gain), Some(limits), Some(zero_code)) =
            (input, channel, gain, limits, zero_code)
        {
            outputs[i] = Some(RigOutput {
                name: name.get_ref().clone(),
                key: span(name),
                channel,
                channel_key: span(&o.channel),
                gain,
                limits,
                zero_code,
                zero_code_key: o.zero_code.as_ref().map(span),
            });
        }
    }
    for (i, output) in outputs.iter().enumerate() {
        let named = raw.outputs.keys().any(|k| k.get_ref() == inputs[i]);
        if output.is_none() && !named {
            // error: the rig does not say which output drives `V`
            errors.push(
                Diagnostic::error(format!("the rig does not say which analog output drives `{}`", inputs[i]))
                    .at(span(&raw.device), "in this rig")
                    .help(format!("add `[outputs.{}]` with its `channel` and `gain`", inputs[i])),
            );
        }
    }
    outputs.into_iter().flatten().collect()
}

/// An output's `limits = [lo, hi]`, lo below hi.
fn limits(
    errors: &mut Vec<Diagnostic>,
    key: &str,
    l: &toml::Spanned<Vec<toml::Spanned<raw::Num>>>,
) -> Option<(f64, f64)> {
    let values = l.get_ref();
    let lo = values.first().and_then(|v| number(errors, &format!("{key}.limits[0]"), v));
    let hi = values.get(1).and_then(|v| number(errors, &format!("{key}.limits[1]"), v));
    match (values.len(), lo, hi) {
        (2, Some(lo), Some(hi)) if lo < hi => Some((lo, hi)),
        (2, Some(lo), Some(hi)) => {
            // error: `outputs.V.limits` is empty
            errors.push(
                Diagnostic::error(format!("`{key}.limits` is empty"))
                    .at(span(l), format!("[{lo}, {hi}]: the lower limit must be below the upper")),
            );
            None
        }
        (2, ..) => None,
        (n, ..) => {
            errors.push(
                Diagnostic::error(format!("`{key}.limits` must be `[lo, hi]`")).at(span(l), format!("{n} values")),
            );
            None
        }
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
        pub device: Spanned<String>,
        pub timing: Option<Spanned<Timing>>,
        #[serde(default)]
        pub encoders: BTreeMap<Spanned<String>, Spanned<Encoder>>,
        #[serde(default)]
        pub outputs: BTreeMap<Spanned<String>, Spanned<Output>>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Timing {
        pub priority: Option<Spanned<i64>>,
        pub max_missed_periods: Option<Spanned<i64>>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Encoder {
        pub channel: Spanned<i64>,
        pub counts_per_rev: Spanned<i64>,
        pub sign: Option<Spanned<i64>>,
        pub max_jump_counts: Option<Spanned<i64>>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Output {
        pub channel: Spanned<i64>,
        pub gain: Spanned<Num>,
        pub limits: Option<Spanned<Vec<Spanned<Num>>>>,
        pub zero_code: Option<Spanned<i64>>,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> Model {
        let file = SourceFile::new(
            "m.lie",
            "model m\nstate theta1, omega1, theta2, omega2\ninput V in [-24, 24]\nder(theta1) = omega1\nder(omega1) = V\nder(theta2) = omega2\nder(omega2) = -theta2\noutput y = theta1 + theta2\n",
        );
        liectl_dsl::analyze(&file, &Default::default()).expect("a valid model").model
    }

    fn errors(text: &str) -> String {
        let file = SourceFile::new("rig.toml", text);
        load(&file, &model()).expect_err("refused").render_plain()
    }

    #[test]
    fn the_shipped_rig_loads() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/rigs/s626-flexible-joint.toml");
        let file = SourceFile::read(std::path::Path::new(path)).unwrap();
        let rig = load(&file, &model()).unwrap_or_else(|e| panic!("{}", e.render_plain()));
        assert_eq!(rig.device, PathBuf::from("/dev/comedi0"));
        assert_eq!(
            rig.encoders.iter().map(|e| (e.state, e.channel, e.counts_per_rev)).collect::<Vec<_>>(),
            [(0, 0, 1000), (2, 1, 1000)]
        );
        assert_eq!(rig.outputs.len(), 1);
        assert_eq!((rig.outputs[0].channel, rig.outputs[0].gain), (0, 2.4));
        assert_eq!(rig.timing.max_missed_periods, DEFAULT_MAX_MISSED_PERIODS);
    }

    #[test]
    fn errors_point_at_the_keys() {
        let text = "device = \"/dev/comedi0\"\n[encoders.theta3]\nchannel = 0\ncounts_per_rev = 1000\n[encoders.theta2]\nchannel = 0\ncounts_per_rev = 1000\nsign = 2\n[outputs.V]\nchannel = 0\ngain = 0\nlimits = [5, -5]\n";
        let text = errors(text);
        assert!(text.contains("error: `encoders.theta3` is not a state of `m`"), "{text}");
        assert!(text.contains("help: a similar name exists: `theta2`"), "{text}");
        // The tables are read in name order: `theta2` took channel 0 first.
        assert!(text.contains("error: `encoders.theta3.channel` uses channel 0 a second time"), "{text}");
        assert!(text.contains("error: `encoders.theta2.sign` must be 1 or -1"), "{text}");
        assert!(text.contains("error: `outputs.V.gain` is 0"), "{text}");
        assert!(text.contains("error: `outputs.V.limits` is empty"), "{text}");
        assert!(text.contains("--> rig.toml:8:8"), "{text}");
    }

    #[test]
    fn numbers_may_be_constant_expressions() {
        let text = "device = \"/dev/comedi0\"\n[outputs.V]\nchannel = 0\ngain = \"24/10\"\nlimits = [\"-2*pi\", 6]\n";
        let rig = load(&SourceFile::new("rig.toml", text), &model()).unwrap_or_else(|e| panic!("{}", e.render_plain()));
        assert_eq!(rig.outputs[0].gain, 2.4);
        assert_eq!(rig.outputs[0].limits, Some((-std::f64::consts::TAU, 6.0)));
        let text = errors("device = \"/dev/comedi0\"\n[outputs.V]\nchannel = 0\ngain = \"2*kp\"\n");
        assert!(text.contains("error: `outputs.V.gain` is not a number"), "{text}");
        assert!(text.contains("--> rig.toml:4:8"), "{text}");
    }

    #[test]
    fn every_input_needs_an_output_and_keys_are_checked() {
        let text = errors("device = \"/dev/comedi0\"\n");
        assert!(text.contains("error: the rig does not say which analog output drives `V`"), "{text}");
        let text = errors("device = \"/dev/comedi0\"\n[outputs.V]\nchannel = 0\ngains = 2\n");
        assert!(text.contains("unknown field `gains`"), "{text}");
        assert!(text.contains("rig.toml:4:1"), "{text}");
    }
}
