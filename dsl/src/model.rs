//! The checked model: what a `.lie` file means, ready for analysis.
//!
//! Constants are folded to numbers, `let`s are inlined, and the dynamics are split into
//! `f` and `g` (x' = f(x) + sum_j g_j(x) u_j) as expressions in the shared arena. Symbols
//! are created parameters first, then states, then inputs, which is also the order they
//! print in within a product.

use crate::source::Span;
use crate::sym::{ExprId, Exprs, Number, SymbolId};
use crate::syntax::ast;

/// A checked model: its declarations, the dynamics split into `f` and `g`, its outputs
/// and its `controller` blocks, all in one expression arena.
#[derive(Debug)]
pub struct Model {
    /// The name on the `model` line.
    pub name: String,
    /// The title on the `model` line, if it has one.
    pub title: Option<String>,
    /// The arena every expression of the model (and of its analysis) is stored in.
    pub exprs: Exprs,
    /// The `param`s, in file order.
    pub params: Vec<Param>,
    /// The `const`s, each after the constants its value uses.
    pub consts: Vec<Const>,
    /// The states, in declaration order: the order of the state vector.
    pub states: Vec<Variable>,
    /// The inputs, in declaration order.
    pub inputs: Vec<Variable>,
    /// Exogenous signals (`disturbance d`): the plant sees them, controllers do not. The
    /// analysis takes them as zero.
    pub disturbances: Vec<Variable>,
    /// The `let`s.
    pub lets: Vec<Let>,
    /// The drift, one entry per state; it may mention the disturbances.
    pub f: Vec<ExprId>,
    /// The input vector fields: `g[j][i]` is input `j`'s entry for state `i`.
    pub g: Vec<Vec<ExprId>>,
    /// Where each state's equation was written (the `der` line, or the `f` vector element).
    pub equation_spans: Vec<Span>,
    /// The outputs, in file order.
    pub outputs: Vec<Output>,
    /// The `controller` blocks, in file order.
    pub controllers: Vec<Controller>,
    /// What a `lagrangian` block derived, for `liectl inspect --explain`.
    pub mechanics: Option<Mechanics>,
    /// The `operating` line, if the file has one (the zero-dynamics check linearizes
    /// there; without one, at the origin).
    pub operating: Option<OperatingPoint>,
}

/// The declared operating point: `operating theta1 = pi/2, theta2 = 0`.
#[derive(Clone, Debug)]
pub struct OperatingPoint {
    /// One value per state, in `state` order (0 where the line does not name it): each
    /// an expression of numbers and parameters, so `--param` moves the point with them.
    pub state: Vec<ExprId>,
    /// The whole line.
    pub span: Span,
    /// Whether the line ends with `trim`: the point is a guess, and the analysis takes
    /// the equilibrium nearest it ([`crate::trim`]).
    pub trim: bool,
}

/// The Euler-Lagrange equations of a `lagrangian` block, d/dt(dL/dq') - dL/dq = Q,
/// written M(q) q'' = b(q, q', u) and solved for the accelerations.
#[derive(Clone, Debug)]
pub struct Mechanics {
    /// The generalized coordinates, in `coords` order.
    pub coordinates: Vec<String>,
    /// L, kinetic minus potential energy.
    pub lagrangian: ExprId,
    /// The generalized force on each coordinate (0 where none is given).
    pub forces: Vec<ExprId>,
    /// M(q) = d^2 L / dq' dq'.
    pub mass_matrix: Vec<Vec<ExprId>>,
    /// The diagonal blocks M splits into (the coordinates its zero entries do not couple),
    /// each solved on its own.
    pub blocks: Vec<MassBlock>,
    /// det M(q), the product of the blocks' determinants, each expanded (for display).
    pub determinant: ExprId,
    /// Each equation's left side, M(q) q'' with q'' as symbols `q''` (for display only).
    pub lhs: Vec<ExprId>,
    /// Each equation's right side, b_i = Q_i + dL/dq_i - sum_j d^2 L/(dq_i' dq_j) q_j'.
    pub rhs: Vec<ExprId>,
    /// q'' = M(q)^-1 b, inputs included, as solved: (adj(M_B) b_B)_i * (det M_B)^-1 for
    /// coordinate i of block B (f and g take the split of this, expanded where cheaper).
    pub accelerations: Vec<ExprId>,
}

/// One diagonal block of the mass matrix: its coordinates (indices into `coordinates`,
/// ascending) and its determinant, the one node the block's accelerations divide by
/// (expanded where that is a single term, else as the cofactor expansion formed it).
#[derive(Clone, Debug)]
pub struct MassBlock {
    /// The block's coordinates.
    pub coordinates: Vec<usize>,
    /// The block's determinant.
    pub determinant: ExprId,
}

/// A `param`: a value fixed over a run, a symbol in the derivation.
#[derive(Clone, Debug)]
pub struct Param {
    /// Its name.
    pub name: String,
    /// Its symbol in the arena.
    pub symbol: SymbolId,
    /// The default value from the file (exact where the file's literal is).
    pub value: Number,
    /// Where its name is written.
    pub span: Span,
}

/// A `const`: a number folded into the expressions that use it (unless constants are kept
/// symbolic).
#[derive(Clone, Debug)]
pub struct Const {
    /// Its name.
    pub name: String,
    /// Its value, folded from numbers and earlier constants.
    pub value: Number,
    /// Where its name is written.
    pub span: Span,
    /// The symbol the model's expressions use for it when its constants are kept
    /// symbolic ([`crate::check::model_with`]); `None` when they hold its number.
    pub symbol: Option<SymbolId>,
}

/// A state or an input, with its declared interval (the actuator limits of an input,
/// the operating range of a state).
#[derive(Clone, Debug)]
pub struct Variable {
    /// Its name.
    pub name: String,
    /// Its symbol in the arena.
    pub symbol: SymbolId,
    /// The declared interval `(lower, upper)`, at the file's parameter values; `None` without
    /// one (and always for a disturbance).
    pub range: Option<(f64, f64)>,
    /// Where its name is declared.
    pub span: Span,
}

/// A `let`: a named expression, inlined wherever it is used.
#[derive(Clone, Debug)]
pub struct Let {
    /// Its name.
    pub name: String,
    /// The definition with every name in it resolved (lets inlined).
    pub value: ExprId,
    /// Where its name is written.
    pub span: Span,
}

/// An output y = h(x), a function of the state alone.
#[derive(Clone, Debug)]
pub struct Output {
    /// Its name.
    pub name: String,
    /// h(x), every name in it resolved, expanded where that is within the work budget.
    pub expr: ExprId,
    /// Where its name is written.
    pub span: Span,
}

/// A `controller` block as written; synthesis gives it meaning.
#[derive(Clone, Debug)]
pub struct Controller {
    /// The block's name (`controller NAME : kind`).
    pub name: ast::Ident,
    /// Its kind (`fl`, `sta` or `pid`).
    pub kind: ast::Ident,
    /// Its `key = value` settings, in order.
    pub entries: Vec<ast::Entry>,
    /// The whole block.
    pub span: Span,
}

impl Model {
    /// The states' symbols, in state order.
    pub fn state_symbols(&self) -> Vec<SymbolId> {
        self.states.iter().map(|s| s.symbol).collect()
    }

    /// The inputs' symbols, in input order.
    pub fn input_symbols(&self) -> Vec<SymbolId> {
        self.inputs.iter().map(|s| s.symbol).collect()
    }

    /// The disturbances' symbols, in declaration order.
    pub fn disturbance_symbols(&self) -> Vec<SymbolId> {
        self.disturbances.iter().map(|s| s.symbol).collect()
    }

    /// The parameter values from the file, indexed by symbol id (states and inputs 0).
    pub fn default_symbol_values(&self) -> Vec<f64> {
        let mut values = vec![0.0; self.exprs.symbol_count()];
        for p in &self.params {
            values[p.symbol.0 as usize] = p.value.to_f64();
        }
        for (symbol, value) in self.const_symbols() {
            values[symbol.0 as usize] = value.to_f64();
        }
        values
    }

    /// [`default_symbol_values`](Self::default_symbol_values) with `params` (name, value)
    /// overriding the file's; a name that is not a parameter is ignored.
    pub fn symbol_values_with(&self, params: &[(String, f64)]) -> Vec<f64> {
        let mut values = self.default_symbol_values();
        for (name, v) in params {
            if let Some(p) = self.param(name) {
                values[p.symbol.0 as usize] = *v;
            }
        }
        values
    }

    /// The constants kept as symbols, with their values (none unless the model was checked
    /// with them symbolic).
    pub fn const_symbols(&self) -> impl Iterator<Item = (SymbolId, Number)> + '_ {
        self.consts.iter().filter_map(|c| Some((c.symbol?, c.value)))
    }

    /// The symbols fixed over a run: the parameters and the constants kept as symbols.
    /// What depends on them alone is computed once, not at every step.
    pub fn fixed_symbols(&self) -> Vec<SymbolId> {
        self.params.iter().map(|p| p.symbol).chain(self.const_symbols().map(|(s, _)| s)).collect()
    }

    /// The parameter called `name`.
    pub fn param(&self, name: &str) -> Option<&Param> {
        self.params.iter().find(|p| p.name == name)
    }

    /// The index of the state called `name`.
    pub fn state_index(&self, name: &str) -> Option<usize> {
        self.states.iter().position(|s| s.name == name)
    }

    /// The operating point x0 for these symbol values (the parameters'), one entry per
    /// state: the `operating` line's, or the origin without one.
    pub fn operating_state(&self, values: &[f64]) -> Vec<f64> {
        match &self.operating {
            Some(point) => point.state.iter().map(|&e| self.exprs.eval_at(e, values)).collect(),
            None => vec![0.0; self.states.len()],
        }
    }
}

/// `rest + (g)*u` for printing x' = f + g u, with a leading minus of `g` written as a
/// subtraction (`rest - (N*kt/Jb)*V`) and a zero `rest` left out.
pub fn input_term(rest: &str, g: &str, u: &str) -> String {
    let (sign, magnitude) = match g.strip_prefix('-') {
        // `-a + b` is not the negation of `a + b`: only a single term loses its minus.
        Some(m) if !m.contains([' ']) => ("-", m),
        _ => ("+", g),
    };
    let term = if magnitude == "1" { u.to_string() } else { format!("({magnitude})*{u}") };
    match (rest, sign) {
        ("0", "+") => term,
        ("0", _) => format!("-{term}"),
        (_, sign) => format!("{rest} {sign} {term}"),
    }
}

#[cfg(test)]
mod tests {
    use super::input_term;

    #[test]
    fn input_terms_read_as_written_by_hand() {
        assert_eq!(input_term("a*x", "b/J", "V"), "a*x + (b/J)*V");
        assert_eq!(input_term("a*x", "-b/J", "V"), "a*x - (b/J)*V");
        assert_eq!(input_term("a*x", "-b + c", "V"), "a*x + (-b + c)*V");
        assert_eq!(input_term("0", "1", "u"), "u");
        assert_eq!(input_term("0", "-2", "u"), "-(2)*u");
    }
}
