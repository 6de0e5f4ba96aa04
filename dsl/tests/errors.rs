//! The error messages of bad models, as plain-text snapshots: one per file in
//! `tests/bad/`, rendered as a user sees them (file:line:column, the source line, a
//! caret, what was expected, help).

mod common;

use liectl_dsl::diag::render_plain;
use liectl_dsl::source::SourceFile;
use liectl_dsl::{compile, lie::Options};

#[test]
fn bad_models() {
    insta::glob!("bad/*.lie", |path| {
        let text = std::fs::read_to_string(path).unwrap();
        let file = SourceFile::new(format!("bad/{}", path.file_name().unwrap().to_string_lossy()), text);
        let diags = match compile(&file, &Options::default()) {
            Ok(c) => panic!("{} should not compile cleanly (warnings: {:?})", file.name, c.analyzed.diagnostics),
            Err(d) => d,
        };
        assert!(diags.has_errors(), "{}: no error reported", file.name);
        insta::assert_snapshot!(render_plain(&file, diags.iter()));
    });
}

#[test]
fn a_derivation_past_the_node_budget_is_refused_at_its_output() {
    // Sixteen states, each derivative of y a product of calls of the next: L_f^k y grows
    // by a factor with every k. With a small budget, the same refusal as at the default.
    let mut text = String::from("model grow\nstate x1");
    for i in 2..=16 {
        text += &format!(", x{i}");
    }
    text += "\ninput u\n";
    for i in 1..16 {
        text += &format!("der(x{i}) = sin(x{n}*x{i})*cos(x{i} + x{n})*exp(x{i}*x{n}) + x{n}\n", n = i + 1);
    }
    text += "der(x16) = u\noutput y = x1\n";
    let file = SourceFile::new("grow.lie", text);
    let options = Options { node_budget: 5_000, ..Options::default() };
    let diags = compile(&file, &options).map(|_| ()).expect_err("refused");
    let rendered = render_plain(&file, diags.iter());
    assert!(rendered.contains("error: the derivatives of `y` grew past 5000 expression nodes at L_f^"), "{rendered}");
    assert!(rendered.contains("grow.lie:20:8"), "{rendered}");
}
