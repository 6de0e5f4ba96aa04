//! The cost model: what a form of an expression costs a step, and how much work a
//! rewrite may do before it is abandoned.
//!
//! Every derived expression has several equal forms: as built (shared, factored the way
//! the model and the chain rule left it), expanded (every cancellation shows, but
//! products of sums are multiplied out), and factored again. Which one a step should
//! compute is decided by lowering each to straight-line code ([`cheapest`]); which ones
//! are even tried is decided by their size ([`EXPAND_LIMIT`], [`EXPAND_BUDGET`]), so
//! that the work stays proportional to the shared graph.

use super::cse::{Builder, Lowered};
use super::expr::{ExprId, Exprs, SymbolId};

/// The largest derived expression (as a tree) whose expanded and factored forms are
/// tried. Past this, expanding costs more than it can win back: no example's operation
/// count changes with the limit anywhere from 300 to unlimited.
pub const EXPAND_LIMIT: u64 = 1000;

/// The largest expanded expression (as a tree) that is factored again: factoring a sum
/// compares every term's factors with every other's. The gallery's largest, the
/// two-link arm's L_g L_f^3 h expanded, is under 3,000.
pub const FACTOR_LIMIT: u64 = 20_000;

/// How much work (new nodes, and products formed by distributing) the expansion of an
/// expression a model derives may take before it is abandoned and the expression kept
/// as built: a state equation, an acceleration from a Lagrangian, a Lie derivative
/// tested for zero. The gallery's largest, the accelerations of the two-link arm and of
/// `tests/models/three_inputs.lie`, make under 200 nodes; the three-link arm's would
/// make millions.
pub const EXPAND_BUDGET: usize = 2_000;

/// The most distinct nodes the arena may hold while the Lie derivatives are taken: a
/// model that needs more is refused at the output being derived, so that no input of a
/// few kB runs for minutes or takes gigabytes. The six-link arm of the benchmark family
/// (24 states) needs under 13,000.
pub const NODE_BUDGET: usize = 250_000;

impl Exprs {
    /// `e` expanded if that takes at most [`EXPAND_BUDGET`] new nodes, else `e` itself
    /// (an equal form, only not multiplied out).
    pub fn expand_bounded(&mut self, e: ExprId) -> ExprId {
        self.expand_within(e, EXPAND_BUDGET).unwrap_or_else(|| {
            self.over_budget += 1;
            e
        })
    }

    /// How many expansions [`expand_bounded`](Self::expand_bounded) gave up so far.
    pub fn expansions_over_budget(&self) -> usize {
        self.over_budget
    }
}

/// Of two equal expressions, the one with fewer operations after CSE that depend on the
/// `varying` symbols (what a step computes: parameter-only work is done once), then fewer
/// operations in all, then the smaller tree, then the first.
pub fn cheaper(exprs: &Exprs, a: ExprId, b: ExprId, varying: &[SymbolId]) -> ExprId {
    cheapest(exprs, &[a, b], varying, &[])
}

/// Of equal expressions, the one that adds the fewest operations to a program already
/// computing `context` (compared as in [`cheaper`]); the first on a tie.
pub fn cheapest(exprs: &Exprs, candidates: &[ExprId], varying: &[SymbolId], context: &[ExprId]) -> ExprId {
    let mut program = Context::new(varying);
    for &c in context {
        program.add(exprs, c);
    }
    program.cheapest(exprs, candidates)
}

/// A program being built up expression by expression (the derivatives an analysis has
/// kept so far), against which candidate forms are costed by what they add to it.
#[derive(Debug)]
pub struct Context {
    lowered: Option<Lowered>,
    /// How many expressions offered to the context had only their built form costed
    /// (too large to expand or factor): see [`Context::skipped`].
    skipped: usize,
}

impl Context {
    /// An empty program whose steps vary with `varying`.
    pub fn new(varying: &[SymbolId]) -> Context {
        let mut state = Lowered::default();
        state.set_varying(varying.to_vec());
        Context { lowered: Some(state), skipped: 0 }
    }

    /// Counts an expression whose other forms were not tried (over a limit).
    pub fn skip(&mut self) {
        self.skipped += 1;
    }

    /// How many expressions had only their built form.
    pub fn skipped(&self) -> usize {
        self.skipped
    }

    fn builder<'a>(&mut self, exprs: &'a Exprs) -> Builder<'a> {
        Builder::resume(exprs, self.lowered.take().unwrap_or_default())
    }

    /// Adds `e` to the program.
    pub fn add(&mut self, exprs: &Exprs, e: ExprId) {
        let mut b = self.builder(exprs);
        b.lower(e);
        self.lowered = Some(b.into_state());
    }

    /// Of equal expressions, the one that adds the fewest operations to the program (as
    /// [`cheaper`] compares), the first on a tie. The program is left as it was.
    pub fn cheapest(&mut self, exprs: &Exprs, candidates: &[ExprId]) -> ExprId {
        let mut b = self.builder(exprs);
        let mut best = candidates[0];
        let mut best_cost = None;
        for (i, &c) in candidates.iter().enumerate() {
            if candidates[..i].contains(&c) {
                continue;
            }
            let (varying, all) = b.trial(c);
            let k = (varying, all, exprs.tree_size(c));
            if best_cost.is_none_or(|b| k < b) {
                best = c;
                best_cost = Some(k);
            }
        }
        self.lowered = Some(b.into_state());
        best
    }
}
