//! The terramechanics ground end to end: the simulator's robots on soil
//! against what the soil model predicts, determinism, the slope series and
//! the single-wheel rig as a user runs it.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use newheel_schemas::Pose2;
use newheel_sim_agent::physics::{Robot, step};
use newheel_sim_agent::result::load_robot;
use newheel_sim_agent::run::run_fast;
use newheel_sim_agent::scenario::Scenario;
use newheel_sim_agent::slopes::{STALL_PROGRESS, series};
use newheel_sim_agent::soil::Soil;
use newheel_sim_agent::terrain::{Preset, Terrain};
use newheel_sim_agent::terramech::{WheelSize, drive};

fn square4() -> Robot {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/robots/square4.toml");
    Robot::from_model(
        &load_robot(std::path::Path::new(path)).unwrap(),
        Pose2::default(),
    )
}

/// Drives the square straight at `speed` m/s of rim speed on `terrain`;
/// returns the drive energy per metre, J/m, measured over the last 10 s of
/// 15 (after the start-up), and the wheels' loads, N.
fn energy_per_metre(terrain: &Terrain, speed: f64) -> (f64, Vec<f64>) {
    let mut r = square4();
    for m in &mut r.modules {
        m.cmd.drive_speed = speed;
    }
    let energy = |r: &Robot| r.modules.iter().map(|m| m.energy).sum::<f64>();
    for _ in 0..5000 {
        step(&mut r, terrain, 1e-3);
    }
    let (e0, x0) = (energy(&r), r.pose.x);
    for _ in 0..10_000 {
        step(&mut r, terrain, 1e-3);
    }
    let d = r.pose.x - x0;
    assert!(d > 0.5, "the robot barely moved: {d} m");
    (
        (energy(&r) - e0) / d,
        r.modules.iter().map(|m| m.load).collect(),
    )
}

/// The soil model's steady state for one wheel: the slip s* where the
/// drawbar pull is zero (the thrust just carries the compaction
/// resistance), and the drive's work per metre of travel there,
/// (H(s*) − H(0)) / (1 − s*) — the simulator's tyre passes the thrust above
/// what the wheel gets at rest, and the rim turns 1 / (1 − s*) times per
/// metre travelled.
fn predicted_per_metre(soil: Soil, load: f64) -> f64 {
    let p = soil.params();
    let w = WheelSize {
        radius: 0.1,
        width: 0.1,
    };
    let (mut lo, mut hi) = (0.0, 0.9);
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if drive(&p, w, load, mid).drawbar_pull_n < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let s = 0.5 * (lo + hi);
    (drive(&p, w, load, s).thrust_n - drive(&p, w, load, 0.0).thrust_n) / (1.0 - s)
}

#[test]
fn energy_per_metre_on_regolith_falls_with_gravity_as_the_soil_model_predicts() {
    let mut got = Vec::new();
    for g in [9.80665, 1.62] {
        let mut t = Terrain::level(Preset::LunarRegolith);
        t.gravity = Some(g);
        let (e, loads) = energy_per_metre(&t, 0.3);
        let want: f64 = loads
            .iter()
            .map(|&l| predicted_per_metre(Soil::LunarRegolith, l))
            .sum();
        eprintln!("g {g}: {e:.2} J/m, the model predicts {want:.2} J/m");
        assert!(
            (e - want).abs() < 0.1 * want,
            "g {g}: {e} J/m vs {want} J/m"
        );
        got.push((e, want));
    }
    let (sim, model) = (got[1].0 / got[0].0, got[1].1 / got[0].1);
    assert!(
        (sim / model - 1.0).abs() < 0.1,
        "Moon/Earth {sim} vs the model's {model}"
    );
    // More than in proportion to the load: the lighter wheel sinks less,
    // so each newton of it costs less compaction (0.145 against a gravity
    // ratio of 0.165).
    let g = 1.62 / 9.80665;
    assert!(sim < g && sim > 0.5 * g, "{sim}");
}

#[test]
fn the_same_seed_gives_the_same_run_on_soil() {
    let mut s = Scenario::load("lunar-omni-4").unwrap();
    s.noise = Some(newheel_sim_agent::physics::SensorNoise {
        angle: 0.002,
        speed: 0.005,
    });
    s.seed = 7;
    let a = run_fast(&s, &mut |_, _| {}).unwrap().0;
    let b = run_fast(&s, &mut |_, _| {}).unwrap().0;
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&b).unwrap()
    );
}

#[test]
fn a_slope_series_on_sand_stops_at_the_first_grade_without_progress() {
    let s = Scenario::load("omni-4").unwrap();
    let mut base = s.clone();
    base.terrain = Terrain::level(Preset::Sand);
    let grades = [0.0, 10.0, 20.0, 30.0];
    let out = series(&base, &grades, &mut |_| {}).unwrap();
    let last = out.runs.last().unwrap();
    assert!(out.runs[0].progress > 0.3, "{out:?}");
    assert_eq!(out.stalls_at_deg, Some(last.grade_deg), "{out:?}");
    assert!(last.progress < STALL_PROGRESS || last.tipped, "{out:?}");
    assert!(out.runs.len() < grades.len() + 1);
}

#[test]
fn wheel_test_prints_the_curve_a_user_asks_for() {
    let dir = std::env::temp_dir().join(format!("newheel-rig-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let svg = dir.join("rig.svg");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_sim-agent"))
        .args([
            "wheel-test",
            "--soil",
            "lunar-regolith",
            "--load",
            "9.7",
            "--json",
            "--plot",
        ])
        .arg(&svg)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let pts = v["points"].as_array().unwrap();
    assert_eq!(pts.len(), 19);
    assert_eq!(v["gravity_mps2"], 1.62);
    let dp: Vec<f64> = pts
        .iter()
        .map(|p| p["drawbar_pull_n"].as_f64().unwrap())
        .collect();
    assert!(dp[0] < 0.0 && dp[18] > 0.0, "{dp:?}");
    assert!(std::fs::read_to_string(&svg).unwrap().contains("<svg"));
    std::fs::remove_dir_all(&dir).unwrap();
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_sim-agent"))
        .args(["wheel-test", "--soil", "cheese", "--load", "10"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("lunar-regolith"));
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_sim-agent"))
        .args(["wheel-test", "--soil", "sand", "--load=-3"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--load"));
}

/// Against a published experiment: A. J. Green and K. J. Melzer,
/// *Performance of Boeing LRV wheels in a lunar soil simulant, Report 1:
/// Effect of wheel design and soil*, U.S. Army Engineer Waterways
/// Experiment Station, December 1971, 87 pp. (NASA NTRS 19720021195).
/// They ran six versions of the Lunar Roving Vehicle's wire-mesh wheel
/// (about 82 cm in diameter, 23 cm wide) on a single-wheel dynamometer,
/// in a crushed-basalt simulant graded like the Apollo 11 and 12 samples.
/// Their abstract reports, for all wheels, that pull/load "increased
/// rapidly with increasing slip to a near maximum at 15 to 25% slip",
/// then slowly up to 100 % slip.
///
/// The rig runs that wheel under 283 N, a loaded LRV's share (700 kg / 4
/// in lunar gravity), on the Lunar Sourcebook's regolith. "Near maximum"
/// is taken as 80 % of the pull at 90 % slip.
///
/// **Tolerance: 0.10 of slip** beyond the reported band. The model
/// reaches that point at about 0.33, later than the measured 0.25, for two
/// reasons:
/// - several of the wheels tested carried chevrons over 50 % or 75 % of
///   the mesh, which act as grousers and shear the soil sooner; the model
///   has no grousers;
/// - the simulant's consistency was varied across the tests.
///
/// The rapid-then-slow shape is checked as a ratio of mean slopes
/// before and after that point.
#[test]
fn the_lrv_wheel_pulls_near_its_maximum_by_the_slip_green_and_melzer_measured() {
    let wheel = WheelSize {
        radius: 0.409,
        width: 0.23,
    };
    let load = 283.0;
    let report = newheel_sim_agent::wheel_test::test(Soil::LunarRegolith, load, 1.62, wheel);
    let pts = &report.points;
    let last = pts.last().unwrap();
    assert!((last.slip - 0.9).abs() < 1e-9);
    let near = 0.8 * last.drawbar_pull_n;
    // The slip where the pull first reaches `near`, between rig points.
    let k = pts.iter().position(|p| p.drawbar_pull_n >= near).unwrap();
    assert!(k > 0, "{pts:?}");
    let (a, b) = (pts[k - 1], pts[k]);
    let s80 = a.slip
        + (near - a.drawbar_pull_n) / (b.drawbar_pull_n - a.drawbar_pull_n) * (b.slip - a.slip);
    const REPORTED: (f64, f64) = (0.15, 0.25);
    const TOLERANCE: f64 = 0.10;
    assert!(
        s80 >= REPORTED.0 - TOLERANCE && s80 <= REPORTED.1 + TOLERANCE,
        "near-maximum pull at slip {s80:.3}, reported {REPORTED:?} ± {TOLERANCE}"
    );
    let rise = (near - pts[0].drawbar_pull_n) / s80;
    let after = (last.drawbar_pull_n - near) / (last.slip - s80);
    assert!(
        rise > 3.0 * after,
        "pull per slip {rise:.1} N before the knee, {after:.1} N after: not rapid-then-slow"
    );
    assert!(!report.buried);
}
