//! liectl-dsl: the `.lie` model language and everything liectl derives from it.
//!
//! The pipeline, in the order it runs:
//!
//! - [`source`]: the file and byte spans; [`diag`]: diagnostics that point into it.
//! - [`syntax`]: lexer and parser to a spanned tree; parsing never fails, it recovers.
//! - [`check`]: names, duplicates, constants, `let` cycles, the dynamics split into
//!   `f` and `g`, outputs: a [`model::Model`] in the symbolic arena.
//! - [`sym`]: our own symbolic engine (hash-consed canonical DAG, differentiation,
//!   printing, CSE into straight-line [`sym::Program`]s).
//! - [`lie`]: Lie derivatives, relative degree, decoupling matrix, singularities;
//!   [`zero_dynamics`]: their stability, linearized at the operating point;
//!   [`inverse`]: the decoupling matrix's inverse in closed form, when it simplifies;
//!   [`rest`]: the state at which the outputs rest (for scenarios).
//! - [`synth`]: each `controller` block checked and turned into a law with exact gains.
//! - [`ir`]: the straight-line programs of the plant and of each controller's step.
//! - [`emit`]: those programs as Rust tokens (the only module, with [`macro_entry`],
//!   that touches `syn`, `quote` and `proc_macro2`).
//!
//! **Architecture invariant:** only [`emit`] and [`macro_entry`] touch `syn`, `quote` and
//! `proc_macro2`, so everything else is testable without rustc.

#![warn(missing_docs)]

pub mod check;
pub mod diag;
pub mod emit;
pub mod inverse;
pub mod ir;
pub mod lie;
pub mod macro_entry;
pub mod model;
pub mod phases;
pub mod rest;
pub mod source;
pub mod sym;
pub mod syntax;
pub mod synth;
pub mod trim;
pub mod zero_dynamics;
mod zero_test;

use diag::{Diagnostic, Diagnostics};
use source::SourceFile;
use std::time::Instant;

/// A model that passed every check, with its analysis, its synthesized controllers and
/// the warnings found on the way.
#[derive(Debug)]
pub struct Analyzed {
    /// The checked model; its arena holds every expression derived from it.
    pub model: model::Model,
    /// The Lie-derivative analysis of its outputs.
    pub analysis: lie::Analysis,
    /// The synthesized laws, one per `controller` block, in file order.
    pub controllers: Vec<synth::Controller>,
    /// The warnings and notes found on the way (an analysed model has no errors).
    pub diagnostics: Diagnostics,
    /// What each phase cost (the analysis's own phases among them), and what any phase
    /// left undone.
    pub phases: phases::Phases,
}

/// An analysed model lowered to the programs code generation emits.
#[derive(Debug)]
pub struct Compiled {
    /// The analysed model the programs were lowered from.
    pub analyzed: Analyzed,
    /// The straight-line programs of its plant, outputs and controllers.
    pub ir: ir::ModelIr,
}

impl Compiled {
    /// The operations every controller's step performs, summed (those of the parameters
    /// and constants alone are done once, when the parameters are set).
    pub fn step_operations(&self) -> usize {
        let fixed = self.analyzed.model.fixed_symbols();
        self.ir.controllers.iter().map(|c| c.program.varying_operation_count(|s| fixed.contains(&s))).sum()
    }
}

/// The whole pipeline: [`analyze`], then lowering to straight-line programs.
///
/// A model's `const`s are folded into its expressions before anything is derived, which
/// merges the numbers of a law into fewer terms (the paper's FL law: 30 operations folded
/// against 37 with `param`s). But a large law can also lose the factored structure its
/// symbols gave it: the two-link arm's FL law with every parameter `const` comes to 493
/// operations folded, against 278 with the constants kept as symbols (before
/// refactoring). So a model whose
/// constants are at least as many as its parameters is also compiled with its constants
/// kept as symbols ([`check::model_with`], their numbers written in by the generated
/// code), and the version whose steps do fewer operations is kept (the folded one on a
/// tie).
///
/// The kept version's programs are then refactored ([`ir::refactor_controllers`]: the
/// two-link arm's FL step from 278 operations to 257).
pub fn compile(file: &SourceFile, options: &lie::Options) -> Result<Compiled, Diagnostics> {
    let folded = compile_with(file, options, false)?;
    let model = &folded.analyzed.model;
    let mut kept = if model.consts.is_empty() || model.consts.len() < model.params.len() {
        folded
    } else {
        match compile_with(file, options, true) {
            Ok(symbolic) if symbolic.step_operations() < folded.step_operations() => symbolic,
            _ => folded,
        }
    };
    let start = Instant::now();
    ir::refactor_controllers(&kept.analyzed.model, &mut kept.ir);
    kept.analyzed.phases.record("refactoring", start, kept.analyzed.model.exprs.len());
    refuse_non_finite(kept)
}

/// `compiled`, or an error if a constant of its programs overflowed f64.
fn refuse_non_finite(mut compiled: Compiled) -> Result<Compiled, Diagnostics> {
    let Some((place, value)) = compiled.ir.non_finite_constant() else {
        return Ok(compiled);
    };
    let model = &compiled.analyzed.model;
    let (span, what) = match place {
        ir::Overflow::Dynamics => {
            (model.equation_spans.first().copied().unwrap_or_default(), "the dynamics".to_string())
        }
        ir::Overflow::Outputs => {
            (model.outputs.first().map(|o| o.span).unwrap_or_default(), "the Lie derivatives".to_string())
        }
        ir::Overflow::Controller(i) => {
            let c = &compiled.ir.controllers[i].controller;
            (c.span, format!("the step of controller `{}`", c.name))
        }
    };
    let diagnostic = Diagnostic::error(format!("a constant of {what} is not a finite number: {value}"))
        .at(span, "derived from here")
        .note("every constant of the file is finite; their product or power in the derivation overflows f64")
        .help("rescale the model (units, or a parameter in place of a large constant)");
    compiled.analyzed.diagnostics.push(diagnostic);
    Err(std::mem::take(&mut compiled.analyzed.diagnostics))
}

fn compile_with(file: &SourceFile, options: &lie::Options, symbolic_consts: bool) -> Result<Compiled, Diagnostics> {
    let mut analyzed = analyze_with(file, options, symbolic_consts)?;
    let start = Instant::now();
    let ir = ir::lower(&mut analyzed.model, &analyzed.analysis, &analyzed.controllers);
    analyzed.phases.record("lowering to straight-line programs", start, analyzed.model.exprs.len());
    Ok(Compiled { analyzed, ir })
}

/// Parses, checks and analyses a model file. On error, the diagnostics say why (all the
/// errors of the first phase that had any, and the warnings so far).
pub fn analyze(file: &SourceFile, options: &lie::Options) -> Result<Analyzed, Diagnostics> {
    analyze_with(file, options, false)
}

/// [`analyze`], with the `const`s kept as symbols if `symbolic_consts` ([`check::model_with`]).
pub fn analyze_with(file: &SourceFile, options: &lie::Options, symbolic_consts: bool) -> Result<Analyzed, Diagnostics> {
    let mut phases = phases::Phases::default();
    let mut diags = Diagnostics::default();
    let start = Instant::now();
    let ast = syntax::parse(file, &mut diags);
    phases.record("parsing", start, 0);
    if diags.barrier().is_err() {
        diags.sort();
        return Err(diags);
    }
    let start = Instant::now();
    let mut model = check::model_with(&ast, &mut diags, symbolic_consts);
    phases.record("checking (f and g)", start, model.exprs.len());
    if model.exprs.expansions_over_budget() > 0 {
        phases.note(
            "checking (f and g)",
            format!(
                "{} expansions kept as written: each took more than the work budget of {} nodes",
                model.exprs.expansions_over_budget(),
                sym::cost::EXPAND_BUDGET
            ),
        );
    }
    if diags.barrier().is_err() {
        return Err(diags);
    }
    let Some(analysis) = lie::analyze(&mut model, options, &mut diags, &mut phases) else {
        diags.sort();
        return Err(diags);
    };
    let start = Instant::now();
    let controllers = synth::controllers(&mut model, &analysis, &file.text, &mut diags);
    phases.record("controller synthesis", start, model.exprs.len());
    diags.sort();
    if diags.has_errors() {
        return Err(diags);
    }
    Ok(Analyzed { model, analysis, controllers, diagnostics: diags, phases })
}
