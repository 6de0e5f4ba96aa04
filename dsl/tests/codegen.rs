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
        assert!(code.contains("pub type Ism<T>") && code.contains("pub fn dynamics<T"));
        insta::assert_snapshot!(name, code);
    }
}

/// Every example's code is valid Rust, and `liectl emit`'s file (its statements written
/// as text) is, but for its comments, what `model!` expands to.
#[test]
fn every_example_emits_valid_rust() {
    for path in common::example_files() {
        let file = common::load(&path);
        let compiled = liectl_dsl::compile(&file, &Default::default()).expect("compiles");
        let code = emit::file(&compiled, &file.name, None).unwrap_or_else(|e| panic!("{}: {e}", file.name));
        let emitted = syn::parse_file(&code).unwrap_or_else(|e| panic!("{}: {e}", file.name));
        let tokens = emit::module(&compiled, &file.name, None);
        let expanded = syn::parse2::<syn::File>(tokens).unwrap_or_else(|e| panic!("{}: {e}", file.name));
        let same = prettyplease::unparse(&emitted) == prettyplease::unparse(&expanded);
        assert!(same, "{}: the emitted file is not the macro's module", file.name);
    }
}

/// The generated code of a MIMO model (the two-masses fixture of `tests/`): A(x) and
/// v - b per output in the program, solved by the runtime's `LawState::finish`.
#[test]
fn mimo_model_code() {
    let path = common::examples_dir().join("../tests/models/two_masses.lie");
    let file = common::load(&path);
    let compiled = liectl_dsl::compile(&file, &Default::default()).expect("compiles");
    let code = emit::file(&compiled, "tests/models/two_masses.lie", Some(Float::F64)).expect("valid Rust");
    assert!(code.contains("Gains::Fl") && code.contains("Gains::Sta") && code.contains("Decoupling::Matrix"));
    insta::assert_snapshot!("two_masses_f64", code);
}

/// Each controller's operations per step and once when the parameters are set, for a
/// model's text.
fn operation_counts(text: &str) -> Vec<(String, usize, usize)> {
    let file = liectl_dsl::source::SourceFile::new("model.lie", text.to_string());
    let compiled = liectl_dsl::compile(&file, &Default::default()).expect("compiles");
    let fixed = compiled.analyzed.model.fixed_symbols();
    compiled
        .ir
        .controllers
        .iter()
        .map(|c| {
            let step = c.program.varying_operation_count(|s| fixed.contains(&s));
            (c.controller.name.clone(), step, c.program.operation_count() - step)
        })
        .collect()
}

/// The text with every `param` made a `const`.
fn all_const(text: &str) -> String {
    text.lines().map(|l| l.replacen("param ", "const ", 1) + "\n").collect()
}

/// Operations per step after CSE of the paper's five laws (what `liectl emit` prints and
/// `docs/performance.md` reports): with runtime-tunable `param`s (per step, and once when
/// they are set) and with every parameter a `const` (folded). The comparison is
/// the FL law: SymPy, SymForce and CasADi at 30, 32 and 29 folded, 55, 49 and 52 with
/// symbolic parameters.
#[test]
fn paper_laws_operation_counts() {
    let text = common::load(&common::examples_dir().join("flexible_joint.lie")).text;
    let expect =
        |rows: &[(&str, usize, usize)]| rows.iter().map(|&(n, a, b)| (n.to_string(), a, b)).collect::<Vec<_>>();
    assert_eq!(
        operation_counts(&text),
        expect(&[("fl", 37, 18), ("ifl", 39, 18), ("sm", 23, 9), ("ism", 25, 9), ("pid", 5, 0)])
    );
    assert_eq!(
        operation_counts(&all_const(&text)),
        expect(&[("fl", 30, 0), ("ifl", 33, 0), ("sm", 21, 0), ("ism", 23, 0), ("pid", 5, 0)])
    );
}

/// A model whose parameters are all `const` is never worse than with `param`s: the
/// two-link arm's laws, folded before anything is derived, come to 493 operations per FL
/// step against 278 with the constants as symbols (before refactoring; 257 refactored,
/// A^-1 in closed form); `compile` derives them both ways and keeps the cheaper. The
/// generated code has no `Params` field for them and writes their numbers, and gives what
/// the `param` version gives.
#[test]
fn constants_never_cost_more_than_parameters() {
    let text = common::load(&common::examples_dir().join("two_link_flexible_arm.lie")).text;
    let consts = all_const(&text);
    let with_params = operation_counts(&text);
    let with_consts = operation_counts(&consts);
    eprintln!("per step, params: {with_params:?}; consts: {with_consts:?}");
    assert_eq!(with_params.len(), with_consts.len());
    for ((name, p, _), (_, c, _)) in with_params.iter().zip(&with_consts) {
        assert!(c <= p, "{name}: {c} operations per step with consts, {p} with params");
    }
    // The counts docs/performance.md and docs/comparison.md report (A^-1 in closed form;
    // 278, 282 and 286 before the programs are refactored).
    let steps: Vec<usize> = with_params.iter().map(|&(_, p, _)| p).collect();
    assert_eq!(steps, [257, 261, 265]);

    let file = liectl_dsl::source::SourceFile::new("two_link_flexible_arm.lie", consts);
    let compiled = liectl_dsl::compile(&file, &Default::default()).expect("compiles");
    assert!(compiled.analyzed.model.const_symbols().count() > 10, "the constants are kept as symbols");
    let code = emit::file(&compiled, "two_link_flexible_arm.lie", Some(Float::F64)).expect("valid Rust");
    let params = code.split("pub struct Params<T>").nth(1).and_then(|s| s.split('}').next()).expect("a Params struct");
    assert!(!params.contains("pub m1"), "no field for a constant: {params}");
}

/// With the constants kept symbolic, the dynamics use their symbols, while the values
/// of parameters and the bounds of intervals (expressions of numbers) still use the numbers.
#[test]
fn symbolic_constants_are_symbols_only_where_the_model_varies() {
    let text = "model c\nconst a = 2\nparam p = 3*a\nstate x in [-a, a]\ninput u in [-a, a]\n\
                der(x) = -a*x + p*u\noutput y = x\ncontroller fl : fl { poly = s + 1 }\n";
    let file = liectl_dsl::source::SourceFile::new("c.lie", text);
    for symbolic in [false, true] {
        let analyzed = liectl_dsl::analyze_with(&file, &Default::default(), symbolic).expect("valid");
        let model = &analyzed.model;
        let f = model.exprs.print(model.f[0]);
        assert_eq!(f.contains('a'), symbolic, "{f}");
        assert_eq!(model.consts[0].symbol.is_some(), symbolic);
        assert_eq!(model.params[0].value.to_f64(), 6.0);
        assert_eq!(model.states[0].range, Some((-2.0, 2.0)));
        assert_eq!(model.default_symbol_values().len(), model.exprs.symbol_count());
        if let Some(s) = model.consts[0].symbol {
            assert_eq!(model.default_symbol_values()[s.0 as usize], 2.0);
            assert!(model.fixed_symbols().contains(&s));
        }
    }
}

/// A constant defined from a later one is checked after it (`model.consts` is in that
/// order); each name still resolves to its own symbol and value.
#[test]
fn symbolic_constants_keep_their_names_in_any_order() {
    let text = "model c\nconst a = 2*b\nconst b = 3\nstate x\ninput u\n\
                der(x) = -a*x + b*u\noutput y = x\ncontroller fl : fl { poly = s + 1 }\n";
    let file = liectl_dsl::source::SourceFile::new("c.lie", text);
    let analyzed = liectl_dsl::analyze_with(&file, &Default::default(), true).expect("valid");
    let model = &analyzed.model;
    let values = model.default_symbol_values();
    let program = model.exprs.program(&[model.f[0], model.g[0][0]]);
    let x = model.states[0].symbol.0 as usize;
    let mut symbols = values.clone();
    symbols[x] = 1.0;
    let mut out = [0.0; 2];
    program.eval_into(&symbols, &mut Vec::new(), &mut out);
    assert_eq!(out, [-6.0, 3.0], "f = {}, g = {}", model.exprs.print(model.f[0]), model.exprs.print(model.g[0][0]));
}

/// Refactoring a program (`liectl_dsl::sym::refactor`) changes how it computes, never
/// what: each example's Lie derivatives and decoupling matrix, lowered, then refactored
/// (twice, as `compile` may), against the expressions evaluated directly at random states
/// and parameters, to 1e-12 of their size. On the two-link arm it must also save
/// operations, as it does in its control laws.
#[test]
fn refactored_programs_compute_the_expressions() {
    use liectl_dsl::sym::{Program, SymbolId, refactor};
    let mut rng = common::Rng(0x9e37_79b9_7f4a_7c15);
    for path in common::example_files() {
        let file = common::load(&path);
        let compiled = liectl_dsl::compile(&file, &Default::default()).expect("compiles");
        let (model, analysis) = (&compiled.analyzed.model, &compiled.analyzed.analysis);
        let mut roots: Vec<_> = analysis.outputs.iter().flat_map(|o| o.lf.iter().copied()).collect();
        roots.extend(analysis.decoupling.iter().flatten());
        let program = Program::build(&model.exprs, &roots);
        let fixed = model.fixed_symbols();
        let varying: Vec<SymbolId> =
            (0..model.exprs.symbol_count() as u32).map(SymbolId).filter(|s| !fixed.contains(s)).collect();
        let (once, _) = refactor(&model.exprs, &program, &varying);
        let (twice, _) = refactor(&model.exprs, &once, &varying);
        if file.name.ends_with("two_link_flexible_arm.lie") {
            assert!(twice.operation_count() < program.operation_count(), "{}", program.operation_count());
        }
        let defaults = model.default_symbol_values();
        for _ in 0..40 {
            // Every symbol within 20% of its default (0 for states: +-1), so parameters vary too.
            let values: Vec<f64> = defaults
                .iter()
                .map(|&v| if v == 0.0 { rng.uniform(-1.0, 1.0) } else { v * rng.uniform(0.8, 1.2) })
                .collect();
            for refactored in [&once, &twice] {
                for (k, (&root, got)) in roots.iter().zip(refactored.eval(&values)).enumerate() {
                    let want = model.exprs.eval_at(root, &values);
                    let scale = want.abs().max(1.0);
                    assert!((got - want).abs() <= 1e-12 * scale, "{}: output {k}: {got} against {want}", file.name);
                }
            }
        }
    }
}
