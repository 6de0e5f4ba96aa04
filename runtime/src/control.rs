//! The model-independent half of every generated controller step: division by the
//! decoupling term, saturation, the super-twisting term, and integral states with
//! anti-windup. The generated half computes the model's quantities (L_f^k h, the sliding
//! variable, ...) as straight-line code and calls these, so the desktop interpreter, which
//! calls the same functions, computes exactly what the generated code does.
//!
//! Faults never panic: a non-finite quantity or a zero decoupling term gives the *safe
//! output* (0 clamped into the input's limits), sets a [`Status`] flag, and leaves the
//! controller's internal states untouched for that step.

use crate::real::{Real, math};
use crate::status::Status;

/// The interface every generated controller implements, so that targets (the simulator,
/// firmware loops) are generic over the controller.
pub trait Controller<T: Real, const STATES: usize, const INPUTS: usize, const REF_LEN: usize> {
    /// Back to the initial internal state (integrals and super-twisting state zero).
    fn reset(&mut self);
    /// One control sample: `x` the measured (or estimated) state, `reference` y*, y*', ...,
    /// y*^(r) of each output in turn, `dt` the sample time, s. Returns the input to apply.
    fn step(&mut self, x: &[T; STATES], reference: &[T; REF_LEN], dt: T) -> [T; INPUTS];
    /// What the last step reported.
    fn status(&self) -> Status;
    /// The last step's internal quantities, for logging.
    fn telemetry(&self) -> Telemetry<T>;
}

/// Internal quantities of the last step (those a kind does not have are 0).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Telemetry<T> {
    /// The sliding variable σ (super-twisting controllers).
    pub sigma: T,
    /// The integral state (∫e for IFL, ISTA and PID).
    pub integral: T,
    /// The super-twisting integral state ν (eq. 13's `y`, renamed to avoid the clash with
    /// the output).
    pub twisting: T,
    /// The input before saturation.
    pub unsaturated: T,
}

/// An input's limits; unlimited sides are infinite.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits<T> {
    pub lo: T,
    pub hi: T,
}

impl<T: Real> Limits<T> {
    pub fn none() -> Limits<T> {
        Limits { lo: -T::INFINITY, hi: T::INFINITY }
    }

    /// The safe output: 0, clamped into the limits.
    pub fn safe(self) -> T {
        T::ZERO.clamp(self.lo, self.hi)
    }
}

/// The result of one step's output stage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Output<T> {
    pub value: T,
    pub unsaturated: T,
    pub status: Status,
}

/// Whether every value is finite: the sum of every `v - v` (0 for a finite value, NaN
/// for NaN or an infinity) is 0, checked once, without a branch per value.
// `v - v` is the test itself, not a mistake.
#[allow(clippy::eq_op)]
pub fn all_finite<T: Real>(values: &[T]) -> bool {
    values.iter().fold(T::ZERO, |sum, &v| sum + (v - v)) == T::ZERO
}

/// The longest sample time a step accepts, in seconds: a longer `dt` is a clock fault
/// (a timestamp that jumped), not a sample.
pub const MAX_DT: f64 = 1e3;

/// What is wrong with a step's inputs: [`Status::NON_FINITE`] for a state or reference
/// entry that is NaN or infinite, [`Status::BAD_DT`] for a sample time outside
/// (0, [`MAX_DT`]]. Empty when the step may run.
pub fn input_faults<T: Real>(x: &[T], reference: &[T], dt: T) -> Status {
    let mut status = Status::empty();
    status.set_if(Status::NON_FINITE, !(all_finite(x) && all_finite(reference)));
    status.set_if(Status::BAD_DT, !(dt > T::ZERO && dt <= T::from_f64(MAX_DT)));
    status
}

/// The safe output, with `flag` set.
fn fault<T: Real>(limits: Limits<T>, flag: Status) -> Output<T> {
    let safe = limits.safe();
    Output { value: safe, unsaturated: safe, status: flag }
}

/// u = numerator / decoupling, saturated to `limits`.
///
/// A zero (or non-finite) decoupling term, or a non-finite quotient, is `SINGULAR` and
/// gives the safe output.
pub fn divide_and_saturate<T: Real>(numerator: T, decoupling: T, limits: Limits<T>) -> Output<T> {
    if !numerator.is_finite() || !decoupling.is_finite() {
        return fault(limits, Status::NON_FINITE);
    }
    if decoupling == T::ZERO {
        return fault(limits, Status::SINGULAR);
    }
    let u = numerator / decoupling;
    if !u.is_finite() {
        return fault(limits, Status::SINGULAR);
    }
    saturate(u, limits)
}

/// `u` clamped to `limits`, with `SATURATED` set if it was outside.
pub fn saturate<T: Real>(u: T, limits: Limits<T>) -> Output<T> {
    if !u.is_finite() {
        return fault(limits, Status::NON_FINITE);
    }
    let value = u.clamp(limits.lo, limits.hi);
    let mut status = Status::empty();
    status.set_if(Status::SATURATED, value != u);
    Output { value, unsaturated: u, status }
}

/// The super-twisting term -a sqrt(|σ|) sign(σ) + ν (eq. 13, inside the bracket).
pub fn twisting_term<T: Real>(sigma: T, a: T, nu: T) -> T {
    nu - a * math::sqrt(sigma.abs()) * math::sign(sigma)
}

/// Integrates `state' = rate` over `dt` (forward Euler), with the anti-windup rule of
/// every generated controller. `sensitivity` is d u / d state, so the increment moves the
/// unsaturated output by `sensitivity * rate * dt`:
/// - conditional integration: no increment that drives a saturated output further into
///   saturation;
/// - no increment while the output is beyond its limits by more than their span: nothing
///   the state did explains such a sample (an outlier measurement does);
/// - the state's own part of the output, `sensitivity * state`, is kept within the span,
///   what the input can use, so it unwinds within a few samples once the cause is gone.
pub fn integrate<T: Real>(state: &mut T, rate: T, dt: T, sensitivity: T, output: &Output<T>, limits: Limits<T>) {
    integrate_channels(state, rate, dt, [(sensitivity, output.unsaturated, limits)]);
}

/// [`integrate`] for a state that moves several inputs: `(d u_j / d state, u_j before
/// saturation, input j's limits)` for each input j.
fn integrate_channels<T: Real>(
    state: &mut T,
    rate: T,
    dt: T,
    channels: impl IntoIterator<Item = (T, T, Limits<T>)> + Clone,
) {
    let blocked = channels.clone().into_iter().any(|(sensitivity, u, limits)| {
        let push = sensitivity * rate;
        let span = limits.hi - limits.lo;
        let winding_up = (u > limits.hi && push > T::ZERO) || (u < limits.lo && push < T::ZERO);
        let far = sensitivity != T::ZERO && (u > limits.hi + span || u < limits.lo - span);
        winding_up || far
    });
    if blocked {
        return;
    }
    *state += rate * dt;
    for (sensitivity, _, limits) in channels {
        let span = limits.hi - limits.lo;
        if (sensitivity * *state).abs() > span {
            *state = math::sign(*state) * span / sensitivity.abs();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIMITS: Limits<f64> = Limits { lo: -24.0, hi: 24.0 };

    #[test]
    fn division_saturation_and_faults() {
        let out = divide_and_saturate(48.0, 4.0, LIMITS);
        assert_eq!((out.value, out.status), (12.0, Status::empty()));
        let out = divide_and_saturate(480.0, 4.0, LIMITS);
        assert_eq!((out.value, out.unsaturated), (24.0, 120.0));
        assert!(out.status.contains(Status::SATURATED));
        let out = divide_and_saturate(1.0, 0.0, LIMITS);
        assert_eq!((out.value, out.status), (0.0, Status::SINGULAR));
        let out = divide_and_saturate(f64::NAN, 2.0, LIMITS);
        assert_eq!((out.value, out.status), (0.0, Status::NON_FINITE));
        // The safe output respects one-sided limits that exclude 0.
        let out = divide_and_saturate(1.0, 0.0, Limits { lo: 1.0, hi: 5.0 });
        assert_eq!(out.value, 1.0);
    }

    #[test]
    fn a_reciprocal_divisor_multiplies_under_the_division_s_rules() {
        let by = |n: f64, d: f64| Divisor::By(d).apply_and_saturate(n, LIMITS);
        let times = |n: f64, r: f64| Divisor::Reciprocal(r).apply_and_saturate(n, LIMITS);
        assert_eq!(times(48.0, 0.25), by(48.0, 4.0));
        assert_eq!(times(480.0, 0.25), by(480.0, 4.0));
        // 1/0 (a zero divisor) is SINGULAR, 1/inf (an infinite one) and NaN are NON_FINITE.
        assert_eq!(times(1.0, f64::INFINITY).status, Status::SINGULAR);
        assert_eq!(times(1.0, 0.0).status, by(1.0, f64::INFINITY).status);
        assert_eq!(times(1.0, f64::NAN).status, Status::NON_FINITE);
        assert_eq!(times(f64::NAN, 0.5).status, Status::NON_FINITE);
        assert_eq!(times(1e300, 1e300).status, Status::SINGULAR);
        assert_eq!(Divisor::Reciprocal(0.25).share(-2.0), Divisor::By(4.0).share(-2.0));
    }

    #[test]
    fn a_closed_form_inverse_gives_the_solve_s_inputs() {
        let limits = [LIMITS; 2];
        let a = [[2.0, -0.5], [0.25, 1.5]];
        let b = crate::decoupling::invert(&a).unwrap();
        let n = [3.0, -4.0];
        let (solved, solved_inverse) = solve_and_saturate(n, Decoupling::Matrix(a), 1e-9, limits);
        let (given, given_inverse) = solve_and_saturate(n, Decoupling::Inverse(b.inverse), 1e-9, limits);
        assert_eq!(given_inverse, b.inverse);
        assert_eq!(solved_inverse, b.inverse);
        for j in 0..2 {
            assert!((given.value[j] - solved.value[j]).abs() < 1e-15, "{given:?} {solved:?}");
        }
        assert!((given.rcond / solved.rcond - 1.0).abs() < 1e-15 && given.status == Status::empty());
        // A singular or non-finite inverse, or one too ill-conditioned: the safe outputs.
        let (out, _) = solve_and_saturate(n, Decoupling::Inverse([[1.0, 2.0], [2.0, 4.0]]), 1e-9, limits);
        assert_eq!((out.value, out.status), ([0.0; 2], Status::SINGULAR));
        let (out, _) = solve_and_saturate(n, Decoupling::Inverse([[f64::NAN, 0.0], [0.0, 1.0]]), 1e-9, limits);
        assert_eq!((out.value, out.status), ([0.0; 2], Status::NON_FINITE));
        let (out, _) = solve_and_saturate(n, Decoupling::Inverse([[f64::INFINITY, 0.0], [0.0, 1.0]]), 1e-9, limits);
        assert_eq!((out.value, out.status), ([0.0; 2], Status::SINGULAR));
        let (out, _) =
            solve_and_saturate([f64::NAN, 0.0], Decoupling::Inverse([[f64::INFINITY, 0.0], [0.0, 1.0]]), 1e-9, limits);
        assert_eq!(out.status, Status::NON_FINITE);
        let (out, _) = solve_and_saturate(n, Decoupling::Inverse([[1.0, 1.0], [1.0, 1.0 + 1e-12]]), 1e-9, limits);
        assert_eq!(out.status, Status::SINGULAR);
        assert!(out.rcond > 0.0 && out.rcond < 1e-9);
    }

    #[test]
    fn twisting_term_is_odd_in_sigma() {
        assert_eq!(twisting_term(4.0, 3.0, 0.5), 0.5 - 6.0);
        assert_eq!(twisting_term(-4.0, 3.0, 0.5), 0.5 + 6.0);
        assert_eq!(twisting_term(0.0, 3.0, 0.5), 0.5);
    }

    #[test]
    fn integration_stops_only_when_winding_up() {
        let saturated_high = Output { value: 24.0, unsaturated: 30.0, status: Status::SATURATED };
        let mut w = 1.0;
        integrate(&mut w, 2.0, 0.1, 1.0, &saturated_high, LIMITS);
        assert_eq!(w, 1.0, "would push further up");
        integrate(&mut w, -2.0, 0.1, 1.0, &saturated_high, LIMITS);
        assert!((w - 0.8).abs() < 1e-15, "unwinds");
        // A negative sensitivity flips which direction winds up.
        integrate(&mut w, 2.0, 0.1, -1.0, &saturated_high, LIMITS);
        assert!((w - 1.0).abs() < 1e-15);
    }

    #[test]
    fn an_integral_holds_at_most_the_span_of_the_input() {
        // Far beyond the limits (more than their span of 48 past them): no sample taken in.
        let outlier = Output { value: 24.0, unsaturated: 1e300, status: Status::SATURATED };
        let mut w = 1.0;
        integrate(&mut w, -1e300, 1e-3, 1.0, &outlier, LIMITS);
        assert_eq!(w, 1.0);
        // Unsaturated, a large increment stops where the state's part of u is the span.
        let fine = Output { value: 0.0, unsaturated: 0.0, status: Status::empty() };
        integrate(&mut w, 1e6, 1e-3, 0.5, &fine, LIMITS);
        assert_eq!(w, 96.0, "0.5 * 96 = 48");
        integrate(&mut w, -1e9, 1e-3, 0.5, &fine, LIMITS);
        assert_eq!(w, -96.0);
        // Without limits, no bound.
        let open = Limits { lo: f64::NEG_INFINITY, hi: f64::INFINITY };
        integrate(&mut w, 1e9, 1e-3, 0.5, &fine, open);
        assert_eq!(w, 1e6 - 96.0);
    }

    #[test]
    fn sample_times_outside_their_range_are_flagged() {
        let ok = [0.0, 1.0];
        assert_eq!(input_faults(&ok, &ok, 1e-3), Status::empty());
        assert_eq!(input_faults(&ok, &ok, MAX_DT), Status::empty());
        for dt in [0.0, -1e-3, f64::NAN, f64::INFINITY, 1e9] {
            assert_eq!(input_faults(&ok, &ok, dt), Status::BAD_DT, "dt = {dt}");
        }
        assert_eq!(input_faults(&[f64::NAN], &ok, 0.0), Status::NON_FINITE | Status::BAD_DT);
    }
}

/// How a one-input step turns its numerator into u: by dividing by L_g L_f^(r-1) h, or,
/// where that is of the parameters alone, by multiplying by its reciprocal, which the
/// program computes once when the parameters are set.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Divisor<T> {
    By(T),
    Reciprocal(T),
}

impl<T: Real> Divisor<T> {
    /// u = numerator / d, saturated to `limits`: [`divide_and_saturate`], or the product
    /// with 1/d under the same rules (an infinite reciprocal is a zero d, `SINGULAR`; a
    /// zero one an infinite d, `NON_FINITE`).
    #[inline(always)]
    fn apply_and_saturate(self, numerator: T, limits: Limits<T>) -> Output<T> {
        match self {
            Divisor::By(d) => divide_and_saturate(numerator, d, limits),
            Divisor::Reciprocal(r) => {
                if !numerator.is_finite() || r.is_nan() || r == T::ZERO {
                    return fault(limits, Status::NON_FINITE);
                }
                let u = numerator * r;
                if !u.is_finite() {
                    return fault(limits, Status::SINGULAR);
                }
                saturate(u, limits)
            }
        }
    }

    /// `scale / d`: how u moves with a term that enters its numerator with weight `scale`.
    #[inline(always)]
    fn share(self, scale: T) -> T {
        match self {
            Divisor::By(d) => scale / d,
            Divisor::Reciprocal(r) => scale * r,
        }
    }
}

/// Whether an output stage reported a fault (then internal states must not move).
fn faulted<T>(out: &Output<T>) -> bool {
    out.status.intersects(Status::NON_FINITE.union(Status::SINGULAR))
}

/// The end of a feedback-linearizing step: u = (v - L_f^r h) / (L_g L_f^(r-1) h), given
/// `numerator` = v - L_f^r h. With an integral (IFL), `integral` is (∫e, c_0): ∫e moves by
/// e_0 dt, and u depends on it through -c_0 / (L_g L_f^(r-1) h).
fn finish_fl<T: Real>(
    numerator: T,
    decoupling: Divisor<T>,
    e0: T,
    integral: Option<(&mut T, T)>,
    dt: T,
    limits: Limits<T>,
) -> Output<T> {
    let out = decoupling.apply_and_saturate(numerator, limits);
    if let Some((w, c0)) = integral
        && !faulted(&out)
    {
        integrate(w, e0, dt, decoupling.share(-c0), &out, limits);
    }
    out
}

/// The super-twisting gains and states of one step.
#[derive(Debug)]
struct Twisting<'a, T> {
    /// `a` and `W` of eq. (13).
    a: T,
    w: T,
    /// ν, the twisting integral: ν' = -W sign(σ).
    nu: &'a mut T,
    /// With the integral surface (ISTA): (∫e, α_0), σ depending on ∫e through α_0.
    integral: Option<(&'a mut T, T)>,
}

/// The end of a super-twisting step: u = (numerator - a sqrt|σ| sign σ + ν) / (L_g
/// L_f^(r-1) h), where `numerator` is the equivalent control's (0 for the paper's literal
/// law (13)); then ν and ∫e advance by forward Euler, with anti-windup.
fn finish_sta<T: Real>(
    sigma: T,
    numerator: T,
    decoupling: Divisor<T>,
    e0: T,
    twisting: Twisting<'_, T>,
    dt: T,
    limits: Limits<T>,
) -> Output<T> {
    let term = twisting_term(sigma, twisting.a, *twisting.nu);
    let out = decoupling.apply_and_saturate(numerator + term, limits);
    if !faulted(&out) {
        let rate = -twisting.w * math::sign(sigma);
        integrate(twisting.nu, rate, dt, decoupling.share(T::ONE), &out, limits);
        if let Some((w, alpha0)) = twisting.integral {
            // u falls as σ rises (through -a sqrt|σ| sign σ), and σ rises with ∫e.
            integrate(w, e0, dt, decoupling.share(-alpha0), &out, limits);
        }
    }
    out
}

/// The end of a PID step: u = base - k_i ∫e, with `base` = -k_p e - k_d e'.
fn finish_pid<T: Real>(base: T, e: T, integral: &mut T, ki: T, dt: T, limits: Limits<T>) -> Output<T> {
    let out = saturate(base - ki * *integral, limits);
    if !faulted(&out) {
        integrate(integral, e, dt, -ki, &out, limits);
    }
    out
}

/// A controller's internal states, one of each per output (zero at `reset`); a kind uses
/// those it needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InternalStates<T, const M: usize> {
    /// ∫e_i (IFL, ISTA, PID).
    pub integral: [T; M],
    /// ν_i, the super-twisting integral states.
    pub twisting: [T; M],
}

impl<T: Real, const M: usize> Default for InternalStates<T, M> {
    fn default() -> Self {
        InternalStates { integral: [T::ZERO; M], twisting: [T::ZERO; M] }
    }
}

/// The telemetry of a step, per output i: σ_i, ∫e_i, ν_i and input i before saturation.
fn telemetry_all<T: Real, const M: usize>(
    sigma: [T; M],
    state: &InternalStates<T, M>,
    out: &Outputs<T, M>,
) -> [Telemetry<T>; M] {
    let mut t = [Telemetry { sigma: T::ZERO, integral: T::ZERO, twisting: T::ZERO, unsaturated: T::ZERO }; M];
    for (i, t) in t.iter_mut().enumerate() {
        *t = Telemetry {
            sigma: sigma[i],
            integral: state.integral[i],
            twisting: state.twisting[i],
            unsaturated: out.unsaturated[i],
        };
    }
    t
}

/// The result of one step's output stage: one value per input.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outputs<T, const M: usize> {
    pub value: [T; M],
    pub unsaturated: [T; M],
    pub status: Status,
    /// The reciprocal condition number of the decoupling matrix A(x) in the 1-norm
    /// (0 when it could not be inverted or nothing was computed).
    pub rcond: T,
}

/// Every input at its safe output, with `flag` set.
fn fault_all<T: Real, const M: usize>(limits: [Limits<T>; M], flag: Status) -> Outputs<T, M> {
    let safe = limits.map(Limits::safe);
    Outputs { value: safe, unsaturated: safe, status: flag, rcond: T::ZERO }
}

/// The decoupling matrix as a MIMO step computed it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Decoupling<T, const M: usize> {
    /// A(x), `[i][j]` = L_uj L_f^(r_i - 1) y_i: solved at every step.
    Matrix([[T; M]; M]),
    /// A(x)^-1, `[j][i]` = d u_j / d v_i, where the compiler found it in closed form
    /// (`liectl_dsl::inverse`): u = A^-1 n with no solve, the condition estimated from
    /// A^-1 itself.
    Inverse([[T; M]; M]),
    /// None: u = n (PID).
    Identity,
}

/// u = A^-1 numerator, each entry saturated to its input's limits, and A^-1 (for the
/// integral states' anti-windup). A non-finite numerator or matrix is `NON_FINITE`; a
/// matrix that cannot be inverted (an inverse that is singular), or whose reciprocal
/// condition number is below `min_rcond`, is `SINGULAR`: every input at its safe output.
#[inline(always)]
fn solve_and_saturate<T: Real, const M: usize>(
    numerator: [T; M],
    decoupling: Decoupling<T, M>,
    min_rcond: T,
    limits: [Limits<T>; M],
) -> (Outputs<T, M>, [[T; M]; M]) {
    let none = [[T::ZERO; M]; M];
    let entries = match decoupling {
        Decoupling::Matrix(entries) | Decoupling::Inverse(entries) => entries,
        Decoupling::Identity => core::array::from_fn(|i| core::array::from_fn(|j| T::from_f64(f64::from(i == j)))),
    };
    if !all_finite(&numerator) || !entries.iter().all(|row| all_finite(row)) {
        // An infinite entry of A^-1 (no NaN anywhere) is a singular A: a parameter that
        // zeroes a row of A (a stiffness set to 0) divides by 0 in A^-1's closed form.
        let unbounded = matches!(decoupling, Decoupling::Inverse(_))
            && all_finite(&numerator)
            && !entries.iter().flatten().any(|v| v.is_nan());
        return (fault_all(limits, if unbounded { Status::SINGULAR } else { Status::NON_FINITE }), none);
    }
    let inverse = match decoupling {
        Decoupling::Matrix(a) => crate::decoupling::invert(&a),
        Decoupling::Inverse(b) => {
            crate::decoupling::condition(&b).map(|rcond| crate::decoupling::Inverse { inverse: b, rcond })
        }
        Decoupling::Identity => Some(crate::decoupling::Inverse { inverse: entries, rcond: T::ONE }),
    };
    let Some(inverse) = inverse else {
        return (fault_all(limits, Status::SINGULAR), none);
    };
    if inverse.rcond.is_nan() || inverse.rcond < min_rcond {
        let mut out = fault_all(limits, Status::SINGULAR);
        out.rcond = inverse.rcond;
        return (out, none);
    }
    let u = crate::decoupling::apply(&inverse.inverse, &numerator);
    let mut out = Outputs { value: u, unsaturated: u, status: Status::empty(), rcond: inverse.rcond };
    for ((value, &u), &limit) in out.value.iter_mut().zip(&u).zip(&limits) {
        let o = saturate(u, limit);
        if o.status.contains(Status::NON_FINITE) {
            // An overflow in A^-1 n: as singular as a zero determinant.
            let mut out = fault_all(limits, Status::SINGULAR);
            out.rcond = inverse.rcond;
            return (out, none);
        }
        *value = o.value;
        out.status |= o.status;
    }
    (out, inverse.inverse)
}

/// Integrates each `state[i]' = rate[i]` over `dt` (forward Euler), with [`integrate`]'s
/// anti-windup rule over every input the state moves: `sensitivity[j][i]` is
/// d u_j / d state_i.
fn integrate_all<T: Real, const M: usize>(
    state: &mut [T; M],
    rate: [T; M],
    dt: T,
    sensitivity: &[[T; M]; M],
    output: &Outputs<T, M>,
    limits: &[Limits<T>; M],
) {
    for i in 0..M {
        let channels = (0..M).map(|j| (sensitivity[j][i], output.unsaturated[j], limits[j]));
        integrate_channels(&mut state[i], rate[i], dt, channels);
    }
}

/// `-c[i] * inverse[j][i]`: how u_j moves with the integral state of output i, whose gain
/// in v_i is -c_i.
fn scaled_columns<T: Real, const M: usize>(inverse: &[[T; M]; M], c: &[T; M]) -> [[T; M]; M] {
    let mut out = *inverse;
    for row in out.iter_mut() {
        for (v, &ci) in row.iter_mut().zip(c) {
            *v = -ci * *v;
        }
    }
    out
}

/// The end of a MIMO feedback-linearizing step: u = A(x)^-1 (v - b(x)), given
/// `numerator[i]` = v_i - L_f^(r_i) h_i and A(x) or its inverse (`decoupling`). With integrals (IFL),
/// `integral` is (∫e, c_0 per output): ∫e_i moves by e_0i dt, unless that winds up a
/// saturated input.
#[inline(always)]
fn finish_fl_mimo<T: Real, const M: usize>(
    numerator: [T; M],
    decoupling: Decoupling<T, M>,
    e0: [T; M],
    integral: Option<(&mut [T; M], [T; M])>,
    min_rcond: T,
    dt: T,
    limits: [Limits<T>; M],
) -> Outputs<T, M> {
    let (out, inverse) = solve_and_saturate(numerator, decoupling, min_rcond, limits);
    if let Some((w, c0)) = integral
        && !out.status.intersects(Status::NON_FINITE.union(Status::SINGULAR))
    {
        integrate_all(w, e0, dt, &scaled_columns(&inverse, &c0), &out, &limits);
    }
    out
}

/// The super-twisting gains and states of a MIMO step, one entry per output.
#[derive(Debug)]
struct TwistingAll<'a, T, const M: usize> {
    a: [T; M],
    w: [T; M],
    /// ν_i' = -W_i sign(σ_i).
    nu: &'a mut [T; M],
    /// With integral surfaces (ISTA): (∫e, α_0 per output).
    integral: Option<(&'a mut [T; M], [T; M])>,
}

/// The end of a MIMO super-twisting step: u = A(x)^-1 w with
/// w_i = numerator_i - a_i sqrt|σ_i| sign σ_i + ν_i, `numerator` the equivalent control's
/// (0 for the literal law (13)); then every ν_i and ∫e_i advance by forward Euler, with
/// anti-windup.
// The twisting gains and states are one argument; the rest are the law's own inputs.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn finish_sta_mimo<T: Real, const M: usize>(
    sigma: [T; M],
    numerator: [T; M],
    decoupling: Decoupling<T, M>,
    e0: [T; M],
    twisting: TwistingAll<'_, T, M>,
    min_rcond: T,
    dt: T,
    limits: [Limits<T>; M],
) -> Outputs<T, M> {
    let mut total = numerator;
    for i in 0..M {
        total[i] += twisting_term(sigma[i], twisting.a[i], twisting.nu[i]);
    }
    let (out, inverse) = solve_and_saturate(total, decoupling, min_rcond, limits);
    if !out.status.intersects(Status::NON_FINITE.union(Status::SINGULAR)) {
        let mut rate = [T::ZERO; M];
        for i in 0..M {
            rate[i] = -twisting.w[i] * math::sign(sigma[i]);
        }
        integrate_all(twisting.nu, rate, dt, &inverse, &out, &limits);
        if let Some((w, alpha0)) = twisting.integral {
            integrate_all(w, e0, dt, &scaled_columns(&inverse, &alpha0), &out, &limits);
        }
    }
    out
}

/// The gains a law's end of step needs, per output (`liectl_dsl::ir::Finish`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Gains<T, const M: usize> {
    /// Feedback linearization; with integrals (IFL), each output's `c_0`.
    Fl { integral: Option<[T; M]> },
    /// Super-twisting: `a` and `W` of eq. (13), and with integral surfaces (ISTA) each
    /// surface's `α_0`.
    Sta { a: [T; M], w: [T; M], integral: Option<[T; M]> },
    /// PID: the integral gain.
    Pid { ki: T },
}

/// What a step's program computed, by name (the layout of its outputs is
/// `liectl_dsl::ir::StepOutputs`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepValues<T, const M: usize> {
    /// σ_i, the sliding variables (super-twisting; 0 for the others).
    pub sigma: [T; M],
    /// FL: v_i - L_f^(r_i) h_i. Super-twisting: the equivalent control's numerator (0 for
    /// the paper's literal law (13)). PID: -k_p e - k_d e'.
    pub numerator: [T; M],
    /// A(x) or its inverse; [`Decoupling::Identity`] for the PID.
    pub decoupling: Decoupling<T, M>,
    /// e_0,i, the rate of the integral states (PID: e).
    pub e0: [T; M],
}

/// The end of every step, for every kind and any number of outputs: u from the program's
/// values, saturated, and the internal states advanced with anti-windup (none on a fault).
///
/// - FL: u = A^-1 n; with integrals, ∫e_i moves by e_0,i dt, and u through -c_0,i.
/// - Super-twisting: u = A^-1 (n_i - a_i sqrt|σ_i| sign σ_i + ν_i)_i; ν_i' = -W_i sign σ_i,
///   ∫e_i' = e_0,i, σ_i depending on ∫e_i through α_0,i.
/// - PID: u = n - k_i ∫e, ∫e' = e.
///
/// With one output and A(x) itself (not its inverse), A is the scalar L_g L_f^(r-1) h and
/// u a division: no solve, no condition number (0).
#[inline(always)]
pub fn finish<T: Real, const M: usize>(
    gains: &Gains<T, M>,
    values: StepValues<T, M>,
    state: &mut InternalStates<T, M>,
    min_rcond: T,
    dt: T,
    limits: [Limits<T>; M],
) -> Outputs<T, M> {
    if M == 1 {
        let decoupling = match values.decoupling {
            Decoupling::Matrix(a) => Divisor::By(a[0][0]),
            Decoupling::Inverse(a) => Divisor::Reciprocal(a[0][0]),
            Decoupling::Identity => Divisor::By(T::ONE),
        };
        let (sigma, numerator, e0, limits) = (values.sigma[0], values.numerator[0], values.e0[0], limits[0]);
        let InternalStates { integral, twisting } = state;
        let (integral, nu) = (&mut integral[0], &mut twisting[0]);
        let out = match *gains {
            Gains::Fl { integral: c0 } => {
                finish_fl(numerator, decoupling, e0, c0.map(|c| (integral, c[0])), dt, limits)
            }
            Gains::Sta { a, w, integral: alpha0 } => {
                let twisting = Twisting { a: a[0], w: w[0], nu, integral: alpha0.map(|c| (integral, c[0])) };
                finish_sta(sigma, numerator, decoupling, e0, twisting, dt, limits)
            }
            Gains::Pid { ki } => finish_pid(numerator, e0, integral, ki, dt, limits),
        };
        return Outputs {
            value: [out.value; M],
            unsaturated: [out.unsaturated; M],
            status: out.status,
            rcond: T::ZERO,
        };
    }
    let StepValues { sigma, numerator, decoupling, e0 } = values;
    match *gains {
        Gains::Fl { integral } => {
            let integral = integral.map(|c| (&mut state.integral, c));
            finish_fl_mimo(numerator, decoupling, e0, integral, min_rcond, dt, limits)
        }
        Gains::Sta { a, w, integral } => {
            let integral = integral.map(|c| (&mut state.integral, c));
            let twisting = TwistingAll { a, w, nu: &mut state.twisting, integral };
            finish_sta_mimo(sigma, numerator, decoupling, e0, twisting, min_rcond, dt, limits)
        }
        Gains::Pid { ki } => {
            // u_i = n_i - k_i ∫e_i: FL through the identity, with c_0 = k_i.
            let mut n = numerator;
            for (n, &w) in n.iter_mut().zip(&state.integral) {
                *n -= ki * w;
            }
            let integral = Some((&mut state.integral, [ki; M]));
            finish_fl_mimo(n, Decoupling::Identity, e0, integral, min_rcond, dt, limits)
        }
    }
}

/// A law's run-time state: its internal states, and what the last step reported.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LawState<T, const M: usize> {
    pub internal: InternalStates<T, M>,
    /// The last step's flags.
    pub status: Status,
    /// The last step's σ, integral states and unsaturated input, per output.
    pub telemetry: [Telemetry<T>; M],
    /// The last step's reciprocal condition number of A(x) in the 1-norm (0 when nothing
    /// was inverted: one output, or a fault).
    pub rcond: T,
}

impl<T: Real, const M: usize> Default for LawState<T, M> {
    fn default() -> Self {
        LawState {
            internal: InternalStates::default(),
            status: Status::empty(),
            telemetry: [Telemetry { sigma: T::ZERO, integral: T::ZERO, twisting: T::ZERO, unsaturated: T::ZERO }; M],
            rcond: T::ZERO,
        }
    }
}

impl<T: Real, const M: usize> LawState<T, M> {
    /// Back to zero states and no flags.
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// The safe output of every input, for a step whose inputs are faulty (`flag`,
    /// [`input_faults`]); no internal state moves.
    pub fn fault(&mut self, limits: [Limits<T>; M], flag: Status) -> [T; M] {
        let out = fault_all(limits, flag);
        self.status = out.status;
        self.rcond = out.rcond;
        for (t, &u) in self.telemetry.iter_mut().zip(&out.unsaturated) {
            t.unsaturated = u;
        }
        out.value
    }

    /// The end of the step ([`finish`]), recorded.
    #[inline(always)]
    pub fn finish(
        &mut self,
        gains: &Gains<T, M>,
        values: StepValues<T, M>,
        min_rcond: T,
        dt: T,
        limits: [Limits<T>; M],
    ) -> [T; M] {
        let sigma = values.sigma;
        let out = finish(gains, values, &mut self.internal, min_rcond, dt, limits);
        self.status = out.status;
        self.rcond = out.rcond;
        self.telemetry = telemetry_all(sigma, &self.internal, &out);
        out.value
    }
}
