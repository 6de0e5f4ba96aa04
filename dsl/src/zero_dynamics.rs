//! The zero dynamics of a model whose relative degrees add up to less than its states, and
//! whether they are stable, from the linearization at the operating point.
//!
//! The operating point x0 is the model's `operating` line (`operating theta1 = pi/2`;
//! states it does not name are 0), or the origin x0 = 0 without one. It is held by the
//! constant input u0 that solves f(x0) + g(x0) u0 = 0 (in the least-squares sense; if the
//! residual is not zero, x0 is not an equilibrium and no verdict is given). Linearized
//! there, in the deviations from (x0, u0), x' = A x + B u, y = C x with
//! A = ∂(f + g u0)/∂x, B = g(x0), C = ∂h/∂x, all at x0. The output and its first r_i - 1
//! derivatives vanish on the subspace Z = ker Ξ, Ξ the rows C_i A^k (k < r_i); the input
//! u = -L^-1 M x (L_ij = C_i A^(r_i - 1) B_j, the decoupling matrix at x0, and
//! M_i = C_i A^(r_i)) keeps them there, and A - B L^-1 M leaves Z invariant. Its
//! restriction to Z, Q = N^T (A - B L^-1 M) N for an orthonormal basis N of Z, is the
//! linearized zero dynamics: its n - sum r_i eigenvalues are the system's transmission
//! zeros at x0. All in the left half-plane: minimum phase at x0 (locally); one in the
//! right half-plane: non-minimum phase, and exact linearization is unstable there.
//!
//! Numerics (nalgebra, analysis only): Z from the symmetric eigenvectors of Ξ^T Ξ, the
//! eigenvalues from a real Schur decomposition. Nothing here panics: a decomposition that
//! does not converge is reported as such.

use crate::model::Model;
use crate::sym::{ExprId, SymbolId};
use nalgebra::{DMatrix, DVector, Schur, SymmetricEigen};

/// What the linearized check found.
#[derive(Clone, Debug, PartialEq)]
pub struct ZeroDynamics {
    /// n - sum r_i.
    pub dimension: usize,
    /// The operating point x0, one entry per state (all 0 without an `operating` line).
    pub state: Vec<f64>,
    /// The operating point's input u0 (0 where x0 is not an equilibrium).
    pub input: Vec<f64>,
    /// What the linearization says.
    pub verdict: Verdict,
}

/// The outcome of the zero-dynamics check.
#[derive(Clone, Debug, PartialEq)]
pub enum Verdict {
    /// The eigenvalues (real, imaginary) of the linearized zero dynamics, and what they say.
    Eigenvalues {
        /// Each eigenvalue, `(real part, imaginary part)`.
        values: Vec<(f64, f64)>,
        /// What they say.
        stability: Stability,
    },
    /// f(x0) + g(x0) u0 is not 0 for any u0: the residual's largest entry.
    NotAnEquilibrium {
        /// The residual's largest entry, in magnitude.
        residual: f64,
    },
    /// The decoupling matrix is singular at the operating point.
    SingularDecoupling,
    /// A decomposition did not converge, or the linearization is not finite at x0.
    NoConvergence,
}

/// How the linearized zero dynamics behave.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stability {
    /// Every eigenvalue has a negative real part: minimum phase at the operating point.
    AsymptoticallyStable,
    /// Some eigenvalue is on the imaginary axis (to rounding), none to its right: the
    /// linearization does not decide, and the zero dynamics do not decay.
    Critical,
    /// Some eigenvalue has a positive real part: non-minimum phase.
    Unstable,
}

impl ZeroDynamics {
    /// One line for messages: "linearized at x = 0 (u = 0), the zero dynamics have the
    /// eigenvalues ±8.1i: ...", or "linearized at theta1 = 1.5708, z = 0 (u = 2), ...".
    pub fn describe(&self, model: &Model) -> String {
        let inputs = model
            .inputs
            .iter()
            .zip(&self.input)
            .map(|(u, v)| format!("{} = {}", u.name, short(*v)))
            .collect::<Vec<_>>()
            .join(", ");
        let point = self.point(model);
        let at = if inputs.is_empty() { format!("at {point}") } else { format!("at {point} ({inputs})") };
        match &self.verdict {
            Verdict::Eigenvalues { values, stability } => {
                let list = values.iter().map(|&(re, im)| complex(re, im)).collect::<Vec<_>>().join(", ");
                let what = match stability {
                    Stability::AsymptoticallyStable => "asymptotically stable (minimum phase there)",
                    Stability::Critical => {
                        "not asymptotically stable (on the imaginary axis, where the linearization does not decide)"
                    }
                    Stability::Unstable => {
                        "unstable (non-minimum phase there): exact linearization would drive them away"
                    }
                };
                let noun = if values.len() == 1 { "eigenvalue" } else { "eigenvalues" };
                format!("linearized {at}, the zero dynamics have the {noun} {list}: {what}")
            }
            Verdict::NotAnEquilibrium { residual } => {
                let (what, field) = if self.at_origin() {
                    (point, "f(0) + g(0) u")
                } else {
                    (format!("the operating point {point}"), "f(x0) + g(x0) u")
                };
                format!(
                    "{what} is not an equilibrium (|{field}| is at least {} for every constant u), so their stability was not checked",
                    short(*residual)
                )
            }
            Verdict::SingularDecoupling => {
                format!("the decoupling matrix is singular {at}, so their stability there was not checked")
            }
            Verdict::NoConvergence => {
                format!("the linearization at {point} is not finite, or its eigenvalues did not converge")
            }
        }
    }

    /// The operating point as printed: `x = 0`, or every state's value
    /// (`theta1 = 1.5708, theta2 = 0`).
    pub fn point(&self, model: &Model) -> String {
        if self.at_origin() {
            return "x = 0".to_string();
        }
        let values = model.states.iter().zip(&self.state).map(|(s, &v)| format!("{} = {}", s.name, short(v)));
        values.collect::<Vec<_>>().join(", ")
    }

    fn at_origin(&self) -> bool {
        self.state.iter().all(|&v| v == 0.0)
    }

    /// Whether the check found them not asymptotically stable, or could not tell.
    pub fn is_stable(&self) -> bool {
        matches!(self.verdict, Verdict::Eigenvalues { stability: Stability::AsymptoticallyStable, .. })
    }
}

/// The linearized zero dynamics of `model` at the operating point `x0`, one value per state
/// (see the module doc; [`Model::operating_state`] gives the declared one). `f`, `g` are
/// the nominal fields, `values` every symbol's value (the parameters'; the states are set
/// to `x0`, the inputs to 0).
pub fn linearized(
    model: &mut Model,
    f: &[ExprId],
    g: &[Vec<ExprId>],
    relative_degree: &[usize],
    values: &[f64],
    x0: &[f64],
) -> ZeroDynamics {
    let states = model.state_symbols();
    let (n, m) = (states.len(), g.len());
    let dimension = n - relative_degree.iter().sum::<usize>();
    // (A short `x0` is padded with zeros.)
    let state: Vec<f64> = (0..n).map(|i| x0.get(i).copied().unwrap_or(0.0)).collect();
    let mut point = values.to_vec();
    for (&s, &v) in states.iter().zip(&state) {
        point[s.0 as usize] = v;
    }
    let exprs = &mut model.exprs;
    let at = |exprs: &crate::sym::Exprs, e: ExprId| exprs.eval_at(e, &point);
    let f0 = DVector::from_iterator(n, f.iter().map(|&e| at(exprs, e)));
    let b = DMatrix::from_fn(n, m, |i, j| at(exprs, g[j][i]));
    // u0 = argmin |f0 + B u|.
    let undecided = |verdict| ZeroDynamics { dimension, state: state.clone(), input: vec![0.0; m], verdict };
    // (NaN or infinity at x0, a division by a state say: no linearization there.)
    if !f0.iter().chain(b.iter()).all(|v| v.is_finite()) {
        return undecided(Verdict::NotAnEquilibrium { residual: f64::INFINITY });
    }
    let Some(svd) = b.clone().try_svd(true, true, 1e-14, 10_000) else { return undecided(Verdict::NoConvergence) };
    let u0 = match svd.solve(&(-&f0), 1e-12) {
        Ok(u) => u,
        Err(_) => return undecided(Verdict::NoConvergence),
    };
    let residual = (&f0 + &b * &u0).amax();
    if residual.is_nan() || residual > 1e-9 * (1.0 + f0.amax()) {
        return undecided(Verdict::NotAnEquilibrium { residual });
    }
    // An input that is 0 but for rounding (a sin(pi) in f(x0)) is 0.
    let negligible = 1e-12 * (1.0 + u0.amax());
    let input: Vec<f64> = u0.iter().map(|&u| if u.abs() <= negligible { 0.0 } else { u }).collect();
    let jacobian = |exprs: &mut crate::sym::Exprs, e: ExprId, x: SymbolId| {
        let d = exprs.diff(e, x);
        exprs.eval_at(d, &point)
    };
    let mut a = DMatrix::zeros(n, n);
    for i in 0..n {
        for (jx, &x) in states.iter().enumerate() {
            let mut v = jacobian(exprs, f[i], x);
            for (l, gl) in g.iter().enumerate() {
                if input[l] != 0.0 {
                    v += jacobian(exprs, gl[i], x) * input[l];
                }
            }
            a[(i, jx)] = v;
        }
    }
    let outputs: Vec<ExprId> = model.outputs.iter().map(|o| o.expr).collect();
    let c = DMatrix::from_fn(outputs.len(), n, |i, j| jacobian(exprs, outputs[i], states[j]));
    let with = |verdict| ZeroDynamics { dimension, state: state.clone(), input: input.clone(), verdict };
    if !a.iter().chain(c.iter()).all(|v| v.is_finite()) {
        return with(Verdict::NoConvergence);
    }
    // Ξ: C_i A^k for k < r_i; L and M from C_i A^(r_i - 1) and C_i A^(r_i).
    let total: usize = relative_degree.iter().sum();
    let mut xi = DMatrix::zeros(total, n);
    let mut l = DMatrix::zeros(m, m);
    let mut big_m = DMatrix::zeros(m, n);
    let mut row = 0;
    for (i, &r) in relative_degree.iter().enumerate() {
        let mut power = c.row(i).clone_owned();
        for _ in 0..r {
            xi.set_row(row, &power);
            row += 1;
            power = &power * &a;
        }
        // power is now C_i A^(r_i); C_i A^(r_i - 1) is the last row of this output's block.
        let last = xi.row(row - 1).clone_owned();
        l.set_row(i, &(&last * &b));
        big_m.set_row(i, &power);
    }
    let Some(l_inverse) = l.clone().try_inverse() else { return with(Verdict::SingularDecoupling) };
    let rcond_ok = {
        let norm = |m: &DMatrix<f64>| m.column_iter().map(|c| c.abs().sum()).fold(0.0, f64::max);
        norm(&l) * norm(&l_inverse) < 1e12
    };
    if !rcond_ok {
        return with(Verdict::SingularDecoupling);
    }
    let closed = &a - &b * &l_inverse * &big_m;
    // N: the eigenvectors of Ξ^T Ξ for its `dimension` smallest eigenvalues (the null
    // space when Ξ has full row rank, which a nonsingular L guarantees).
    let gram = xi.transpose() * &xi;
    let Some(eigen) = SymmetricEigen::try_new(gram, 1e-14, 10_000) else { return with(Verdict::NoConvergence) };
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&p, &q| eigen.eigenvalues[p].total_cmp(&eigen.eigenvalues[q]));
    let basis = DMatrix::from_fn(n, dimension, |i, k| eigen.eigenvectors[(i, order[k])]);
    let q = basis.transpose() * closed * &basis;
    let Some(mut values) = eigenvalues(q) else { return with(Verdict::NoConvergence) };
    let scale = values.iter().map(|&(re, im)| re.hypot(im)).fold(1.0, f64::max);
    let tolerance = 1e-9 * scale;
    let stability = if values.iter().any(|&(re, _)| re > tolerance) {
        Stability::Unstable
    } else if values.iter().any(|&(re, _)| re >= -tolerance) {
        Stability::Critical
    } else {
        Stability::AsymptoticallyStable
    };
    // Rounding leaves -1e-17 where the real part is 0: print it as 0.
    for v in &mut values {
        if v.0.abs() <= tolerance {
            v.0 = 0.0;
        }
        if v.1.abs() <= tolerance {
            v.1 = 0.0;
        }
    }
    with(Verdict::Eigenvalues { values, stability })
}

/// `-1`, `0.25`, `1.2346e-7`, `1e30`: four decimals, trailing zeros dropped.
pub(crate) fn short(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let trim = |digits: &str| digits.trim_end_matches('0').trim_end_matches('.').to_string();
    if (1e-3..1e6).contains(&v.abs()) {
        return trim(&format!("{v:.4}"));
    }
    let text = format!("{v:.4e}");
    let (mantissa, exponent) = text.split_once('e').unwrap_or((&text, "0"));
    format!("{}e{exponent}", trim(mantissa))
}

/// The eigenvalues (real, imaginary) of a real square matrix, from its real Schur form,
/// by real part and then the positive imaginary part first; None where the
/// decomposition does not converge.
pub fn eigenvalues(m: DMatrix<f64>) -> Option<Vec<(f64, f64)>> {
    let schur = Schur::try_new(m, 1e-14, 10_000)?;
    let mut values: Vec<(f64, f64)> = schur.complex_eigenvalues().iter().map(|z| (z.re, z.im)).collect();
    values.sort_by(|p, q| p.0.total_cmp(&q.0).then(q.1.total_cmp(&p.1)));
    Some(values)
}

/// An eigenvalue as messages write it: `-2`, `8.1014i`, `-1 - 3i`.
pub fn complex(re: f64, im: f64) -> String {
    match (re == 0.0, im == 0.0) {
        (_, true) => short(re),
        (true, false) => format!("{}{}i", if im < 0.0 { "-" } else { "" }, short(im.abs())),
        (false, false) => format!("{} {} {}i", short(re), if im < 0.0 { "-" } else { "+" }, short(im.abs())),
    }
}
