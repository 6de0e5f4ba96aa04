//! The straight-line programs code generation emits and the interpreter runs.
//!
//! For the model: the plant (x' = f + g u, per state), the outputs, and the Lie
//! derivatives. For each controller: the model-specific half of its step as one program
//! (errors, L_f^r h, the decoupling term, the sliding variable, ...), whose outputs the
//! runtime's `control::finish_*` functions turn into the input. Programs read symbols:
//! the model's (parameters, states, inputs) and the controller's own, made here:
//! `$ref0..` for the reference entries and `$integral`, `$integral1`, ... for each
//! output's integral state.

use crate::lie::Analysis;
use crate::model::Model;
use crate::sym::{Builder, ExprId, Exprs, Node, Number, Op, Operand, Program, SymbolId, refactor};
use crate::synth::poly::Poly;
use crate::synth::{Controller, Law};

/// The programs of a whole model.
#[derive(Clone, Debug)]
pub struct ModelIr {
    /// x' = f(x) + g(x) u, one output per state (disturbances at zero).
    pub dynamics: Program,
    /// The same with the disturbances as symbols, when the model has any.
    pub dynamics_with_disturbances: Option<Program>,
    /// f and g as the simulator integrates them (parameter-only work grouped).
    pub plant: PlantProgram,
    /// h(x), one output per model output.
    pub output: Program,
    /// L_f^k h for k = 0..=r_i of each output in turn (the reference's layout), then the
    /// decoupling matrix row by row.
    pub lie: Program,
    /// How many reference entries a step reads: r_i + 1 per output (y_i* and its first r_i
    /// derivatives), in the layout of `lie`.
    pub ref_len: usize,
    /// Each synthesized controller's step, in the order of the controllers.
    pub controllers: Vec<ControllerIr>,
    /// Symbols of the reference entries (`$ref0`, ...), in order.
    pub reference_symbols: Vec<SymbolId>,
    /// The integral state's symbol of each output (`$integral` for the first).
    pub integral_symbols: Vec<SymbolId>,
}

impl ModelIr {
    /// A constant that is not a finite f64 in one of the programs, with where it is. Every
    /// constant of the file is finite, but the derivation can still overflow:
    /// `exp(400)*exp(400)` in L_f^2 h.
    pub fn non_finite_constant(&self) -> Option<(Overflow, f64)> {
        let dynamics = [&self.dynamics, &self.plant.program].into_iter().chain(&self.dynamics_with_disturbances);
        if let Some(v) = dynamics.filter_map(Program::non_finite_constant).next() {
            return Some((Overflow::Dynamics, v));
        }
        if let Some(v) = [&self.output, &self.lie].into_iter().filter_map(Program::non_finite_constant).next() {
            return Some((Overflow::Outputs, v));
        }
        let mut controllers = self.controllers.iter().enumerate();
        controllers.find_map(|(i, c)| Some((Overflow::Controller(i), c.program.non_finite_constant()?)))
    }
}

/// Where [`ModelIr::non_finite_constant`] found one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Overflow {
    /// The dynamics: x' = f + g u, with or without the disturbances, or the plant's f and g.
    Dynamics,
    /// The outputs or their Lie derivatives.
    Outputs,
    /// The step of `controllers[i]`.
    Controller(usize),
}

/// One controller lowered: the program of its step and how the runtime finishes it.
#[derive(Clone, Debug)]
pub struct ControllerIr {
    /// The synthesized controller it was lowered from.
    pub controller: Controller,
    /// The model-specific half of the step; its outputs are listed by [`Finish`].
    pub program: Program,
    /// How the runtime turns the program's outputs into the input.
    pub finish: Finish,
    /// Whether the program's decoupling block is A(x)^-1 (in closed form,
    /// [`Analysis::inverse`]), row by row, rather than A(x): cheaper when it simplifies, as
    /// the runtime then has nothing to solve. With one output, 1 / L_g L_f^(r-1) h where
    /// that is of the parameters alone (computed once; the step multiplies by it).
    pub inverse: bool,
    /// Named gains, for docs and `inspect`: (name, value).
    pub gains: Vec<(String, Number)>,
    /// What some operands are (`L_f^2 h`, `e_0`, `σ`), for comments in the generated code.
    pub labels: Vec<(Operand, String)>,
}

/// How the runtime finishes a step: the kind's gains, and the layout of the program's
/// outputs ([`Finish::outputs`]). A is L_g L_f^(r-1) h for m = 1.
#[derive(Clone, Debug, PartialEq)]
pub enum Finish {
    /// Outputs: [numerator v_i - L_f^r_i h_i per output, A, e_0 per output].
    Fl {
        /// The integral gain `c0` of each output, when the law has an integral.
        integral: Option<Vec<Number>>,
    },
    /// Outputs: [σ per output, numerator per output (the equivalent control's, else 0), A,
    /// e_0 per output].
    Sta {
        /// The gain `a` of each output.
        a: Vec<Number>,
        /// The gain `W` of each output.
        w: Vec<Number>,
        /// The surface coefficient `α_0` of each output, when the law has an integral.
        integral: Option<Vec<Number>>,
    },
    /// Outputs: [base = -k_p e - k_d e', e].
    Pid {
        /// The integral gain (0: no integral).
        ki: Number,
    },
}

/// Where each quantity the runtime's end of step reads (`liectl_runtime::control::StepValues`)
/// is among a step program's outputs: ranges of output indices, each "per output" range
/// m long (output 0's first), the decoupling block m x m row by row.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StepOutputs {
    /// σ per output (super-twisting; empty for the others).
    pub sigma: std::ops::Range<usize>,
    /// The numerator per output: v_i - L_f^(r_i) h_i (FL), the equivalent control's
    /// (super-twisting; the constant 0 without it), -k_p e - k_d e' (PID).
    pub numerator: std::ops::Range<usize>,
    /// A(x), or A(x)^-1 where [`ControllerIr::inverse`] says so; empty for the PID, which
    /// has none.
    pub decoupling: std::ops::Range<usize>,
    /// e_0 per output, the integral states' rate (PID: e).
    pub e0: std::ops::Range<usize>,
}

impl Finish {
    /// The layout of the step program's outputs, with `m` outputs.
    pub fn outputs(&self, m: usize) -> StepOutputs {
        let sigma = if matches!(self, Finish::Sta { .. }) { m } else { 0 };
        let matrix = if matches!(self, Finish::Pid { .. }) { 0 } else { m * m };
        let numerator = sigma..sigma + m;
        let decoupling = numerator.end..numerator.end + matrix;
        let e0 = decoupling.end..decoupling.end + m;
        StepOutputs { sigma: 0..sigma, numerator, decoupling, e0 }
    }

    /// What a step's program computes (with several outputs where `mimo`), for its comment.
    pub fn computes(&self, mimo: bool) -> &'static str {
        match (self, mimo) {
            (Finish::Fl { integral: None }, false) => "v - L_f^r h and L_g L_f^(r-1) h",
            (Finish::Fl { .. }, false) => "v - L_f^r h, L_g L_f^(r-1) h and e_0",
            (Finish::Sta { .. }, false) => "the sliding variable, the equivalent control, L_g L_f^(r-1) h and e_0",
            (Finish::Fl { integral: None }, true) => "v_i - L_f^(r_i) h_i and the decoupling matrix A(x)",
            (Finish::Fl { .. }, true) => "v_i - L_f^(r_i) h_i, the decoupling matrix A(x) and e_0 of each output",
            (Finish::Sta { .. }, true) => {
                "the sliding variables, the equivalent controls, the decoupling matrix A(x) and e_0 of each output"
            }
            (Finish::Pid { .. }, _) => "-k_p e - k_d e' and e",
        }
    }
}

/// Lowers a synthesized model to programs.
pub fn lower(model: &mut Model, analysis: &Analysis, controllers: &[Controller]) -> ModelIr {
    let (f, g) = crate::lie::nominal_fields(model);
    let ex = &mut model.exprs;
    let plant = |ex: &mut crate::sym::Exprs, f: &[ExprId], g: &[Vec<ExprId>], inputs: &[SymbolId]| -> Vec<ExprId> {
        (0..f.len())
            .map(|i| {
                let mut terms = vec![f[i]];
                for (j, &u) in inputs.iter().enumerate() {
                    let u = ex.sym(u);
                    terms.push(ex.mul2(g[j][i], u));
                }
                ex.add(&terms)
            })
            .collect()
    };
    let inputs: Vec<SymbolId> = model.inputs.iter().map(|u| u.symbol).collect();
    let dynamics_roots = plant(ex, &f, &g, &inputs);
    let dynamics = Program::build(ex, &dynamics_roots);
    let dynamics_with_disturbances = if model.disturbances.is_empty() {
        None
    } else {
        let roots = plant(ex, &model.f, &model.g, &inputs);
        Some(Program::build(ex, &roots))
    };
    let output_roots: Vec<ExprId> = model.outputs.iter().map(|o| o.expr).collect();
    let output = Program::build(ex, &output_roots);
    let mut lie_roots: Vec<ExprId> = analysis.outputs.iter().flat_map(|o| o.lf.iter().copied()).collect();
    lie_roots.extend(analysis.decoupling.iter().flatten());
    let lie = Program::build(ex, &lie_roots);
    let ref_len: usize = analysis.relative_degree.iter().map(|r| r + 1).sum();
    let reference_symbols: Vec<SymbolId> = (0..ref_len).map(|k| ex.symbol(&format!("$ref{k}"))).collect();
    let integral_symbols: Vec<SymbolId> = (0..model.outputs.len())
        .map(|i| ex.symbol(&if i == 0 { "$integral".to_string() } else { format!("$integral{i}") }))
        .collect();
    let (rows, inverse) = decoupling_rows(model, analysis);
    let controllers = controllers
        .iter()
        .map(|c| {
            let decoupling = Decoupling { rows: &rows, inverse };
            let ir = lower_controller(model, analysis, c, decoupling, &reference_symbols, &integral_symbols);
            share_reciprocals(model, ir)
        })
        .collect();
    ModelIr {
        dynamics,
        dynamics_with_disturbances,
        plant: plant_program(model),
        output,
        lie,
        ref_len,
        controllers,
        reference_symbols,
        integral_symbols,
    }
}

/// A plant's `f` and `g`, disturbances included, lowered for integration: one program
/// whose outputs are
///
/// ```text
/// [f_0, ..., f_(n-1), g_0,0, ..., g_0,(n-1), g_1,0, ...]      (g_j,i at n + n j + i)
/// ```
///
/// lowered knowing that only the states and the disturbances vary, so that its products
/// and sums group their parameter-only parts (`ks/Jb * theta2`), which run once per
/// parameter change. x' = f + g u is finished outside the program, from `input_terms`:
/// the simulator's interpreted plant and the generated `Plant` both sum
/// `f_i + g_i,j u_j` over those terms in this order, so they compute the same bits.
#[derive(Clone, Debug)]
pub struct PlantProgram {
    /// The program, its outputs laid out as above.
    pub program: Program,
    /// The symbols that vary: the states, then the disturbances.
    pub varying: Vec<SymbolId>,
    /// `(i, j)` for each entry g_j,i that is not the constant 0, by i then j (`f_i + 0 u_j`
    /// is `f_i` for every finite input).
    pub input_terms: Vec<(usize, usize)>,
}

/// [`PlantProgram`] of `model`.
pub fn plant_program(model: &Model) -> PlantProgram {
    let n = model.states.len();
    let mut roots: Vec<ExprId> = model.f.clone();
    for gj in &model.g {
        roots.extend_from_slice(gj);
    }
    let varying: Vec<SymbolId> =
        model.states.iter().map(|s| s.symbol).chain(model.disturbances.iter().map(|d| d.symbol)).collect();
    let mut builder = Builder::with_fixed(&model.exprs, varying.clone());
    let outputs = roots.iter().map(|&r| builder.lower(r)).collect();
    let program = builder.finish(outputs);
    let input_terms = (0..n)
        .flat_map(|i| (0..model.g.len()).map(move |j| (i, j)))
        .filter(|&(i, j)| !model.exprs.is_zero(model.g[j][i]))
        .collect();
    PlantProgram { program, varying, input_terms }
}

/// One output's part of a law: its name in comments (`h` for a one-output model), its
/// reference entries and its integral state.
struct Channel<'a> {
    index: usize,
    name: String,
    r: usize,
    out: &'a crate::lie::OutputAnalysis,
    /// y*, y*', ..., y*^(r) of this output.
    refs: Vec<Operand>,
    reference: Vec<SymbolId>,
    integral: SymbolId,
}

impl Channel<'_> {
    /// How a law's comments name this output's numerator, of `m` outputs: `v - L_f^r h`,
    /// or `v_0 - L_f^4 y1`.
    fn numerator_name(&self, m: usize) -> String {
        if m == 1 { "v - L_f^r h".to_string() } else { format!("v_{} - L_f^{} {}", self.index, self.r, self.name) }
    }
}

fn channels<'a>(
    model: &Model,
    analysis: &'a Analysis,
    reference: &[SymbolId],
    integral: &[SymbolId],
) -> Vec<Channel<'a>> {
    let m = analysis.outputs.len();
    let mut offset = 0;
    analysis
        .outputs
        .iter()
        .enumerate()
        .map(|(index, out)| {
            let r = out.relative_degree;
            let reference = reference[offset..offset + r + 1].to_vec();
            offset += r + 1;
            Channel {
                index,
                name: if m == 1 { "h".to_string() } else { model.outputs[index].name.clone() },
                r,
                out,
                refs: reference.iter().map(|&s| Operand::Symbol(s)).collect(),
                reference,
                integral: integral[index],
            }
        })
        .collect()
}

/// The decoupling block a MIMO step computes: A(x) or its closed-form inverse, row by row.
#[derive(Clone, Copy)]
struct Decoupling<'a> {
    rows: &'a [Vec<ExprId>],
    inverse: bool,
}

/// A(x)^-1 when the analysis found it in closed form and the step computes it in no more
/// operations than A(x) plus what the runtime's solve then adds (adj(A) / det A: m^2
/// products and a division); else A(x). With one output whose L_g L_f^(r-1) h is of the
/// parameters alone, its reciprocal: computed once when they are set, so that the step
/// multiplies where it would divide.
fn decoupling_rows(model: &mut Model, analysis: &Analysis) -> (Vec<Vec<ExprId>>, bool) {
    if let [row] = analysis.decoupling.as_slice()
        && let [d] = row.as_slice()
    {
        let varying = varying_symbols(model);
        if model.exprs.depends_on_any(*d, &varying) {
            return (analysis.decoupling.clone(), false);
        }
        let minus_one = model.exprs.num(crate::sym::Number::MINUS_ONE);
        return (vec![vec![model.exprs.pow(*d, minus_one)]], true);
    }
    let Some(inverse) = analysis.inverse.as_ref().filter(|_| analysis.outputs.len() > 1) else {
        return (analysis.decoupling.clone(), false);
    };
    let fixed = model.fixed_symbols();
    let lf: Vec<ExprId> = analysis.outputs.iter().flat_map(|o| o.lf.iter().copied()).collect();
    let cost = |rows: &[Vec<ExprId>]| {
        let mut b = Builder::with_fixed(&model.exprs, varying_symbols(model));
        let outputs = lf.iter().chain(rows.iter().flatten()).map(|&e| b.lower(e)).collect();
        b.finish(outputs).varying_operation_count(|s| fixed.contains(&s))
    };
    let m = inverse.len();
    if cost(inverse) <= cost(&analysis.decoupling) + m * m + 1 {
        (inverse.clone(), true)
    } else {
        (analysis.decoupling.clone(), false)
    }
}

/// One controller's step program. Each law's lowering builds it with the parameters
/// fixed between steps, so what depends on them alone is grouped and the generated code
/// computes it once, when they are set.
fn lower_controller(
    model: &mut Model,
    analysis: &Analysis,
    c: &Controller,
    decoupling: Decoupling,
    reference: &[SymbolId],
    integral: &[SymbolId],
) -> ControllerIr {
    let channels = channels(model, analysis, reference, integral);
    let output_names: Vec<&str> = model.outputs.iter().map(|o| o.name.as_str()).collect();
    let gains = c.law.kind().gains(&output_names);
    let (program, finish, labels) = match &c.law {
        Law::Fl(law) => lower_fl(model, &channels, decoupling, law.integral, &law.poly),
        Law::Sta(law) => {
            let finish = Finish::Sta {
                a: law.a.clone(),
                w: law.w.clone(),
                integral: law.integral.then(|| law.surface.iter().map(|s| s.coefficients[0]).collect()),
            };
            lower_sta(model, &channels, decoupling, &law.surface, law.equivalent, finish)
        }
        Law::Pid(law) => lower_pid(model, &channels, (law.on, law.rate), [law.kp, law.ki, law.kd]),
    };
    debug_assert_eq!(program.outputs.len(), finish.outputs(channels.len()).e0.end);
    ControllerIr { controller: c.clone(), program, finish, inverse: decoupling.inverse, gains, labels }
}

/// What a step program's operands are, for the generated code's comments.
type Labels = Vec<(Operand, String)>;

/// A law lowered: its step program, how the runtime finishes it, and its labels.
type Lowered = (Program, Finish, Labels);

/// The step program of a feedback-linearizing law: the structured form, or the same law
/// with the gains multiplied into the Lie derivatives, expanded and factored (with
/// numeric parameters the linear terms merge, which can beat the structured form),
/// whichever is cheaper per step ([`fl_expanded`] says when the second is not tried).
fn lower_fl(
    model: &mut Model,
    channels: &[Channel],
    decoupling: Decoupling,
    has_integral: bool,
    poly: &[Poly],
) -> Lowered {
    let finish = Finish::Fl { integral: has_integral.then(|| poly.iter().map(|p| p.coefficients[0]).collect()) };
    let structured = fl_structured(model, channels, decoupling, has_integral, poly);
    let budget = structured.0.operation_count();
    let Some(expanded) = fl_expanded(model, channels, has_integral, poly, budget) else {
        let (program, labels) = structured;
        return (program, finish, labels);
    };
    let merged = fl_merged(model, channels, decoupling, has_integral, &expanded);
    let (program, labels) = cheaper_program(structured, merged, &model.fixed_symbols());
    (program, finish, labels)
}

/// The structured form of a feedback-linearizing law: the numerators v_i - L_f^(r_i) h_i
/// built operation by operation, so the law keeps its shape (c_k * e_k, each e_k once)
/// instead of being distributed into the Lie derivatives; the decoupling block; e_0.
fn fl_structured(
    model: &Model,
    channels: &[Channel],
    decoupling: Decoupling,
    has_integral: bool,
    poly: &[Poly],
) -> (Program, Labels) {
    let m = channels.len();
    let mut b = Builder::with_fixed(&model.exprs, varying_symbols(model));
    let constant = Operand::Const;
    let shift = usize::from(has_integral);
    let mut labels = Vec::new();
    let (mut numerators, mut rows, mut e0s) = (Vec::new(), Vec::new(), Vec::new());
    for ch in channels {
        let (r, refs, name) = (ch.r, &ch.refs, &ch.name);
        let z: Vec<Operand> = ch.out.lf.iter().map(|&e| b.lower(e)).collect();
        let row: Vec<Operand> = decoupling.rows[ch.index].iter().map(|&e| b.lower(e)).collect();
        // e_k = L_f^k h - y*^(k)
        let errors: Vec<Operand> = (0..r).map(|k| b.op(Op::Sub(z[k], refs[k]))).collect();
        // v = y*^(r) - sum_k c_k e_k   (- c_0 ∫e, the others shifted, with the integral)
        let coefficients = &poly[ch.index].coefficients;
        let mut v = refs[r];
        if has_integral {
            let t = scaled(&mut b, coefficients[0], Operand::Symbol(ch.integral));
            v = b.op(Op::Sub(v, t));
        }
        for (k, &e) in errors.iter().enumerate() {
            if !coefficients[k + shift].is_zero() {
                let t = scaled(&mut b, coefficients[k + shift], e);
                v = b.op(Op::Sub(v, t));
            }
        }
        // (L_f^r h may be 0: then v is the numerator.)
        let numerator = if z[r] == constant(Number::ZERO) { v } else { b.op(Op::Sub(v, z[r])) };
        labels.extend(lie_labels(model, ch, &z, &row, decoupling.inverse));
        labels.extend(errors.iter().enumerate().map(|(k, &e)| (e, format!("e_{k} = L_f^{k} {name} - y*^({k})"))));
        labels.push((numerator, format!("{}, v = y*^(r) - the gains times the errors", ch.numerator_name(m))));
        numerators.push(numerator);
        rows.extend(row);
        e0s.push(errors[0]);
    }
    (b.finish([numerators, rows, e0s].concat()), labels)
}

/// Each output's v_i - L_f^(r_i) h_i with the gains multiplied into the Lie derivatives,
/// expanded, or None where a sum is too large to expand ([`crate::sym::cost::EXPAND_LIMIT`];
/// the two-link arm's take most of `model!`'s time to expand and lose) or the expanded
/// sums have more terms than `budget`, the structured program's operations: factoring
/// would have to win back more than it costs to try.
fn fl_expanded(
    model: &mut Model,
    channels: &[Channel],
    has_integral: bool,
    poly: &[Poly],
    budget: usize,
) -> Option<Vec<ExprId>> {
    let shift = usize::from(has_integral);
    let mut expanded = Vec::new();
    for ch in channels {
        let ex = &mut model.exprs;
        let (r, out, coefficients) = (ch.r, ch.out, &poly[ch.index].coefficients);
        let refs_e: Vec<ExprId> = ch.reference.iter().map(|&s| ex.sym(s)).collect();
        let mut terms = vec![refs_e[r], ex.neg(out.lf[r])];
        if has_integral {
            let (c0, w) = (ex.num(coefficients[0]), ex.sym(ch.integral));
            let t = ex.mul2(c0, w);
            terms.push(ex.neg(t));
        }
        for k in 0..r {
            let ck = ex.num(coefficients[k + shift]);
            let e = ex.sub(out.lf[k], refs_e[k]);
            let t = ex.mul2(ck, e);
            terms.push(ex.neg(t));
        }
        let sum = ex.add(&terms);
        let within = if ex.tree_size(sum) > crate::sym::cost::EXPAND_LIMIT {
            None
        } else {
            ex.expand_within(sum, crate::sym::cost::EXPAND_BUDGET)
        };
        expanded.push(within?);
    }
    let terms: usize = expanded
        .iter()
        .map(|&e| match model.exprs.node(e) {
            crate::sym::Node::Add(ts) => ts.len(),
            _ => 1,
        })
        .sum();
    (terms <= budget).then_some(expanded)
}

/// The expanded form of a feedback-linearizing law: each expanded numerator factored (or
/// in the shared sums its factored form computes anyway, whichever is cheapest), the
/// decoupling block, and e_0 where an integral reads it.
fn fl_merged(
    model: &mut Model,
    channels: &[Channel],
    decoupling: Decoupling,
    has_integral: bool,
    expanded: &[ExprId],
) -> (Program, Labels) {
    let m = channels.len();
    let ex = &mut model.exprs;
    let roots: Vec<ExprId> = expanded.iter().map(|&e| ex.factor(e)).collect();
    let varying = varying_symbols(model);
    let roots: Vec<ExprId> = roots
        .iter()
        .zip(expanded)
        .map(|(&factored, &e)| {
            let mut candidates = vec![factored];
            candidates.extend(in_shared_sums(&mut model.exprs, e, factored));
            crate::sym::cost::cheapest(&model.exprs, &candidates, &varying, &[])
        })
        .collect();
    let mut b = Builder::with_fixed(&model.exprs, varying);
    let (mut numerators, mut rows, mut e0s, mut labels) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (ch, &root) in channels.iter().zip(&roots) {
        let n = b.lower(root);
        let row: Vec<Operand> = decoupling.rows[ch.index].iter().map(|&e| b.lower(e)).collect();
        // e_0 only feeds the integral: without one it is not computed.
        let e0 = if has_integral {
            let z0 = b.lower(ch.out.lf[0]);
            let e0 = b.op(Op::Sub(z0, ch.refs[0]));
            labels.push((e0, format!("e_0 = {} - y*", ch.name)));
            e0
        } else {
            Operand::Const(Number::ZERO)
        };
        labels.push((n, format!("{}, with the gains multiplied into the Lie derivatives", ch.numerator_name(m))));
        labels.extend(decoupling_labels(model, ch, &row, decoupling.inverse));
        numerators.push(n);
        rows.extend(row);
        e0s.push(e0);
    }
    (b.finish([numerators, rows, e0s].concat()), labels)
}

/// The step program of a super-twisting law: each output's σ, the equivalent control's
/// numerator (0 without `equivalent`), the decoupling block and e_0.
fn lower_sta(
    model: &Model,
    channels: &[Channel],
    decoupling: Decoupling,
    surface: &[Poly],
    equivalent: bool,
    finish: Finish,
) -> Lowered {
    let has_integral = matches!(&finish, Finish::Sta { integral: Some(_), .. });
    let m = channels.len();
    let mut b = Builder::with_fixed(&model.exprs, varying_symbols(model));
    let constant = Operand::Const;
    let mut labels = Vec::new();
    let (mut sigmas, mut numerators, mut rows, mut e0s) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for ch in channels {
        let (r, refs, name) = (ch.r, &ch.refs, &ch.name);
        // L_f^r h only enters the equivalent control.
        let needed = if equivalent { r + 1 } else { r };
        let z: Vec<Operand> = ch.out.lf[..needed].iter().map(|&e| b.lower(e)).collect();
        let row: Vec<Operand> = decoupling.rows[ch.index].iter().map(|&e| b.lower(e)).collect();
        let errors: Vec<Operand> = (0..r).map(|k| b.op(Op::Sub(z[k], refs[k]))).collect();
        // σ = sum_k α_k q^(k), α_deg = 1, with q = e_0 (q = ∫e with the integral):
        // q^(k) is e_k (e_(k-1) with the integral, and q itself is ∫e).
        let w = Operand::Symbol(ch.integral);
        let q = |k: usize| -> Operand { if has_integral { if k == 0 { w } else { errors[k - 1] } } else { errors[k] } };
        let alphas = &surface[ch.index].coefficients;
        let degree = surface[ch.index].degree();
        let mut sigma = q(degree);
        for k in (0..degree).rev() {
            if !alphas[k].is_zero() {
                let t = scaled(&mut b, alphas[k], q(k));
                sigma = b.op(Op::Add(sigma, t));
            }
        }
        let numerator = if equivalent {
            // σ' = L_f^r h + L_g L_f^(r-1) h u - y*^(r) + sum_(k<deg) α_k q^(k+1): the
            // equivalent control cancels all of it but the input's own term.
            let mut acc = b.op(Op::Sub(refs[r], z[r]));
            for k in 0..degree {
                if !alphas[k].is_zero() {
                    let t = scaled(&mut b, alphas[k], q(k + 1));
                    acc = b.op(Op::Sub(acc, t));
                }
            }
            acc
        } else {
            constant(Number::ZERO)
        };
        labels.extend(lie_labels(model, ch, &z, &row, decoupling.inverse));
        labels.extend(errors.iter().enumerate().map(|(k, &e)| (e, format!("e_{k} = L_f^{k} {name} - y*^({k})"))));
        let of = if m == 1 { String::new() } else { format!(" of {name}") };
        labels.push((sigma, format!("σ, the sliding variable{of}")));
        if equivalent {
            labels.push((numerator, format!("the equivalent control's numerator{of}")));
        }
        sigmas.push(sigma);
        numerators.push(numerator);
        rows.extend(row);
        e0s.push(errors[0]);
    }
    (b.finish([sigmas, numerators, rows, e0s].concat()), finish, labels)
}

/// The step program of a PID: -k_p e - k_d e' and e, for `on` (and its rate `rate`).
fn lower_pid(model: &Model, channels: &[Channel], (on, rate): (ExprId, ExprId), [kp, ki, kd]: [Number; 3]) -> Lowered {
    let mut b = Builder::with_fixed(&model.exprs, varying_symbols(model));
    let constant = Operand::Const;
    let refs = &channels[0].refs;
    // e = on - y*, e' = d/dt on - y*'; base = -k_p e - k_d e'.
    let on = b.lower(on);
    let e = b.op(Op::Sub(on, refs[0]));
    let mut base = constant(Number::ZERO);
    if !kp.is_zero() {
        let t = scaled(&mut b, kp, e);
        base = b.op(Op::Neg(t));
    }
    if !kd.is_zero() {
        let rate = b.lower(rate);
        let de = b.op(Op::Sub(rate, refs[1.min(refs.len() - 1)]));
        let t = scaled(&mut b, kd, de);
        base = b.op(Op::Sub(base, t));
    }
    let labels = vec![(e, "e = on - y*".to_string()), (base, "-k_p e - k_d e'".to_string())];
    (b.finish(vec![base, e]), Finish::Pid { ki }, labels)
}

/// `e` (an expanded sum) written in the sums of two symbols that its factored form
/// computes anyway (`omega1 + omega2` squared, `theta1 + theta2` under a sine): for each
/// such `x + y`, `x` replaced by `s - y` with `s` a stand-in symbol, expanded, factored
/// trying every tie ([`Exprs::factor_searching`]), and `s` put back. In the paper's law
/// `b omega1 + c omega2 + d cos(y) (omega1 + omega2)` becomes
/// `(omega1 + omega2) (b + d cos(y)) + (c - b) omega2`: the sum shared, one product fewer.
fn in_shared_sums(ex: &mut Exprs, e: ExprId, factored: ExprId) -> Vec<ExprId> {
    let mut sums: Vec<(SymbolId, SymbolId, ExprId)> = Vec::new();
    let mut stack = vec![factored];
    let mut seen = std::collections::HashSet::new();
    while let Some(n) = stack.pop() {
        if !seen.insert(n) {
            continue;
        }
        if let Node::Add(terms) = ex.node(n)
            && let [a, b] = terms[..]
            && let (Node::Sym(x), Node::Sym(y)) = (ex.node(a), ex.node(b))
        {
            sums.push((*x, *y, n));
        }
        ex.node(n).for_each_child(|c| stack.push(c));
    }
    let stand_in = ex.symbol("$sum");
    let s = ex.sym(stand_in);
    let mut out = Vec::new();
    for (x, y, sum) in sums {
        let y_e = ex.sym(y);
        let x_is = ex.sub(s, y_e);
        let rewritten = ex.substitute(e, &std::collections::HashMap::from([(x, x_is)]));
        let Some(rewritten) = ex.expand_within(rewritten, crate::sym::cost::EXPAND_BUDGET) else {
            continue;
        };
        let factored = ex.factor_searching(rewritten);
        out.push(ex.substitute(factored, &std::collections::HashMap::from([(stand_in, sum)])));
    }
    out
}

/// Every controller's program refactored ([`crate::sym::refactor`]) while that makes it
/// cheaper (each round can expose what the next one factors: on the two-link arm's `fl`,
/// 278 operations, then 262, 258 and 257), its labels following their values (a label
/// of a value merged into another's expression is dropped: `L_f^3 h`, read only by
/// `e_3`, no longer a value of its own, saves operations). A pass of its own, after
/// [`lower`], so that [`crate::compile`] runs it only on the version of a model it keeps.
pub fn refactor_controllers(model: &Model, ir: &mut ModelIr) {
    let params: Vec<SymbolId> = model.fixed_symbols();
    let varying = varying_symbols(model);
    for c in &mut ir.controllers {
        refactored(&model.exprs, c, &params, &varying);
    }
}

fn refactored(exprs: &Exprs, c: &mut ControllerIr, params: &[SymbolId], varying: &[SymbolId]) {
    for _ in 0..REFACTOR_ROUNDS {
        let (program, map) = refactor(exprs, &c.program, varying);
        if step_cost(&program, params) >= step_cost(&c.program, params) {
            break;
        }
        c.program = program;
        // A label whose value was merged into the expression that read it goes with it.
        c.labels.retain_mut(|(o, _)| match *o {
            Operand::Temp(t) => map[t as usize].map(|new| *o = new).is_some(),
            _ => true,
        });
    }
}

/// At most this many rounds of [`refactored`]: the gallery's laws gain nothing after three
/// (the two-link arm's `fl` gains 16, 4, 1), and each round costs about 1 ms of `model!`.
const REFACTOR_ROUNDS: usize = 3;

/// `c` with its shared divisors turned into reciprocals ([`Program::with_reciprocals`]),
/// its labels following their values.
fn share_reciprocals(model: &Model, mut c: ControllerIr) -> ControllerIr {
    let params: Vec<SymbolId> = model.fixed_symbols();
    let (program, map) = c.program.with_reciprocals(|s| params.contains(&s));
    for (o, _) in &mut c.labels {
        if let Operand::Temp(t) = o {
            *t = map[*t as usize];
        }
    }
    c.program = program;
    c
}

/// `L_f^k h` for the Lie derivatives' operands, and the decoupling row's.
fn lie_labels(model: &Model, ch: &Channel, z: &[Operand], row: &[Operand], inverse: bool) -> Vec<(Operand, String)> {
    let name = &ch.name;
    let mut labels: Vec<(Operand, String)> = z
        .iter()
        .enumerate()
        .map(|(k, &o)| (o, if k == 0 { name.to_string() } else { format!("L_f^{k} {name}") }))
        .collect();
    labels.extend(decoupling_labels(model, ch, row, inverse));
    labels
}

/// `L_g L_f^(r-1) h`, or with several outputs `A[i][j] = L_uj L_f^(r_i-1) y_i` (row `i`
/// of A^-1, `A^-1[i][j] = d u_i / d v_j`, when the block is the inverse).
fn decoupling_labels(model: &Model, ch: &Channel, row: &[Operand], inverse: bool) -> Vec<(Operand, String)> {
    if row.len() == 1 && ch.name == "h" {
        let d = format!("L_g L_f^{} h", ch.r - 1);
        return vec![(row[0], if inverse { format!("1 / {d}") } else { d })];
    }
    row.iter()
        .enumerate()
        .map(|(j, &o)| {
            let i = ch.index;
            let what = if inverse {
                format!("A^-1[{i}][{j}] = d {} / d v_{j}", model.inputs[i].name)
            } else {
                format!("A[{i}][{j}] = L_{} L_f^{} {}", model.inputs[j].name, ch.r - 1, ch.name)
            };
            (o, what)
        })
        .collect()
}

/// Every symbol but the parameters (and the constants kept as symbols).
fn varying_symbols(model: &Model) -> Vec<SymbolId> {
    let params: Vec<SymbolId> = model.fixed_symbols();
    (0..model.exprs.symbol_count() as u32).map(SymbolId).filter(|s| !params.contains(s)).collect()
}

/// Of two programs for the same outputs, the one with fewer operations per step (those
/// not of the parameters alone), then fewer in all.
fn cheaper_program<L>(a: (Program, L), b: (Program, L), params: &[SymbolId]) -> (Program, L) {
    if step_cost(&b.0, params) < step_cost(&a.0, params) { b } else { a }
}

/// What [`cheaper_program`] and [`refactored`] compare: (operations per step, in all).
fn step_cost(p: &Program, params: &[SymbolId]) -> (usize, usize) {
    (p.varying_operation_count(|s| params.contains(&s)), p.operation_count())
}

/// `c * x`, or `x` itself when `c` is 1.
fn scaled(b: &mut Builder, c: Number, x: Operand) -> Operand {
    if c.is_one() && c.is_exact() { x } else { b.op(Op::Mul(Operand::Const(c), x)) }
}
