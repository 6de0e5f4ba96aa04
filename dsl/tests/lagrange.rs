//! The Lagrangian front end: models written as `coords` and a `lagrangian` block give the
//! same f, g and Lie derivatives as the same physics written as state equations, both
//! symbolically (expanded and compared as nodes, states renamed) and numerically at random
//! states; and the Euler-Lagrange residual vanishes for a mass matrix that depends on q.

mod common;
use common::*;
use liectl_dsl::check::parse_expression;
use liectl_dsl::source::SourceFile;
use liectl_dsl::sym::{ExprId, Exprs, Node, Number, SymbolId};
use liectl_dsl::{Analyzed, model::Model};
use std::collections::HashMap;

/// `e` of `from`, printed, read into `into`'s arena with the states renamed by `rename`
/// (a state of `from` to one of `into`), and expanded.
fn carried(from: &Model, e: ExprId, into: &mut Model, rename: &[(&str, &str)]) -> ExprId {
    let printed = from.exprs.print(e);
    let ex = &mut into.exprs;
    let read = parse_expression(ex, &printed).unwrap_or_else(|err| panic!("`{printed}`: {err}"));
    let map: HashMap<SymbolId, ExprId> = rename
        .iter()
        .filter_map(|&(a, b)| {
            let a = ex.lookup_symbol(a)?;
            let b = ex.lookup_symbol(b).expect("the target state exists");
            Some((a, ex.sym(b)))
        })
        .collect();
    let renamed = ex.substitute(read, &map);
    ex.expand(renamed)
}

/// `el` (a Lagrangian model) and `ss` (its state-space form) have the same f, g, relative
/// degrees and Lie derivatives, with `el`'s states renamed by `rename`.
fn same_model(el: &mut Analyzed, ss: &mut Analyzed, rename: &[(&str, &str)]) {
    let names: Vec<&str> = el.model.states.iter().map(|s| s.name.as_str()).collect();
    let expected: Vec<&str> = ss.model.states.iter().map(|s| s.name.as_str()).collect();
    let renamed: Vec<&str> =
        names.iter().map(|n| rename.iter().find(|(a, _)| a == n).map_or(*n, |(_, b)| *b)).collect();
    assert_eq!(renamed, expected, "the states in the same order");
    assert_eq!(el.analysis.relative_degree, ss.analysis.relative_degree);
    let mut pairs: Vec<(String, ExprId, ExprId)> = Vec::new();
    for i in 0..el.model.states.len() {
        pairs.push((format!("f[{}]", names[i]), el.model.f[i], ss.model.f[i]));
        for j in 0..el.model.inputs.len() {
            pairs.push((format!("g{j}[{}]", names[i]), el.model.g[j][i], ss.model.g[j][i]));
        }
    }
    for (a, b) in el.analysis.outputs.iter().zip(&ss.analysis.outputs) {
        for k in 0..a.lf.len() {
            pairs.push((format!("L_f^{k} {}", a.name), a.lf[k], b.lf[k]));
        }
        for j in 0..a.lg_lf.len() {
            pairs.push((format!("L_g{j} L_f^r-1 {}", a.name), a.lg_lf[j], b.lg_lf[j]));
        }
    }
    // Symbolically: the same node once both are expanded.
    for (what, a, b) in &pairs {
        let a = carried(&el.model, *a, &mut ss.model, rename);
        let b = ss.model.exprs.expand(*b);
        let ex = &ss.model.exprs;
        assert_eq!(a, b, "{what}: `{}` from the lagrangian, `{}` written out", ex.print(a), ex.print(b));
    }
    // Numerically, at random states, straight from each model's own arena. The two
    // models may keep an expression in different (equal) forms, a written one factored
    // and a derived one expanded, whose rounding differs where terms cancel: the
    // cubic spring's L_f^4 y, about 8e3, by 4e-12 of itself.
    let mut rng = Rng(0x1a9);
    for _ in 0..200 {
        let x: Vec<f64> = (0..names.len()).map(|_| rng.uniform(-3.0, 3.0)).collect();
        let u: Vec<f64> = el.model.inputs.iter().map(|_| rng.uniform(-10.0, 10.0)).collect();
        let at = |m: &Model, e: ExprId| {
            let mut values = m.default_symbol_values();
            for (s, v) in m.states.iter().zip(&x).chain(m.inputs.iter().zip(&u)) {
                values[s.symbol.0 as usize] = *v;
            }
            m.exprs.eval_at(e, &values)
        };
        for (what, a, b) in &pairs {
            let (va, vb) = (at(&el.model, *a), at(&ss.model, *b));
            assert!((va - vb).abs() <= 1e-10 * (1.0 + va.abs().max(vb.abs())), "{what} at {x:?}: {va} vs {vb}");
        }
    }
}

fn example(name: &str) -> Analyzed {
    analyzed(&load(&examples_dir().join(name)))
}

#[test]
fn the_paper_arm_from_its_lagrangian_is_eqs_3_4() {
    let mut el = example("flexible_joint_el.lie");
    let mut ss = example("flexible_joint.lie");
    assert_eq!(el.analysis.relative_degree, [4]);
    same_model(&mut el, &mut ss, &[("theta1'", "omega1"), ("theta2'", "omega2")]);
    // M = [[Ja + Jb, Ja], [Ja, Ja]]: det M = Ja*Jb, a constant, shared by both accelerations.
    let mechanics = el.model.mechanics.as_ref().expect("a lagrangian model");
    let ex = &el.model.exprs;
    assert_eq!(ex.print(mechanics.determinant), "Ja*Jb");
    let m: Vec<Vec<String>> = mechanics.mass_matrix.iter().map(|r| r.iter().map(|&e| ex.print(e)).collect()).collect();
    assert_eq!(m, [["Ja + Jb", "Ja"], ["Ja", "Ja"]]);
    // The FL block designs the same law on the derived model.
    let fl = |a: &Analyzed| format!("{:?}", a.controllers.iter().find(|c| c.name == "fl").expect("an fl block").law);
    assert_eq!(fl(&el), fl(&ss));
}

#[test]
fn spong_from_its_lagrangian_is_the_written_model() {
    let mut el = example("spong_flexible_joint_el.lie");
    let mut ss = example("spong_flexible_joint.lie");
    same_model(&mut el, &mut ss, &[("q1'", "w1"), ("q2'", "w2")]);
}

#[test]
fn the_cubic_spring_motor_from_its_lagrangian_is_the_written_model() {
    let text = "model dc_motor_cubic_spring_el
param Jm = 3.2e-5; param Jl = 4.5e-4; param bm = 2e-5; param bl = 1e-4
param kt = 0.041; param ke = 0.041; param Ra = 1.9; param k1 = 0.35; param k3 = 0.05
coords qm, ql
input V in [-12, 12]
lagrangian {
  L = Jm/2*qm'^2 + Jl/2*ql'^2 - k1/2*(qm - ql)^2 - k3/4*(qm - ql)^4
  force qm = kt/Ra*(V - ke*qm') - bm*qm'
  force ql = -bl*ql'
}
output y = ql
";
    let mut el = analyzed(&SourceFile::new("dc_motor_cubic_spring_el.lie", text));
    let mut ss = example("dc_motor_cubic_spring.lie");
    same_model(&mut el, &mut ss, &[("qm'", "wm"), ("ql'", "wl")]);
}

/// A cart with a pendulum (x, phi): M(q) depends on phi and L has a cross term, so the
/// solve goes through the adjugate and a state-dependent determinant. At random states
/// and inputs, M(q) q'' - b = 0 with q'' = f + g u, b computed here by hand from
/// d/dt(dL/dq') - dL/dq = Q.
#[test]
fn cart_pendulum_accelerations_satisfy_euler_lagrange() {
    let text = "model cart_pole
param mc = 1.2; param mp = 0.3; param l = 0.4; param b = 0.1
const g0 = 9.81
coords x, phi
input F in [-20, 20]
lagrangian {
  L = (mc + mp)/2*x'^2 + mp*l*x'*phi'*cos(phi) + mp*l^2/2*phi'^2 + mp*g0*l*cos(phi)
  force x = F - b*x'
}
output y = x
";
    let a = analyzed(&SourceFile::new("cart_pole.lie", text));
    let m = &a.model;
    let names: Vec<&str> = m.states.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["x", "x'", "phi", "phi'"]);
    let mechanics = m.mechanics.as_ref().unwrap();
    assert_eq!(mechanics.forces.len(), 2);
    assert!(m.exprs.is_zero(mechanics.forces[1]), "no force on phi is a zero force");
    let (mc, mp, l, b, g0) = (1.2, 0.3, 0.4, 0.1, 9.81);
    let mut rng = Rng(0xca27);
    for _ in 0..100 {
        let s: Vec<f64> = (0..4).map(|_| rng.uniform(-3.0, 3.0)).collect();
        let force = rng.uniform(-20.0, 20.0);
        let mut values = m.default_symbol_values();
        for (v, x) in m.states.iter().zip(&s) {
            values[v.symbol.0 as usize] = *x;
        }
        let acc = |i: usize| m.exprs.eval_at(m.f[i], &values) + m.exprs.eval_at(m.g[0][i], &values) * force;
        let (xdd, pdd) = (acc(1), acc(3));
        let (phi, xd, pd) = (s[2], s[1], s[3]);
        assert_eq!(acc(0), xd);
        assert_eq!(acc(2), pd);
        let r1 = (mc + mp) * xdd + mp * l * phi.cos() * pdd - mp * l * phi.sin() * pd * pd - (force - b * xd);
        let r2 = mp * l * phi.cos() * xdd + mp * l * l * pdd + mp * g0 * l * phi.sin();
        assert!(r1.abs() < 1e-9 && r2.abs() < 1e-9, "residuals {r1}, {r2} at {s:?}");
    }
}

/// Three coordinates (a chain of three inertias on springs, coupled through a cross term)
/// take the 3x3 adjugate; the residual M q'' - b vanishes.
#[test]
fn three_coordinates_are_solved_with_the_adjugate() {
    let text = "model chain3
param J1 = 1; param J2 = 2; param J3 = 3; param c = 0.5; param k = 4
coords a, b, c3
input u in [-1, 1]
lagrangian {
  L = J1/2*a'^2 + J2/2*b'^2 + J3/2*c3'^2 + c*a'*b'*cos(c3) - k/2*(a - b)^2 - k/2*(b - c3)^2
  force a = u
}
output y = c3
";
    let an = analyzed(&SourceFile::new("chain3.lie", text));
    let m = &an.model;
    let mech = m.mechanics.as_ref().unwrap();
    let mut rng = Rng(0x3c);
    for _ in 0..50 {
        let mut values = m.default_symbol_values();
        for v in &m.states {
            values[v.symbol.0 as usize] = rng.uniform(-2.0, 2.0);
        }
        let u = rng.uniform(-1.0, 1.0);
        values[m.inputs[0].symbol.0 as usize] = u;
        let acc: Vec<f64> = [1, 3, 5]
            .iter()
            .map(|&i| m.exprs.eval_at(m.f[i], &values) + m.exprs.eval_at(m.g[0][i], &values) * u)
            .collect();
        for i in 0..3 {
            let lhs: f64 = (0..3).map(|j| m.exprs.eval_at(mech.mass_matrix[i][j], &values) * acc[j]).sum();
            let rhs = m.exprs.eval_at(mech.rhs[i], &values);
            assert!((lhs - rhs).abs() < 1e-9 * (1.0 + rhs.abs()), "row {i}: {lhs} vs {rhs}");
        }
    }
}

/// A rate prints as written and reads back as the rate's state.
#[test]
fn rates_print_and_read_back() {
    let mut a = example("flexible_joint_el.lie");
    let state = a.model.states[1].symbol;
    let ex: &mut Exprs = &mut a.model.exprs;
    assert_eq!(ex.symbol_name(state), "theta1'");
    let e = ex.sym(state);
    let two = ex.int(2);
    let square = ex.pow(e, two);
    assert_eq!(ex.print(square), "theta1'^2");
    assert_eq!(parse_expression(ex, "theta1'^2"), Ok(square));
}

/// Coordinates beside an ordinary state: the armature current `i` has its own `der`, the
/// shaft and load come from L; the same model as examples/dc_motor_flexible_shaft.lie.
#[test]
fn a_lagrangian_beside_state_equations() {
    let text = "model dc_motor_flexible_shaft_el
param La = 0.0012; param Ra = 1.9; param ke = 0.041; param kt = 0.041
param Jm = 3.2e-5; param Jl = 4.5e-4; param bm = 2e-5; param bl = 1e-4
param ks = 0.35; param Fc = 0.004
const vs = 0.05
coords qm, ql
state i
input V in [-12, 12]
lagrangian {
  L = Jm/2*qm'^2 + Jl/2*ql'^2 - ks/2*(qm - ql)^2
  force qm = kt*i - bm*qm'
  force ql = -bl*ql' - Fc*tanh(ql'/vs)
}
der(i) = (V - Ra*i - ke*qm')/La
output y = ql
";
    let mut el = analyzed(&SourceFile::new("dc_motor_flexible_shaft_el.lie", text));
    let mut ss = example("dc_motor_flexible_shaft.lie");
    same_model(&mut el, &mut ss, &[("qm'", "wm"), ("ql'", "wl")]);
}

/// Each acceleration divides by its block's determinant, one node per block: q''_i is a
/// product with the factor (det M_B)^-1.
fn assert_blocks_share_determinants(m: &mut Model, expected: &[&[usize]]) {
    let mech = m.mechanics.clone().expect("a lagrangian model");
    let blocks: Vec<&[usize]> = mech.blocks.iter().map(|b| b.coordinates.as_slice()).collect();
    assert_eq!(blocks, expected);
    let ex = &mut m.exprs;
    let minus_one = ex.num(Number::MINUS_ONE);
    for block in &mech.blocks {
        let inverse = ex.pow(block.determinant, minus_one);
        for &i in &block.coordinates {
            let a = mech.accelerations[i];
            let divided = matches!(ex.node(a), Node::Mul(factors) if factors.contains(&inverse));
            assert!(divided, "q''{i} = {} is not divided by {}", ex.print(a), ex.print(block.determinant));
        }
    }
}

/// Four coordinates: the two-link arm with flexible joints from its Lagrangian is the
/// written model, states w_i = q_i', v_i = th_i'. M is block-diagonal, D(q2) beside the
/// rotors' J1 and J2: three blocks, the links' 2x2 solved with det D(q2).
#[test]
fn the_two_link_arm_from_its_lagrangian_is_the_written_model() {
    let mut el = example("two_link_flexible_arm_el.lie");
    let mut ss = example("two_link_flexible_arm.lie");
    assert_eq!(el.analysis.relative_degree, [4, 4]);
    assert_blocks_share_determinants(&mut el.model, &[&[0, 1], &[2], &[3]]);
    let mech = el.model.mechanics.as_ref().unwrap();
    let ex = &el.model.exprs;
    assert_eq!(ex.print(mech.blocks[1].determinant), "J1");
    assert_eq!(ex.print(mech.blocks[2].determinant), "J2");
    same_model(&mut el, &mut ss, &[("q1'", "w1"), ("q2'", "w2"), ("th1'", "v1"), ("th2'", "v2")]);
}

/// Four coordinates all coupled to each other through their rates, a dense 4x4
/// M(q) = [J_i if i = j, c_ij cos(q_i - q_j) otherwise]: one block, solved by cofactors.
/// For this L the Euler-Lagrange right side is, by hand,
/// b_i = Q_i - dV/dq_i - sum_(j != i) c_ij sin(q_i - q_j) q_j'^2; at random states and
/// inputs q'' = f + g u is nalgebra's solution of M q'' = b.
#[test]
fn a_dense_four_coordinate_mass_matrix_is_solved_by_cofactors() {
    let text = "model dense4
param J1 = 1; param J2 = 1.5; param J3 = 2; param J4 = 2.5
param c12 = 0.3; param c13 = 0.2; param c14 = 0.25; param c23 = 0.4; param c24 = 0.15; param c34 = 0.35
param k = 3; param w = 0.7; param beta = 0.1
coords a, b, c, d
input u1 in [-1, 1], u2 in [-1, 1]
lagrangian {
  L = J1/2*a'^2 + J2/2*b'^2 + J3/2*c'^2 + J4/2*d'^2
    + c12*a'*b'*cos(a - b) + c13*a'*c'*cos(a - c) + c14*a'*d'*cos(a - d)
    + c23*b'*c'*cos(b - c) + c24*b'*d'*cos(b - d) + c34*c'*d'*cos(c - d)
    - k/2*(a - b)^2 - k/2*(b - c)^2 - k/2*(c - d)^2 - w*(1 - cos(a))
  force a = u1 - beta*a'
  force d = u2
}
output y1 = a
output y2 = d
";
    let mut an = analyzed(&SourceFile::new("dense4.lie", text));
    assert_blocks_share_determinants(&mut an.model, &[&[0, 1, 2, 3]]);
    let m = &an.model;
    let j = [1.0, 1.5, 2.0, 2.5];
    let mut c = [[0.0; 4]; 4];
    for (i, jj, v) in [(0, 1, 0.3), (0, 2, 0.2), (0, 3, 0.25), (1, 2, 0.4), (1, 3, 0.15), (2, 3, 0.35)] {
        c[i][jj] = v;
        c[jj][i] = v;
    }
    let (k, w, beta) = (3.0, 0.7, 0.1);
    let mut rng = Rng(0xde54);
    for _ in 0..200 {
        let x: Vec<f64> = (0..8).map(|_| rng.uniform(-3.0, 3.0)).collect();
        let u = [rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)];
        let (q, qd): (Vec<f64>, Vec<f64>) =
            ((0..4).map(|i| x[2 * i]).collect(), (0..4).map(|i| x[2 * i + 1]).collect());
        let mass = nalgebra::Matrix4::from_fn(|i, jj| if i == jj { j[i] } else { c[i][jj] * (q[i] - q[jj]).cos() });
        let spring = |i: usize, jj: usize| if jj < 4 && i != jj { k * (q[i] - q[jj]) } else { 0.0 };
        let b = nalgebra::Vector4::from_fn(|i, _| {
            let force = [u[0] - beta * qd[0], 0.0, 0.0, u[1]][i];
            let dv = spring(i, i.wrapping_sub(1)) + spring(i, i + 1) + if i == 0 { w * q[0].sin() } else { 0.0 };
            let coriolis: f64 = (0..4).map(|jj| c[i][jj] * (q[i] - q[jj]).sin() * qd[jj] * qd[jj]).sum();
            force - dv - coriolis
        });
        let expected = mass.lu().solve(&b).expect("M is positive definite");
        let mut values = m.default_symbol_values();
        for (s, v) in m.states.iter().zip(&x).chain(m.inputs.iter().zip(&u)) {
            values[s.symbol.0 as usize] = *v;
        }
        for i in 0..4 {
            let rate = 2 * i + 1;
            let got = m.exprs.eval_at(m.f[rate], &values)
                + (0..2).map(|jj| m.exprs.eval_at(m.g[jj][rate], &values) * u[jj]).sum::<f64>();
            assert_eq!(m.exprs.eval_at(m.f[2 * i], &values), qd[i]);
            let want = expected[i];
            assert!((got - want).abs() <= 1e-10 * (1.0 + want.abs()), "q''{i} at {x:?}: {got} vs {want}");
        }
    }
}

/// A singular block among four coordinates is still the singular-mass-matrix error at
/// the block: c and d enter L only through c' + d'.
#[test]
fn a_singular_block_among_four_coordinates_is_an_error() {
    let text = "model singular4
param J = 1; param k = 2
coords a, b, c, d
input u in [-1, 1]
lagrangian {
  L = J/2*a'^2 + J/2*b'^2 + J/2*(c' + d')^2 - k/2*(a - b)^2 - k/2*(b - c)^2 - k/2*d^2
  force a = u
}
output y = b
";
    let file = SourceFile::new("singular4.lie", text);
    let diags = match liectl_dsl::analyze(&file, &Default::default()) {
        Ok(_) => panic!("a singular mass matrix analysed cleanly"),
        Err(d) => d,
    };
    let rendered = liectl_dsl::diag::render_plain(&file, diags.iter());
    assert!(rendered.contains("error: the mass matrix of this lagrangian is singular"), "{rendered}");
    assert!(rendered.contains("det M(q) is identically zero"), "{rendered}");
    assert!(
        rendered.contains("M(q) = d^2 L/dq' dq' = [[J, 0, 0, 0], [0, J, 0, 0], [0, 0, J, J], [0, 0, J, J]]"),
        "{rendered}"
    );
}

/// More coordinates than the solve's bit sets hold is an error, not a panic.
#[test]
fn sixty_four_coordinates_are_an_error() {
    let names: Vec<String> = (0..64).map(|i| format!("q{i}")).collect();
    let kinetic: Vec<String> = names.iter().map(|q| format!("{q}'^2/2")).collect();
    let text = format!(
        "model many\ncoords {}\ninput u in [-1, 1]\nlagrangian {{\n  L = {}\n  force q0 = u\n}}\noutput y = q0\n",
        names.join(", "),
        kinetic.join(" + ")
    );
    let file = SourceFile::new("many.lie", text);
    let Err(diags) = liectl_dsl::analyze(&file, &Default::default()) else { panic!("64 coordinates analysed") };
    let rendered = liectl_dsl::diag::render_plain(&file, diags.iter());
    assert!(rendered.contains("at most 63 coordinates, found 64"), "{rendered}");
}
