//! A fast-mode run recorded to MCAP, read back with the mcap crate and,
//! where Python's `mcap` package is installed (`.ci/run` installs it), with
//! Foxglove's Python reader too: channels, schemas, counts, time order.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::Cursor;

use newheel_formats::record::{Recorder, Recording};
use newheel_sim_agent::result::RunResult;
use newheel_sim_agent::run::run_fast_recorded;
use newheel_sim_agent::scenario::Scenario;

fn record(name: &str) -> (RunResult, Vec<u8>) {
    let s = Scenario::load(name).unwrap();
    let mut rec = Recorder::new(Cursor::new(Vec::new()), "r1".parse().unwrap()).unwrap();
    let (result, _) = run_fast_recorded(&s, &mut |_, _| {}, &mut rec).unwrap();
    let (stats, cursor) = rec.finish_into().unwrap();
    let bytes = cursor.into_inner();
    assert!(stats.messages > 1000, "{stats:?}");
    (result, bytes)
}

const WHEELS: [&str; 4] = ["w1", "w2", "w3", "w4"];

#[test]
fn omni_4_recording_reads_back() {
    let (result, bytes) = record("omni-4");
    let rec = Recording::read(&bytes).unwrap();
    assert!(rec.complete && rec.truncated.is_none());

    // Channels and their schemas.
    let mut want = vec![
        ("newheel/r1/status", "newheel.RobotStatus"),
        ("newheel/r1/odom", "newheel.Odometry"),
        ("newheel/sim/truth/r1", "newheel.Pose2"),
        ("newheel/r1/events/mode", "newheel.ModeChange"),
        ("newheel/r1/viz/tf", "foxglove.FrameTransform"),
        ("newheel/r1/viz/odom_pose", "foxglove.PoseInFrame"),
        ("newheel/r1/viz/truth_pose", "foxglove.PoseInFrame"),
        ("newheel/r1/viz/scene", "foxglove.SceneUpdate"),
    ];
    let wheel_topics: Vec<(String, String)> = WHEELS
        .iter()
        .flat_map(|w| {
            [
                (
                    format!("newheel/r1/wheel/{w}/setpoint"),
                    "newheel.WheelSetpoint",
                ),
                (format!("newheel/r1/wheel/{w}/state"), "newheel.WheelState"),
            ]
        })
        .map(|(t, s)| (t, s.to_owned()))
        .collect();
    want.extend(wheel_topics.iter().map(|(t, s)| (t.as_str(), s.as_str())));
    for (topic, schema) in &want {
        let c = rec
            .channels
            .get(*topic)
            .unwrap_or_else(|| panic!("no channel {topic}"));
        assert_eq!(c.schema, *schema, "{topic}");
        assert_eq!(
            (c.schema_encoding.as_str(), c.encoding.as_str()),
            ("jsonschema", "json")
        );
    }
    // Faults (the omni run logs the discovery) are the only other channel.
    for t in rec.channels.keys() {
        assert!(
            want.iter().any(|(w, _)| w == t) || t == "newheel/r1/events/fault",
            "unexpected channel {t}"
        );
    }

    // Counts against the run's duration and the rates.
    let (t0, t1) = rec.span_ns().unwrap();
    let span = (t1 - t0) as f64 * 1e-9;
    assert!(
        (span - result.time_s).abs() < 0.5,
        "span {span} s vs run {} s",
        result.time_s
    );
    let near = |n: u64, rate: f64, what: &str| {
        let expect = span * rate;
        assert!(
            (n as f64 - expect).abs() <= 0.05 * expect + 2.0,
            "{what}: {n} messages, expected about {expect:.0}"
        );
    };
    near(rec.count("newheel/r1/status"), 10.0, "status");
    near(rec.count("newheel/sim/truth/r1"), 20.0, "truth");
    near(rec.count("newheel/r1/viz/scene"), 10.0, "scene");
    for w in WHEELS {
        let sp = rec.count(&format!("newheel/r1/wheel/{w}/setpoint"));
        near(sp, 50.0, "setpoints");
        let st = rec.count(&format!("newheel/r1/wheel/{w}/state"));
        assert!(st >= sp, "{w}: {st} states < {sp} setpoints");
    }
    assert_eq!(rec.count("newheel/r1/odom"), rec.count("newheel/r1/status"));
    assert_eq!(
        rec.count("newheel/r1/events/mode"),
        result.modes.len() as u64
    );

    // Time order.
    assert!(
        rec.messages
            .windows(2)
            .all(|w| w[0].log_time <= w[1].log_time),
        "log times decrease"
    );

    // The trajectory rebuilt from it ends where the run did.
    let trace = rec.trace(None).unwrap();
    let last = trace.samples.last().unwrap().pose;
    let d = (last.x - result.final_pose.x).hypot(last.y - result.final_pose.y);
    assert!(d < 0.05, "replayed end {last:?} vs {:?}", result.final_pose);
    assert_eq!(trace.wheel_ids, WHEELS);
    newheel_formats::plot::render_svg(&trace).unwrap();

    // A file cut off mid-way still reads up to its last complete chunk.
    let cut = Recording::read(&bytes[..bytes.len() / 2]).unwrap();
    assert!(!cut.complete);
    assert!(
        !cut.messages.is_empty() && cut.messages.len() < rec.messages.len(),
        "{} of {} messages",
        cut.messages.len(),
        rec.messages.len()
    );
    assert_eq!(
        cut.messages[..],
        rec.messages[..cut.messages.len()],
        "the readable prefix is the same"
    );

    python_reader_agrees(&bytes, &rec);
}

/// Foxglove's Python reader sees the same channels, schemas and counts.
fn python_reader_agrees(bytes: &[u8], rec: &Recording) {
    let have = std::process::Command::new("python3")
        .args(["-c", "import mcap"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !have {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must have Python's mcap package (.ci/run installs it)"
        );
        eprintln!("skipping the Python mcap reader check: `pip install mcap` to run it");
        return;
    }
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("omni-4.mcap");
    std::fs::write(&path, bytes).unwrap();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../tests/py/mcap_summary.py");
    let out = std::process::Command::new("python3")
        .arg(script)
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["messages"], rec.messages.len() as u64);
    assert_eq!(v["ordered"], true);
    let topics = v["topics"].as_object().unwrap();
    assert_eq!(topics.len(), rec.channels.len());
    for c in rec.channels.values() {
        let t = &topics[&c.topic];
        assert_eq!(t["schema"], c.schema.as_str(), "{}", c.topic);
        assert_eq!(t["schema_encoding"], c.schema_encoding.as_str());
        assert_eq!(t["encoding"], c.encoding.as_str());
        assert_eq!(t["count"], c.count, "{}", c.topic);
    }
}

/// Determinism: the fast mode is stamped with simulation time and seeds its
/// noise, so the same scenario records the same file, byte for byte. A
/// scenario with a silent failure, its detection and a mode change
/// exercises every recorded channel.
#[test]
fn the_same_fast_scenario_records_the_same_bytes_twice() {
    let (first, a) = record("silent-drive-4");
    let (second, b) = record("silent-drive-4");
    assert_eq!(first.final_pose, second.final_pose);
    assert_eq!(a.len(), b.len(), "the recordings differ in length");
    if let Some(at) = a.iter().zip(&b).position(|(x, y)| x != y) {
        panic!("the recordings differ from byte {at} of {}", a.len());
    }
    let rec = Recording::read(&a).unwrap();
    assert!(
        rec.count("newheel/r1/events/fault") > 0 && rec.count("newheel/r1/events/mode") > 1,
        "the scenario must exercise the fault and mode channels"
    );
}
