//! Helpers shared by the end-to-end suites (each suite includes this module with `mod common;`).
#![allow(dead_code)] // each suite uses its own subset

use std::path::PathBuf;
use std::process::Command;

/// The `bench` binary of this build.
pub fn bench() -> Command {
    Command::new(env!("CARGO_BIN_EXE_bench"))
}

/// A fresh, empty temporary folder for this test process and `tag`.
pub fn tmpdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("qcbench-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}
