//! The symbolic engine: a hash-consed expression DAG in canonical form, with
//! differentiation, substitution, evaluation, printing and CSE into straight-line code.
//!
//! Passes, in the order the pipeline uses them: build (`simplify`, the only way nodes are
//! made), `expand`, `diff`, `substitute`, `print` / `eval`, and `cse` (lowering to a
//! [`Program`]).

pub mod cost;
mod cse;
mod diff;
mod eval;
mod expr;
mod factor;
mod interp;
mod number;
mod print;
mod refactor;
mod simplify;
mod subst;

pub use cse::{Builder, Op, Operand, OperationCounts, Program};
pub use expr::{ExprId, Exprs, Func, Node, SymbolId};
pub use interp::Tape;
pub use number::Number;
pub use print::{Shared, format_number};
pub use refactor::refactor;
pub use simplify::{FUNCTION_RULES, FunctionRule, Symmetry};

/// The deepest expression the checker accepts. The passes are recursive; beyond this a
/// model (a chain of `let`s each wrapping the last in a function, say) could exhaust the
/// stack. Real models are a few dozen levels deep.
pub const MAX_DEPTH: u32 = 400;

#[cfg(test)]
mod tests;
