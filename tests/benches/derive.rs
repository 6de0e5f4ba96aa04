//! How long liectl takes to derive and generate the benchmark family's laws
//! (`tests/chain.rs`): the N-link arm with elastic joints, N = 1..6, written explicitly
//! and as a Lagrangian. `compile` is what `model!` and `liectl emit` do before printing
//! (parse, check, the Lie derivatives, synthesis, lowering, refactoring), `macro_expansion`
//! all of `model!`'s work up to handing tokens to rustc, `emit_fl` all of `liectl emit`'s
//! work for the `fl` block alone (the law CasADi derives and generates in
//! `scripts/casadi/run.sh`), up to the file's text.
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
        liectl_dsl::emit::module(&compiled, &file.name, None)
    });
}

#[divan::bench(args = LINKS, sample_count = 10)]
fn emit_fl(bencher: divan::Bencher, n: usize) {
    let name = format!("chain{n}");
    let text: String = chain::model(n, Form::Explicit, &name)
        .lines()
        .filter(|line| !line.starts_with("controller ifl") && !line.starts_with("controller sta"))
        .map(|line| format!("{line}\n"))
        .collect();
    let file = SourceFile::new(&name, text);
    bencher.bench(|| {
        let compiled = liectl_dsl::compile(divan::black_box(&file), &Default::default()).expect("valid");
        liectl_dsl::emit::file(&compiled, &file.name, None).expect("valid Rust")
    });
}

// The family's numeric check beyond what CI runs (N = 5 and 6): the derived L_f^k h
// against Taylor-mode differentiation of the interpreted plant, at one state, asserted
// on every iteration (tests/tests/chain.rs runs it for N <= 4).
#[path = "../tests/common/taylor.rs"]
mod taylor;

#[divan::bench(args = [5, 6], sample_count = 3)]
fn taylor_check(bencher: divan::Bencher, n: usize) {
    let file = file(n, Form::Explicit);
    let c = liectl_dsl::compile(&file, &Default::default()).expect("valid");
    let model = &c.analyzed.model;
    let states: Vec<usize> = model.states.iter().map(|s| s.symbol.0 as usize).collect();
    let mut values = model.default_symbol_values();
    for (k, &s) in states.iter().enumerate() {
        values[s] = if k % 2 == 0 { 0.3 - 0.05 * k as f64 } else { 0.2 };
    }
    bencher.bench(|| {
        let derived = c.ir.lie.eval(&values);
        let taylor = taylor::output_derivatives(&c.ir.dynamics, &c.ir.output, &values, &states);
        for i in 0..n {
            for k in 0..5 {
                let (a, b) = (derived[5 * i + k], taylor[i][k]);
                assert!((a - b).abs() <= 1e-8 * a.abs().max(b.abs()).max(1.0), "N = {n}: L_f^{k} y{} {a} / {b}", i + 1);
            }
        }
    });
}
