//! Discovery: which wheels are there. It owns the [`Roster`] and decides
//! when to fetch a wheel's info (and how to retry), whether a state is
//! taken, and when a silent wheel is lost. Pure bookkeeping with time
//! passed in; the shell only carries out the fetches it asks for.

use newheel_core::model::BodyParams;
use newheel_schemas::bounds::MAX_SEQ_JUMP;
use newheel_schemas::{InstanceId, RobotId, WheelId, WheelInfo, WheelState};

use crate::roster::{Entry, Refusal, Roster};

/// How the info of a wheel is fetched when its token appears.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FetchPolicy {
    /// Attempts before the token is ignored.
    pub attempts: u32,
    /// Timeout of the first attempt, s; each retry doubles it.
    pub first_timeout_s: f64,
    /// Pause before a retry, s: a query that ends at once (no route to the
    /// queryable yet) gives the declarations a moment to propagate.
    pub retry_delay_s: f64,
}

impl Default for FetchPolicy {
    /// 5 attempts of 100, 200, 400, 800 and 1600 ms: a wheel whose
    /// queryable was not yet reachable when its token arrived joins about
    /// 100 ms later, not 500 ms later (the join tail in newheel-bench).
    fn default() -> Self {
        FetchPolicy {
            attempts: 5,
            first_timeout_s: 0.1,
            retry_delay_s: 0.01,
        }
    }
}

/// One info query for the shell to make.
#[derive(Debug, Clone, PartialEq)]
pub struct Fetch {
    /// The wheel.
    pub wheel: WheelId,
    /// The process whose info is wanted.
    pub instance: InstanceId,
    /// 1 for the first attempt.
    pub attempt: u32,
    /// The query's timeout, s.
    pub timeout_s: f64,
    /// Wait this long before asking, s.
    pub delay_s: f64,
}

/// What a fetch that got no info leads to.
#[derive(Debug, Clone, PartialEq)]
pub enum Timeout {
    /// Ask again.
    Retry(Fetch),
    /// Out of attempts: the token is ignored.
    GiveUp {
        /// Attempts made.
        attempts: u32,
    },
    /// Nothing to do: the token is gone or the instance already admitted.
    Moot,
}

/// What a wheel's state did.
#[derive(Debug, Clone, PartialEq)]
pub enum StateTaken {
    /// Not an admitted wheel.
    Unknown,
    /// From a process the body did not admit (a refused duplicate, an old
    /// one): dropped and counted.
    OtherInstance,
    /// Out of order, or a jump too far ahead: dropped, counted and logged.
    Refused(String),
    /// Taken.
    Taken {
        /// Its info changed: fetch it again.
        fetch: Option<Fetch>,
        /// It had been lost and is back.
        back: bool,
        /// Its failure flags changed.
        flags_changed: bool,
    },
}

/// Longest hold of a stall, s: when every wheel stays silent this long the
/// wheels are lost after all (a real outage, not a hiccup), and the robot
/// reconfigures as it would have without the hold. A wheel stops by itself
/// once its last setpoint expires (0.25 s at most by default), so the hold
/// only decides when the body gives up waiting.
pub const STALL_HOLD_S: f64 = 1.0;

/// What the watchdog found at one check.
#[derive(Debug, Clone, PartialEq)]
pub enum Silence {
    /// Nothing new.
    Quiet,
    /// These wheels went silent past the limit (each with how long, s):
    /// they are offline now.
    Lost(Vec<(WheelId, f64)>),
    /// Every online wheel went silent in the same check: the likelier
    /// cause is the body's own stall (a frozen process, a starved CPU) or
    /// its link, not that many wheels failing at once. Nobody is marked
    /// offline; the body holds.
    Stalled {
        /// Wheels silent at once.
        wheels: usize,
        /// How long the most recently heard of them has been silent, s.
        silent_s: f64,
    },
    /// The body itself did not run for longer than a wheel may be silent
    /// (a frozen or starved process): whatever silence it finds is its
    /// own, the states are queued behind it, and the wheels kept their
    /// last setpoints meanwhile. Nobody is lost; every wheel gets a fresh
    /// watchdog period.
    BodyStalled {
        /// How long since the previous check, s.
        gap_s: f64,
    },
    /// A state arrived during a stall: the hold is over and every wheel
    /// gets a fresh watchdog period to speak again.
    Resumed {
        /// How long the body held, s.
        held_s: f64,
    },
}

/// The discovery part of the body.
#[derive(Debug, Clone, Default)]
pub struct Discovery {
    roster: Roster,
    policy: FetchPolicy,
    /// A wheel whose state is older than this many of its periods is lost.
    watchdog_periods: f64,
    /// During a stall: when the newest state before it was heard, and
    /// when the stall was seen (the body's clock, s).
    stall: Option<(f64, f64)>,
    /// When the watchdog last looked, s.
    last_watch: Option<f64>,
}

impl Discovery {
    /// Discovery with `policy`, losing wheels silent for `watchdog_periods`.
    pub fn new(policy: FetchPolicy, watchdog_periods: f64) -> Self {
        Discovery {
            roster: Roster::new(),
            policy,
            watchdog_periods,
            stall: None,
            last_watch: None,
        }
    }

    /// Every wheel went silent at once and the body holds.
    pub fn stalled(&self) -> bool {
        self.stall.is_some()
    }

    /// The roster.
    pub fn roster(&self) -> &Roster {
        &self.roster
    }

    /// The roster, to declare, repair or eject.
    pub fn roster_mut(&mut self) -> &mut Roster {
        &mut self.roster
    }

    fn first_fetch(&self, wheel: WheelId, instance: InstanceId) -> Fetch {
        Fetch {
            wheel,
            instance,
            attempt: 1,
            timeout_s: self.policy.first_timeout_s,
            delay_s: 0.0,
        }
    }

    /// A wheel token appeared: the fetch of its info, unless that process
    /// is known already.
    pub fn token_put(&mut self, wheel: &WheelId, instance: InstanceId) -> Option<Fetch> {
        self.roster
            .token_put(wheel, instance)
            .then(|| self.first_fetch(wheel.clone(), instance))
    }

    /// A wheel token vanished: the admitted entry it removed, if any, and
    /// the fetch of the next live process of that id.
    pub fn token_gone(
        &mut self,
        wheel: &WheelId,
        instance: InstanceId,
    ) -> (Option<Entry>, Option<Fetch>) {
        let (removed, next) = self.roster.token_delete(wheel, instance);
        (removed, next.map(|i| self.first_fetch(wheel.clone(), i)))
    }

    /// Fetch `attempt` of `wheel`'s info got none.
    pub fn info_timeout(&self, wheel: &WheelId, instance: InstanceId, attempt: u32) -> Timeout {
        let admitted = self
            .roster
            .get(wheel)
            .is_some_and(|e| e.info.instance == instance);
        if admitted || !self.roster.is_alive(wheel, instance) {
            return Timeout::Moot;
        }
        if attempt >= self.policy.attempts {
            return Timeout::GiveUp { attempts: attempt };
        }
        Timeout::Retry(Fetch {
            wheel: wheel.clone(),
            instance,
            attempt: attempt + 1,
            timeout_s: self.policy.first_timeout_s * f64::from(1u32 << attempt.min(16)),
            delay_s: self.policy.retry_delay_s,
        })
    }

    /// Checks an announcement, then admits it at `now`. `Ok(true)` when
    /// the model depends on what changed.
    ///
    /// # Errors
    ///
    /// Why it was refused (nothing changes).
    pub fn admit(
        &mut self,
        robot: &RobotId,
        body: &BodyParams,
        info: WheelInfo,
        now: f64,
    ) -> Result<bool, Refusal> {
        self.roster.check(robot, body, &info)?;
        Ok(self.roster.admit(info, now))
    }

    /// A state of `wheel` arrived at `now` (the body's clock).
    ///
    /// Fix (forged-state lock-out): states were ordered by seq and stamp,
    /// so three forged states with seq 2^63 and stamp 1e300 made the body
    /// drop every later real state for good. Order is by seq alone, a jump
    /// far ahead is refused without moving the order, and once the newest
    /// accepted state is older than the watchdog's limit any valid state
    /// starts a new stream.
    pub fn state(&mut self, wheel: &WheelId, state: WheelState, now: f64) -> StateTaken {
        let limit = self.watchdog_periods;
        let Some(e) = self.roster.get_mut(wheel) else {
            return StateTaken::Unknown;
        };
        if state.instance != e.info.instance {
            return StateTaken::OtherInstance;
        }
        let expired = now - e.heard_at > limit * e.state_period();
        if let Some(last) = e.state.filter(|_| !expired) {
            if state.seq <= last.seq {
                return StateTaken::Refused(format!(
                    "{wheel}: seq {} is not after {} (reordered, repeated or forged)",
                    state.seq, last.seq
                ));
            }
            if state.seq - last.seq > MAX_SEQ_JUMP {
                return StateTaken::Refused(format!(
                    "{wheel}: seq {} jumps more than {MAX_SEQ_JUMP} past {} (forged or corrupt)",
                    state.seq, last.seq
                ));
            }
        }
        let fetch = (state.info_rev != e.info.rev).then(|| Fetch {
            wheel: wheel.clone(),
            instance: e.info.instance,
            attempt: 1,
            timeout_s: self.policy.first_timeout_s,
            delay_s: 0.0,
        });
        let flags_changed = state.failures != e.info.failures;
        if flags_changed {
            e.info.failures = state.failures;
        }
        e.state = Some(state);
        e.heard_at = now;
        let back = !e.online;
        e.online = true;
        StateTaken::Taken {
            fetch,
            back,
            flags_changed,
        }
    }

    /// The watchdog at `now` (called every control tick): wheels silent
    /// past the limit are lost and marked offline, unless the body itself
    /// did not look for longer than that limit (its own stall), or all of
    /// them (two or more) went silent in the same check, which is a link
    /// stall the body holds through: see [`Silence`]. A hold longer than
    /// [`STALL_HOLD_S`] loses them after all.
    pub fn watch(&mut self, now: f64) -> Silence {
        let limit = self.watchdog_periods;
        let gap = self.last_watch.replace(now).map_or(0.0, |t| now - t);
        let shortest = self
            .roster
            .entries()
            .filter(|e| e.online)
            .map(|e| limit * e.state_period())
            .fold(f64::INFINITY, f64::min);
        if self.stall.is_none() && gap > shortest {
            for e in self.roster.entries_mut().filter(|e| e.online) {
                e.heard_at = e.heard_at.max(now);
            }
            return Silence::BodyStalled { gap_s: gap };
        }
        let silent = |e: &Entry| e.online && now - e.heard_at > limit * e.state_period();
        if let Some((newest, seen)) = self.stall {
            let heard = self
                .roster
                .entries()
                .any(|e| e.online && e.heard_at > newest);
            if heard {
                self.stall = None;
                for e in self.roster.entries_mut().filter(|e| e.online) {
                    e.heard_at = e.heard_at.max(now);
                }
                return Silence::Resumed { held_s: now - seen };
            }
            if now - seen <= STALL_HOLD_S {
                return Silence::Quiet;
            }
            self.stall = None;
        } else {
            let online = self.roster.entries().filter(|e| e.online).count();
            let quiet: Vec<f64> = self
                .roster
                .entries()
                .filter(|e| silent(e))
                .map(|e| e.heard_at)
                .collect();
            if online >= 2 && quiet.len() == online {
                let newest = quiet.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                self.stall = Some((newest, now));
                return Silence::Stalled {
                    wheels: online,
                    silent_s: now - newest,
                };
            }
        }
        let mut lost = Vec::new();
        for e in self.roster.entries_mut() {
            if silent(e) {
                e.online = false;
                lost.push((e.info.id.clone(), now - e.heard_at));
            }
        }
        if lost.is_empty() {
            Silence::Quiet
        } else {
            Silence::Lost(lost)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use newheel_schemas::{FailureFlags, Mount, PROTOCOL_VERSION, WheelLimits};

    fn id(s: &str) -> WheelId {
        WheelId::new(s).unwrap()
    }

    fn info(w: &str, inst: u64) -> WheelInfo {
        WheelInfo {
            protocol: PROTOCOL_VERSION,
            id: id(w),
            instance: InstanceId(inst),
            robot: RobotId::new("r").unwrap(),
            mount: Mount {
                x: 0.3,
                y: 0.0,
                yaw: 0.0,
            },
            limits: WheelLimits::default(),
            failures: FailureFlags::HEALTHY,
            state_period: 0.02,
            rev: 1,
            detections: vec![],
        }
    }

    /// The fetch back-off: 100, 200, 400, 800 ms after a 10 ms pause, then
    /// the token is given up; a fetch for a token that went, or for a
    /// process already admitted, is moot.
    #[test]
    fn info_fetches_back_off_and_give_up() {
        let mut d = Discovery::new(FetchPolicy::default(), 3.0);
        let f = d.token_put(&id("w1"), InstanceId(7)).unwrap();
        assert_eq!((f.attempt, f.timeout_s, f.delay_s), (1, 0.1, 0.0));
        let mut timeouts = vec![];
        let mut attempt = 1;
        loop {
            match d.info_timeout(&id("w1"), InstanceId(7), attempt) {
                Timeout::Retry(f) => {
                    assert_eq!(f.delay_s, 0.01);
                    timeouts.push(f.timeout_s);
                    attempt = f.attempt;
                }
                Timeout::GiveUp { attempts } => {
                    assert_eq!(attempts, 5);
                    break;
                }
                Timeout::Moot => panic!("moot"),
            }
        }
        assert_eq!(timeouts, [0.2, 0.4, 0.8, 1.6]);
        d.token_gone(&id("w1"), InstanceId(7));
        assert_eq!(d.info_timeout(&id("w1"), InstanceId(7), 1), Timeout::Moot);
        d.token_put(&id("w2"), InstanceId(8));
        let r = RobotId::new("r").unwrap();
        d.admit(&r, &BodyParams::default(), info("w2", 8), 0.0)
            .unwrap();
        assert_eq!(d.info_timeout(&id("w2"), InstanceId(8), 1), Timeout::Moot);
    }

    #[test]
    fn a_silent_wheel_is_lost_once_and_back_with_its_next_state() {
        let mut d = Discovery::new(FetchPolicy::default(), 3.0);
        d.token_put(&id("w1"), InstanceId(7));
        let r = RobotId::new("r").unwrap();
        d.admit(&r, &BodyParams::default(), info("w1", 7), 0.0)
            .unwrap();
        assert_eq!(d.watch(0.05), Silence::Quiet);
        assert!(matches!(d.watch(0.07), Silence::Lost(l) if l.len() == 1));
        assert_eq!(d.watch(0.2), Silence::Quiet, "once");
        let st = state(7, 1);
        assert!(matches!(
            d.state(&id("w1"), st, 0.3),
            StateTaken::Taken { back: true, .. }
        ));
        let other = WheelState {
            instance: InstanceId(9),
            ..st
        };
        assert_eq!(d.state(&id("w1"), other, 0.31), StateTaken::OtherInstance);
        assert!(matches!(
            d.state(&id("w1"), st, 0.32),
            StateTaken::Refused(_)
        ));
    }

    fn state(instance: u64, seq: u64) -> WheelState {
        WheelState {
            yaw_rate: None,
            hw_ignored: 0,
            instance: InstanceId(instance),
            seq,
            stamp: 0.0,
            heading: 0.0,
            speed: 0.0,
            heading_rate: 0.0,
            current: 0.0,
            setpoint_seq: 0,
            holding: true,
            failures: FailureFlags::HEALTHY,
            info_rev: 1,
            refused: 0,
        }
    }

    /// Four wheels heard from until 1.005 s (the body's clock).
    fn four_wheels() -> Discovery {
        let mut d = Discovery::new(FetchPolicy::default(), 3.0);
        let r = RobotId::new("r").unwrap();
        for k in 1..=4u64 {
            let w = format!("w{k}");
            d.token_put(&id(&w), InstanceId(k));
            let mut i = info(&w, k);
            i.mount.x = 0.1 * k as f64;
            d.admit(&r, &BodyParams::default(), i, 0.0).unwrap();
            assert!(matches!(
                d.state(&id(&w), state(k, 1), 1.005),
                StateTaken::Taken { .. }
            ));
        }
        d
    }

    /// Regression (the demo on a loaded machine: "lost (no state for
    /// 81 ms)" four times within a millisecond, then a rediscovery storm):
    /// every wheel silent in the same check is a stall the body holds
    /// through; the first state ends it and nobody was ever offline.
    /// The watchdog's checks every 10 ms from `from` to `to` s (the body
    /// ticking): what each found that was not quiet.
    fn watch_until(d: &mut Discovery, from: f64, to: f64) -> Vec<(f64, Silence)> {
        let mut found = vec![];
        let mut k = 0;
        loop {
            let t = from + 0.01 * f64::from(k);
            if t > to + 1e-9 {
                return found;
            }
            let s = d.watch(t);
            if s != Silence::Quiet {
                found.push((t, s));
            }
            k += 1;
        }
    }

    /// A body frozen for 150 ms (SIGSTOP) finds its wheels silent for
    /// 150 ms when it thaws, some of whose queued states it may already
    /// have taken: the silence is its own, and nobody is lost.
    #[test]
    fn a_body_that_did_not_run_for_150_ms_loses_no_wheel() {
        let mut d = four_wheels();
        assert!(watch_until(&mut d, 1.0, 1.04).is_empty());
        // One wheel's queued state was taken before the first check.
        d.state(&id("w1"), state(1, 2), 1.195);
        let Silence::BodyStalled { gap_s } = d.watch(1.195) else {
            panic!("no body stall");
        };
        assert!((gap_s - 0.155).abs() < 1e-6, "{gap_s}");
        assert!(d.roster().entries().all(|e| e.online));
        for k in 1..=3 {
            d.state(&id(&format!("w{k}")), state(k, 3), 1.24);
        }
        // w4 stays silent: lost one watchdog period after the thaw.
        let found = watch_until(&mut d, 1.2, 1.28);
        let (t, Silence::Lost(lost)) = &found[0] else {
            panic!("{found:?}");
        };
        assert!((t - 1.26).abs() < 1e-6, "{t}");
        assert_eq!(lost.len(), 1);
        assert_eq!(lost[0].0, id("w4"));
    }

    #[test]
    fn four_wheels_silent_at_once_are_a_stall_not_four_failures() {
        let mut d = four_wheels();
        let found = watch_until(&mut d, 1.0, 1.15);
        let [(t, Silence::Stalled { wheels, silent_s })] = found.as_slice() else {
            panic!("not a stall: {found:?}");
        };
        let (wheels, silent_s) = (*wheels, *silent_s);
        assert!((t - 1.07).abs() < 1e-6, "{t}");
        assert_eq!(wheels, 4);
        assert!((silent_s - 0.065).abs() < 1e-6);
        assert!(d.stalled());
        assert!(watch_until(&mut d, 1.16, 1.2).is_empty(), "holding");
        assert!(d.roster().entries().all(|e| e.online));
        // One wheel speaks: the hold ends, and the other three get a
        // fresh watchdog period rather than being lost at once.
        d.state(&id("w2"), state(2, 2), 1.21);
        let Silence::Resumed { held_s } = d.watch(1.22) else {
            panic!("not resumed");
        };
        assert!((held_s - 0.15).abs() < 1e-6);
        assert!(!d.stalled());
        // A wheel that stays silent past its fresh period is lost alone.
        for k in 1..=3 {
            d.state(&id(&format!("w{k}")), state(k, 3), 1.265);
        }
        assert_eq!(d.watch(1.27), Silence::Quiet);
        let Silence::Lost(lost) = d.watch(1.29) else {
            panic!("w4 not lost");
        };
        assert_eq!(lost.len(), 1);
        assert_eq!(lost[0].0, id("w4"));
    }

    /// A stall that outlasts the hold is an outage: the wheels are lost.
    #[test]
    fn a_stall_longer_than_the_hold_loses_the_wheels() {
        let mut d = four_wheels();
        let found = watch_until(&mut d, 1.0, 1.2 + STALL_HOLD_S);
        let [(_, Silence::Stalled { .. }), (t, Silence::Lost(lost))] = found.as_slice() else {
            panic!("{found:?}");
        };
        let end = 1.07 + STALL_HOLD_S;
        assert!(*t > end - 0.011 && *t < end + 0.011, "{t}");
        assert_eq!(lost.len(), 4);
        assert!(!d.stalled());
        assert!(d.roster().entries().all(|e| !e.online));
    }

    /// One wheel of four going silent is that wheel's failure, not a stall.
    #[test]
    fn one_silent_wheel_of_four_is_lost_at_once() {
        let mut d = four_wheels();
        for k in 1..=3u64 {
            d.state(&id(&format!("w{k}")), state(k, 2), 1.05);
        }
        let found = watch_until(&mut d, 1.0, 1.1);
        let [(_, Silence::Lost(lost))] = found.as_slice() else {
            panic!("w4 not lost: {found:?}");
        };
        assert_eq!(lost.len(), 1);
        assert!(!d.stalled());
    }
}
