//! The body core's rules with injected time: the election between two
//! bodies, the info fetches and their back-off, and when the status goes
//! out.

use newheel_schemas::{CommandReply, ErrorCode, InstanceId, RobotId, WheelId};

use super::*;

fn core(me: u64) -> BodyCore {
    let mut cfg = BodyConfig::new(RobotId::new("r1").unwrap());
    cfg.instance = InstanceId(me);
    BodyCore::new(cfg)
}

fn run(core: &mut BodyCore, t: f64, ev: BodyEvent) -> Vec<BodyAction> {
    let mut out = Vec::new();
    core.handle(t, ev, &mut out);
    out
}

#[test]
fn the_older_body_keeps_the_robot() {
    let mut b = core(100);
    let out = run(&mut b, 0.0, BodyEvent::OtherBody(InstanceId(50)));
    assert!(
        out.iter()
            .any(|a| matches!(a, BodyAction::RefuseToRun(m) if m.contains("started earlier"))),
        "{out:?}"
    );
    let out = run(&mut b, 0.0, BodyEvent::OtherBody(InstanceId(200)));
    assert!(!out.iter().any(|a| matches!(a, BodyAction::RefuseToRun(_))));
    assert!(
        out.iter()
            .any(|a| matches!(a, BodyAction::Warn(m) if m.contains("started later")))
    );
    let out = run(&mut b, 0.0, BodyEvent::OtherBody(InstanceId(100)));
    assert!(
        !out.iter().any(|a| matches!(a, BodyAction::RefuseToRun(_))),
        "itself"
    );
}

fn fetches(out: &[BodyAction]) -> Vec<(u32, f64, f64)> {
    out.iter()
        .filter_map(|a| match a {
            BodyAction::FetchInfo {
                attempt,
                timeout_s,
                delay_s,
                ..
            } => Some((*attempt, *timeout_s, *delay_s)),
            _ => None,
        })
        .collect()
}

#[test]
fn info_fetches_back_off_then_the_token_is_ignored_and_counted() {
    let mut b = core(1);
    let wheel = WheelId::new("w1").unwrap();
    let instance = InstanceId(7);
    let out = run(
        &mut b,
        0.0,
        BodyEvent::WheelAlive {
            wheel: wheel.clone(),
            instance,
        },
    );
    assert_eq!(fetches(&out), [(1, 0.1, 0.0)]);
    let mut seen = Vec::new();
    for attempt in 1..=5 {
        let t = f64::from(attempt);
        let out = run(
            &mut b,
            t,
            BodyEvent::InfoTimeout {
                wheel: wheel.clone(),
                instance,
                attempt,
            },
        );
        seen.extend(fetches(&out));
    }
    assert_eq!(
        seen,
        [
            (2, 0.2, 0.01),
            (3, 0.4, 0.01),
            (4, 0.8, 0.01),
            (5, 1.6, 0.01)
        ]
    );
    assert_eq!(b.refused().announcements, 1, "given up once");
    // A fetch for a token that is gone is moot.
    run(
        &mut b,
        6.0,
        BodyEvent::WheelGone {
            wheel: wheel.clone(),
            instance,
        },
    );
    let out = run(
        &mut b,
        6.1,
        BodyEvent::InfoTimeout {
            wheel,
            instance,
            attempt: 1,
        },
    );
    assert!(fetches(&out).is_empty());
}

fn statuses(out: &[BodyAction]) -> usize {
    out.iter()
        .filter(|a| matches!(a, BodyAction::PublishStatus(_)))
        .count()
}

#[test]
fn the_status_goes_out_periodically_on_reconfiguration_and_after_commands() {
    let mut b = core(1);
    assert_eq!(statuses(&run(&mut b, 0.0, BodyEvent::Tick)), 1);
    assert_eq!(statuses(&run(&mut b, 0.05, BodyEvent::Tick)), 0);
    assert_eq!(statuses(&run(&mut b, 0.1, BodyEvent::Tick)), 1);
    let out = run(
        &mut b,
        0.12,
        BodyEvent::Command {
            id: 9,
            cmd: newheel_schemas::Command::Stop,
        },
    );
    assert_eq!(statuses(&out), 1);
    assert!(out.iter().any(|a| matches!(
        a,
        BodyAction::Reply {
            id: 9,
            reply: CommandReply::Ack { .. }
        }
    )));
    let out = run(
        &mut b,
        0.13,
        BodyEvent::BadCommand {
            id: 10,
            code: ErrorCode::Malformed,
            reason: "no payload".into(),
        },
    );
    assert!(out.iter().any(|a| matches!(
        a,
        BodyAction::Reply {
            id: 10,
            reply: CommandReply::Error { .. }
        }
    )));
    assert_eq!(b.refused().commands, 1);
    // Nobody listening: no status at all.
    let mut quiet = BodyConfig::new(RobotId::new("r1").unwrap());
    quiet.status_period = None;
    let mut q = BodyCore::new(quiet);
    assert_eq!(statuses(&run(&mut q, 1.0, BodyEvent::Tick)), 0);
}
