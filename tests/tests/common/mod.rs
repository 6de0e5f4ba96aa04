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
