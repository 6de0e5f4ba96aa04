//! Writes what `liectl emit` writes for the paper model into OUT_DIR, so that a test can
//! compile it (`include!`) with nothing but `liectl-runtime` and compare it with `model!`;
//! and the same for the two-link arm with every `param` made a `const`, whose laws are
//! derived with the constants kept as symbols (`liectl_dsl::compile`), with that model's
//! text beside it; and the four- and six-link chains of `chain.rs`.

use liectl_dsl::emit::Float;
use liectl_dsl::source::SourceFile;

fn emit(name: &str, text: String, out: &str) {
    let file = SourceFile::new(name, text);
    let compiled = liectl_dsl::compile(&file, &Default::default()).expect("the model compiles");
    let code = liectl_dsl::emit::file(&compiled, &file.name, Some(Float::F64)).expect("valid Rust");
    std::fs::write(out_dir().join(out), code).expect("OUT_DIR is writable");
}

fn out_dir() -> std::path::PathBuf {
    std::path::PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"))
}

// The generator, of which the build uses only the models.
#[allow(dead_code)]
#[path = "chain.rs"]
mod chain;

fn main() {
    // The four-link chain's laws, for the tests (against the interpreter), and the
    // six-link chain's, for the benchmark.
    println!("cargo::rerun-if-changed=chain.rs");
    for n in [4, 6] {
        let name = format!("chain{n}");
        emit(&format!("{name}.lie"), chain::model(n, chain::Form::Explicit, &name), &format!("{name}_emitted.rs"));
    }
    let paper = "../examples/flexible_joint.lie";
    let arm = "../examples/two_link_flexible_arm.lie";
    println!("cargo::rerun-if-changed={paper}");
    println!("cargo::rerun-if-changed={arm}");
    let text = std::fs::read_to_string(paper).expect("the paper model");
    emit("examples/flexible_joint.lie", text, "flexible_joint_emitted.rs");
    let text = std::fs::read_to_string(arm).expect("the two-link arm");
    let consts: String = text.lines().map(|l| l.replacen("param ", "const ", 1) + "\n").collect();
    // The model too, for the test that runs the interpreter on it.
    std::fs::write(out_dir().join("two_link_consts.lie"), &consts).expect("OUT_DIR is writable");
    emit("examples/two_link_flexible_arm.lie (every param a const)", consts, "two_link_consts_emitted.rs");
}
