//! Several inputs and outputs: vector relative degree, the decoupling matrix, its
//! determinant, and where it vanishes.

mod common;

use liectl_dsl::lie::Singularity;
use liectl_dsl::source::SourceFile;
use liectl_dsl::sym::ExprId;
use liectl_dsl::zero_dynamics::{Stability, Verdict};

fn model(input_gain: &str) -> String {
    format!(
        "model two_masses\n\
         param k = 3\nparam m1 = 2\n\
         state x1, v1, x2, v2\n\
         input u1, u2\n\
         f = [v1, -k*(x1 - x2), v2, k*(x1 - x2)]\n\
         g1 = [0, 1/m1, 0, 0]\n\
         g2 = [0, 0, 0, {input_gain}]\n\
         output y1 = x1\n\
         output y2 = x1 + x2\n"
    )
}

#[test]
fn decoupling_matrix_and_vector_relative_degree() {
    let file = SourceFile::new("mimo.lie", model("1 + x1^2"));
    let a = common::analyzed(&file);
    let ex = &a.model.exprs;
    assert_eq!(a.analysis.relative_degree, [2, 2]);
    assert!(a.analysis.full_state_linearizable);
    let printed: Vec<Vec<String>> =
        a.analysis.decoupling.iter().map(|row| row.iter().map(|&e| ex.print(e)).collect()).collect();
    assert_eq!(printed, [["1/m1", "0"], ["1/m1", "x1^2 + 1"]]);
    let det = a.analysis.determinant.expect("2x2 has a determinant");
    assert_eq!(ex.print(det), "1/m1 + x1^2/m1");
    assert_eq!(a.analysis.singularity, Singularity::None);
}

#[test]
fn a_decoupling_matrix_that_turns_singular_is_found() {
    let file = SourceFile::new("mimo.lie", model("x1 - 1"));
    let a = common::analyzed(&file);
    let Singularity::SignChange { at } = &a.analysis.singularity else { panic!("{:?}", a.analysis.singularity) };
    // det = (x1 - 1)/m1 vanishes at x1 = 1.
    assert!((at[0] - 1.0).abs() < 1e-9, "{at:?}");
    let warning = a.diagnostics.warnings().map(|d| d.message.clone()).collect::<Vec<_>>().join("\n");
    assert!(warning.contains("determinant of the decoupling matrix changes sign"), "{warning}");
    // The zero set as a formula: the factor of the states, not the sampled point.
    let notes: Vec<&String> = a.diagnostics.warnings().flat_map(|d| &d.notes).collect();
    assert!(notes.iter().any(|n| n.as_str() == "it vanishes exactly where `x1 - 1` = 0"), "{notes:?}");
}

/// A decoupling term that is a product: each factor of the states vanishes on its own
/// (`cos(th)`, `z`), a constant factor and a denominator never do.
#[test]
fn a_singular_set_is_reported_as_the_factors_that_vanish() {
    let text = "model tilt\nparam r = 2\nstate x, z in [-3, 3], th in [-3, 3]\ninput u\n\
                der(x) = r*z*cos(th)*u/(1 + th^2)\nder(z) = 1\nder(th) = 1\noutput y = x\n";
    let file = SourceFile::new("tilt.lie", text);
    let a = common::analyzed(&file);
    let notes: Vec<&String> = a.diagnostics.warnings().flat_map(|d| &d.notes).collect();
    let set = notes.iter().find(|n| n.starts_with("it vanishes exactly where")).expect("the zero set");
    assert!(set.contains("`z` = 0") && set.contains("`cos(th)` = 0") && !set.contains("`r`"), "{set}");
    assert!(!set.contains("1 + th^2") && !set.contains("th^2 + 1"), "{set}");
}

#[test]
fn more_outputs_than_inputs_is_analysed_with_a_warning() {
    let text = "model m\nstate x, v\ninput u\nder(x) = v\nder(v) = u\noutput p = x\noutput q = v\n";
    let file = SourceFile::new("m.lie", text);
    let a = common::analyzed(&file);
    assert_eq!(a.analysis.relative_degree, [2, 1]);
    assert!(!a.analysis.full_state_linearizable);
    assert!(a.diagnostics.warnings().any(|d| d.message.contains("not square")));
}

/// The eigenvalues of the linearized zero dynamics, or the verdict's Debug form.
fn zero_dynamics(text: &str) -> (Vec<(f64, f64)>, Stability) {
    let file = SourceFile::new("zd.lie", text);
    let a = common::analyzed(&file);
    let zero = a.analysis.zero_dynamics.expect("zero dynamics");
    assert_eq!(zero.dimension, a.analysis.zero_dynamics_dimension);
    let Verdict::Eigenvalues { values, stability } = zero.verdict else { panic!("{:?}", zero.verdict) };
    // The warning states them.
    let warning = a.diagnostics.warnings().find(|d| d.message.contains("zero dynamics")).expect("the warning");
    assert!(warning.notes.iter().any(|n| n.contains("eigenvalue")), "{:?}", warning.notes);
    (values, stability)
}

#[test]
fn zero_dynamics_of_the_collocated_arm_are_an_undamped_pendulum() {
    // With theta1 held at 0 (so omega1 = omega1' = 0, which takes beta V = -ks/Jb theta2),
    // der(omega2) = -ks/Ja theta2 - m g0 l/(2 Ja) sin(theta2): linearized, theta2'' =
    // -(ks + m g0 l/2)/Ja theta2, eigenvalues ±i sqrt((ks + m g0 l/2)/Ja).
    let text = std::fs::read_to_string(common::examples_dir().join("flexible_joint_collocated.lie")).unwrap();
    let (values, stability) = zero_dynamics(&text);
    let (ks, m, g0, l, ja) = (4.0, 0.1633, 9.81, 0.5, 0.0136f64);
    let w = ((ks + m * g0 * l / 2.0) / ja).sqrt();
    assert_eq!(values.len(), 2);
    for (&(re, im), expected) in values.iter().zip([w, -w]) {
        assert!(re.abs() < 1e-9 && (im - expected).abs() < 1e-9 * w, "{values:?}, expected ±{w}i");
    }
    assert_eq!(stability, Stability::Critical);
}

#[test]
fn a_non_minimum_phase_zero_is_found_unstable() {
    // y/u = (s - 1)/((s + 1)(s + 2)) in controllable form: with y = x2 - x1 held at 0,
    // x2 = x1 and x1' = x2 = x1: the zero dynamics are x1' = x1, eigenvalue +1.
    let text = "model nmp\nstate x1, x2\ninput u\nder(x1) = x2\nder(x2) = -2*x1 - 3*x2 + u\noutput y = x2 - x1\n";
    let (values, stability) = zero_dynamics(text);
    assert_eq!(values.len(), 1);
    assert!((values[0].0 - 1.0).abs() < 1e-12 && values[0].1 == 0.0, "{values:?}");
    assert_eq!(stability, Stability::Unstable);
    // The same zero with the sign flipped, y = x2 + x1: s + 1, eigenvalue -1, stable, and
    // a nonlinear term that vanishes at 0 to first order changes nothing.
    let text = "model mp\nstate x1, x2\ninput u\nder(x1) = x2 + x1^3\nder(x2) = -2*x1 - 3*x2 + u\noutput y = x2 + x1\n";
    let (values, stability) = zero_dynamics(text);
    assert!((values[0].0 + 1.0).abs() < 1e-12, "{values:?}");
    assert_eq!(stability, Stability::AsymptoticallyStable);
}

#[test]
fn mimo_zero_dynamics_at_an_operating_point_that_needs_an_input() {
    // y1 = x1 (relative degree 2), y2 = v2 (1): one internal state, x2. Holding y2 = v2 = 0
    // leaves x2' = -a x2 + b: the equilibrium has u0 from f + g u0 = 0 (here u1 = k*0,
    // u2 = ...), and the zero dynamics' eigenvalue is -a = -0.5.
    let text = "model zd2\nparam k = 3\nparam a = 0.5\nstate x1, v1, x2, v2\ninput u1, u2\n\
                der(x1) = v1\nder(v1) = -k*(x1 - x2) + u1\nder(x2) = v2 - a*x2\nder(v2) = k*(x1 - x2) - 2 + u2\n\
                output y1 = x1\noutput y2 = v2\n";
    let file = SourceFile::new("zd2.lie", text);
    let a = common::analyzed(&file);
    assert_eq!(a.analysis.relative_degree, [2, 1]);
    let zero = a.analysis.zero_dynamics.clone().expect("zero dynamics");
    // f(0) = [0, 0, 0, -2]: u0 = (0, 2).
    assert!((zero.input[0]).abs() < 1e-12 && (zero.input[1] - 2.0).abs() < 1e-12, "{:?}", zero.input);
    let Verdict::Eigenvalues { values, stability } = zero.verdict else { panic!("{:?}", zero.verdict) };
    assert!(values.len() == 1 && (values[0].0 + 0.5).abs() < 1e-12, "{values:?}");
    assert_eq!(stability, Stability::AsymptoticallyStable);
}

#[test]
fn an_origin_that_is_not_an_equilibrium_gets_no_verdict() {
    // x1' = 1 at the origin, and the input cannot cancel it.
    let text = "model ne\nstate x1, x2\ninput u\nder(x1) = 1 + x2\nder(x2) = u\noutput y = x2\n";
    let file = SourceFile::new("ne.lie", text);
    let a = common::analyzed(&file);
    let zero = a.analysis.zero_dynamics.clone().expect("zero dynamics");
    assert!(matches!(zero.verdict, Verdict::NotAnEquilibrium { residual } if (residual - 1.0).abs() < 1e-12));
    let warning = a.diagnostics.warnings().find(|d| d.message.contains("zero dynamics")).unwrap();
    assert!(warning.notes.iter().any(|n| n.contains("not an equilibrium")), "{:?}", warning.notes);
}

/// A^-1 at random states and parameters (every parameter scaled by a factor in
/// [0.5, 2], so that the identity behind the closed form is checked for other values than
/// the file's) times A is the identity.
fn assert_inverse(a: &liectl_dsl::Analyzed, points: usize) {
    let ex = &a.model.exprs;
    let inverse = a.analysis.inverse.as_ref().expect("a closed-form inverse");
    let m = inverse.len();
    let mut rng = common::Rng(0x1_2345);
    let defaults = a.model.default_symbol_values();
    for _ in 0..points {
        let mut values = defaults.clone();
        for p in &a.model.params {
            values[p.symbol.0 as usize] *= rng.uniform(0.5, 2.0);
        }
        for s in &a.model.states {
            values[s.symbol.0 as usize] = rng.uniform(-3.0, 3.0);
        }
        let at = |e: ExprId| ex.eval_at(e, &values);
        for i in 0..m {
            for j in 0..m {
                let product: f64 = (0..m).map(|k| at(inverse[i][k]) * at(a.analysis.decoupling[k][j])).sum();
                let scale: f64 = (0..m).map(|k| (at(inverse[i][k]) * at(a.analysis.decoupling[k][j])).abs()).sum();
                let expected = if i == j { 1.0 } else { 0.0 };
                assert!((product - expected).abs() <= 1e-13 * scale.max(1.0), "({i}, {j}): {product}");
            }
        }
    }
}

/// The two-link arm's A(x) = D(q2)^-1 diag(k1/J1, k2/J2): its inverse is found in
/// closed form, diag(J1/k1, J2/k2) D(q2), from the model as written and from its
/// Lagrangian, and the controllers' steps compute it instead of A (no solve at run time).
#[test]
fn the_two_link_arm_s_decoupling_matrix_has_a_closed_form_inverse() {
    for name in ["two_link_flexible_arm.lie", "two_link_flexible_arm_el.lie"] {
        let file = common::load(&common::examples_dir().join(name));
        let a = common::analyzed(&file);
        assert_inverse(&a, 200);
        let printed: Vec<String> =
            a.analysis.inverse.as_ref().unwrap().iter().flatten().map(|&e| a.model.exprs.print(e)).collect();
        if name == "two_link_flexible_arm.lie" {
            assert_eq!(
                printed,
                [
                    "J1*(I1 + I2 + m1*lc1^2 + m2*(l1^2 + lc2^2 + 2*l1*lc2*cos(q2)))/k1",
                    "J1*(I2 + m2*(lc2^2 + l1*lc2*cos(q2)))/k1",
                    "J2*(I2 + m2*(lc2^2 + l1*lc2*cos(q2)))/k2",
                    "J2*(I2 + m2*lc2^2)/k2",
                ]
            );
        }
        let compiled = liectl_dsl::compile(&file, &Default::default()).expect("compiles");
        for c in &compiled.ir.controllers {
            assert!(c.inverse, "{name}: {}", c.controller.name);
        }
    }
}

/// A constant decoupling matrix inverts in closed form too; one whose determinant
/// depends on the state with no common denominator to cancel is left to the runtime.
#[test]
fn a_closed_form_inverse_only_where_it_simplifies() {
    let controller = "controller fl : fl { poly.y1 = (s + 2)^2; poly.y2 = (s + 3)^2 }\n";
    for (gain, closed) in [("3", true), ("1 + x1^2", false)] {
        let file = SourceFile::new("mimo.lie", model(gain) + controller);
        let a = common::analyzed(&file);
        assert_eq!(a.analysis.inverse.is_some(), closed, "{gain}");
        if closed {
            assert_inverse(&a, 20);
        }
        let compiled = liectl_dsl::compile(&file, &Default::default()).expect("compiles");
        assert_eq!(compiled.ir.controllers.len(), 1);
        assert_eq!(compiled.ir.controllers[0].inverse, closed, "{gain}");
    }
}

/// 3x3: A = adj(D) / det D for a symmetric D(x) (`tests/models/three_inputs.lie`). The
/// identity det(adj D) = (det D)^2 holds, so A^-1 = adj(adj D) / det D, and each entry
/// of adj(adj D) = det(D) D divides by det D as a polynomial: A^-1 is D itself, which the
/// steps compute (14 operations where solving with A's values took 34 and the runtime's
/// 3x3 inverse).
#[test]
fn a_three_by_three_inverse_divides_out_to_d() {
    let file = common::load(&common::examples_dir().join("../tests/models/three_inputs.lie"));
    let a = common::analyzed(&file);
    assert_inverse(&a, 100);
    let printed: Vec<String> =
        a.analysis.inverse.as_ref().unwrap().iter().flatten().map(|&e| a.model.exprs.print(e)).collect();
    assert_eq!(printed, ["p1 + cos(x1)", "p2", "0", "p2", "p3 + x2^2", "p4*cos(x3)", "0", "p4*cos(x3)", "p5"]);
    let compiled = liectl_dsl::compile(&file, &Default::default()).expect("compiles");
    let fl = &compiled.ir.controllers[0];
    assert!(fl.inverse);
    let fixed = compiled.analyzed.model.fixed_symbols();
    assert_eq!(fl.program.varying_operation_count(|s| fixed.contains(&s)), 14);
}

/// The ball and beam: L_g L_f^2 h = 2 B r w, so the relative degree 3 holds only where
/// r w != 0, and every rest state is outside that set. The analysis says so at the
/// operating point, and names the set.
#[test]
fn a_relative_degree_that_fails_at_the_operating_point_is_said() {
    let text = "model ball_beam\nparam B = 0.7143\nconst G = 9.81\nstate r in [-1, 1], v, th in [-1, 1], w\ninput u\n\
                der(r) = v\nder(v) = B*(r*w^2 - G*sin(th))\nder(th) = w\nder(w) = u\noutput y = r\n";
    let file = SourceFile::new("ball_beam.lie", text);
    let a = common::analyzed(&file);
    assert_eq!(a.analysis.relative_degree, [3]);
    let warning = a
        .diagnostics
        .warnings()
        .find(|d| d.message == "the relative degree 3 is not defined at the operating point")
        .expect("the warning");
    assert!(warning.notes.iter().any(|n| n.contains("L_g L_f^(r-1) h is 0 at the origin")), "{:?}", warning.notes);
    let notes: Vec<&String> = a.diagnostics.warnings().flat_map(|d| &d.notes).collect();
    let set = notes.iter().find(|n| n.starts_with("it vanishes exactly where")).expect("the zero set");
    assert!(set.contains("`r` = 0") && set.contains("`w` = 0"), "{set}");
    // With an operating point off the set, no such warning.
    let moved = text.replace("output y = r\n", "output y = r\noperating r = 0.5, w = 1\n");
    let a = common::analyzed(&SourceFile::new("ball_beam.lie", moved));
    assert!(!a.diagnostics.warnings().any(|d| d.message.contains("not defined at the operating point")));
}

/// The PVTOL aircraft with its coupling epsilon: det A(x) = -epsilon (sin^2 + cos^2),
/// a nonzero constant once sin^2 + cos^2 = 1 is used, so the decoupling never vanishes
/// and A^-1 has a closed form.
#[test]
fn sin_squared_plus_cos_squared_makes_the_pvtol_determinant_a_constant() {
    let text = "model pvtol\nparam eps = 0.1\nstate x, vx, y, vy, th, w\ninput u1, u2\n\
        der(x) = vx\nder(vx) = -sin(th)*u1 + eps*cos(th)*u2\nder(y) = vy\n\
        der(vy) = cos(th)*u1 + eps*sin(th)*u2 - 1\nder(th) = w\nder(w) = u2\n\
        output yx = x\noutput yy = y\ncontroller fl : fl { poly = (s + 2)^2 }\n";
    let a = common::analyzed(&SourceFile::new("pvtol.lie", text.to_string()));
    let det = a.analysis.determinant.expect("2x2");
    assert_eq!(a.model.exprs.print(det), "-eps");
    assert!(matches!(a.analysis.singularity, Singularity::None));
    assert_inverse(&a, 50);
}
