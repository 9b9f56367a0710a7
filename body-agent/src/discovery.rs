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

/// The discovery part of the body.
#[derive(Debug, Clone, Default)]
pub struct Discovery {
    roster: Roster,
    policy: FetchPolicy,
    /// A wheel whose state is older than this many of its periods is lost.
    watchdog_periods: f64,
}

impl Discovery {
    /// Discovery with `policy`, losing wheels silent for `watchdog_periods`.
    pub fn new(policy: FetchPolicy, watchdog_periods: f64) -> Self {
        Discovery {
            roster: Roster::new(),
            policy,
            watchdog_periods,
        }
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

    /// The wheels silent past the watchdog's limit at `now`, each with how
    /// long it was silent, s; they are marked offline.
    pub fn lost(&mut self, now: f64) -> Vec<(WheelId, f64)> {
        let limit = self.watchdog_periods;
        let mut lost = Vec::new();
        for e in self.roster.entries_mut() {
            if e.online && now - e.heard_at > limit * e.state_period() {
                e.online = false;
                lost.push((e.info.id.clone(), now - e.heard_at));
            }
        }
        lost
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
        assert!(d.lost(0.05).is_empty());
        assert_eq!(d.lost(0.07).len(), 1);
        assert!(d.lost(0.2).is_empty(), "once");
        let st = WheelState {
            yaw_rate: None,
            hw_ignored: 0,
            instance: InstanceId(7),
            seq: 1,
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
        };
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
}
