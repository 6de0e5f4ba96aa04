//! The inputs and the checks, shared by the firmware (`src/main.rs`) and the desktop side
//! of the test (`targets/tests/firmware.rs`), so that both evaluate the same values.

use liectl_runtime::Real;
use liectl_runtime::real::F32_REDUCTION_LIMIT;

/// Inputs per function.
pub const COUNT: u32 = 100_000;

/// The `i`-th input: even `i` an `f32` drawn uniformly by bit pattern from `[0, limit]`
/// (every exponent equally often), odd `i` uniformly from `[-8, 8]`; the sign alternates
/// every other pair. A xorshift generator, so both sides draw the same sequence.
pub fn input(i: u32) -> f32 {
    let mut s = i.wrapping_mul(0x9E37_79B9) ^ 0x5DEE_CE66;
    s ^= s << 13;
    s ^= s >> 17;
    s ^= s << 5;
    let magnitude = if i.is_multiple_of(2) {
        f32::from_bits(s % (F32_REDUCTION_LIMIT.to_bits() + 1))
    } else {
        (s >> 8) as f32 / (1u32 << 24) as f32 * 8.0
    };
    if i % 4 < 2 { magnitude } else { -magnitude }
}

/// What the firmware reports.
#[derive(Debug, Default)]
#[allow(dead_code)] // the desktop side of the test compares the hash and the errors only
pub struct Outcome {
    /// FNV-1a over the bits of every `sin`, `cos` and `sqrt` result, in order.
    pub hash: u32,
    /// The largest relative errors against `libm`'s `f64` functions.
    pub worst_sin: f64,
    pub worst_cos: f64,
    /// How many `sqrt` results differ from the correctly rounded root.
    pub sqrt_misrounded: u32,
}

fn relative(approx: f32, exact: f64) -> f64 {
    let error = (f64::from(approx) - exact).abs();
    if exact == 0.0 { error } else { error / exact.abs() }
}

/// Runs every input through the runtime's `f32` `sin`, `cos` and `sqrt`.
pub fn run() -> Outcome {
    let mut outcome = Outcome { hash: 0x811C_9DC5, ..Outcome::default() };
    let mut mix = |bits: u32| {
        for byte in bits.to_le_bytes() {
            outcome.hash = (outcome.hash ^ u32::from(byte)).wrapping_mul(0x0100_0193);
        }
    };
    let (mut worst_sin, mut worst_cos, mut misrounded) = (0.0f64, 0.0f64, 0);
    for i in 0..COUNT {
        let x = input(i);
        let (s, c, q) = (Real::sin(x), Real::cos(x), Real::sqrt(x.abs()));
        mix(s.to_bits());
        mix(c.to_bits());
        mix(q.to_bits());
        worst_sin = worst_sin.max(relative(s, libm::sin(f64::from(x))));
        worst_cos = worst_cos.max(relative(c, libm::cos(f64::from(x))));
        if q != libm::sqrt(f64::from(x.abs())) as f32 {
            misrounded += 1;
        }
    }
    Outcome { worst_sin, worst_cos, sqrt_misrounded: misrounded, ..outcome }
}
