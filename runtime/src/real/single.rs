//! `sin`, `cos` and `sqrt` for `f32`, in `f32` arithmetic only.
//!
//! Why: `libm::sinf` and `libm::cosf` reduce their argument and evaluate their kernels in
//! `f64`, which a Cortex-M4F does in software (about 900 instructions for each call, most
//! of a generated feedback-linearizing step), and `libm::sqrtf` is a bit-by-bit software
//! square root although the FPU has `VSQRT.F32`. The functions here cost a few dozen
//! single-precision instructions and are used for `f32` on every target, so a firmware and
//! the desktop's `f32` run of the same controller compute the same bits.
//!
//! **sin, cos.** For `|x| <= REDUCTION_LIMIT` (3217 rad, 512 turns):
//!
//! ```text
//! k = round(x 2/pi)                      (the 1.5 2^23 trick: round to nearest in f32)
//! r = x - k P1 - k P2 - k P3 - k P4      P1..P3: 12 significant bits each, so k Pi is exact
//!                                        for |k| < 2^12; P4 the rest of pi/2 rounded to f32
//! sin r = r + r z (S1 + z (S2 + z (S3 + z S4)))          z = r^2, |r| <= pi/4 (+ rounding)
//! cos r = (1 + z C0) + z^2 C1 + z^3 (C2 + z C3)
//! sin x = [sin r, cos r, -sin r, -cos r][k mod 4],  cos x = [cos r, -sin r, -cos r, sin r][k mod 4]
//! ```
//!
//! The kernels' coefficients are musl's `__sindf`/`__cosdf` minimax polynomials
//! (|sin x / x - s(x)| < 2^-37.5, |cos x - c(x)| < 2^-34.1 on |x| < pi/4) rounded to
//! `f32`. Outside the limit, and for NaN and infinities, the result is `libm`'s (an exact
//! Payne-Hanek reduction). Measured over every `f32` with `|x| <= REDUCTION_LIMIT`
//! against `f64` (`cargo run --release -p liectl-runtime --example single_accuracy`), the
//! largest relative error is 1.76e-7 for sin (1.48 ulp, at 289.01865) and 1.74e-7 for cos
//! (1.46 ulp, at 2.358141): under 2e-7 everywhere. The tests below check a dense sample and
//! the neighbourhood of every zero.
//!
//! **sqrt.** `VSQRT.F32` on ARM with a hardware FPU (`eabihf`), `libm::sqrtf` elsewhere;
//! both are correctly rounded (IEEE 754), so they agree bit for bit.

/// The largest `|x|` reduced here (`2^11 pi/2`, rounded down); beyond it `libm` reduces.
pub const REDUCTION_LIMIT: f32 = 3_216.991;

/// `2^-12`: below it `sin x` rounds to `x` in `f32`.
const TINY: f32 = 2.441_406_3e-4;
const FRAC_2_PI: f32 = core::f32::consts::FRAC_2_PI;
/// `1.5 2^23`: adding and subtracting it rounds an `f32` below `2^22` to an integer.
const ROUNDER: f32 = 12_582_912.0;
const P1: f32 = 1.570_312_5;
const P2: f32 = 4.837_513e-4;
const P3: f32 = 7.549_533_6e-8;
const P4: f32 = 2.563_344e-12;

const S1: f32 = -0.166_666_67;
const S2: f32 = 0.008_333_329;
const S3: f32 = -1.983_933_5e-4;
const S4: f32 = 2.718_311_4e-6;
const C0: f32 = -0.5;
const C1: f32 = 0.041_666_623;
const C2: f32 = -0.001_388_676_3;
const C3: f32 = 2.439_044_9e-5;

/// `x` reduced to `r` in about `[-pi/4, pi/4]` and the quadrant `k mod 4`, for `|x| <=
/// REDUCTION_LIMIT`.
#[inline(always)]
fn reduce(x: f32) -> (f32, u32) {
    let k = (x * FRAC_2_PI + ROUNDER) - ROUNDER;
    let r = x - k * P1 - k * P2 - k * P3 - k * P4;
    (r, (k as i32) as u32 & 3)
}

#[inline(always)]
fn sin_kernel(r: f32) -> f32 {
    let z = r * r;
    r + r * z * (S1 + z * (S2 + z * (S3 + z * S4)))
}

#[inline(always)]
fn cos_kernel(r: f32) -> f32 {
    let z = r * r;
    let w = z * z;
    ((1.0 + z * C0) + w * C1) + (w * z) * (C2 + z * C3)
}

/// `libm`'s sine, out of line: rare, and large (its reduction is most of it).
#[cold]
#[inline(never)]
fn far_sin(x: f32) -> f32 {
    libm::sinf(x)
}

/// `libm`'s cosine, out of line.
#[cold]
#[inline(never)]
fn far_cos(x: f32) -> f32 {
    libm::cosf(x)
}

/// Sine of `x` radians.
#[inline]
pub fn sin(x: f32) -> f32 {
    let magnitude = libm::fabsf(x);
    // Negated so that NaN takes the `libm` branch.
    if !(magnitude <= REDUCTION_LIMIT) {
        return far_sin(x);
    }
    if magnitude < TINY {
        // sin x = x (1 - x^2/6 + ...) rounds to x; this also keeps the sign of -0, which
        // the kernel's sum would lose.
        return x;
    }
    let (r, quadrant) = reduce(x);
    match quadrant {
        0 => sin_kernel(r),
        1 => cos_kernel(r),
        2 => -sin_kernel(r),
        _ => -cos_kernel(r),
    }
}

/// Cosine of `x` radians.
#[inline]
pub fn cos(x: f32) -> f32 {
    if !(libm::fabsf(x) <= REDUCTION_LIMIT) {
        return far_cos(x);
    }
    let (r, quadrant) = reduce(x);
    match quadrant {
        0 => cos_kernel(r),
        1 => -sin_kernel(r),
        2 => -cos_kernel(r),
        _ => sin_kernel(r),
    }
}

/// `(sin x, cos x)` with one reduction: the same bits as [`sin`] and [`cos`].
#[inline]
pub fn sin_cos(x: f32) -> (f32, f32) {
    let magnitude = libm::fabsf(x);
    if !(magnitude <= REDUCTION_LIMIT) {
        return (far_sin(x), far_cos(x));
    }
    let (r, quadrant) = reduce(x);
    let (s, c) = (sin_kernel(r), cos_kernel(r));
    let (s, c) = match quadrant {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    };
    (if magnitude < TINY { x } else { s }, c)
}

/// Square root (NaN for `x < 0`), correctly rounded.
#[inline]
pub fn sqrt(x: f32) -> f32 {
    #[cfg(all(target_arch = "arm", target_os = "none", target_abi = "eabihf"))]
    {
        vsqrt::sqrt(x)
    }
    #[cfg(not(all(target_arch = "arm", target_os = "none", target_abi = "eabihf")))]
    {
        libm::sqrtf(x)
    }
}

/// `VSQRT.F32` as a two-instruction function. Inline `asm!` cannot name a single-precision
/// register on these targets (rustc's `sreg` class wants the double-precision `vfp2`
/// feature, which an M4F's FPv4-SP does not have), so the instruction lives in a
/// `global_asm!` function called with the hard-float ABI: argument and result in `s0`.
#[cfg(all(target_arch = "arm", target_os = "none", target_abi = "eabihf"))]
#[allow(unsafe_code)]
mod vsqrt {
    core::arch::global_asm!(
        ".section .text.liectl_runtime_vsqrt_f32,\"ax\",%progbits",
        ".globl liectl_runtime_vsqrt_f32",
        ".type liectl_runtime_vsqrt_f32,%function",
        ".syntax unified",
        ".thumb",
        ".thumb_func",
        ".fpu fpv4-sp-d16",
        "liectl_runtime_vsqrt_f32:",
        "vsqrt.f32 s0, s0",
        "bx lr",
        ".size liectl_runtime_vsqrt_f32, . - liectl_runtime_vsqrt_f32",
    );

    unsafe extern "C" {
        fn liectl_runtime_vsqrt_f32(x: f32) -> f32;
    }

    #[inline]
    pub fn sqrt(x: f32) -> f32 {
        // SAFETY: the function above reads s0, writes s0 and returns: no memory, no stack,
        // no other register; every `eabihf` target has the VFP unit that runs it.
        unsafe { liectl_runtime_vsqrt_f32(x) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::FRAC_PI_2;

    /// The relative error bound the firmware's controllers are promised.
    const BOUND: f64 = 2e-7;

    type Pair = (&'static str, fn(f32) -> f32, fn(f64) -> f64);
    const FUNCTIONS: [Pair; 2] = [("sin", sin, libm::sin), ("cos", cos, libm::cos)];

    /// The largest relative error of `f` against `reference` (in `f64`) over the
    /// non-negative `f32` values whose bit patterns are `bits` (absolute where the exact
    /// value is 0), and where it is.
    fn worst(f: fn(f32) -> f32, reference: fn(f64) -> f64, bits: impl Iterator<Item = u32>) -> (f64, f32) {
        let mut worst = (0.0, 0.0);
        for x in bits.map(f32::from_bits) {
            let exact = reference(f64::from(x));
            let error = (f64::from(f(x)) - exact).abs();
            let relative = if exact == 0.0 { error } else { error / exact.abs() };
            if !(relative <= worst.0) {
                worst = (relative, x);
            }
        }
        worst
    }

    #[test]
    fn sin_and_cos_are_within_the_bound_on_a_dense_sample() {
        // Every 997th f32 from 0 to the limit (about a million values): all exponents and
        // quadrants. The exhaustive run is the `single_accuracy` example.
        for (name, f, reference) in FUNCTIONS {
            let (worst, at) = worst(f, reference, (0..=REDUCTION_LIMIT.to_bits()).step_by(997));
            assert!(worst < BOUND, "{name}: relative error {worst:e} at {at:e}");
        }
    }

    #[test]
    fn sin_and_cos_are_within_the_bound_next_to_their_zeros() {
        // Where the result cancels to almost nothing the reduction's error shows: the 2001
        // f32 values around each multiple of pi/2 up to the limit.
        let multiples = (f64::from(REDUCTION_LIMIT) / FRAC_PI_2) as u32;
        for k in 1..=multiples {
            let centre = ((f64::from(k) * FRAC_PI_2) as f32).to_bits();
            let last = (centre + 1000).min(REDUCTION_LIMIT.to_bits());
            for (name, f, reference) in FUNCTIONS {
                let (worst, at) = worst(f, reference, centre - 1000..=last);
                assert!(worst < BOUND, "{name}: relative error {worst:e} at {at:e} (k = {k})");
            }
        }
    }

    #[test]
    fn sin_cos_is_sin_and_cos_bit_for_bit() {
        let specials = [0.0, -0.0, 1e-30, -1e-30, TINY, REDUCTION_LIMIT, 1e6, f32::NAN, f32::INFINITY];
        let sample = (0..=u32::MAX).step_by(4099).map(f32::from_bits).chain(specials);
        for x in sample {
            let (s, c) = sin_cos(x);
            assert_eq!(s.to_bits(), sin(x).to_bits(), "sin at {x:e}");
            assert_eq!(c.to_bits(), cos(x).to_bits(), "cos at {x:e}");
        }
    }

    #[test]
    fn sin_is_odd_and_cos_even_bit_for_bit() {
        for x in (0..=REDUCTION_LIMIT.to_bits()).step_by(9973).map(f32::from_bits) {
            assert_eq!(sin(-x).to_bits(), (-sin(x)).to_bits(), "sin at {x:e}");
            assert_eq!(cos(-x).to_bits(), cos(x).to_bits(), "cos at {x:e}");
        }
    }

    #[test]
    fn special_values() {
        assert_eq!(sin(0.0).to_bits(), 0.0f32.to_bits());
        assert_eq!(sin(-0.0).to_bits(), (-0.0f32).to_bits());
        assert_eq!(cos(0.0), 1.0);
        assert_eq!(sin(1e-30), 1e-30);
        assert!(sin(f32::NAN).is_nan() && cos(f32::NAN).is_nan());
        assert!(sin(f32::INFINITY).is_nan() && cos(f32::NEG_INFINITY).is_nan());
        // Beyond the limit, libm's exact reduction.
        assert_eq!(sin(1e6), libm::sinf(1e6));
        assert_eq!(cos(-3e4), libm::cosf(-3e4));
        assert_eq!(sqrt(2.0), core::f32::consts::SQRT_2);
        assert_eq!(sqrt(0.0), 0.0);
        assert!(sqrt(-1.0).is_nan() && sqrt(f32::NAN).is_nan());
        assert_eq!(sqrt(f32::INFINITY), f32::INFINITY);
    }

    #[test]
    fn sqrt_is_correctly_rounded() {
        // The f64 root is correctly rounded with more than twice f32's bits, so rounding it
        // to f32 gives the correctly rounded f32 root (no double-rounding error).
        for x in (1e-20f32.to_bits()..1e20f32.to_bits()).step_by(9973).map(f32::from_bits) {
            assert_eq!(sqrt(x), libm::sqrt(f64::from(x)) as f32, "at {x:e}");
        }
    }
}
