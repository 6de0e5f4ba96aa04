//! `abs` and `sign`: their identities, their derivatives against central differences away
//! from the kink, and the warning where a relative degree passes through one.

mod common;

use common::Rng;
use liectl_dsl::check::parse_expression;
use liectl_dsl::source::SourceFile;
use liectl_dsl::sym::Exprs;

fn arena() -> Exprs {
    let mut ex = Exprs::new();
    for n in ["x", "y"] {
        ex.symbol(n);
    }
    ex
}

#[test]
fn identities_and_exact_values() {
    let mut ex = arena();
    for (input, expected) in [
        ("abs(-3/2)", "1.5"),
        ("abs(0)", "0"),
        ("sign(-2)", "-1"),
        ("sign(0)", "0"),
        ("sign(5/7)", "1"),
        ("abs(-x)", "abs(x)"),
        ("sign(-x)", "-sign(x)"),
        ("abs(abs(x - y))", "abs(x - y)"),
    ] {
        let e = parse_expression(&mut ex, input).unwrap();
        assert_eq!(ex.print(e), expected, "{input}");
    }
    // Evaluated as the runtime's math::abs and math::sign: sign(±0) is ±0, sign(NaN) NaN.
    let e = parse_expression(&mut ex, "sign(x)").unwrap();
    let x = ex.lookup_symbol("x").unwrap();
    let at = |ex: &Exprs, v: f64| {
        let mut values = vec![0.0; 2];
        values[x.0 as usize] = v;
        ex.eval_at(e, &values)
    };
    assert_eq!((at(&ex, -3.0), at(&ex, 2.0), at(&ex, 0.0)), (-1.0, 1.0, 0.0));
    assert!(at(&ex, f64::NAN).is_nan());
}

#[test]
fn derivatives_match_central_differences_away_from_the_kinks() {
    let mut ex = arena();
    let (x, y) = (ex.lookup_symbol("x").unwrap(), ex.lookup_symbol("y").unwrap());
    let e = parse_expression(&mut ex, "abs(x^2 - y)*sin(x) + sign(x - 2*y)*y^3 + x*abs(sin(y))").unwrap();
    let (dx, dy) = (ex.diff(e, x), ex.diff(e, y));
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut uniform = || rng.uniform(-2.0, 2.0);
    let mut checked = 0;
    while checked < 200 {
        let (px, py) = (uniform(), uniform());
        // Away from x^2 = y, x = 2 y and sin(y) = 0, where the kinks are.
        if (px * px - py).abs() < 0.05 || (px - 2.0 * py).abs() < 0.05 || py.sin().abs() < 0.05 {
            continue;
        }
        let h = 1e-5;
        let f = |a: f64, b: f64| {
            let mut values = vec![0.0; 2];
            values[x.0 as usize] = a;
            values[y.0 as usize] = b;
            ex.eval_at(e, &values)
        };
        let mut values = vec![0.0; 2];
        values[x.0 as usize] = px;
        values[y.0 as usize] = py;
        let (nx, ny) = ((f(px + h, py) - f(px - h, py)) / (2.0 * h), (f(px, py + h) - f(px, py - h)) / (2.0 * h));
        let (sx, sy) = (ex.eval_at(dx, &values), ex.eval_at(dy, &values));
        assert!((nx - sx).abs() <= 1e-6 * (1.0 + sx.abs()), "d/dx at ({px}, {py}): {sx} against {nx}");
        assert!((ny - sy).abs() <= 1e-6 * (1.0 + sy.abs()), "d/dy at ({px}, {py}): {sy} against {ny}");
        checked += 1;
    }
}

fn warnings(text: &str) -> Vec<String> {
    let file = SourceFile::new("m.lie", text.to_string());
    let analyzed = liectl_dsl::analyze(&file, &Default::default()).expect("the model checks");
    analyzed.diagnostics.warnings().map(|d| d.message.clone()).collect()
}

#[test]
fn a_relative_degree_through_a_kink_is_a_warning() {
    let through = warnings(
        "model k\nstate x1, x2\ninput u\nder(x1) = x2 + abs(x1)\nder(x2) = u\noutput y = x1\n\
         controller fl : fl { poly = (s + 5)^2 }\n",
    );
    assert_eq!(
        through,
        [
            "the relative degree of `y` passes through a kink: L_f^2 y differentiates `abs` where it has no derivative, at `x1` = 0"
        ]
    );
    // Friction that enters L_f^r h as written is differentiated nowhere: no warning.
    let coulomb = warnings(
        "model c\nparam c = 0.4\nstate x, v\ninput F\nder(x) = v\nder(v) = F - c*sign(v) - v*abs(v)\n\
         output y = x\ncontroller fl : fl { poly = (s + 5)^2 }\n",
    );
    assert!(coulomb.is_empty(), "{coulomb:?}");
}

#[test]
fn an_unknown_function_is_told_the_functions() {
    let file =
        SourceFile::new("m.lie", "model k\nstate x\ninput u\nder(x) = u - signum(x)\noutput y = x\n".to_string());
    let diags = liectl_dsl::analyze(&file, &Default::default()).expect_err("an unknown function");
    let notes: Vec<String> = diags.iter().flat_map(|d| d.notes.clone()).collect();
    assert!(notes.iter().any(|n| n.contains("`abs`, `sign`")), "{notes:?}");
}
