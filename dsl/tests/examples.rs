//! Every example model: its analysis facts, each L_f^k h against central differences of
//! the one before along f (and L_g L_f^(r-1) h along g), and every derived expression
//! printed and read back to the same node.

mod common;
use common::*;
use liectl_dsl::check::parse_expression;
use liectl_dsl::model::Model;
use liectl_dsl::sym::ExprId;

/// (file, relative degrees, zero-dynamics dimension, warnings expected)
const FACTS: &[(&str, &[usize], usize, usize)] = &[
    ("dc_motor_cubic_spring.lie", &[4], 0, 0),
    ("dc_motor_flexible_shaft.lie", &[5], 0, 0),
    ("flexible_joint.lie", &[4], 0, 0),
    ("flexible_joint_collocated.lie", &[2], 2, 1),
    ("flexible_joint_el.lie", &[4], 0, 0),
    ("flexible_joint_pendulum.lie", &[4], 0, 0),
    ("maglev.lie", &[3], 0, 1),
    ("spong_flexible_joint.lie", &[4], 0, 0),
    ("spong_flexible_joint_el.lie", &[4], 0, 0),
    ("three_link_flexible_arm.lie", &[4, 4, 4], 0, 0),
    ("two_link_flexible_arm.lie", &[4, 4], 0, 0),
    ("two_link_flexible_arm_el.lie", &[4, 4], 0, 0),
];

#[test]
fn every_example_is_listed_with_its_facts() {
    let files: Vec<String> =
        example_files().iter().map(|p| p.file_name().unwrap().to_string_lossy().into_owned()).collect();
    let listed: Vec<&str> = FACTS.iter().map(|f| f.0).collect();
    assert_eq!(files, listed, "add the new example's facts to FACTS");
    for &(name, degrees, zero, warnings) in FACTS {
        let file = load(&examples_dir().join(name));
        let a = analyzed(&file);
        assert_eq!(a.analysis.relative_degree, degrees, "{name}");
        assert_eq!(a.analysis.zero_dynamics_dimension, zero, "{name}");
        assert_eq!(a.analysis.full_state_linearizable, zero == 0, "{name}");
        let got: Vec<&str> = a.diagnostics.warnings().map(|d| d.message.as_str()).collect();
        assert_eq!(got.len(), warnings, "{name}: {got:?}");
    }
}

/// The value of `e` at state `x` with the file's parameters.
fn eval_at(model: &Model, e: ExprId, x: &[f64]) -> f64 {
    let mut values = model.default_symbol_values();
    for (s, v) in model.states.iter().zip(x) {
        values[s.symbol.0 as usize] = *v;
    }
    model.exprs.eval_at(e, &values)
}

/// ∇φ(x) · field(x), with the gradient by fourth-order central differences
/// (f'(x) = (8 (f(x+h) - f(x-h)) - (f(x+2h) - f(x-2h))) / 12h + O(h^4)) at step `h`
/// relative to each coordinate. Returns the estimate and the sum of the magnitudes of
/// its terms (the scale cancellation works against).
fn numeric_lie_derivative(model: &Model, phi: ExprId, field: &[ExprId], x: &[f64], h: f64) -> (f64, f64) {
    let mut sum = 0.0;
    let mut scale = 0.0;
    for i in 0..x.len() {
        let fi = eval_at(model, field[i], x);
        if fi == 0.0 {
            continue;
        }
        let h = h * (1.0 + x[i].abs());
        let at = |offset: f64| {
            let mut y = x.to_vec();
            y[i] += offset;
            eval_at(model, phi, &y)
        };
        let d = (8.0 * (at(h) - at(-h)) - (at(2.0 * h) - at(-2.0 * h))) / (12.0 * h);
        sum += d * fi;
        scale += (d * fi).abs();
    }
    (sum, scale)
}

#[test]
fn lie_derivatives_match_central_differences() {
    let mut rng = Rng(0x5eed);
    for path in example_files() {
        let file = load(&path);
        let a = analyzed(&file);
        let model = &a.model;
        for out in &a.analysis.outputs {
            for trial in 0..25 {
                let x: Vec<f64> = a
                    .analysis
                    .search_box
                    .iter()
                    .map(|&(lo, hi, _)| {
                        let (lo, hi) = (lo.max(-3.0), hi.min(3.0));
                        rng.uniform(lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo))
                    })
                    .collect();
                let check = |what: String, phi: ExprId, field: &[ExprId], derived: ExprId| {
                    let (numeric, scale) = numeric_lie_derivative(model, phi, field, &x, 4e-5);
                    let (finer, _) = numeric_lie_derivative(model, phi, field, &x, 2e-5);
                    let exact = eval_at(model, derived, &x);
                    // The differences' own error, estimated from two step sizes, plus a
                    // relative margin far below any wrong term.
                    let tol = 1e-8 * (scale + exact.abs() + 1e-9) + 10.0 * (numeric - finer).abs();
                    assert!(tol <= 1e-5 * (scale + exact.abs() + 1e-9), "{}: {what}: differences too noisy", file.name);
                    assert!(
                        (numeric - exact).abs() <= tol,
                        "{}: {what} at {x:?} (trial {trial}): derived {exact}, central differences {numeric} / {finer}, scale {scale}, tol {tol}",
                        file.name
                    );
                };
                for k in 1..out.lf.len() {
                    check(format!("L_f^{k} {}", out.name), out.lf[k - 1], &model.f, out.lf[k]);
                }
                let r = out.relative_degree;
                for (j, &lg) in out.lg_lf.iter().enumerate() {
                    check(format!("L_g{j} L_f^{} {}", r - 1, out.name), out.lf[r - 1], &model.g[j], lg);
                }
            }
        }
    }
}

#[test]
fn derived_expressions_print_and_read_back() {
    for path in example_files() {
        let file = load(&path);
        let mut a = analyzed(&file);
        let mut roots: Vec<ExprId> = a.model.f.clone();
        roots.extend(a.model.g.iter().flatten());
        for out in &a.analysis.outputs {
            roots.extend(&out.lf);
            roots.extend(&out.lg_lf);
        }
        let exprs = &mut a.model.exprs;
        for e in roots {
            let printed = exprs.print(e);
            let again =
                parse_expression(exprs, &printed).unwrap_or_else(|err| panic!("{}: `{printed}`: {err}", file.name));
            assert_eq!(again, e, "{}: `{printed}` reads back as `{}`", file.name, exprs.print(again));
        }
    }
}

/// The figures the closing notes quote: node counts of the paper's L_f^4 h before and
/// after CSE. Printed, and pinned so a change to the engine that grows them is seen.
#[test]
fn paper_lf4_sizes() {
    let file = load(&examples_dir().join("flexible_joint.lie"));
    let a = analyzed(&file);
    let ex = &a.model.exprs;
    let out = &a.analysis.outputs[0];
    let lf4 = out.lf[4];
    let tree = ex.tree_size(lf4);
    let dag = ex.dag_size(&[lf4]);
    let ops = ex.program(&[lf4]).operation_count();
    let both = ex.program(&[lf4, out.lg_lf[0]]).operation_count();
    eprintln!(
        "paper L_f^4 h: {tree} tree nodes, {dag} DAG nodes, {ops} operations after CSE ({both} with L_g L_f^3 h)"
    );
    assert!(dag < tree as usize);
    // Grouping the terms that share a coefficient in lowering saves two operations in
    // every controller step and costs two here, where the parameters are not fixed (it
    // changes which products are shared). Completing perfect squares in factoring
    // ((omega1 + omega2)^2) and choosing the form for what it shares with L_f^0..3 h (a
    // larger tree, 104 nodes against 77, that reuses L_f^2 h's terms) keep it at 31.
    assert!(ops <= 31, "L_f^4 h now takes {ops} operations (was 31)");
}

/// The stress case's figures (`docs/performance.md`): the two-link arm's L_f^4 y1, L_f^4 y2
/// and L_u1 L_f^3 y1 as trees, as DAGs and after CSE, and all of the step's Lie
/// derivatives together. Printed, and pinned so a change that grows them is seen.
#[test]
fn two_link_lf4_sizes() {
    let file = load(&examples_dir().join("two_link_flexible_arm.lie"));
    let a = analyzed(&file);
    let ex = &a.model.exprs;
    let outs = &a.analysis.outputs;
    for (what, e) in [("L_f^4 y1", outs[0].lf[4]), ("L_f^4 y2", outs[1].lf[4]), ("L_u1 L_f^3 y1", outs[0].lg_lf[0])] {
        let (tree, dag, ops) = (ex.tree_size(e), ex.dag_size(&[e]), ex.program(&[e]).operation_count());
        eprintln!("two-link {what}: {tree} tree nodes, {dag} DAG nodes, {ops} operations after CSE");
    }
    let mut roots: Vec<ExprId> = outs.iter().flat_map(|o| o.lf.iter().copied()).collect();
    roots.extend(outs.iter().flat_map(|o| o.lg_lf.iter().copied()));
    let all = ex.program(&roots).operation_count();
    eprintln!("two-link: every L_f^k y_i and the decoupling matrix, {all} operations after CSE");
    // 1692 with f expanded and each L_f^k taken as the gradient dotted with f.
    assert!(all <= 280, "the two-link arm's Lie derivatives now take {all} operations (were 279)");
}
