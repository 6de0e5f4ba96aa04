//! The fuzzer's kept failures (`tests/fuzz/crashers/*.lie`, minimized by `bin/fuzz.rs`)
//! pass its checks: each runs through the whole pipeline under the same time and memory
//! budget (`liectl_tests::fuzz`), and compiles with finite numbers or is refused with
//! errors that render. A file that passes is a bug fixed; each one that fails is named
//! with its failure.
//!
//! The files run in-process, on one [`Runner`], except those of the classes that were
//! found because they end or stall a process (`crash-`, `hang-`, `memory-`: a stack
//! overflow here would end the test binary, and every other file's report with it). Those
//! run through the fuzzer itself, `fuzz --check FILE`, one process each.

use liectl_tests::fuzz::{self, Budget, Class, CountingAllocator, Runner};
use std::path::{Path, PathBuf};

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

fn crashers() -> Vec<PathBuf> {
    let dir = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/fuzz/crashers"));
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map(|entries| entries.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    files.retain(|p| p.extension().is_some_and(|e| e == "lie"));
    files.sort();
    files
}

/// The class a crasher was found in, from its name (`<class>-<hash>.lie`).
fn class_of(name: &str) -> Option<Class> {
    Class::from_name(name.rsplit_once('-')?.0)
}

#[test]
fn every_kept_crasher_passes() {
    let files = crashers();
    let budget = Budget::default();
    let mut runner = Runner::new(budget);
    let mut failed = Vec::new();
    for path in &files {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let result = if class_of(&name).is_some_and(Class::is_fatal) {
            let args = ["--time-ms".to_string(), budget.time.as_millis().to_string()];
            fuzz::check_in_child(Path::new(env!("CARGO_BIN_EXE_fuzz")), &args, path, budget.time)
        } else {
            let text = String::from_utf8_lossy(&std::fs::read(path).unwrap()).into_owned();
            let result = runner.run(&text);
            if !runner.usable() {
                // The input's thread still runs; the next file gets a fresh one.
                runner = Runner::new(budget);
            }
            result
        };
        if let Err(failure) = result {
            failed.push(format!("{name}: {failure}"));
        }
    }
    assert!(failed.is_empty(), "{} of the {} crashers still fail:\n{}", failed.len(), files.len(), failed.join("\n"));
}
