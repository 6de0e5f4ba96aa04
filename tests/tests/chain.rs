//! The benchmark family (`tests/chain.rs`): the planar N-link arm with N elastic joints,
//! written out explicitly (M(q) q'' = b over `let`s, solved by the adjugate) and as a
//! Lagrangian. Checked against each other, against the hand-written two-link example,
//! and against Taylor-mode differentiation of the interpreted vector field (none of the
//! symbolic engine's derivatives); the emitted steps against the interpreter.

mod common;
#[path = "common/taylor.rs"]
mod taylor;

use common::{Rng, close};
use liectl_dsl::Compiled;
use liectl_dsl::source::SourceFile;
use liectl_tests::chain::{self, Form};

fn compile(name: &str, text: String) -> Compiled {
    let file = SourceFile::new(name, text);
    liectl_dsl::compile(&file, &Default::default()).unwrap_or_else(|d| panic!("{name}: {d:?}"))
}

fn generated(n: usize, form: Form) -> Compiled {
    let name = format!("chain{n}{}", if form == Form::Lagrangian { "_el" } else { "" });
    let text = chain::model(n, form, &name);
    compile(&name, text)
}

/// Every symbol's value: the file's parameters, the state `x` (in model order), the
/// inputs `u`.
fn values(c: &Compiled, x: &[f64], u: &[f64]) -> Vec<f64> {
    let model = &c.analyzed.model;
    let mut v = model.default_symbol_values();
    for (s, &xi) in model.states.iter().zip(x) {
        v[s.symbol.0 as usize] = xi;
    }
    for (s, &ui) in model.inputs.iter().zip(u) {
        v[s.symbol.0 as usize] = ui;
    }
    v
}

/// x' = f(x) + g(x) u at `x`, `u`, through the interpreted plant.
fn rates(c: &Compiled, x: &[f64], u: &[f64]) -> Vec<f64> {
    c.ir.dynamics.eval(&values(c, x, u))
}

/// A state in the arm's box: angles within ±1 rad of the horizontal, rates within ±2.
fn state(rng: &mut Rng, n: usize) -> Vec<f64> {
    (0..4 * n).map(|i| if i % 2 == 0 { rng.uniform(-1.0, 1.0) } else { rng.uniform(-2.0, 2.0) }).collect()
}

/// The shipped three-link example is what the generator writes.
#[test]
fn the_three_link_example_is_the_generated_chain() {
    let path = format!("{}/../examples/three_link_flexible_arm.lie", env!("CARGO_MANIFEST_DIR"));
    let shipped = std::fs::read_to_string(path).unwrap();
    assert_eq!(shipped, chain::model(3, Form::Explicit, "three_link_flexible_arm"), "regenerate it (see its header)");
}

/// N = 2 in both forms is `examples/two_link_flexible_arm.lie`, written by hand from
/// Spong's paper: the same x' at random states and inputs (the states are in the same
/// order; the Lagrangian form's rates are named q1', ...).
#[test]
fn two_links_are_the_two_link_example() {
    let path = format!("{}/../examples/two_link_flexible_arm.lie", env!("CARGO_MANIFEST_DIR"));
    let example = compile("two_link_flexible_arm.lie", std::fs::read_to_string(path).unwrap());
    let mut rng = Rng(0x2_11);
    for form in [Form::Explicit, Form::Lagrangian] {
        let chain = generated(2, form);
        for _ in 0..200 {
            let x = state(&mut rng, 2);
            let u = [rng.uniform(-10.0, 10.0), rng.uniform(-10.0, 10.0)];
            let (a, b) = (rates(&chain, &x, &u), rates(&example, &x, &u));
            for i in 0..8 {
                assert!(close(a[i], b[i], 1e-12), "{form:?} x'[{i}] at {x:?}: {} against {}", a[i], b[i]);
            }
        }
    }
}

/// The explicit form (derived by hand in tests/chain.rs) and the Lagrangian form
/// (derived by liectl's Euler-Lagrange front end) are the same arm, N = 1..4.
#[test]
fn both_forms_are_the_same_arm() {
    let mut rng = Rng(0x2_22);
    for n in 1..=4 {
        let (explicit, lagrangian) = (generated(n, Form::Explicit), generated(n, Form::Lagrangian));
        for _ in 0..100 {
            let x = state(&mut rng, n);
            let u: Vec<f64> = (0..n).map(|_| rng.uniform(-10.0, 10.0)).collect();
            let (a, b) = (rates(&explicit, &x, &u), rates(&lagrangian, &x, &u));
            for i in 0..4 * n {
                assert!(close(a[i], b[i], 1e-9), "N = {n}, x'[{i}] at {x:?}: {} against {}", a[i], b[i]);
            }
        }
    }
}

/// L_f^k h (k = 0..4) and the decoupling matrix of every output, as derived, against the
/// output's time derivatives along the interpreted vector field by Taylor-mode
/// differentiation (u = 0 for L_f^k h; u = e_j adds column j of A to L_f^4 h): N = 1..4,
/// both forms, at random states.
#[test]
fn lie_derivatives_agree_with_taylor_series() {
    let mut rng = Rng(0x2_33);
    for n in 1..=4 {
        for form in [Form::Explicit, Form::Lagrangian] {
            let c = generated(n, form);
            let model = &c.analyzed.model;
            let states: Vec<usize> = model.states.iter().map(|s| s.symbol.0 as usize).collect();
            assert_eq!(c.analyzed.analysis.relative_degree, vec![4; n]);
            for _ in 0..20 {
                let x = state(&mut rng, n);
                let derived = c.ir.lie.eval(&values(&c, &x, &vec![0.0; n]));
                let (lf, a) = derived.split_at(5 * n);
                let free =
                    taylor::output_derivatives(&c.ir.dynamics, &c.ir.output, &values(&c, &x, &vec![0.0; n]), &states);
                for i in 0..n {
                    for k in 0..5 {
                        let (got, want) = (lf[5 * i + k], free[i][k]);
                        assert!(close(got, want, 1e-8), "N = {n} {form:?}: L_f^{k} y{} = {got}, Taylor {want}", i + 1);
                    }
                }
                for j in 0..n {
                    let mut u = vec![0.0; n];
                    u[j] = 1.0;
                    let driven = taylor::output_derivatives(&c.ir.dynamics, &c.ir.output, &values(&c, &x, &u), &states);
                    for i in 0..n {
                        // Below the relative degree the input does not show.
                        for k in 0..4 {
                            assert!(
                                close(driven[i][k], free[i][k], 1e-9),
                                "N = {n}: y{}^({k}) moved by u{}",
                                i + 1,
                                j + 1
                            );
                        }
                        let want = driven[i][4] - free[i][4];
                        let scale = driven[i][4].abs().max(free[i][4].abs()).max(want.abs());
                        let got = a[n * i + j];
                        assert!(
                            (got - want).abs() <= 1e-8 * scale,
                            "N = {n} {form:?}: A[{i}][{j}] = {got}, Taylor {want}"
                        );
                    }
                }
            }
        }
    }
}

// Only the FL law of the four-link chain is compared.
#[allow(dead_code)]
mod emitted4 {
    include!(concat!(env!("OUT_DIR"), "/chain4_emitted.rs"));
}

/// A state near the horizontal and a reference near the state's own outputs (each
/// derivative within a few percent of its order's scale), so that most steps solve
/// without saturating.
fn chain_sample<const N: usize, const R: usize>(
    rng: &mut Rng,
    lie: impl Fn(&[f64; N]) -> Vec<f64>,
) -> ([f64; N], [f64; R]) {
    let x: [f64; N] = std::array::from_fn(|i| if i % 2 == 0 { rng.uniform(-0.5, 0.5) } else { rng.uniform(-1.0, 1.0) });
    let lf = lie(&x);
    let r = std::array::from_fn(|k| lf[k] + rng.uniform(-1e-2, 1e-2) * 10f64.powi((k % 5) as i32));
    (x, r)
}

/// The emitted FL, IFL and STA steps of the three-link example (`model!`) and the FL step
/// of the four-link chain (`liectl emit`'s file) against the interpreter, to 1e-12.
#[test]
fn emitted_steps_match_the_interpreter() {
    use liectl_tests::three_link_flexible_arm as arm3;
    let path = format!("{}/../examples/three_link_flexible_arm.lie", env!("CARGO_MANIFEST_DIR"));
    let compiled = compile("three_link_flexible_arm.lie", std::fs::read_to_string(path).unwrap());
    let p = arm3::Params::<f64>::default();
    let mut rng = Rng(0x3_11);
    let mut sample = || chain_sample::<12, 15>(&mut rng, |x| arm3::lie(&p, x).lf.to_vec());
    let clean =
        common::compare(&compiled, "fl", arm3::Fl::new(p), arm3::Fl::telemetries, arm3::Fl::rcond, &mut sample, 500);
    assert!(clean > 250, "fl: {clean} clean steps of 500");
    common::compare(&compiled, "ifl", arm3::Ifl::new(p), arm3::Ifl::telemetries, arm3::Ifl::rcond, &mut sample, 500);
    common::compare(&compiled, "sta", arm3::Sta::new(p), arm3::Sta::telemetries, arm3::Sta::rcond, &mut sample, 500);

    use emitted4::chain4 as arm4;
    let compiled = generated(4, Form::Explicit);
    let p = arm4::Params::<f64>::default();
    let mut sample = || chain_sample::<16, 20>(&mut rng, |x| arm4::lie(&p, x).lf.to_vec());
    let clean =
        common::compare(&compiled, "fl", arm4::Fl::new(p), arm4::Fl::telemetries, arm4::Fl::rcond, &mut sample, 500);
    assert!(clean > 250, "chain4 fl: {clean} clean steps of 500");
}

/// The same law from CasADi (`scripts/casadi/run.sh`: the model transcribed let by let,
/// its Lie derivatives by `jtimes`, u = A^-1 (v - b) by `ca.solve`): u at the state the
/// comparison times, q_i = 0.3 - 0.1 i, w_i = 0.2, th_i = q_i + 0.01, v_i = -0.1, r = 0.
#[test]
fn the_law_is_casadi_s() {
    use liectl_tests::three_link_flexible_arm as arm3;
    let casadi = [-5.410904519754833, -2.8402879446251124, -0.5447524054475454];
    let x: [f64; 12] = std::array::from_fn(|k| match (k / 6, k % 2) {
        (0, 0) => 0.3 - 0.1 * (k / 2) as f64,
        (0, _) => 0.2,
        (_, 0) => 0.3 - 0.1 * ((k - 6) / 2) as f64 + 0.01,
        _ => -0.1,
    });
    let mut fl = arm3::Fl::new(arm3::Params::default());
    let u = fl.step(&x, &[0.0; 15], 1e-3);
    assert!(fl.status().is_empty(), "{:?}", fl.status());
    for i in 0..3 {
        assert!(close(u[i], casadi[i], 1e-12), "u{}: liectl {} CasADi {}", i + 1, u[i], casadi[i]);
    }
}

/// The jets against the series of known functions, at x(t) = 0.3 + t.
#[test]
fn taylor_series_of_known_functions() {
    use liectl_dsl::sym::Func;
    use taylor::{Jet, ORDER};
    // t -> x(t) = 0.3 + t: sin, exp, ln, sqrt, atan against their own series.
    let x = Jet([0.3, 1.0, 0.0, 0.0, 0.0]);
    let d = 1e-12;
    let close = |a: Jet, f: &dyn Fn(f64) -> f64, derivs: [f64; ORDER]| {
        for k in 0..ORDER {
            let fact: f64 = (1..=k).map(|i| i as f64).product();
            assert!((a.0[k] * fact - derivs[k]).abs() < 1e-9 * derivs[k].abs().max(1.0), "{k}: {a:?}");
        }
        assert!((a.0[0] - f(0.3)).abs() < d);
    };
    let (s, c) = (0.3f64.sin(), 0.3f64.cos());
    close(x.call(Func::Sin), &f64::sin, [s, c, -s, -c, s]);
    let e = 0.3f64.exp();
    close(x.call(Func::Exp), &f64::exp, [e; ORDER]);
    close(x.call(Func::Ln), &f64::ln, [0.3f64.ln(), 1.0 / 0.3, -1.0 / 0.09, 2.0 / 0.027, -6.0 / 0.0081]);
    let r = 0.3f64.sqrt();
    close(x.sqrt(), &f64::sqrt, [r, 0.5 / r, -0.25 / (r * 0.3), 0.375 / (r * 0.09), -0.9375 / (r * 0.027)]);
}
