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
mod program;
mod refactor;
mod simplify;
mod subst;
mod trig;

pub use cse::{Builder, Lowered};
pub use expr::{ExprId, Exprs, Func, Node, SymbolId};
pub use interp::Tape;
pub use number::Number;
pub use print::{Shared, format_decimal, format_number};
pub use program::{Op, Operand, OperationCounts, Program};
pub use refactor::refactor;
pub use simplify::{FUNCTION_RULES, FunctionRule, Symmetry};

#[cfg(test)]
mod tests;
