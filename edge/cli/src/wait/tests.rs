use super::*;
use newheel_net::encode_payload;
use newheel_net::testkit::{STEP, pair, reply_value, robot, sample_status};
use newheel_schemas::{WireFormat, keys};
use tokio::time::timeout;

fn goal() -> Pose2 {
    Pose2 {
        x: 5.0,
        y: 5.0,
        theta: 3.14,
    }
}

#[test]
fn the_judge_waits_for_our_goal() {
    let t0 = Instant::now();
    let mut judge = GoalJudge::new(goal(), t0);
    let mut s = sample_status("r1");

    // A stale status with the previous goal, just after the command.
    s.goal = Some(Pose2::default());
    assert_eq!(judge.judge(&s, t0), Verdict::Pending);
    // Ours (heading given as an equivalent angle), not reached.
    s.goal = Some(Pose2 {
        theta: 3.14 - std::f64::consts::TAU,
        ..goal()
    });
    assert_eq!(judge.judge(&s, t0), Verdict::Pending);
    s.goal_reached = true;
    assert_eq!(judge.judge(&s, t0), Verdict::Reached);
    // Cleared on arrival, after ours was seen.
    s.goal = None;
    assert_eq!(judge.judge(&s, t0), Verdict::Reached);
    // Cleared without being reached: dropped.
    s.goal_reached = false;
    assert_eq!(judge.judge(&s, t0), Verdict::Replaced(None));
    // Another goal.
    s.goal = Some(Pose2 { x: 5.1, ..goal() });
    assert_eq!(judge.judge(&s, t0), Verdict::Replaced(s.goal));

    // Never seen, and the settling time is over.
    let mut judge = GoalJudge::new(goal(), t0);
    s.goal = None;
    assert_eq!(judge.judge(&s, t0 + SETTLE), Verdict::Replaced(None));
}

#[test]
fn progress_text() {
    let s = sample_status("r1");
    let text = Progress::text(&s, goal());
    assert!(
        text == "distance 6.80 m, heading error 3.04 rad, mode ackermann",
        "{text}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn wait_for_goal_follows_the_status_stream() {
    let (a, b) = pair().await;
    let key = keys::status(&robot("t1"));
    let subscriber = timeout(STEP, b.declare_subscriber(key.as_str()))
        .await
        .unwrap()
        .unwrap();
    // A fake body going to the goal: ten statuses 50 ms apart, then
    // reached, repeated until the test ends. Like the body agent, it
    // logs "goal reached" as a fault without wheel or kind, and serves
    // its latest status as JSON to queries.
    let latest = std::sync::Arc::new(std::sync::Mutex::new(sample_status("t1")));
    let queryable = timeout(STEP, a.declare_queryable(key.as_str()))
        .await
        .unwrap()
        .unwrap();
    let served = latest.clone();
    let serve = tokio::spawn(async move {
        while let Ok(query) = queryable.recv_async().await {
            let status = served.lock().unwrap().clone();
            reply_value(&query, &status, newheel_net::reply_format(&query)).await;
        }
    });
    let publisher = a.clone();
    let published = latest.clone();
    let publish = tokio::spawn(async move {
        let mut s = sample_status("t1");
        s.goal = Some(goal());
        loop {
            s.faults.truncate(1);
            for i in 0..=10 {
                s.pose.x = 1.0 + 0.4 * f64::from(i);
                s.pose.y = s.pose.x;
                s.pose.theta = 3.14;
                s.goal_reached = i == 10;
                if s.goal_reached {
                    s.faults.push(newheel_schemas::Fault {
                        t: s.t,
                        wheel: None,
                        kind: None,
                        message: "goal (5.00, 5.00, 3.14) reached".into(),
                        detection: None,
                    });
                }
                *published.lock().unwrap() = s.clone();
                let (payload, encoding) = encode_payload(&s, WireFormat::Postcard).unwrap();
                publisher
                    .put(key.as_str(), payload)
                    .encoding(encoding)
                    .await
                    .unwrap();
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
        }
    });
    let mut decoder = StatusDecoder::with_fallback(b.clone(), robot("t1"), Duration::from_secs(2));
    let limits = WaitLimits::new(Duration::from_secs(8));
    let mut progress = Progress::new(false);
    let outcome = timeout(
        STEP,
        wait_for_goal(
            &mut ZenohStatus {
                statuses: &subscriber,
                bodies: None,
                decoder: &mut decoder,
            },
            goal(),
            limits,
            &mut progress,
            std::future::pending(),
        ),
    )
    .await
    .unwrap()
    .unwrap();
    let WaitOutcome::Reached { status, .. } = outcome else {
        panic!("{outcome:?}")
    };
    assert!(status.goal_reached);
    assert_eq!(pose_error(status.pose, goal()).0, 0.0);

    // Interrupted at once.
    let outcome = timeout(
        STEP,
        wait_for_goal(
            &mut ZenohStatus {
                statuses: &subscriber,
                bodies: None,
                decoder: &mut decoder,
            },
            goal(),
            limits,
            &mut progress,
            async { Ok(()) },
        ),
    )
    .await
    .unwrap()
    .unwrap();
    assert_eq!(outcome, WaitOutcome::Interrupted);

    // Another goal is being followed: replaced, after the settling time.
    let other = Pose2 { x: 9.0, ..goal() };
    let outcome = timeout(
        STEP,
        wait_for_goal(
            &mut ZenohStatus {
                statuses: &subscriber,
                bodies: None,
                decoder: &mut decoder,
            },
            other,
            limits,
            &mut progress,
            std::future::pending(),
        ),
    )
    .await
    .unwrap()
    .unwrap();
    assert_eq!(outcome, WaitOutcome::Replaced(Some(goal())));

    publish.abort();
    serve.abort();
    drop(subscriber);
    drop(decoder);
    timeout(STEP, b.close()).await.unwrap().unwrap();
    timeout(STEP, a.close()).await.unwrap().unwrap();
}

/// A status source fed by the test: statuses and the body's departure
/// through a channel, on paused time.
struct Scripted(tokio::sync::mpsc::Receiver<Heard>);

impl StatusSource for Scripted {
    async fn next(&mut self) -> Result<Heard> {
        match self.0.recv().await {
            Some(h) => Ok(h),
            None => std::future::pending().await,
        }
    }
}

/// Feeds `statuses` one every `period`, then falls silent.
fn scripted(statuses: Vec<Heard>, period: Duration) -> Scripted {
    let (tx, rx) = tokio::sync::mpsc::channel(4);
    tokio::spawn(async move {
        for h in statuses {
            if tx.send(h).await.is_err() {
                return;
            }
            tokio::time::sleep(period).await;
        }
        std::future::pending::<()>().await;
    });
    Scripted(rx)
}

fn heading_for_goal(dof: u8, goal: Option<Pose2>) -> Heard {
    let mut s = sample_status("r1");
    s.dof = dof;
    s.goal = goal;
    s.goal_reached = false;
    Heard::Status(Box::new(s))
}

async fn wait(source: &mut Scripted, wait_timeout: Duration) -> WaitOutcome {
    wait_for_goal(
        source,
        goal(),
        WaitLimits::new(wait_timeout),
        &mut Progress::new(false),
        std::future::pending(),
    )
    .await
    .unwrap()
}

#[tokio::test(start_paused = true)]
async fn goto_wait_gives_up_on_a_silent_robot_after_the_silence_limit() {
    let started = Instant::now();
    let mut source = scripted(vec![heading_for_goal(3, Some(goal()))], Duration::ZERO);
    let outcome = wait(&mut source, Duration::from_secs(120)).await;
    let WaitOutcome::Silent { last, after } = outcome else {
        panic!("{outcome:?}")
    };
    assert_eq!(after, WaitLimits::new(Duration::ZERO).silence);
    assert!(last.is_some(), "the last status is kept for the report");
    // Paused time: exactly the silence limit passed, not the 120 s.
    assert_eq!(started.elapsed(), after);
}

#[tokio::test(start_paused = true)]
async fn goto_wait_gives_up_on_a_robot_immobile_for_the_immobile_limit() {
    let started = Instant::now();
    // Immobile while still holding our goal: judged after 1 s, not at once.
    let statuses = (0..20).map(|_| heading_for_goal(0, Some(goal()))).collect();
    let mut source = scripted(statuses, Duration::from_millis(100));
    let outcome = wait(&mut source, Duration::from_secs(120)).await;
    assert!(matches!(outcome, WaitOutcome::Immobile(_)), "{outcome:?}");
    assert_eq!(started.elapsed(), WaitLimits::new(Duration::ZERO).immobile);
}

#[tokio::test(start_paused = true)]
async fn goto_wait_stops_at_once_when_the_body_drops_an_unreachable_goal() {
    let started = Instant::now();
    let mut source = scripted(vec![heading_for_goal(0, None)], Duration::ZERO);
    let outcome = wait(&mut source, Duration::from_secs(120)).await;
    assert!(matches!(outcome, WaitOutcome::Immobile(_)), "{outcome:?}");
    assert_eq!(started.elapsed(), Duration::ZERO);
}

#[tokio::test(start_paused = true)]
async fn goto_wait_reports_the_body_leaving() {
    let statuses = vec![heading_for_goal(3, Some(goal())), Heard::BodyGone];
    let mut source = scripted(statuses, Duration::from_millis(100));
    let outcome = wait(&mut source, Duration::from_secs(120)).await;
    assert_eq!(outcome, WaitOutcome::BodyGone);
}

#[tokio::test(start_paused = true)]
async fn goto_wait_times_out_on_a_robot_that_keeps_going() {
    let started = Instant::now();
    // Moving, talking, never there: 100 statuses 100 ms apart outlast 5 s.
    let statuses = (0..100)
        .map(|_| heading_for_goal(3, Some(goal())))
        .collect();
    let mut source = scripted(statuses, Duration::from_millis(100));
    let outcome = wait(&mut source, Duration::from_secs(5)).await;
    let WaitOutcome::TimedOut(last) = outcome else {
        panic!("{outcome:?}")
    };
    assert!(last.is_some());
    assert_eq!(started.elapsed(), Duration::from_secs(5));
}
