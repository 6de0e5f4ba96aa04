//! The Lagrangian front end: `coords` and a `lagrangian { ... }` block to x' = f(x) + g(x)u.
//!
//! Each coordinate `q` brings two states, `q` and its rate `q'` (the symbol's name is
//! `q'`, which prints as written and reads back as the rate), in `coords` order:
//! x = (q1, q1', q2, q2', ...). The block gives the Lagrangian L(q, q') and the generalized
//! forces Q_i (zero where none is given). The Euler-Lagrange equations
//!
//! ```text
//! d/dt(dL/dq_i') - dL/dq_i = Q_i,   d/dt p(q, q') = sum_j dp/dq_j q_j' + sum_j dp/dq_j' q_j''
//! ```
//!
//! are M(q) q'' = b(q, q', u) with M = d^2 L/dq' dq' and
//! b_i = Q_i + dL/dq_i - sum_j d^2 L/(dq_i' dq_j) q_j'. They are solved for any number of
//! coordinates by [`solve`]: M is split into the blocks its zero entries leave uncoupled,
//! and each block is solved with its adjugate, q''_B = adj(M_B) b_B / det M_B, the block's
//! determinant expanded once, so every acceleration of the block shares the one node.
//! Invariant: what this produces goes through the same input-affine split as a `der`
//! equation, so the rest of the pipeline cannot tell a Lagrangian model from a state-space
//! one.

use super::{ALL_VALUES, Checker, Kind, nearest};
use crate::diag::Diagnostic;
use crate::model::Mechanics;
use crate::source::Span;
use crate::sym::{ExprId, SymbolId};
use crate::syntax::ast::{self, Decl, Expr, Ident, ItemKind, LagrangianEntry};
use std::borrow::Cow;
use std::collections::HashMap;

mod solve;

/// `file` with each `coords` item listing its rate states after their coordinates
/// (`coords q1, q2` declares q1, q1', q2, q2'). The parser cannot make a name ending in
/// `'`, so the rates are told from the coordinates by that mark alone.
pub(super) fn with_rate_states(file: &ast::File) -> Cow<'_, ast::File> {
    if !file.items.iter().any(|i| matches!(i.kind, ItemKind::Coords(_))) {
        return Cow::Borrowed(file);
    }
    let mut file = file.clone();
    for item in &mut file.items {
        if let ItemKind::Coords(decls) = &mut item.kind {
            *decls = decls
                .iter()
                .flat_map(|d| {
                    let rate =
                        Decl { name: Ident { name: format!("{}'", d.name.name), span: d.name.span }, range: None };
                    [d.clone(), rate]
                })
                .collect();
        }
    }
    Cow::Owned(file)
}

/// A coordinate: its name, its state and its rate's state (indices into the states).
struct Coordinate {
    name: String,
    span: Span,
    position: usize,
    rate: usize,
}

impl Checker<'_> {
    fn coordinates(&self) -> Vec<Coordinate> {
        let mut out = Vec::new();
        for item in &self.file.items {
            let ItemKind::Coords(decls) = &item.kind else { continue };
            for d in decls.iter().filter(|d| !d.name.name.ends_with('\'')) {
                let def = |name: &str| self.defs.get(name).filter(|def| def.kind == Kind::State).map(|def| def.index);
                // A name defined twice is reported already; leave it out.
                let (Some(position), Some(rate)) = (def(&d.name.name), def(&format!("{}'", d.name.name))) else {
                    continue;
                };
                if self.defs[&d.name.name].span != d.name.span {
                    continue;
                }
                out.push(Coordinate { name: d.name.name.clone(), span: d.name.span, position, rate });
            }
        }
        out
    }

    // error: unknown rate `theta3'`
    pub(super) fn unknown_rate(&self, name: &str, span: Span) -> Diagnostic {
        let base = name.trim_end_matches('\'');
        let coordinates = self.coordinates();
        if coordinates.is_empty() {
            return Diagnostic::error(format!("the rate `{name}` is only defined in a Lagrangian model"))
                .at(span, "not a value here")
                .help(format!("in a state-space model, name the rate as a state and write `der({base}) = ...`"));
        }
        let names: Vec<&str> = coordinates.iter().map(|c| c.name.as_str()).collect();
        let mut d = Diagnostic::error(format!("unknown rate `{name}`"))
            .at(span, format!("`{base}` is not a coordinate"))
            .note(format!("the coordinates are {}", super::quoted_list(&names)));
        if let Some(near) = nearest(base, names.iter().copied()) {
            d = d.help(format!("did you mean `{near}'`?"));
        }
        d
    }

    /// The equations of the coordinates' states, from the `lagrangian` block.
    pub(super) fn check_lagrangian(
        &mut self,
        blocks: &[&ast::Item],
        der_seen: &mut [Option<Span>],
        vector: Option<Span>,
    ) {
        let coordinates = self.coordinates();
        let coords_span = self.file.items.iter().find(|i| matches!(i.kind, ItemKind::Coords(_))).map(|i| i.span);
        let Some(&block) = blocks.first() else {
            // error: the coordinates `theta1`, `theta2` have no lagrangian
            if let Some(span) = coords_span {
                let names: Vec<&str> = coordinates.iter().map(|c| c.name.as_str()).collect();
                self.diags.push(
                    Diagnostic::error(format!("the coordinates {} have no lagrangian", super::quoted_list(&names)))
                        .at(span, "declared here")
                        .help("give their dynamics: `lagrangian { L = ...; force q = ... }`"),
                );
                for c in &coordinates {
                    der_seen[c.position].get_or_insert(span);
                    der_seen[c.rate].get_or_insert(span);
                }
            }
            return;
        };
        let ItemKind::Lagrangian { keyword, entries } = &block.kind else { return };
        // error: a model has one lagrangian block
        for other in &blocks[1..] {
            self.diags.push(
                Diagnostic::error("a model has one lagrangian block")
                    .at(other.span, "a second block")
                    .also(block.span, "the first block")
                    .help("put every term of L and every force in one block"),
            );
        }
        // error: a lagrangian block needs coordinates
        if coordinates.is_empty() {
            if coords_span.is_none() {
                self.diags.push(
                    Diagnostic::error("a lagrangian block needs coordinates")
                        .at(keyword.span, "no `coords` in this model")
                        .help("declare the generalized coordinates: `coords q1, q2`"),
                );
            }
            return;
        }
        // error: the dynamics are given both as a lagrangian and as vectors
        if let Some(vector) = vector {
            self.diags.push(
                Diagnostic::error("the dynamics are given both as a lagrangian and as vectors")
                    .at(vector, "a vector field here")
                    .also(keyword.span, "a lagrangian block here")
                    .help("write the coordinates' dynamics in the lagrangian and the other states' as `der(s) = ...`"),
            );
            return;
        }
        // error: `der(theta1)` is given, but `theta1` is a coordinate
        for c in &coordinates {
            if let Some(first) = der_seen[c.position] {
                self.diags.push(
                    Diagnostic::error(format!("`der({})` is given, but `{}` is a coordinate", c.name, c.name))
                        .at(first, "a state equation for a coordinate")
                        .also(keyword.span, "the lagrangian gives its equation")
                        .help("remove the `der` line; the Euler-Lagrange equations give both `q` and `q'`"),
                );
            }
            der_seen[c.position] = Some(block.span);
            der_seen[c.rate] = Some(block.span);
            self.model.equation_spans[c.position] = c.span;
            self.model.equation_spans[c.rate] = block.span;
        }
        let Some((lagrangian, forces)) = self.lagrangian_entries(keyword, entries, &coordinates) else { return };
        let Some(mechanics) = self.euler_lagrange(keyword, lagrangian, &forces, &coordinates) else { return };
        self.set_dynamics(&coordinates, &mechanics);
        self.model.mechanics = Some(mechanics);
    }

    /// L and the forces, lowered and checked: L a function of q and q' only, each force
    /// affine in the inputs.
    fn lagrangian_entries<'e>(
        &mut self,
        keyword: &Ident,
        entries: &'e [LagrangianEntry],
        coordinates: &[Coordinate],
    ) -> Option<((ExprId, &'e Expr), Vec<ExprId>)> {
        let zero = self.model.exprs.zero();
        let mut lagrangian: Option<(ExprId, &'e Expr, Span)> = None;
        let mut forces = vec![zero; coordinates.len()];
        let mut force_seen: Vec<Option<Span>> = vec![None; coordinates.len()];
        let mut ok = true;
        for entry in entries {
            match entry {
                LagrangianEntry::Lagrangian { name, value } => {
                    let e = self.lower(value, ALL_VALUES, "", "");
                    let e = self.model.exprs.expand_bounded(e);
                    // error: `L` is given twice
                    if let Some((_, _, first)) = lagrangian {
                        self.diags.push(
                            Diagnostic::error("`L` is given twice")
                                .at(name.span, "given again here")
                                .also(first, "first given here")
                                .help("write the whole Lagrangian in one `L = ...`"),
                        );
                        ok = false;
                        continue;
                    }
                    // error: the Lagrangian uses the input `V`
                    if let Some((u, kind)) = self.exogenous_in(e) {
                        self.diags.push(
                            Diagnostic::error(format!("the Lagrangian uses the {kind} `{u}`"))
                                .at(value.span, format!("uses `{u}`"))
                                .help("L is a function of the coordinates and their rates; an actuator enters as a generalized force, `force q = ...`"),
                        );
                        ok = false;
                    }
                    lagrangian = Some((e, value, name.span));
                }
                LagrangianEntry::Force { coord, value } => {
                    let e = self.lower(value, ALL_VALUES, "", "");
                    let e = self.model.exprs.expand_bounded(e);
                    let Some(i) = coordinates.iter().position(|c| c.name == coord.name) else {
                        self.report_force_target(coord, coordinates);
                        ok = false;
                        continue;
                    };
                    // error: a second force on `theta1`
                    if let Some(first) = force_seen[i] {
                        self.diags.push(
                            Diagnostic::error(format!("the force on `{}` is given twice", coord.name))
                                .at(coord.span, "given again here")
                                .also(first, "first given here")
                                .help("add the forces up in one `force` line"),
                        );
                        ok = false;
                        continue;
                    }
                    force_seen[i] = Some(coord.span);
                    ok &= self.check_force_affine(coord, value, e);
                    forces[i] = e;
                }
            }
        }
        // error: the lagrangian block has no `L = ...`
        let Some((l, value, _)) = lagrangian else {
            self.diags.push(
                Diagnostic::error("the lagrangian block has no `L = ...`")
                    .at(keyword.span, "this block")
                    .help("give the Lagrangian, kinetic minus potential energy: `L = J/2*q'^2 - k/2*q^2`"),
            );
            return None;
        };
        ok.then_some(((l, value), forces))
    }

    // error: a force on `omega1`, which is not a coordinate
    fn report_force_target(&mut self, coord: &Ident, coordinates: &[Coordinate]) {
        let names: Vec<&str> = coordinates.iter().map(|c| c.name.as_str()).collect();
        let label = match self.defs.get(&coord.name) {
            Some(def) => format!("`{}` is {} {}, not a coordinate", coord.name, def.kind.article(), def.kind.word()),
            None => "not a declared coordinate".to_string(),
        };
        let mut d = Diagnostic::error(format!("a force on `{}`, which is not a coordinate", coord.name))
            .at(coord.span, label)
            .note(format!("the coordinates are {}", super::quoted_list(&names)));
        if let Some(near) = nearest(&coord.name, names.iter().copied()) {
            d = d.help(format!("did you mean `{near}`?"));
        } else {
            d = d.help("a force acts on a coordinate declared with `coords`");
        }
        self.diags.push(d);
    }

    /// The first input or disturbance `e` uses, with its kind.
    fn exogenous_in(&self, e: ExprId) -> Option<(String, &'static str)> {
        let inputs = self.model.inputs.iter().map(|u| (u.symbol, "input"));
        let disturbances = self.model.disturbances.iter().map(|d| (d.symbol, "disturbance"));
        inputs
            .chain(disturbances)
            .find(|&(s, _)| self.model.exprs.depends_on(e, s))
            .map(|(s, kind)| (self.model.exprs.symbol_name(s).to_string(), kind))
    }

    // error: the force on `theta1` is not affine in the input `V`
    fn check_force_affine(&mut self, coord: &Ident, value: &Expr, e: ExprId) -> bool {
        let inputs: Vec<SymbolId> = self.model.inputs.iter().map(|u| u.symbol).collect();
        for (j, &u) in inputs.iter().enumerate() {
            let slope = self.model.exprs.diff(e, u);
            if let Some(&other) = inputs.iter().find(|&&w| self.model.exprs.depends_on(slope, w)) {
                let name = &self.model.inputs[j].name;
                let other = self.model.exprs.symbol_name(other).to_string();
                let printed = self.model.exprs.print(slope);
                self.diags.push(
                    Diagnostic::error(format!("the force on `{}` is not affine in the input `{name}`", coord.name))
                        .at(value.span, format!("this is not of the form a(x) + b(x)*{name}"))
                        .note(format!("its derivative with respect to `{name}` is `{printed}`, which still depends on `{other}`"))
                        .help("liectl works on input-affine models x' = f(x) + g(x)*u; if the actuator has dynamics, give it a state"),
                );
                return false;
            }
        }
        true
    }

    /// M(q), b(q, q', u) and q'' = M^-1 b; `None` after an error (L not quadratic in the
    /// rates, M singular, more coordinates than the solve's bit sets hold).
    fn euler_lagrange(
        &mut self,
        keyword: &Ident,
        (l, l_expr): (ExprId, &Expr),
        forces: &[ExprId],
        coordinates: &[Coordinate],
    ) -> Option<Mechanics> {
        let n = coordinates.len();
        // error: liectl solves for the accelerations of at most 63 coordinates
        if n > solve::MAX_COORDINATES {
            self.diags.push(
                Diagnostic::error(format!(
                    "liectl solves for the accelerations of at most {} coordinates, found {n}",
                    solve::MAX_COORDINATES
                ))
                .at(keyword.span, "this lagrangian")
                .help("write the larger model in state-space form, `der(s) = ...`"),
            );
            return None;
        }
        let q: Vec<SymbolId> = coordinates.iter().map(|c| self.model.states[c.position].symbol).collect();
        let rates: Vec<SymbolId> = coordinates.iter().map(|c| self.model.states[c.rate].symbol).collect();
        let ex = &mut self.model.exprs;
        let momenta: Vec<ExprId> = rates
            .iter()
            .map(|&r| {
                let p = ex.diff(l, r);
                ex.expand_bounded(p)
            })
            .collect();
        let mass: Vec<Vec<ExprId>> = momenta
            .iter()
            .map(|&p| {
                rates
                    .iter()
                    .map(|&r| {
                        let m = ex.diff(p, r);
                        ex.expand_bounded(m)
                    })
                    .collect()
            })
            .collect();
        // error: the Lagrangian is not quadratic in the rates
        for (i, row) in mass.iter().enumerate() {
            for (j, &m) in row.iter().enumerate() {
                let Some(k) = rates.iter().position(|&r| ex.depends_on(m, r)) else { continue };
                let (ri, rj, rk) = (ex.symbol_name(rates[i]), ex.symbol_name(rates[j]), ex.symbol_name(rates[k]));
                let note = format!(
                    "its second derivative with respect to `{ri}` and `{rj}` is `{}`, which still depends on `{rk}`",
                    ex.print(m)
                );
                self.diags.push(
                    Diagnostic::error("the Lagrangian is not quadratic in the rates")
                        .at(l_expr.span, "a term here is of degree 3 or more in the rates")
                        .note(note)
                        .help("liectl solves M(q) q'' = b for the accelerations: the kinetic energy must be a quadratic form in the rates, 1/2 q'^T M(q) q'"),
                );
                return None;
            }
        }
        // b_i = Q_i + dL/dq_i - sum_j dp_i/dq_j q_j', expanded or as formed, whichever a
        // step computes with fewer operations.
        let varying: Vec<SymbolId> = q.iter().chain(&rates).copied().collect();
        let rhs: Vec<ExprId> = (0..n)
            .map(|i| {
                let mut terms = vec![forces[i], ex.diff(l, q[i])];
                for j in 0..n {
                    let dp = ex.diff(momenta[i], q[j]);
                    let rate = ex.sym(rates[j]);
                    let term = ex.mul(&[dp, rate]);
                    terms.push(ex.neg(term));
                }
                let b = ex.add(&terms);
                let expanded = ex.expand_bounded(b);
                crate::sym::cost::cheaper(ex, expanded, b, &varying)
            })
            .collect();
        let solution = match solve::solve(ex, &mass, &rhs, &varying) {
            Ok(solution) => solution,
            // error: the mass matrix is singular
            Err(_) => {
                self.report_singular(keyword, &mass, coordinates);
                return None;
            }
        };
        let lhs: Vec<ExprId> = (0..n)
            .map(|i| {
                let terms: Vec<ExprId> = (0..n)
                    .map(|j| {
                        let name = format!("{}''", coordinates[j].name);
                        let acceleration = ex.var(&name);
                        ex.mul(&[mass[i][j], acceleration])
                    })
                    .collect();
                ex.add(&terms)
            })
            .collect();
        Some(Mechanics {
            coordinates: coordinates.iter().map(|c| c.name.clone()).collect(),
            lagrangian: l,
            forces: forces.to_vec(),
            mass_matrix: mass,
            blocks: solution.blocks,
            determinant: solution.determinant,
            lhs,
            rhs,
            accelerations: solution.accelerations,
        })
    }

    // error: the mass matrix of this lagrangian is singular
    fn report_singular(&mut self, keyword: &Ident, mass: &[Vec<ExprId>], coordinates: &[Coordinate]) {
        let ex = &self.model.exprs;
        let rows: Vec<String> = mass
            .iter()
            .map(|row| format!("[{}]", row.iter().map(|&m| ex.print(m)).collect::<Vec<_>>().join(", ")))
            .collect();
        let unused: Vec<&str> = coordinates
            .iter()
            .zip(mass)
            .filter(|(_, row)| row.iter().all(|&m| ex.is_zero(m)))
            .map(|(c, _)| c.name.as_str())
            .collect();
        let mut d = Diagnostic::error("the mass matrix of this lagrangian is singular")
            .at(keyword.span, "det M(q) is identically zero")
            .note(format!("M(q) = d^2 L/dq' dq' = [{}]", rows.join(", ")));
        d = if unused.is_empty() {
            d.help("the kinetic energy must be positive definite in the rates; check that each body's velocity is written in terms of all the rates it depends on")
        } else {
            d.help(format!(
                    "L does not use the rate of {}: every coordinate needs inertia (a massless coordinate is a constraint, not a degree of freedom)",
                    super::quoted_list(&unused)
                ))
        };
        self.diags.push(d);
    }

    /// x' = f + g u for the coordinates: q' is the rate's state, q'' splits as a `der`
    /// equation does (g from the expanded q'', f as solved or expanded, whichever a step
    /// computes with fewer operations).
    fn set_dynamics(&mut self, coordinates: &[Coordinate], mechanics: &Mechanics) {
        let inputs: Vec<SymbolId> = self.model.inputs.iter().map(|u| u.symbol).collect();
        let states = self.model.state_symbols();
        let ex = &mut self.model.exprs;
        let zero = ex.zero();
        let at_zero: HashMap<SymbolId, ExprId> = inputs.iter().map(|&u| (u, zero)).collect();
        for (c, &a) in coordinates.iter().zip(&mechanics.accelerations) {
            self.model.f[c.position] = ex.sym(self.model.states[c.rate].symbol);
            let expanded = ex.expand_bounded(a);
            for (j, &u) in inputs.iter().enumerate() {
                self.model.g[j][c.position] = zero;
                self.model.g[j][c.rate] = ex.diff(expanded, u);
            }
            let solved = ex.substitute(a, &at_zero);
            let drift = ex.expand_bounded(solved);
            self.model.f[c.rate] = crate::sym::cost::cheaper(ex, drift, solved, &states);
        }
    }
}
