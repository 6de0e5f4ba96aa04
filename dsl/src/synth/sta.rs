//! Super-twisting on a linear surface (`sta`; `integral = true` for ISTA): `surface` of
//! degree r - 1 (r with the integral), gains `W` and `a` (or `delta`, by the paper's
//! Proposition 1); `equivalent` adds the nominal equivalent control (default: the
//! paper's literal law (13), without it).

use super::describe::polynomial_lines;
use super::poly::Poly;
use super::{Controller, Design, Kind, KindSpec, Law, per_output, polynomial_gains};
use crate::diag::Diagnostic;
use crate::lie::Analysis;
use crate::model::Model;
use crate::sym::Number;

/// The kind of `sta` blocks.
pub const SPEC: KindSpec = KindSpec {
    name: "sta",
    keys: &["surface", "poles", "integral", "W", "a", "equivalent", "delta", "kappa1", "kappa2", "min_rcond"],
    per_output: &["poles", "surface", "W", "a", "delta", "kappa1", "kappa2"],
    single_output: false,
    design,
};

/// Super-twisting on the surface `surface[i](d/dt)` applied to e_i (to ∫e_i with
/// `integral`), with gains `w[i]` and `a[i]`.
#[derive(Clone, Debug)]
pub struct Sta {
    /// Whether the surface acts on ∫e (ISTA, `integral = true`).
    pub integral: bool,
    /// Each output's surface polynomial.
    pub surface: Vec<Poly>,
    /// Each output's gain `W`.
    pub w: Vec<Number>,
    /// Each output's gain `a`.
    pub a: Vec<Number>,
    /// Whether the nominal equivalent control is added (`equivalent = true`).
    pub equivalent: bool,
}

fn design(d: &mut Design) -> Option<Law> {
    let integral = d.settings.bool("integral", d.diags).unwrap_or(false);
    let equivalent = d.settings.bool("equivalent", d.diags).unwrap_or(false);
    let (mut surfaces, mut ws, mut aas) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..d.outputs() {
        let settings = d.channel(i);
        let r = d.degree(i);
        let degree = if integral { r } else { r - 1 };
        let why = if integral {
            format!("{} = {degree}, the relative degree (the surface includes ∫e)", d.r_name(i))
        } else {
            format!("{} - 1 = {degree}", d.r_name(i))
        };
        surfaces.push(settings.polynomial(d.model, "surface", degree, &why, d.diags));
        let (w, a) = if settings.entry("delta").is_some() {
            settings.proposition_1(d.model, d.diags).unwrap_or((None, None))
        } else {
            (settings.positive_number(d.model, "W", d.diags), settings.positive_number(d.model, "a", d.diags))
        };
        ws.push(w);
        aas.push(a);
    }
    let surface: Option<Vec<Poly>> = surfaces.into_iter().collect();
    let w: Option<Vec<Number>> = ws.into_iter().collect();
    let a: Option<Vec<Number>> = aas.into_iter().collect();
    Some(Law::Sta(Sta { integral, surface: surface?, w: w?, a: a?, equivalent }))
}

impl Kind for Sta {
    fn name(&self) -> &'static str {
        if self.integral { "sta (integral)" } else { "sta" }
    }

    fn polynomials(&self) -> Option<&[Poly]> {
        Some(&self.surface)
    }

    fn gains(&self, outputs: &[&str]) -> Vec<(String, Number)> {
        let gains = |(i, s)| {
            let mut gains = polynomial_gains(s, self.integral, "alpha");
            gains.push(("a".into(), self.a[i]));
            gains.push(("W".into(), self.w[i]));
            per_output(outputs, i, gains)
        };
        self.surface.iter().enumerate().flat_map(gains).collect()
    }

    fn has_integral(&self) -> bool {
        self.integral
    }

    fn law_doc(&self, outputs: &[(&str, usize)]) -> Vec<String> {
        let r = outputs[0].1;
        let q = if self.integral { "∫e_0" } else { "e_0" };
        let mut lines = if outputs.len() > 1 {
            let mut v = vec![format!(" σ_i = p_i(d/dt) {q} of each output, with")];
            v.extend(polynomial_lines("", &self.surface, outputs));
            v.push(" u = A(x)^-1 (u_eq,i - a_i sqrt|σ_i| sign σ_i + ν_i)_i,  ν_i' = -W_i sign σ_i".to_string());
            v
        } else {
            vec![
                format!(" σ = p(d/dt) {q} with p(s) = {};", self.surface[0].display()),
                format!(" u = (u_eq - a sqrt|σ| sign σ + ν) / (L_g L_f^{} h),  ν' = -W sign σ", r - 1),
            ]
        };
        lines.push(if self.equivalent {
            " where u_eq cancels L_f^r h, y*^(r) and the surface's own terms (`equivalent = true`).".into()
        } else {
            " with u_eq = 0: the paper's law (13), which leaves the equivalent control to the twisting term.".into()
        });
        lines
    }

    fn windup(&self) -> Option<&'static str> {
        Some(if self.integral { "the states ν and ∫e_0 stop" } else { "the state ν stops" })
    }

    fn sample_time_warning(&self, c: &Controller, model: &Model, analysis: &Analysis, dt: f64) -> Option<Diagnostic> {
        super::sampling::chattering(c, self, model, analysis, dt)
    }
}
