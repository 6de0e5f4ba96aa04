//! The rest state: outputs held with their derivatives below the relative degree at 0.

mod common;

use liectl_dsl::rest::rest_state;

fn compiled(name: &str) -> liectl_dsl::Compiled {
    let file = common::load(&common::examples_dir().join(name));
    liectl_dsl::compile(&file, &Default::default()).expect("compiles")
}

/// The two-link arm at rest with the links at q = 0: the rotors wound up by the gravity
/// torques, th_i = q_i + G_i(0) / k_i (the formula `examples/scenarios/two_link.toml`
/// writes by hand), from the written model and from its Lagrangian.
#[test]
fn the_two_link_arm_rests_with_its_rotors_wound_up_against_gravity() {
    let (m1, m2, l1, lc1, lc2, k1, k2, g0) = (1.0, 0.8, 0.5, 0.25, 0.2, 40.0, 30.0, 9.81);
    let th1 = ((m1 * lc1 + m2 * l1) + m2 * lc2) * g0 / k1;
    let th2 = m2 * lc2 * g0 / k2;
    for name in ["two_link_flexible_arm.lie", "two_link_flexible_arm_el.lie"] {
        let x = rest_state(&compiled(name), &[0.0, 0.0]).expect("a rest state");
        let expected = [0.0, 0.0, 0.0, 0.0, th1, 0.0, th2, 0.0];
        for (i, (&a, &b)) in x.iter().zip(&expected).enumerate() {
            assert!((a - b).abs() < 1e-12, "{name}: state {i}: {a} against {b}");
        }
    }
}

/// Held elsewhere (q1 = 0.3, q2 = -0.2), every equation holds at the state found: the
/// outputs at their values, their first three derivatives 0.
#[test]
fn outputs_held_elsewhere_are_at_rest() {
    let c = compiled("two_link_flexible_arm.lie");
    let x = rest_state(&c, &[0.3, -0.2]).expect("a rest state");
    let model = &c.analyzed.model;
    let mut symbols = model.default_symbol_values();
    for (s, &v) in model.states.iter().zip(&x) {
        symbols[s.symbol.0 as usize] = v;
    }
    let lie = c.ir.lie.eval(&symbols);
    // L_f^k y1 for k = 0..=4, then y2's.
    assert!((lie[0] - 0.3).abs() < 1e-12 && (lie[5] + 0.2).abs() < 1e-12, "{lie:?}");
    for k in [1, 2, 3, 6, 7, 8] {
        assert!(lie[k].abs() < 1e-12, "L_f^k: {lie:?}");
    }
    // The rates are 0 at rest.
    assert!([1, 3, 5, 7].iter().all(|&i| x[i] == 0.0), "{x:?}");
}

/// The paper's arm rests at 0 (gravity acts through sin(theta1 + theta2)); the maglev has
/// no rest at a gap of 0 (the magnet's force divides by it); a model with zero dynamics is
/// not full-state linearizable and gets none.
#[test]
fn where_there_is_a_rest_state_and_where_not() {
    assert_eq!(rest_state(&compiled("flexible_joint.lie"), &[0.0]), Some(vec![0.0; 4]));
    assert_eq!(rest_state(&compiled("maglev.lie"), &[0.0]), None);
    assert_eq!(rest_state(&compiled("flexible_joint_collocated.lie"), &[0.0]), None);
    // The maglev at its working gap of 1 cm: the current that holds the ball,
    // C i^2 / (2 m z^2) = g0.
    let x = rest_state(&compiled("maglev.lie"), &[0.01]).expect("a rest state at z = 1 cm");
    let (m, c, g0, z) = (0.05f64, 1.2e-4, 9.81, 0.01);
    let i = (2.0 * m * g0 / c).sqrt() * z;
    assert!((x[0] - z).abs() < 1e-12 && x[1] == 0.0 && (x[2].abs() - i).abs() < 1e-9, "{x:?} against i = {i}");
}
