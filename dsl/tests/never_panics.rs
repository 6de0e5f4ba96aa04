//! The front end never panics, whatever it is given: arbitrary bytes, arbitrary
//! model-like token soup, and mutations of the real example models.

mod common;

use liectl_dsl::source::SourceFile;
use liectl_dsl::{analyze, lie::Options};
use proptest::prelude::*;

fn run(text: &str) {
    let file = SourceFile::new("fuzz.lie", text);
    // Both outcomes are fine; a panic fails the property.
    let result = analyze(&file, &Options::default());
    if let Err(diags) = &result {
        // An error result always carries an error, and renders.
        assert!(diags.has_errors());
        let _ = liectl_dsl::diag::render_plain(&file, diags.iter());
    }
}

/// Pieces of the language, so that generated inputs get past the lexer and deep into
/// the parser and the checks.
const WORDS: &[&str] = &[
    "model m",
    "param",
    "const",
    "state",
    "input",
    "let",
    "der",
    "output",
    "controller",
    "f",
    "g",
    "g1",
    "x",
    "v",
    "u",
    "k",
    "y",
    "in",
    "true",
    "pi",
    "sin",
    "cos",
    "sqrt",
    "ln",
    "exp",
    "atan",
    "=",
    "(",
    ")",
    "[",
    "]",
    "{",
    "}",
    ",",
    ";",
    ":",
    ".",
    "+",
    "-",
    "*",
    "/",
    "^",
    "'",
    "0",
    "1",
    "2.5",
    "1e-3",
    "3i",
    "\"t\"",
    "\n",
    "\n",
    " ",
    "//c\n",
    "/*",
    "*/",
    "0/0",
    "1e308",
    "x^x^x",
];

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        run(&String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn token_soup(words in proptest::collection::vec(proptest::sample::select(WORDS), 0..120)) {
        run(&words.join(" "));
    }

    #[test]
    fn mutated_examples(index in 0usize..64, cut in 0usize..4000, insert in proptest::sample::select(WORDS)) {
        // The two-link arm is the engine's stress case (seconds per analysis in a debug
        // build), in both its forms; examples.rs covers them, a thousand mutations of them
        // would take minutes.
        let files: Vec<_> = common::example_files()
            .into_iter()
            .filter(|p| !p.ends_with("two_link_flexible_arm.lie") && !p.ends_with("two_link_flexible_arm_el.lie"))
            .collect();
        let text = std::fs::read_to_string(&files[index % files.len()]).unwrap();
        let mut at = cut % (text.len() + 1);
        while !text.is_char_boundary(at) {
            at -= 1;
        }
        run(&format!("{}{insert}{}", &text[..at], &text[at..]));
    }
}

#[test]
fn deep_nesting_and_long_chains() {
    run(&format!("model m\nstate x\ninput u\nder(x) = {}x{} + u\noutput y = x", "(".repeat(5000), ")".repeat(5000)));
    run(&format!("model m\nstate x\ninput u\nder(x) = {}x + u\noutput y = x", "-".repeat(5000)));
    run(&format!("model m\nstate x\ninput u\nder(x) = x{} + u\noutput y = x", "^x".repeat(5000)));
    run(&format!("model m\nstate x\ninput u\nder(x) = {}u\noutput y = x", "x + ".repeat(20000)));
    run(&format!("model m\nstate x\ninput u\nder(x) = {}u\noutput y = x", "x * ".repeat(20000)));
    let lets: String = (0..3000).map(|i| format!("let a{i} = a{} + 1\n", i + 1)).collect();
    run(&format!("model m\nstate x\ninput u\n{lets}let a3000 = x\nder(x) = a0 + u\noutput y = x"));
    // Nesting built through `let`s is not bounded by the parser's depth limit.
    let lets: String = (0..3000).map(|i| format!("let a{i} = sin(a{} + x)\n", i + 1)).collect();
    run(&format!("model m\nstate x\ninput u\n{lets}let a3000 = x\nder(x) = a0 + u\noutput y = x"));
    // No depth limit: every pass visits the graph children first, without recursion (or,
    // lowering to code, in stages), so a chain 5000 levels deep is differentiated,
    // compiled and printed.
    let lets: String = (0..5000).map(|i| format!("let a{i} = sin(a{} + x)\n", i + 1)).collect();
    let text = format!(
        "model m\nstate x, v\ninput u\n{lets}let a5000 = x\nder(x) = a0 + v\nder(v) = u\noutput y = x\ncontroller fl : fl {{ poly = (s + 1)^2 }}"
    );
    let file = SourceFile::new("deep.lie", text);
    let compiled = liectl_dsl::compile(&file, &Options::default()).expect("a model 10,000 levels deep is accepted");
    assert_eq!(compiled.analyzed.analysis.relative_degree, [2]);
    let code = liectl_dsl::emit::file(&compiled, "deep.lie", None).expect("valid Rust");
    // Linear in the depth: each level is a few statements and its formulas once.
    assert!(code.len() < 10_000_000, "{} bytes", code.len());
}
