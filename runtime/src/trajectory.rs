//! Rest-to-rest reference trajectories `y*(t)` and their time derivatives,
//! the "Bézier type" interpolation of the seed paper, Sec. II-A.
//!
//! A move from `y0` to `yf` over `[t0, tf]` is
//!
//! ```text
//! y*(t) = y0 + (yf - y0) * phi_r(s),    s = (t - t0) / (tf - t0) in [0, 1]
//! phi_r(s) = s^(r+1) * sum_{k=0}^{r} C(r+k, k) (1 - s)^k
//! ```
//!
//! `phi_r` is the polynomial of degree `2r + 1` with `phi_r(0) = 0`,
//! `phi_r(1) = 1` and `phi_r^(k)(0) = phi_r^(k)(1) = 0` for `k = 1..=r`.
//! For `r = 4` it is `126 s^5 - 420 s^6 + 540 s^7 - 315 s^8 + 70 s^9`
//! (the paper names the polynomial family but does not print it; that is the
//! `r = 4` member, checked by a test below). A controller of relative degree
//! `r` needs `y*, y*', ..., y*^(r)`, and `phi_r` makes exactly those
//! continuous across the start and the end of every move.
//!
//! Why it lives in the runtime: generated step functions take the reference
//! and its derivatives as an input array, and firmware needs to produce that
//! array on the target, without allocation.
//!
//! Invariant: every derivative is computed analytically, never by
//! differencing, and derivatives of order `1..=r` are *exactly* zero at both
//! ends of a move (each term of the formula used for them carries a factor
//! `s` and a factor `1 - s`), so joining a move to a constant hold is `C^r`
//! with no rounding residue.

use crate::{Real, Status};

/// The largest smoothness order `r` accepted, so derivatives up to order
/// `2 r + 1 = 21` can be asked for. The limit keeps every coefficient
/// (at most about `1e25` for `r = 10`) finite in `f32`.
pub const MAX_SMOOTHNESS: usize = 10;

/// The coefficient of `s^j` in `phi_r(s)`.
///
/// Non-zero only for `r + 1 <= j <= 2 r + 1`, where, with `m = j - r - 1`,
/// it is `(-1)^m C(r + m, m) C(2 r + 1, r - m)`. NaN for `r` above
/// [`MAX_SMOOTHNESS`]. For `r = 4`:
/// `126, -420, 540, -315, 70` for `s^5 ..= s^9`.
///
/// ```
/// use liectl_runtime::trajectory::basis_coefficient;
/// let c: Vec<f64> = (5..=9).map(|j| basis_coefficient(4, j)).collect();
/// assert_eq!(c, [126.0, -420.0, 540.0, -315.0, 70.0]);
/// ```
pub fn basis_coefficient(r: usize, j: usize) -> f64 {
    if r > MAX_SMOOTHNESS {
        return f64::NAN;
    }
    if j <= r || j > 2 * r + 1 {
        return 0.0;
    }
    let m = j - r - 1;
    let magnitude = binomial(r + m, m) * binomial(2 * r + 1, r - m);
    if m.is_multiple_of(2) { magnitude } else { -magnitude }
}

/// Writes `phi_r(s)` into `out[0]` and `d^k phi_r / ds^k (s)` into `out[k]`
/// for every `k < out.len()`. The polynomial is evaluated for any `s`, with
/// no clamping to `[0, 1]` (that is [`Segment::eval`]'s job). Orders above
/// `2 r + 1` are zero. For `r` above [`MAX_SMOOTHNESS`] every entry is NaN,
/// so the misuse shows instead of giving a silently different polynomial
/// ([`Profile::new`] refuses such `r`).
///
/// The value uses the form above, whose terms are all positive on `[0, 1]`.
/// Derivatives use `phi_r'(s) = c_r s^r (1 - s)^r` with
/// `c_r = (2r + 1)! / (r!)^2`, differentiated by Leibniz' rule:
///
/// ```text
/// phi_r^(m+1)(s) = c_r sum_i C(m, i) [r!/(r-i)!] s^(r-i)
///                                    (-1)^(m-i) [r!/(r-m+i)!] (1-s)^(r-m+i)
/// ```
///
/// over `max(0, m - r) <= i <= min(m, r)`. This avoids the cancellation of
/// the alternating monomial coefficients, which would cost `f32` about three
/// digits near `s = 1`.
pub fn basis<T: Real>(r: usize, s: T, out: &mut [T]) {
    if r > MAX_SMOOTHNESS {
        out.iter_mut().for_each(|y| *y = T::NAN);
        return;
    }
    let one_minus_s = T::ONE - s;
    let mut derivatives = out.iter_mut();

    if let Some(value) = derivatives.next() {
        // Horner in u = 1 - s: sum_{k=0}^{r} C(r+k, k) u^k.
        let mut sum = T::ZERO;
        for k in (0..=r).rev() {
            sum = sum * one_minus_s + T::from_f64(binomial(r + k, k));
        }
        *value = s.powi(exponent(r + 1)) * sum;
    }

    let c_r = (2 * r + 1) as f64 * binomial(2 * r, r);
    for (m, derivative) in derivatives.enumerate() {
        // derivative is phi^(m+1).
        let mut sum = T::ZERO;
        if m <= 2 * r {
            let i_min = m.saturating_sub(r);
            let i_max = m.min(r);
            for i in i_min..=i_max {
                let j = m - i;
                let coefficient = c_r * binomial(m, i) * falling(r, i) * falling(r, j);
                let signed = if j % 2 == 0 { coefficient } else { -coefficient };
                sum += T::from_f64(signed) * s.powi(exponent(r - i)) * one_minus_s.powi(exponent(r - j));
            }
        }
        *derivative = sum;
    }
}

/// One rest-to-rest move from `from` to `to`, starting at `t0` (s) and
/// lasting `duration` (s). Values are in the output's unit (rad for the
/// paper's `y = theta1 + theta2`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Segment<T> {
    /// Start time, s.
    pub t0: T,
    /// Length of the move, s. Zero makes the segment a step at `t0`.
    pub duration: T,
    /// Value held before the move.
    pub from: T,
    /// Value reached at `t0 + duration` and held afterwards.
    pub to: T,
}

impl<T: Real> Segment<T> {
    /// The time the move ends, `t0 + duration`.
    pub fn end(&self) -> T {
        self.t0 + self.duration
    }

    /// Writes `y*(t)` into `out[0]` and `y*^(k)(t)` into `out[k]` (unit per
    /// `s^k`), for `k < out.len()`.
    ///
    /// `t < t0`: `from`, derivatives zero. `t0 <= t < t0 + duration`:
    /// `y*^(k)(t) = (to - from) phi_r^(k)(s) / duration^k`, the chain rule
    /// for `s = (t - t0) / duration`. `t >= t0 + duration`: `to`, derivatives
    /// zero. A `duration` that is not positive (or NaN) makes a step at `t0`.
    /// Inside the move, `r` above [`MAX_SMOOTHNESS`] gives NaN (see [`basis`]).
    pub fn eval(&self, r: usize, t: T, out: &mut [T]) {
        let inside = self.duration > T::ZERO && t >= self.t0 && t < self.end();
        if !inside {
            // Before the start (or a NaN t): `from`. After the end, or at and
            // after the start of a step: `to`.
            hold(if t >= self.t0 { self.to } else { self.from }, out);
            return;
        }
        let inv_duration = T::ONE / self.duration;
        let s = (t - self.t0) * inv_duration;
        basis(r, s, out);
        let span = self.to - self.from;
        let mut scale = span;
        for (k, y) in out.iter_mut().enumerate() {
            if k == 0 {
                *y = self.from + span * *y;
            } else {
                scale *= inv_duration;
                *y *= scale;
            }
        }
    }
}

/// Why [`Profile::push`] refused a segment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProfileError {
    /// The profile already holds `N` segments.
    Full,
    /// A field of the segment is NaN or infinite.
    NotFinite,
    /// The duration is negative.
    NegativeDuration,
    /// The segment starts before the previous one ends.
    Overlap,
    /// `from` differs from the value held at that point (the previous
    /// segment's `to`, or the profile's start), which would be a jump.
    Jump,
    /// The smoothness order is above [`MAX_SMOOTHNESS`].
    SmoothnessTooHigh,
}

/// Up to `N` rest-to-rest moves in a row, with constant holds before,
/// between and after them, all of smoothness order `r`.
///
/// ```
/// use liectl_runtime::trajectory::Profile;
/// use core::f64::consts::FRAC_PI_2;
///
/// // The paper's reference (Sec. IV-B): 0 -> pi/2 at t = 2 s over 0.6 s,
/// // back to 0 at t = 10 s over 0.6 s.
/// let mut y_ref = Profile::<f64, 2>::new(4, 0.0).unwrap();
/// y_ref.push_move(2.0, 0.6, FRAC_PI_2).unwrap();
/// y_ref.push_move(10.0, 0.6, 0.0).unwrap();
/// let (y, status) = y_ref.eval_array::<5>(2.3);
/// assert!(status.is_empty());
/// assert!((y[0] - FRAC_PI_2 / 2.0).abs() < 1e-12); // phi(1/2) = 1/2
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Profile<T, const N: usize> {
    smoothness: usize,
    start: T,
    segments: [Segment<T>; N],
    len: usize,
}

impl<T: Real, const N: usize> Profile<T, N> {
    /// An empty profile that holds `start`, with moves of smoothness
    /// order `smoothness` (`r`: derivatives `1..=r` vanish at the ends).
    pub fn new(smoothness: usize, start: T) -> Result<Self, ProfileError> {
        if smoothness > MAX_SMOOTHNESS {
            return Err(ProfileError::SmoothnessTooHigh);
        }
        if !start.is_finite() {
            return Err(ProfileError::NotFinite);
        }
        Ok(Profile { smoothness, start, segments: [Segment::default(); N], len: 0 })
    }

    /// The smoothness order `r`.
    pub fn smoothness(&self) -> usize {
        self.smoothness
    }

    /// The segments pushed so far, in time order.
    pub fn segments(&self) -> &[Segment<T>] {
        self.segments.get(..self.len).unwrap_or(&[])
    }

    /// The value held after the last segment (the start if there is none).
    pub fn final_value(&self) -> T {
        self.segments().last().map_or(self.start, |segment| segment.to)
    }

    /// The time the last segment ends (`None` if there is none).
    pub fn end_time(&self) -> Option<T> {
        self.segments().last().map(Segment::end)
    }

    /// Appends a segment. It must start no earlier than the previous one
    /// ends and begin at the value held there.
    pub fn push(&mut self, segment: Segment<T>) -> Result<(), ProfileError> {
        let Segment { t0, duration, from, to } = segment;
        if !(t0.is_finite() && duration.is_finite() && from.is_finite() && to.is_finite()) {
            return Err(ProfileError::NotFinite);
        }
        if duration < T::ZERO {
            return Err(ProfileError::NegativeDuration);
        }
        if let Some(end) = self.end_time()
            && t0 < end
        {
            return Err(ProfileError::Overlap);
        }
        // Exact comparison on purpose: a hold followed by a move must be
        // continuous, and push_move makes it so by construction.
        if from != self.final_value() {
            return Err(ProfileError::Jump);
        }
        let slot = self.segments.get_mut(self.len).ok_or(ProfileError::Full)?;
        *slot = segment;
        self.len += 1;
        Ok(())
    }

    /// Appends a move from the value currently held to `to`.
    pub fn push_move(&mut self, t0: T, duration: T, to: T) -> Result<(), ProfileError> {
        self.push(Segment { t0, duration, from: self.final_value(), to })
    }

    /// Writes `y*(t)` and its derivatives into `out` (see [`Segment::eval`]).
    ///
    /// A non-finite `t` returns [`Status::NON_FINITE`]; then `out` holds the
    /// start value (final value for `t = +inf`) with zero derivatives.
    pub fn eval(&self, t: T, out: &mut [T]) -> Status {
        if !t.is_finite() {
            let held = if t > T::ZERO { self.final_value() } else { self.start };
            hold(held, out);
            return Status::NON_FINITE;
        }
        // The active segment is the last one that has started; a segment
        // holds its `to` after it ends, up to the next one's start.
        let active = self.segments().iter().take_while(|segment| t >= segment.t0).last();
        match active {
            Some(segment) => segment.eval(self.smoothness, t, out),
            None => hold(self.start, out),
        }
        Status::empty()
    }

    /// [`Profile::eval`] into an array: `[y*, y*', ..., y*^(D-1)]`.
    pub fn eval_array<const D: usize>(&self, t: T) -> ([T; D], Status) {
        let mut out = [T::ZERO; D];
        let status = self.eval(t, &mut out);
        (out, status)
    }
}

/// A constant `value` with zero derivatives.
fn hold<T: Real>(value: T, out: &mut [T]) {
    for (k, y) in out.iter_mut().enumerate() {
        *y = if k == 0 { value } else { T::ZERO };
    }
}

/// `C(n, k)` in `f64` (exact for the sizes used here).
fn binomial(n: usize, k: usize) -> f64 {
    if k > n {
        return 0.0;
    }
    let k = k.min(n - k);
    let mut c = 1.0;
    for i in 0..k {
        // c * (n - i) / (i + 1) is an integer at every step.
        c = c * (n - i) as f64 / (i + 1) as f64;
    }
    c
}

/// The falling factorial `n! / (n - k)!`.
fn falling(n: usize, k: usize) -> f64 {
    (0..k).map(|i| n.saturating_sub(i) as f64).product()
}

/// An exponent for `powi`; the values here are at most `2 MAX_SMOOTHNESS + 2`.
fn exponent(n: usize) -> i32 {
    i32::try_from(n).unwrap_or(i32::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::{FRAC_PI_2, FRAC_PI_4};

    fn paper_profile() -> Profile<f64, 2> {
        let mut p = Profile::new(4, 0.0).unwrap();
        p.push_move(2.0, 0.6, FRAC_PI_2).unwrap();
        p.push_move(10.0, 0.6, 0.0).unwrap();
        p
    }

    /// phi_r from its monomial coefficients, for comparison.
    fn monomial(r: usize, s: f64) -> f64 {
        (0..=2 * r + 1).map(|j| basis_coefficient(r, j) * s.powi(j as i32)).sum()
    }

    #[test]
    fn r4_coefficients_are_the_degree_9_polynomial() {
        let c: [f64; 10] = core::array::from_fn(|j| basis_coefficient(4, j));
        assert_eq!(c, [0., 0., 0., 0., 0., 126., -420., 540., -315., 70.]);
        assert_eq!(basis_coefficient(4, 10), 0.0);
    }

    #[test]
    fn closed_form_matches_monomial_form() {
        for r in 0..=MAX_SMOOTHNESS {
            let sum: f64 = (0..=2 * r + 1).map(|j| basis_coefficient(r, j)).sum();
            assert_eq!(sum, 1.0, "r = {r}");
            for i in 0..=20 {
                let s = i as f64 / 20.0;
                let mut out = [0.0; 1];
                basis(r, s, &mut out);
                // The monomial form loses digits to cancellation: its
                // rounding error is bounded by a few ulps of sum |a_j| s^j.
                let magnitude: f64 = (0..=2 * r + 1).map(|j| basis_coefficient(r, j).abs() * s.powi(j as i32)).sum();
                let tol = 8.0 * f64::EPSILON * (1.0 + magnitude);
                assert!((out[0] - monomial(r, s)).abs() < tol, "r = {r}, s = {s}");
            }
        }
    }

    #[test]
    fn end_derivatives_vanish_up_to_order_r() {
        for r in 0..=MAX_SMOOTHNESS {
            let mut at0 = [1.0; 2 * MAX_SMOOTHNESS + 3];
            let mut at1 = [1.0; 2 * MAX_SMOOTHNESS + 3];
            basis(r, 0.0, &mut at0);
            basis(r, 1.0, &mut at1);
            assert_eq!(at0[0], 0.0);
            assert!((at1[0] - 1.0).abs() < 1e-12);
            for k in 1..=r {
                assert!(at0[k].abs() < 1e-12, "r = {r}, k = {k}: {}", at0[k]);
                assert!(at1[k].abs() < 1e-12, "r = {r}, k = {k}: {}", at1[k]);
            }
            // Order r + 1 is the first that jumps at the ends (it is what the
            // smoothness order buys), and orders above 2r + 1 are zero.
            assert!(at0[r + 1].abs() >= 1.0, "r = {r}");
            assert!(at1[r + 1].abs() >= 1.0, "r = {r}");
            assert_eq!(at0[2 * r + 2], 0.0);
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let segment = Segment { t0: 2.0, duration: 0.6, from: 0.0, to: FRAC_PI_2 };
        let r = 6;
        let h = 1e-5;
        for i in 1..20 {
            let t = 2.0 + 0.6 * i as f64 / 20.0;
            let mut mid = [0.0; 9];
            let mut plus = [0.0; 9];
            let mut minus = [0.0; 9];
            segment.eval(r, t, &mut mid);
            segment.eval(r, t + h, &mut plus);
            segment.eval(r, t - h, &mut minus);
            for k in 0..8 {
                let central = (plus[k] - minus[k]) / (2.0 * h);
                // Truncation error h^2/6 * y^(k+3); scale by the size of the
                // derivatives involved.
                let scale = 1.0 + mid[k + 1].abs() + mid[k].abs() / 0.6;
                let err = (central - mid[k + 1]).abs() / scale;
                assert!(err < 1e-6, "t = {t}, k = {k}: {central} vs {}", mid[k + 1]);
            }
        }
    }

    #[test]
    fn paper_profile_values() {
        let p = paper_profile();
        let at = |t: f64| p.eval_array::<5>(t).0;
        assert_eq!(at(0.0), [0.0; 5]);
        assert_eq!(at(1.999), [0.0; 5]);
        assert!((at(2.3)[0] - FRAC_PI_4).abs() < 1e-12);
        assert_eq!(at(2.6), [FRAC_PI_2, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(at(5.0), [FRAC_PI_2, 0.0, 0.0, 0.0, 0.0]);
        assert!((at(10.3)[0] - FRAC_PI_4).abs() < 1e-12);
        assert_eq!(at(18.0), [0.0; 5]);
        // Peak speed at mid-move: (pi/2) / 0.6 * c_4 / 4^4, c_4 = 9!/(4!)^2 = 630.
        let peak = FRAC_PI_2 / 0.6 * 630.0 / 256.0;
        assert!((at(2.3)[1] - peak).abs() < 1e-12, "{}", at(2.3)[1]);
        assert!((at(10.3)[1] + peak).abs() < 1e-12);
        // phi is symmetric about s = 1/2, so even derivatives vanish there.
        assert!(at(2.3)[2].abs() < 1e-9);
        assert!(at(2.3)[4].abs() < 1e-6);
    }

    #[test]
    fn joins_are_continuous_up_to_order_r() {
        // Two moves back to back (no hold between) and a hold before each.
        let r = 5;
        let mut p = Profile::<f64, 3>::new(r, 1.0).unwrap();
        p.push_move(1.0, 0.5, 2.0).unwrap();
        p.push_move(1.5, 0.25, -1.0).unwrap();
        p.push_move(3.0, 1.0, 0.0).unwrap();
        let eps = 1e-8;
        for join in [1.0, 1.5, 1.75, 3.0, 4.0] {
            let (left, _) = p.eval_array::<7>(join - eps);
            let (right, _) = p.eval_array::<7>(join + eps);
            for k in 0..=r {
                // A continuous y^(k) moves by at most about 2 eps |y^(k+1)|
                // across the window; a jump of y^(k) would be of order
                // |y^(k+1)| * duration, six orders of magnitude more.
                let slope = left[k + 1].abs().max(right[k + 1].abs());
                let tol = 4.0 * eps * slope + 1e-9 * (1.0 + left[k].abs());
                assert!((left[k] - right[k]).abs() < tol, "t = {join}, k = {k}");
            }
            // Order r + 1 does jump: that is the smoothness order's limit.
            assert!((left[r + 1] - right[r + 1]).abs() > 1.0, "t = {join}");
        }
    }

    #[test]
    fn f32_profile_tracks_f64() {
        let mut p32 = Profile::<f32, 2>::new(4, 0.0).unwrap();
        p32.push_move(2.0, 0.6, core::f32::consts::FRAC_PI_2).unwrap();
        p32.push_move(10.0, 0.6, 0.0).unwrap();
        let p64 = paper_profile();
        // Largest |y*^(k)| over a move, from the f64 closed form.
        let mut largest = [0.0f64; 5];
        for i in 0..=600 {
            let (b, _) = p64.eval_array::<5>(2.0 + 0.001 * i as f64);
            for k in 0..5 {
                largest[k] = largest[k].max(b[k].abs());
            }
        }
        let mut worst = [0.0f64; 5];
        for i in 0..=600 {
            let t = (2.0 + 0.001 * i as f64) as f32;
            let (a, _) = p32.eval_array::<5>(t);
            // Compare at the same (f32-rounded) instant.
            let (b, _) = p64.eval_array::<5>(t as f64);
            for k in 0..5 {
                worst[k] = worst[k].max(((a[k] as f64) - b[k]).abs() / largest[k]);
            }
        }
        // Measured: 1.9e-7, 3.9e-7, 6.2e-7, 7.2e-7, 3.9e-6 of the peak for
        // orders 0..=4.
        for (k, w) in worst.iter().enumerate() {
            assert!(*w < 1e-5, "k = {k}: {w}");
        }
    }

    #[test]
    fn step_segment_and_non_finite_time() {
        let mut p = Profile::<f64, 1>::new(3, 0.0).unwrap();
        p.push_move(1.0, 0.0, 2.0).unwrap();
        assert_eq!(p.eval_array::<3>(0.5).0, [0.0, 0.0, 0.0]);
        assert_eq!(p.eval_array::<3>(1.0).0, [2.0, 0.0, 0.0]);
        let (y, status) = p.eval_array::<3>(f64::NAN);
        assert_eq!(y, [0.0, 0.0, 0.0]);
        assert_eq!(status, Status::NON_FINITE);
        let (y, status) = p.eval_array::<3>(f64::INFINITY);
        assert_eq!(y, [2.0, 0.0, 0.0]);
        assert_eq!(status, Status::NON_FINITE);
        // An empty output slice is fine.
        assert!(p.eval(0.5, &mut []).is_empty());
    }

    #[test]
    fn push_rejects_bad_segments() {
        let mut p = Profile::<f64, 2>::new(4, 0.0).unwrap();
        let seg = |t0, duration, from, to| Segment { t0, duration, from, to };
        assert_eq!(p.push(seg(0.0, 1.0, 1.0, 2.0)), Err(ProfileError::Jump));
        assert_eq!(p.push(seg(0.0, -1.0, 0.0, 2.0)), Err(ProfileError::NegativeDuration));
        assert_eq!(p.push(seg(f64::NAN, 1.0, 0.0, 2.0)), Err(ProfileError::NotFinite));
        p.push(seg(0.0, 1.0, 0.0, 2.0)).unwrap();
        assert_eq!(p.push(seg(0.5, 1.0, 2.0, 0.0)), Err(ProfileError::Overlap));
        p.push(seg(1.0, 1.0, 2.0, 0.0)).unwrap();
        assert_eq!(p.push(seg(3.0, 1.0, 0.0, 1.0)), Err(ProfileError::Full));
        assert_eq!(p.segments().len(), 2);
        assert_eq!(p.final_value(), 0.0);
        assert_eq!(p.end_time(), Some(2.0));
        assert_eq!(Profile::<f64, 1>::new(MAX_SMOOTHNESS + 1, 0.0).err(), Some(ProfileError::SmoothnessTooHigh));
    }

    #[test]
    fn smoothness_above_the_limit_is_visible() {
        assert!(basis_coefficient(MAX_SMOOTHNESS + 1, 12).is_nan());
        assert!(basis_coefficient(usize::MAX, 3).is_nan());
        let mut out = [0.0f32; 3];
        basis(MAX_SMOOTHNESS + 1, 0.5, &mut out);
        assert!(out.iter().all(|y| y.is_nan()));
    }

    #[test]
    fn zero_capacity_profile_holds_its_start() {
        let mut p = Profile::<f32, 0>::new(2, 3.0).unwrap();
        assert_eq!(p.push_move(0.0, 1.0, 1.0), Err(ProfileError::Full));
        assert_eq!(p.eval_array::<2>(5.0).0, [3.0, 0.0]);
    }
}
