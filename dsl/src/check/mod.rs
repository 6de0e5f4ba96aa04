//! Semantic checks: from the syntax tree to a [`Model`], reporting every problem found.
//!
//! One `check_*` function per rule family, run in dependency order: names and
//! duplicates, constants, parameters, intervals, the `operating` point, `let`s (with
//! cycle detection), the dynamics (split into `f` and `g`, with the input-affine check; a
//! `lagrangian` block's Euler-Lagrange equations come from `lagrange.rs`), outputs,
//! controller blocks, and unused definitions. Each check reports and goes on; the
//! pipeline stops at the barrier after this phase.

mod lagrange;
mod lower;
mod names;

pub use lower::{function_names, is_function};
pub use names::{edit_distance, nearest};

use crate::diag::{Diagnostic, Diagnostics};
use crate::model::{Const, Controller, Let, Model, OperatingPoint, Output, Param, Variable};
use crate::source::Span;
use crate::sym::{ExprId, Exprs, Number, SymbolId};
use crate::syntax::ast::{self, Expr, ExprKind, ItemKind};
use lower::{Lowerer, Resolved, quoted_list};
use std::collections::{HashMap, HashSet};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Param,
    Const,
    State,
    Input,
    Disturbance,
    Let,
    Output,
}

impl Kind {
    fn word(self) -> &'static str {
        match self {
            Kind::Param => "parameter",
            Kind::Const => "constant",
            Kind::State => "state",
            Kind::Input => "input",
            Kind::Disturbance => "disturbance",
            Kind::Let => "let",
            Kind::Output => "output",
        }
    }

    fn article(self) -> &'static str {
        match self {
            Kind::Input | Kind::Output => "an",
            _ => "a",
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct Def {
    kind: Kind,
    index: usize,
    span: Span,
}

/// Checks a parsed file and builds its model. Never fails: problems go to `diags`, and
/// the model holds what could be made sense of.
pub fn model(file: &ast::File, diags: &mut Diagnostics) -> Model {
    model_with(file, diags, false)
}

/// [`model`], with the `const`s kept as symbols in the dynamics, outputs and `let`s
/// (`symbolic_consts`) instead of their numbers: the laws are then derived as with
/// parameters, and the generated code writes each constant's number where a parameter
/// would be read. (Intervals, operating points and the values of `param`s and `const`s
/// still use the numbers.)
pub fn model_with(file: &ast::File, diags: &mut Diagnostics, symbolic_consts: bool) -> Model {
    let file = lagrange::with_rate_states(file);
    let mut c = Checker::new(&file, diags);
    c.symbolic_consts = symbolic_consts;
    c.check_header();
    c.check_definitions();
    c.check_consts();
    c.check_params();
    c.create_symbols();
    c.check_intervals();
    c.check_operating();
    c.check_lets();
    c.check_dynamics();
    c.check_outputs();
    c.check_controllers();
    c.check_unused();
    c.diags.sort();
    c.model
}

struct Checker<'a> {
    file: &'a ast::File,
    diags: &'a mut Diagnostics,
    model: Model,
    defs: HashMap<String, Def>,
    /// Definitions in file order, for suggestions.
    def_order: Vec<String>,
    param_defs: Vec<(&'a ast::Ident, &'a Expr)>,
    const_defs: Vec<(&'a ast::Ident, &'a Expr)>,
    let_defs: Vec<(&'a ast::Ident, &'a Expr)>,
    state_decls: Vec<&'a ast::Decl>,
    input_decls: Vec<&'a ast::Decl>,
    disturbance_decls: Vec<&'a ast::Decl>,
    output_defs: Vec<(&'a ast::Ident, &'a Expr)>,
    const_values: Vec<Option<Number>>,
    /// Each `const`'s symbol when they are kept symbolic ([`model_with`]), indexed as
    /// `const_values` (by definition, not by `model.consts`, which is in checking order).
    const_symbols: Vec<Option<SymbolId>>,
    let_values: Vec<Option<ExprId>>,
    used: HashSet<String>,
    /// Keep the `const`s as symbols where states may appear ([`model_with`]).
    symbolic_consts: bool,
}

impl<'a> Checker<'a> {
    fn new(file: &'a ast::File, diags: &'a mut Diagnostics) -> Checker<'a> {
        let model = Model {
            name: String::new(),
            title: None,
            exprs: Exprs::new(),
            params: Vec::new(),
            consts: Vec::new(),
            states: Vec::new(),
            inputs: Vec::new(),
            disturbances: Vec::new(),
            lets: Vec::new(),
            f: Vec::new(),
            g: Vec::new(),
            equation_spans: Vec::new(),
            outputs: Vec::new(),
            controllers: Vec::new(),
            mechanics: None,
            operating: None,
        };
        Checker {
            file,
            diags,
            model,
            defs: HashMap::new(),
            def_order: Vec::new(),
            param_defs: Vec::new(),
            const_defs: Vec::new(),
            let_defs: Vec::new(),
            state_decls: Vec::new(),
            input_decls: Vec::new(),
            disturbance_decls: Vec::new(),
            output_defs: Vec::new(),
            const_values: Vec::new(),
            const_symbols: Vec::new(),
            let_values: Vec::new(),
            used: HashSet::new(),
            symbolic_consts: false,
        }
    }

    // error: this file has no `model` line
    fn check_header(&mut self) {
        let mut header: Option<Span> = None;
        for item in &self.file.items {
            if let ItemKind::Model { name, title } = &item.kind {
                match header {
                    None => {
                        header = Some(item.span);
                        self.model.name = name.name.clone();
                        self.model.title = title.clone();
                    }
                    Some(first) => self.diags.push(
                        Diagnostic::error("a file describes one model")
                            .at(item.span, "a second `model` line")
                            .also(first, "the model is declared here"),
                    ),
                }
            }
        }
        if header.is_none() {
            self.diags.push(
                Diagnostic::error("this file has no `model` line")
                    .at(Span::new(0, 0), "expected `model NAME` here")
                    .help("start the file with `model NAME \"description\"`"),
            );
        }
    }

    // error: `theta1` is defined twice
    fn check_definitions(&mut self) {
        let file = self.file;
        for item in &file.items {
            match &item.kind {
                ItemKind::Param { name, value } => {
                    self.define(name, Kind::Param, self.param_defs.len());
                    self.param_defs.push((name, value));
                }
                ItemKind::Const { name, value } => {
                    self.define(name, Kind::Const, self.const_defs.len());
                    self.const_defs.push((name, value));
                }
                ItemKind::Let { name, value } => {
                    self.define(name, Kind::Let, self.let_defs.len());
                    self.let_defs.push((name, value));
                }
                ItemKind::Output { name, value } => {
                    self.define(name, Kind::Output, self.output_defs.len());
                    self.output_defs.push((name, value));
                }
                ItemKind::State(decls) | ItemKind::Coords(decls) => {
                    for d in decls {
                        self.define(&d.name, Kind::State, self.state_decls.len());
                        self.state_decls.push(d);
                    }
                }
                ItemKind::Input(decls) => {
                    for d in decls {
                        self.define(&d.name, Kind::Input, self.input_decls.len());
                        self.input_decls.push(d);
                    }
                }
                ItemKind::Disturbance(decls) => {
                    for d in decls {
                        // error: a disturbance has no range
                        if let Some((lo, hi)) = &d.range {
                            self.diags.push(
                                Diagnostic::error(format!("a disturbance has no range: `{}`", d.name.name))
                                    .at(lo.span.to(hi.span), "not used")
                                    .note("the analysis takes disturbances as zero; a scenario gives their values over time")
                                    .help("remove `in [...]`; a scenario's `[disturbance.NAME]` table drives it"),
                            );
                        }
                        self.define(&d.name, Kind::Disturbance, self.disturbance_decls.len());
                        self.disturbance_decls.push(d);
                    }
                }
                _ => {}
            }
        }
    }

    fn define(&mut self, name: &ast::Ident, kind: Kind, index: usize) {
        if name.name == "pi" || is_function(&name.name) {
            let what = if name.name == "pi" { "the constant `pi`" } else { "a function" };
            self.diags.push(
                Diagnostic::error(format!("`{}` is {what} and cannot be redefined", name.name))
                    .at(name.span, format!("{} {} cannot be called `{}`", kind.article(), kind.word(), name.name))
                    .help("choose another name"),
            );
            return;
        }
        if let Some(first) = self.defs.get(&name.name) {
            self.diags.push(
                Diagnostic::error(format!("`{}` is defined twice", name.name))
                    .at(name.span, format!("defined again here, as {} {}", kind.article(), kind.word()))
                    .also(first.span, format!("first defined here, as {} {}", first.kind.article(), first.kind.word()))
                    .help("every name in a model is defined once"),
            );
            return;
        }
        self.defs.insert(name.name.clone(), Def { kind, index, span: name.span });
        self.def_order.push(name.name.clone());
    }

    /// The help line for an unknown name: the nearest defined one, by kind.
    fn suggestion(&self, name: &str, allowed: &[Kind]) -> Option<String> {
        let candidates = self.def_order.iter().filter(|n| allowed.contains(&self.defs[*n].kind)).map(String::as_str);
        let near = nearest(name, candidates)?;
        let kind = self.defs[near].kind;
        Some(format!("{} {} with a similar name exists: `{near}`", kind.article(), kind.word()))
    }

    // error: a `const` is folded at build time and cannot use the parameter `m`
    fn check_consts(&mut self) {
        self.const_values = vec![None; self.const_defs.len()];
        let order = self.definition_order(Kind::Const, &self.const_defs.clone(), "const");
        for i in order {
            let (name, value) = self.const_defs[i];
            let e = self.lower(
                value,
                &[Kind::Const],
                "a `const`",
                "a `const` is folded at build time from numbers and other constants; use `param` or `let` for the rest",
            );
            let v = self.constant_value(e, value.span, "a constant");
            self.const_values[i] = v;
            self.model.consts.push(Const {
                name: name.name.clone(),
                value: v.unwrap_or(Number::ZERO),
                span: name.span,
                symbol: None,
            });
        }
    }

    fn check_params(&mut self) {
        for i in 0..self.param_defs.len() {
            let (_, value) = self.param_defs[i];
            let e = self.lower(
                value,
                &[Kind::Const],
                "a parameter's value",
                "a parameter's value is a number, or an expression of numbers and constants",
            );
            let v = self.constant_value(e, value.span, "a parameter's value");
            self.model.params.push(Param {
                name: self.param_defs[i].0.name.clone(),
                symbol: SymbolId(u32::MAX),
                value: v.unwrap_or(Number::ZERO),
                span: self.param_defs[i].0.span,
            });
        }
    }

    /// Symbols are made parameters first, then states, then inputs: the order in which
    /// they print within a product (`ks*theta2/Ja`).
    fn create_symbols(&mut self) {
        for p in &mut self.model.params {
            p.symbol = self.model.exprs.symbol(&p.name);
        }
        if self.symbolic_consts {
            self.const_symbols = vec![None; self.const_defs.len()];
            for c in &mut self.model.consts {
                let symbol = self.model.exprs.symbol(&c.name);
                c.symbol = Some(symbol);
                // (A name defined twice is already an error; its other definition wins.)
                if let Some(def) = self.defs.get(&c.name).filter(|d| d.kind == Kind::Const) {
                    self.const_symbols[def.index] = Some(symbol);
                }
            }
        }
        for (decls, out) in [
            (&self.state_decls, &mut self.model.states),
            (&self.input_decls, &mut self.model.inputs),
            (&self.disturbance_decls, &mut self.model.disturbances),
        ] {
            for d in decls.iter() {
                let symbol = self.model.exprs.symbol(&d.name.name);
                out.push(Variable { name: d.name.name.clone(), symbol, range: None, span: d.name.span });
            }
        }
    }

    // error: the interval of `V` is empty
    fn check_intervals(&mut self) {
        let decls: Vec<(bool, usize, &ast::Decl)> = self
            .state_decls
            .iter()
            .enumerate()
            .map(|(i, d)| (true, i, *d))
            .chain(self.input_decls.iter().enumerate().map(|(i, d)| (false, i, *d)))
            .collect();
        for (is_state, i, d) in decls {
            let Some((lo, hi)) = &d.range else { continue };
            let values = self.default_values();
            let bound = |c: &mut Self, e: &Expr| {
                let v = c.lower(
                    e,
                    &[Kind::Const, Kind::Param],
                    "an interval",
                    "an interval's bounds are numbers, constants or parameters",
                );
                c.model.exprs.eval_at(v, &values)
            };
            let (l, h) = (bound(self, lo), bound(self, hi));
            if !(l < h) {
                self.diags.push(
                    Diagnostic::error(format!("the interval of `{}` is empty", d.name.name))
                        .at(lo.span.to(hi.span), format!("[{l}, {h}] has no interior"))
                        .help("write the lower bound first: `in [lower, upper]`"),
                );
                continue;
            }
            let list = if is_state { &mut self.model.states } else { &mut self.model.inputs };
            list[i].range = Some((l, h));
        }
    }

    // error: the operating point names `V`, which is not a state
    fn check_operating(&mut self) {
        let file = self.file;
        let mut declared: Option<Span> = None;
        for item in &file.items {
            let ItemKind::Operating { values, trim } = &item.kind else { continue };
            // error: a model has one operating point
            if let Some(first) = declared {
                self.diags.push(
                    Diagnostic::error("a model has one operating point")
                        .at(item.span, "a second `operating` line")
                        .also(first, "the operating point is declared here")
                        .help("give every state of the point on one line: `operating theta1 = pi/2, theta2 = 0`"),
                );
                continue;
            }
            declared = Some(item.span);
            let zero = self.model.exprs.zero();
            let mut state = vec![zero; self.model.states.len()];
            let mut given: Vec<Option<Span>> = vec![None; state.len()];
            for ast::StateValue { state: name, value } in values {
                let index = match self.defs.get(&name.name) {
                    Some(def) if def.kind == Kind::State => def.index,
                    other => {
                        let label = match other {
                            Some(def) => {
                                format!("`{}` is {} {}, not a state", name.name, def.kind.article(), def.kind.word())
                            }
                            None => "not a declared state".to_string(),
                        };
                        let mut d = Diagnostic::error(format!(
                            "the operating point names `{}`, which is not a state",
                            name.name
                        ))
                        .at(name.span, label);
                        if let Some(help) = self.suggestion(&name.name, &[Kind::State]) {
                            d = d.help(help);
                        } else if other.is_some_and(|def| def.kind == Kind::Input) {
                            d = d.help("the operating point names states only; the input that holds it, u0 with f(x0) + g(x0) u0 = 0, is computed");
                        } else if other.is_some_and(|def| def.kind == Kind::Param) {
                            d = d.help("the operating point names states only; a parameter keeps its `param` value (or `--param`'s)");
                        } else {
                            d = d.help("an operating point gives values to states: `operating theta1 = pi/2`");
                        }
                        self.diags.push(d);
                        continue;
                    }
                };
                // error: `theta1` is given twice in the operating point
                if let Some(first) = given[index] {
                    self.diags.push(
                        Diagnostic::error(format!("`{}` is given twice in the operating point", name.name))
                            .at(name.span, "given again here")
                            .also(first, "first given here"),
                    );
                    continue;
                }
                given[index] = Some(name.span);
                // error: an operating point cannot use the state `theta2`
                let e = self.lower(
                    value,
                    &[Kind::Const, Kind::Param],
                    "an operating point",
                    "an operating point's values are numbers, or expressions of constants and parameters",
                );
                let v = self.model.exprs.eval_at(e, &self.default_values());
                if !v.is_finite() {
                    self.diags.push(
                        Diagnostic::error(format!("the operating value of `{}` is not a finite number", name.name))
                            .at(value.span, format!("this is `{}`", self.model.exprs.print(e))),
                    );
                    continue;
                }
                // warning: the operating value of `theta1` is outside its declared range
                if let Some((lo, hi)) = self.model.states[index].range.filter(|&(lo, hi)| !(lo..=hi).contains(&v)) {
                    self.diags.push(
                        Diagnostic::warning(format!(
                            "the operating value of `{}` is outside its declared range",
                            name.name
                        ))
                        .at(value.span, format!("this is {}", crate::zero_dynamics::short(v)))
                        .also(self.model.states[index].span, format!("`{}` is declared in [{lo}, {hi}]", name.name))
                        .help("the zero dynamics are checked at the declared point all the same; move it into the range, or widen the range"),
                    );
                }
                state[index] = e;
            }
            self.model.operating = Some(OperatingPoint { state, span: item.span, trim: trim.is_some() });
        }
    }

    fn default_values(&self) -> Vec<f64> {
        let mut values = vec![0.0; self.model.exprs.symbol_count()];
        for p in &self.model.params {
            if p.symbol.0 != u32::MAX {
                values[p.symbol.0 as usize] = p.value.to_f64();
            }
        }
        values
    }

    fn check_lets(&mut self) {
        self.let_values = vec![None; self.let_defs.len()];
        let order = self.definition_order(Kind::Let, &self.let_defs.clone(), "let");
        for i in order {
            let (name, value) = self.let_defs[i];
            let e = self.lower(value, ALL_VALUES, "", "");
            self.let_values[i] = Some(e);
            self.model.lets.push(Let { name: name.name.clone(), value: e, span: name.span });
        }
    }

    /// The order to evaluate definitions of one kind in (each after those it uses), with
    /// cycles reported and left out.
    // error: `let` definitions form a cycle: `a` -> `b` -> `a`
    fn definition_order(&mut self, kind: Kind, defs: &[(&'a ast::Ident, &'a Expr)], keyword: &str) -> Vec<usize> {
        #[derive(Clone, Copy, PartialEq)]
        enum Mark {
            New,
            Active,
            Done,
        }
        let deps: Vec<Vec<usize>> = defs
            .iter()
            .map(|(_, e)| {
                let mut names = Vec::new();
                names_in(e, &mut names);
                names.iter().filter_map(|(n, _)| self.defs.get(n).filter(|d| d.kind == kind).map(|d| d.index)).collect()
            })
            .collect();
        let mut marks = vec![Mark::New; defs.len()];
        let mut order = Vec::new();
        let mut in_cycle = vec![false; defs.len()];
        // Iterative depth-first search, so a long chain of definitions cannot overflow.
        for root in 0..defs.len() {
            if marks[root] != Mark::New {
                continue;
            }
            let mut stack: Vec<(usize, usize)> = vec![(root, 0)];
            marks[root] = Mark::Active;
            while let Some(&mut (node, ref mut next)) = stack.last_mut() {
                if let Some(&dep) = deps[node].get(*next) {
                    *next += 1;
                    match marks[dep] {
                        Mark::New => {
                            marks[dep] = Mark::Active;
                            stack.push((dep, 0));
                        }
                        Mark::Active => {
                            let start = stack.iter().position(|&(n, _)| n == dep).unwrap_or(0);
                            let cycle: Vec<usize> = stack[start..].iter().map(|&(n, _)| n).collect();
                            if !cycle.iter().any(|&n| in_cycle[n]) {
                                self.report_cycle(defs, &cycle, keyword);
                            }
                            for &n in &cycle {
                                in_cycle[n] = true;
                            }
                        }
                        Mark::Done => {}
                    }
                } else {
                    marks[node] = Mark::Done;
                    order.push(node);
                    stack.pop();
                }
            }
        }
        order.retain(|&i| !in_cycle[i]);
        // Definitions that use one in a cycle come out of the search after it; they are
        // lowered with the cyclic name reported as already handled.
        order
    }

    fn report_cycle(&mut self, defs: &[(&ast::Ident, &Expr)], cycle: &[usize], keyword: &str) {
        let names: Vec<String> = cycle.iter().chain(cycle.first()).map(|&i| format!("`{}`", defs[i].0.name)).collect();
        let first = defs[cycle[0]].0;
        let mut d = Diagnostic::error(format!("`{keyword}` definitions form a cycle: {}", names.join(" -> ")))
            .at(first.span, format!("`{}` depends on itself", first.name));
        for &i in &cycle[1..] {
            d = d.also(defs[i].0.span, format!("`{}` is part of the cycle", defs[i].0.name));
        }
        self.diags.push(d.help("a definition can only use names that do not depend on it"));
    }

    /// The numeric value of a lowered constant expression, or a reported error.
    fn constant_value(&mut self, e: ExprId, span: Span, what: &str) -> Option<Number> {
        if let Some(n) = self.model.exprs.as_number(e) {
            return Some(n);
        }
        let free = self.model.exprs.free_symbols(e);
        if free.is_empty() {
            let v = self.model.exprs.eval_at(e, &[]);
            if v.is_finite() {
                return Some(Number::Float(v));
            }
        }
        self.diags.push(
            Diagnostic::error(format!("{what} must be a finite number"))
                .at(span, format!("this is `{}`", self.model.exprs.print(e))),
        );
        None
    }

    /// Lowers `e`, resolving names of the `allowed` kinds. A name of another kind is an
    /// error saying that `context` (such as "a `const`") cannot use it, with `help`.
    fn lower(&mut self, e: &Expr, allowed: &[Kind], context: &str, help: &str) -> ExprId {
        let defs = &self.defs;
        let mut rejected: Vec<(String, Span, Option<Def>)> = Vec::new();
        let result = {
            let params = &self.model.params;
            let states = &self.model.states;
            let inputs = &self.model.inputs;
            let disturbances = &self.model.disturbances;
            let const_values = &self.const_values;
            // A constant is its symbol where the expression may vary (it has states), its
            // number in the expressions of numbers (values, bounds).
            let const_symbols = &self.const_symbols;
            let const_symbol =
                |i: usize| const_symbols.get(i).copied().flatten().filter(|_| allowed.contains(&Kind::State));
            let let_values = &self.let_values;
            let used = &mut self.used;
            let mut resolve = |exprs: &mut Exprs, name: &str, span: Span| -> Resolved {
                let def = defs.get(name).copied();
                let Some(def) = def.filter(|d| allowed.contains(&d.kind) && d.kind != Kind::Output) else {
                    rejected.push((name.to_string(), span, def));
                    return Resolved::Reported;
                };
                used.insert(name.to_string());
                let value = match def.kind {
                    Kind::Param => {
                        params.get(def.index).filter(|p| p.symbol.0 != u32::MAX).map(|p| exprs.sym(p.symbol))
                    }
                    Kind::State => Some(exprs.sym(states[def.index].symbol)),
                    Kind::Input => Some(exprs.sym(inputs[def.index].symbol)),
                    Kind::Disturbance => Some(exprs.sym(disturbances[def.index].symbol)),
                    Kind::Const => match const_symbol(def.index) {
                        Some(s) => Some(exprs.sym(s)),
                        None => const_values[def.index].map(|n| exprs.num(n)),
                    },
                    Kind::Let => let_values[def.index],
                    Kind::Output => None,
                };
                value.map_or(Resolved::Reported, Resolved::Expr)
            };
            let mut lowerer = Lowerer { exprs: &mut self.model.exprs, diags: self.diags };
            lowerer.lower(e, &mut resolve)
        };
        for (name, span, def) in rejected {
            let d = match def {
                // error: unknown rate `theta3'`
                None if name.ends_with('\'') => self.unknown_rate(&name, span),
                // error: unknown name `theta3`
                None => {
                    let mut d =
                        Diagnostic::error(format!("unknown name `{name}`")).at(span, unknown_name_label(allowed));
                    if is_function(&name) {
                        d = d.help(format!("`{name}` is a function: write `{name}(...)`"));
                    } else if let Some(help) = self.suggestion(&name, allowed) {
                        d = d.help(help);
                    }
                    d
                }
                // error: the output `y` cannot be used in an expression
                Some(def) if def.kind == Kind::Output => {
                    Diagnostic::error(format!("the output `{name}` cannot be used in an expression"))
                        .at(span, "an output")
                        .also(def.span, "defined here")
                        .help("name its definition with `let` and use that in both places")
                }
                // error: a `const` cannot use the parameter `m`
                Some(def) => Diagnostic::error(format!("{context} cannot use the {} `{name}`", def.kind.word()))
                    .at(span, format!("{} {}", def.kind.article(), def.kind.word()))
                    .help(help.to_string()),
            };
            self.diags.push(d);
        }
        result
    }

    fn check_dynamics(&mut self) {
        let file = self.file;
        let n = self.model.states.len();
        let m = self.model.inputs.len();
        let zero = self.model.exprs.zero();
        self.model.f = vec![zero; n];
        self.model.g = vec![vec![zero; n]; m];
        self.model.equation_spans = vec![Span::default(); n];
        let mut der_seen: Vec<Option<Span>> = vec![None; n];
        let mut vectors: Vec<&ast::Item> = Vec::new();
        let mut first_der: Option<Span> = None;
        let mut lagrangians: Vec<&ast::Item> = Vec::new();
        for item in &file.items {
            match &item.kind {
                ItemKind::Der { state, value } => {
                    first_der.get_or_insert(item.span);
                    self.check_der(state, value, item.span, &mut der_seen);
                }
                ItemKind::Vector { .. } => vectors.push(item),
                ItemKind::Lagrangian { .. } => lagrangians.push(item),
                _ => {}
            }
        }
        self.check_lagrangian(&lagrangians, &mut der_seen, vectors.first().map(|v| v.span));
        // error: the dynamics are given both as `der(...)` and as `f = [...]`
        if let (Some(der), Some(vector)) = (first_der, vectors.first()) {
            self.diags.push(
                Diagnostic::error("the dynamics are given both as `der(...)` and as vectors")
                    .at(vector.span, "a vector field here")
                    .also(der, "a `der` equation here")
                    .help("write either one `der(s) = ...` per state, or `f = [...]` and `g = [...]`"),
            );
            return;
        }
        if !vectors.is_empty() {
            self.check_vectors(&vectors);
            return;
        }
        // error: the state `omega2` has no equation
        for (i, seen) in der_seen.iter().enumerate() {
            if seen.is_none() {
                let s = &self.model.states[i];
                self.diags.push(
                    Diagnostic::error(format!("the state `{}` has no equation", s.name))
                        .at(s.span, "declared here, but no `der` gives its rate")
                        .help(format!("add `der({}) = ...`", s.name)),
                );
            }
        }
    }

    // error: `der(omega1)` is not affine in the input `V`
    fn check_der(&mut self, state: &ast::Ident, value: &Expr, span: Span, der_seen: &mut [Option<Span>]) {
        let e = self.lower(value, ALL_VALUES, "", "");
        let index = match self.defs.get(&state.name) {
            Some(def) if def.kind == Kind::State => def.index,
            other => {
                let label = match other {
                    Some(def) => format!("`{}` is {} {}, not a state", state.name, def.kind.article(), def.kind.word()),
                    None => "not a declared state".to_string(),
                };
                let mut d =
                    Diagnostic::error(format!("`der` of `{}`, which is not a state", state.name)).at(state.span, label);
                if let Some(help) = self.suggestion(&state.name, &[Kind::State]) {
                    d = d.help(help);
                } else if other.is_none() {
                    d = d.help(format!("declare it: `state {}`", state.name));
                }
                self.diags.push(d);
                return;
            }
        };
        if let Some(first) = der_seen[index] {
            self.diags.push(
                Diagnostic::error(format!("`der({})` is given twice", state.name))
                    .at(span, "a second equation")
                    .also(first, "the first equation"),
            );
            return;
        }
        der_seen[index] = Some(span);
        self.model.equation_spans[index] = span;
        let states = self.model.state_symbols();
        let exprs = &mut self.model.exprs;
        let original = e;
        // g from the expanded equation where its expansion is small (every cancellation
        // shows), else from the equation as written.
        let e = exprs.expand_bounded(e);
        let inputs: Vec<SymbolId> = self.model.inputs.iter().map(|u| u.symbol).collect();
        for (j, &u) in inputs.iter().enumerate() {
            let gj = exprs.diff(e, u);
            if let Some(&other) = inputs.iter().find(|&&w| exprs.depends_on(gj, w)) {
                let name = &self.model.inputs[j].name;
                let other = exprs.symbol_name(other).to_string();
                let slope = exprs.print_brief(gj, 400);
                self.diags.push(
                    Diagnostic::error(format!("`der({})` is not affine in the input `{name}`", state.name))
                        .at(value.span, format!("this is not of the form a(x) + b(x)*{name}"))
                        .note(format!("its derivative with respect to `{name}` is {slope}, which still depends on `{other}`"))
                        .help("liectl works on input-affine models x' = f(x) + g(x)*u; if the actuator has dynamics, give it a state"),
                );
                return;
            }
            self.model.g[j][index] = gj;
        }
        let zero = exprs.zero();
        let at_zero: HashMap<SymbolId, ExprId> = inputs.iter().map(|&u| (u, zero)).collect();
        // f as written (the user's factoring, the `let`s' sharing) or expanded, whichever
        // a step computes with fewer operations.
        let written = exprs.substitute(original, &at_zero);
        let expanded = exprs.expand_bounded(written);
        self.model.f[index] = crate::sym::cost::cheaper(exprs, expanded, written, &states);
    }

    // error: `f` has 3 entries, but the model has 4 states
    fn check_vectors(&mut self, vectors: &[&ast::Item]) {
        let n = self.model.states.len();
        let m = self.model.inputs.len();
        let mut seen: HashMap<String, Span> = HashMap::new();
        let mut have_f = false;
        let mut have_g = vec![false; m];
        for item in vectors {
            let ItemKind::Vector { name, elements } = &item.kind else { continue };
            if let Some(first) = seen.insert(name.name.clone(), name.span) {
                self.diags.push(
                    Diagnostic::error(format!("`{}` is given twice", name.name))
                        .at(name.span, "given again here")
                        .also(first, "first given here"),
                );
                continue;
            }
            let target = if name.name == "f" {
                None
            } else {
                let digits = &name.name[1..];
                let j = if digits.is_empty() {
                    // error: `g` is given, but the model has no input
                    if m == 0 {
                        self.diags.push(
                            Diagnostic::error("`g` is given, but the model has no input")
                                .at(name.span, "an input's vector field")
                                .help("declare the actuator, such as `input u`, or drop `g`"),
                        );
                        continue;
                    }
                    if m > 1 {
                        self.diags.push(
                            Diagnostic::error("`g` is ambiguous with several inputs")
                                .at(name.span, format!("the model has {m} inputs"))
                                .help("give one vector per input, in `input` order: `g1 = [...]`, `g2 = [...]`"),
                        );
                        continue;
                    }
                    0
                } else {
                    match digits.parse::<usize>() {
                        Ok(k) if (1..=m).contains(&k) => k - 1,
                        _ => {
                            self.diags.push(
                                Diagnostic::error(format!("`{}` names no input", name.name))
                                    .at(name.span, format!("the model has {m} input{}", if m == 1 { "" } else { "s" }))
                                    .help(
                                        "`g1` is the first input's vector field, `g2` the second's, in `input` order",
                                    ),
                            );
                            continue;
                        }
                    }
                };
                Some(j)
            };
            if elements.len() != n {
                self.diags.push(
                    Diagnostic::error(format!(
                        "`{}` has {} entries, but the model has {n} states",
                        name.name,
                        elements.len()
                    ))
                    .at(item.span, format!("expected {n} entries, one per state, in `state` order")),
                );
                continue;
            }
            let inputs: Vec<SymbolId> = self.model.inputs.iter().map(|u| u.symbol).collect();
            for (i, el) in elements.iter().enumerate() {
                let e = self.lower(el, ALL_VALUES, "", "");
                let e = self.model.exprs.expand_bounded(e);
                if let Some(&u) = inputs.iter().find(|&&u| self.model.exprs.depends_on(e, u)) {
                    let u = self.model.exprs.symbol_name(u).to_string();
                    self.diags.push(
                        Diagnostic::error(format!("`{}` depends on the input `{u}`", name.name))
                            .at(el.span, format!("uses `{u}`"))
                            .help("x' = f(x) + g(x)*u: the vector fields are functions of the state only"),
                    );
                    continue;
                }
                match target {
                    None => {
                        self.model.f[i] = e;
                        self.model.equation_spans[i] = el.span;
                    }
                    Some(j) => self.model.g[j][i] = e,
                }
            }
            match target {
                None => have_f = true,
                Some(j) => have_g[j] = true,
            }
        }
        if !have_f && !seen.contains_key("f") {
            let span = vectors[0].span;
            self.diags.push(
                Diagnostic::error("the drift `f` is missing").at(span, "vector fields are given, but no `f = [...]`"),
            );
        }
        for (j, have) in have_g.iter().enumerate() {
            let name = if m == 1 { "g".to_string() } else { format!("g{}", j + 1) };
            if !have && !seen.contains_key(&name) {
                let u = &self.model.inputs[j];
                self.diags.push(
                    Diagnostic::error(format!("the input `{}` has no vector field", u.name))
                        .at(u.span, "declared here")
                        .help(format!("add `{name} = [...]`")),
                );
            }
        }
    }

    // error: the output `y` depends on the input `V`
    fn check_outputs(&mut self) {
        for i in 0..self.output_defs.len() {
            let (name, value) = self.output_defs[i];
            let e = self.lower(value, ALL_VALUES, "", "");
            let e = self.model.exprs.expand_bounded(e);
            let exogenous: Vec<(SymbolId, &str)> = (self.model.inputs.iter().map(|u| (u.symbol, "input")))
                .chain(self.model.disturbances.iter().map(|d| (d.symbol, "disturbance")))
                .collect();
            if let Some(&(u, kind)) = exogenous.iter().find(|&&(u, _)| self.model.exprs.depends_on(e, u)) {
                let u = self.model.exprs.symbol_name(u).to_string();
                self.diags.push(
                    Diagnostic::error(format!("the output `{}` depends on the {kind} `{u}`", name.name))
                        .at(value.span, format!("uses `{u}`"))
                        .help("an output is a function of the state; liectl differentiates it along the dynamics"),
                );
                continue;
            }
            self.model.outputs.push(Output { name: name.name.clone(), expr: e, span: name.span });
        }
        if self.output_defs.is_empty() {
            self.diags.push(
                Diagnostic::error("the model has no output")
                    .at(self.model_span(), "no `output` in this model")
                    .help("add the controlled variable, such as `output y = theta1 + theta2`"),
            );
        }
        if self.input_decls.is_empty() {
            self.diags.push(
                Diagnostic::error("the model has no input")
                    .at(self.model_span(), "no `input` in this model")
                    .help("declare the actuator, such as `input V in [-24, 24]`"),
            );
        }
        if self.state_decls.is_empty() {
            self.diags.push(
                Diagnostic::error("the model has no state")
                    .at(self.model_span(), "no `state` in this model")
                    .help("declare the state vector, such as `state theta1, omega1`"),
            );
        }
    }

    fn model_span(&self) -> Span {
        self.file
            .items
            .iter()
            .find_map(|i| match &i.kind {
                ItemKind::Model { name, .. } => Some(name.span),
                _ => None,
            })
            .unwrap_or_default()
    }

    // error: unknown controller kind `lqr`
    fn check_controllers(&mut self) {
        let file = self.file;
        let mut seen: HashMap<String, Span> = HashMap::new();
        for item in &file.items {
            let ItemKind::Controller { name, kind, entries } = &item.kind else { continue };
            if let Some(first) = seen.insert(name.name.clone(), name.span) {
                self.diags.push(
                    Diagnostic::error(format!("the controller `{}` is defined twice", name.name))
                        .at(name.span, "defined again here")
                        .also(first, "first defined here"),
                );
                continue;
            }
            let kinds: Vec<&str> = crate::synth::KINDS.iter().map(|k| k.name).collect();
            if !kinds.contains(&kind.name.as_str()) {
                let mut d = Diagnostic::error(format!("unknown controller kind `{}`", kind.name))
                    .at(kind.span, format!("the kinds are {}", quoted_list(&kinds)));
                if let Some(near) = nearest(&kind.name, kinds.iter().copied()) {
                    d = d.help(format!("did you mean `{near}`?"));
                }
                self.diags.push(d);
            }
            let mut keys: HashMap<String, Span> = HashMap::new();
            for entry in entries {
                if let Some(first) = keys.insert(entry.key_name(), entry.key_span()) {
                    self.diags.push(
                        Diagnostic::error(format!("`{}` is set twice in `{}`", entry.key_name(), name.name))
                            .at(entry.key_span(), "set again here")
                            .also(first, "first set here"),
                    );
                }
            }
            self.model.controllers.push(Controller {
                name: name.clone(),
                kind: kind.clone(),
                entries: entries.clone(),
                span: item.span,
            });
        }
    }

    // warning: the parameter `Jm` is never used
    fn check_unused(&mut self) {
        // A name counts as used if any other definition mentions it (a `let` in a cycle
        // is reported as a cycle, not as unused as well).
        for item in &self.file.items {
            let mut names = Vec::new();
            let own = match &item.kind {
                ItemKind::Param { name, value } | ItemKind::Const { name, value } | ItemKind::Let { name, value } => {
                    names_in(value, &mut names);
                    Some(name.name.as_str())
                }
                _ => None,
            };
            for (n, _) in names {
                if Some(n.as_str()) != own {
                    self.used.insert(n);
                }
            }
        }
        let unused: Vec<(Kind, String, Span)> = self
            .def_order
            .iter()
            .map(|n| (self.defs[n], n))
            .filter(|(d, n)| matches!(d.kind, Kind::Param | Kind::Let | Kind::Const) && !self.used.contains(*n))
            .map(|(d, n)| (d.kind, n.clone(), d.span))
            .collect();
        for (kind, name, span) in unused {
            self.diags.push(
                Diagnostic::warning(format!("the {} `{name}` is never used", kind.word()))
                    .at(span, "defined here")
                    .help("remove it, or use it in the dynamics or an output"),
            );
        }
    }
}

const ALL_VALUES: &[Kind] =
    &[Kind::Param, Kind::Const, Kind::State, Kind::Input, Kind::Disturbance, Kind::Let, Kind::Output];
const LABEL_ANY: &str = "not a state, input, disturbance, param, const or let";

fn unknown_name_label(allowed: &[Kind]) -> String {
    if allowed == ALL_VALUES {
        return LABEL_ANY.to_string();
    }
    let words: Vec<&str> = allowed.iter().map(|k| k.word()).collect();
    format!("not a {}", words.join(" or "))
}

/// Every name an expression mentions, with its span, in order.
fn names_in(e: &Expr, out: &mut Vec<(String, Span)>) {
    match &e.kind {
        ExprKind::Name(n) => out.push((n.clone(), e.span)),
        ExprKind::Neg(a) => names_in(a, out),
        ExprKind::Pow(a, b) => {
            names_in(a, out);
            names_in(b, out);
        }
        ExprKind::Sum(items) | ExprKind::Product(items) => items.iter().for_each(|(_, x)| names_in(x, out)),
        ExprKind::Call(_, args) => args.iter().for_each(|a| names_in(a, out)),
        ExprKind::Number(_) | ExprKind::Imaginary(_) | ExprKind::Rate(_) | ExprKind::Error => {}
    }
}

/// The value of a constant expression given outside a model (`pi/2`, `-0.5`, `1e-3`),
/// as on a command line; the error says what is wrong.
pub fn constant(text: &str) -> Result<f64, String> {
    let mut diags = Diagnostics::default();
    let expr = crate::syntax::parse_expr(text, &mut diags);
    let mut exprs = Exprs::new();
    let mut unknown = Vec::new();
    let e = Lowerer { exprs: &mut exprs, diags: &mut diags }.lower(&expr, &mut |_: &mut Exprs, name: &str, _| {
        unknown.push(name.to_string());
        Resolved::Reported
    });
    if let Some(first) = diags.errors().next() {
        return Err(first.message.clone());
    }
    if let Some(name) = unknown.first() {
        return Err(format!("unknown name `{name}` (only numbers, `pi` and functions are allowed here)"));
    }
    let v = exprs.eval_at(e, &[]);
    if v.is_finite() { Ok(v) } else { Err(format!("`{text}` is not a finite number")) }
}

/// Parses an expression in `.lie` syntax into `exprs`, with every name a symbol (an
/// existing one if `exprs` has it): for reading printed expressions back, and for tests.
pub fn parse_expression(exprs: &mut Exprs, text: &str) -> Result<ExprId, String> {
    let mut diags = Diagnostics::default();
    let expr = crate::syntax::parse_expr(text, &mut diags);
    let e = Lowerer { exprs, diags: &mut diags }
        .lower(&expr, &mut |exprs: &mut Exprs, name: &str, _| Resolved::Expr(exprs.var(name)));
    match diags.errors().next() {
        Some(d) => Err(d.message.clone()),
        None => Ok(e),
    }
}

/// Lowers a syntax expression with a caller's resolver (`None`: not a name here, already
/// reported or to be reported by the caller). For expressions outside the model's scope,
/// such as a controller's polynomial in `s`.
pub fn lower_with(
    exprs: &mut Exprs,
    diags: &mut Diagnostics,
    e: &Expr,
    resolve: &mut dyn FnMut(&mut Exprs, &str) -> Option<ExprId>,
) -> ExprId {
    Lowerer { exprs, diags }.lower(e, &mut |exprs: &mut Exprs, name: &str, _| match resolve(exprs, name) {
        Some(v) => Resolved::Expr(v),
        None => Resolved::Reported,
    })
}
