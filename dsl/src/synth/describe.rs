//! The documentation of a controller's generated type: the law it runs, with its
//! polynomials and gains, what winds up and what a fault does. Kept with the laws, so that
//! a new kind writes its own.

use super::poly::Poly;
use super::{Controller, Law};
use crate::sym::Number;

impl Law {
    /// The kind as `inspect` names it: `fl`, `fl (integral)`, `sta`, `sta (integral)`, `pid`.
    pub fn kind_name(&self) -> &'static str {
        match self {
            Law::Fl { integral: false, .. } => "fl",
            Law::Fl { integral: true, .. } => "fl (integral)",
            Law::Sta { integral: false, .. } => "sta",
            Law::Sta { integral: true, .. } => "sta (integral)",
            Law::Pid { .. } => "pid",
        }
    }

    /// The polynomials the law is given by, one per output (the closed loop's or the
    /// sliding surface's); none for the PID.
    pub fn polynomials(&self) -> Option<&[Poly]> {
        match self {
            Law::Fl { poly, .. } => Some(poly),
            Law::Sta { surface, .. } => Some(surface),
            Law::Pid { .. } => None,
        }
    }
}

impl Controller {
    /// The doc lines of the controller's generated type: its block, its law and its gains
    /// (`gains`, named), for a model with these outputs (name, relative degree).
    pub fn doc_lines(&self, outputs: &[(&str, usize)], gains: &[(String, Number)]) -> Vec<String> {
        let c = self;
        let mimo = outputs.len() > 1;
        let r = outputs[0].1;
        let mut lines =
            vec![format!(" `{}`", c.source.split_whitespace().collect::<Vec<_>>().join(" ")), String::new()];
        // The polynomials, one per output: ` with the gains of p(s) = ...` or, MIMO,
        // ` p_y1(s) = ...`.
        let polys = |what: &str, polys: &[Poly]| -> Vec<String> {
            if !mimo {
                return vec![format!(" with the {what} p(s) = {}.", polys[0].display())];
            }
            outputs.iter().zip(polys).map(|((name, _), p)| format!(" p_{name}(s) = {}", p.display())).collect()
        };
        let law = match &c.law {
            Law::Fl { integral, poly } if mimo => {
                let mut v = vec![
                    " u = A(x)^-1 (v - b(x)),  A[i][j] = L_uj L_f^(r_i - 1) y_i,  b_i = L_f^(r_i) y_i,".to_string(),
                    if *integral {
                        " v_i = y_i*^(r_i) - k_i ∫e_i - sum_k k_k e_i^(k),  e_i^(k) = L_f^k y_i - y_i*^(k), with".into()
                    } else {
                        " v_i = y_i*^(r_i) - sum_k k_k e_i^(k),  e_i^(k) = L_f^k y_i - y_i*^(k), with the gains of"
                            .into()
                    },
                ];
                v.extend(polys("gains of", poly));
                v
            }
            Law::Fl { integral: false, poly } => {
                let mut v = vec![format!(
                    " u = (v - L_f^{r} h) / (L_g L_f^{} h),  v = y*^({r}) - sum_k k_k e_k,  e_k = L_f^k h - y*^(k)",
                    r - 1
                )];
                v.extend(polys("gains of", poly));
                v
            }
            Law::Fl { integral: true, poly } => {
                let mut v = vec![format!(
                    " u = (v - L_f^{r} h) / (L_g L_f^{} h),  v = y*^({r}) - k_i ∫e_0 - sum_k k_k e_k",
                    r - 1
                )];
                v.extend(polys("gains of", poly));
                v
            }
            Law::Sta { integral, surface, equivalent, .. } => {
                let q = if *integral { "∫e_0" } else { "e_0" };
                let mut v = if mimo {
                    let mut v = vec![format!(" σ_i = p_i(d/dt) {q} of each output, with")];
                    v.extend(polys("", surface));
                    v.push(" u = A(x)^-1 (u_eq,i - a_i sqrt|σ_i| sign σ_i + ν_i)_i,  ν_i' = -W_i sign σ_i".to_string());
                    v
                } else {
                    vec![
                        format!(" σ = p(d/dt) {q} with p(s) = {};", surface[0].display()),
                        format!(" u = (u_eq - a sqrt|σ| sign σ + ν) / (L_g L_f^{} h),  ν' = -W sign σ", r - 1),
                    ]
                };
                v.push(if *equivalent {
                    " where u_eq cancels L_f^r h, y*^(r) and the surface's own terms (`equivalent = true`).".into()
                } else {
                    " with u_eq = 0: the paper's law (13), which leaves the equivalent control to the twisting term."
                        .into()
                });
                v
            }
            Law::Pid { on_name, .. } => {
                vec![format!(" u = -k_p e - k_i ∫e - k_d e',  e = {on_name} - y*  (the first output's reference)")]
            }
        };
        lines.extend(law);
        lines.push(String::new());
        lines.push(format!(" Gains: {}.", gains_text(gains)));
        let (states, integral) = match &c.law {
            Law::Fl { integral, .. } => (if *integral { "the state ∫e_0 stops" } else { "" }, *integral),
            Law::Sta { integral, .. } => {
                (if *integral { "the states ν and ∫e_0 stop" } else { "the state ν stops" }, true)
            }
            Law::Pid { .. } => ("the state ∫e stops", true),
        };
        lines.push(if integral {
            format!(" Declared input limits saturate u; {states} winding up while u is saturated.")
        } else {
            " Declared input limits saturate u.".into()
        });
        let bad_dt = "a `dt` outside (0, 1000 s]";
        match (&c.law, mimo) {
        (Law::Pid { .. }, _) => lines.push(format!(
            " A non-finite input or {bad_dt} gives the safe output (0 within the limits) and a flag, and moves no state."
        )),
        (_, true) => {
            lines.push(format!(
                " A non-finite input, {bad_dt}, or A(x) singular or with a reciprocal condition number below {},",
                crate::sym::format_number(c.min_rcond)
            ));
            lines.push(" gives the safe output (0 within the limits) on every input and a flag, and moves no state.".into());
        }
        (_, false) => lines.push(format!(
            " A non-finite input, {bad_dt} or a zero decoupling term gives the safe output (0 within the limits)"
        )),
    }
        if !mimo && !matches!(c.law, Law::Pid { .. }) {
            lines.push(" and a flag, and moves no state.".into());
        }
        lines
    }
}

/// `name = value, ...`, the gains as the docs and `inspect` give them.
pub fn gains_text(gains: &[(String, Number)]) -> String {
    gains.iter().map(|(n, v)| format!("{n} = {}", crate::sym::format_number(*v))).collect::<Vec<_>>().join(", ")
}
