//! Refactoring a finished program: the sums CSE left behind, factored again.
//!
//! Lowering factors each expression on its own, before CSE decides what is shared. What
//! it shares can leave sums of products that have a factor in common only as values: in
//! the two-link arm's law, `a*t + b*t + c*t` where `a`, `b` and `c` are each computed once
//! for another use, and `a + b + c` is itself a value the program has. This pass reads the
//! program back into expressions, cut at every value used more than once (an *atom*, a
//! stand-in symbol), so that each expression is one single-use region of the program;
//! factors each region's sums; and lowers everything again with one builder, which shares
//! what the regions now have in common (the `a + b + c` above). The caller keeps the result
//! only if it has fewer operations.

use super::cse::Builder;
use super::expr::{ExprId, Exprs, SymbolId};
use super::program::{Op, Operand, Program};

/// `program` refactored (see the module doc), and where each of its values is in the
/// result: `map[i]` for instruction `i` if it is still a value there (one read twice, or
/// an output), `None` if it was merged into the expression that read it. `varying` are
/// the symbols that change between evaluations, as for [`Builder::with_fixed`].
///
/// A region's products of sums are not multiplied out before factoring: on the gallery's
/// models that never gives fewer operations, and sometimes more.
pub fn refactor(exprs: &Exprs, program: &Program, varying: &[SymbolId]) -> (Program, Vec<Option<Operand>>) {
    // A fresh arena with the same symbols (the same ids): the program's values are all
    // it holds, which is far less than the model's arena with its derivations.
    let mut ex = Exprs::new();
    for i in 0..exprs.symbol_count() as u32 {
        ex.symbol(exprs.symbol_name(SymbolId(i)));
    }
    let n = program.instructions.len();
    let mut uses = vec![0usize; n];
    let temp = |o: Operand| match o {
        Operand::Temp(t) => Some(t as usize),
        _ => None,
    };
    for op in &program.instructions {
        for t in op.operands().into_iter().filter_map(temp) {
            uses[t] += 1;
        }
    }
    let mut must = vec![false; n];
    for t in program.outputs.iter().copied().filter_map(temp) {
        must[t] = true;
    }
    let fixed = program.invariant_instructions(|s| !varying.contains(&s));
    // value[i]: instruction i's value over the atoms (a single-use sum or product kept
    // as its list of terms or factors until its reader takes it, so that a chain of k
    // additions costs k, not k^2: each made node would copy the ones before); atom[i]:
    // its stand-in, if it is one.
    let mut value: Vec<Value> = Vec::with_capacity(n);
    let mut atom: Vec<Option<SymbolId>> = Vec::with_capacity(n);
    let mut atoms: Vec<(usize, SymbolId)> = Vec::new();
    for (i, op) in program.instructions.iter().enumerate() {
        let mut operand = |o: Operand, ex: &mut Exprs| match o {
            Operand::Const(c) => Value::Expr(ex.num(c)),
            Operand::Symbol(s) => Value::Expr(ex.sym(s)),
            Operand::Temp(t) => match atom[t as usize] {
                Some(a) => Value::Expr(ex.sym(a)),
                None => std::mem::replace(&mut value[t as usize], Value::Taken).shared(ex, &mut value[t as usize]),
            },
        };
        // The operands' values in order, a before b, as the match arms took them.
        let mut v: Vec<Value> = op.operands().into_iter().map(|o| operand(o, &mut ex)).collect();
        let mut take = |k: usize| std::mem::replace(&mut v[k], Value::Taken);
        let e = match *op {
            Op::Add(..) => Value::Sum([take(0).terms(&mut ex), take(1).terms(&mut ex)].concat()),
            Op::Sub(..) => {
                let mut terms = take(0).terms(&mut ex);
                terms.extend(take(1).terms(&mut ex).into_iter().map(|t| ex.neg(t)));
                Value::Sum(terms)
            }
            Op::Mul(..) => product([take(0).factors(&mut ex), take(1).factors(&mut ex)].concat(), &mut ex),
            Op::Div(..) => {
                let mut factors = take(0).factors(&mut ex);
                let d = take(1).expr(&mut ex);
                let m = ex.num(super::Number::MINUS_ONE);
                factors.push(ex.pow(d, m));
                product(factors, &mut ex)
            }
            Op::Neg(_) => match take(0) {
                Value::Sum(terms) => Value::Sum(terms.into_iter().map(|t| ex.neg(t)).collect()),
                other => {
                    let m = ex.num(super::Number::MINUS_ONE);
                    product([vec![m], other.factors(&mut ex)].concat(), &mut ex)
                }
            },
            Op::Sqrt(_) => {
                let a = take(0).expr(&mut ex);
                Value::Expr(ex.sqrt(a))
            }
            Op::Powf(..) => {
                let (a, b) = (take(0).expr(&mut ex), take(1).expr(&mut ex));
                Value::Expr(ex.pow(a, b))
            }
            Op::Call(f, _) => {
                let a = take(0).expr(&mut ex);
                Value::Expr(ex.call(f, a))
            }
        };
        // A value read twice is an atom, and so is an output.
        // Parameter-only values read twice stay expressions: the builder groups them
        // again, and they are computed once either way.
        if (uses[i] > 1 && !fixed[i]) || must[i] {
            let s = ex.symbol(&format!("$atom{i}"));
            atom.push(Some(s));
            atoms.push((i, s));
            value.push(Value::Expr(e.expr(&mut ex)));
        } else {
            atom.push(None);
            // Read more than once (a parameter-only value): made now, and shared.
            value.push(if uses[i] > 1 { Value::Expr(e.expr(&mut ex)) } else { e });
        }
    }
    let expr: Vec<ExprId> = atoms.iter().map(|&(i, _)| value[i].clone().expr(&mut ex)).collect();
    // Each atom's region, factored, and lowered with the atoms before it bound to theirs.
    let mut memo = rustc_hash::FxHashMap::default();
    let defs: Vec<ExprId> = expr.iter().map(|&e| ex.factor_shared(e, &mut memo)).collect();
    let stand_ins: Vec<ExprId> = atoms.iter().map(|&(_, s)| ex.sym(s)).collect();
    let mut all_varying = varying.to_vec();
    all_varying.extend(atoms.iter().filter(|&&(i, _)| !fixed[i]).map(|&(_, s)| s));
    let mut b = Builder::with_fixed(&ex, all_varying);
    let mut map: Vec<Option<Operand>> = vec![None; n];
    for ((&(i, _), &def), &stand_in) in atoms.iter().zip(&defs).zip(&stand_ins) {
        let o = b.lower(def);
        b.bind(stand_in, o);
        map[i] = Some(o);
    }
    let outputs: Vec<Operand> = program
        .outputs
        .iter()
        .map(|&o| match temp(o) {
            Some(t) => map[t].expect("every output is an atom"),
            None => o,
        })
        .collect();
    (b.finish(outputs), map)
}

/// A product pending as its factors, or made now where making it distributes a number over
/// a single sum (`2*(a + b)` is `2*a + 2*b`): the instruction-by-instruction reading made
/// every intermediate value, so its later factors multiply the distributed sum.
fn product(factors: Vec<ExprId>, ex: &mut Exprs) -> Value {
    let mut others = factors.iter().filter(|&&f| ex.as_number(f).is_none());
    let distributes = factors.len() > 1
        && matches!((others.next(), others.next()), (Some(&f), None) if matches!(ex.node(f), super::Node::Add(_)));
    if distributes { Value::Expr(ex.mul(&factors)) } else { Value::Product(factors) }
}

/// An instruction's value while the program is read back: a node, or a sum or product
/// not yet made (its one reader extends or makes it).
#[derive(Clone, Debug)]
enum Value {
    Expr(ExprId),
    Sum(Vec<ExprId>),
    Product(Vec<ExprId>),
    /// Moved to its reader.
    Taken,
}

impl Value {
    /// The node (made now if pending).
    fn expr(self, ex: &mut Exprs) -> ExprId {
        match self {
            Value::Expr(e) => e,
            Value::Sum(terms) => ex.add(&terms),
            Value::Product(factors) => ex.mul(&factors),
            Value::Taken => unreachable!("a single-use value is read once"),
        }
    }

    /// As terms of a sum.
    fn terms(self, ex: &mut Exprs) -> Vec<ExprId> {
        match self {
            Value::Sum(terms) => terms,
            other => vec![other.expr(ex)],
        }
    }

    /// As factors of a product.
    fn factors(self, ex: &mut Exprs) -> Vec<ExprId> {
        match self {
            Value::Product(factors) => factors,
            other => vec![other.expr(ex)],
        }
    }

    /// This value for a reader: a node stays in `slot` too (it may be read again), a
    /// pending list moves to the one reader.
    fn shared(self, _ex: &mut Exprs, slot: &mut Value) -> Value {
        if let Value::Expr(e) = self {
            *slot = Value::Expr(e);
        }
        self
    }
}
