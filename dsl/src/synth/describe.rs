//! The documentation of a controller's generated type: its block, the law it runs (each
//! kind writes its own, [`Kind::law_doc`](super::Kind::law_doc)), its gains, what winds up
//! and what a fault does.

use super::Controller;
use super::poly::Poly;
use crate::sym::Number;

impl Controller {
    /// The doc lines of the controller's generated type: its block, its law and its gains
    /// (`gains`, named), for a model with these outputs (name, relative degree).
    pub fn doc_lines(&self, outputs: &[(&str, usize)], gains: &[(String, Number)]) -> Vec<String> {
        let kind = self.law.kind();
        let mimo = outputs.len() > 1;
        let mut lines =
            vec![format!(" `{}`", self.source.split_whitespace().collect::<Vec<_>>().join(" ")), String::new()];
        lines.extend(kind.law_doc(outputs));
        lines.push(String::new());
        lines.push(format!(" Gains: {}.", gains_text(gains)));
        lines.push(match kind.windup() {
            Some(states) => format!(" Declared input limits saturate u; {states} winding up while u is saturated."),
            None => " Declared input limits saturate u.".into(),
        });
        let bad_dt = "a `dt` outside (0, 1000 s]";
        if !kind.decouples() {
            lines.push(format!(
                " A non-finite input or {bad_dt} gives the safe output (0 within the limits) and a flag, and moves no state."
            ));
        } else if mimo {
            lines.push(format!(
                " A non-finite input, {bad_dt}, or A(x) singular or with a reciprocal condition number below {},",
                crate::sym::format_number(self.min_rcond)
            ));
            lines.push(
                " gives the safe output (0 within the limits) on every input and a flag, and moves no state.".into(),
            );
        } else {
            lines.push(format!(
                " A non-finite input, {bad_dt} or a zero decoupling term gives the safe output (0 within the limits)"
            ));
            lines.push(" and a flag, and moves no state.".into());
        }
        lines
    }
}

/// The polynomials, one per output: ` with the {what} p(s) = ...` or, with several
/// outputs, ` p_y1(s) = ...` each.
pub(super) fn polynomial_lines(what: &str, polys: &[Poly], outputs: &[(&str, usize)]) -> Vec<String> {
    if outputs.len() <= 1 {
        return vec![format!(" with the {what} p(s) = {}.", polys[0].display())];
    }
    outputs.iter().zip(polys).map(|((name, _), p)| format!(" p_{name}(s) = {}", p.display())).collect()
}

/// `name = value, ...`, the gains as the docs and `inspect` give them.
pub fn gains_text(gains: &[(String, Number)]) -> String {
    gains.iter().map(|(n, v)| format!("{n} = {}", crate::sym::format_number(*v))).collect::<Vec<_>>().join(", ")
}
