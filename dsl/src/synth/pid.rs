//! PID on one measured variable (`pid`): `on` (a state or a `let`), `kp`, `ki`, `kd`;
//! u = -k_p e - k_i ∫e - k_d e' with e = on - y*.

use super::settings::StateOrLet;
use super::{Design, Kind, KindSpec, Law};
use crate::diag::Diagnostic;
use crate::sym::{ExprId, Number};

/// The kind of `pid` blocks.
pub const SPEC: KindSpec =
    KindSpec { name: "pid", keys: &["on", "kp", "ki", "kd"], per_output: &[], single_output: true, design };

/// PID on the expression `on` (a state or a `let`), tracking the first output's y*.
#[derive(Clone, Debug)]
pub struct Pid {
    /// The expression controlled.
    pub on: ExprId,
    /// Its name, as `on` gives it.
    pub on_name: String,
    /// L_f of it, its rate along the nominal drift, for the `kd` term (with `kd`, the input
    /// is checked not to move it).
    pub rate: ExprId,
    /// The proportional gain.
    pub kp: Number,
    /// The integral gain.
    pub ki: Number,
    /// The derivative gain.
    pub kd: Number,
}

fn design(d: &mut Design) -> Option<Law> {
    let (model, settings) = (&mut *d.model, d.settings);
    let (on, on_name) = settings.on(model, d.diags)?;
    let on = match on {
        StateOrLet::State(s) => model.exprs.sym(s),
        StateOrLet::Let(e) => e,
    };
    let kp = settings.number(model, "kp", d.diags).unwrap_or(Number::ZERO);
    let ki = settings.number(model, "ki", d.diags).unwrap_or(Number::ZERO);
    let kd = settings.number(model, "kd", d.diags).unwrap_or(Number::ZERO);
    let (f, g) = crate::lie::nominal_fields(model);
    let states = model.state_symbols();
    let mut context = crate::sym::cost::Context::new(&states);
    let rate = crate::lie::lie_derivative(&mut model.exprs, on, &f, &states, &mut context);
    let moved = crate::lie::lie_derivative(&mut model.exprs, on, &g[0], &states, &mut context);
    let moved = model.exprs.expand_bounded(moved);
    if !kd.is_zero() && !model.exprs.is_zero(moved) {
        // error: `kd` needs the rate of `on` from the state
        let entry = settings.entry("on").expect("`on` was read");
        d.diags.push(
            Diagnostic::error(format!(
                "the derivative term needs the rate of `{on_name}`, but the input moves it directly"
            ))
            .at(entry.value.span(), format!("d/dt {on_name} depends on `{}`", model.inputs[0].name))
            .help("use `kd = 0`, or a variable of relative degree 2 or more"),
        );
        return None;
    }
    Some(Law::Pid(Pid { on, on_name, rate, kp, ki, kd }))
}

impl Kind for Pid {
    fn name(&self) -> &'static str {
        "pid"
    }

    fn gains(&self, _outputs: &[&str]) -> Vec<(String, Number)> {
        vec![("kp".into(), self.kp), ("ki".into(), self.ki), ("kd".into(), self.kd)]
    }

    fn has_integral(&self) -> bool {
        !self.ki.is_zero()
    }

    fn law_doc(&self, _outputs: &[(&str, usize)]) -> Vec<String> {
        vec![format!(" u = -k_p e - k_i ∫e - k_d e',  e = {} - y*  (the first output's reference)", self.on_name)]
    }

    fn windup(&self) -> Option<&'static str> {
        Some("the state ∫e stops")
    }

    fn decouples(&self) -> bool {
        false
    }
}
