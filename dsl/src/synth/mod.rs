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
pub mod poly;
pub mod sampling;

use crate::check::nearest;
use crate::diag::{Diagnostic, Diagnostics};
use crate::lie::Analysis;
use crate::model::{self, Model};
use crate::source::Span;
use crate::sym::{ExprId, Number};
use crate::syntax::ast::{Entry, Value};
use poly::{Poly, PolyError};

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

/// A law; the per-output parts (polynomials, gains) have one entry per output, in
/// `output` order.
#[derive(Clone, Debug)]
pub enum Law {
    /// Feedback linearization. `poly[i]` has degree r_i (r_i + 1 with `integral`).
    Fl {
        /// Whether the error is integrated too (IFL, `integral = true`).
        integral: bool,
        /// Each output's characteristic polynomial.
        poly: Vec<Poly>,
    },
    /// Super-twisting on the surface `surface[i](d/dt)` applied to e_i (to ∫e_i with
    /// `integral`), with gains `w[i]` and `a[i]`.
    Sta {
        /// Whether the surface acts on ∫e (ISTA, `integral = true`).
        integral: bool,
        /// Each output's surface polynomial.
        surface: Vec<Poly>,
        /// Each output's gain `W`.
        w: Vec<Number>,
        /// Each output's gain `a`.
        a: Vec<Number>,
        /// Whether the nominal equivalent control is added (`equivalent = true`).
        equivalent: bool,
    },
    /// PID on the expression `on` (a state or a `let`), tracking the first output's y*.
    Pid {
        /// The expression controlled.
        on: ExprId,
        /// Its name, as `on` gives it.
        on_name: String,
        /// L_f of it, its rate along the nominal drift, for the `kd` term (with `kd`, the input
        /// is checked not to move it).
        rate: ExprId,
        /// The proportional gain.
        kp: Number,
        /// The integral gain.
        ki: Number,
        /// The derivative gain.
        kd: Number,
    },
}

impl Law {
    /// The law's gains by name: `k0, k1, ...` (`k_i` first with an integral) from a
    /// polynomial's lower coefficients, `alpha...` from a surface's, then `a` and `W`; or
    /// `kp`, `ki`, `kd`. With several outputs each name is prefixed by its output's
    /// (`y1.k0`, `y2.W`), output by output.
    pub fn gains(&self, outputs: &[&str]) -> Vec<(String, Number)> {
        let lower = |p: &Poly, integral: bool, prefix: &str| -> Vec<(String, Number)> {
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
        };
        let named = |i: usize, gains: Vec<(String, Number)>| -> Vec<(String, Number)> {
            if outputs.len() <= 1 {
                return gains;
            }
            let output = outputs.get(i).copied().unwrap_or("?");
            gains.into_iter().map(|(n, v)| (format!("{output}.{n}"), v)).collect()
        };
        match self {
            Law::Fl { integral, poly } => {
                poly.iter().enumerate().flat_map(|(i, p)| named(i, lower(p, *integral, "k"))).collect()
            }
            Law::Sta { integral, surface, w, a, .. } => surface
                .iter()
                .enumerate()
                .flat_map(|(i, s)| {
                    let mut gains = lower(s, *integral, "alpha");
                    gains.push(("a".into(), a[i]));
                    gains.push(("W".into(), w[i]));
                    named(i, gains)
                })
                .collect(),
            Law::Pid { kp, ki, kd, .. } => vec![("kp".into(), *kp), ("ki".into(), *ki), ("kd".into(), *kd)],
        }
    }

    /// Whether the law has an integral state (for `pid`, a nonzero `ki`).
    pub fn has_integral(&self) -> bool {
        match self {
            Law::Fl { integral, .. } | Law::Sta { integral, .. } => *integral,
            Law::Pid { ki, .. } => !ki.is_zero(),
        }
    }
}

const FL_KEYS: &[&str] = &["poly", "poles", "integral", "min_rcond"];
const STA_KEYS: &[&str] =
    &["surface", "poles", "integral", "W", "a", "equivalent", "delta", "kappa1", "kappa2", "min_rcond"];
const PID_KEYS: &[&str] = &["on", "kp", "ki", "kd"];
/// The settings that may be given per output (`poly.y1`); the others are the block's.
const PER_OUTPUT_KEYS: &[&str] = &["poly", "poles", "surface", "W", "a", "delta", "kappa1", "kappa2"];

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
    let keys = match kind {
        "fl" => FL_KEYS,
        "sta" => STA_KEYS,
        "pid" => PID_KEYS,
        _ => return None, // reported by the checks
    };
    let before = diags.errors().count();
    check_keys(model, block, kind, keys, diags);
    let m = model.outputs.len();
    // error: `fl` needs as many inputs as outputs; `m` has 2 inputs and 1 output
    // error: `pid` handles one input and one output; `m` has 2 inputs and 2 outputs
    let counts = format!("`{}` has {} and {}", model.name, plural(model.inputs.len(), "input"), plural(m, "output"));
    let refusal = if model.inputs.len() != m {
        Some(
            Diagnostic::error(format!("`{kind}` needs as many inputs as outputs; {counts}"))
                .note("exact input-output linearization inverts the square decoupling matrix A(x)"),
        )
    } else if kind == "pid" && m != 1 {
        Some(
            Diagnostic::error(format!("`pid` handles one input and one output; {counts}"))
                .help("use `fl` or `sta`, which decouple the outputs"),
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
    // Each output's settings: its own keys (`poly.y1`) before the shared ones (`poly`).
    let channel = |i: usize| Settings { channel: (m > 1).then(|| output_names[i].as_str()), ..settings };
    let degree_of = |i: usize| analysis.relative_degree[i];
    let r_name = |i: usize| if m == 1 { "r".to_string() } else { format!("r_{} of `{}`", i + 1, output_names[i]) };
    let law = match kind {
        "fl" => {
            let integral = settings.bool("integral", diags).unwrap_or(false);
            let mut polys = Vec::new();
            for i in 0..m {
                let r = degree_of(i);
                let degree = if integral { r + 1 } else { r };
                let why = if integral {
                    format!("{} + 1 = {degree} (the relative degree, plus the integral)", r_name(i))
                } else {
                    format!("{} = {degree}, the relative degree", r_name(i))
                };
                polys.push(channel(i).polynomial(model, "poly", degree, &why, diags));
            }
            Law::Fl { integral, poly: polys.into_iter().collect::<Option<Vec<_>>>()? }
        }
        "sta" => {
            let integral = settings.bool("integral", diags).unwrap_or(false);
            let equivalent = settings.bool("equivalent", diags).unwrap_or(false);
            let (mut surfaces, mut ws, mut aas) = (Vec::new(), Vec::new(), Vec::new());
            for i in 0..m {
                let settings = channel(i);
                let r = degree_of(i);
                let degree = if integral { r } else { r - 1 };
                let why = if integral {
                    format!("{} = {degree}, the relative degree (the surface includes ∫e)", r_name(i))
                } else {
                    format!("{} - 1 = {degree}", r_name(i))
                };
                surfaces.push(settings.polynomial(model, "surface", degree, &why, diags));
                let (w, a) = if settings.entry("delta").is_some() {
                    settings.proposition_1(model, diags).unwrap_or((None, None))
                } else {
                    (settings.positive_number(model, "W", diags), settings.positive_number(model, "a", diags))
                };
                ws.push(w);
                aas.push(a);
            }
            let surface: Option<Vec<Poly>> = surfaces.into_iter().collect();
            let w: Option<Vec<Number>> = ws.into_iter().collect();
            let a: Option<Vec<Number>> = aas.into_iter().collect();
            Law::Sta { integral, surface: surface?, w: w?, a: a?, equivalent }
        }
        _ => {
            let (on, on_name) = settings.on(model, diags)?;
            let on = match on {
                StateOrLet::State(s) => model.exprs.sym(s),
                StateOrLet::Let(e) => e,
            };
            let kp = settings.number(model, "kp", diags).unwrap_or(Number::ZERO);
            let ki = settings.number(model, "ki", diags).unwrap_or(Number::ZERO);
            let kd = settings.number(model, "kd", diags).unwrap_or(Number::ZERO);
            let (f, g) = crate::lie::nominal_fields(model);
            let states = model.state_symbols();
            let mut context = crate::sym::cost::Context::new(&states);
            let rate = crate::lie::lie_derivative(&mut model.exprs, on, &f, &states, &mut context);
            let moved = crate::lie::lie_derivative(&mut model.exprs, on, &g[0], &states, &mut context);
            let moved = model.exprs.expand_bounded(moved);
            if !kd.is_zero() && !model.exprs.is_zero(moved) {
                // error: `kd` needs the rate of `on` from the state
                let entry = settings.entry("on").expect("`on` was read");
                diags.push(
                    Diagnostic::error(format!(
                        "the derivative term needs the rate of `{on_name}`, but the input moves it directly"
                    ))
                    .at(entry.value.span(), format!("d/dt {on_name} depends on `{}`", model.inputs[0].name))
                    .help("use `kd = 0`, or a variable of relative degree 2 or more"),
                );
                return None;
            }
            Law::Pid { on, on_name, rate, kp, ki, kd }
        }
    };
    if diags.errors().count() > before {
        return None;
    }
    Some(Controller {
        name: block.name.name.clone(),
        type_name: upper_camel(&block.name.name),
        law,
        min_rcond: min_rcond?,
        source: file_text.get(block.span.range()).unwrap_or("").to_string(),
        span: block.span,
    })
}

/// A block's settings as one output's law reads them.
#[derive(Clone, Copy)]
struct Settings<'a> {
    entries: &'a [Entry],
    block: &'a model::Controller,
    kind: &'a str,
    /// The output whose own keys (`poly.y1`) come before the shared ones; `None` for a
    /// one-output model, or for the block's own settings.
    channel: Option<&'a str>,
}

impl Settings<'_> {
    /// `key.OUTPUT` for this output, else the shared `key`.
    fn entry(&self, key: &str) -> Option<&Entry> {
        self.own(key).or_else(|| self.exact(key))
    }

    /// `key.OUTPUT` for this output only.
    fn own(&self, key: &str) -> Option<&Entry> {
        let channel = self.channel?;
        self.entries.iter().find(|e| e.key.len() == 2 && e.key[0].name == key && e.key[1].name == channel)
    }

    fn exact(&self, key: &str) -> Option<&Entry> {
        self.entries.iter().find(|e| e.key_name() == key)
    }

    // error: the `fl` controller `fl` needs `poly.y2`
    fn missing(&self, key: &str, what: &str, diags: &mut Diagnostics) {
        let (name, also) = match self.channel {
            Some(c) => (format!("{key}.{c}"), format!(" (or `{key} = ...` for every output)")),
            None => (key.to_string(), String::new()),
        };
        diags.push(
            Diagnostic::error(format!("the `{}` controller `{}` needs `{name}`", self.kind, self.block.name.name))
                .at(self.block.name.span, format!("no `{name}` in this block"))
                .help(format!("add `{name} = ...`{also}: {what}")),
        );
    }

    // error: `min_rcond` must be in (0, 1)
    fn min_rcond(&self, model: &Model, outputs: usize, diags: &mut Diagnostics) -> Option<Number> {
        let default = Number::parse(DEFAULT_MIN_RCOND).expect("a number");
        let Some(entry) = self.exact("min_rcond") else { return Some(default) };
        if outputs == 1 {
            diags.push(
                Diagnostic::error("`min_rcond` is for a decoupling matrix, and this model has one output")
                    .at(entry.key_span(), "no matrix to condition")
                    .note("a one-output step divides by L_g L_f^(r-1) h and is `SINGULAR` only where it is 0"),
            );
            return None;
        }
        let v = self.number(model, "min_rcond", diags)?;
        if v.is_negative() || v.is_zero() || v.cmp_value(Number::ONE).is_ge() {
            diags.push(
                Diagnostic::error(format!("`min_rcond` must be in (0, 1), found {}", crate::sym::format_number(v)))
                    .at(entry.value.span(), "a reciprocal condition number is between 0 (singular) and 1")
                    .help(format!("the default is {DEFAULT_MIN_RCOND}")),
            );
            return None;
        }
        Some(v)
    }

    fn bool(&self, key: &str, diags: &mut Diagnostics) -> Option<bool> {
        let entry = self.entry(key)?;
        match entry.value {
            Value::Bool(b, _) => Some(b),
            ref other => {
                diags.push(
                    Diagnostic::error(format!("`{key}` is `true` or `false`"))
                        .at(other.span(), "expected `true` or `false`"),
                );
                None
            }
        }
    }

    fn number(&self, model: &Model, key: &str, diags: &mut Diagnostics) -> Option<Number> {
        let entry = self.entry(key)?;
        let key = entry.key_name();
        let Value::Expr(e) = &entry.value else {
            diags.push(Diagnostic::error(format!("`{key}` is a number")).at(entry.value.span(), "expected a number"));
            return None;
        };
        match poly::from_expr(e, &|name| const_value(model, name)) {
            Ok(p) if p.degree() == 0 => Some(p.coefficients[0]),
            Ok(_) | Err(PolyError::NotPolynomial(_)) => {
                diags.push(
                    Diagnostic::error(format!("`{key}` must be a number"))
                        .at(e.span, "expected a number or a constant expression"),
                );
                None
            }
            Err(PolyError::Invalid(errors)) => {
                errors.into_iter().for_each(|d| diags.push(d));
                None
            }
            Err(PolyError::UnknownName(name)) => {
                diags.push(
                    Diagnostic::error(format!("unknown name `{name}` in `{key}`"))
                        .at(e.span, "a gain is a number, or an expression of numbers and `const`s"),
                );
                None
            }
        }
    }

    fn positive_number(&self, model: &Model, key: &str, diags: &mut Diagnostics) -> Option<Number> {
        let Some(entry) = self.entry(key) else {
            self.missing(key, "a positive gain", diags);
            return None;
        };
        let v = self.number(model, key, diags)?;
        let key = entry.key_name();
        if v.is_negative() || v.is_zero() {
            diags.push(
                Diagnostic::error(format!("`{key}` must be positive, found {}", crate::sym::format_number(v)))
                    .at(entry.value.span(), "not positive"),
            );
            return None;
        }
        Some(v)
    }

    /// The super-twisting gains from `delta`, the bound on the derivative of the lumped
    /// disturbance, by the paper's Proposition 1, derived again from its Lyapunov matrices
    /// (docs/paper.md: the printed eq. (19) has the sign of its `2 delta kappa3` term
    /// wrong). With P = [k1 -k2; -k2 k3] and Q0 + delta Q1 = I:
    ///   k3 = (k2 - 1)/(2 delta),  W = (k1 + a k2)/k3,
    ///   a = (k2 (k1 - delta k3) + k3 (1 + 2 delta k3)) / (k1 k3 - k2^2),
    /// valid for k2 > 1 and P > 0 (k1 > k2^2/k3). Unset, k2 = 2 and k1 = twice the bound.
    // error: super-twisting design: `kappa1` must exceed 8 for P > 0
    // note: super-twisting gains from `delta` = 10: a = ..., W = ...
    #[allow(clippy::type_complexity)]
    fn proposition_1(&self, model: &Model, diags: &mut Diagnostics) -> Option<(Option<Number>, Option<Number>)> {
        let entry = self.entry("delta")?;
        for key in ["W", "a"] {
            if let Some(e) = self.entry(key) {
                diags.push(
                    Diagnostic::error(format!("give either `W` and `a`, or `delta`; `{key}` is set too"))
                        .at(e.key_span(), "set here")
                        .also(entry.key_span(), "and `delta` here"),
                );
                return None;
            }
        }
        let delta = self.positive_number(model, "delta", diags)?;
        let two = Number::int(2);
        let k2 = match self.entry("kappa2") {
            Some(_) => self.number(model, "kappa2", diags)?,
            None => two,
        };
        if k2.cmp_value(Number::ONE).is_le() {
            let span = self.entry("kappa2").map_or(entry.key_span(), |e| e.value.span());
            diags.push(
                Diagnostic::error("super-twisting design: `kappa2` must exceed 1")
                    .at(span, "Proposition 1 needs kappa2 > 1"),
            );
            return None;
        }
        let k3 = k2.sub(Number::ONE).div(two.mul(delta));
        let bound = k2.mul(k2).div(k3);
        let k1 = match self.entry("kappa1") {
            Some(_) => self.number(model, "kappa1", diags)?,
            None => bound.mul(two),
        };
        if k1.cmp_value(bound).is_le() {
            let span = self.entry("kappa1").map_or(entry.key_span(), |e| e.value.span());
            diags.push(
                Diagnostic::error(format!(
                    "super-twisting design: `kappa1` must exceed {} for the Lyapunov matrix to be positive definite",
                    crate::sym::format_decimal(bound)
                ))
                .at(span, "too small")
                .note("P = [kappa1, -kappa2; -kappa2, kappa3] > 0 needs kappa1 kappa3 > kappa2^2"),
            );
            return None;
        }
        let a = k2
            .mul(k1.sub(delta.mul(k3)))
            .add(k3.mul(Number::ONE.add(two.mul(delta).mul(k3))))
            .div(k1.mul(k3).sub(k2.mul(k2)));
        let w = k1.add(a.mul(k2)).div(k3);
        if a.is_negative() || a.is_zero() || w.is_negative() || w.is_zero() {
            diags.push(Diagnostic::error("super-twisting design: these kappas give gains that are not positive").at(
                entry.key_span(),
                format!("a = {}, W = {}", crate::sym::format_decimal(a), crate::sym::format_decimal(w)),
            ));
            return None;
        }
        let f = |n: Number| crate::sym::format_decimal(n);
        diags.push(
            Diagnostic::info(format!(
                "super-twisting gains of `{}` from `delta` = {}: a = {}, W = {}",
                self.block.name.name,
                f(delta),
                f(a.abs()),
                f(w)
            ))
            .at(entry.key_span(), "Proposition 1")
            .note(format!("kappa1 = {}, kappa2 = {}, kappa3 = {}", f(k1), f(k2), f(k3))),
        );
        Some((Some(w), Some(a)))
    }

    // error: `poly` must have degree 4 (r = 4, the relative degree), found 2
    fn polynomial(&self, model: &Model, key: &str, degree: usize, why: &str, diags: &mut Diagnostics) -> Option<Poly> {
        // This output's own keys, if it has any, else the shared ones.
        let (given, poles) = match (self.own(key), self.own("poles")) {
            (None, None) => (self.exact(key), self.exact("poles")),
            own => own,
        };
        let (poly, span, source) = match (given, poles) {
            (Some(e), Some(p)) => {
                diags.push(
                    Diagnostic::error(format!("give either `{}` or `{}`, not both", e.key_name(), p.key_name()))
                        .at(p.key_span(), "a second way to give the polynomial"),
                );
                return None;
            }
            (None, None) => {
                self.missing(key, &format!("a monic polynomial in `s` of degree {degree}"), diags);
                return None;
            }
            (Some(entry), None) => {
                let key = entry.key_name();
                let Value::Expr(e) = &entry.value else {
                    diags.push(
                        Diagnostic::error(format!("`{key}` is a polynomial in `s`"))
                            .at(entry.value.span(), "expected an expression in `s`"),
                    );
                    return None;
                };
                match poly::from_expr(e, &|name| const_value(model, name)) {
                    Ok(p) => (p, e.span, key),
                    Err(PolyError::UnknownName(name)) => {
                        diags.push(
                            Diagnostic::error(format!("unknown name `{name}` in `{key}`"))
                                .at(e.span, "a polynomial in `s` with numbers and `const`s")
                                .help("the variable of the polynomial is `s`"),
                        );
                        return None;
                    }
                    Err(PolyError::NotPolynomial(what)) => {
                        diags.push(
                            Diagnostic::error(format!("`{key}` is not a polynomial in `s`"))
                                .at(e.span, format!("the term `{what}` is not a number times a power of `s`")),
                        );
                        return None;
                    }
                    Err(PolyError::Invalid(errors)) => {
                        errors.into_iter().for_each(|d| diags.push(d));
                        return None;
                    }
                }
            }
            (None, Some(entry)) => {
                let key = entry.key_name();
                let Value::List(items, span) = &entry.value else {
                    diags.push(
                        Diagnostic::error(format!("`{key}` is a list"))
                            .at(entry.value.span(), "expected `[p1, p2, ...]`"),
                    );
                    return None;
                };
                let mut poles = Vec::new();
                for item in items {
                    match poly::complex_value(item) {
                        Some(p) => poles.push(p),
                        None => {
                            diags.push(
                                Diagnostic::error("a pole is a number, real or complex")
                                    .at(item.span, "expected a number such as `-20` or `-63+45.9i`"),
                            );
                            return None;
                        }
                    }
                }
                match poly::from_poles(&poles) {
                    Ok(p) => (p, *span, key),
                    Err(i) => {
                        diags.push(
                            Diagnostic::error("complex poles come in conjugate pairs")
                                .at(items[i].span, "this pole's conjugate is not in the list")
                                .help("the closed loop is real: list `a-bi` with every `a+bi`"),
                        );
                        return None;
                    }
                }
            }
        };
        if poly.degree() != degree {
            diags.push(
                Diagnostic::error(format!("`{source}` must have degree {degree} ({why}), found {}", poly.degree()))
                    .at(span, format!("this is {}", poly.display())),
            );
            return None;
        }
        if !poly.leading().is_one() {
            diags.push(
                Diagnostic::error(format!(
                    "`{source}` must be monic: its leading coefficient is {}",
                    crate::sym::format_number(poly.leading())
                ))
                .at(span, format!("this is {}", poly.display()))
                .help("the gains are the lower coefficients of a polynomial whose highest power has coefficient 1"),
            );
            return None;
        }
        if let Err(why) = poly.routh_hurwitz() {
            diags.push(
                Diagnostic::error(format!("`{source}` is not Hurwitz: the closed loop it asks for is unstable"))
                    .at(span, format!("this is {}", poly.display()))
                    .note(why.explain())
                    .help("every root must have a negative real part, e.g. (s + 20)^n"),
            );
            return None;
        }
        Some(poly)
    }

    // error: `on` must name a state or a `let`
    fn on(&self, model: &Model, diags: &mut Diagnostics) -> Option<(StateOrLet, String)> {
        let Some(entry) = self.entry("on") else {
            self.missing("on", "the measured variable (a state or a `let`)", diags);
            return None;
        };
        let name = match &entry.value {
            Value::Expr(e) => match &e.kind {
                crate::syntax::ast::ExprKind::Name(n) => Some(n.clone()),
                _ => None,
            },
            _ => None,
        };
        let found = name.as_deref().and_then(|n| {
            model
                .states
                .iter()
                .find(|s| s.name == n)
                .map(|s| (StateOrLet::State(s.symbol), n))
                .or_else(|| model.lets.iter().find(|l| l.name == n).map(|l| (StateOrLet::Let(l.value), n)))
        });
        match found {
            Some((value, n)) => Some((value, n.to_string())),
            None => {
                let names =
                    model.states.iter().map(|s| s.name.as_str()).chain(model.lets.iter().map(|l| l.name.as_str()));
                let mut d = Diagnostic::error("`on` must name a state or a `let`")
                    .at(entry.value.span(), "not a state or a `let`");
                if let Some(n) = name.as_deref().and_then(|n| nearest(n, names)) {
                    d = d.help(format!("did you mean `{n}`?"));
                }
                diags.push(d);
                None
            }
        }
    }
}

enum StateOrLet {
    State(crate::sym::SymbolId),
    Let(ExprId),
}

fn const_value(model: &Model, name: &str) -> Option<Number> {
    model.consts.iter().find(|c| c.name == name).map(|c| c.value)
}

/// Every key of a block is one the kind takes, alone or (for [`PER_OUTPUT_KEYS`]) with
/// one of the model's outputs after a dot.
// error: unknown setting `gain` for a `fl` controller
// error: unknown output `y3` in `poly.y3`
// error: `integral` is a setting of the whole controller, not of one output
fn check_keys(model: &Model, block: &model::Controller, kind: &str, keys: &[&str], diags: &mut Diagnostics) {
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
        if !PER_OUTPUT_KEYS.contains(&base) {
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
