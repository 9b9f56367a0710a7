//! Smoke test of the `body-agent` binary's command line (and a reason for
//! `cargo test --workspace` to build it for the workspace tests).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

#[test]
fn help_explains_the_flags() {
    let out = Command::new(env!("CARGO_BIN_EXE_body-agent"))
        .arg("--help")
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for flag in [
        "--robot",
        "--watchdog-periods",
        "--setpoint-lifetime",
        "--connect",
    ] {
        assert!(text.contains(flag), "{flag} missing from --help");
    }
}

#[test]
fn a_bad_robot_id_is_refused() {
    let out = Command::new(env!("CARGO_BIN_EXE_body-agent"))
        .args(["--robot", "a/b"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("a/b"));
}
