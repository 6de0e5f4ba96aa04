//! Trim: the equilibrium nearest a guess. The unknowns are the states x and the inputs u,
//! the equations F(x, u) = f(x) + g(x) u = 0 (the nominal fields: disturbances at 0);
//! some unknowns are held at given values, the others are free.
//!
//! Newton's method on the analytic Jacobian (the symbolic engine's partial derivatives
//! of f and g, evaluated at each iterate), each step the least-squares, minimum-norm
//! solution of J δ = -F over the free unknowns (an SVD): with more free unknowns than
//! equations it moves as little as it must, so it finds the equilibrium nearest the guess;
//! with fewer, it minimizes the residual. A step that does not lower the residual is
//! halved until it does. Then the linearization there, A = ∂F/∂x with u held, and its
//! eigenvalues.
//!
//! Numerics: nalgebra (analysis only). Nothing here panics: a point where F or J is not
//! finite, a decomposition that does not converge, or a residual that stops falling is
//! an error that says so.

use crate::model::Model;
use crate::sym::{ExprId, SymbolId};
use nalgebra::{DMatrix, DVector};

/// An equilibrium found.
#[derive(Clone, Debug, PartialEq)]
pub struct Trim {
    /// One value per state.
    pub state: Vec<f64>,
    /// One value per input: what holds the state there.
    pub input: Vec<f64>,
    /// The largest |F_i| there.
    pub residual: f64,
    /// Newton steps taken.
    pub iterations: usize,
    /// The eigenvalues (real, imaginary) of A = ∂F/∂x there, by real part; None if the
    /// decomposition did not converge.
    pub eigenvalues: Option<Vec<(f64, f64)>>,
}

/// Why no equilibrium was found.
#[derive(Clone, Debug, PartialEq)]
pub enum TrimError {
    /// F or its Jacobian is not finite at an iterate (a division by a state that is 0).
    NotFinite {
        /// Newton steps taken before it.
        iterations: usize,
    },
    /// The residual stopped falling before it reached 0, or the steps ran out.
    NotConverged {
        /// The largest |F_i| where it stopped.
        residual: f64,
        /// Newton steps taken.
        iterations: usize,
    },
    /// The SVD of the Jacobian did not converge.
    Decomposition,
}

impl std::fmt::Display for TrimError {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match self {
            TrimError::NotFinite { iterations } => {
                write!(f, "f(x) + g(x) u or its Jacobian is not finite after {iterations} Newton steps")
            }
            TrimError::NotConverged { residual, iterations } => write!(
                f,
                "no equilibrium found: the residual max |f(x) + g(x) u| stopped at {residual:.3e} after {iterations} Newton steps"
            ),
            TrimError::Decomposition => write!(f, "the Jacobian's decomposition did not converge"),
        }
    }
}

/// The most Newton steps.
pub const MAX_STEPS: usize = 100;

/// The equilibrium nearest `state` and `input` (one value per state and per input) of
/// `model`, with the unknowns `fixed[k]` held (the states first, then the inputs);
/// `values` gives every symbol's value (the parameters'). The partial derivatives are
/// built in a copy of the model's arena.
pub fn trim(model: &Model, values: &[f64], state: &[f64], input: &[f64], fixed: &[bool]) -> Result<Trim, TrimError> {
    let mut exprs = model.exprs.clone();
    let (f, g) = crate::lie::nominal_fields_in(&mut exprs, crate::lie::model_fields(model));
    let unknowns: Vec<SymbolId> = model.state_symbols().into_iter().chain(model.input_symbols()).collect();
    let (n, m) = (f.len(), g.len());
    // F_i = f_i + sum_l g_l,i u_l, and its partial derivatives by every unknown.
    let residuals: Vec<ExprId> = (0..n)
        .map(|i| {
            let mut terms = vec![f[i]];
            for (l, gl) in g.iter().enumerate() {
                let u = exprs.sym(unknowns[n + l]);
                terms.push(exprs.mul2(gl[i], u));
            }
            exprs.add(&terms)
        })
        .collect();
    let jacobian: Vec<Vec<ExprId>> =
        residuals.iter().map(|&r| unknowns.iter().map(|&z| exprs.diff(r, z)).collect()).collect();
    let free: Vec<usize> = (0..n + m).filter(|&k| !fixed.get(k).copied().unwrap_or(false)).collect();
    let mut point = values.to_vec();
    for (&s, &v) in unknowns.iter().zip(state.iter().chain(input)) {
        point[s.0 as usize] = v;
    }
    let exprs = &exprs;
    let residual_at = |point: &[f64]| DVector::from_iterator(n, residuals.iter().map(|&r| exprs.eval_at(r, point)));
    let mut r = residual_at(&point);
    let scale = 1.0 + unknowns.iter().map(|s| point[s.0 as usize].abs()).fold(0.0, f64::max);
    let tolerance = 1e-12 * scale;
    let mut iterations = 0;
    loop {
        if !r.iter().all(|v| v.is_finite()) {
            return Err(TrimError::NotFinite { iterations });
        }
        if r.amax() <= tolerance {
            break;
        }
        if iterations == MAX_STEPS {
            return Err(TrimError::NotConverged { residual: r.amax(), iterations });
        }
        let j = DMatrix::from_fn(n, free.len(), |i, k| exprs.eval_at(jacobian[i][free[k]], &point));
        if !j.iter().all(|v| v.is_finite()) {
            return Err(TrimError::NotFinite { iterations });
        }
        let svd = j.try_svd(true, true, 1e-15, 10_000).ok_or(TrimError::Decomposition)?;
        let step = svd.solve(&(-&r), 1e-13 * svd.singular_values.max()).map_err(|_| TrimError::Decomposition)?;
        iterations += 1;
        // Halve the step until the residual falls (the norm, so that a least-squares
        // solution is approached too); stop where no step helps.
        let before = r.norm();
        let mut alpha = 1.0;
        let accepted = loop {
            let mut trial = point.clone();
            for (k, &z) in free.iter().enumerate() {
                trial[unknowns[z].0 as usize] += alpha * step[k];
            }
            let rt = residual_at(&trial);
            if rt.iter().all(|v| v.is_finite()) && rt.norm() < before {
                break Some((trial, rt));
            }
            alpha *= 0.5;
            if alpha < 1e-10 {
                break None;
            }
        };
        let Some((trial, rt)) = accepted else {
            return Err(TrimError::NotConverged { residual: r.amax(), iterations });
        };
        (point, r) = (trial, rt);
    }
    let at = |k: usize| point[unknowns[k].0 as usize];
    let a = DMatrix::from_fn(n, n, |i, k| exprs.eval_at(jacobian[i][k], &point));
    let eigenvalues = crate::zero_dynamics::eigenvalues(a);
    Ok(Trim {
        state: (0..n).map(at).collect(),
        input: (n..n + m).map(at).collect(),
        residual: r.amax(),
        iterations,
        eigenvalues,
    })
}
