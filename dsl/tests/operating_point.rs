//! The `operating` line: the zero-dynamics check linearizes at the declared point, not at
//! the origin.

mod common;

use liectl_dsl::lie::Options;
use liectl_dsl::source::SourceFile;
use liectl_dsl::zero_dynamics::{Stability, Verdict, ZeroDynamics};
use std::f64::consts::PI;

/// A pendulum-like link with one internal state z, for y = x1 (relative degree 2, n = 3):
///
///   x1' = x2,  x2' = -a sin(x1) + z + u,  z' = -cos(x1) z + b u.
///
/// Holding y at a constant x10 (x2 = 0, x2' = 0) takes u = a sin(x10) - z, which leaves
///
///   z' = -cos(x10) z + b (a sin(x10) - z) = -(cos(x10) + b) z + a b sin(x10):
///
/// the zero dynamics are linear in z, with the one eigenvalue -(cos(x10) + b), at the
/// equilibrium z0 = a b sin(x10) / (cos(x10) + b), held by u0 = a sin(x10) - z0. With
/// a = 2, b = 1/2: at the origin -(1 + 1/2) = -1.5 (stable); at x10 = pi, -(-1 + 1/2) =
/// +0.5 (unstable); at x10 = pi/3, -(1/2 + 1/2) = -1, with z0 = sin(pi/3) and u0 =
/// 2 sin(pi/3) - sin(pi/3) = sin(pi/3).
///
/// (The linearization agrees: Z = ker [C; CA] = span e3, M = CA^2 = row 2 of A, whose z
/// entry is 1, so Q = A33 - b M3 = -cos(x10) - b.)
fn model(operating: &str) -> String {
    format!(
        "model link\nparam a = 2\nparam b = 0.5\nstate x1, x2, z\ninput u\n\
         der(x1) = x2\nder(x2) = -a*sin(x1) + z + u\nder(z) = -cos(x1)*z + b*u\n\
         output y = x1\n{operating}\n"
    )
}

fn zero_dynamics(text: &str, options: &Options) -> (ZeroDynamics, String) {
    let file = SourceFile::new("link.lie", text);
    let a = liectl_dsl::analyze(&file, options)
        .unwrap_or_else(|d| panic!("{}", liectl_dsl::diag::render_plain(&file, d.iter())));
    assert_eq!(a.analysis.relative_degree, [2]);
    let zero = a.analysis.zero_dynamics.clone().expect("zero dynamics");
    assert_eq!(zero.dimension, 1);
    // The warning's note is the sentence `describe` gives.
    let warning = a.diagnostics.warnings().find(|d| d.message.contains("zero dynamics")).expect("the warning");
    let note = zero.describe(&a.model);
    assert!(warning.notes.contains(&note), "{:?} lacks {note}", warning.notes);
    (zero, note)
}

#[track_caller]
fn eigenvalue(zero: &ZeroDynamics) -> (f64, Stability) {
    let Verdict::Eigenvalues { values, stability } = &zero.verdict else { panic!("{:?}", zero.verdict) };
    assert_eq!(values.len(), 1, "{values:?}");
    assert_eq!(values[0].1, 0.0, "{values:?}");
    (values[0].0, *stability)
}

#[test]
fn without_an_operating_line_the_check_is_at_the_origin() {
    let (zero, note) = zero_dynamics(&model(""), &Options::default());
    assert_eq!(zero.state, [0.0, 0.0, 0.0]);
    assert_eq!(zero.input, [0.0]);
    let (lambda, stability) = eigenvalue(&zero);
    assert!((lambda - -1.5).abs() < 1e-9, "{lambda}");
    assert_eq!(stability, Stability::AsymptoticallyStable);
    assert!(note.starts_with("linearized at x = 0 (u = 0), the zero dynamics have the eigenvalue -1.5"), "{note}");
    // Naming the origin is the same check.
    let (declared, _) = zero_dynamics(&model("operating x1 = 0"), &Options::default());
    assert_eq!(declared, zero);
}

#[test]
fn the_same_model_is_unstable_at_a_declared_point() {
    let (zero, note) = zero_dynamics(&model("operating x1 = pi"), &Options::default());
    assert_eq!(zero.state, [PI, 0.0, 0.0]);
    // u0 = a sin(pi) - 0, which is 0 up to the rounding of sin(pi): printed as 0.
    assert_eq!(zero.input, [0.0]);
    let (lambda, stability) = eigenvalue(&zero);
    assert!((lambda - 0.5).abs() < 1e-9, "{lambda}");
    assert_eq!(stability, Stability::Unstable);
    assert!(
        note.starts_with(
            "linearized at x1 = 3.1416, x2 = 0, z = 0 (u = 0), the zero dynamics have the eigenvalue 0.5: unstable"
        ),
        "{note}"
    );
}

#[test]
fn a_point_off_the_origin_with_an_input_that_holds_it() {
    // z0 = a b sin(x10) / (cos(x10) + b), written in the parameters: `--param` moves it.
    let operating = "operating x1 = pi/3, z = a*b*sin(pi/3)/(cos(pi/3) + b)";
    let s = (PI / 3.0).sin();
    for (a, options, printed) in [
        (2.0, Options::default(), "z = 0.866 (u = 0.866)"),
        (3.0, Options { params: vec![("a".into(), 3.0)], ..Options::default() }, "z = 1.299 (u = 1.299)"),
    ] {
        let (zero, note) = zero_dynamics(&model(operating), &options);
        let z0 = a * 0.5 * s / ((PI / 3.0).cos() + 0.5);
        assert!((zero.state[0] - PI / 3.0).abs() < 1e-15 && zero.state[1] == 0.0, "{:?}", zero.state);
        assert!((zero.state[2] - z0).abs() < 1e-12, "{:?}, expected z0 = {z0}", zero.state);
        // u0 = a sin(x10) - z0.
        assert!((zero.input[0] - (a * s - z0)).abs() < 1e-12, "{:?}", zero.input);
        let (lambda, stability) = eigenvalue(&zero);
        assert!((lambda - -1.0).abs() < 1e-9, "{lambda}");
        assert_eq!(stability, Stability::AsymptoticallyStable);
        let expected = format!(
            "linearized at x1 = 1.0472, x2 = 0, {printed}, the zero dynamics have the eigenvalue -1: asymptotically stable"
        );
        assert!(note.starts_with(&expected), "{note}");
    }
}

#[test]
fn a_declared_point_that_is_not_an_equilibrium_gets_no_verdict() {
    // At x1 = pi/2, z = 0: f(x0) = (0, -a, 0), g = (0, 1, b). The least-squares input is
    // u = a/(1 + b^2) = 1.6, which leaves the residual (0, -a b^2, a b)/(1 + b^2) =
    // (0, -0.4, 0.8): no constant input holds the point.
    let (zero, note) = zero_dynamics(&model("operating x1 = pi/2"), &Options::default());
    let Verdict::NotAnEquilibrium { residual } = zero.verdict else { panic!("{:?}", zero.verdict) };
    assert!((residual - 0.8).abs() < 1e-12, "{residual}");
    assert!(!zero.is_stable());
    assert_eq!(
        note,
        "the operating point x1 = 1.5708, x2 = 0, z = 0 is not an equilibrium (|f(x0) + g(x0) u| is at least 0.8 \
         for every constant u), so their stability was not checked"
    );
}

#[test]
fn a_rate_can_be_named() {
    // A Lagrangian model's rate states are written `q'` here too.
    let text = "model cart\nparam k = 1\ncoords q\nstate z\ninput u\n\
                lagrangian { L = q'^2/2 - k*q^2/2; force q = u }\n\
                der(z) = -z + q'\noutput y = q\noperating q' = 0, q = 0\n";
    let (zero, _) = zero_dynamics(text, &Options::default());
    assert_eq!(zero.state, [0.0, 0.0, 0.0]);
    // z' = -z + q' with q' held at 0: the eigenvalue -1.
    let (lambda, _) = eigenvalue(&zero);
    assert!((lambda - -1.0).abs() < 1e-9, "{lambda}");
}

#[test]
fn a_point_outside_a_declared_range_is_a_warning_at_the_value() {
    let text = model("operating x1 = pi").replace("state x1, x2, z", "state x1 in [-1, 1], x2, z");
    let file = SourceFile::new("link.lie", text);
    let a = liectl_dsl::analyze(&file, &Options::default())
        .unwrap_or_else(|d| panic!("{}", liectl_dsl::diag::render_plain(&file, d.iter())));
    let rendered = liectl_dsl::diag::render_plain(&file, a.diagnostics.iter());
    assert!(rendered.contains("warning: the operating value of `x1` is outside its declared range"), "{rendered}");
    assert!(rendered.contains("link.lie:10:16"), "{rendered}");
    assert!(rendered.contains("this is 3.1416"), "{rendered}");
    assert!(rendered.contains("`x1` is declared in [-1, 1]"), "{rendered}");
    // The check still runs at the declared point: +0.5, unstable, as without the range.
    let (value, stability) = eigenvalue(a.analysis.zero_dynamics.as_ref().expect("zero dynamics"));
    assert!((value - 0.5).abs() < 1e-9, "{value}");
    assert_eq!(stability, Stability::Unstable);
}
