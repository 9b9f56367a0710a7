use super::*;
use crate::remote::RemoteArgs;
use newheel_net::testkit::{STEP, pair, robot, sample_status};
use newheel_net::{ZenohArgs, encode_payload};
use newheel_schemas::WireFormat;
use std::time::Duration;
use tokio::time::timeout;

#[test]
fn the_report_names_mode_wheels_goal_ejects_and_faults() {
    let s = sample_status("r1");
    let text = format_status(&s);
    for needle in [
        "robot r1",
        "ackermann (requested auto), 2 DOF",
        "ICR       x -0.300 m",
        "w1 ",
        "w2 ",
        "w3 ",
        "not reached",
        "EJECT RECOMMENDED: w3",
        "2/3 online; ejected: w4",
        "w3 steer: steering motor stalled",
    ] {
        assert!(text.contains(needle), "{needle:?} missing from\n{text}");
    }
    // w3 is offline with failed steering.
    let w3 = text.lines().find(|l| l.starts_with("w3 ")).unwrap();
    assert!(w3.contains("no") && w3.contains("FAIL"), "{w3}");
    assert!(!text.contains("protocol"), "{text}");

    let mut old = s.clone();
    old.protocol += 1;
    old.goal = None;
    old.faults.clear();
    old.eject_recommended.clear();
    old.ejected.clear();
    let text = format_status(&old);
    assert!(
        text.contains(&format!(
            "this CLI speaks {}",
            newheel_schemas::PROTOCOL_VERSION
        )),
        "{text}"
    );
    assert!(text.contains("goal      none"), "{text}");
    assert!(!text.contains("faults"), "{text}");
    assert!(!text.contains("eject"), "{text}");
}

#[test]
fn the_update_line_is_compact() {
    let s = sample_status("r1");
    let line = format_update(&s);
    assert!(!line.contains('\n'));
    assert!(line.contains("ackermann 2 DOF"), "{line}");
    assert!(line.contains("wheels 2/3"), "{line}");
    assert!(line.contains("goal 6.80 m 3.04 rad"), "{line}");
    assert!(line.contains("EJECT w3"), "{line}");
}

#[test]
fn faults_print_on_one_line() {
    let f = Fault {
        t: 12.0,
        wheel: None,
        kind: None,
        message: "odometry residual high".into(),
        detection: None,
    };
    assert_eq!(format_fault(&f), "t 12.00 s  odometry residual high");
    assert_eq!(
        format_fault(&sample_status("r1").faults[0]),
        "t 10.00 s  w3 steer: steering motor stalled; switching to ackermann"
    );
}

#[test]
fn pose_error_wraps_the_heading() {
    let (d, h) = pose_error(
        Pose2 {
            x: 0.0,
            y: 0.0,
            theta: 3.0,
        },
        Pose2 {
            x: 3.0,
            y: 4.0,
            theta: -3.0,
        },
    );
    assert!((d - 5.0).abs() < 1e-12);
    assert!(
        (h - (2.0 * std::f64::consts::PI - 6.0)).abs() < 1e-12,
        "{h}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn watch_needs_a_first_status_then_runs_until_interrupted() {
    let (a, b) = pair().await;
    let key = keys::status(&robot("t1"));
    let subscriber = timeout(STEP, b.declare_subscriber(key.as_str()))
        .await
        .unwrap()
        .unwrap();
    let args = StatusArgs {
        robot: robot("t1"),
        watch: true,
        json: false,
        remote: RemoteArgs {
            timeout: Duration::from_millis(300),
            zenoh: ZenohArgs::default(),
        },
    };
    // Nothing published: status 1 after the timeout.
    let code = timeout(
        STEP,
        watch_loop(
            &subscriber,
            &mut StatusDecoder::default(),
            &args,
            std::future::pending(),
            &mut |_| Ok(true),
        ),
    )
    .await
    .unwrap()
    .unwrap();
    assert_eq!(code, ExitCode::from(1));

    // A body publishing at 20 Hz, in postcard and in JSON, with a new
    // fault after a while; then an interrupt.
    let publisher = a.clone();
    let publish = tokio::spawn(async move {
        let mut s = sample_status("t1");
        for i in 0u32.. {
            s.t += 0.05;
            if i == 5 {
                s.faults.push(Fault {
                    t: s.t,
                    wheel: None,
                    kind: None,
                    detection: None,
                    message: "odometry residual high".into(),
                });
            }
            let format = if i % 2 == 0 {
                WireFormat::Postcard
            } else {
                WireFormat::Json
            };
            let (payload, encoding) = encode_payload(&s, format).unwrap();
            publisher
                .put(key.as_str(), payload)
                .encoding(encoding)
                .await
                .unwrap();
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    });
    // Interrupted once the new fault has been printed.
    let fault_shown = tokio::sync::Notify::new();
    let mut printed: Vec<String> = Vec::new();
    let mut sink = |l: &str| {
        printed.push(l.to_owned());
        if l.starts_with("FAULT") {
            fault_shown.notify_one();
        }
        Ok(true)
    };
    let interrupt = async {
        fault_shown.notified().await;
        Ok(())
    };
    let code = timeout(
        STEP,
        watch_loop(
            &subscriber,
            &mut StatusDecoder::default(),
            &args,
            interrupt,
            &mut sink,
        ),
    )
    .await
    .unwrap()
    .unwrap();
    assert_eq!(code, ExitCode::SUCCESS);
    // It printed what it saw: the earlier fault noted, update lines in
    // both formats, then the new fault, once.
    assert!(printed[0].contains("1 earlier fault"), "{printed:?}");
    assert!(
        printed.iter().filter(|l| l.contains("ackermann")).count() >= 2,
        "{printed:?}"
    );
    let faults: Vec<&String> = printed.iter().filter(|l| l.starts_with("FAULT")).collect();
    assert_eq!(faults.len(), 1, "{printed:?}");
    assert!(faults[0].contains("odometry residual high"), "{printed:?}");
    publish.abort();
    drop(subscriber);
    timeout(STEP, b.close()).await.unwrap().unwrap();
    timeout(STEP, a.close()).await.unwrap().unwrap();
}
