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

use super::cse::{Builder, Op, Operand, Program};
use super::expr::{ExprId, Exprs, SymbolId};

/// `program` refactored (see the module doc), and where each of its values is in the
/// result: `map[i]` for instruction `i` if it is still a value there (one read twice, or
/// an output), `None` if it was merged into the expression that read it. `varying` are
/// the symbols that change between evaluations, as for [`Builder::with_fixed`].
///
/// Multiplying a region's products of sums out before factoring was tried too: on the
/// gallery's models it never gave fewer operations, and sometimes more.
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
    // expr[i]: instruction i's value over the atoms; atom[i]: its stand-in, if it is one.
    let mut expr: Vec<ExprId> = Vec::with_capacity(n);
    let mut atom: Vec<Option<SymbolId>> = Vec::with_capacity(n);
    let mut atoms: Vec<(usize, SymbolId)> = Vec::new();
    for (i, op) in program.instructions.iter().enumerate() {
        let value = |o: Operand, ex: &mut Exprs| match o {
            Operand::Const(c) => ex.num(c),
            Operand::Symbol(s) => ex.sym(s),
            Operand::Temp(t) => match atom[t as usize] {
                Some(a) => ex.sym(a),
                None => expr[t as usize],
            },
        };
        // The operands' values in order, a before b, as the match arms took them.
        let v: Vec<ExprId> = op.operands().into_iter().map(|o| value(o, &mut ex)).collect();
        let e = match *op {
            Op::Add(..) => ex.add2(v[0], v[1]),
            Op::Sub(..) => ex.sub(v[0], v[1]),
            Op::Mul(..) => ex.mul2(v[0], v[1]),
            Op::Div(..) => ex.div(v[0], v[1]),
            Op::Neg(_) => ex.neg(v[0]),
            Op::Sqrt(_) => ex.sqrt(v[0]),
            Op::Powf(..) => ex.pow(v[0], v[1]),
            Op::Call(f, _) => ex.call(f, v[0]),
        };
        expr.push(e);
        // A value read twice is an atom, and so is an output.
        // Parameter-only values read twice stay expressions: the builder groups them
        // again, and they are computed once either way.
        if (uses[i] > 1 && !fixed[i]) || must[i] {
            let s = ex.symbol(&format!("$atom{i}"));
            atom.push(Some(s));
            atoms.push((i, s));
        } else {
            atom.push(None);
        }
    }
    // Each atom's region, factored, and lowered with the atoms before it bound to theirs.
    let mut memo = rustc_hash::FxHashMap::default();
    let defs: Vec<ExprId> = atoms.iter().map(|&(i, _)| ex.factor_shared(expr[i], &mut memo)).collect();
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
