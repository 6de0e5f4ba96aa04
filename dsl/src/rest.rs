//! The rest state of a full-state linearizable model: the x at which every output y_i
//! holds a given value with its derivatives up to y_i^(r_i - 1) zero, so that a run that
//! starts there starts at rest, the law's input holding it (the two-link arm at q = 0 has
//! its rotors wound up against gravity, th_i = q_i + G_i / k_i; starting at x = 0 instead,
//! the links fall and the first second saturates the motors).
//!
//! The n equations h_i(x) = c_i and L_f^k h_i(x) = 0 (0 < k < r_i) are solved by Newton's
//! method on the Lie derivatives' program ([`crate::ir::ModelIr::lie`]), the Jacobian by
//! central differences, from the model's operating point (the `operating` line, or 0)
//! with each output that is a state at its value, each step halved while it does not
//! reduce the residual; where that fails, once more from every state moved a little. Numerics for scenarios only
//! (nalgebra's LU); nothing here panics: no convergence is `None`.

use crate::Compiled;
use crate::sym::Node;
use nalgebra::{DMatrix, DVector};

/// Newton steps before giving up.
const MAX_STEPS: usize = 50;
/// The largest residual |L_f^k h_i(x)| (in the outputs' units per s^k) taken as rest.
const TOLERANCE: f64 = 1e-12;

/// The state at which output i holds `outputs[i]` at rest, with the model's parameter
/// values; `None` unless the model is full-state linearizable and Newton's method
/// converges.
pub fn rest_state(compiled: &Compiled, outputs: &[f64]) -> Option<Vec<f64>> {
    let (model, analysis) = (&compiled.analyzed.model, &compiled.analyzed.analysis);
    if !analysis.full_state_linearizable || outputs.len() != analysis.relative_degree.len() {
        return None;
    }
    let defaults = model.default_symbol_values();
    let mut symbols = defaults.clone();
    // The rows of the Lie program's outputs that are equations: L_f^k h_i, k < r_i.
    let mut rows = Vec::new();
    let mut offset = 0;
    for (i, &r) in analysis.relative_degree.iter().enumerate() {
        rows.extend((0..r).map(|k| (offset + k, if k == 0 { outputs[i] } else { 0.0 })));
        offset += r + 1;
    }
    let mut residual = |x: &[f64]| -> DVector<f64> {
        for (s, &v) in model.states.iter().zip(x) {
            symbols[s.symbol.0 as usize] = v;
        }
        let values = compiled.ir.lie.eval(&symbols);
        DVector::from_iterator(rows.len(), rows.iter().map(|&(row, target)| values[row] - target))
    };
    // From the operating point with each output that is a state at its value; then, if
    // that does not converge (the maglev's current starts at 0, where the magnet's force
    // has no slope), from every state moved by a tenth of its interval (or by 0.1).
    let mut start = model.operating_state(&defaults);
    for (o, &target) in model.outputs.iter().zip(outputs) {
        if let Some(i) = model.states.iter().position(|s| model.exprs.node(o.expr) == &Node::Sym(s.symbol)) {
            start[i] = target;
        }
    }
    let nudged: Vec<f64> = start
        .iter()
        .zip(&model.states)
        .map(|(&v, s)| v + 0.1 * s.range.map_or(1.0, |(lo, hi)| if (hi - lo).is_finite() { hi - lo } else { 1.0 }))
        .collect();
    newton(&mut residual, start, model.states.len()).or_else(|| newton(&mut residual, nudged, model.states.len()))
}

/// Newton's method on `residual` from `x`, each step halved while it does not reduce the
/// residual.
fn newton(residual: &mut dyn FnMut(&[f64]) -> DVector<f64>, mut x: Vec<f64>, n: usize) -> Option<Vec<f64>> {
    let mut f = residual(&x);
    for _ in 0..MAX_STEPS {
        if !f.iter().all(|v| v.is_finite()) {
            return None;
        }
        if f.amax() <= TOLERANCE {
            // What Newton's last step leaves of a zero is rounding (1e-29 rad): 0.
            return Some(x.into_iter().map(|v| if v.abs() < 1e-12 { 0.0 } else { v }).collect());
        }
        let mut jacobian = DMatrix::zeros(n, n);
        for j in 0..n {
            let h = 1e-6 * x[j].abs().max(1.0);
            let (mut up, mut down) = (x.clone(), x.clone());
            up[j] += h;
            down[j] -= h;
            let column = (residual(&up) - residual(&down)) / (2.0 * h);
            jacobian.set_column(j, &column);
        }
        let step = jacobian.lu().solve(&f)?;
        let mut scale = 1.0;
        loop {
            let next: Vec<f64> = x.iter().zip(step.iter()).map(|(&xi, &s)| xi - scale * s).collect();
            let g = residual(&next);
            if g.amax() < f.amax() || scale < 1e-3 {
                (x, f) = (next, g);
                break;
            }
            scale /= 2.0;
        }
    }
    None
}
