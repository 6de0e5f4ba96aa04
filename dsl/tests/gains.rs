//! The gains of the paper's five controllers, against the polynomials expanded by hand
//! here (the paper's own expansions, eqs 9 and 15, have typos; docs/paper.md).

mod common;

use liectl_dsl::sym::Number;
use liectl_dsl::synth::Law;

fn coefficients(law: &Law) -> Vec<f64> {
    match law {
        Law::Fl(fl) => fl.poly[0].coefficients.iter().map(|c| c.to_f64()).collect(),
        Law::Sta(sta) => sta.surface[0].coefficients.iter().map(|c| c.to_f64()).collect(),
        Law::Pid(_) => unreachable!(),
    }
}

/// (s^2 + 2 xi w s + w^2)^2 = s^4 + 4 xi w s^3 + (4 xi^2 w^2 + 2 w^2) s^2 + 4 xi w^3 s + w^4,
/// lowest power first.
fn squared_quadratic(xi: f64, w: f64) -> Vec<f64> {
    vec![w.powi(4), 4.0 * xi * w.powi(3), 4.0 * xi * xi * w * w + 2.0 * w * w, 4.0 * xi * w, 1.0]
}

/// (s + p) times a polynomial given lowest power first.
fn times_s_plus(p: f64, c: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; c.len() + 1];
    for (k, &ck) in c.iter().enumerate() {
        out[k] += p * ck;
        out[k + 1] += ck;
    }
    out
}

#[track_caller]
fn assert_close(got: &[f64], expected: &[f64]) {
    assert_eq!(got.len(), expected.len(), "{got:?} {expected:?}");
    assert!(got.iter().zip(expected).all(|(g, e)| (g - e).abs() <= 1e-12 * e.abs()), "{got:?} {expected:?}");
}

#[test]
fn paper_gains() {
    let file = common::load(&common::examples_dir().join("flexible_joint.lie"));
    let a = common::analyzed(&file);
    let by_name = |n: &str| a.controllers.iter().find(|c| c.name == n).unwrap_or_else(|| panic!("{n}"));
    // FL: xi = 1.4, w = 45: k0..k3 = 4100625, 510300, 19926, 252.
    assert_close(&coefficients(&by_name("fl").law), &squared_quadratic(1.4, 45.0));
    assert_eq!(coefficients(&by_name("fl").law), [4100625.0, 510300.0, 19926.0, 252.0, 1.0]);
    // IFL: (s + 20)(s^2 + 2*2.5*30 s + 30^2)^2.
    let ifl = times_s_plus(20.0, &squared_quadratic(2.5, 30.0));
    assert_close(&coefficients(&by_name("ifl").law), &ifl);
    // SM: (s^2 + 2*1.4*25 s + 25^2)(s + 20), eq (11): alpha = (p w^2, w^2 + 2 p xi w, p + 2 xi w).
    let (p, xi, w) = (20.0, 1.4, 25.0);
    assert_close(&coefficients(&by_name("sm").law), &[p * w * w, w * w + 2.0 * p * xi * w, p + 2.0 * xi * w, 1.0]);
    // ISM: (s^2 + 2*1.5*20 s + 20^2)^2, the correct form of eq (15).
    assert_close(&coefficients(&by_name("ism").law), &squared_quadratic(1.5, 20.0));
    let Law::Sta(ism) = &by_name("ism").law else { panic!() };
    assert_eq!((ism.w[0], ism.a[0], ism.equivalent), (Number::int(2789600), Number::int(7000), false));
    let Law::Pid(pid) = &by_name("pid").law else { panic!() };
    assert_eq!((pid.kp.to_f64(), pid.ki.to_f64(), pid.kd.to_f64(), pid.on_name.as_str()), (40.0, 10.0, 2.0, "theta1"));
    // The exact expansion: 2*1.4*45 is 126 exactly, not 125.99999999999999.
    let Law::Fl(fl) = &by_name("fl").law else { panic!() };
    assert_eq!(fl.poly[0].coefficients[3], Number::int(252));
}

/// Proposition 1's design from `delta`: the gains make Q0 + delta Q1 the identity (the
/// condition the proof sets), exactly.
#[test]
fn super_twisting_gains_from_delta() {
    let text = "model m\nstate x, v\ninput u\nder(x) = v\nder(v) = u\noutput y = x\n\
                controller c : sta { surface = s + 5; delta = 10; kappa1 = 200; kappa2 = 3 }\n";
    let file = liectl_dsl::source::SourceFile::new("m.lie", text);
    let a = common::analyzed(&file);
    let Law::Sta(sta) = &a.controllers[0].law else { panic!() };
    let (delta, k1, k2) = (Number::int(10), Number::int(200), Number::int(3));
    let k3 = k2.sub(Number::ONE).div(Number::int(2).mul(delta));
    let (w, a_gain) = (sta.w[0], sta.a[0]);
    // Q0 = [a k1 - W k2, -(k1 + a k2 - W k3)/2; ., k2], Q1 = [k2 - 2 k3, 0; 0, -2 k3].
    let q11 = a_gain.mul(k1).sub(w.mul(k2)).add(delta.mul(k2.sub(Number::int(2).mul(k3))));
    let q12 = k1.add(a_gain.mul(k2)).sub(w.mul(k3));
    let q22 = k2.sub(Number::int(2).mul(delta).mul(k3));
    assert_eq!((q11, q12, q22), (Number::ONE, Number::ZERO, Number::ONE));
    // The choice is reported.
    let note = a.diagnostics.notes().next().expect("a note").message.clone();
    assert!(note.contains("from `delta` = 10"), "{note}");
}

#[test]
fn a_shared_delta_is_reported_once_in_decimals() {
    let file = liectl_dsl::source::SourceFile::new(
        "two.lie",
        "model two\nstate x1, v1, x2, v2\ninput u1, u2\nder(x1) = v1\nder(v1) = u1 + 0.1*u2\nder(x2) = v2\nder(v2) = u2\noutput y1 = x1\noutput y2 = x2\ncontroller sm : sta { surface = s + 7; delta = 3 }\n",
    );
    let analyzed = liectl_dsl::analyze(&file, &liectl_dsl::lie::Options::default()).unwrap();
    let notes: Vec<&str> = analyzed
        .diagnostics
        .iter()
        .map(|d| d.message.as_str())
        .filter(|m| m.contains("Proposition 1") || m.contains("from `delta`"))
        .collect();
    assert_eq!(notes, ["super-twisting gains of `sm` from `delta` = 3: a = 23.8333, W = 574"]);
}
