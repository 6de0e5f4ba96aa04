//! The architecture invariants the README and the crates' docs state, kept true by test:
//! generated code names only `::core` and `::liectl_runtime`; `unsafe` is allowed in two
//! modules of the shipped code only (and in the tests' allocators and the card fixture); `liectl-runtime` depends on `libm` alone without its `macros` feature;
//! only `dsl/src/emit` and `dsl/src/macro_entry.rs` name `syn`, `quote` or `proc_macro2`.

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

/// Every `.rs` file under `dir`, recursively.
fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap().flatten() {
            let path = entry.path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                out.push(path);
            }
        }
    }
    out.sort();
    out
}

#[test]
fn generated_code_names_only_core_and_the_runtime() {
    for model in ["flexible_joint.lie", "two_link_flexible_arm.lie", "maglev.lie"] {
        let path = root().join("examples").join(model);
        let file = liectl_dsl::source::SourceFile::new(model, std::fs::read_to_string(&path).unwrap());
        let compiled = liectl_dsl::compile(&file, &Default::default()).unwrap();
        let code = liectl_dsl::emit::file(&compiled, model, None).unwrap();
        // Every absolute path: `::name` not preceded by an identifier character.
        let bytes = code.as_bytes();
        for (i, _) in code.match_indices("::") {
            let absolute =
                i == 0 || !(bytes[i - 1].is_ascii_alphanumeric() || matches!(bytes[i - 1], b'_' | b'>' | b':'));
            if !absolute {
                continue;
            }
            let rest = &code[i + 2..];
            let name: String = rest.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
            assert!(name == "core" || name == "liectl_runtime", "{model}: the generated code names `::{name}`");
        }
    }
}

#[test]
fn unsafe_is_allowed_in_two_modules_only() {
    let allowed = [
        // The shipped code: libcomedi's C API, and the Cortex-M4F `vsqrt.f32` instruction.
        "targets/src/rig/ffi.rs",
        "runtime/src/real/single.rs",
        // The rig's test hardware, a C-ABI library for LD_PRELOAD.
        "targets/s626-fixture/src/lib.rs",
        // The counting allocators of the tests (a `GlobalAlloc` is unsafe to implement).
        "targets/tests/sim_alloc.rs",
        "tests/fuzz.rs",
        "tests/tests/allocations.rs",
    ];
    let mut found = Vec::new();
    for dir in ["dsl", "runtime", "targets", "codegen-macros", "tests"] {
        for path in rust_files(&root().join(dir)) {
            let text = std::fs::read_to_string(&path).unwrap();
            let relative = path.strip_prefix(root()).unwrap().to_string_lossy().replace('\\', "/");
            if relative.starts_with("tests/tests/invariants.rs") || relative.contains("/target/") {
                continue;
            }
            if text.contains("allow(unsafe_code)") {
                found.push(relative);
            }
        }
    }
    let mut allowed: Vec<String> = allowed.iter().map(|s| s.to_string()).collect();
    allowed.sort();
    found.sort();
    assert_eq!(found, allowed, "the modules that allow `unsafe` (the README names them)");
}

#[test]
fn the_runtime_depends_on_libm_alone_without_its_macros() {
    let manifest = std::fs::read_to_string(root().join("runtime/Cargo.toml")).unwrap();
    let deps = manifest.split("[dependencies]").nth(1).unwrap().split("\n[").next().unwrap();
    let names: Vec<&str> = deps
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(|l| l.split(['=', '.']).next().unwrap().trim())
        .collect();
    assert_eq!(names, ["libm", "liectl-macros"]);
    assert!(deps.contains("liectl-macros = { workspace = true, optional = true }"), "{deps}");
}

#[test]
fn only_the_emitter_names_syn_quote_and_proc_macro2() {
    for path in rust_files(&root().join("dsl/src")) {
        let relative = path.strip_prefix(root()).unwrap().to_string_lossy().replace('\\', "/");
        if relative.starts_with("dsl/src/emit/") || relative == "dsl/src/macro_entry.rs" {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        for name in ["syn::", "quote::", "proc_macro2::", "quote!"] {
            assert!(!text.contains(name), "{relative} names `{name}`");
        }
    }
}
