//! The benchmark binary as a user runs it: JSON lines with every field, and
//! a clear refusal of an unknown benchmark.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use newheel_tests::run;

#[test]
fn quick_tick_and_sim_print_one_json_figure_per_line() {
    let out = run("newheel-bench", &["--quick", "tick", "sim"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    let figures: Vec<serde_json::Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect();
    assert!(figures.len() >= 6, "{stdout}");
    for f in &figures {
        for key in [
            "bench", "metric", "value", "unit", "baseline", "ratio", "goal", "met",
        ] {
            assert!(f.get(key).is_some(), "{key} missing in {f}");
        }
        assert!(f["value"].as_f64().is_some_and(f64::is_finite), "{f}");
    }
    let tick4 = figures
        .iter()
        .find(|f| f["metric"] == "tick_4_wheels")
        .expect("the 4-wheel tick");
    assert!(tick4["baseline"].as_f64().unwrap() > tick4["value"].as_f64().unwrap());
    assert!(figures.iter().any(|f| f["metric"] == "rtf_cpu_1_robots"));
}

#[test]
fn unknown_benchmark_is_a_clear_error() {
    let out = run("newheel-bench", &["warp-drive"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("unknown benchmark") && err.contains("latency"),
        "{err}"
    );
}

#[test]
fn agents_dir_without_the_agents_is_a_clear_error() {
    let dir = std::env::temp_dir();
    let out = run(
        "newheel-bench",
        &["--agents-dir", dir.to_str().unwrap(), "memory"],
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no wheel-agent there") && err.contains("--profile deploy"),
        "{err}"
    );
}

#[test]
fn quick_memory_reports_the_resident_set_and_its_anonymous_part() {
    let out = run("newheel-bench", &["--quick", "memory"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    let value = |metric: &str| -> f64 {
        stdout
            .lines()
            .map(|l| serde_json::from_str::<serde_json::Value>(l).expect("a JSON line"))
            .find(|f| f["metric"] == metric)
            .and_then(|f| f["value"].as_f64())
            .unwrap_or_else(|| panic!("{metric} missing in {stdout}"))
    };
    let rss = value("wheel_agent_rss_mb_median");
    let anon = value("wheel_agent_rss_anon_mb_median");
    // The anonymous pages are part of the resident set, and neither is empty.
    assert!(anon > 0.1 && anon < rss, "anon {anon} MB, rss {rss} MB");
    assert!(value("body_agent_rss_anon_mb") < value("body_agent_rss_mb"));
}
