//! Derivative estimators that work from sampled positions only.
//!
//! The paper's rig measures angles with encoders and nothing else, at a
//! 1 ms sampling period, while its controllers need velocities (and the
//! feedback-linearizing ones, through the states, derivatives up to order 3).
//! Three estimators are offered, all with the same shape,
//! `new(config)`, `reset(initial_position)`, `update(position, dt) -> Estimate`:
//!
//! - [`LowPassDifferentiator`]: backward difference followed by a first-order
//!   low-pass, discretized exactly (zero-order-hold equivalent). Linear, with
//!   a phase lag you can compute; exact on ramps.
//! - [`Levant`]: Levant's robust exact differentiator of order `N - 1`
//!   (`N = 2..=4` states: position filter and derivatives up to order 3), in
//!   the explicit discrete form of Livne and Levant. Finite-time convergence
//!   for signals whose `N`-th derivative is bounded by `L`; it chatters at
//!   the level `O(L dt^(N-i))` in derivative `i`.
//! - [`ImplicitLevant`]: the first-order differentiator discretized by
//!   implicit Euler, solved in closed form. Same gains, no discretization
//!   chattering, exact on ramps.
//!
//! Invariant: `update` never panics and never stores a non-finite value. A
//! non-finite position, a `dt` that is not finite and positive, an invalid
//! configuration, or a result that would be non-finite all leave the state as
//! it was and report [`Status::NON_FINITE`] with the previous estimate.

use crate::{Real, Status, math};

/// The result of one estimator update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate<T, const N: usize> {
    /// `[position, velocity, acceleration, ...]`: entry `i` estimates the
    /// `i`-th time derivative of the position (unit of the position per
    /// `s^i`).
    pub derivatives: [T; N],
    /// What happened in this update (empty when all went normally).
    pub status: Status,
}

impl<T: Real, const N: usize> Estimate<T, N> {
    /// The estimated (or filtered) position, entry 0.
    pub fn position(&self) -> T {
        self.derivatives.first().copied().unwrap_or(T::ZERO)
    }

    /// The estimated velocity, entry 1 (zero if `N < 2`).
    pub fn velocity(&self) -> T {
        self.derivatives.get(1).copied().unwrap_or(T::ZERO)
    }
}

/// `true` for a usable sampling interval: finite and positive.
fn valid_dt<T: Real>(dt: T) -> bool {
    dt.is_finite() && dt > T::ZERO
}

// ---------------------------------------------------------------------------
// Backward difference + low-pass
// ---------------------------------------------------------------------------

/// Configuration of a [`LowPassDifferentiator`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LowPassConfig<T> {
    /// Cutoff frequency `fc` of the first-order low-pass, Hz. `+inf` turns
    /// the filter off (raw backward difference). NaN or `<= 0` is invalid.
    pub cutoff_hz: T,
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct LowPassState<T> {
    previous_position: T,
    velocity: T,
    primed: bool,
}

/// Backward difference followed by a first-order low-pass.
///
/// With `x_k` the position sample and `dt = t_k - t_(k-1)` (s):
///
/// ```text
/// d_k   = (x_k - x_(k-1)) / dt                  backward difference
/// alpha = 1 - exp(-2 pi fc dt)                  (computed as -expm1(..))
/// v_k   = v_(k-1) + alpha (d_k - v_(k-1))       low-pass
/// ```
///
/// The low-pass step is the exact (zero-order-hold) discretization of
/// `tau v' = d - v`, `tau = 1 / (2 pi fc)`: `d_k` is the mean velocity over
/// the last interval, constant over it, and the recurrence is the ODE's
/// solution for a constant input. It is stable for every `dt` and `fc`
/// (`0 < alpha <= 1`), and the steady state for a constant velocity is that
/// velocity with no bias, so a ramp's slope comes out exactly.
///
/// The position output is the raw sample `x_k`. At angular frequency `w`
/// the velocity's phase lag behind the true derivative is
///
/// ```text
/// w dt / 2 + atan((1 - alpha) sin(w dt) / (1 - (1 - alpha) cos(w dt)))
/// ```
///
/// (backward difference, then low-pass). At low frequency that is a delay of
/// `tau (1 + a^2 / 12)`, `a = 2 pi fc dt`: the difference's half-sample delay
/// is cancelled by the low-pass's direct feedthrough. For `fc = 50 Hz`,
/// `dt = 1 ms` that is 3.21 ms; the tests check the exact response. White
/// position noise of standard deviation `sigma` gives a velocity noise of
/// `sigma sqrt(2) / dt * alpha / sqrt(2 - alpha)`, against `sigma sqrt(2) / dt`
/// for the raw difference (0.205 times it for `fc = 50 Hz`, `dt = 1 ms`).
///
/// ```
/// use liectl_runtime::estimator::{LowPassConfig, LowPassDifferentiator};
///
/// let mut d = LowPassDifferentiator::new(LowPassConfig { cutoff_hz: 50.0 });
/// d.reset(0.0);
/// let mut v = 0.0;
/// for k in 1..=500 {
///     let t = k as f64 * 1e-3;
///     v = d.update(2.5 * t, 1e-3).velocity();
/// }
/// assert!((v - 2.5).abs() < 1e-9);
/// ```
#[derive(Clone, Copy, Debug)]
pub struct LowPassDifferentiator<T> {
    config: LowPassConfig<T>,
    state: LowPassState<T>,
    /// The last `dt` and its `alpha`, so that a fixed sample time costs one `expm1` per
    /// run rather than one per sample (NaN until the first update: no `dt` equals it).
    last_alpha: (T, T),
}

impl<T: Real> LowPassDifferentiator<T> {
    /// A differentiator that primes itself on its first sample.
    pub fn new(config: LowPassConfig<T>) -> Self {
        LowPassDifferentiator { config, state: LowPassState::default(), last_alpha: (T::NAN, T::NAN) }
    }

    /// The configuration.
    pub fn config(&self) -> &LowPassConfig<T> {
        &self.config
    }

    /// Restarts at rest at `initial_position` (velocity zero). A non-finite
    /// position unprimes it instead, so the next valid sample primes it.
    pub fn reset(&mut self, initial_position: T) {
        self.state = LowPassState {
            previous_position: initial_position,
            velocity: T::ZERO,
            primed: initial_position.is_finite(),
        };
    }

    /// The low-pass coefficient `alpha = 1 - exp(-2 pi fc dt)` for this `dt`.
    pub fn alpha(&self, dt: T) -> T {
        let two_pi = T::from_f64(core::f64::consts::TAU);
        -math::exp_m1(-two_pi * self.config.cutoff_hz * dt)
    }

    /// The last estimate, without updating.
    pub fn estimate(&self) -> Estimate<T, 2> {
        Estimate { derivatives: [self.state.previous_position, self.state.velocity], status: Status::empty() }
    }

    /// Takes the position sample `position` taken `dt` seconds after the
    /// previous one. The first sample after [`new`](Self::new) primes the
    /// filter (velocity 0) and reports [`Status::ESTIMATOR_RESET`].
    pub fn update(&mut self, position: T, dt: T) -> Estimate<T, 2> {
        let config_ok = self.config.cutoff_hz > T::ZERO;
        if !position.is_finite() || !config_ok {
            return self.held(Status::NON_FINITE);
        }
        if !self.state.primed {
            self.reset(position);
            return self.held(Status::ESTIMATOR_RESET);
        }
        if !valid_dt(dt) {
            return self.held(Status::NON_FINITE);
        }
        let difference = (position - self.state.previous_position) / dt;
        if self.last_alpha.0 != dt {
            self.last_alpha = (dt, self.alpha(dt));
        }
        let velocity = self.state.velocity + self.last_alpha.1 * (difference - self.state.velocity);
        if !velocity.is_finite() {
            return self.held(Status::NON_FINITE);
        }
        self.state.previous_position = position;
        self.state.velocity = velocity;
        self.estimate()
    }

    fn held(&self, status: Status) -> Estimate<T, 2> {
        Estimate { status, ..self.estimate() }
    }
}

// ---------------------------------------------------------------------------
// Levant's differentiator
// ---------------------------------------------------------------------------

/// Levant's gains `lambda_0, lambda_1, lambda_2, lambda_3` for the recursive
/// form (Levant 2003, Int. J. Control 76(9/10)); the first-order
/// differentiator uses `lambda_0 = 1.1`, `lambda_1 = 1.5`.
pub const LEVANT_GAINS: [f64; 4] = [1.1, 1.5, 2.0, 3.0];

/// Configuration of a [`Levant`] (or, with `N = 2`, [`ImplicitLevant`])
/// differentiator with `N` states (order `n = N - 1`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LevantConfig<T, const N: usize> {
    /// `L`, a bound on `|f^(N)|`, the first derivative the differentiator
    /// does not estimate (rad/s^2 for a first-order differentiator of an
    /// angle). Must be finite and positive.
    pub lipschitz: T,
    /// `gains[i]` is the gain of the equation for `z_i`, i.e.
    /// `lambda_(n - i)`: `[1.5, 1.1]` for `N = 2`, `[3, 2, 1.5, 1.1]` for
    /// `N = 4`. Must be finite and positive.
    pub gains: [T; N],
}

impl<T: Real, const N: usize> LevantConfig<T, N> {
    /// Levant's standard gains ([`LEVANT_GAINS`]) with Lipschitz constant
    /// `lipschitz`. For `N` above 4 the extra gains repeat `lambda_3`
    /// ([`Levant`] refuses such `N` at compile time).
    pub fn new(lipschitz: T) -> Self {
        let gains = core::array::from_fn(|i| {
            let order = N.saturating_sub(1 + i);
            T::from_f64(LEVANT_GAINS.get(order).copied().unwrap_or(3.0))
        });
        LevantConfig { lipschitz, gains }
    }

    fn is_valid(&self) -> bool {
        let positive = |x: T| x.is_finite() && x > T::ZERO;
        positive(self.lipschitz) && self.gains.iter().all(|g| positive(*g))
    }
}

/// Levant's arbitrary-order robust exact differentiator, `N` states
/// (`N = 2`: first order; up to `N = 4`: third order), explicit discrete form.
///
/// Continuous time, with `n = N - 1`, input `f` and `v_(-1) = f`:
///
/// ```text
/// z_i' = v_i = -lambda_(n-i) L^(1/(n-i+1)) |z_i - v_(i-1)|^((n-i)/(n-i+1))
///                  sign(z_i - v_(i-1)) + z_(i+1)        i = 0..n-1
/// z_n' = v_n = -lambda_0 L sign(z_n - v_(n-1))
/// ```
///
/// Discrete time, sample `f_k` taken `dt` after the previous one. The state
/// `z` is the estimate at the previous sample; it is first carried to `t_k` by
/// the Taylor terms of Livne and Levant's discretization (Automatica 2014),
/// then corrected with the new sample:
///
/// ```text
/// p_i   = sum_{j=0}^{n-i} dt^j / j! z_(i+j)            prediction to t_k
/// c_i   = -lambda_(n-i) L^(1/(n-i+1)) |p_i - w_(i-1)|^((n-i)/(n-i+1))
///             sign(p_i - w_(i-1))                       (i < n)
/// c_n   = -lambda_0 L sign(p_n - w_(n-1))
/// w_i   = c_i + p_(i+1),  w_(-1) = f_k,  p_(n+1) = 0
/// z_i  <- p_i + dt c_i
/// ```
///
/// Correcting at the prediction with the newest sample (rather than at the
/// old state with the old sample, as Livne and Levant write it) makes the output
/// depend on the sample just passed in, without changing the order of the
/// accuracy: with exact samples of a signal whose `|f^(N)| <= L`, after
/// finite-time convergence `|z_i - f^(i)| <= mu_i L dt^(N-i)`. The tests
/// measure `mu`.
///
/// `sign` is [`math::sign`] (zero at zero).
///
/// ```
/// use liectl_runtime::estimator::{Levant, LevantConfig};
///
/// // First order, |f''| <= 10: a ramp of slope 2 is found to within
/// // lambda_0 L dt = 0.011 after settling.
/// let mut d = Levant::<f64, 2>::new(LevantConfig::new(10.0));
/// d.reset(0.5);
/// let mut est = d.estimate();
/// for k in 1..=3000 {
///     est = d.update(0.5 + 2.0 * k as f64 * 1e-3, 1e-3);
/// }
/// assert!((est.velocity() - 2.0).abs() < 0.011);
/// ```
///
/// Orders outside `N = 1..=4` do not compile:
///
/// ```compile_fail
/// use liectl_runtime::estimator::{Levant, LevantConfig};
/// let d = Levant::<f64, 5>::new(LevantConfig::new(1.0));
/// ```
#[derive(Clone, Copy, Debug)]
pub struct Levant<T, const N: usize> {
    config: LevantConfig<T, N>,
    /// `gains[i] * L^(1/(n-i+1))`, computed once.
    scaled_gains: [T; N],
    config_ok: bool,
    state: LevantState<T, N>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct LevantState<T, const N: usize> {
    z: [T; N],
    primed: bool,
}

impl<T: Real, const N: usize> Levant<T, N> {
    /// Compile-time check of the supported orders: instantiating `Levant`
    /// with another `N` is a build error, not a run-time one.
    const SUPPORTED_ORDER: () = assert!(N >= 1 && N <= 4, "Levant<T, N> supports N = 1..=4 states");

    /// A differentiator that primes itself on its first sample.
    pub fn new(config: LevantConfig<T, N>) -> Self {
        #[allow(clippy::let_unit_value)] // Evaluating the constant is the check.
        let () = Self::SUPPORTED_ORDER;
        let n = N.saturating_sub(1);
        let scaled_gains = core::array::from_fn(|i| {
            let degree = (n - i.min(n) + 1) as f64;
            let gain = config.gains.get(i).copied().unwrap_or(T::ZERO);
            gain * config.lipschitz.powf(T::from_f64(1.0 / degree))
        });
        Levant {
            config,
            scaled_gains,
            config_ok: config.is_valid(),
            state: LevantState { z: [T::ZERO; N], primed: false },
        }
    }

    /// The configuration.
    pub fn config(&self) -> &LevantConfig<T, N> {
        &self.config
    }

    /// Restarts with `z_0 = initial_position` and all derivatives zero. A
    /// non-finite position unprimes it instead.
    pub fn reset(&mut self, initial_position: T) {
        let mut z = [T::ZERO; N];
        if let Some(z0) = z.first_mut() {
            *z0 = initial_position;
        }
        self.state = LevantState { z, primed: initial_position.is_finite() };
    }

    /// The last estimate, without updating.
    pub fn estimate(&self) -> Estimate<T, N> {
        Estimate { derivatives: self.state.z, status: Status::empty() }
    }

    /// Takes the position sample `position` taken `dt` seconds after the
    /// previous one. The first sample after [`new`](Self::new) primes the
    /// state (`z_0 = position`, derivatives 0) and reports
    /// [`Status::ESTIMATOR_RESET`].
    pub fn update(&mut self, position: T, dt: T) -> Estimate<T, N> {
        if !position.is_finite() || !self.config_ok {
            return self.held(Status::NON_FINITE);
        }
        if !self.state.primed {
            self.reset(position);
            return self.held(Status::ESTIMATOR_RESET);
        }
        if !valid_dt(dt) {
            return self.held(Status::NON_FINITE);
        }
        let n = N.saturating_sub(1);
        let z = &self.state.z;

        // p_i = sum_{j=0}^{n-i} dt^j / j! z_(i+j)
        let mut predicted = [T::ZERO; N];
        for (i, p) in predicted.iter_mut().enumerate() {
            let mut taylor = T::ONE;
            for (j, z_ij) in z.iter().skip(i).enumerate() {
                if j > 0 {
                    taylor = taylor * dt / T::from_f64(j as f64);
                }
                *p += taylor * *z_ij;
            }
        }

        let mut next = predicted;
        let mut target = position; // w_(i-1)
        for (i, z_i) in next.iter_mut().enumerate() {
            let p_i = *z_i;
            let p_above = predicted.get(i + 1).copied().unwrap_or(T::ZERO);
            let gain = self.scaled_gains.get(i).copied().unwrap_or(T::ZERO);
            let error = p_i - target;
            let degree = n - i.min(n); // n - i
            let correction = -gain * homogeneous_power(error, degree);
            *z_i = p_i + dt * correction;
            target = correction + p_above;
        }

        if !next.iter().all(|x| x.is_finite()) {
            return self.held(Status::NON_FINITE);
        }
        self.state.z = next;
        self.estimate()
    }

    fn held(&self, status: Status) -> Estimate<T, N> {
        Estimate { status, ..self.estimate() }
    }
}

/// `|e|^(q/(q+1)) sign(e)`: `sign(e)` for `q = 0`, `sqrt(|e|) sign(e)` for
/// `q = 1`, `powf` above.
fn homogeneous_power<T: Real>(e: T, q: usize) -> T {
    let magnitude = match q {
        0 => T::ONE,
        1 => e.abs().sqrt(),
        _ => e.abs().powf(T::from_f64(q as f64 / (q as f64 + 1.0))),
    };
    magnitude * math::sign(e)
}

// ---------------------------------------------------------------------------
// Implicit first-order Levant differentiator
// ---------------------------------------------------------------------------

/// The first-order Levant differentiator discretized by implicit Euler.
///
/// With `lambda_1 = gains[0]`, `lambda_0 = gains[1]`, `e = z0 - f`:
///
/// ```text
/// z0(k) = z0(k-1) + dt ( -lambda_1 sqrt(L |e(k)|) sign(e(k)) + z1(k) )
/// z1(k) = z1(k-1) - dt lambda_0 L s(k),      s(k) in Sign(e(k))
/// ```
///
/// where `Sign` is set-valued at zero. With the prediction error
/// `mu = z0(k-1) + dt z1(k-1) - f_k` the unique solution is:
///
/// ```text
/// |mu| <= lambda_0 L dt^2:  z0(k) = f_k,  z1(k) = z1(k-1) - mu / dt
/// otherwise:                sqrt|e| = (-b + sqrt(b^2 + 4 (|mu| - lambda_0 L dt^2))) / 2,
///                           b = dt lambda_1 sqrt(L),  e = sign(mu) |e|,
///                           z0(k) = f_k + e,  z1(k) = z1(k-1) - dt lambda_0 L sign(mu)
/// ```
///
/// (Acary and Brogliato's implicit sliding-mode discretization, written out
/// for the super-twisting differentiator.) The velocity still changes by at
/// most `lambda_0 L dt` per sample, so noise rejection is the same as the
/// explicit form, but once converged on a signal with `|f''| <= L` the
/// position output equals the sample (no filtering) and a ramp's slope is
/// exact. Why only first order: the implicit form of higher orders needs an
/// iterative root solve and, written naively, has bias (Seeber 2024).
#[derive(Clone, Copy, Debug)]
pub struct ImplicitLevant<T> {
    config: LevantConfig<T, 2>,
    config_ok: bool,
    state: LevantState<T, 2>,
}

impl<T: Real> ImplicitLevant<T> {
    /// A differentiator that primes itself on its first sample.
    pub fn new(config: LevantConfig<T, 2>) -> Self {
        ImplicitLevant { config, config_ok: config.is_valid(), state: LevantState { z: [T::ZERO; 2], primed: false } }
    }

    /// The configuration.
    pub fn config(&self) -> &LevantConfig<T, 2> {
        &self.config
    }

    /// Restarts with `z0 = initial_position`, `z1 = 0`. A non-finite position
    /// unprimes it instead.
    pub fn reset(&mut self, initial_position: T) {
        self.state = LevantState { z: [initial_position, T::ZERO], primed: initial_position.is_finite() };
    }

    /// The last estimate, without updating.
    pub fn estimate(&self) -> Estimate<T, 2> {
        Estimate { derivatives: self.state.z, status: Status::empty() }
    }

    /// Takes the position sample `position` taken `dt` seconds after the
    /// previous one (see [`Levant::update`] for priming and flags).
    pub fn update(&mut self, position: T, dt: T) -> Estimate<T, 2> {
        if !position.is_finite() || !self.config_ok {
            return self.held(Status::NON_FINITE);
        }
        if !self.state.primed {
            self.reset(position);
            return self.held(Status::ESTIMATOR_RESET);
        }
        if !valid_dt(dt) {
            return self.held(Status::NON_FINITE);
        }
        let [z0, z1] = self.state.z;
        let [lambda1, lambda0] = self.config.gains;
        let l = self.config.lipschitz;
        let mu = z0 + dt * z1 - position;
        let sliding_band = lambda0 * l * dt * dt;
        let next = if mu.abs() <= sliding_band {
            [position, z1 - mu / dt]
        } else {
            let b = dt * lambda1 * l.sqrt();
            let c = mu.abs() - sliding_band;
            let four = T::from_f64(4.0);
            let two = T::from_f64(2.0);
            let root = ((b * b + four * c).sqrt() - b) / two;
            let s = math::sign(mu);
            [position + s * root * root, z1 - dt * lambda0 * l * s]
        };
        if !next.iter().all(|x| x.is_finite()) {
            return self.held(Status::NON_FINITE);
        }
        self.state.z = next;
        self.estimate()
    }

    fn held(&self, status: Status) -> Estimate<T, 2> {
        Estimate { status, ..self.estimate() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::{PI, TAU};

    const DT: f64 = 1e-3;

    /// xorshift64*: a small deterministic generator for noise tests.
    struct Noise(u64);
    impl Noise {
        /// Uniform in [-1, 1).
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            let bits = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11;
            bits as f64 / (1u64 << 52) as f64 - 1.0
        }
    }

    /// Encoder quantization of the paper's rig: 4000 counts per revolution.
    fn quantize(angle: f64) -> f64 {
        let q = TAU / 4000.0;
        libm::floor(angle / q) * q
    }

    // Low-pass differentiator -----------------------------------------------

    fn low_pass(fc: f64) -> LowPassDifferentiator<f64> {
        LowPassDifferentiator::new(LowPassConfig { cutoff_hz: fc })
    }

    #[test]
    fn low_pass_alpha_is_the_exact_discretization() {
        let d = low_pass(50.0);
        let alpha = d.alpha(DT);
        assert!((alpha - (1.0 - libm::exp(-TAU * 50.0 * DT))).abs() < 1e-15);
        assert!((alpha - 0.269_597_308_951_354).abs() < 1e-12);
        assert_eq!(low_pass(f64::INFINITY).alpha(DT), 1.0);
    }

    #[test]
    fn low_pass_follows_a_changing_sample_time() {
        // alpha is kept for the last dt; a new dt gets its own.
        let mut d = low_pass(50.0);
        d.reset(0.0);
        let (mut x, mut v) = (0.0, 0.0);
        for (k, dt) in [1e-3, 1e-3, 2e-3, 1e-3, 5e-4, 5e-4].into_iter().enumerate() {
            let next = x + 0.3 * (k as f64 + 1.0) * dt;
            let expected = v + d.alpha(dt) * ((next - x) / dt - v);
            let got = d.update(next, dt).velocity();
            assert_eq!(got.to_bits(), expected.to_bits(), "sample {k}");
            (x, v) = (next, got);
        }
    }

    #[test]
    fn low_pass_ramp_slope_is_exact() {
        let mut d = low_pass(50.0);
        d.reset(0.3);
        let mut est = d.estimate();
        for k in 1..=300 {
            est = d.update(0.3 + 2.5 * k as f64 * DT, DT);
            assert!(est.status.is_empty());
        }
        // (1 - alpha)^300 = 1e-41: only rounding of the difference is left.
        assert!((est.velocity() - 2.5).abs() < 1e-10, "{}", est.velocity());
    }

    #[test]
    fn low_pass_sine_matches_discrete_frequency_response() {
        // x = sin(w t), f = 1 Hz, fc = 50 Hz, dt = 1 ms.
        let (f, fc) = (1.0, 50.0);
        let w = TAU * f;
        let mut d = low_pass(fc);
        d.reset(0.0);
        let alpha = d.alpha(DT);
        // H(z) = (1 - z^-1)/dt * alpha / (1 - (1 - alpha) z^-1) at z = e^{j w dt}.
        let (c, s) = (libm::cos(w * DT), libm::sin(w * DT));
        let (num_re, num_im) = ((1.0 - c) / DT, s / DT);
        let (den_re, den_im) = (1.0 - (1.0 - alpha) * c, (1.0 - alpha) * s);
        let den2 = den_re * den_re + den_im * den_im;
        let h_re = alpha * (num_re * den_re + num_im * den_im) / den2;
        let h_im = alpha * (num_im * den_re - num_re * den_im) / den2;
        let gain = libm::sqrt(h_re * h_re + h_im * h_im);
        let phase = libm::atan2(h_im, h_re);
        let mut worst_vs_response = 0.0f64;
        let mut worst_vs_truth = 0.0f64;
        for k in 1..=3000 {
            let t = k as f64 * DT;
            let v = d.update(libm::sin(w * t), DT).velocity();
            if t > 0.5 {
                let predicted = gain * libm::sin(w * t + phase);
                worst_vs_response = worst_vs_response.max((v - predicted).abs());
                worst_vs_truth = worst_vs_truth.max((v - w * libm::cos(w * t)).abs());
            }
        }
        assert!(worst_vs_response < 1e-9, "{worst_vs_response}");
        // Lag behind the true derivative cos(w t): the closed form of the
        // doc comment, and its low-frequency delay tau (1 + a^2/12).
        let lag = PI / 2.0 - phase;
        let beta = 1.0 - alpha;
        let expected = w * DT / 2.0 + libm::atan(beta * s / (1.0 - beta * c));
        assert!((lag - expected).abs() < 1e-12, "lag {lag} vs {expected}");
        let a = TAU * fc * DT;
        let tau = 1.0 / (TAU * fc);
        // (they differ by 0.47 us at 1 Hz, the atan's cubic term).
        assert!((lag / w - tau * (1.0 + a * a / 12.0)).abs() < 1e-6);
        assert!((lag / w - 3.209e-3).abs() < 0.001e-3, "{}", lag / w);
        // Gain 0.99980 w; the error against the true velocity is dominated by
        // the lag: about w * lag = 0.1267 rad/s on a 6.283 rad/s amplitude.
        assert!((gain / w - 0.9998).abs() < 1e-5, "{}", gain / w);
        assert!((worst_vs_truth - 0.1267).abs() < 1e-3, "{worst_vs_truth}");
    }

    #[test]
    fn low_pass_white_noise_attenuation() {
        // Raw backward difference of white noise of variance s^2 has
        // variance 2 s^2 / dt^2; after the low-pass it is
        // 2 s^2 / dt^2 * alpha^2 / (2 - alpha). For fc = 50 Hz: std ratio
        // alpha / sqrt(2 - alpha) = 0.1993.
        let mut d = low_pass(50.0);
        d.reset(0.0);
        let alpha = d.alpha(DT);
        let mut noise = Noise(0x1234_5678_9abc_def1);
        let amplitude = 1e-3; // uniform in [-a, a): variance a^2 / 3
        let (mut sum2_raw, mut sum2_filtered) = (0.0, 0.0);
        let mut previous = 0.0;
        let samples = 200_000;
        for _ in 0..samples {
            let x = amplitude * noise.next();
            let v = d.update(x, DT).velocity();
            let raw = (x - previous) / DT;
            previous = x;
            sum2_raw += raw * raw;
            sum2_filtered += v * v;
        }
        let ratio = libm::sqrt(sum2_filtered / sum2_raw);
        let expected = alpha / libm::sqrt(2.0 - alpha);
        assert!((expected - 0.2049).abs() < 1e-4, "{expected}");
        assert!((ratio - expected).abs() < 0.01 * expected, "{ratio} vs {expected}");
        let raw_std = libm::sqrt(sum2_raw / samples as f64);
        let theory_raw = libm::sqrt(2.0 / 3.0) * amplitude / DT;
        assert!((raw_std - theory_raw).abs() < 0.01 * theory_raw);
    }

    #[test]
    fn low_pass_non_finite_and_priming() {
        let mut d = low_pass(50.0);
        let first = d.update(1.0, DT);
        assert_eq!(first.status, Status::ESTIMATOR_RESET);
        assert_eq!(first.derivatives, [1.0, 0.0]);
        let good = d.update(1.001, DT);
        assert!(good.status.is_empty());
        for (x, dt) in [(f64::NAN, DT), (f64::INFINITY, DT), (1.002, 0.0), (1.002, f64::NAN)] {
            let held = d.update(x, dt);
            assert_eq!(held.status, Status::NON_FINITE);
            assert_eq!(held.derivatives, good.derivatives);
        }
        let mut bad = low_pass(f64::NAN);
        assert_eq!(bad.update(1.0, DT).status, Status::NON_FINITE);
        let mut negative = low_pass(-1.0);
        assert_eq!(negative.update(1.0, DT).status, Status::NON_FINITE);
    }

    // Levant ------------------------------------------------------------------

    /// Runs `samples` of `signal` through an estimator and returns the worst
    /// error of each estimate after `settle` seconds.
    fn worst_errors<const N: usize>(
        mut update: impl FnMut(f64) -> Estimate<f64, N>,
        signal: impl Fn(f64) -> f64,
        truth: impl Fn(f64) -> [f64; N],
        seconds: f64,
        settle: f64,
    ) -> [f64; N] {
        let mut worst = [0.0; N];
        let samples = (seconds / DT) as usize;
        for k in 1..=samples {
            let t = k as f64 * DT;
            let est = update(signal(t));
            assert!(est.status.is_empty(), "t = {t}: {}", est.status);
            if t > settle {
                for (w, (z, x)) in worst.iter_mut().zip(est.derivatives.iter().zip(truth(t))) {
                    *w = w.max((z - x).abs());
                }
            }
        }
        worst
    }

    fn sine_truth<const N: usize>(w: f64) -> impl Fn(f64) -> [f64; N] {
        move |t| core::array::from_fn(|i| w.powi(i as i32) * libm::sin(w * t + i as f64 * PI / 2.0))
    }

    #[test]
    fn standard_gains_are_in_equation_order() {
        assert_eq!(LevantConfig::<f64, 2>::new(1.0).gains, [1.5, 1.1]);
        assert_eq!(LevantConfig::<f64, 3>::new(1.0).gains, [2.0, 1.5, 1.1]);
        assert_eq!(LevantConfig::<f64, 4>::new(1.0).gains, [3.0, 2.0, 1.5, 1.1]);
    }

    #[test]
    fn levant_ramp() {
        // f = 0.5 + 2 t, L = 10, 5 s to settle, then 5 s measured.
        // Measured worst errors: N = 2: [5.6e-6, 9.0e-3];
        // N = 3: [1.1e-8, 2.2e-5, 1.1e-2]; N = 4: [8.5e-11, 1.4e-7, 8.6e-5, 2.2e-2].
        let ramp = |t: f64| 0.5 + 2.0 * t;
        let l = 10.0;
        let mut d2 = Levant::<f64, 2>::new(LevantConfig::new(l));
        d2.reset(ramp(0.0));
        let w2 = worst_errors(|x| d2.update(x, DT), ramp, |t| [ramp(t), 2.0], 10.0, 5.0);
        // The velocity chatters within lambda_0 L dt = 0.011.
        assert!(w2[1] < 1.1 * l * DT, "{w2:?}");
        assert!(w2[0] < 1e-5, "{w2:?}");

        let mut d3 = Levant::<f64, 3>::new(LevantConfig::new(l));
        d3.reset(ramp(0.0));
        let w3 = worst_errors(|x| d3.update(x, DT), ramp, |t| [ramp(t), 2.0, 0.0], 10.0, 5.0);
        assert!(w3[1] < 5e-5 && w3[2] < 1.1 * l * DT * 1.5, "{w3:?}");

        let mut d4 = Levant::<f64, 4>::new(LevantConfig::new(l));
        d4.reset(ramp(0.0));
        let w4 = worst_errors(|x| d4.update(x, DT), ramp, |t| [ramp(t), 2.0, 0.0, 0.0], 10.0, 5.0);
        assert!(w4[1] < 1e-6 && w4[2] < 2e-4 && w4[3] < 0.03, "{w4:?}");
    }

    #[test]
    fn implicit_levant_ramp_slope_is_exact() {
        let ramp = |t: f64| 0.5 + 2.0 * t;
        let mut d = ImplicitLevant::new(LevantConfig::new(10.0));
        d.reset(ramp(0.0));
        let w = worst_errors(|x| d.update(x, DT), ramp, |t| [ramp(t), 2.0], 10.0, 5.0);
        assert!(w[0] < 1e-12 && w[1] < 1e-9, "{w:?}");
    }

    #[test]
    fn levant_tracks_a_sine() {
        // f = sin(2 pi t): |f^(N)| <= w^N, and L = 2 w^N.
        // Measured worst errors after 1 s (of 4 s):
        //   N = 2: velocity 0.143 rad/s (2.3 % of w = 6.28);
        //   N = 3: [5.9e-7, 1.45e-3, 1.29] (accel. amplitude 39.5);
        //   N = 4: [2.7e-8, 5.0e-5, 3.9e-2, 14.1] (jerk amplitude 248);
        //   implicit N = 2: velocity 0.0197 rad/s (0.31 %).
        let w = TAU;
        let sine = |t: f64| libm::sin(w * t);

        let mut d2 = Levant::<f64, 2>::new(LevantConfig::new(2.0 * w * w));
        d2.reset(0.0);
        let e2 = worst_errors(|x| d2.update(x, DT), sine, sine_truth::<2>(w), 4.0, 1.0);
        assert!(e2[0] < 5e-5 && e2[1] < 0.15, "{e2:?}");

        let mut d3 = Levant::<f64, 3>::new(LevantConfig::new(2.0 * w.powi(3)));
        d3.reset(0.0);
        let e3 = worst_errors(|x| d3.update(x, DT), sine, sine_truth::<3>(w), 4.0, 1.0);
        assert!(e3[1] < 2e-3 && e3[2] < 1.4, "{e3:?}");

        let mut d4 = Levant::<f64, 4>::new(LevantConfig::new(2.0 * w.powi(4)));
        d4.reset(0.0);
        let e4 = worst_errors(|x| d4.update(x, DT), sine, sine_truth::<4>(w), 4.0, 1.0);
        assert!(e4[1] < 1e-4 && e4[2] < 0.05 && e4[3] < 15.0, "{e4:?}");

        let mut di = ImplicitLevant::new(LevantConfig::new(2.0 * w * w));
        di.reset(0.0);
        let ei = worst_errors(|x| di.update(x, DT), sine, sine_truth::<2>(w), 4.0, 1.0);
        assert!(ei[0] < 1e-12 && ei[1] < 0.02, "{ei:?}");
    }

    #[test]
    fn quantized_encoder_velocity_errors() {
        // The paper's situation: 4000 counts/rev (1.57 mrad steps), 1 ms.
        // f = sin(2 pi t) rad. Measured worst / rms velocity error after 1 s:
        //   low-pass fc = 50 Hz:        0.449 / 0.156 rad/s
        //   Levant N = 2, L = 2 w^2:    0.396 / 0.141 rad/s
        //   implicit,     L = 2 w^2:    0.409 / 0.145 rad/s
        // (the raw backward difference steps by 1.57 rad/s per count).
        let w = TAU;
        let signal = |t: f64| quantize(libm::sin(w * t));
        let truth = |t: f64| w * libm::cos(w * t);
        let measure = |update: &mut dyn FnMut(f64) -> Estimate<f64, 2>| {
            let (mut worst, mut sum2, mut n) = (0.0f64, 0.0, 0.0);
            for k in 1..=4000 {
                let t = k as f64 * DT;
                let v = update(signal(t)).velocity();
                if t > 1.0 {
                    let e = v - truth(t);
                    worst = worst.max(e.abs());
                    sum2 += e * e;
                    n += 1.0;
                }
            }
            (worst, libm::sqrt(sum2 / n))
        };
        let mut lp = low_pass(50.0);
        lp.reset(signal(0.0));
        let (worst, rms) = measure(&mut |x| lp.update(x, DT));
        assert!(worst < 0.46 && rms < 0.16, "{worst} {rms}");
        let mut lv = Levant::<f64, 2>::new(LevantConfig::new(2.0 * w * w));
        lv.reset(signal(0.0));
        let (worst, rms) = measure(&mut |x| lv.update(x, DT));
        assert!(worst < 0.41 && rms < 0.15, "{worst} {rms}");
        let mut li = ImplicitLevant::new(LevantConfig::new(2.0 * w * w));
        li.reset(signal(0.0));
        let (worst, rms) = measure(&mut |x| li.update(x, DT));
        assert!(worst < 0.42 && rms < 0.15, "{worst} {rms}");
    }

    #[test]
    fn levant_non_finite_and_priming() {
        let mut d = Levant::<f64, 3>::new(LevantConfig::new(10.0));
        assert_eq!(d.update(f64::NAN, DT).status, Status::NON_FINITE);
        let first = d.update(1.0, DT);
        assert_eq!(first.status, Status::ESTIMATOR_RESET);
        assert_eq!(first.derivatives, [1.0, 0.0, 0.0]);
        let good = d.update(1.001, DT);
        assert!(good.status.is_empty());
        for (x, dt) in [(f64::NAN, DT), (f64::NEG_INFINITY, DT), (1.0, -DT), (1.0, f64::INFINITY)] {
            let held = d.update(x, dt);
            assert_eq!(held.status, Status::NON_FINITE);
            assert_eq!(held.derivatives, good.derivatives);
        }

        let mut zero_l = Levant::<f64, 2>::new(LevantConfig::new(0.0));
        assert_eq!(zero_l.update(1.0, DT).status, Status::NON_FINITE);
        let mut implicit = ImplicitLevant::new(LevantConfig::new(f64::NAN));
        assert_eq!(implicit.update(1.0, DT).status, Status::NON_FINITE);
        let mut implicit = ImplicitLevant::new(LevantConfig::new(10.0));
        implicit.reset(0.0);
        assert_eq!(implicit.update(f64::NAN, DT).status, Status::NON_FINITE);
        assert_eq!(implicit.update(0.0, 0.0).status, Status::NON_FINITE);
    }

    #[test]
    fn f32_estimators_run() {
        let w = core::f32::consts::TAU;
        let dt = 1e-3f32;
        let mut lp = LowPassDifferentiator::new(LowPassConfig { cutoff_hz: 50.0f32 });
        let mut lv = Levant::<f32, 2>::new(LevantConfig::new(2.0 * w * w));
        let mut li = ImplicitLevant::new(LevantConfig::new(2.0 * w * w));
        lp.reset(0.0);
        lv.reset(0.0);
        li.reset(0.0);
        let (mut e_lp, mut e_lv, mut e_li) = (0.0f32, 0.0f32, 0.0f32);
        for k in 1..=3000 {
            let t = k as f32 * dt;
            let x = libm::sinf(w * t);
            let truth = w * libm::cosf(w * t);
            let (a, b, c) = (lp.update(x, dt), lv.update(x, dt), li.update(x, dt));
            if t > 1.0 {
                e_lp = e_lp.max((a.velocity() - truth).abs());
                e_lv = e_lv.max((b.velocity() - truth).abs());
                e_li = e_li.max((c.velocity() - truth).abs());
            }
        }
        // f32 sample rounding (6e-8 rad) becomes 6e-5 rad/s of difference noise.
        assert!(e_lp < 0.15 && e_lv < 0.16 && e_li < 0.03, "{e_lp} {e_lv} {e_li}");
    }
}
