//! The generated code for the paper model, as `liectl emit` writes it: formatted with
//! prettyplease (so it must be valid Rust), one snapshot per float type. A reviewer reads
//! the derivation in it: the docs show the plant, the Lie derivatives and each law with
//! its gains, the bodies say what each block computes.

mod common;

use liectl_dsl::emit::{self, Float};

#[test]
fn paper_model_code() {
    let file = common::load(&common::examples_dir().join("flexible_joint.lie"));
    let compiled = liectl_dsl::compile(&file, &Default::default()).expect("compiles");
    for (float, name) in [(Float::F64, "flexible_joint_f64"), (Float::F32, "flexible_joint_f32")] {
        let code = emit::file(&compiled, &file.name, Some(float)).expect("the generated code is valid Rust");
        assert!(code.contains("pub struct Ism<T>") && code.contains("pub fn dynamics<T"));
        insta::assert_snapshot!(name, code);
    }
}

/// Every example's code is valid Rust, in both modes.
#[test]
fn every_example_emits_valid_rust() {
    for path in common::example_files() {
        let file = common::load(&path);
        let compiled = liectl_dsl::compile(&file, &Default::default()).expect("compiles");
        emit::file(&compiled, &file.name, None).unwrap_or_else(|e| panic!("{}: {e}", file.name));
        let tokens = emit::module(&compiled, &file.name, emit::Mode::Macro, None);
        syn::parse2::<syn::File>(tokens).unwrap_or_else(|e| panic!("{}: {e}", file.name));
    }
}

/// The generated code of a MIMO model (the two-masses fixture of `tests/`): A(x) and
/// v - b per output in the program, solved by the runtime's `finish_fl_mimo` and
/// `finish_sta_mimo`.
#[test]
fn mimo_model_code() {
    let path = common::examples_dir().join("../tests/models/two_masses.lie");
    let file = common::load(&path);
    let compiled = liectl_dsl::compile(&file, &Default::default()).expect("compiles");
    let code = emit::file(&compiled, "tests/models/two_masses.lie", Some(Float::F64)).expect("valid Rust");
    assert!(code.contains("finish_fl_mimo") && code.contains("finish_sta_mimo"));
    insta::assert_snapshot!("two_masses_f64", code);
}
