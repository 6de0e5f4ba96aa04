//! `liectl_dsl::trim`: the equilibrium nearest a guess, against closed forms derived by
//! hand (not by the symbolic engine), with states or inputs held, from rounded starting
//! points; and the errors where there is none.

use liectl_dsl::source::SourceFile;
use liectl_dsl::trim::{TrimError, trim};

fn analyzed(text: &str) -> liectl_dsl::Analyzed {
    let file = SourceFile::new("trim.lie", text);
    liectl_dsl::analyze(&file, &Default::default())
        .unwrap_or_else(|d| panic!("{}", liectl_dsl::diag::render_plain(&file, d.iter())))
}

/// Two tanks in cascade, the first fed by a pump: at rest, a1 sqrt(2 g h1) = k v and
/// a2 sqrt(2 g h2) = a1 sqrt(2 g h1), so h1 = h2 (a2/a1)^2 and v = a2 sqrt(2 g h2) / k.
const TANKS: &str = "model tanks
param A1 = 28
param A2 = 32
param a1 = 0.071
param a2 = 0.057
param k = 3.33
const g0 = 981
state h1 in [0.1, 40], h2 in [0.1, 40]
input v in [0, 12]
der(h1) = (k*v - a1*sqrt(2*g0*h1))/A1
der(h2) = (a1*sqrt(2*g0*h1) - a2*sqrt(2*g0*h2))/A2
output y = h2
operating h1 = 12.4, h2 = 12.7
";

#[test]
fn a_level_held_gives_the_other_level_and_the_pump_voltage() {
    let a = analyzed(TANKS);
    let values = a.model.default_symbol_values();
    // From the rounded textbook levels (not an equilibrium), h2 held at 12.7.
    let t = trim(&a.model, &values, &[12.4, 12.7], &[0.0], &[false, true, false]).expect("an equilibrium");
    let (a1, a2, k, g) = (0.071f64, 0.057f64, 3.33, 981.0);
    let h1 = 12.7 * (a2 / a1).powi(2);
    let v = a2 * (2.0 * g * 12.7f64).sqrt() / k;
    assert!((t.state[0] - h1).abs() < 1e-10 && t.state[1] == 12.7, "{t:?}");
    assert!((t.input[0] - v).abs() < 1e-10, "{t:?}");
    assert!(t.residual < 1e-12 && t.iterations < 20, "{t:?}");
    // The linearization of a cascade is triangular: its eigenvalues are its diagonal,
    // -a_i sqrt(2 g) / (2 A_i sqrt(h_i)).
    let expected =
        [-a1 * (2.0 * g).sqrt() / (2.0 * 28.0 * h1.sqrt()), -a2 * (2.0 * g).sqrt() / (2.0 * 32.0 * 12.7f64.sqrt())];
    let mut found: Vec<f64> = t
        .eigenvalues
        .expect("eigenvalues")
        .iter()
        .map(|&(re, im)| {
            assert_eq!(im, 0.0);
            re
        })
        .collect();
    found.sort_by(f64::total_cmp);
    let mut expected = expected.to_vec();
    expected.sort_by(f64::total_cmp);
    for (f, e) in found.iter().zip(&expected) {
        assert!((f - e).abs() < 1e-12, "{found:?} {expected:?}");
    }
}

#[test]
fn the_input_held_gives_the_levels_it_holds() {
    let a = analyzed(TANKS);
    let values = a.model.default_symbol_values();
    let t = trim(&a.model, &values, &[12.4, 12.7], &[3.0], &[false, false, true]).expect("an equilibrium");
    let (a1, a2, k, g) = (0.071f64, 0.057f64, 3.33, 981.0);
    let h1 = (k * 3.0 / a1).powi(2) / (2.0 * g);
    let h2 = (k * 3.0 / a2).powi(2) / (2.0 * g);
    assert!((t.state[0] - h1).abs() < 1e-9 && (t.state[1] - h2).abs() < 1e-9, "{t:?} {h1} {h2}");
}

/// A pendulum held at an angle: w = 0 and u = m g l sin(theta); nothing else held, the
/// input is found with the velocity (the nearest equilibrium to w = 0.3 is w = 0).
#[test]
fn a_pendulum_held_at_an_angle() {
    let text = "model pendulum
param m = 0.5
param l = 0.3
param b = 0.1
const g0 = 9.81
state theta, w
input u
der(theta) = w
der(w) = -g0/l*sin(theta) - b*w + u/(m*l^2)
output y = theta
";
    let a = analyzed(text);
    let values = a.model.default_symbol_values();
    let t = trim(&a.model, &values, &[0.5, 0.3], &[0.0], &[true, false, false]).expect("an equilibrium");
    assert!(t.state[1].abs() < 1e-13, "{t:?}");
    assert!((t.input[0] - 0.5 * 9.81 * 0.3 * 0.5f64.sin()).abs() < 1e-12, "{t:?}");
}

#[test]
fn a_model_without_an_equilibrium_says_so() {
    // x' = 1 + x^2 + u, u held at 0, is never 0.
    let a = analyzed("model none\nstate x\ninput u\nder(x) = 1 + x^2 + u\noutput y = x\n");
    let values = a.model.default_symbol_values();
    let e = trim(&a.model, &values, &[0.5], &[0.0], &[false, true]).expect_err("no equilibrium");
    assert!(matches!(e, TrimError::NotConverged { residual, .. } if residual >= 1.0), "{e:?}");
    assert!(e.to_string().starts_with("no equilibrium found: the residual"), "{e}");
    // 1/x at x = 0: not finite where it starts.
    let a = analyzed("model pole\nstate x\ninput u\nder(x) = 1/x + u\noutput y = x\n");
    let values = a.model.default_symbol_values();
    let e = trim(&a.model, &values, &[0.0], &[0.0], &[false, true]).expect_err("not finite");
    assert_eq!(e, TrimError::NotFinite { iterations: 0 });
}

/// `operating ... trim`: the rounded textbook levels are a guess, and the zero dynamics
/// are linearized at the equilibrium nearest them. With y = h1 (relative degree 1) they
/// are h2's, whose eigenvalue there is -a2 sqrt(2 g) / (2 A2 sqrt(h2)); without `trim`
/// the levels are not an equilibrium and no verdict is given.
#[test]
fn an_operating_line_ending_in_trim_is_a_guess() {
    use liectl_dsl::zero_dynamics::Verdict;
    let with_output = TANKS.replace("output y = h2", "output y = h1");
    let untrimmed = analyzed(&with_output);
    let zero = untrimmed.analysis.zero_dynamics.as_ref().expect("zero dynamics");
    assert!(matches!(zero.verdict, Verdict::NotAnEquilibrium { .. }), "{zero:?}");
    let trimmed =
        analyzed(&with_output.replace("operating h1 = 12.4, h2 = 12.7", "operating h1 = 12.4, h2 = 12.7 trim"));
    let zero = trimmed.analysis.zero_dynamics.as_ref().expect("zero dynamics");
    let (h1, h2) = (zero.state[0], zero.state[1]);
    let (a1, a2, g) = (0.071f64, 0.057f64, 981.0f64);
    assert!((h1 - h2 * (a2 / a1).powi(2)).abs() < 1e-9, "{zero:?}");
    assert!((h1 - 12.4).abs() < 4.5 && (h2 - 12.7).abs() < 4.5, "near the guess: {zero:?}");
    let Verdict::Eigenvalues { values, .. } = &zero.verdict else { panic!("{zero:?}") };
    let expected = -a2 * (2.0 * g).sqrt() / (2.0 * 32.0 * h2.sqrt());
    assert_eq!(values.len(), 1);
    assert!((values[0].0 - expected).abs() < 1e-9 && values[0].1 == 0.0, "{values:?} against {expected}");
}
