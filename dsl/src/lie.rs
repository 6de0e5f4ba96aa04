//! Lie-derivative analysis: L_f^k h, L_g L_f^(r-1) h, relative degrees, the decoupling
//! matrix, zero dynamics, and where the decoupling can vanish.
//!
//! For x' = f(x) + sum_j g_j(x) u_j and an output h, L_f φ = ∇φ · f and L_gj φ = ∇φ · g_j.
//! The relative degree r of h is the first k with some L_gj L_f^(k-1) h not identically
//! zero: then h^(r) = L_f^r h + sum_j (L_gj L_f^(r-1) h) u_j. "Identically zero" is
//! decided symbolically (the canonical form is 0), else by evaluation at random states
//! (`zero_test.rs`): a symbolic non-zero that evaluates to zero everywhere sampled,
//! for generic parameter values too, is treated as zero, with a warning, since the
//! simplifier does not know every identity. A term that exists but that the parameter
//! values in force remove is a warning naming them (a 0), or an error where it overflows
//! or is lost to rounding (a mass of 1e-30 to a high power, an inertia of 1e30).

use crate::diag::{Diagnostic, Diagnostics};
use crate::model::Model;
use crate::phases::Phases;
use crate::sym::cost::{Context, EXPAND_BUDGET, EXPAND_LIMIT, FACTOR_LIMIT, NODE_BUDGET};
use crate::sym::{ExprId, Exprs, Func, Node, Program, SymbolId};
use crate::zero_dynamics::short;
use crate::zero_test::{self, Verdict, ZeroTest};
use std::time::Instant;

/// How many points the search for a vanishing decoupling term evaluates.
const SEARCH_POINTS: usize = 4096;
/// The half-width of the interval searched for a state with no declared or given range.
pub const DEFAULT_HALF_WIDTH: f64 = 10.0;

/// What the analysis found for one output h.
#[derive(Clone, Debug)]
pub struct OutputAnalysis {
    /// The output's name.
    pub name: String,
    /// Its relative degree r: the first k with some L_gj L_f^(k-1) h not identically zero.
    pub relative_degree: usize,
    /// `lf[k]` is L_f^k h for k = 0..=r.
    pub lf: Vec<ExprId>,
    /// `lg_lf[j]` is L_gj L_f^(r-1) h, one per input.
    pub lg_lf: Vec<ExprId>,
}

/// Where a decoupling term (or the decoupling matrix's determinant) can vanish.
#[derive(Clone, Debug, PartialEq)]
pub enum Singularity {
    /// Nonzero everywhere searched (or a nonzero constant).
    None,
    /// A constant that is zero for the file's parameter values.
    ZeroForTheseParameters,
    /// Changes sign in the box: it vanishes at (about) this state.
    SignChange {
        /// The state, one value per state.
        at: Vec<f64>,
    },
    /// Does not change sign but comes within `ratio` of zero (relative to its largest
    /// magnitude in the box) at this state.
    NearZero {
        /// The state, one value per state.
        at: Vec<f64>,
        /// Its smallest magnitude found over its largest in the box.
        ratio: f64,
    },
}

/// The analysis of a model's outputs: Lie derivatives, relative degrees, the decoupling
/// matrix, where it can vanish, and the zero dynamics.
#[derive(Clone, Debug)]
pub struct Analysis {
    /// Each output's derivatives, in `output` order.
    pub outputs: Vec<OutputAnalysis>,
    /// `decoupling[i][j]` = L_gj L_f^(r_i - 1) h_i.
    pub decoupling: Vec<Vec<ExprId>>,
    /// `det(decoupling)` for a square system up to 3x3 (the entry itself when 1x1);
    /// beyond, the singularity search evaluates it numerically.
    pub determinant: Option<ExprId>,
    /// A(x)^-1 row by row, for a 2x2 or 3x3 A whose inverse simplifies
    /// ([`crate::inverse`]: A^-1 = J K^-1 D(q) for links driven through springs).
    pub inverse: Option<Vec<Vec<ExprId>>>,
    /// Each output's relative degree r_i, in `output` order.
    pub relative_degree: Vec<usize>,
    /// `n - sum r_i` (0 when full-state linearizable).
    pub zero_dynamics_dimension: usize,
    /// For a square model with zero dynamics: their linearization at the operating point
    /// (the `operating` line's, or x = 0) and whether it is stable.
    pub zero_dynamics: Option<crate::zero_dynamics::ZeroDynamics>,
    /// Whether the model is square and its relative degrees add up to n (no zero dynamics).
    pub full_state_linearizable: bool,
    /// Where the decoupling term (the determinant, with several outputs) can vanish in the
    /// searched box; [`Singularity::None`] for a model that is not square.
    pub singularity: Singularity,
    /// The box searched: per state (lower, upper, where it came from).
    pub search_box: Vec<(f64, f64, BoxSource)>,
}

/// Where a state's search interval came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BoxSource {
    /// The state's interval in the file (`in [lower, upper]`).
    Declared,
    /// Given on the command line ([`Options::search_box`]).
    CommandLine,
    /// The state is an angle (it appears only inside periodic functions): one period.
    Angle,
    /// None of the others: ±[`DEFAULT_HALF_WIDTH`].
    Default,
}

/// What the analysis takes from outside the file: search intervals, parameter values,
/// and a work budget.
#[derive(Clone, Debug)]
pub struct Options {
    /// Search intervals given on the command line, by state name.
    pub search_box: Vec<(String, f64, f64)>,
    /// Parameter values overriding the file's, by name.
    pub params: Vec<(String, f64)>,
    /// The most distinct expression nodes the derivation may make ([`NODE_BUDGET`]).
    pub node_budget: usize,
}

impl Default for Options {
    fn default() -> Self {
        Options { search_box: Vec::new(), params: Vec::new(), node_budget: NODE_BUDGET }
    }
}

/// Analyses every output of a checked model. Errors (an output no input reaches) and
/// warnings go to `diags`, what each part cost (and what it gave up) to `phases`; returns
/// `None` if an output has no relative degree.
pub fn analyze(model: &mut Model, options: &Options, diags: &mut Diagnostics, phases: &mut Phases) -> Option<Analysis> {
    let values = symbol_values(model, options);
    let search_box = search_box(model, options);
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let (f, g) = nominal_fields(model);
    let mut zero_test = ZeroTest::new(model, &values, &search_box, &mut rng);
    let outputs = derivatives(model, (&f, &g), options.node_budget, &mut zero_test, diags, phases)?;
    let decoupling: Vec<Vec<ExprId>> = outputs.iter().map(|o| o.lg_lf.clone()).collect();
    let relative_degree: Vec<usize> = outputs.iter().map(|o| o.relative_degree).collect();
    let n = model.states.len();
    let total: usize = relative_degree.iter().sum();
    let square = decoupling.len() == model.inputs.len();
    // error: the decoupling matrix has rank 1 of 2 at every state
    if square && decoupling.len() > 1 {
        let rank = largest_rank(model, &decoupling, &values, &search_box, &mut rng);
        if rank < decoupling.len() {
            report_rank(model, rank, decoupling.len(), diags);
            return None;
        }
    }
    let start = Instant::now();
    let determinant =
        if square && decoupling.len() <= 3 { Some(determinant(&mut model.exprs, &decoupling)) } else { None };
    let inverse = if square { closed_form_inverse(model, &decoupling, start, phases) } else { None };
    let start = Instant::now();
    let singularity = if square {
        find_singularity(model, determinant, &decoupling, &values, &search_box, &mut rng)
    } else {
        Singularity::None
    };
    phases.record("singularity search", start, model.exprs.len());
    report_singularity(model, &decoupling, determinant, &singularity, diags);
    let x0 = operating_point(model, &values, diags);
    if let Some(det) = determinant {
        report_undefined_at(model, det, &values, &x0, &relative_degree, diags);
    }
    let start = Instant::now();
    let zero_dynamics =
        (total < n && square).then(|| crate::zero_dynamics::linearized(model, &f, &g, &relative_degree, &values, &x0));
    if zero_dynamics.is_some() {
        phases.record("zero dynamics", start, model.exprs.len());
    }
    report_structure(model, &relative_degree, decoupling.len(), zero_dynamics.as_ref(), diags);
    Some(Analysis {
        outputs,
        decoupling,
        determinant,
        inverse,
        relative_degree,
        zero_dynamics_dimension: n.saturating_sub(total),
        zero_dynamics,
        full_state_linearizable: square && total == n,
        singularity,
        search_box,
    })
}

/// Each output's Lie derivatives and relative degree (`None` if one has none; the errors
/// are in `diags`). What the controllers' step computes: each output's derivatives, then
/// its row of the decoupling matrix; each form is chosen for what it shares with those
/// before.
fn derivatives(
    model: &mut Model,
    (f, g): (&[ExprId], &[Vec<ExprId>]),
    node_budget: usize,
    zero_test: &mut ZeroTest,
    diags: &mut Diagnostics,
    phases: &mut Phases,
) -> Option<Vec<OutputAnalysis>> {
    let start = Instant::now();
    let mut context = Context::new(&model.state_symbols());
    let mut outputs = Vec::new();
    let mut failed = false;
    for index in 0..model.outputs.len() {
        match analyze_output(model, f, g, index, node_budget, zero_test, &mut context, diags) {
            Some(o) => outputs.push(o),
            None => failed = true,
        }
    }
    phases.record("Lie derivatives and relative degree", start, model.exprs.len());
    if context.skipped() > 0 {
        phases.note(
            "Lie derivatives and relative degree",
            format!(
                "{} derivatives kept as built, their expanded and factored forms not tried: larger than {EXPAND_LIMIT} nodes as a tree, or expanding them takes more than {EXPAND_BUDGET} nodes",
                context.skipped()
            ),
        );
    }
    (!failed).then_some(outputs)
}

/// A(x)^-1 in closed form where it simplifies (`inverse`); the phase, begun at `start`,
/// is recorded with why not.
fn closed_form_inverse(
    model: &mut Model,
    decoupling: &[Vec<ExprId>],
    start: Instant,
    phases: &mut Phases,
) -> Option<Vec<Vec<ExprId>>> {
    let fixed = model.fixed_symbols();
    let inverse = crate::inverse::closed_form(&mut model.exprs, decoupling, &fixed);
    phases.record("closed-form inverse", start, model.exprs.len());
    match inverse {
        Ok(inverse) => Some(inverse),
        Err(why) => {
            if decoupling.len() > 1 {
                phases.note("closed-form inverse", why.to_string());
            }
            None
        }
    }
}

/// The warnings of the model's structure: zero dynamics, relative degrees that add up
/// to more than the states, a decoupling matrix that is not square (`outputs` rows).
fn report_structure(
    model: &Model,
    relative_degree: &[usize],
    outputs: usize,
    zero_dynamics: Option<&crate::zero_dynamics::ZeroDynamics>,
    diags: &mut Diagnostics,
) {
    let n = model.states.len();
    let total: usize = relative_degree.iter().sum();
    let square = outputs == model.inputs.len();
    // warning: the model has zero dynamics of dimension 2 (relative degree 2 of 4 states)
    //   = note: linearized at x = 0 (V = 0), the zero dynamics have the eigenvalues ...
    if let Some(zero) = zero_dynamics {
        diags.push(
            Diagnostic::warning(format!(
                "the model has zero dynamics of dimension {} (relative degree {} of {} states)",
                n - total,
                if relative_degree.len() == 1 { relative_degree[0].to_string() } else { format!("{relative_degree:?}") },
                n
            ))
            .at(model.outputs[0].span, "this output does not see the whole state")
            .note("exact linearization makes the remaining internal dynamics unobservable from the output; they must be stable for tracking to be safe")
            .note(zero.describe(model)),
        );
    }
    if total > n {
        // Only possible when the outputs are not independent (their decoupling rows are).
        diags.push(
            Diagnostic::warning(format!("the relative degrees add up to {total}, more than the {n} states"))
                .at(model.outputs[0].span, "the outputs are not independent of each other")
                .note("no state feedback can steer all of them independently"),
        );
    }
    if !square {
        diags.push(
            Diagnostic::warning(format!(
                "{} outputs and {} inputs: the decoupling matrix is not square",
                outputs,
                model.inputs.len()
            ))
            .at(model.outputs[0].span, "exact input-output linearization needs as many outputs as inputs"),
        );
    }
}

/// The Lie derivative of `phi` along the vector field `field` (one entry per state), in
/// whichever of its canonical forms, as built or expanded, is cheaper to compute next to
/// `context` (the expressions the same program computes anyway: the lower derivatives),
/// so a form that reuses their subexpressions wins over one that is smaller on its own
/// but recomputes them.
///
/// Expanding makes every cancellation show (the paper's `L_g L_f^3 h` collapses to a
/// constant), but multiplies out products of sums, which for a model with several
/// coupled nonlinear terms grows the expression many times over (the DC-motor example's
/// L_f^5 h takes 781 operations expanded against 107 as built). Taking the cheaper form
/// at each order gets the best of both.
pub fn lie_derivative(
    exprs: &mut Exprs,
    phi: ExprId,
    field: &[ExprId],
    states: &[SymbolId],
    context: &mut Context,
) -> ExprId {
    let built = lie_derivative_as_built(exprs, phi, field, states);
    if exprs.is_zero(built) {
        return built;
    }
    let expanded = match exprs.tree_size(built) {
        size if size > EXPAND_LIMIT => None,
        _ => exprs.expand_within(built, EXPAND_BUDGET),
    };
    let Some(expanded) = expanded else {
        context.skip();
        return built;
    };
    if exprs.tree_size(expanded) > FACTOR_LIMIT {
        return context.cheapest(exprs, &[built, expanded]);
    }
    let factored = exprs.factor(expanded);
    context.cheapest(exprs, &[built, expanded, factored])
}

fn lie_derivative_as_built(exprs: &mut Exprs, phi: ExprId, field: &[ExprId], states: &[SymbolId]) -> ExprId {
    let field: Vec<(SymbolId, ExprId)> = states.iter().copied().zip(field.iter().copied()).collect();
    exprs.directional(phi, &field)
}

/// The operating point the zero dynamics are linearized at: the `operating` line's (the
/// origin without one) or, where the line ends with `trim`, the equilibrium nearest it
/// (every state and input free). A trim that finds none is a warning at the line, and the
/// point is taken as written.
fn operating_point(model: &Model, values: &[f64], diags: &mut Diagnostics) -> Vec<f64> {
    let x0 = model.operating_state(values);
    let Some(line) = model.operating.as_ref().filter(|o| o.trim) else { return x0 };
    let free = vec![false; model.states.len() + model.inputs.len()];
    match crate::trim::trim(model, values, &x0, &vec![0.0; model.inputs.len()], &free) {
        Ok(t) => t.state,
        Err(e) => {
            // warning: `operating ... trim`: no equilibrium found: ...
            diags.push(
                Diagnostic::warning(format!("`operating ... trim`: {e}"))
                    .at(line.span, "the operating point is taken as written")
                    .help("move the guess nearer an equilibrium, or check f(x) + g(x) u = 0 has one"),
            );
            x0
        }
    }
}

/// `f` and `g` as the controllers see them: with every disturbance at zero.
pub fn nominal_fields(model: &mut Model) -> (Vec<ExprId>, Vec<Vec<ExprId>>) {
    let fields = model_fields(model);
    nominal_fields_in(&mut model.exprs, fields)
}

/// [`nominal_fields`] of `model`'s fields (`f`, `g` and the disturbances' symbols),
/// built in `exprs` (the model's arena or a copy of it).
pub fn nominal_fields_in(exprs: &mut Exprs, (f, g, disturbances): ModelFields) -> (Vec<ExprId>, Vec<Vec<ExprId>>) {
    let zero = exprs.zero();
    let at_zero: std::collections::HashMap<SymbolId, ExprId> = disturbances.iter().map(|&d| (d, zero)).collect();
    let f = f.iter().map(|&e| exprs.substitute(e, &at_zero)).collect();
    let g = g.iter().map(|gj| gj.iter().map(|&e| exprs.substitute(e, &at_zero)).collect()).collect();
    (f, g)
}

/// A model's `f`, `g` and disturbance symbols, apart from its arena.
pub type ModelFields = (Vec<ExprId>, Vec<Vec<ExprId>>, Vec<SymbolId>);

/// [`ModelFields`] of `model`.
pub fn model_fields(model: &Model) -> ModelFields {
    (model.f.clone(), model.g.clone(), model.disturbances.iter().map(|d| d.symbol).collect())
}

#[allow(clippy::too_many_arguments)]
fn analyze_output(
    model: &mut Model,
    f: &[ExprId],
    g: &[Vec<ExprId>],
    index: usize,
    node_budget: usize,
    zero_test: &mut ZeroTest,
    context: &mut Context,
    diags: &mut Diagnostics,
) -> Option<OutputAnalysis> {
    let states = model.state_symbols();
    let n = states.len();
    let h = model.outputs[index].expr;
    let mut lf = vec![h];
    context.add(&model.exprs, h);
    for k in 1..=n {
        let phi = lf[k - 1];
        let next = lie_derivative(&mut model.exprs, phi, f, &states, context);
        context.add(&model.exprs, next);
        let mut lg = Vec::with_capacity(model.inputs.len());
        for gj in g {
            let e = lie_derivative(&mut model.exprs, phi, gj, &states, context);
            lg.push(e);
        }
        // error: the derivatives of `y` grew past 250000 expression nodes
        if model.exprs.len() > node_budget {
            let output = &model.outputs[index];
            diags.push(
                Diagnostic::error(format!(
                    "the derivatives of `{}` grew past {node_budget} expression nodes at L_f^{k} {}",
                    output.name, output.name
                ))
                .at(output.span, "too large to derive")
                .note("liectl bounds the work of every model so that none runs for minutes or takes gigabytes")
                .help("simplify the dynamics (fewer nested functions, `let`s for what repeats), or choose an output of lower relative degree"),
            );
            return None;
        }
        let mut reached = false;
        for (j, e) in lg.iter_mut().enumerate() {
            // Zero is decided on the expanded form, where every cancellation shows (if it
            // is small enough to expand), then numerically.
            let expanded = model.exprs.expand_bounded(*e);
            if model.exprs.is_zero(expanded) {
                *e = expanded;
                continue;
            }
            let term = Term { output: index, input: j, order: k - 1 };
            match zero_test.verdict(model, *e) {
                Verdict::Nonzero => reached = true,
                Verdict::Zero => {
                    diags.push(term.zero_everywhere(model, *e));
                    *e = model.exprs.zero();
                }
                Verdict::Degenerate { overflow, culprits } => {
                    let diagnostic = term.degenerate(model, overflow, &culprits, zero_test.values());
                    let fatal = diagnostic.is_error();
                    diags.push(diagnostic);
                    if fatal {
                        return None;
                    }
                    *e = model.exprs.zero();
                }
            }
        }
        lf.push(next);
        if reached {
            for &e in &lg {
                context.add(&model.exprs, e);
            }
            if let Some(d) = kink(model, index, &lf[..k], f, g) {
                diags.push(d);
            }
            return Some(OutputAnalysis { name: model.outputs[index].name.clone(), relative_degree: k, lf, lg_lf: lg });
        }
    }
    // error: no input reaches the output `y`
    let output = &model.outputs[index];
    diags.push(
        Diagnostic::error(format!("no input reaches the output `{}`", output.name))
            .at(output.span, format!("L_g L_f^k {} is zero for k = 0..{}", output.name, n - 1))
            .note("the output's derivatives of every order are independent of the inputs, so it has no relative degree")
            .help("choose an output that the actuators move, or check the signs and terms of `g`"),
    );
    None
}

/// A warning where the Lie derivatives up to the relative degree (`lf`, L_f^0 h to
/// L_f^(r-1) h, each differentiated along `f`, the last along `g` too) differentiate a
/// `abs` or `sign` whose argument the field moves: neither has a derivative where its
/// argument is 0 (liectl takes abs' = sign and sign' = 0).
fn kink(model: &mut Model, index: usize, lf: &[ExprId], f: &[ExprId], g: &[Vec<ExprId>]) -> Option<Diagnostic> {
    let states = model.state_symbols();
    let along =
        |field: &[ExprId]| -> Vec<(SymbolId, ExprId)> { states.iter().copied().zip(field.iter().copied()).collect() };
    let exprs = &mut model.exprs;
    for (k, &e) in lf.iter().enumerate() {
        let kinks: Vec<(Func, ExprId)> = exprs
            .postorder(&[e], |_| true)
            .into_iter()
            .filter_map(|id| match *exprs.node(id) {
                Node::Call(func @ (Func::Abs | Func::Sign), a) => Some((func, a)),
                _ => None,
            })
            .collect();
        if kinks.is_empty() {
            continue;
        }
        let mut fields = vec![(along(f), format!("L_f^{} {}", k + 1, model.outputs[index].name))];
        if k + 1 == lf.len() {
            for (j, gj) in g.iter().enumerate() {
                let name = format!("L_{} L_f^{k} {}", model.inputs[j].name, model.outputs[index].name);
                fields.push((along(gj), name));
            }
        }
        for (field, name) in &fields {
            let Some(&(func, a)) = kinks.iter().find(|&&(_, a)| {
                let d = exprs.directional(a, field);
                !exprs.is_zero(d)
            }) else {
                continue;
            };
            // warning: the relative degree of `y` passes through a kink: L_f^2 y differentiates `abs` where it has no derivative, at `x1` = 0
            let arg = exprs.print_brief(a, MESSAGE_NODES);
            let output = &model.outputs[index];
            return Some(
                Diagnostic::warning(format!(
                    "the relative degree of `{}` passes through a kink: {name} differentiates `{}` where it has no derivative, at {arg} = 0",
                    output.name,
                    func.name()
                ))
                .at(output.span, "its derivatives go through `abs` or `sign`")
                .note("liectl takes abs' = sign and sign' = 0 there: the law holds away from the kink, and not on it")
                .help("smooth the kink (for example sqrt(x^2 + eps^2) for abs(x), tanh(x/eps) for sign(x)), or choose an output whose derivatives up to its relative degree avoid it"),
            );
        }
    }
    None
}

/// L_(input) L_f^(order) of an output: a term the zero test has a verdict on.
struct Term {
    output: usize,
    input: usize,
    order: usize,
}

impl Term {
    fn name(&self, model: &Model) -> String {
        format!("L_{} L_f^{} {}", model.inputs[self.input].name, self.order, model.outputs[self.output].name)
    }

    /// warning: the term does not simplify to zero, but is zero wherever sampled.
    fn zero_everywhere(&self, model: &Model, e: ExprId) -> Diagnostic {
        Diagnostic::warning(format!(
            "{} does not simplify to zero, but is zero at every state sampled",
            self.name(model)
        ))
        .at(model.outputs[self.output].span, "treated as identically zero")
        .note(format!("the expression is {}", model.exprs.print_brief(e, MESSAGE_NODES)))
        .note(format!(
            "checked at {} random states, with the parameter values in force and with others near them",
            zero_test::POINTS
        ))
    }

    /// The term exists, but the parameter values in force make it vanish or overflow:
    /// an error if it overflows or is lost to rounding (a culprit with a value other than
    /// 0), a warning if values of 0 remove it (the relative degree found then holds for
    /// these values only).
    fn degenerate(&self, model: &Model, overflow: bool, culprits: &[usize], values: &[f64]) -> Diagnostic {
        let value = |i: usize| values[model.params[i].symbol.0 as usize];
        let named: Vec<String> =
            culprits.iter().map(|&i| format!("`{} = {}`", model.params[i].name, short(value(i)))).collect();
        let rounding = culprits.iter().any(|&i| value(i) != 0.0);
        let (what, fatal) = match (overflow, rounding) {
            (true, _) => ("is not finite at any state sampled", true),
            (false, true) => ("is lost to rounding at every state sampled", true),
            (false, false) => ("is zero at every state sampled", false),
        };
        let message =
            format!("{} is not identically zero, but with the parameter values in force it {what}", self.name(model));
        let output = &model.outputs[self.output];
        let mut d = if fatal {
            Diagnostic::error(message).at(output.span, "no relative degree can be decided with these values")
        } else {
            Diagnostic::warning(message).at(output.span, "treated as zero for these values")
        };
        for &i in culprits {
            d = d.also(model.params[i].span, format!("`{} = {}`", model.params[i].name, short(value(i))));
        }
        d = match named.len() {
            0 => d.note("no single parameter does it; the values together do"),
            1 => d.note(format!("{} does it: with a value near 1 instead, the term is nonzero", named[0])),
            _ => d.note(format!("{} each do it: with a value near 1 instead, the term is nonzero", named.join(", "))),
        };
        if fatal {
            d.help("give parameters values of the model's own scale (SI units, say), or check `--param`")
        } else {
            d.note("the relative degree found from here holds for these values only, not for values near them")
        }
    }
}

/// How many random states the rank of the decoupling matrix is taken at.
const RANK_POINTS: usize = 32;

/// The largest numeric rank A(x) has at the centre of the search box and at random
/// states in it (singular values above 1e-9 of the largest): below m, the outputs have
/// no vector relative degree anywhere.
fn largest_rank(
    model: &Model,
    decoupling: &[Vec<ExprId>],
    values: &[f64],
    search_box: &[(f64, f64, BoxSource)],
    rng: &mut Rng,
) -> usize {
    let m = decoupling.len();
    let entries: Vec<ExprId> = decoupling.iter().flatten().copied().collect();
    let program = Program::build(&model.exprs, &entries);
    let states = model.state_symbols();
    let mut point = values.to_vec();
    let (mut temps, mut out) = (Vec::new(), vec![0.0; entries.len()]);
    let mut largest = 0;
    for k in 0..=RANK_POINTS {
        for (&s, &(lo, hi, _)) in states.iter().zip(search_box) {
            point[s.0 as usize] = if k == 0 { 0.5 * (lo + hi) } else { lo + (hi - lo) * rng.next() };
        }
        program.eval_into(&point, &mut temps, &mut out);
        if !out.iter().all(|v| v.is_finite()) {
            continue;
        }
        let singular = nalgebra::DMatrix::from_row_slice(m, m, &out).singular_values();
        let top = singular.max();
        let rank = if top > 0.0 { singular.iter().filter(|&&v| v > 1e-9 * top).count() } else { 0 };
        largest = largest.max(rank);
        if largest == m {
            break;
        }
    }
    largest
}

// error: the decoupling matrix has rank 1 of 2 at every state: no vector relative degree
fn report_rank(model: &Model, rank: usize, m: usize, diags: &mut Diagnostics) {
    let mut d = Diagnostic::error(format!(
        "the decoupling matrix has rank {rank} of {m} at every state: no vector relative degree"
    ));
    d = match model.controllers.first() {
        Some(c) => d.at(c.name.span, "no controller can decouple the outputs"),
        None => d.at(model.outputs[0].span, "the outputs cannot be steered independently"),
    };
    for c in model.controllers.iter().skip(1) {
        d = d.also(c.name.span, "nor this one");
    }
    let names: Vec<String> = model.outputs.iter().map(|o| format!("`{}`", o.name)).collect();
    d = d
        .note(format!(
            "A[i][j] = L_uj L_f^(r_i-1) y_i, the outputs {} and the inputs in order: its rank is at most {rank} at the centre of the search box and at {RANK_POINTS} random states in it, so no input moves each output on its own",
            names.join(", ")
        ))
        .help("where an input reaches the outputs only together with another, or through another's derivatives, delay it (dynamic extension: give it a state, `der(u1s) = u1r`, and make `u1r` the input), or choose other outputs");
    diags.push(d);
}

/// `det(a)` for a square matrix of up to 3x3, expanded, with sin^2 + cos^2 = 1.
fn determinant(exprs: &mut Exprs, a: &[Vec<ExprId>]) -> ExprId {
    let det = match a.len() {
        1 => a[0][0],
        2 => {
            let p = exprs.mul2(a[0][0], a[1][1]);
            let q = exprs.mul2(a[0][1], a[1][0]);
            exprs.sub(p, q)
        }
        3 => {
            let mut terms = Vec::new();
            for (c, sign) in [(0usize, 1i64), (1, -1), (2, 1)] {
                let (c1, c2) = match c {
                    0 => (1, 2),
                    1 => (0, 2),
                    _ => (0, 1),
                };
                let p = exprs.mul2(a[1][c1], a[2][c2]);
                let q = exprs.mul2(a[1][c2], a[2][c1]);
                let minor = exprs.sub(p, q);
                let s = exprs.int(sign);
                terms.push(exprs.mul(&[s, a[0][c], minor]));
            }
            exprs.add(&terms)
        }
        _ => unreachable!("determinant is only formed up to 3x3"),
    };
    let expanded = exprs.expand_bounded(det);
    exprs.pythagorean(expanded)
}

/// Where det A(x) vanishes in the search box: `det` is its expression (up to 3x3);
/// without it, A's entries are evaluated and the determinant taken numerically (LU).
fn find_singularity(
    model: &Model,
    det: Option<ExprId>,
    decoupling: &[Vec<ExprId>],
    values: &[f64],
    search_box: &[(f64, f64, BoxSource)],
    rng: &mut Rng,
) -> Singularity {
    let exprs = &model.exprs;
    let states = model.state_symbols();
    let roots: Vec<ExprId> = match det {
        Some(det) => vec![det],
        None => decoupling.iter().flatten().copied().collect(),
    };
    let program = Program::build(exprs, &roots);
    let m = decoupling.len();
    let mut point = values.to_vec();
    let mut temps = Vec::new();
    let mut out = vec![0.0; roots.len()];
    let depends = roots.iter().any(|&e| exprs.depends_on_any(e, &states));
    let mut eval = |x: Option<&[f64]>, point: &mut Vec<f64>| {
        for (&s, &v) in states.iter().zip(x.unwrap_or(&[])) {
            point[s.0 as usize] = v;
        }
        program.eval_into(point, &mut temps, &mut out);
        if det.is_some() { out[0] } else { nalgebra::DMatrix::from_row_slice(m, m, &out).determinant() }
    };
    if !depends {
        return if eval(None, &mut point) == 0.0 { Singularity::ZeroForTheseParameters } else { Singularity::None };
    }
    let mut eval = |x: &[f64], point: &mut Vec<f64>| eval(Some(x), point);
    let mut samples: Vec<Vec<f64>> = Vec::with_capacity(SEARCH_POINTS + 1);
    samples.push(search_box.iter().map(|&(lo, hi, _)| 0.5 * (lo + hi)).collect());
    for _ in 0..SEARCH_POINTS {
        samples.push(search_box.iter().map(|&(lo, hi, _)| lo + (hi - lo) * rng.next()).collect());
    }
    let mut positive: Option<Vec<f64>> = None;
    let mut negative: Option<Vec<f64>> = None;
    let mut smallest: Option<(f64, Vec<f64>)> = None;
    let mut largest = 0.0f64;
    for x in samples {
        let v = eval(&x, &mut point);
        if !v.is_finite() {
            continue;
        }
        largest = largest.max(v.abs());
        if smallest.as_ref().is_none_or(|(m, _)| v.abs() < *m) {
            smallest = Some((v.abs(), x.clone()));
        }
        if v > 0.0 {
            positive.get_or_insert(x);
        } else if v < 0.0 {
            negative.get_or_insert(x);
        } else {
            return Singularity::SignChange { at: x };
        }
    }
    if let (Some(mut a), Some(mut b)) = (positive, negative) {
        // Bisect along the segment between a positive and a negative sample.
        for _ in 0..60 {
            let mid: Vec<f64> = a.iter().zip(&b).map(|(p, q)| 0.5 * (p + q)).collect();
            let v = eval(&mid, &mut point);
            if v > 0.0 {
                a = mid;
            } else {
                b = mid;
            }
        }
        return Singularity::SignChange { at: a };
    }
    match smallest {
        Some((m, at)) if largest > 0.0 && m < 1e-3 * largest => Singularity::NearZero { at, ratio: m / largest },
        _ => Singularity::None,
    }
}

// warning: L_V L_f^2 y can vanish in the searched box
fn report_singularity(
    model: &mut Model,
    decoupling: &[Vec<ExprId>],
    det: Option<ExprId>,
    singularity: &Singularity,
    diags: &mut Diagnostics,
) {
    let zero_set = match (singularity, det) {
        (Singularity::None, _) | (_, None) => None,
        (_, Some(det)) => zero_set(model, det),
    };
    let what = if decoupling.len() == 1 && decoupling[0].len() == 1 {
        "the decoupling term L_g L_f^(r-1) h".to_string()
    } else {
        "the determinant of the decoupling matrix".to_string()
    };
    let state_list = |at: &[f64]| -> String {
        model.states.iter().zip(at).map(|(s, v)| format!("{} = {:.6}", s.name, v)).collect::<Vec<_>>().join(", ")
    };
    let span = model.outputs[0].span;
    let d = match singularity {
        Singularity::None => return,
        Singularity::ZeroForTheseParameters => {
            Diagnostic::warning(format!("{what} is zero for the file's parameter values"))
                .at(span, "the controller would divide by zero")
                .note(format!("it is {}", described(&model.exprs, det)))
        }
        Singularity::SignChange { at } => Diagnostic::warning(format!("{what} changes sign in the searched box"))
            .at(span, "exact linearization is singular where it vanishes")
            .note(format!("it is {}", described(&model.exprs, det)))
            .note(format!("it vanishes near {}", state_list(at)))
            .help("restrict the operating range (`state x in [lo, hi]`), or keep the trajectory away from that set"),
        Singularity::NearZero { at, ratio } => {
            Diagnostic::warning(format!("{what} comes close to zero in the searched box"))
                .at(span, "exact linearization is poorly conditioned there")
                .note(format!("it is {}", described(&model.exprs, det)))
                .note(format!("its smallest magnitude, {ratio:.2e} of its largest, is near {}", state_list(at)))
        }
    };
    let d = match zero_set {
        Some(set) => d.note(format!("it vanishes exactly where {set}")),
        None => d,
    };
    diags.push(d);
}

/// A warning where the decoupling term (the determinant) is exactly 0 at the operating
/// point: the relative degree found holds away from it, not there.
fn report_undefined_at(
    model: &Model,
    det: ExprId,
    values: &[f64],
    x0: &[f64],
    relative_degree: &[usize],
    diags: &mut Diagnostics,
) {
    let mut point = values.to_vec();
    for (s, &v) in model.states.iter().zip(x0) {
        point[s.symbol.0 as usize] = v;
    }
    if model.exprs.eval_at(det, &point) != 0.0 {
        return;
    }
    let (what, degree) = if relative_degree.len() == 1 {
        ("L_g L_f^(r-1) h", format!("relative degree {}", relative_degree[0]))
    } else {
        ("the decoupling matrix's determinant", format!("vector relative degree {relative_degree:?}"))
    };
    let at = match &model.operating {
        Some(_) => {
            let values: Vec<String> =
                model.states.iter().zip(x0).map(|(s, v)| format!("{} = {}", s.name, short(*v))).collect();
            format!("the operating point {}", values.join(", "))
        }
        None => "the origin (the operating point without an `operating` line)".to_string(),
    };
    // warning: the relative degree 3 is not defined at the operating point
    diags.push(
        Diagnostic::warning(format!("the {degree} is not defined at the operating point"))
            .at(model.outputs[0].span, "its decoupling vanishes there")
            .note(format!("{what} is 0 at {at}: the {degree} holds only away from it"))
            .help("exact linearization divides by it: keep the trajectory away, or choose another output"),
    );
}

/// Where `e` vanishes, as formulas: its factors that depend on the states, each `= 0`
/// (`cos(th) = 0 or r = 0`); a factor's positive power vanishes with it, a negative one
/// (a denominator) never does. None where `e` is too large to factor or no factor
/// depends on the states.
fn zero_set(model: &mut Model, e: ExprId) -> Option<String> {
    if model.exprs.tree_size(e) > FACTOR_LIMIT {
        return None;
    }
    let factored = model.exprs.factor(e);
    let states = model.state_symbols();
    let exprs = &model.exprs;
    let parts: Vec<ExprId> = match exprs.node(factored) {
        Node::Mul(fs) => fs.to_vec(),
        _ => vec![factored],
    };
    let zeros: Vec<String> = parts
        .into_iter()
        .filter_map(|f| {
            let base = match exprs.node(f) {
                Node::Pow(base, k) => match exprs.as_number(*k) {
                    Some(n) if n.is_negative() => return None,
                    _ => *base,
                },
                _ => f,
            };
            exprs.depends_on_any(base, &states).then(|| format!("{} = 0", exprs.print_brief(base, MESSAGE_NODES)))
        })
        .collect();
    (!zeros.is_empty()).then(|| zeros.join(" or "))
}

/// How large an expression a message prints in full.
const MESSAGE_NODES: u64 = 400;

/// The determinant for a message: its expression, or how it was evaluated.
fn described(exprs: &Exprs, det: Option<ExprId>) -> String {
    match det {
        Some(det) => exprs.print_brief(det, MESSAGE_NODES),
        None => "det A(x), evaluated numerically (LU) from A's entries".to_string(),
    }
}

/// The value of every symbol: parameters from the file (or `options`), states and inputs 0.
pub fn symbol_values(model: &Model, options: &Options) -> Vec<f64> {
    model.symbol_values_with(&options.params)
}

/// The box of states to search: the command line's intervals, then the file's, then one
/// period for angles, then ±[`DEFAULT_HALF_WIDTH`].
pub fn search_box(model: &Model, options: &Options) -> Vec<(f64, f64, BoxSource)> {
    model
        .states
        .iter()
        .map(|s| {
            if let Some((_, lo, hi)) = options.search_box.iter().find(|(n, ..)| *n == s.name) {
                (*lo, *hi, BoxSource::CommandLine)
            } else if let Some((lo, hi)) = s.range {
                (lo, hi, BoxSource::Declared)
            } else if is_angle(model, s.symbol) {
                (-std::f64::consts::PI, std::f64::consts::PI, BoxSource::Angle)
            } else {
                (-DEFAULT_HALF_WIDTH, DEFAULT_HALF_WIDTH, BoxSource::Default)
            }
        })
        .collect()
}

/// A state is an angle if the dynamics and outputs use it only inside `sin`, `cos`
/// and `tan` (and it is used at all there).
fn is_angle(model: &Model, s: SymbolId) -> bool {
    let exprs = &model.exprs;
    let roots: Vec<ExprId> = model.f.iter().chain(model.g.iter().flatten()).copied().collect();
    let mut inside_trig = false;
    let mut outside = false;
    let mut stack: Vec<(ExprId, bool)> = roots.iter().map(|&r| (r, false)).collect();
    let mut seen = std::collections::HashSet::new();
    while let Some((e, in_trig)) = stack.pop() {
        if !exprs.depends_on(e, s) || !seen.insert((e, in_trig)) {
            continue;
        }
        match exprs.node(e) {
            Node::Sym(x) if *x == s => {
                if in_trig {
                    inside_trig = true;
                } else {
                    outside = true;
                }
            }
            Node::Call(f, a) => {
                let periodic = matches!(f, crate::sym::Func::Sin | crate::sym::Func::Cos | crate::sym::Func::Tan);
                stack.push((*a, in_trig || periodic));
            }
            node => node.for_each_child(|c| stack.push((c, in_trig))),
        }
    }
    inside_trig && !outside
}

/// A small deterministic generator (xorshift*), so analyses are repeatable.
#[derive(Debug)]
pub(crate) struct Rng(pub(crate) u64);

impl Rng {
    /// Uniform in [0, 1).
    pub(crate) fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let v = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d);
        (v >> 11) as f64 / (1u64 << 53) as f64
    }
}
