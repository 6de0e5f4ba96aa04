//! How long liectl takes to derive and generate the benchmark family's laws
//! (`tests/chain.rs`): the N-link arm with elastic joints, N = 1..6, written explicitly
//! and as a Lagrangian. `compile` is what `model!` and `liectl emit` do before printing
//! (parse, check, the Lie derivatives, synthesis, lowering, refactoring), `macro_expansion`
//! all of `model!`'s work up to handing tokens to rustc.
//!
//! `cargo bench -p liectl-tests --bench derive`

use liectl_dsl::source::SourceFile;
use liectl_tests::chain::{self, Form};

fn main() {
    divan::main();
}

const LINKS: &[usize] = &[1, 2, 3, 4, 5, 6];

fn file(n: usize, form: Form) -> SourceFile {
    let name = format!("chain{n}");
    SourceFile::new(&name, chain::model(n, form, &name))
}

#[divan::bench(args = LINKS, sample_count = 10)]
fn compile(bencher: divan::Bencher, n: usize) {
    let file = file(n, Form::Explicit);
    bencher.bench(|| liectl_dsl::compile(divan::black_box(&file), &Default::default()).expect("valid"));
}

#[divan::bench(args = LINKS, sample_count = 10)]
fn compile_lagrangian(bencher: divan::Bencher, n: usize) {
    let file = file(n, Form::Lagrangian);
    bencher.bench(|| liectl_dsl::compile(divan::black_box(&file), &Default::default()).expect("valid"));
}

#[divan::bench(args = LINKS, sample_count = 10)]
fn macro_expansion(bencher: divan::Bencher, n: usize) {
    let file = file(n, Form::Explicit);
    bencher.bench(|| {
        let compiled = liectl_dsl::compile(divan::black_box(&file), &Default::default()).expect("valid");
        liectl_dsl::emit::module(&compiled, &file.name, liectl_dsl::emit::Mode::Macro, None)
    });
}
