//! Helpers shared by the cross-crate tests: compiling a model file of the repository,
//! a small deterministic generator, and relative closeness.
#![allow(dead_code)]

use liectl_dsl::source::SourceFile;

/// Compiles a model given by its path relative to `tests/`.
pub fn compiled(path: &str) -> liectl_dsl::Compiled {
    let full = format!("{}/{path}", env!("CARGO_MANIFEST_DIR"));
    let name = path.trim_start_matches("../");
    let file = SourceFile::new(name, std::fs::read_to_string(full).unwrap());
    liectl_dsl::compile(&file, &Default::default()).expect("the model compiles")
}

/// xorshift, uniform in [lo, hi).
pub struct Rng(pub u64);

impl Rng {
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// Equal to `rel` relative to the larger magnitude (or exactly equal).
pub fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()).max(1e-300) || a == b
}

/// Runs `generated` and the interpreted block `name` side by side over `steps` random
/// states and references (from `sample`), checking every input, the flags, the condition
/// estimate and each output's telemetry to 1e-12 relative. Returns how many steps were
/// not flagged.
pub fn compare<C, const N: usize, const M: usize, const R: usize>(
    compiled: &liectl_dsl::Compiled,
    name: &str,
    mut generated: C,
    telemetries: impl Fn(&C) -> [liectl_runtime::Telemetry<f64>; M],
    rcond: impl Fn(&C) -> f64,
    sample: &mut dyn FnMut() -> ([f64; N], [f64; R]),
    steps: usize,
) -> usize
where
    C: liectl_runtime::Controller<f64, N, M, R>,
{
    let mut interpreted = liectl_targets::interpret::Interpreted::new(compiled, name).unwrap();
    let mut clean = 0;
    for step in 0..steps {
        let (x, r) = sample();
        let mut u = [0.0; M];
        let status = interpreted.step(&x, &r, 1e-3, &mut u);
        let v = generated.step(&x, &r, 1e-3);
        assert_eq!(status, generated.status(), "{name} step {step}");
        for i in 0..M {
            assert!(close(u[i], v[i], 1e-12), "{name} step {step}: u{i} interpreter {} generated {}", u[i], v[i]);
        }
        assert!(close(interpreted.rcond(), rcond(&generated), 1e-12), "{name} step {step}: rcond");
        for (i, (a, b)) in interpreted.telemetries().iter().zip(telemetries(&generated)).enumerate() {
            for (what, p, q) in [
                ("unsaturated", a.unsaturated, b.unsaturated),
                ("sigma", a.sigma, b.sigma),
                ("integral", a.integral, b.integral),
                ("twisting", a.twisting, b.twisting),
            ] {
                assert!(close(p, q, 1e-12), "{name} step {step}: output {i} {what} {p} vs {q}");
            }
        }
        clean += usize::from(status.is_empty() || status == liectl_runtime::Status::SATURATED);
    }
    clean
}
