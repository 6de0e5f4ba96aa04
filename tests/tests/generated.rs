//! `model!`-generated step functions against the `dsl` interpreter (to 1e-12 relative in
//! f64, over whole runs with the integral and twisting states moving), f32 against f64
//! (to 1e-4 at realistic states), and the plant and Lie functions against the analysis.

mod common;

use common::{Rng, close};
use liectl_runtime::{Controller, Real};
use liectl_targets::interpret::Interpreted;
use liectl_tests::flexible_joint as fj;

fn compiled() -> liectl_dsl::Compiled {
    common::compiled("../examples/flexible_joint.lie")
}

/// A random realistic state and reference (angles within a turn, rates within 20 rad/s).
fn sample(rng: &mut Rng) -> ([f64; 4], [f64; 5]) {
    let x = [rng.uniform(-3.0, 3.0), rng.uniform(-20.0, 20.0), rng.uniform(-0.5, 0.5), rng.uniform(-20.0, 20.0)];
    let r = [
        rng.uniform(-2.0, 2.0),
        rng.uniform(-5.0, 5.0),
        rng.uniform(-30.0, 30.0),
        rng.uniform(-300.0, 300.0),
        rng.uniform(-3000.0, 3000.0),
    ];
    (x, r)
}

fn generated(name: &str) -> Box<dyn Controller<f64, 4, 1, 5>> {
    let p = fj::Params::<f64>::default();
    match name {
        "fl" => Box::new(fj::Fl::new(p)),
        "ifl" => Box::new(fj::Ifl::new(p)),
        "sm" => Box::new(fj::Sm::new(p)),
        "ism" => Box::new(fj::Ism::new(p)),
        "pid" => Box::new(fj::Pid::new(p)),
        _ => unreachable!(),
    }
}

#[test]
fn generated_steps_match_the_interpreter() {
    let compiled = compiled();
    let mut rng = Rng(0x1234_5678);
    for name in ["fl", "ifl", "sm", "ism", "pid"] {
        let mut interpreted = Interpreted::new(&compiled, name).unwrap();
        let mut generated_controller = generated(name);
        let mut worst: f64 = 0.0;
        for step in 0..2000 {
            let (x, r) = sample(&mut rng);
            let mut u = [0.0];
            let status = interpreted.step(&x, &r, 1e-3, &mut u);
            let v = generated_controller.step(&x, &r, 1e-3);
            assert_eq!(status, generated_controller.status(), "{name} step {step}");
            assert!(close(u[0], v[0], 1e-12), "{name} step {step}: interpreter {} generated {}", u[0], v[0]);
            let (a, b) = (interpreted.telemetry(), generated_controller.telemetry());
            for (what, p, q) in [
                ("unsaturated", a.unsaturated, b.unsaturated),
                ("sigma", a.sigma, b.sigma),
                ("integral", a.integral, b.integral),
                ("twisting", a.twisting, b.twisting),
            ] {
                assert!(close(p, q, 1e-12), "{name} step {step}: {what} {p} vs {q}");
                if p != q {
                    worst = worst.max((p - q).abs() / p.abs().max(q.abs()));
                }
            }
        }
        eprintln!("{name}: worst relative difference {worst:e} over 2000 steps");
    }
}

#[test]
fn f32_steps_agree_with_f64_at_realistic_states() {
    let mut rng = Rng(99);
    let p32 = fj::Params::<f32>::default();
    let p64 = fj::Params::<f64>::default();
    let mut worst: f64 = 0.0;
    for _ in 0..2000 {
        // On the trajectory, give or take tracking errors of a few milliradians: the
        // reference is the state's own y*, y*', ... perturbed.
        let (x, _) = sample(&mut rng);
        let lie = fj::lie(&p64, &x);
        let mut r = [0.0; 5];
        for k in 0..5 {
            r[k] = lie.lf[k] + rng.uniform(-3e-3, 3e-3) * 10f64.powi(k as i32);
        }
        let x32 = x.map(|v| v as f32);
        let r32 = r.map(|v| v as f32);
        // One step from rest: the law itself, with no history to amplify rounding.
        let u64 = fj::Fl::new(p64).step(&x, &r, 1e-3)[0];
        let u32 = fj::Fl::new(p32).step(&x32, &r32, 1e-3)[0] as f64;
        let unsat64 = {
            let mut c = fj::Fl::new(p64);
            c.step(&x, &r, 1e-3);
            c.telemetry().unsaturated
        };
        let unsat32 = {
            let mut c = fj::Fl::new(p32);
            c.step(&x32, &r32, 1e-3);
            c.telemetry().unsaturated as f64
        };
        // Relative to the input's size or 1 V, whichever is larger: the f32 inputs
        // themselves are only good to 6e-8, which the gains (4e6 on e_0) amplify to
        // about 2e-5 V, whatever the arithmetic.
        assert!((u64 - u32).abs() <= 1e-4 * u64.abs().max(1.0), "{u64} vs {u32}");
        // The unsaturated law, before clamping, is where rounding shows.
        let rel = (unsat64 - unsat32).abs() / unsat64.abs().max(1.0);
        worst = worst.max(rel);
        assert!(rel < 1e-4, "{unsat64} vs {unsat32}");
    }
    eprintln!("fl f32 vs f64: worst relative difference {worst:e}");
}

#[test]
fn plant_and_lie_functions_match_the_analysis() {
    let compiled = compiled();
    let model = &compiled.analyzed.model;
    let out = &compiled.analyzed.analysis.outputs[0];
    let mut rng = Rng(5);
    let p = fj::Params::<f64>::default();
    for _ in 0..200 {
        let (x, _) = sample(&mut rng);
        let u = [rng.uniform(-24.0, 24.0)];
        let mut values = model.default_symbol_values();
        for (s, v) in model.states.iter().zip(x) {
            values[s.symbol.0 as usize] = v;
        }
        values[model.inputs[0].symbol.0 as usize] = u[0];
        let xdot = fj::dynamics(&p, &x, &u);
        for i in 0..4 {
            let f = model.exprs.eval_at(model.f[i], &values);
            let g = model.exprs.eval_at(model.g[0][i], &values);
            // Relative to the terms' size: the sum may cancel.
            let scale = f.abs() + (g * u[0]).abs();
            assert!((xdot[i] - (f + g * u[0])).abs() <= 1e-12 * scale, "x'[{i}]");
        }
        let lie = fj::lie(&p, &x);
        for k in 0..5 {
            assert!(close(lie.lf[k], model.exprs.eval_at(out.lf[k], &values), 1e-12), "L_f^{k} h");
        }
        assert!(close(lie.decoupling[0][0], model.exprs.eval_at(out.lg_lf[0], &values), 1e-12));
        assert_eq!(fj::output(&p, &x)[0], x[0] + x[2]);
    }
    assert_eq!(fj::RELATIVE_DEGREE, [4]);
    assert_eq!(fj::REF_LEN, 5);
    assert_eq!(fj::INPUT_LIMITS, [(-24.0, 24.0)]);
    let _ = f64::ZERO;
}

#[test]
fn faults_give_the_safe_output_and_a_flag() {
    let mut c = fj::Fl::new(fj::Params::<f64>::default());
    let u = c.step(&[f64::NAN, 0.0, 0.0, 0.0], &[0.0; 5], 1e-3);
    assert_eq!(u, [0.0]);
    assert!(c.status().contains(liectl_runtime::Status::NON_FINITE));
    // ks = 0 makes L_g L_f^3 h = ks*N*kt/(Ja*Jb*Rm) vanish: singular, safe, flagged.
    let p = fj::Params::<f64> { ks: 0.0, ..Default::default() };
    let mut c = fj::Ism::new(p);
    let u = c.step(&[0.1, 0.0, 0.0, 0.0], &[0.0; 5], 1e-3);
    assert_eq!(u, [0.0]);
    assert!(c.status().contains(liectl_runtime::Status::SINGULAR));
    assert_eq!(c.telemetry().twisting, 0.0, "states do not move on a fault");
    // A large error saturates at the declared ±24 V.
    let mut c = fj::Fl::new(fj::Params::<f64>::default());
    let u = c.step(&[1.0, 0.0, 0.0, 0.0], &[0.0; 5], 1e-3);
    assert_eq!(u, [-24.0]);
    assert!(c.status().contains(liectl_runtime::Status::SATURATED));
}

/// The paper's arm under `name`, from rest to 0.1 rad held (1 ms sampling, RK4 of the
/// generated plant), with the measurement replaced by `outlier` at sample `at`: the
/// trajectory of (x, u, integral) per sample.
fn regulate(name: &str, samples: usize, outlier: Option<(usize, [f64; 4])>) -> Vec<([f64; 4], f64, f64)> {
    let p = fj::Params::<f64>::default();
    let mut c = generated(name);
    let (dt, mut x) = (1e-3, [0.0; 4]);
    let reference = [0.1, 0.0, 0.0, 0.0, 0.0];
    let mut out = Vec::with_capacity(samples);
    for k in 0..samples {
        let measured = match outlier {
            Some((at, m)) if at == k => m,
            _ => x,
        };
        let u = c.step(&measured, &reference, dt);
        let f = |x: &[f64; 4]| fj::dynamics(&p, x, &u);
        let add = |x: &[f64; 4], d: &[f64; 4], h: f64| core::array::from_fn::<f64, 4, _>(|i| x[i] + h * d[i]);
        let k1 = f(&x);
        let k2 = f(&add(&x, &k1, dt / 2.0));
        let k3 = f(&add(&x, &k2, dt / 2.0));
        let k4 = f(&add(&x, &k3, dt));
        x = core::array::from_fn(|i| x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
        out.push((x, u[0], c.telemetry().integral));
    }
    out
}

#[test]
fn one_outlier_sample_does_not_wind_up_the_integrals() {
    // A measurement of 1e300 in any state for one sample, 1 s into holding 0.1 rad: the
    // sample gives a saturated input, the integral and twisting states do not take it in,
    // and the arm is back on the undisturbed trajectory soon after.
    for name in ["ifl", "ism", "pid"] {
        let nominal = regulate(name, 3000, None);
        for i in 0..4 {
            let mut outlier = [0.0; 4];
            outlier[i] = 1e300;
            let hit = regulate(name, 3000, Some((1000, outlier)));
            let (before, after) = (nominal[1000].2, hit[1000].2);
            assert!((after - before).abs() <= 1e-3, "{name}, x{i}: the integral went from {before:e} to {after:e}");
            let worst = (1100..3000).map(|k| (hit[k].0[0] - nominal[k].0[0]).abs()).fold(0.0, f64::max);
            assert!(worst < 1e-2, "{name}, x{i}: still {worst:e} rad off 100 ms after the outlier");
            let end = (hit[2999].0[0] - nominal[2999].0[0]).abs();
            assert!(end < 1e-4, "{name}, x{i}: {end:e} rad off at the end");
        }
    }
}

#[test]
fn a_bad_sample_time_is_flagged_and_moves_no_state() {
    use liectl_runtime::Status;
    let x = [0.05, 0.3, 0.01, -0.2];
    let reference = [0.1, 0.0, 0.0, 0.0, 0.0];
    for name in ["fl", "ifl", "sm", "ism", "pid"] {
        for dt in [0.0, -1e-3, f64::NAN, f64::INFINITY, 1e9] {
            let mut c = generated(name);
            for _ in 0..10 {
                c.step(&x, &reference, 1e-3);
            }
            let before = c.telemetry();
            let u = c.step(&x, &reference, dt);
            assert_eq!(u, [0.0], "{name}, dt = {dt}: the safe output");
            assert!(c.status().contains(Status::BAD_DT), "{name}, dt = {dt}: {}", c.status());
            let after = c.telemetry();
            assert_eq!((after.integral, after.twisting), (before.integral, before.twisting), "{name}, dt = {dt}");
            // The next good sample runs as if the bad one had not been.
            c.step(&x, &reference, 1e-3);
            assert!(!c.status().contains(Status::BAD_DT));
        }
    }
}

/// A law through `sign` and `abs` (Coulomb friction and quadratic drag, compensated):
/// the generated steps against the interpreter, with v = 0 exactly (where `sign` is 0) in
/// a quarter of the samples.
#[test]
fn steps_through_sign_and_abs_match_the_interpreter() {
    use liectl_tests::coulomb_friction as cf;
    let compiled = common::compiled("models/coulomb_friction.lie");
    let p = cf::Params::<f64>::default();
    let mut rng = Rng(0xc0);
    let mut sample = || {
        let v = if rng.uniform(0.0, 1.0) < 0.25 { 0.0 } else { rng.uniform(-2.0, 2.0) };
        let x = [rng.uniform(-1.0, 1.0), v];
        let r = [rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)];
        (x, r)
    };
    let fl = common::compare(&compiled, "fl", cf::Fl::new(p), cf::Fl::telemetries, cf::Fl::rcond, &mut sample, 1000);
    assert!(fl > 500, "fl: {fl} clean steps of 1000");
    common::compare(&compiled, "sm", cf::Sm::new(p), cf::Sm::telemetries, cf::Sm::rcond, &mut sample, 1000);
    // The friction is compensated: at v = 0 the law adds nothing for it, elsewhere c.
    let mut fl = cf::Fl::new(p);
    let at = |fl: &mut cf::Fl<f64>, v: f64| fl.step(&[0.0, v], &[0.0, v, 0.0], 1e-3)[0];
    let (still, moving) = (at(&mut fl, 0.0), at(&mut fl, 1e-9));
    assert!((moving - still - p.c).abs() < 1e-6, "still {still}, moving {moving}");
}
