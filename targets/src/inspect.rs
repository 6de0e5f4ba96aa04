//! `liectl inspect`: the analysis of a model, as a readable report or as JSON.

use liectl_dsl::Analyzed;
use liectl_dsl::lie::{BoxSource, Singularity};
use liectl_dsl::model::Model;
use liectl_dsl::sym::ExprId;
use liectl_dsl::zero_dynamics::complex;
use serde::Serialize;
use std::fmt::Write as _;

/// The values to evaluate the Lie derivatives at (`--at`), after parsing.
#[derive(Clone, Debug, Default)]
pub struct At {
    /// The state vector, in model order (states not named are 0).
    pub state: Vec<f64>,
    /// The states `--at` did not name, taken as 0.
    pub defaulted: Vec<String>,
}

#[derive(Debug, Serialize)]
pub struct Report {
    pub model: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub title: Option<String>,
    pub states: Vec<String>,
    pub inputs: Vec<String>,
    pub outputs: Vec<String>,
    pub relative_degree: Vec<usize>,
    pub full_state_linearizable: bool,
    pub zero_dynamics_dimension: usize,
    /// With zero dynamics (square models): their linearization at the operating point (the
    /// model's `operating` line, or x = 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub zero_dynamics: Option<ZeroDynamicsEntry>,
    /// The subexpressions shared by the expressions below, each printed once: the texts
    /// of `lie`, `decoupling`, `inverse` and `explain` may name them, and a let's value
    /// names only the lets before it.
    pub lets: Vec<LetEntry>,
    pub lie: Vec<LieEntry>,
    /// `decoupling[i][j]` = L_gj L_f^(r_i - 1) h_i, in `.lie` syntax.
    pub decoupling: Vec<Vec<String>>,
    /// A(x)^-1 in closed form, where it simplifies (`liectl_dsl::inverse`): what the
    /// MIMO steps compute instead of solving with A.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inverse: Option<Vec<Vec<String>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub values: Option<Vec<ValueEntry>>,
    /// With `--at`: the states it did not name, whose values are taken as 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub at_defaulted: Option<Vec<String>>,
    pub warnings: Vec<String>,
    /// What the analysis left undone because it was over a budget (a closed-form inverse
    /// not tried, derivatives kept as built), one entry per phase that did.
    pub limits: Vec<LimitEntry>,
    /// With `--timings`: every phase, in order.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phases: Option<Vec<PhaseEntry>>,
    pub singularity: String,
    /// `--trim`: the equilibrium found, or why none was.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trim: Option<TrimReport>,
    pub sizes: Vec<SizeEntry>,
    pub controllers: Vec<ControllerEntry>,
    /// With `--explain`: the state equations, and what a `lagrangian` block derived.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub explain: Option<Explain>,
}

/// A phase that gave something up, and why.
#[derive(Debug, Serialize)]
pub struct LimitEntry {
    pub phase: String,
    pub note: String,
}

/// One phase of the pipeline: its time and the arena's size after it.
#[derive(Debug, Serialize)]
pub struct PhaseEntry {
    pub phase: String,
    pub milliseconds: f64,
    pub nodes: usize,
}

/// The phases as the report lists them.
pub fn phases(phases: &liectl_dsl::phases::Phases) -> Vec<PhaseEntry> {
    phases
        .0
        .iter()
        .map(|p| PhaseEntry { phase: p.name.to_string(), milliseconds: p.seconds * 1e3, nodes: p.nodes })
        .collect()
}

/// A shared subexpression: `let name = value`.
#[derive(Debug, Serialize)]
pub struct LetEntry {
    pub name: String,
    pub value: String,
}

/// The zero dynamics linearized at the operating point `state` (held by `input`).
#[derive(Debug, Serialize)]
pub struct ZeroDynamicsEntry {
    pub dimension: usize,
    /// The operating point x0, one value per state in `states` order: the model's
    /// `operating` line (states it does not name are 0), or all 0 without one.
    pub state: Vec<f64>,
    /// The constant input that holds x0, one per input.
    pub input: Vec<f64>,
    /// The eigenvalues as `[re, im]`, when they could be computed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eigenvalues: Option<Vec<[f64; 2]>>,
    /// `asymptotically stable`, `critical`, `unstable`, or why there is no verdict
    /// (`not an equilibrium`, `singular decoupling`, `no convergence`).
    pub stability: String,
    /// The sentence `inspect` and the warning print.
    pub summary: String,
}

/// The derived equations of motion (`--explain`), in `.lie` syntax.
#[derive(Debug, Serialize)]
pub struct Explain {
    /// x' = f(x) + g(x) u, one line per state: (state, f_i, `[g_ji]`).
    pub state_equations: Vec<StateEquation>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lagrangian: Option<EulerLagrange>,
}

#[derive(Debug, Serialize)]
pub struct StateEquation {
    pub state: String,
    pub f: String,
    /// One entry per input.
    pub g: Vec<String>,
}

/// d/dt(dL/dq') - dL/dq = Q written as M(q) q'' = b and solved for q''.
#[derive(Debug, Serialize)]
pub struct EulerLagrange {
    pub coordinates: Vec<String>,
    pub lagrangian: String,
    /// The generalized force on each coordinate.
    pub forces: Vec<String>,
    pub mass_matrix: Vec<Vec<String>>,
    /// The coordinates of each diagonal block M splits into, each block solved on its own.
    pub blocks: Vec<Vec<String>>,
    pub determinant: String,
    /// `M(q) q'' = b`, one equation per coordinate: (left, right).
    pub equations: Vec<(String, String)>,
    /// q'' = M(q)^-1 b, inputs included.
    pub accelerations: Vec<String>,
}

/// Every expression `--explain` prints: the state equations, then what a `lagrangian`
/// block derived.
fn explain_roots(analyzed: &Analyzed) -> Vec<ExprId> {
    let model = &analyzed.model;
    let mut roots: Vec<ExprId> = Vec::new();
    for i in 0..model.states.len() {
        roots.push(model.f[i]);
        roots.extend(model.g.iter().map(|g| g[i]));
    }
    if let Some(m) = &model.mechanics {
        roots.push(m.lagrangian);
        roots.extend(&m.forces);
        roots.extend(m.mass_matrix.iter().flatten());
        roots.push(m.determinant);
        roots.extend(m.lhs.iter().chain(&m.rhs).chain(&m.accelerations));
    }
    roots
}

/// The state equations and, for a Lagrangian model, the Euler-Lagrange equations, each
/// expression's text from `text`.
fn explain(analyzed: &Analyzed, text: &dyn Fn(ExprId) -> String) -> Explain {
    let model = &analyzed.model;
    let state_equations = model
        .states
        .iter()
        .enumerate()
        .map(|(i, s)| StateEquation {
            state: s.name.clone(),
            f: text(model.f[i]),
            g: model.g.iter().map(|g| text(g[i])).collect(),
        })
        .collect();
    let lagrangian = model.mechanics.as_ref().map(|m| EulerLagrange {
        coordinates: m.coordinates.clone(),
        lagrangian: text(m.lagrangian),
        forces: m.forces.iter().map(|&e| text(e)).collect(),
        mass_matrix: m.mass_matrix.iter().map(|row| row.iter().map(|&e| text(e)).collect()).collect(),
        blocks: m.blocks.iter().map(|b| b.coordinates.iter().map(|&i| m.coordinates[i].clone()).collect()).collect(),
        determinant: text(m.determinant),
        equations: m.lhs.iter().zip(&m.rhs).map(|(&l, &r)| (text(l), text(r))).collect(),
        accelerations: m.accelerations.iter().map(|&e| text(e)).collect(),
    });
    Explain { state_equations, lagrangian }
}

fn render_explain(out: &mut String, analyzed: &Analyzed, explain: &Explain) {
    use std::fmt::Write;
    let model = &analyzed.model;
    if let Some(el) = &explain.lagrangian {
        let _ =
            writeln!(out, "\nequations of motion, from the lagrangian (d/dt(dL/dq') - dL/dq = Q, as M(q) q'' = b):");
        let mut rows: Vec<(String, String)> = vec![("L".into(), el.lagrangian.clone())];
        for (q, force) in el.coordinates.iter().zip(&el.forces) {
            rows.push((format!("Q_{q}"), force.clone()));
        }
        for (i, row) in el.mass_matrix.iter().enumerate() {
            rows.push((if i == 0 { "M(q)".into() } else { String::new() }, format!("[ {} ]", row.join(",  "))));
        }
        rows.push(("det M".into(), el.determinant.clone()));
        let width = rows.iter().map(|r| r.0.len()).max().unwrap_or(0);
        for (label, text) in rows {
            let eq = if label.is_empty() { ' ' } else { '=' };
            let _ = writeln!(out, "  {label:<width$} {eq} {text}");
        }
        let _ = writeln!(out, "  the Euler-Lagrange equations, one per coordinate:");
        for (lhs, rhs) in &el.equations {
            let _ = writeln!(out, "    {lhs} = {rhs}");
        }
        if el.blocks.len() > 1 {
            let blocks: Vec<String> = el.blocks.iter().map(|b| format!("({})", b.join(", "))).collect();
            let _ = writeln!(
                out,
                "  M is block-diagonal, {} blocks: {}; each solved on its own, q''_B = adj(M_B) b_B / det M_B:",
                blocks.len(),
                blocks.join(", ")
            );
        } else {
            let _ = writeln!(out, "  solved for the accelerations, q'' = adj(M) b / det M:");
        }
        for (q, a) in el.coordinates.iter().zip(&el.accelerations) {
            let _ = writeln!(out, "    {q}'' = {a}");
        }
    }
    let inputs: Vec<&str> = model.inputs.iter().map(|u| u.name.as_str()).collect();
    let _ = writeln!(
        out,
        "
state equations, x' = f(x) + g(x) u:"
    );
    let width = explain.state_equations.iter().map(|e| e.state.len()).max().unwrap_or(0) + 5;
    for e in &explain.state_equations {
        let mut rhs = e.f.clone();
        for (g, u) in e.g.iter().zip(&inputs) {
            if g != "0" {
                rhs = liectl_dsl::model::input_term(&rhs, g, u);
            }
        }
        let _ = writeln!(out, "  {:<width$} = {rhs}", format!("der({})", e.state));
    }
}

/// A controller block as synthesized: its law and gains.
#[derive(Debug, Serialize)]
pub struct ControllerEntry {
    pub name: String,
    /// The generated type (`Fl`, `Ism`).
    pub type_name: String,
    pub kind: String,
    /// The closed-loop (FL) or surface (STA) polynomial, expanded.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub polynomial: Option<String>,
    pub gains: Vec<(String, f64)>,
}

#[derive(Debug, Serialize)]
pub struct LieEntry {
    pub output: String,
    pub lf: Vec<String>,
    pub lg_lf: Vec<String>,
}

#[derive(Debug, Serialize)]
pub struct ValueEntry {
    pub output: String,
    pub lf: Vec<f64>,
    pub lg_lf: Vec<f64>,
}

/// The cost of one derived expression: as a tree, as a DAG, and as straight-line code.
#[derive(Debug, Serialize)]
pub struct SizeEntry {
    pub expression: String,
    pub tree_nodes: u64,
    pub dag_nodes: usize,
    pub operations: usize,
}

/// Builds the report; `param_values` is every symbol's value (parameters from the file or
/// `--param`), `at` the state for `values`, `explain` whether to add the derived
/// equations of motion. Every expression is printed once, together
/// ([`Exprs::print_shared`](liectl_dsl::sym::Exprs::print_shared)): what they share
/// becomes the report's `lets`.
pub fn report(analyzed: &mut Analyzed, param_values: &[f64], at: Option<&At>, explain: bool) -> Report {
    let shown = display_forms(analyzed);
    let show = |e: ExprId| shown.get(&e).copied().unwrap_or(e);
    let model = &analyzed.model;
    let analysis = &analyzed.analysis;
    let exprs = &model.exprs;
    let mut roots: Vec<ExprId> =
        analysis.outputs.iter().flat_map(|o| o.lf.iter().chain(&o.lg_lf)).map(|&e| show(e)).collect();
    roots.extend(analysis.inverse.iter().flatten().flatten().map(|&e| show(e)));
    if explain {
        roots.extend(explain_roots(analyzed));
    }
    let printed = exprs.print_shared(&roots);
    let texts: std::collections::HashMap<ExprId, &str> =
        roots.iter().copied().zip(printed.roots.iter().map(String::as_str)).collect();
    let text = |e: ExprId| texts[&e].to_string();
    let print = |e: &ExprId| text(show(*e));
    let lets = printed.lets.iter().map(|(name, value)| LetEntry { name: name.clone(), value: value.clone() }).collect();
    let lie = analysis
        .outputs
        .iter()
        .map(|o| LieEntry {
            output: o.name.clone(),
            lf: o.lf.iter().map(print).collect(),
            lg_lf: o.lg_lf.iter().map(print).collect(),
        })
        .collect();
    let values = at.map(|at| values_at(analyzed, param_values, at));
    Report {
        controllers: analyzed.controllers.iter().map(|c| controller_entry(analyzed, c)).collect(),
        at_defaulted: at.map(|at| at.defaulted.clone()),
        model: model.name.clone(),
        title: model.title.clone(),
        states: model.states.iter().map(|s| s.name.clone()).collect(),
        inputs: model.inputs.iter().map(|s| s.name.clone()).collect(),
        outputs: model.outputs.iter().map(|s| s.name.clone()).collect(),
        relative_degree: analysis.relative_degree.clone(),
        full_state_linearizable: analysis.full_state_linearizable,
        zero_dynamics_dimension: analysis.zero_dynamics_dimension,
        zero_dynamics: analysis.zero_dynamics.as_ref().map(|z| zero_dynamics_entry(analyzed, z)),
        lets,
        lie,
        decoupling: analysis.decoupling.iter().map(|row| row.iter().map(print).collect()).collect(),
        inverse: analysis.inverse.as_ref().map(|b| b.iter().map(|row| row.iter().map(print).collect()).collect()),
        values,
        warnings: analyzed.diagnostics.warnings().map(|d| d.message.clone()).collect(),
        limits: analyzed
            .phases
            .notes()
            .map(|(phase, note)| LimitEntry { phase: phase.to_string(), note: note.to_string() })
            .collect(),
        phases: None,
        singularity: singularity_text(analyzed),
        trim: None,
        sizes: sizes(analyzed),
        explain: explain.then(|| self::explain(analyzed, &text)),
    }
}

/// Each output's L_f^k h and L_g L_f^(r-1) h at the `--at` state.
fn values_at(analyzed: &Analyzed, param_values: &[f64], at: &At) -> Vec<ValueEntry> {
    let (model, exprs) = (&analyzed.model, &analyzed.model.exprs);
    let mut point = param_values.to_vec();
    for (s, v) in model.states.iter().zip(&at.state) {
        point[s.symbol.0 as usize] = *v;
    }
    analyzed
        .analysis
        .outputs
        .iter()
        .map(|o| ValueEntry {
            output: o.name.clone(),
            lf: o.lf.iter().map(|&e| exprs.eval_at(e, &point)).collect(),
            lg_lf: o.lg_lf.iter().map(|&e| exprs.eval_at(e, &point)).collect(),
        })
        .collect()
}

/// The size and cost of each output's L_f^r h and L_g L_f^(r-1) h.
fn sizes(analyzed: &Analyzed) -> Vec<SizeEntry> {
    let (model, exprs) = (&analyzed.model, &analyzed.model.exprs);
    let mut sizes = Vec::new();
    for o in &analyzed.analysis.outputs {
        let r = o.relative_degree;
        let mut add = |name: String, e: ExprId| {
            sizes.push(SizeEntry {
                expression: name,
                tree_nodes: exprs.tree_size(e),
                dag_nodes: exprs.dag_size(&[e]),
                operations: exprs.program(&[e]).operation_count(),
            })
        };
        add(format!("{} {}", lf_name(r), o.name), o.lf[r]);
        for (j, &e) in o.lg_lf.iter().enumerate() {
            add(lg_lf_name(&model.inputs[j].name, r - 1, &o.name), e);
        }
    }
    sizes
}

/// A controller's kind, polynomials and gains.
fn controller_entry(analyzed: &Analyzed, c: &liectl_dsl::synth::Controller) -> ControllerEntry {
    use liectl_dsl::synth::Law;
    let model = &analyzed.model;
    // One polynomial, or one per output: `y1: s^4 + ...; y2: ...`.
    let polynomial = c.law.kind().polynomials().map(|polys| {
        if polys.len() == 1 {
            return polys[0].display();
        }
        let outputs = model.outputs.iter();
        outputs.zip(polys).map(|(o, p)| format!("{}: {}", o.name, p.display())).collect::<Vec<_>>().join("; ")
    });
    let names: Vec<&str> = model.outputs.iter().map(|o| o.name.as_str()).collect();
    let mut gains: Vec<(String, f64)> = c.law.kind().gains(&names).into_iter().map(|(n, v)| (n, v.to_f64())).collect();
    if let Law::Sta(sta) = &c.law {
        gains.push(("equivalent".into(), if sta.equivalent { 1.0 } else { 0.0 }));
    }
    if names.len() > 1 {
        gains.push(("min_rcond".into(), c.min_rcond.to_f64()));
    }
    ControllerEntry {
        name: c.name.clone(),
        type_name: c.type_name.clone(),
        kind: c.law.kind().name().into(),
        polynomial,
        gains,
    }
}

/// The zero dynamics' dimension, the point they are linearized at, and their verdict.
fn zero_dynamics_entry(analyzed: &Analyzed, z: &liectl_dsl::zero_dynamics::ZeroDynamics) -> ZeroDynamicsEntry {
    use liectl_dsl::zero_dynamics::{Stability, Verdict};
    let (eigenvalues, stability) = match &z.verdict {
        Verdict::Eigenvalues { values, stability } => (
            Some(values.iter().map(|&(re, im)| [re, im]).collect()),
            match stability {
                Stability::AsymptoticallyStable => "asymptotically stable",
                Stability::Critical => "critical",
                Stability::Unstable => "unstable",
            },
        ),
        Verdict::NotAnEquilibrium { .. } => (None, "not an equilibrium"),
        Verdict::SingularDecoupling => (None, "singular decoupling"),
        Verdict::NoConvergence => (None, "no convergence"),
    };
    ZeroDynamicsEntry {
        dimension: z.dimension,
        state: z.state.clone(),
        input: z.input.clone(),
        eigenvalues,
        stability: stability.into(),
        summary: z.describe(&analyzed.model),
    }
}

/// The form each derived expression is shown in: expanded (every term on its own, as in a
/// paper's appendix) unless that is more than twice the size of the form liectl keeps
/// for code generation (the cheaper one), or takes more than the expansion budget.
pub fn display_forms(analyzed: &mut Analyzed) -> std::collections::HashMap<ExprId, ExprId> {
    let exprs = &mut analyzed.model.exprs;
    let mut shown = std::collections::HashMap::new();
    let roots: Vec<ExprId> =
        analyzed.analysis.outputs.iter().flat_map(|o| o.lf.iter().chain(&o.lg_lf).copied()).collect();
    for e in roots {
        let Some(expanded) = exprs.expand_within(e, liectl_dsl::sym::cost::EXPAND_BUDGET) else { continue };
        if exprs.tree_size(expanded) <= 2 * exprs.tree_size(e) {
            shown.insert(e, expanded);
        }
    }
    shown
}

fn singularity_text(analyzed: &Analyzed) -> String {
    let names = &analyzed.model.states;
    let point =
        |at: &[f64]| names.iter().zip(at).map(|(s, v)| format!("{} = {v:.4}", s.name)).collect::<Vec<_>>().join(", ");
    match (&analyzed.analysis.singularity, analyzed.analysis.determinant) {
        (_, None) => "not searched (the decoupling matrix is not square or larger than 3x3)".into(),
        (Singularity::None, Some(det))
            if !analyzed.model.exprs.depends_on_any(det, &analyzed.model.state_symbols()) =>
        {
            "none: a nonzero constant".into()
        }
        (Singularity::None, _) => "none found in the searched box".into(),
        (Singularity::ZeroForTheseParameters, _) => "zero for these parameter values".into(),
        (Singularity::SignChange { at }, _) => format!("changes sign; vanishes near {}", point(at)),
        (Singularity::NearZero { at, ratio }, _) => {
            format!("close to zero ({ratio:.2e} of its largest) near {}", point(at))
        }
    }
}

/// The readable report: what one would paste into a paper's appendix.
pub fn render_text(analyzed: &Analyzed, report: &Report, param_values: &[f64]) -> String {
    let mut out = String::new();
    render_header(&mut out, analyzed, report, param_values);
    if let Some(explain) = &report.explain {
        render_explain(&mut out, analyzed, explain);
    }
    render_lie(&mut out, analyzed, report);
    render_structure(&mut out, analyzed, report);
    render_controllers(&mut out, report);
    render_costs(&mut out, report);
    if let Some(trim) = &report.trim {
        render_trim(&mut out, trim);
    }
    if let Some(phases) = &report.phases {
        render_timings(&mut out, phases);
    }
    out
}

/// The model's name, states, inputs, outputs and parameters, and the shared `let`s.
fn render_header(out: &mut String, analyzed: &Analyzed, report: &Report, param_values: &[f64]) {
    let model = &analyzed.model;
    let _ = write!(out, "model {}", report.model);
    if let Some(title) = &report.title {
        let _ = write!(out, ": {title}");
    }
    out.push_str("\n\n");
    let interval = |r: Option<(f64, f64)>| r.map(|(lo, hi)| format!(" in [{lo}, {hi}]")).unwrap_or_default();
    let states: Vec<String> = model.states.iter().map(|s| format!("{}{}", s.name, interval(s.range))).collect();
    let inputs: Vec<String> = model.inputs.iter().map(|s| format!("{}{}", s.name, interval(s.range))).collect();
    let _ = writeln!(out, "  states      {}   (n = {})", states.join(", "), states.len());
    let _ = writeln!(out, "  inputs      {}", inputs.join(", "));
    for o in &model.outputs {
        let _ = writeln!(out, "  output      {} = {}", o.name, model.exprs.print(o.expr));
    }
    let params: Vec<String> =
        model.params.iter().map(|p| format!("{} = {}", p.name, param_values[p.symbol.0 as usize])).collect();
    if !params.is_empty() {
        let _ = writeln!(out, "  parameters  {}", params.join(", "));
    }
    if let Some(defaulted) = report.at_defaulted.as_ref().filter(|d| !d.is_empty()) {
        let _ = writeln!(out, "  values at   the --at state; not named there, so 0: {}", defaulted.join(", "));
    }
    if !report.lets.is_empty() {
        let _ = writeln!(out, "\nshared subexpressions (each written once; the expressions below name them):");
        let width = report.lets.iter().map(|l| l.name.len()).max().unwrap_or(0);
        for l in &report.lets {
            let _ = writeln!(out, "  {:<width$} = {}", l.name, l.value);
        }
    }
}

/// Each output's relative degree and Lie derivatives (with their values at `--at`).
fn render_lie(out: &mut String, analyzed: &Analyzed, report: &Report) {
    let lie: std::collections::HashMap<&str, &LieEntry> = report.lie.iter().map(|l| (l.output.as_str(), l)).collect();
    let model = &analyzed.model;
    for (i, o) in analyzed.analysis.outputs.iter().enumerate() {
        let _ = writeln!(out, "\noutput {}: relative degree {}", o.name, o.relative_degree);
        let values = report.values.as_ref().map(|v| &v[i]);
        let mut rows: Vec<(String, String, Option<f64>)> = Vec::new();
        for k in 0..o.lf.len() {
            let name = if k == 0 { "h".to_string() } else { format!("{} h", lf_name(k)) };
            rows.push((name, lie[o.name.as_str()].lf[k].clone(), values.map(|v| v.lf[k])));
        }
        let r = o.relative_degree;
        for j in 0..o.lg_lf.len() {
            let name = lg_lf_name(&model.inputs[j].name, r - 1, "h");
            rows.push((name, lie[o.name.as_str()].lg_lf[j].clone(), values.map(|v| v.lg_lf[j])));
        }
        let width = rows.iter().map(|r| r.0.len()).max().unwrap_or(0);
        for (name, text, value) in rows {
            match value {
                Some(v) => {
                    let _ =
                        writeln!(out, "  {name:<width$} = {text}\n  {:<width$}   (= {v:.9e} at the given state)", "");
                }
                None => {
                    let _ = writeln!(out, "  {name:<width$} = {text}");
                }
            }
        }
    }
}

/// The decoupling matrix (and its closed-form inverse), linearizability and the zero
/// dynamics, and where the decoupling vanishes in the searched box.
fn render_structure(out: &mut String, analyzed: &Analyzed, report: &Report) {
    let (model, analysis) = (&analyzed.model, &analyzed.analysis);
    if analysis.decoupling.len() > 1 || analysis.decoupling.first().is_some_and(|r| r.len() > 1) {
        let _ = writeln!(out, "\ndecoupling matrix A(x), A[i][j] = L_gj L_f^(r_i-1) h_i:");
        for row in &report.decoupling {
            let _ = writeln!(out, "  [ {} ]", row.join(",  "));
        }
        if let Some(inverse) = &report.inverse {
            let _ = writeln!(out, "its inverse in closed form, which the steps compute (no solve at run time):");
            for row in inverse {
                let _ = writeln!(out, "  [ {} ]", row.join(",  "));
            }
        }
    }
    let total: usize = analysis.relative_degree.iter().sum();
    let _ = writeln!(out);
    if analysis.full_state_linearizable {
        let _ = writeln!(out, "full-state linearizable: yes (sum of relative degrees = n = {total}); no zero dynamics");
    } else {
        let _ = writeln!(
            out,
            "full-state linearizable: no (sum of relative degrees {total} < n = {}); zero dynamics of dimension {}",
            model.states.len(),
            analysis.zero_dynamics_dimension
        );
        if let Some(z) = &report.zero_dynamics {
            let mark = if z.stability == "asymptotically stable" { "" } else { "warning: " };
            let _ = writeln!(out, "  {mark}{}", z.summary);
        }
    }
    let _ = writeln!(out, "where the decoupling vanishes: {}", report.singularity);
    let boxed: Vec<String> = model
        .states
        .iter()
        .zip(&analysis.search_box)
        .map(|(s, &(lo, hi, source))| {
            let why = match source {
                BoxSource::Declared => "declared",
                BoxSource::CommandLine => "--box",
                BoxSource::Angle => "angle",
                BoxSource::Default => "default",
            };
            format!("{} in [{lo:.4}, {hi:.4}] ({why})", s.name)
        })
        .collect();
    let _ = writeln!(out, "  searched    {}", boxed.join(", "));
}

/// Each controller with its polynomial and gains.
fn render_controllers(out: &mut String, report: &Report) {
    if report.controllers.is_empty() {
        return;
    }
    let _ = writeln!(out, "\ncontrollers:");
    for c in &report.controllers {
        let poly = c.polynomial.as_ref().map(|p| format!(", p(s) = {p}")).unwrap_or_default();
        let _ = write!(out, "  {} ({}, type {}){poly}", c.name, c.kind, c.type_name);
        // One line per output (`y1.k0 = ...`), then the block's own settings.
        let mut line_of = None;
        for (i, (n, v)) in c.gains.iter().enumerate() {
            let prefix = n.split_once('.').map(|(o, _)| o);
            let separator = if i > 0 && prefix == line_of { ", " } else { "\n    " };
            line_of = prefix;
            let _ = write!(out, "{separator}{n} = {v}");
        }
        let _ = writeln!(out);
    }
}

/// Each derived expression's size and cost, and what was left undone over a budget.
fn render_costs(out: &mut String, report: &Report) {
    let _ = writeln!(out, "\ncost (nodes as a tree / distinct nodes / operations after CSE):");
    for s in &report.sizes {
        let _ = writeln!(out, "  {:<16} {} / {} / {}", s.expression, s.tree_nodes, s.dag_nodes, s.operations);
    }
    if !report.limits.is_empty() {
        let _ = writeln!(out, "\nleft undone (over a budget):");
        for l in &report.limits {
            let _ = writeln!(out, "  {}: {}", l.phase, l.note);
        }
    }
}

/// Each phase's time and the arena's size after it (`--timings`).
fn render_timings(out: &mut String, phases: &[PhaseEntry]) {
    let _ = writeln!(out, "\ntimings (the arena's size after each phase):");
    let width = phases.iter().map(|p| p.phase.len()).max().unwrap_or(0);
    for p in phases {
        let _ = writeln!(out, "  {:<width$}  {:>9.3} ms  {:>9} nodes", p.phase, p.milliseconds, p.nodes);
    }
    let total: f64 = phases.iter().map(|p| p.milliseconds).sum();
    let _ = writeln!(out, "  {:<width$}  {total:>9.3} ms", "total");
}

/// The equilibrium `--trim` found (`liectl_dsl::trim`), or why none was.
#[derive(Clone, Debug, serde::Serialize)]
pub struct TrimReport {
    /// The states and inputs held, by name.
    pub held: Vec<String>,
    /// Each state's value there, then each input's (None where no equilibrium was found).
    pub state: Option<Vec<(String, f64)>>,
    pub input: Option<Vec<(String, f64)>>,
    /// The largest |f(x) + g(x) u| there.
    pub residual: Option<f64>,
    pub iterations: Option<usize>,
    /// The eigenvalues `[re, im]` of ∂(f + g u)/∂x there.
    pub eigenvalues: Option<Vec<[f64; 2]>>,
    /// Why no equilibrium was found.
    pub error: Option<String>,
}

/// What `--trim NAME=VALUE,...` holds: one entry per state, then per input (None: free),
/// or the error naming what the model does not have.
pub fn trim_hold(model: &Model, pairs: &[(String, f64)]) -> Result<Vec<Option<f64>>, String> {
    let names: Vec<&str> = model.states.iter().chain(&model.inputs).map(|v| v.name.as_str()).collect();
    let mut held = vec![None; names.len()];
    for (name, v) in pairs {
        let Some(k) = names.iter().position(|n| n == name) else {
            return Err(format!(
                "`{name}` is not a state or an input of `{}` (they are: {})",
                model.name,
                names.join(", ")
            ));
        };
        held[k] = Some(*v);
    }
    Ok(held)
}

/// The equilibrium nearest the operating point (the `operating` line, or 0; inputs from
/// 0) with `held` states and inputs at their values.
pub fn trim(model: &Model, values: &[f64], held: &[Option<f64>]) -> TrimReport {
    let n = model.states.len();
    let mut state = model.operating_state(values);
    let mut input = vec![0.0; model.inputs.len()];
    for (k, h) in held.iter().enumerate() {
        if let Some(v) = *h {
            if k < n { state[k] = v } else { input[k - n] = v }
        }
    }
    let fixed: Vec<bool> = held.iter().map(Option::is_some).collect();
    let names: Vec<String> = model.states.iter().chain(&model.inputs).map(|v| v.name.clone()).collect();
    let held_names = names.iter().zip(held).filter(|(_, h)| h.is_some()).map(|(n, _)| n.clone()).collect();
    let named = |values: &[f64], names: &[String]| names.iter().cloned().zip(values.iter().copied()).collect();
    match liectl_dsl::trim::trim(model, values, &state, &input, &fixed) {
        Ok(t) => TrimReport {
            held: held_names,
            state: Some(named(&t.state, &names[..n])),
            input: Some(named(&t.input, &names[n..])),
            residual: Some(t.residual),
            iterations: Some(t.iterations),
            eigenvalues: t.eigenvalues.map(|v| v.iter().map(|&(re, im)| [re, im]).collect()),
            error: None,
        },
        Err(e) => TrimReport {
            held: held_names,
            state: None,
            input: None,
            residual: None,
            iterations: None,
            eigenvalues: None,
            error: Some(e.to_string()),
        },
    }
}

fn render_trim(out: &mut String, trim: &TrimReport) {
    let held = if trim.held.is_empty() { "nothing held".to_string() } else { format!("{} held", trim.held.join(", ")) };
    let _ = writeln!(out, "\ntrim (the equilibrium nearest the operating point, {held}):");
    let list = |v: &[(String, f64)]| v.iter().map(|(n, x)| format!("{n} = {x:.6}")).collect::<Vec<_>>().join(", ");
    match (&trim.state, &trim.input, &trim.error) {
        (Some(state), Some(input), _) => {
            let _ = writeln!(out, "  state: {}", list(state));
            if !input.is_empty() {
                let _ = writeln!(out, "  input: {}", list(input));
            }
            let _ = writeln!(
                out,
                "  residual: max |f(x) + g(x) u| = {:.2e} after {} Newton steps",
                trim.residual.unwrap_or(f64::NAN),
                trim.iterations.unwrap_or(0)
            );
            let eigenvalues = match &trim.eigenvalues {
                Some(v) => v.iter().map(|&[re, im]| complex(re, im)).collect::<Vec<_>>().join(", "),
                None => "(the decomposition did not converge)".to_string(),
            };
            let _ = writeln!(out, "  linearization d(f + g u)/dx there, eigenvalues: {eigenvalues}");
        }
        (_, _, Some(e)) => {
            let _ = writeln!(out, "  {e}");
        }
        _ => {}
    }
}

/// `L_f^k` as written in the report (`L_f` for k = 1).
fn lf_name(k: usize) -> String {
    if k == 1 { "L_f".to_string() } else { format!("L_f^{k}") }
}

/// `L_u L_f^k h` (`L_u h` for k = 0).
fn lg_lf_name(input: &str, k: usize, output: &str) -> String {
    match k {
        0 => format!("L_{input} {output}"),
        k => format!("L_{input} {} {output}", lf_name(k)),
    }
}

#[cfg(test)]
mod explain_tests {
    use super::*;
    use liectl_dsl::source::SourceFile;

    /// `--explain` on a pendulum written as a Lagrangian: L, the force, M, det M, the
    /// Euler-Lagrange equation, the acceleration and the state equations.
    #[test]
    fn explain_shows_the_derived_equations_of_motion() {
        let text = "model pendulum_el\nparam J = 2\nparam MgL = 3\ncoords q\ninput tau\nlagrangian { L = J/2*q'^2 + MgL*cos(q); force q = tau }\noutput y = q\n";
        let file = SourceFile::new("pendulum_el.lie", text);
        let mut analyzed = liectl_dsl::analyze(&file, &Default::default()).expect("a valid model");
        let values = analyzed.model.default_symbol_values();
        let report = report(&mut analyzed, &values, None, true);
        let text = render_text(&analyzed, &report, &values);
        for line in [
            "  L     = 0.5*J*q'^2 + MgL*cos(q)",
            "  Q_q   = tau",
            "  M(q)  = [ J ]",
            "  det M = J",
            "    J*q'' = tau - MgL*sin(q)",
            "    q'' = (tau - MgL*sin(q))/J",
            "  der(q)  = q'",
            "  der(q') = -MgL*sin(q)/J + (1/J)*tau",
        ] {
            assert!(text.lines().any(|l| l == line), "no line `{line}` in\n{text}");
        }
    }
}
