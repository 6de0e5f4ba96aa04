//! The scalar type every runtime item and every generated step function is
//! generic over, implemented for `f32` and `f64`.
//!
//! Why a trait of our own: `f32::sin` and friends live in `std`, which a
//! `no_std` firmware does not have, so every transcendental function here goes
//! through [`libm`] (`libm::sin` for `f64`), except `f32`'s `sin`, `cos` and
//! `sqrt`, which are the runtime's own single-precision ones (`real/single.rs`:
//! a few dozen FPU instructions on a Cortex-M4F where `libm`'s cost hundreds,
//! relative error under 2e-7 up to [`F32_REDUCTION_LIMIT`] rad). Generated
//! code calls the free functions in [`math`] (`::liectl_runtime::math::sin(t0)`)
//! so that it never depends on which methods are inherent on a float type.
//!
//! Invariant: no function here panics, and a NaN is never turned into a
//! number silently. The one documented exception is [`Real::min`] /
//! [`Real::max`], which follow IEEE 754 `minNum`/`maxNum` (`core`'s `f64::min`
//! rule, `libm::fmin`'s too: a NaN operand is ignored, the other one is returned). [`Real::clamp`]
//! returns NaN for a NaN input, so a caller can detect it and set
//! [`crate::Status::NON_FINITE`].

use core::fmt::Debug;
use core::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// A real scalar: `f32` or `f64`.
///
/// All methods are total (they never panic). Their NaN behaviour is that of
/// the C math library (`libm`), except where a method documents otherwise.
pub trait Real:
    'static
    + Copy
    + PartialOrd
    + Default
    + Debug
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
{
    /// Additive identity, `0`.
    const ZERO: Self;
    /// Multiplicative identity, `1`.
    const ONE: Self;
    /// Machine epsilon: the gap between `1` and the next larger value.
    const EPSILON: Self;
    /// The smallest positive normal number (below it, precision is lost).
    const MIN_POSITIVE: Self;
    /// Positive infinity (an open bound).
    const INFINITY: Self;
    /// Not a number (a result that must be seen, never a default).
    const NAN: Self;

    /// Converts from `f64`, rounding to nearest for `f32` (values beyond the
    /// `f32` range become infinities).
    fn from_f64(x: f64) -> Self;
    /// Converts to `f64` (exact for both implementations).
    fn to_f64(self) -> f64;

    /// Sine of an angle in radians.
    fn sin(self) -> Self;
    /// Cosine of an angle in radians.
    fn cos(self) -> Self;
    /// `(sin, cos)` of an angle in radians, with one argument reduction: bit for bit
    /// what [`Real::sin`] and [`Real::cos`] give.
    fn sin_cos(self) -> (Self, Self);
    /// Tangent of an angle in radians.
    fn tan(self) -> Self;
    /// `e^x`.
    fn exp(self) -> Self;
    /// `e^x - 1`, accurate for small `x` (used for exact low-pass discretization).
    fn exp_m1(self) -> Self;
    /// Natural logarithm; NaN for `x < 0`, `-inf` at `0`.
    fn ln(self) -> Self;
    /// Square root; NaN for `x < 0`.
    fn sqrt(self) -> Self;
    /// Hyperbolic sine.
    fn sinh(self) -> Self;
    /// Hyperbolic cosine.
    fn cosh(self) -> Self;
    /// Hyperbolic tangent.
    fn tanh(self) -> Self;
    /// Arc tangent, in radians in `[-pi/2, pi/2]`.
    fn atan(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// Integer power by repeated squaring (`x^0 = 1`, also for `0` and NaN,
    /// as in C's `pow`); negative `n` gives `1 / x^|n|`.
    fn powi(self, n: i32) -> Self;
    /// Real power `self^e` (C `pow` semantics: NaN for a negative base with a
    /// non-integer exponent).
    fn powf(self, e: Self) -> Self;
    /// `1` for `x > 0` and `+0`, `-1` for `x < 0` and `-0`, NaN for NaN (the
    /// `core` float rule). See [`math::sign`] for the variant that is `0` at `0`.
    fn signum(self) -> Self;
    /// `true` unless NaN or infinite.
    fn is_finite(self) -> bool;
    /// `true` for NaN.
    fn is_nan(self) -> bool;
    /// The smaller of two values. IEEE 754 `minNum`: if exactly one operand
    /// is NaN the other is returned; NaN only if both are NaN.
    fn min(self, other: Self) -> Self;
    /// The larger of two values. IEEE 754 `maxNum`: if exactly one operand
    /// is NaN the other is returned; NaN only if both are NaN.
    fn max(self, other: Self) -> Self;
    /// Restricts `self` to `[lo, hi]`.
    ///
    /// Unlike `min`/`max`, a NaN `self` is returned as NaN, so that the
    /// caller sees it and can flag it. A NaN bound is ignored (that side is
    /// unbounded). If `lo > hi` the result is `lo` when `self < lo`, else `hi`
    /// when `self > hi`; it never panics (`core`'s `f64::clamp` does).
    fn clamp(self, lo: Self, hi: Self) -> Self {
        if self < lo {
            lo
        } else if self > hi {
            hi
        } else {
            // Inside the range, or NaN: returned unchanged.
            self
        }
    }
}

/// Integer power by binary exponentiation, shared by both implementations.
fn powi_by_squaring<T: Real>(x: T, n: i32) -> T {
    let mut base = x;
    let mut exponent = n.unsigned_abs();
    let mut result = T::ONE;
    while exponent > 0 {
        if exponent & 1 == 1 {
            result *= base;
        }
        base *= base;
        exponent >>= 1;
    }
    if n < 0 { T::ONE / result } else { result }
}

mod single;
pub use single::REDUCTION_LIMIT as F32_REDUCTION_LIMIT;

macro_rules! impl_real {
    ($t:ty, $sin:path, $cos:path, $sin_cos:path, $tan:ident, $exp:ident, $expm1:ident, $ln:ident,
     $sqrt:path, $sinh:ident, $cosh:ident, $tanh:ident, $atan:ident, $fabs:ident,
     $pow:ident, $copysign:ident) => {
        impl Real for $t {
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            const EPSILON: Self = <$t>::EPSILON;
            const MIN_POSITIVE: Self = <$t>::MIN_POSITIVE;
            const INFINITY: Self = <$t>::INFINITY;
            const NAN: Self = <$t>::NAN;

            #[inline]
            fn from_f64(x: f64) -> Self {
                x as $t
            }
            #[inline]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline]
            fn sin(self) -> Self {
                $sin(self)
            }
            #[inline]
            fn cos(self) -> Self {
                $cos(self)
            }
            #[inline]
            fn sin_cos(self) -> (Self, Self) {
                $sin_cos(self)
            }
            #[inline]
            fn tan(self) -> Self {
                libm::$tan(self)
            }
            #[inline]
            fn exp(self) -> Self {
                libm::$exp(self)
            }
            #[inline]
            fn exp_m1(self) -> Self {
                libm::$expm1(self)
            }
            #[inline]
            fn ln(self) -> Self {
                libm::$ln(self)
            }
            #[inline]
            fn sqrt(self) -> Self {
                $sqrt(self)
            }
            #[inline]
            fn sinh(self) -> Self {
                libm::$sinh(self)
            }
            #[inline]
            fn cosh(self) -> Self {
                libm::$cosh(self)
            }
            #[inline]
            fn tanh(self) -> Self {
                libm::$tanh(self)
            }
            #[inline]
            fn atan(self) -> Self {
                libm::$atan(self)
            }
            #[inline]
            fn abs(self) -> Self {
                libm::$fabs(self)
            }
            #[inline]
            fn powi(self, n: i32) -> Self {
                powi_by_squaring(self, n)
            }
            #[inline]
            fn powf(self, e: Self) -> Self {
                libm::$pow(self, e)
            }
            #[inline]
            fn signum(self) -> Self {
                if <$t>::is_nan(self) { self } else { libm::$copysign(1.0, self) }
            }
            #[inline]
            fn is_finite(self) -> bool {
                // NaN - NaN and inf - inf are both NaN; finite - finite is 0.
                let d = self - self;
                d == d
            }
            #[inline]
            fn is_nan(self) -> bool {
                <$t>::is_nan(self)
            }
            #[inline]
            fn min(self, other: Self) -> Self {
                // `core`'s, inline (`libm::fmin` is a call): the same minNum rule.
                <$t>::min(self, other)
            }
            #[inline]
            fn max(self, other: Self) -> Self {
                <$t>::max(self, other)
            }
        }
    };
}

// f32's sin, cos and sqrt are the runtime's own (see `single`): fast on an MCU's
// single-precision FPU, and the same bits on every target.
impl_real!(
    f32,
    single::sin,
    single::cos,
    single::sin_cos,
    tanf,
    expf,
    expm1f,
    logf,
    single::sqrt,
    sinhf,
    coshf,
    tanhf,
    atanf,
    fabsf,
    powf,
    copysignf
);
impl_real!(
    f64,
    libm::sin,
    libm::cos,
    libm::sincos,
    tan,
    exp,
    expm1,
    log,
    libm::sqrt,
    sinh,
    cosh,
    tanh,
    atan,
    fabs,
    pow,
    copysign
);

/// Free-function spellings of the [`Real`] methods, for generated code.
///
/// `::liectl_runtime::math::sin(t0)` reads like the model text and cannot be
/// captured by an inherent method of a concrete float type. Each function
/// forwards to the method of the same name and has the same semantics.
pub mod math {
    use super::Real;

    /// See [`Real::sin`].
    #[inline]
    pub fn sin<T: Real>(x: T) -> T {
        x.sin()
    }
    /// See [`Real::cos`].
    #[inline]
    pub fn cos<T: Real>(x: T) -> T {
        x.cos()
    }
    /// See [`Real::sin_cos`].
    #[inline]
    pub fn sin_cos<T: Real>(x: T) -> (T, T) {
        x.sin_cos()
    }
    /// See [`Real::tan`].
    #[inline]
    pub fn tan<T: Real>(x: T) -> T {
        x.tan()
    }
    /// See [`Real::exp`].
    #[inline]
    pub fn exp<T: Real>(x: T) -> T {
        x.exp()
    }
    /// See [`Real::exp_m1`].
    #[inline]
    pub fn exp_m1<T: Real>(x: T) -> T {
        x.exp_m1()
    }
    /// See [`Real::ln`].
    #[inline]
    pub fn ln<T: Real>(x: T) -> T {
        x.ln()
    }
    /// See [`Real::sqrt`].
    #[inline]
    pub fn sqrt<T: Real>(x: T) -> T {
        x.sqrt()
    }
    /// See [`Real::sinh`].
    #[inline]
    pub fn sinh<T: Real>(x: T) -> T {
        x.sinh()
    }
    /// See [`Real::cosh`].
    #[inline]
    pub fn cosh<T: Real>(x: T) -> T {
        x.cosh()
    }
    /// See [`Real::tanh`].
    #[inline]
    pub fn tanh<T: Real>(x: T) -> T {
        x.tanh()
    }
    /// See [`Real::atan`].
    #[inline]
    pub fn atan<T: Real>(x: T) -> T {
        x.atan()
    }
    /// See [`Real::abs`].
    #[inline]
    pub fn abs<T: Real>(x: T) -> T {
        x.abs()
    }
    /// See [`Real::powi`].
    #[inline]
    pub fn powi<T: Real>(x: T, n: i32) -> T {
        x.powi(n)
    }
    /// See [`Real::powf`].
    #[inline]
    pub fn powf<T: Real>(x: T, e: T) -> T {
        x.powf(e)
    }
    /// See [`Real::signum`] (`±1` at `±0`).
    #[inline]
    pub fn signum<T: Real>(x: T) -> T {
        x.signum()
    }
    /// See [`Real::is_finite`].
    #[inline]
    pub fn is_finite<T: Real>(x: T) -> bool {
        x.is_finite()
    }
    /// See [`Real::is_nan`].
    #[inline]
    pub fn is_nan<T: Real>(x: T) -> bool {
        x.is_nan()
    }
    /// See [`Real::min`] (a NaN operand is ignored).
    #[inline]
    pub fn min<T: Real>(a: T, b: T) -> T {
        a.min(b)
    }
    /// See [`Real::max`] (a NaN operand is ignored).
    #[inline]
    pub fn max<T: Real>(a: T, b: T) -> T {
        a.max(b)
    }
    /// See [`Real::clamp`] (a NaN input stays NaN).
    #[inline]
    pub fn clamp<T: Real>(x: T, lo: T, hi: T) -> T {
        x.clamp(lo, hi)
    }

    /// The sign function of sliding-mode control: `1` for `x > 0`, `-1` for
    /// `x < 0`, `0` for `x = ±0`, NaN for NaN.
    ///
    /// Being `0` at `0` is what the Filippov-sense `sign` of the
    /// super-twisting law and Levant's differentiator uses at the sampled
    /// level: an exactly zero error produces no correction.
    #[inline]
    pub fn sign<T: Real>(x: T) -> T {
        if x > T::ZERO {
            T::ONE
        } else if x < T::ZERO {
            -T::ONE
        } else {
            // Zero of either sign, or NaN: both are returned as they are
            // (`-0.0` is returned as `-0.0`, which compares equal to `0`).
            x
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Real;
    use super::math;
    use core::f64::consts::{E, FRAC_PI_4, PI};

    /// The generated code computes sin and cos of one argument with `sin_cos`; the `dsl`
    /// interpreter calls `libm::sin` and `libm::cos`. They must agree to the bit.
    #[test]
    fn sin_cos_is_sin_and_cos_bit_for_bit() {
        let specials = [0.0, -0.0, 1e-300, 1e-9, 0.785, 2.4, 1e5, 1e22, f64::MAX, f64::NAN, f64::INFINITY];
        let sample = (0..=u64::MAX).step_by(1 << 44).map(f64::from_bits).chain(specials);
        let dense = (0..1_000_000).map(|i| (i as f64 - 500_000.0) * 1e-4);
        for x in sample.chain(dense) {
            // (`x.sin_cos()` would be std's inherent method, the platform's.)
            let (s, c) = <f64 as Real>::sin_cos(x);
            assert_eq!(s.to_bits(), libm::sin(x).to_bits(), "sin at {x:e}");
            assert_eq!(c.to_bits(), libm::cos(x).to_bits(), "cos at {x:e}");
        }
    }

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    fn check_closed_forms<T: Real>(tol: f64) {
        let r = |x: f64| T::from_f64(x);
        assert!(close(math::sin(r(PI / 6.0)).to_f64(), 0.5, tol));
        assert!(close(math::cos(r(PI / 3.0)).to_f64(), 0.5, tol));
        assert!(close(math::tan(r(FRAC_PI_4)).to_f64(), 1.0, tol));
        assert!(close(math::exp(T::ONE).to_f64(), E, tol * E));
        // e^x - 1 = x + x^2/2 + ..., which 1 - e^x cannot resolve at x = 1e-10.
        let x = r(1e-10).to_f64();
        assert!(close(math::exp_m1(r(1e-10)).to_f64(), x + x * x / 2.0, 2e-10 * tol));
        assert!(close(math::ln(r(E)).to_f64(), 1.0, tol));
        assert!(close(math::sqrt(r(2.0)).to_f64(), core::f64::consts::SQRT_2, tol));
        // sinh(ln 2) = 3/4, cosh(ln 2) = 5/4, tanh(ln 2) = 3/5.
        let ln2 = r(core::f64::consts::LN_2);
        assert!(close(math::sinh(ln2).to_f64(), 0.75, tol));
        assert!(close(math::cosh(ln2).to_f64(), 1.25, tol));
        assert!(close(math::tanh(ln2).to_f64(), 0.6, tol));
        assert!(close(math::atan(T::ONE).to_f64(), FRAC_PI_4, tol));
        assert!(close(math::abs(r(-3.5)).to_f64(), 3.5, 0.0));
        assert!(close(math::powf(r(2.0), r(0.5)).to_f64(), core::f64::consts::SQRT_2, tol));
    }

    #[test]
    fn closed_forms_f64() {
        check_closed_forms::<f64>(1e-15);
    }

    #[test]
    fn closed_forms_f32() {
        check_closed_forms::<f32>(2e-7);
    }

    #[test]
    fn powi_matches_repeated_multiplication() {
        assert_eq!(3.0f64.powi(0), 1.0);
        assert_eq!(3.0f64.powi(5), 243.0);
        assert_eq!(2.0f64.powi(-3), 0.125);
        assert_eq!(0.0f64.powi(0), 1.0);
        assert_eq!((-2.0f32).powi(3), -8.0);
        assert_eq!(Real::powi(2.0f64, i32::MIN), 0.0);
        assert!(Real::powi(f64::NAN, 2).is_nan());
    }

    #[test]
    fn sign_is_zero_at_zero_and_signum_is_not() {
        assert_eq!(math::sign(2.5f64), 1.0);
        assert_eq!(math::sign(-1e-300f64), -1.0);
        assert_eq!(math::sign(0.0f64), 0.0);
        assert_eq!(math::sign(-0.0f32), 0.0);
        assert!(math::sign(f64::NAN).is_nan());
        assert_eq!(math::signum(0.0f64), 1.0);
        assert_eq!(math::signum(-0.0f64), -1.0);
        assert!(math::signum(f32::NAN).is_nan());
    }

    #[test]
    fn is_finite_rejects_nan_and_infinities() {
        assert!(math::is_finite(1.0f32));
        assert!(math::is_finite(f64::MAX));
        assert!(!math::is_finite(f64::NAN));
        assert!(!math::is_finite(f32::INFINITY));
        assert!(!math::is_finite(f64::NEG_INFINITY));
        assert!(math::is_nan(f32::NAN) && math::is_nan(f64::NAN));
        assert!(!math::is_nan(f64::INFINITY) && !math::is_nan(0.0f32));
    }

    #[test]
    fn min_max_ignore_a_single_nan() {
        assert_eq!(math::min(1.0f64, 2.0), 1.0);
        assert_eq!(math::max(1.0f64, 2.0), 2.0);
        assert_eq!(math::min(f64::NAN, 2.0), 2.0);
        assert_eq!(math::min(2.0, f64::NAN), 2.0);
        assert_eq!(math::max(f32::NAN, -1.0), -1.0);
        assert!(math::min(f64::NAN, f64::NAN).is_nan());
    }

    #[test]
    fn clamp_keeps_nan_visible() {
        assert_eq!(math::clamp(5.0f64, -1.0, 1.0), 1.0);
        assert_eq!(math::clamp(-5.0f64, -1.0, 1.0), -1.0);
        assert_eq!(math::clamp(0.25f32, -1.0, 1.0), 0.25);
        assert!(math::clamp(f64::NAN, -1.0, 1.0).is_nan());
        assert!(math::clamp(f32::NAN, -1.0, 1.0).is_nan());
        // A NaN bound leaves that side open.
        assert_eq!(math::clamp(5.0f64, f64::NAN, 1.0), 1.0);
        assert_eq!(math::clamp(5.0f64, -1.0, f64::NAN), 5.0);
        // Inverted bounds: defined, and no panic.
        assert_eq!(math::clamp(0.0f64, 1.0, -1.0), 1.0);
        assert_eq!(math::clamp(2.0f64, 1.0, -1.0), -1.0);
        assert_eq!(math::clamp(f64::INFINITY, -1.0, 1.0), 1.0);
    }

    #[test]
    fn conversions_round_trip() {
        assert_eq!(f32::from_f64(0.1).to_f64(), 0.1f32 as f64);
        assert_eq!(f64::from_f64(0.1).to_f64(), 0.1);
        assert_eq!(f32::from_f64(1e300), f32::INFINITY);
    }
}
