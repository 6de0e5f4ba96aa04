//! Whether an expression the simplifier could not reduce to 0 is identically zero, by
//! evaluation at random states of the search box.
//!
//! Two samplings decide it. The first uses generic parameter values: each parameter near
//! the value in force (the file's, or `--param`'s), or near 1 where that value is 0, not
//! finite or extreme (beyond 1e±8), so no value's accident decides whether a term exists.
//! The second uses the values in force, and says whether they make a term that exists
//! vanish (a stiffness set to 0) or overflow (a mass of 1e-320), and which parameters do
//! it: those that, each set back to its generic value alone, make the term nonzero.

use crate::lie::{BoxSource, Rng};
use crate::model::Model;
use crate::sym::{ExprId, Exprs, Node, Program, SymbolId};

/// How many random states each sampling takes.
pub const POINTS: usize = 48;

/// A value is extreme, and sampled near 1 instead, beyond these magnitudes.
const EXTREME: (f64, f64) = (1e-8, 1e8);

/// What the samplings say of an expression.
#[derive(Clone, Debug, PartialEq)]
pub enum Verdict {
    /// Zero (to rounding) at every state sampled, for generic parameters too.
    Zero,
    /// Nonzero at some state sampled with the parameter values in force.
    Nonzero,
    /// Nonzero for generic parameters, but with the values in force zero to rounding
    /// (`overflow` false) or not a finite number (`overflow` true) at every state sampled.
    /// `culprits` index `model.params`.
    Degenerate { overflow: bool, culprits: Vec<usize> },
}

/// The sampler: the values in force, generic ones, and the box.
#[derive(Debug)]
pub struct ZeroTest<'a> {
    values: &'a [f64],
    generic: Vec<f64>,
    states: Vec<SymbolId>,
    search_box: &'a [(f64, f64, BoxSource)],
    rng: &'a mut Rng,
}

impl<'a> ZeroTest<'a> {
    pub fn new(model: &Model, values: &'a [f64], search_box: &'a [(f64, f64, BoxSource)], rng: &'a mut Rng) -> Self {
        let mut generic = values.to_vec();
        for p in &model.params {
            let v = values[p.symbol.0 as usize];
            let factor = 0.8 + 0.45 * rng.next();
            let ordinary = v.is_finite() && (EXTREME.0..EXTREME.1).contains(&v.abs());
            generic[p.symbol.0 as usize] = if ordinary { v * factor } else { factor };
        }
        ZeroTest { values, generic, states: model.state_symbols(), search_box, rng }
    }

    /// The parameter values in force, by symbol.
    pub fn values(&self) -> &[f64] {
        self.values
    }

    /// The verdict on `e`, which does not simplify to 0.
    pub fn verdict(&mut self, model: &Model, e: ExprId) -> Verdict {
        let exprs = &model.exprs;
        let terms: Vec<ExprId> = match exprs.node(e) {
            Node::Add(ts) => ts.to_vec(),
            _ => vec![e],
        };
        let program = Program::build(exprs, &terms);
        let generic = self.generic.clone();
        let in_force = self.sample(&program, self.values);
        if in_force == Sampled::Nonzero {
            return Verdict::Nonzero;
        }
        // Zero for generic values too, or not finite there either (a square root of a
        // negative number everywhere): zero as far as sampling can tell.
        if self.sample(&program, &generic) != Sampled::Nonzero {
            return Verdict::Zero;
        }
        let culprits = self.culprits(model, exprs, e, &program);
        Verdict::Degenerate { overflow: in_force == Sampled::NotFinite, culprits }
    }

    /// The parameters of `e` that, each set to its generic value alone, make it nonzero.
    fn culprits(&mut self, model: &Model, exprs: &Exprs, e: ExprId, program: &Program) -> Vec<usize> {
        let mut culprits = Vec::new();
        for (i, p) in model.params.iter().enumerate() {
            if !exprs.depends_on(e, p.symbol) {
                continue;
            }
            let mut values = self.values.to_vec();
            values[p.symbol.0 as usize] = self.generic[p.symbol.0 as usize];
            if self.sample(program, &values) == Sampled::Nonzero {
                culprits.push(i);
            }
        }
        culprits
    }

    /// The sum of `program`'s outputs at random states, with the other symbols at `values`.
    fn sample(&mut self, program: &Program, values: &[f64]) -> Sampled {
        let mut point = values.to_vec();
        let mut out = vec![0.0; program.outputs.len()];
        let mut temps = Vec::new();
        let mut finite = false;
        for _ in 0..POINTS {
            for (&s, &(lo, hi, _)) in self.states.iter().zip(self.search_box) {
                point[s.0 as usize] = lo + (hi - lo) * self.rng.next();
            }
            program.eval_into(&point, &mut temps, &mut out);
            let sum: f64 = out.iter().sum();
            let scale: f64 = out.iter().map(|v| v.abs()).sum();
            if !sum.is_finite() || !scale.is_finite() {
                continue;
            }
            finite = true;
            if sum.abs() > 1e-9 * scale.max(f64::MIN_POSITIVE) {
                return Sampled::Nonzero;
            }
        }
        if finite { Sampled::Zero } else { Sampled::NotFinite }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Sampled {
    Zero,
    Nonzero,
    NotFinite,
}
