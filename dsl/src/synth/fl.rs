//! Feedback linearization (`fl`; `integral = true` for IFL): `poly` (or `poles`) of
//! degree r (r + 1 with the integral); u = (v - L_f^r h) / (L_g L_f^(r-1) h) with
//! v = y*^(r) - sum_k c_k e_k (- c_0 ∫e with the integral, the others shifted by one).

use super::describe::polynomial_lines;
use super::poly::Poly;
use super::{Controller, Design, Kind, KindSpec, Law, per_output, polynomial_gains};
use crate::diag::Diagnostic;
use crate::lie::Analysis;
use crate::model::Model;
use crate::sym::Number;

/// The kind of `fl` blocks.
pub const SPEC: KindSpec = KindSpec {
    name: "fl",
    keys: &["poly", "poles", "integral", "min_rcond"],
    per_output: &["poly", "poles"],
    single_output: false,
    design,
};

/// Feedback linearization. `poly[i]` has degree r_i (r_i + 1 with `integral`).
#[derive(Clone, Debug)]
pub struct Fl {
    /// Whether the error is integrated too (IFL, `integral = true`).
    pub integral: bool,
    /// Each output's characteristic polynomial.
    pub poly: Vec<Poly>,
}

fn design(d: &mut Design) -> Option<Law> {
    let integral = d.settings.bool("integral", d.diags).unwrap_or(false);
    let mut polys = Vec::new();
    for i in 0..d.outputs() {
        let r = d.degree(i);
        let degree = if integral { r + 1 } else { r };
        let why = if integral {
            format!("{} + 1 = {degree} (the relative degree, plus the integral)", d.r_name(i))
        } else {
            format!("{} = {degree}, the relative degree", d.r_name(i))
        };
        polys.push(d.channel(i).polynomial(d.model, "poly", degree, &why, d.diags));
    }
    Some(Law::Fl(Fl { integral, poly: polys.into_iter().collect::<Option<Vec<_>>>()? }))
}

impl Kind for Fl {
    fn name(&self) -> &'static str {
        if self.integral { "fl (integral)" } else { "fl" }
    }

    fn polynomials(&self) -> Option<&[Poly]> {
        Some(&self.poly)
    }

    fn gains(&self, outputs: &[&str]) -> Vec<(String, Number)> {
        let gains = |(i, p)| per_output(outputs, i, polynomial_gains(p, self.integral, "k"));
        self.poly.iter().enumerate().flat_map(gains).collect()
    }

    fn has_integral(&self) -> bool {
        self.integral
    }

    fn law_doc(&self, outputs: &[(&str, usize)]) -> Vec<String> {
        let r = outputs[0].1;
        let mut lines = if outputs.len() > 1 {
            vec![
                " u = A(x)^-1 (v - b(x)),  A[i][j] = L_uj L_f^(r_i - 1) y_i,  b_i = L_f^(r_i) y_i,".to_string(),
                if self.integral {
                    " v_i = y_i*^(r_i) - k_i ∫e_i - sum_k k_k e_i^(k),  e_i^(k) = L_f^k y_i - y_i*^(k), with".into()
                } else {
                    " v_i = y_i*^(r_i) - sum_k k_k e_i^(k),  e_i^(k) = L_f^k y_i - y_i*^(k), with the gains of".into()
                },
            ]
        } else if self.integral {
            vec![format!(" u = (v - L_f^{r} h) / (L_g L_f^{} h),  v = y*^({r}) - k_i ∫e_0 - sum_k k_k e_k", r - 1)]
        } else {
            vec![format!(
                " u = (v - L_f^{r} h) / (L_g L_f^{} h),  v = y*^({r}) - sum_k k_k e_k,  e_k = L_f^k h - y*^(k)",
                r - 1
            )]
        };
        lines.extend(polynomial_lines("gains of", &self.poly, outputs));
        lines
    }

    fn windup(&self) -> Option<&'static str> {
        self.integral.then_some("the state ∫e_0 stops")
    }

    fn sample_time_warning(&self, c: &Controller, _: &Model, _: &Analysis, dt: f64) -> Option<Diagnostic> {
        super::sampling::fast_poles(c, &self.poly, dt)
    }
}
