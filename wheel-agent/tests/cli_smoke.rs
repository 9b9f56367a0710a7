//! Smoke test of the `wheel-agent` binary's command line. (Its presence
//! also makes `cargo test --workspace` build the binary that the workspace
//! tests in `tests/` start and kill.)

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

#[test]
fn help_explains_the_flags() {
    let out = Command::new(env!("CARGO_BIN_EXE_wheel-agent"))
        .arg("--help")
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for flag in [
        "--id",
        "--robot",
        "--mount",
        "--hardware",
        "--connect",
        "--listen",
        "--multicast",
    ] {
        assert!(text.contains(flag), "{flag} missing from --help");
    }
}

#[test]
fn mount_without_robot_is_refused() {
    let out = Command::new(env!("CARGO_BIN_EXE_wheel-agent"))
        .args(["--id", "w1", "--mount", "0,0,0"])
        .output()
        .unwrap();
    assert!(!out.status.success());
}
