//! How long the front end takes on each example: parse, check, and the whole analysis
//! (Lie derivatives, relative degree, singularity search).
//!
//! `cargo bench -p liectl-dsl --bench analyze`

use liectl_dsl::source::SourceFile;
use liectl_dsl::{analyze, lie::Options};

fn main() {
    divan::main();
}

const EXAMPLES: &[&str] =
    &["flexible_joint", "flexible_joint_collocated", "spong_flexible_joint", "dc_motor_flexible_shaft", "maglev"];

fn load(name: &str) -> SourceFile {
    let path = format!("{}/../examples/{name}.lie", env!("CARGO_MANIFEST_DIR"));
    SourceFile::new(name, std::fs::read_to_string(path).expect("example exists"))
}

#[divan::bench(args = EXAMPLES)]
fn full_analysis(bencher: divan::Bencher, name: &str) {
    let file = load(name);
    bencher.bench(|| analyze(divan::black_box(&file), &Options::default()).expect("valid"));
}

#[divan::bench(args = EXAMPLES)]
fn parse_only(bencher: divan::Bencher, name: &str) {
    let file = load(name);
    bencher.bench(|| {
        let mut diags = liectl_dsl::diag::Diagnostics::default();
        liectl_dsl::syntax::parse(divan::black_box(&file), &mut diags)
    });
}

/// What `model!` does for a model file, up to handing tokens to rustc: parse, check,
/// analyse, synthesize, lower, and emit the module. The `consts` variants make every
/// `param` a `const`; `compile` then derives the laws twice (folded, and with the
/// constants as symbols) and keeps the cheaper.
#[divan::bench(
    args = ["flexible_joint", "two_link_flexible_arm", "flexible_joint consts", "two_link_flexible_arm consts"],
    sample_count = 20
)]
fn macro_expansion(bencher: divan::Bencher, arg: &str) {
    let (name, consts) = arg.split_once(' ').map_or((arg, false), |(name, _)| (name, true));
    let mut file = load(name);
    if consts {
        file = SourceFile::new(
            name,
            file.text.lines().map(|l| l.replacen("param ", "const ", 1) + "\n").collect::<String>(),
        );
    }
    bencher.bench(|| {
        let compiled = liectl_dsl::compile(divan::black_box(&file), &Options::default()).expect("valid");
        liectl_dsl::emit::module(&compiled, name, None)
    });
}
