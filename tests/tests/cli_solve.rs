//! `newheel solve` as a user runs it: analytic cases with known answers,
//! JSON for scripts, clear errors with a non-zero exit.

// Test code: a panic is how a test fails.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use newheel_tests::{robot_file, run};
use serde_json::Value;

const TOL: f64 = 1e-9;

fn solve_json(args: &[&str]) -> Value {
    let robot = robot_file(args[0]);
    let mut full = vec!["solve", "--json", "--robot", robot.to_str().unwrap()];
    full.extend_from_slice(&args[1..]);
    let out = run("newheel", &full);
    assert!(
        out.status.success(),
        "newheel {full:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

fn wheel<'a>(v: &'a Value, id: &str) -> &'a Value {
    v["wheels"]
        .as_array()
        .unwrap()
        .iter()
        .find(|w| w["id"] == id)
        .unwrap_or_else(|| panic!("no wheel {id}"))
}

fn num(v: &Value) -> f64 {
    v.as_f64().expect("a number")
}

#[test]
fn square_forward_every_wheel_ahead_at_the_body_speed() {
    let v = solve_json(&["square4", "--twist", "0.5,0,0"]);
    assert_eq!(v["mode"], "omni");
    assert_eq!(v["dof"], 3);
    for w in v["wheels"].as_array().unwrap() {
        assert!(num(&w["heading"]).abs() < TOL);
        assert!((num(&w["speed"]) - 0.5).abs() < TOL);
    }
}

#[test]
fn square_spin_in_place_gives_tangent_wheels() {
    // ω = 1 rad/s about the centre: |v| = 0.3·√2 at ±45°, the nearer of
    // the two tangent directions from heading 0 (flip rule).
    let v = solve_json(&["square4", "--twist", "0,0,1"]);
    let r = 0.3 * 2f64.sqrt();
    for (id, heading, speed) in [
        ("w1", -45.0f64, -r),
        ("w2", 45.0, -r),
        ("w3", -45.0, r),
        ("w4", 45.0, r),
    ] {
        let w = wheel(&v, id);
        assert!(
            (num(&w["heading"]) - heading.to_radians()).abs() < TOL,
            "{id}: {w}"
        );
        assert!((num(&w["speed"]) - speed).abs() < TOL, "{id}: {w}");
    }
}

#[test]
fn triangle_sideways_translation() {
    let v = solve_json(&["triangle3", "--twist", "0,0.4,0"]);
    assert_eq!(v["dof"], 3);
    for w in v["wheels"].as_array().unwrap() {
        assert!(
            (num(&w["heading"]) - std::f64::consts::FRAC_PI_2).abs() < TOL,
            "{w}"
        );
        assert!((num(&w["speed"]) - 0.4).abs() < TOL);
    }
}

#[test]
fn rotation_about_one_wheel_stops_that_wheel_and_holds_its_heading() {
    // Rotate at 0.5 rad/s about w1 (0.3, 0.3) of the square.
    let v = solve_json(&["square4", "--twist", "0,0,0.5", "--icr", "0.3,0.3"]);
    let w1 = wheel(&v, "w1");
    assert_eq!(num(&w1["speed"]), 0.0);
    assert!(
        num(&w1["heading"]).abs() < TOL,
        "held at its start heading: {w1}"
    );
    assert_eq!(w1["held"], true);
    // w3 is 0.6·√2 m away: 0.4243 m/s perpendicular to the diagonal.
    let w3 = wheel(&v, "w3");
    assert!((num(&w3["speed"]).abs() - 0.5 * 0.6 * 2f64.sqrt()).abs() < TOL);
    let icr = &v["icr"];
    assert!((num(&icr["x"]) - 0.3).abs() < TOL && (num(&icr["y"]) - 0.3).abs() < TOL);
}

#[test]
fn off_centre_icr() {
    // ICR 1 m to the left of the origin, ω = 0.2: the origin moves forward
    // at 0.2 m/s; wheel w4 (0.3, −0.3) is at (0.3, −1.3) from the ICR so its
    // velocity is 0.2 × (1.3, 0.3) and heading atan2(0.3·0.2, 1.3·0.2).
    let v = solve_json(&["square4", "--twist", "0,0,0.2", "--icr", "0,1"]);
    let t = &v["twist"];
    assert!((num(&t["vx"]) - 0.2).abs() < TOL);
    assert!(num(&t["vy"]).abs() < TOL);
    let w4 = wheel(&v, "w4");
    assert!((num(&w4["heading"]) - (0.3f64).atan2(1.3)).abs() < TOL);
    assert!((num(&w4["speed"]) - 0.2 * 1.3f64.hypot(0.3)).abs() < TOL);
}

#[test]
fn failed_steering_picks_ackermann_about_that_wheel() {
    let v = solve_json(&["square4", "--twist", "0.5,0,0.2", "--fail", "w3:steer"]);
    assert_eq!(v["mode"], "ackermann");
    assert_eq!(v["dof"], 2);
    let w3 = wheel(&v, "w3");
    assert!(num(&w3["heading"]).abs() < TOL);
    assert!((num(&w3["speed"]) - 0.5).abs() < TOL);
    // The ICR sits on w3's axle line x = −0.3.
    assert!((num(&v["icr"]["x"]) + 0.3).abs() < TOL);
}

#[test]
fn failed_drive_is_steered_drag_with_shared_force() {
    let v = solve_json(&["square4", "--twist", "0.3,0.3,0", "--fail", "w1:drive"]);
    assert_eq!(v["mode"], "steered_drag");
    assert_eq!(num(&wheel(&v, "w1")["speed"]), 0.0);
    // Along the diagonal the drag line runs through the other three: they
    // share it equally.
    let f: Vec<f64> = ["w2", "w3", "w4"]
        .iter()
        .map(|id| num(&wheel(&v, id)["force"]))
        .collect();
    assert!(f[0] > 0.0);
    assert!(
        (f[0] - f[1]).abs() < 1e-6 && (f[1] - f[2]).abs() < 1e-6,
        "{f:?}"
    );
}

#[test]
fn two_crossing_stuck_wheels_recommend_an_ejection() {
    let v = solve_json(&[
        "square4",
        "--twist",
        "0.3,0,0",
        "--fail",
        "w1:steer=0",
        "--fail",
        "w3:steer=1.0",
    ]);
    assert_eq!(v["dof"], 1);
    assert_eq!(v["mode"], "rotate_only");
    assert_eq!(v["eject"].as_array().unwrap().len(), 1);
}

#[test]
fn asymmetric_layout_solves_every_mode() {
    for mode in ["auto", "omni", "ackermann", "tricycle", "diff"] {
        let v = solve_json(&["asym5", "--twist", "0.3,0.1,0.2", "--mode", mode]);
        assert_eq!(v["wheels"].as_array().unwrap().len(), 5);
        assert!(num(&v["dof"]) >= 2.0, "{mode}: {v}");
    }
}

#[test]
fn human_table_names_the_mode_and_wheels() {
    let robot = robot_file("square4");
    let out = run(
        "newheel",
        &[
            "solve",
            "--robot",
            robot.to_str().unwrap(),
            "--twist",
            "0.5,0,0.2",
            "--fail",
            "w3:steer",
        ],
    );
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("mode ackermann"), "{text}");
    assert!(text.contains("2 DOF"));
    assert!(text.contains("steer failed"));
}

#[test]
fn bad_input_is_a_clear_error_and_a_non_zero_exit() {
    let robot = robot_file("square4");
    let robot = robot.to_str().unwrap();
    let cases: [(&[&str], &str); 5] = [
        (
            &["solve", "--robot", "/nonexistent.toml", "--twist", "0,0,0"],
            "cannot read",
        ),
        (
            &["solve", "--robot", robot, "--twist", "0,0"],
            "3 comma-separated numbers",
        ),
        (
            &["solve", "--robot", robot, "--twist", "0,nan,0"],
            "not finite",
        ),
        (
            &[
                "solve", "--robot", robot, "--twist", "0,0,0", "--fail", "w9:steer",
            ],
            "no such wheel",
        ),
        (
            &[
                "solve", "--robot", robot, "--twist", "0,0,0", "--mode", "hover",
            ],
            "not auto, omni",
        ),
    ];
    for (args, needle) in cases {
        let out = run("newheel", args);
        assert!(!out.status.success(), "{args:?} succeeded");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn bad_description_names_the_field() {
    let dir = std::env::temp_dir().join(format!("newheel-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("bad.toml");
    std::fs::write(
        &f,
        "id = \"r\"\n[[wheels]]\nid = \"a\"\nx = 0\ny = 0\nradius = -1\n",
    )
    .unwrap();
    let out = run(
        "newheel",
        &["solve", "--robot", f.to_str().unwrap(), "--twist", "0,0,0"],
    );
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("wheels.a.radius must be > 0"));
    std::fs::remove_dir_all(&dir).ok();
}
