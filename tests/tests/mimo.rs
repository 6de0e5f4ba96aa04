//! The `model!`-generated MIMO steps (u = A(x)^-1 (v - b(x))) against the interpreter, to
//! 1e-12 relative in f64 over runs with the integral and twisting states moving, for
//! Spong's two-link arm (relative degree (4, 4)) and the two-masses fixture; and the step
//! near and at a singular decoupling matrix: `SINGULAR`, every input at its safe output.

mod common;

use common::{Rng, compare, compiled};
use liectl_runtime::Status;
use liectl_targets::interpret::Interpreted;
use liectl_tests::four_channels as four;
use liectl_tests::three_inputs as three;
use liectl_tests::two_link_flexible_arm as arm;
use liectl_tests::two_masses as masses;

/// A state of the arm within its declared box, and a reference near the state's own
/// outputs (so that the law's inputs stay in a realistic range and only some saturate).
fn arm_sample(rng: &mut Rng) -> ([f64; 8], [f64; 10]) {
    let mut x = [0.0; 8];
    for (i, v) in x.iter_mut().enumerate() {
        *v = if i % 2 == 0 { rng.uniform(-3.0, 3.0) } else { rng.uniform(-5.0, 5.0) };
    }
    let p = arm::Params::<f64>::default();
    let lie = arm::lie(&p, &x);
    let mut r = [0.0; 10];
    for (k, v) in r.iter_mut().enumerate() {
        *v = lie.lf[k] + rng.uniform(-1e-2, 1e-2) * 10f64.powi((k % 5) as i32);
    }
    (x, r)
}

#[test]
fn two_link_generated_steps_match_the_interpreter() {
    let compiled = compiled("../examples/two_link_flexible_arm.lie");
    let p = arm::Params::<f64>::default();
    let mut rng = Rng(0x2_1i64 as u64 ^ 0x9e37_79b9);
    let mut sample = || arm_sample(&mut rng);
    let clean = compare(&compiled, "fl", arm::Fl::new(p), arm::Fl::telemetries, arm::Fl::rcond, &mut sample, 2000);
    // Most steps solve without a flag: the test exercises the law, not only its faults.
    assert!(clean > 1000, "fl: {clean} clean steps of 2000");
    compare(&compiled, "ifl", arm::Ifl::new(p), arm::Ifl::telemetries, arm::Ifl::rcond, &mut sample, 2000);
    compare(&compiled, "sta", arm::Sta::new(p), arm::Sta::telemetries, arm::Sta::rcond, &mut sample, 2000);
}

// Only the FL law of the all-`const` arm is compared.
#[allow(dead_code)]
mod consts {
    include!(concat!(env!("OUT_DIR"), "/two_link_consts_emitted.rs"));
}

#[test]
fn the_arm_with_every_parameter_const_steps_as_with_params() {
    // Its laws are derived with the constants as symbols (fewer operations than folding
    // them first: dsl/tests/codegen.rs), their numbers written into the code.
    use consts::two_link_flexible_arm::Fl;
    let p = arm::Params::<f64>::default();
    let mut with_params = arm::Fl::new(p);
    let mut with_consts = Fl::new(Default::default());
    let mut rng = Rng(0x5eed);
    for step in 0..2000 {
        let (x, r) = arm_sample(&mut rng);
        let (a, b) = (with_params.step(&x, &r, 1e-3), with_consts.step(&x, &r, 1e-3));
        assert_eq!(with_params.status(), with_consts.status(), "step {step}");
        // The two derivations order some sums differently, and u = A^-1 (v - b) cancels
        // terms of order 10^3 into inputs of order 1 (or less): agreement is to 1e-12 of
        // an input's scale, 1 (the inputs are limited to +-10), not of its value.
        for i in 0..2 {
            let scale = a[i].abs().max(1.0);
            assert!(
                (a[i] - b[i]).abs() <= 1e-12 * scale,
                "step {step}: u{i} {} with params, {} with consts",
                a[i],
                b[i]
            );
        }
    }
    // And the interpreter, which reads the constants' values from the model, agrees.
    let consts_text = std::fs::read_to_string(concat!(env!("OUT_DIR"), "/two_link_consts.lie")).unwrap();
    let file = liectl_dsl::source::SourceFile::new("two_link_consts.lie", consts_text);
    let compiled = liectl_dsl::compile(&file, &Default::default()).unwrap();
    assert!(compiled.analyzed.model.params.is_empty() && compiled.analyzed.model.const_symbols().count() > 10);
    compare(
        &compiled,
        "fl",
        Fl::new(Default::default()),
        Fl::telemetries,
        Fl::rcond,
        &mut || arm_sample(&mut rng),
        500,
    );
}

#[test]
fn two_masses_generated_steps_match_the_interpreter() {
    let compiled = compiled("models/two_masses.lie");
    let p = masses::Params::<f64>::default();
    let mut rng = Rng(77);
    // x1 across the singular line x1 = 1, so some steps are SINGULAR.
    let mut sample = || {
        let x = [rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0)];
        let r = [rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), 0.0, rng.uniform(-1.0, 1.0), 0.0, 0.0];
        (x, r)
    };
    let fl =
        compare(&compiled, "fl", masses::Fl::new(p), masses::Fl::telemetries, masses::Fl::rcond, &mut sample, 2000);
    assert!(fl > 1000, "{fl}");
    compare(&compiled, "ifl", masses::Ifl::new(p), masses::Ifl::telemetries, masses::Ifl::rcond, &mut sample, 2000);
    compare(&compiled, "sta", masses::Sta::new(p), masses::Sta::telemetries, masses::Sta::rcond, &mut sample, 2000);
}

/// A state in [-2, 2]^N and a reference in [-1, 1]^R, for the models of `tests/models`.
fn uniform_sample<const N: usize, const R: usize>(rng: &mut Rng) -> ([f64; N], [f64; R]) {
    let x = std::array::from_fn(|_| rng.uniform(-2.0, 2.0));
    let r = std::array::from_fn(|_| rng.uniform(-1.0, 1.0));
    (x, r)
}

#[test]
fn three_input_steps_match_the_interpreter_with_the_closed_form_inverse() {
    // A 3x3 A = adj(D) / det D, whose inverse D the steps compute (`Decoupling::Inverse`):
    // the runtime's 3x3 condition estimate from A^-1, and with the integrals the
    // anti-windup through A^-1's columns.
    let compiled = compiled("models/three_inputs.lie");
    assert!(compiled.ir.controllers.iter().all(|c| c.inverse));
    let p = three::Params::<f64>::default();
    let mut rng = Rng(3);
    let mut sample = || uniform_sample(&mut rng);
    let clean =
        compare(&compiled, "fl", three::Fl::new(p), three::Fl::telemetries, three::Fl::rcond, &mut sample, 2000);
    assert!(clean > 1000, "{clean}");
    compare(&compiled, "ifl", three::Ifl::new(p), three::Ifl::telemetries, three::Ifl::rcond, &mut sample, 2000);
    // u = D (v - b): A u = v - b, checked with A's own values.
    let mut c = three::Fl::new(p);
    let x = [0.3, -0.2, 0.5];
    let r = [0.1, 0.2, -0.2, 0.1, 0.05, 0.3];
    let u = c.step(&x, &r, 1e-3);
    let lie = three::lie(&p, &x);
    for i in 0..3 {
        let v = r[2 * i + 1] - f64::from(i as u8 + 1) * (lie.lf[2 * i] - r[2 * i]);
        let achieved = lie.lf[2 * i + 1] + (0..3).map(|j| lie.decoupling[i][j] * u[j]).sum::<f64>();
        assert!((achieved - v).abs() < 1e-12, "y{}' = {achieved}, v = {v}", i + 1);
    }
}

#[test]
fn four_channel_steps_match_the_interpreter_through_the_lu() {
    // A 4x4 decoupling matrix: the runtime's LU with partial pivoting, not the closed form.
    let compiled = compiled("models/four_channels.lie");
    let p = four::Params::<f64>::default();
    let mut rng = Rng(4);
    let mut sample = || uniform_sample(&mut rng);
    let clean = compare(&compiled, "fl", four::Fl::new(p), four::Fl::telemetries, four::Fl::rcond, &mut sample, 2000);
    assert!(clean > 1000, "{clean}");
    compare(&compiled, "sta", four::Sta::new(p), four::Sta::telemetries, four::Sta::rcond, &mut sample, 2000);
    // u = A^-1 (v - b) with v_i = y_i*' - 3 e_i, checked against the plant: A u = v - b.
    let mut c = four::Fl::new(p);
    let x = [0.3, -0.2, 0.5, 0.1];
    let r = [0.1, 0.0, -0.2, 0.1, 0.0, 0.3, 0.2, -0.1];
    let u = c.step(&x, &r, 1e-3);
    let lie = four::lie(&p, &x);
    for i in 0..4 {
        let v = r[2 * i + 1] - 3.0 * (lie.lf[2 * i] - r[2 * i]);
        let achieved = lie.lf[2 * i + 1] + (0..4).map(|j| lie.decoupling[i][j] * u[j]).sum::<f64>();
        assert!((achieved - v).abs() < 1e-12, "y{}' = {achieved}, v = {v}", i + 1);
    }
}

#[test]
fn the_two_link_law_decouples_the_outputs() {
    // u = A^-1 (v - b) makes y_i^(4) = v_i: with the law's u, the plant's fourth
    // derivatives (L_f^4 y + A u, from the generated `lie`) are the v the gains ask for.
    let p = arm::Params::<f64>::default();
    let mut rng = Rng(3);
    for _ in 0..200 {
        let (x, r) = arm_sample(&mut rng);
        let mut c = arm::Fl::new(p);
        c.step(&x, &r, 1e-3);
        if !c.status().is_empty() {
            continue;
        }
        let u = [c.telemetries()[0].unsaturated, c.telemetries()[1].unsaturated];
        let lie = arm::lie(&p, &x);
        let gains = [[50625.0, 13500.0, 1350.0, 60.0], [160000.0, 32000.0, 2400.0, 80.0]];
        for i in 0..2 {
            let y4 = lie.lf[5 * i + 4] + lie.decoupling[i][0] * u[0] + lie.decoupling[i][1] * u[1];
            let v = r[5 * i + 4] - (0..4).map(|k| gains[i][k] * (lie.lf[5 * i + k] - r[5 * i + k])).sum::<f64>();
            let scale = lie.lf[5 * i + 4].abs() + v.abs() + 1.0;
            assert!((y4 - v).abs() < 1e-9 * scale, "y{}'''' = {y4}, v = {v}", i + 1);
        }
    }
    assert_eq!(arm::REF_LEN, 10);
    assert_eq!(arm::RELATIVE_DEGREE, [4, 4]);
    assert_eq!(arm::INPUT_LIMITS, [(-10.0, 10.0), (-10.0, 10.0)]);
}

#[test]
fn a_near_singular_decoupling_matrix_gives_the_safe_output_and_a_flag() {
    let p = masses::Params::<f64>::default();
    let r = [0.5, 0.0, 0.0, 0.2, 0.0, 0.0];
    // A = [1/m1, 0; 1/m1, x1 - 1]: rcond = |x1 - 1| / (1/m1 + |x1 - 1|) / (m1 + ...) ~ d/2 for
    // small d = x1 - 1. At d = 1e-3 it is solved; at 1e-9 (below min_rcond = 1e-6) and at 0
    // it is SINGULAR: u1 at its safe output 1 (0 clamped into [1, 5]), u2 at 0.
    let mut c = masses::Fl::new(p);
    c.step(&[1.0 + 1e-3, 0.0, 0.0, 0.0], &r, 1e-3);
    assert!(!c.status().contains(Status::SINGULAR), "{}", c.status());
    assert!(c.rcond() > 1e-4 && c.rcond() < 1e-3, "{}", c.rcond());
    for d in [1e-9, 1e-13, 0.0, -1e-9] {
        let u = c.step(&[1.0 + d, 0.0, 0.0, 0.0], &r, 1e-3);
        assert_eq!(u, [1.0, 0.0], "d = {d}");
        assert_eq!(c.status(), Status::SINGULAR, "d = {d}");
        assert!(c.rcond() < 1e-6 && c.rcond().is_finite(), "d = {d}: {}", c.rcond());
    }
    // The integral and twisting states do not move on a singular step.
    let mut ifl = masses::Ifl::new(p);
    ifl.step(&[1.0, 0.0, 0.0, 0.0], &r, 1e-3);
    assert_eq!(ifl.status(), Status::SINGULAR);
    assert_eq!(ifl.telemetries().map(|t| t.integral), [0.0, 0.0]);
    let mut sta = masses::Sta::new(p);
    sta.step(&[1.0, 0.0, 0.0, 0.0], &r, 1e-3);
    assert_eq!(sta.status(), Status::SINGULAR);
    assert_eq!(sta.telemetries().map(|t| t.twisting), [0.0, 0.0]);
    // NaN in the state: NON_FINITE, the safe outputs.
    let u = c.step(&[f64::NAN, 0.0, 0.0, 0.0], &r, 1e-3);
    assert_eq!((u, c.status()), ([1.0, 0.0], Status::NON_FINITE));
    // The interpreter agrees on the flags.
    let compiled = compiled("models/two_masses.lie");
    let mut interpreted = Interpreted::new(&compiled, "fl").unwrap();
    let mut u = [0.0; 2];
    assert_eq!(interpreted.step(&[1.0 + 1e-9, 0.0, 0.0, 0.0], &r, 1e-3, &mut u), Status::SINGULAR);
    assert_eq!(u, [1.0, 0.0]);
}

/// A stiffness set to 0 decouples a motor from its link: A(x) loses a row, and the
/// closed-form A^-1 the step computes divides by k1 = 0. The step flags it `SINGULAR`
/// with the safe outputs, as a solve would, and so does the interpreter.
#[test]
fn a_zero_stiffness_is_a_singular_decoupling_matrix() {
    let (x, r) = arm_sample(&mut Rng(5));
    let p = arm::Params::<f64> { k1: 0.0, ..Default::default() };
    let compiled = compiled("../examples/two_link_flexible_arm.lie");
    let mut fl = arm::Fl::new(p);
    let mut sta = arm::Sta::new(p);
    for (u, status) in [(fl.step(&x, &r, 1e-3), fl.status()), (sta.step(&x, &r, 1e-3), sta.status())] {
        assert_eq!((u, status), ([0.0, 0.0], Status::SINGULAR));
    }
    let mut interpreted = Interpreted::new(&compiled, "fl").unwrap();
    assert!(interpreted.set_param("k1", 0.0));
    let mut u = [1.0; 2];
    assert_eq!(interpreted.step(&x, &r, 1e-3, &mut u), Status::SINGULAR);
    assert_eq!(u, [0.0, 0.0]);
    // Back to the file's stiffness: solved again.
    fl.set_params(arm::Params::default());
    fl.step(&x, &r, 1e-3);
    assert!(!fl.status().contains(Status::SINGULAR), "{}", fl.status());
}

#[test]
fn f32_two_link_steps_agree_with_f64() {
    let p32 = arm::Params::<f32>::default();
    let p64 = arm::Params::<f64>::default();
    let mut rng = Rng(11);
    let mut worst: f64 = 0.0;
    for _ in 0..500 {
        let (x, r) = arm_sample(&mut rng);
        let mut c64 = arm::Fl::new(p64);
        let mut c32 = arm::Fl::new(p32);
        c64.step(&x, &r, 1e-3);
        c32.step(&x.map(|v| v as f32), &r.map(|v| v as f32), 1e-3);
        assert_eq!(c64.status().contains(Status::SINGULAR), c32.status().contains(Status::SINGULAR));
        for i in 0..2 {
            let (a, b) = (c64.telemetries()[i].unsaturated, c32.telemetries()[i].unsaturated as f64);
            // The f32 state alone is good to 6e-8 relative, which L_f^4 h and the gains
            // (1.6e5 on e_0) amplify: relative to the input's size or 1 N m.
            let rel = (a - b).abs() / a.abs().max(1.0);
            worst = worst.max(rel);
            assert!(rel < 1e-3, "{a} vs {b}");
        }
    }
    eprintln!("two-link fl f32 vs f64: worst relative difference {worst:e}");
}

#[test]
fn a_bad_sample_time_stops_a_mimo_step_and_its_interpreter() {
    let (x, r) = arm_sample(&mut Rng(9));
    let compiled = compiled("../examples/two_link_flexible_arm.lie");
    for dt in [0.0, -1e-3, f64::NAN, 1e9] {
        let mut ifl = arm::Ifl::new(arm::Params::<f64>::default());
        ifl.step(&x, &r, 1e-3);
        let before = ifl.telemetries();
        assert_eq!(ifl.step(&x, &r, dt), [0.0, 0.0]);
        assert_eq!(ifl.status(), Status::BAD_DT, "dt = {dt}");
        let after = ifl.telemetries();
        assert!(before.iter().zip(&after).all(|(b, a)| b.integral == a.integral), "dt = {dt}: the integrals moved");
        let mut interpreted = Interpreted::new(&compiled, "ifl").unwrap();
        let mut u = [1.0; 2];
        assert_eq!(interpreted.step(&x, &r, dt, &mut u), Status::BAD_DT, "dt = {dt}");
        assert_eq!(u, [0.0, 0.0]);
    }
}
