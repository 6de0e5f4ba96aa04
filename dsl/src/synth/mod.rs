//! Controller synthesis: each `controller` block read, checked, and turned into a law
//! with exact gains.
//!
//! - `fl` (feedback linearization; `integral = true` for IFL): `poly` (or `poles`) of
//!   degree r (r + 1 with the integral); u = (v - L_f^r h) / (L_g L_f^(r-1) h) with
//!   v = y*^(r) - sum_k c_k e_k (- c_0 ∫e with the integral, the others shifted by one).
//! - `sta` (super-twisting on a linear surface; `integral = true` for ISTA): `surface` of
//!   degree r - 1 (r with the integral), gains `W` and `a`; `equivalent` adds the nominal
//!   equivalent control (default: the paper's literal law (13), without it).
//! - `pid` on one measured variable: `on`, `kp`, `ki`, `kd`.
//!
//! With m inputs and m outputs (MIMO), `fl` and `sta` are the same laws per output i,
//! decoupled by the matrix A(x) (`A[i][j]` = L_uj L_f^(r_i - 1) h_i): u = A(x)^-1 (v - b(x)).
//! A setting may be given per output, named by it (`poly.y1`, `poles.y2`, `surface.y1`,
//! `W.y2`, `a.y2`, `delta.y1`, ...); a plain key (`poly`, `W`) is shared by every output
//! that has no key of its own. `min_rcond` (default 1e-9) is the smallest reciprocal
//! condition number of A(x) the step accepts: below it the step is `SINGULAR`.
//!
//! Every error points at the key (or value) it is about.

pub mod describe;
pub mod fl;
pub mod pid;
pub mod poly;
pub mod sampling;
mod settings;
pub mod sta;

use crate::check::nearest;
use crate::diag::{Diagnostic, Diagnostics};
use crate::lie::Analysis;
use crate::model::{self, Model};
use crate::source::Span;
use crate::sym::Number;
use poly::Poly;
use settings::Settings;

/// A synthesized controller.
#[derive(Clone, Debug)]
pub struct Controller {
    /// The block's name (`fl`), and the generated type's (`Fl`).
    pub name: String,
    /// The generated type's name.
    pub type_name: String,
    /// The law, with its exact gains.
    pub law: Law,
    /// The smallest reciprocal condition number of the decoupling matrix a MIMO step
    /// accepts (`min_rcond`, default [`DEFAULT_MIN_RCOND`]).
    pub min_rcond: Number,
    /// The block as written, for the generated docs.
    pub source: String,
    /// The whole block.
    pub span: Span,
}

/// The default `min_rcond`: 1e-9, where a solve in f64 keeps about 7 digits (f32 code
/// wants a larger one, such as 1e-4).
pub const DEFAULT_MIN_RCOND: &str = "1e-9";

/// A law, one of the kinds of [`KINDS`]; the per-output parts (polynomials, gains) have
/// one entry per output, in `output` order.
#[derive(Clone, Debug)]
pub enum Law {
    /// Feedback linearization (`fl`).
    Fl(fl::Fl),
    /// Super-twisting (`sta`).
    Sta(sta::Sta),
    /// PID (`pid`).
    Pid(pid::Pid),
}

impl Law {
    /// What every kind says of itself.
    pub fn kind(&self) -> &dyn Kind {
        match self {
            Law::Fl(law) => law,
            Law::Sta(law) => law,
            Law::Pid(law) => law,
        }
    }
}

/// What a kind of law says of itself, for `inspect`, the IR and the generated docs.
/// A new kind is a file of this module: its [`KindSpec`] in [`KINDS`], its struct in
/// [`Law`], this trait, and its lowering in `ir`.
pub trait Kind {
    /// The kind as `inspect` names it: `fl`, `fl (integral)`, `sta`, `sta (integral)`, `pid`.
    fn name(&self) -> &'static str;
    /// The polynomials the law is given by, one per output (the closed loop's or the
    /// sliding surface's); none for the PID.
    fn polynomials(&self) -> Option<&[Poly]> {
        None
    }
    /// The law's gains by name (`k0`, `alpha1`, `W`, `kp`); with several outputs each
    /// prefixed by its output's (`y1.k0`), output by output.
    fn gains(&self, outputs: &[&str]) -> Vec<(String, Number)>;
    /// Whether the law has an integral state (for `pid`, a nonzero `ki`).
    fn has_integral(&self) -> bool;
    /// The doc lines of the law itself, for a model with these outputs (name, relative
    /// degree): its formula and polynomials.
    fn law_doc(&self, outputs: &[(&str, usize)]) -> Vec<String>;
    /// The internal states that stop winding up while u is saturated (`the state ∫e_0
    /// stops`), if any.
    fn windup(&self) -> Option<&'static str>;
    /// Whether the law divides by the decoupling term (a zero one is a fault).
    fn decouples(&self) -> bool {
        true
    }
    /// A warning where the gains of `c` (a block of this kind) do not fit a loop sampled
    /// every `dt` s ([`sampling`]); none by default.
    fn sample_time_warning(
        &self,
        _c: &Controller,
        _model: &Model,
        _analysis: &Analysis,
        _dt: f64,
    ) -> Option<Diagnostic> {
        None
    }
}

/// A kind of `controller` block: its keyword, the keys it takes, and its design.
#[derive(Debug)]
pub struct KindSpec {
    /// The keyword after the block's name (`controller fl : fl { ... }`).
    pub name: &'static str,
    /// The settings it takes.
    pub keys: &'static [&'static str],
    /// The settings that may be given per output (`poly.y1`); the others are the block's.
    pub per_output: &'static [&'static str],
    /// Whether it handles one input and one output only (else as many inputs as outputs,
    /// decoupled).
    pub single_output: bool,
    /// The law from the block's settings (`None` with the errors in the diagnostics).
    pub design: fn(&mut Design) -> Option<Law>,
}

/// The controller kinds the synthesis knows.
pub const KINDS: &[KindSpec] = &[fl::SPEC, sta::SPEC, pid::SPEC];

/// What a kind's design reads: the model, its analysis and the block's settings.
#[derive(Debug)]
pub struct Design<'a> {
    model: &'a mut Model,
    analysis: &'a Analysis,
    /// The block's own settings; [`Design::channel`] gives an output's.
    settings: Settings<'a>,
    output_names: &'a [String],
    diags: &'a mut Diagnostics,
}

impl<'a> Design<'a> {
    fn outputs(&self) -> usize {
        self.output_names.len()
    }

    /// Output `i`'s settings: its own keys (`poly.y1`) before the shared ones (`poly`).
    fn channel(&self, i: usize) -> Settings<'a> {
        let name: &'a str = self.output_names[i].as_str();
        Settings { channel: (self.outputs() > 1).then_some(name), ..self.settings }
    }

    /// Output `i`'s relative degree.
    fn degree(&self, i: usize) -> usize {
        self.analysis.relative_degree[i]
    }

    /// How the docs name output `i`'s relative degree: `r`, or `r_1 of `y1``.
    fn r_name(&self, i: usize) -> String {
        if self.outputs() == 1 { "r".to_string() } else { format!("r_{} of `{}`", i + 1, self.output_names[i]) }
    }
}

/// Gains named from a polynomial's lower coefficients: `k0, k1, ...` (`k_i` first with an
/// integral) for the prefix `k`.
fn polynomial_gains(p: &Poly, integral: bool, prefix: &str) -> Vec<(String, Number)> {
    p.coefficients[..p.coefficients.len().saturating_sub(1)]
        .iter()
        .enumerate()
        .map(|(k, &c)| {
            let name = if integral && k == 0 {
                format!("{prefix}_i")
            } else {
                format!("{prefix}{}", k - usize::from(integral))
            };
            (name, c)
        })
        .collect()
}

/// Output `i`'s gains, prefixed by its name when there are several outputs.
fn per_output(outputs: &[&str], i: usize, gains: Vec<(String, Number)>) -> Vec<(String, Number)> {
    if outputs.len() <= 1 {
        return gains;
    }
    let output = outputs.get(i).copied().unwrap_or("?");
    gains.into_iter().map(|(n, v)| (format!("{output}.{n}"), v)).collect()
}

/// Synthesizes every controller block of a checked, analysed model.
pub fn controllers(
    model: &mut Model,
    analysis: &Analysis,
    file_text: &str,
    diags: &mut Diagnostics,
) -> Vec<Controller> {
    let blocks = model.controllers.clone();
    let mut out: Vec<Controller> = Vec::new();
    for block in &blocks {
        let Some(c) = controller(model, analysis, block, file_text, diags) else { continue };
        // Each controller is a type of the generated module, named from the block.
        // error: the controller `plant` would be the generated type `Plant`, which is already a type of every generated module
        let taken = if MODULE_TYPES.contains(&c.type_name.as_str()) {
            Some(("a type of every generated module".to_string(), None))
        } else {
            out.iter().find(|other| other.type_name == c.type_name).map(|other| {
                let name = blocks.iter().find(|b| b.name.name == other.name).map(|b| b.name.span);
                (format!("the type of the controller `{}`", other.name), name)
            })
        };
        if let Some((what, other)) = taken {
            let mut d = Diagnostic::error(format!(
                "the controller `{}` would be the generated type `{}`, which is already {what}",
                c.name, c.type_name
            ))
            .at(block.name.span, "this name");
            if let Some(span) = other {
                d = d.also(span, "that controller");
            }
            diags.push(d.help("rename the controller: its type is its name in UpperCamelCase"));
            continue;
        }
        out.push(c);
    }
    out
}

/// The types every generated module has besides its controllers'.
const MODULE_TYPES: &[&str] = &["Params", "Lie", "Plant", "Float"];

fn controller(
    model: &mut Model,
    analysis: &Analysis,
    block: &model::Controller,
    file_text: &str,
    diags: &mut Diagnostics,
) -> Option<Controller> {
    let kind = block.kind.name.as_str();
    let spec = KINDS.iter().find(|k| k.name == kind)?; // an unknown kind is reported by the checks
    let before = diags.errors().count();
    check_keys(model, block, spec, diags);
    let m = model.outputs.len();
    // error: `fl` needs as many inputs as outputs; `m` has 2 inputs and 1 output
    // error: `pid` handles one input and one output; `m` has 2 inputs and 2 outputs
    let counts = format!("`{}` has {} and {}", model.name, plural(model.inputs.len(), "input"), plural(m, "output"));
    let refusal = if model.inputs.len() != m {
        Some(
            Diagnostic::error(format!("`{kind}` needs as many inputs as outputs; {counts}"))
                .note("exact input-output linearization inverts the square decoupling matrix A(x)"),
        )
    } else if spec.single_output && m != 1 {
        let decoupling = KINDS.iter().filter(|k| !k.single_output).map(|k| format!("`{}`", k.name));
        Some(
            Diagnostic::error(format!("`{kind}` handles one input and one output; {counts}"))
                .help(format!("use {}, which decouple the outputs", decoupling.collect::<Vec<_>>().join(" or "))),
        )
    } else {
        None
    };
    if let Some(d) = refusal {
        diags.push(d.at(block.name.span, "this controller"));
        return None;
    }
    let output_names: Vec<String> = model.outputs.iter().map(|o| o.name.clone()).collect();
    let settings = Settings { entries: &block.entries, block, kind, channel: None };
    let min_rcond = settings.min_rcond(model, m, diags);
    let law = (spec.design)(&mut Design { model, analysis, settings, output_names: &output_names, diags });
    if diags.errors().count() > before {
        return None;
    }
    Some(Controller {
        name: block.name.name.clone(),
        type_name: upper_camel(&block.name.name),
        law: law?,
        min_rcond: min_rcond?,
        source: file_text.get(block.span.range()).unwrap_or("").to_string(),
        span: block.span,
    })
}

/// Every key of a block is one the kind takes, alone or (for its `per_output` keys) with
/// one of the model's outputs after a dot.
// error: unknown setting `gain` for a `fl` controller
// error: unknown output `y3` in `poly.y3`
// error: `integral` is a setting of the whole controller, not of one output
fn check_keys(model: &Model, block: &model::Controller, spec: &KindSpec, diags: &mut Diagnostics) {
    let (kind, keys) = (spec.name, spec.keys);
    for entry in &block.entries {
        let key = entry.key_name();
        let base = entry.key[0].name.as_str();
        if !keys.contains(&base) || entry.key.len() > 2 {
            let mut d = Diagnostic::error(format!("unknown setting `{key}` for a `{kind}` controller"))
                .at(entry.key_span(), format!("`{kind}` takes {}", quoted(keys)));
            if let Some(near) = nearest(base, keys.iter().copied()) {
                d = d.help(format!("did you mean `{near}`?"));
            }
            diags.push(d);
            continue;
        }
        let Some(output) = entry.key.get(1) else { continue };
        if !spec.per_output.contains(&base) {
            diags.push(
                Diagnostic::error(format!("`{base}` is a setting of the whole controller, not of one output"))
                    .at(entry.key_span(), "no per-output form")
                    .help(format!("write `{base} = ...`")),
            );
        } else if !model.outputs.iter().any(|o| o.name == output.name) {
            let names = model.outputs.iter().map(|o| o.name.as_str());
            let mut d = Diagnostic::error(format!("unknown output `{}` in `{key}`", output.name))
                .at(output.span, format!("not an output of `{}`", model.name));
            d = match nearest(&output.name, names.clone()) {
                Some(near) => d.help(format!("did you mean `{near}`?")),
                None => d.help(format!(
                    "its outputs are {}",
                    names.map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
                )),
            };
            diags.push(d);
        }
    }
}

/// `1 output`, `2 inputs`.
fn plural(n: usize, what: &str) -> String {
    format!("{n} {what}{}", if n == 1 { "" } else { "s" })
}

fn quoted(keys: &[&str]) -> String {
    keys.iter().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(", ")
}

/// `ism` -> `Ism`, `my_fl` -> `MyFl`.
pub fn upper_camel(name: &str) -> String {
    name.split('_')
        .filter(|p| !p.is_empty())
        .map(|p| {
            let mut c = p.chars();
            c.next().map(|f| f.to_ascii_uppercase().to_string() + c.as_str()).unwrap_or_default()
        })
        .collect()
}
