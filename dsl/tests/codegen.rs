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

/// Operations per step after CSE of the paper's five laws (what `liectl emit` prints and
/// `docs/performance.md` reports): with runtime-tunable `param`s (per step, and once when
/// they are set) and with every parameter a `const` (folded). The comparison is
/// the FL law: SymPy, SymForce and CasADi at 30, 32 and 29 folded, 55, 49 and 52 with
/// symbolic parameters.
#[test]
fn paper_laws_operation_counts() {
    let counts = |text: String| -> Vec<(String, usize, usize)> {
        let file = liectl_dsl::source::SourceFile::new("flexible_joint.lie", text);
        let compiled = liectl_dsl::compile(&file, &Default::default()).expect("compiles");
        let params: Vec<_> = compiled.analyzed.model.params.iter().map(|p| p.symbol).collect();
        compiled
            .ir
            .controllers
            .iter()
            .map(|c| {
                let step = c.program.varying_operation_count(|s| params.contains(&s));
                (c.controller.name.clone(), step, c.program.operation_count() - step)
            })
            .collect()
    };
    let text = common::load(&common::examples_dir().join("flexible_joint.lie")).text;
    let expect =
        |rows: &[(&str, usize, usize)]| rows.iter().map(|&(n, a, b)| (n.to_string(), a, b)).collect::<Vec<_>>();
    assert_eq!(
        counts(text.clone()),
        expect(&[("fl", 39, 18), ("ifl", 41, 18), ("sm", 23, 9), ("ism", 25, 9), ("pid", 6, 0)])
    );
    let folded: String = text.lines().map(|l| l.replacen("param ", "const ", 1) + "\n").collect();
    assert_eq!(counts(folded), expect(&[("fl", 30, 0), ("ifl", 33, 0), ("sm", 23, 0), ("ism", 25, 0), ("pid", 6, 0)]));
}
