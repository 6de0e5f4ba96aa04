//! Every `f32` from 0 to the reduction limit through the runtime's `f32` `sin` and `cos`,
//! against `libm`'s `f64` ones: the largest relative error of each, and where.
//! (Both functions are odd or even bit for bit, so the negative half is the same.)
//!
//! `cargo run --release -p liectl-runtime --example single_accuracy` (about a minute).

use liectl_runtime::Real;
use liectl_runtime::real::F32_REDUCTION_LIMIT;

fn worst(f: fn(f32) -> f32, reference: fn(f64) -> f64, bits: std::ops::Range<u32>) -> (f64, f32, u64) {
    let mut worst = (0.0, 0.0, 0);
    for x in bits.map(f32::from_bits) {
        let exact = reference(f64::from(x));
        let error = (f64::from(f(x)) - exact).abs();
        let relative = if exact == 0.0 { error } else { error / exact.abs() };
        if relative > 2e-7 {
            worst.2 += 1;
        }
        if !(relative <= worst.0) {
            worst = (relative, x, worst.2);
        }
    }
    worst
}

fn main() {
    let end = F32_REDUCTION_LIMIT.to_bits() + 1;
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get()) as u32;
    for (name, f, reference) in [
        ("sin", <f32 as Real>::sin as fn(f32) -> f32, libm::sin as fn(f64) -> f64),
        ("cos", <f32 as Real>::cos, libm::cos),
    ] {
        let chunk = end.div_ceil(threads);
        let parts: Vec<_> = (0..threads)
            .map(|i| std::thread::spawn(move || worst(f, reference, i * chunk..((i + 1) * chunk).min(end))))
            .map(|h| h.join().unwrap())
            .collect();
        let over: u64 = parts.iter().map(|p| p.2).sum();
        let (error, at, _) = parts.into_iter().fold((0.0, 0.0, 0), |a, b| if b.0 > a.0 { b } else { a });
        println!(
            "{name}: {end} values in [0, {F32_REDUCTION_LIMIT}]: largest relative error {error:.3e} at {at:e} ({:.3} ulp); {over} values over 2e-7",
            error / f64::from(f32::EPSILON)
        );
    }
}
