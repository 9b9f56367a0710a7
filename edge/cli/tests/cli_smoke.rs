//! Smoke test of the `newheel` binary. (Its presence also makes
//! `cargo test --workspace` build the binary before the workspace tests in
//! `tests/` run it.)

// Test code: a panic is how a test fails.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

#[test]
fn help_lists_the_commands() {
    let out = Command::new(env!("CARGO_BIN_EXE_newheel"))
        .arg("--help")
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("solve"), "{text}");
}
