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
