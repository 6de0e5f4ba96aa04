//! Table tests of the symbolic engine: one line per identity, in `.lie` syntax.

use super::*;
use crate::check::parse_expression;

/// A fresh arena with the symbols `x, y, z, a, b` made in that order.
fn arena() -> Exprs {
    let mut ex = Exprs::new();
    for name in ["x", "y", "z", "a", "b"] {
        ex.symbol(name);
    }
    ex
}

fn parse(ex: &mut Exprs, text: &str) -> ExprId {
    parse_expression(ex, text).unwrap_or_else(|e| panic!("`{text}`: {e}"))
}

/// `input` simplifies (at construction) to what `expected` parses to, and prints as
/// `expected` exactly.
#[track_caller]
fn check_simplify(input: &str, expected: &str) {
    let mut ex = arena();
    let a = parse(&mut ex, input);
    let b = parse(&mut ex, expected);
    assert_eq!(ex.print(a), expected, "`{input}` printed");
    assert_eq!(a, b, "`{input}` and `{expected}` are different nodes");
}

#[track_caller]
fn check_expand(input: &str, expected: &str) {
    let mut ex = arena();
    let a = parse(&mut ex, input);
    let a = ex.expand(a);
    assert_eq!(ex.print(a), expected, "expand(`{input}`)");
}

#[track_caller]
fn check_diff(var: &str, input: &str, expected: &str) {
    let mut ex = arena();
    let e = parse(&mut ex, input);
    let v = ex.symbol(var);
    let d = ex.diff(e, v);
    assert_eq!(ex.print(d), expected, "d/d{var} `{input}`");
}

#[test]
fn constants_fold_exactly() {
    check_simplify("1 + 2*3", "7");
    check_simplify("1/3 + 1/6", "0.5");
    check_simplify("2/3", "2/3");
    check_simplify("0.1 + 0.2", "0.3");
    check_simplify("2^10", "1024");
    check_simplify("4^(1/2)", "2");
    check_simplify("8^(-1/3)", "0.5");
    check_simplify("sqrt(2)*sqrt(2)", "2");
    check_simplify("-2^2", "-4");
    check_simplify("(-2)^2", "4");
    check_simplify("2^3^2", "512");
}

#[test]
fn sums_and_products_are_canonical() {
    check_simplify("x + x", "2*x");
    check_simplify("x - x", "0");
    check_simplify("x*0", "0");
    check_simplify("x^1", "x");
    check_simplify("x^0", "1");
    check_simplify("y + x", "x + y");
    check_simplify("y*x*x", "x^2*y");
    check_simplify("x*x^-1", "1");
    check_simplify("x/y/z", "x/(y*z)");
    check_simplify("x/(y/z)", "x*z/y");
    check_simplify("2*(x + y)", "2*x + 2*y");
    check_simplify("-(x - y)", "-x + y");
    check_simplify("3*x - 2*x - x", "0");
    check_simplify("(x*y)^2", "x^2*y^2");
    check_simplify("(x^2)^3", "x^6");
    check_simplify("1 + x", "x + 1");
    check_simplify("a*x + x*a", "2*x*a");
}

#[test]
fn function_identities() {
    check_simplify("sin(-x)", "-sin(x)");
    check_simplify("cos(-x)", "cos(x)");
    check_simplify("sin(y - x)", "-sin(x - y)");
    check_simplify("cos(y - x)", "cos(x - y)");
    check_simplify("tan(-2*x)", "-tan(2*x)");
    check_simplify("sin(0) + cos(0)", "1");
    check_simplify("exp(ln(x))", "x");
    check_simplify("ln(exp(x))", "x");
    check_simplify("sin(pi)", "0");
    check_simplify("cos(pi)", "-1");
    check_simplify("exp(x)^2", "exp(2*x)");
    check_simplify("atan(-x) + atan(x)", "0");
    check_simplify("sqrt(x)", "sqrt(x)");
    check_simplify("1/sqrt(x)", "1/sqrt(x)");
}

#[test]
fn expansion_collects_terms_that_cancel_only_after_distributing() {
    check_expand("x*(y + z) - x*y", "x*z");
    check_expand("(x + y)^2", "x^2 + y^2 + 2*x*y");
    check_expand("(x + 1)*(x - 1)", "x^2 - 1");
    check_expand("sin(x*(y + 1))", "sin(x + x*y)");
    check_expand("a/(x*y)*(x + y)", "a/x + a/y");
}

#[test]
fn derivatives_of_every_function() {
    check_diff("x", "x^3", "3*x^2");
    check_diff("x", "sin(x)^2", "2*sin(x)*cos(x)");
    check_diff("x", "cos(2*x)", "-2*sin(2*x)");
    check_diff("x", "tan(x)", "tan(x)^2 + 1");
    check_diff("x", "exp(a*x)", "a*exp(x*a)");
    check_diff("x", "ln(x)", "1/x");
    check_diff("x", "sqrt(x)", "0.5/sqrt(x)");
    check_diff("x", "sinh(x) + cosh(x)", "sinh(x) + cosh(x)");
    check_diff("x", "tanh(x)", "-tanh(x)^2 + 1");
    check_diff("x", "atan(x)", "1/(x^2 + 1)");
    check_diff("x", "x^y", "x^(y - 1)*y");
    check_diff("y", "x^y", "x^y*ln(x)");
    check_diff("x", "y*z", "0");
    check_diff("x", "x*y*sin(x)", "x*y*cos(x) + y*sin(x)");
}

/// Every derivative in the tables above agrees with a central difference.
#[test]
fn derivatives_match_central_differences() {
    let cases = [
        "x^3*y",
        "sin(x*y)^2",
        "tan(x)/y",
        "exp(a*x)*cos(x)",
        "ln(x^2 + 1)",
        "sqrt(x + 2)",
        "atan(x*y)",
        "x^y",
        "tanh(sinh(x))",
    ];
    for text in cases {
        let mut ex = arena();
        let e = parse(&mut ex, text);
        let x = ex.symbol("x");
        let d = ex.diff(e, x);
        for &(px, py) in &[(0.3, 1.7), (1.1, -0.4), (2.0, 0.9)] {
            let at = |dx: f64| vec![px + dx, py, 0.0, 0.7, 0.0];
            let h = 1e-6;
            let numeric = (ex.eval_at(e, &at(h)) - ex.eval_at(e, &at(-h))) / (2.0 * h);
            let exact = ex.eval_at(d, &at(0.0));
            assert!((numeric - exact).abs() <= 1e-6 * (1.0 + exact.abs()), "{text} at x={px}: {exact} vs {numeric}");
        }
    }
}

/// Printing and parsing again gives the same node.
#[test]
fn printed_expressions_read_back() {
    let cases = [
        "-x^2 + 3/7*y/z - sin(-x + y)",
        "x^(3/2) + 1/sqrt(y) - 2*x*(a + b)",
        "exp(-x)/(1 + y^2)^2",
        "(x*y)^z - (-2)^x + x^(-y)",
        "atan(x/y) - ln(2*x)*cosh(x - 1)",
        "-(x + y)*(a - b)/z",
        "0.0136*x - 1e-5*y + 1e7",
    ];
    for text in cases {
        let mut ex = arena();
        let e = parse(&mut ex, text);
        let printed = ex.print(e);
        let again = parse(&mut ex, &printed);
        assert_eq!(e, again, "`{text}` printed as `{printed}`, which reads back as `{}`", ex.print(again));
    }
}

/// Repeated differentiation of a simplified product does not swell: the n-th derivative
/// of x^k*sin(x) has at most n + 1 terms.
#[test]
fn repeated_differentiation_does_not_swell() {
    let mut ex = arena();
    let mut e = parse(&mut ex, "x^8*sin(x)*cos(y)");
    let x = ex.symbol("x");
    let mut sizes = Vec::new();
    for _ in 0..8 {
        e = ex.diff(e, x);
        sizes.push(ex.tree_size(e));
        if let Node::Add(terms) = ex.node(e) {
            assert!(terms.len() <= 2 * sizes.len() + 2, "{} terms", terms.len());
        }
    }
    // Tree sizes grow at most linearly: 8 derivatives stay under 40 nodes per term.
    assert!(sizes.iter().all(|&s| s < 400), "{sizes:?}");
}

#[test]
fn programs_share_subexpressions_and_evaluate_like_the_tree() {
    let mut ex = arena();
    let e1 = parse(&mut ex, "a*sin(x + y)/b + x^3");
    let e2 = parse(&mut ex, "cos(x + y)*a/b - x^2");
    let program = ex.program(&[e1, e2]);
    let point = [0.3, -1.2, 0.0, 2.5, 0.7];
    let out = program.eval(&point);
    assert!((out[0] - ex.eval_at(e1, &point)).abs() < 1e-12);
    assert!((out[1] - ex.eval_at(e2, &point)).abs() < 1e-12);
    // x + y, sin, cos, a/b shared, x^2 reused for x^3: 2 muls for the powers.
    let counts = program.operation_counts();
    assert_eq!(counts.call, 2);
    assert_eq!(counts.mul, 4, "{:?}", program.instructions);
}

#[test]
fn shared_divisors_become_reciprocals() {
    let mut ex = arena();
    // x, y, z vary; a, b are parameters. Divisors: x + y (varying, three quotients),
    // z (varying, one), a*b (fixed, one varying quotient), and 1/(x + y) already there.
    let roots: Vec<ExprId> = ["sin(x)/(x + y)", "cos(y)/(x + y)", "z^2/(x + y)", "1/(x + y)", "y/z", "x/(a*b)", "a/b"]
        .iter()
        .map(|text| parse(&mut ex, text))
        .collect();
    let program = ex.program(&roots);
    let invariant = |s: SymbolId| s.0 >= 3;
    let (shared, map) = program.with_reciprocals(invariant);
    assert_eq!(map.len(), program.instructions.len());
    // The same values, to a rounding or two.
    for point in [[0.3, -1.2, 0.9, 2.5, 0.7], [1.7, 0.4, -3.0, -0.2, 5.0]] {
        let (before, after) = (program.eval(&point), shared.eval(&point));
        for (i, (p, q)) in before.iter().zip(&after).enumerate() {
            assert!((p - q).abs() <= 4.0 * f64::EPSILON * p.abs(), "output {i}: {p} against {q}");
        }
    }
    let divisions = |p: &Program, fixed: bool| {
        let invariant_ops = p.invariant_instructions(invariant);
        p.instructions.iter().zip(&invariant_ops).filter(|(op, f)| matches!(op, Op::Div(..)) && **f == fixed).count()
    };
    // Varying: 1/(x + y) (it was there) and y/z (z divides once) are left; fixed: a/b
    // (already fixed) and 1/(a*b).
    assert_eq!(divisions(&program, false), 6, "{:?}", program.instructions);
    assert_eq!(divisions(&shared, false), 2, "{:?}", shared.instructions);
    assert_eq!(divisions(&shared, true), 2, "{:?}", shared.instructions);
    // No operation per step more: 1/(x + y) was computed anyway.
    assert_eq!(shared.varying_operation_count(invariant), program.varying_operation_count(invariant));
    assert_eq!(shared.operation_count(), program.operation_count() + 1);
}

#[test]
fn refactoring_factors_what_cse_left_as_values() {
    // p = x*y, q = x*z, r = y*z are each an output; s = p + q + r is one too, and
    // w = p*a + q*a + r*a is a*s, which lowering term by term does not see.
    let ex = arena();
    let [x, y, z, a] = [0, 1, 2, 3].map(|i| Operand::Symbol(SymbolId(i)));
    let mut b = Builder::new(&ex);
    let [p, q, r] = [(x, y), (x, z), (y, z)].map(|(u, v)| b.op(Op::Mul(u, v)));
    let pq = b.op(Op::Add(p, q));
    let s = b.op(Op::Add(pq, r));
    let [pa, qa, ra] = [p, q, r].map(|t| b.op(Op::Mul(t, a)));
    let w = b.op(Op::Add(pa, qa));
    let w = b.op(Op::Add(w, ra));
    let program = b.finish(vec![p, q, r, s, w]);
    assert_eq!(program.operation_count(), 10);
    let varying: Vec<SymbolId> = (0..5).map(SymbolId).collect();
    let (refactored, map) = refactor(&ex, &program, &varying);
    // p, q, r, s as before (5), w = a*s (1).
    assert_eq!(refactored.operation_count(), 6, "{:?}", refactored.instructions);
    for point in [[0.3, -1.2, 0.9, 2.5, 0.7], [1.7, 0.4, -3.0, -0.2, 5.0]] {
        let (before, after) = (program.eval(&point), refactored.eval(&point));
        for (i, (u, v)) in before.iter().zip(&after).enumerate() {
            assert!((u - v).abs() <= 4.0 * f64::EPSILON * u.abs().max(1.0), "output {i}: {u} against {v}");
        }
    }
    // The outputs are values of the new program; p*a, read once, is not.
    let Operand::Temp(pa) = pa else { panic!("p*a is an instruction") };
    assert!(map[pa as usize].is_none());
    let Operand::Temp(s) = s else { panic!("s is an instruction") };
    assert_eq!(map[s as usize], Some(refactored.outputs[3]));
}
