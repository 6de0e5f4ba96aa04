//! The fuzzer's kept failures (`tests/fuzz/crashers/*.lie`, minimized by `bin/fuzz.rs`)
//! pass its checks: each runs through the whole pipeline in-process, under the same time
//! and memory budget, and compiles with finite numbers or is refused with errors that
//! render (`liectl_tests::fuzz`). A file here that passes is a bug fixed; one that fails
//! is named with its failure.

use liectl_tests::fuzz::{Budget, Class, CountingAllocator, Runner};
use std::path::PathBuf;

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

#[test]
fn every_kept_crasher_passes() {
    let files = crashers();
    let mut runner = Runner::new(Budget::default());
    let mut failed = Vec::new();
    for path in &files {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let text = String::from_utf8_lossy(&std::fs::read(path).unwrap()).into_owned();
        let Err(failure) = runner.run(&text) else { continue };
        failed.push(format!("{name}: {failure}"));
        if !runner.usable() {
            if failure.class == Class::Memory {
                // Its thread still holds (and may still take) the memory: stop here.
                failed.push("(the files after it were not run)".into());
                break;
            }
            // A hung thread keeps running until the process ends; the next file gets a
            // fresh worker.
            runner = Runner::new(Budget::default());
        }
    }
    assert!(failed.is_empty(), "{} of the {} crashers still fail:\n{}", failed.len(), files.len(), failed.join("\n"));
}
