//! The body's book of wheels: which tokens are alive, which announcements
//! were admitted, which wheels are online, and what an operator declared.
//! Pure bookkeeping with validation; no I/O.

use std::collections::{BTreeMap, BTreeSet};

use newheel_core::model::{BodyParams, ModelError, RobotModel, Wheel};
use newheel_schemas::{
    Adaptation, Detector, FailureFlags, FailureKind, InstanceId, PROTOCOL_VERSION, RobotId,
    WheelId, WheelInfo, WheelState,
};

/// One admitted wheel.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// What it advertised.
    pub info: WheelInfo,
    /// Its latest state.
    pub state: Option<WheelState>,
    /// Body time the latest state (or the admission) arrived, s.
    pub heard_at: f64,
    /// Its state stream is fresh.
    pub online: bool,
    /// Failures an operator declared (merged with what it reports).
    pub operator: FailureFlags,
    /// Failures the body's detectors found (latched until a repair).
    pub detected: FailureFlags,
    /// The wheel's own detections already logged (detector, kind).
    pub logged: Vec<(Detector, FailureKind)>,
    /// What the last reconfiguration for its flags did, for the log entry
    /// of the detection behind it (which arrives with its info).
    pub adaptation: Option<Adaptation>,
    /// Ejected: no longer part of the model.
    pub ejected: bool,
}

impl Entry {
    /// Its failure flags as the model sees them: reported, declared or
    /// detected by the body (a reported stuck angle wins, then a declared
    /// one).
    pub fn failures(&self) -> FailureFlags {
        let r = self.info.failures;
        let o = self.operator;
        let d = self.detected;
        FailureFlags {
            steer_failed: r.steer_failed || o.steer_failed || d.steer_failed,
            steer_angle: if r.steer_failed {
                r.steer_angle
            } else if o.steer_failed {
                o.steer_angle
            } else {
                d.steer_angle
            },
            drive_failed: r.drive_failed || o.drive_failed || d.drive_failed,
        }
    }

    /// The wheel as the model sees it.
    pub fn wheel(&self) -> Wheel {
        Wheel {
            id: self.info.id.clone(),
            mount: self.info.mount,
            limits: self.info.limits,
            failures: self.failures(),
        }
    }

    /// The state period, clamped, s.
    pub fn state_period(&self) -> f64 {
        self.info.state_period.clamp(
            newheel_schemas::bounds::STATE_PERIOD_S.min,
            newheel_schemas::bounds::STATE_PERIOD_S.max,
        )
    }

    /// Part of the model: online and not ejected.
    pub fn active(&self) -> bool {
        self.online && !self.ejected
    }
}

/// Why an announcement was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// Another protocol version.
    #[error("protocol version {got}, this body speaks {PROTOCOL_VERSION}")]
    Protocol {
        /// What it speaks.
        got: u16,
    },
    /// It says it belongs to another robot.
    #[error("it announces itself for robot {0}")]
    WrongRobot(RobotId),
    /// Its info names another wheel than its key.
    #[error("its info names wheel {0}")]
    WrongId(WheelId),
    /// Another live instance already holds this id.
    #[error("duplicate wheel id: instance {existing} already announced it")]
    Duplicate {
        /// The admitted instance.
        existing: InstanceId,
    },
    /// Its token is no longer alive.
    #[error("its liveliness token is gone")]
    Stale,
    /// The robot model with it would be invalid (a NaN, a collision...).
    #[error("{0}")]
    Invalid(ModelError),
}

/// All wheels of one robot.
#[derive(Debug, Clone, Default)]
pub struct Roster {
    /// Live tokens per wheel id.
    alive: BTreeMap<WheelId, BTreeSet<InstanceId>>,
    /// Admitted wheels.
    entries: BTreeMap<WheelId, Entry>,
}

impl Roster {
    /// An empty roster.
    pub fn new() -> Self {
        Self::default()
    }

    /// A token appeared. Returns whether its info should be fetched.
    pub fn token_put(&mut self, wheel: &WheelId, instance: InstanceId) -> bool {
        let fresh = self
            .alive
            .entry(wheel.clone())
            .or_default()
            .insert(instance);
        // Fetch unless this exact instance is already admitted.
        fresh
            && self
                .entries
                .get(wheel)
                .is_none_or(|e| e.info.instance != instance)
    }

    /// A token vanished. Returns `Some(removed entry)` if it was the
    /// admitted instance, and the next live instance to fetch, if any.
    pub fn token_delete(
        &mut self,
        wheel: &WheelId,
        instance: InstanceId,
    ) -> (Option<Entry>, Option<InstanceId>) {
        if let Some(set) = self.alive.get_mut(wheel) {
            set.remove(&instance);
            if set.is_empty() {
                self.alive.remove(wheel);
            }
        }
        let removed = match self.entries.get(wheel) {
            Some(e) if e.info.instance == instance => self.entries.remove(wheel),
            _ => None,
        };
        let next = if removed.is_some() {
            self.alive.get(wheel).and_then(|s| s.iter().next().copied())
        } else {
            None
        };
        (removed, next)
    }

    /// Checks an announcement without admitting it.
    pub fn check(
        &self,
        robot: &RobotId,
        body: &BodyParams,
        info: &WheelInfo,
    ) -> Result<(), Refusal> {
        if info.protocol != PROTOCOL_VERSION {
            return Err(Refusal::Protocol { got: info.protocol });
        }
        if &info.robot != robot {
            return Err(Refusal::WrongRobot(info.robot.clone()));
        }
        if !self.is_alive(&info.id, info.instance) {
            return Err(Refusal::Stale);
        }
        if let Some(e) = self.entries.get(&info.id)
            && e.info.instance != info.instance
        {
            return Err(Refusal::Duplicate {
                existing: e.info.instance,
            });
        }
        // The model with it (and every other admitted, not ejected wheel,
        // online or not: a lost wheel still occupies its mount) must hold.
        let mut wheels: Vec<Wheel> = self
            .entries
            .values()
            .filter(|e| !e.ejected && e.info.id != info.id)
            .map(Entry::wheel)
            .collect();
        wheels.push(Wheel {
            id: info.id.clone(),
            mount: info.mount,
            limits: info.limits,
            failures: info.failures,
        });
        if !info.state_period.is_finite() || info.state_period <= 0.0 {
            return Err(Refusal::Invalid(ModelError::NotPositive {
                field: format!("wheels.{}.state_period", info.id),
                value: info.state_period,
            }));
        }
        RobotModel::new(robot.clone(), body.clone(), wheels)
            .map(|_| ())
            .map_err(Refusal::Invalid)
    }

    /// Admits (or refreshes) an announcement that [`Roster::check`]
    /// accepted, at body time `now`. Returns true if it changed anything the
    /// model depends on.
    pub fn admit(&mut self, info: WheelInfo, now: f64) -> bool {
        match self.entries.get_mut(&info.id) {
            Some(e) => {
                let changed = e.info.mount != info.mount
                    || e.info.limits != info.limits
                    || e.info.failures != info.failures;
                e.info = info;
                changed
            }
            None => {
                self.entries.insert(
                    info.id.clone(),
                    Entry {
                        info,
                        state: None,
                        heard_at: now,
                        online: true,
                        operator: FailureFlags::HEALTHY,
                        detected: FailureFlags::HEALTHY,
                        logged: Vec::new(),
                        adaptation: None,
                        ejected: false,
                    },
                );
                true
            }
        }
    }

    /// Process `instance` of `wheel` holds a live token.
    pub fn is_alive(&self, wheel: &WheelId, instance: InstanceId) -> bool {
        self.alive.get(wheel).is_some_and(|s| s.contains(&instance))
    }

    /// An admitted wheel.
    pub fn get(&self, wheel: &WheelId) -> Option<&Entry> {
        self.entries.get(wheel)
    }

    /// An admitted wheel, mutably.
    pub fn get_mut(&mut self, wheel: &WheelId) -> Option<&mut Entry> {
        self.entries.get_mut(wheel)
    }

    /// Every admitted wheel, in id order.
    pub fn entries(&self) -> impl Iterator<Item = &Entry> {
        self.entries.values()
    }

    /// Every admitted wheel, mutably.
    pub fn entries_mut(&mut self) -> impl Iterator<Item = &mut Entry> {
        self.entries.values_mut()
    }

    /// The wheels that make up the model now.
    pub fn model_wheels(&self) -> Vec<Wheel> {
        self.entries
            .values()
            .filter(|e| e.active())
            .map(Entry::wheel)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use newheel_schemas::{Mount, WheelLimits};

    fn info(id: &str, inst: u64, x: f64) -> WheelInfo {
        WheelInfo {
            protocol: PROTOCOL_VERSION,
            id: WheelId::new(id).unwrap(),
            instance: InstanceId(inst),
            robot: RobotId::new("r").unwrap(),
            mount: Mount {
                x,
                y: 0.0,
                yaw: 0.0,
            },
            limits: WheelLimits::default(),
            failures: FailureFlags::HEALTHY,
            state_period: 0.02,
            rev: 1,
            detections: Vec::new(),
        }
    }

    fn rid() -> RobotId {
        RobotId::new("r").unwrap()
    }

    #[test]
    fn admits_then_refuses_a_duplicate_and_a_collision() {
        let mut r = Roster::new();
        let b = BodyParams::default();
        let a = info("a", 1, 0.3);
        assert!(r.token_put(&a.id, a.instance));
        r.check(&rid(), &b, &a).unwrap();
        r.admit(a.clone(), 0.0);
        // Same id, other process.
        let dup = info("a", 2, 0.5);
        assert!(r.token_put(&dup.id, dup.instance));
        assert!(matches!(
            r.check(&rid(), &b, &dup),
            Err(Refusal::Duplicate { .. })
        ));
        // Another wheel on a's spot.
        let c = info("c", 3, 0.3);
        r.token_put(&c.id, c.instance);
        assert!(matches!(
            r.check(&rid(), &b, &c),
            Err(Refusal::Invalid(ModelError::SameSpot { .. }))
        ));
        // The admitted instance leaves: the duplicate's instance is next.
        let (gone, next) = r.token_delete(&a.id, a.instance);
        assert!(gone.is_some());
        assert_eq!(next, Some(InstanceId(2)));
    }

    #[test]
    fn refuses_wrong_robot_protocol_and_stale_tokens() {
        let mut r = Roster::new();
        let b = BodyParams::default();
        let mut i = info("a", 1, 0.3);
        assert!(matches!(r.check(&rid(), &b, &i), Err(Refusal::Stale)));
        r.token_put(&i.id, i.instance);
        i.protocol = 99;
        assert!(matches!(
            r.check(&rid(), &b, &i),
            Err(Refusal::Protocol { got: 99 })
        ));
        i.protocol = PROTOCOL_VERSION;
        i.robot = RobotId::new("other").unwrap();
        assert!(matches!(
            r.check(&rid(), &b, &i),
            Err(Refusal::WrongRobot(_))
        ));
        i.robot = rid();
        i.limits.radius = f64::NAN;
        assert!(matches!(
            r.check(&rid(), &b, &i),
            Err(Refusal::Invalid(ModelError::NotFinite { .. }))
        ));
    }

    #[test]
    fn repeated_puts_are_deduplicated() {
        let mut r = Roster::new();
        let a = info("a", 1, 0.3);
        assert!(r.token_put(&a.id, a.instance));
        assert!(!r.token_put(&a.id, a.instance));
        r.admit(a.clone(), 0.0);
        let (gone, _) = r.token_delete(&a.id, InstanceId(42));
        assert!(gone.is_none(), "a stale instance's delete removes nothing");
        assert!(r.get(&a.id).is_some());
    }
}
