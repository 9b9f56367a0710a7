//! Motion intent: what the robot is asked to do (a go-to goal, a drive, a
//! teleop `cmd_vel`, or nothing) and the twist that asks for this tick,
//! rate-limited, through the mode's own reading of a command and within
//! the body's speed limit. Pure, time passed in.

use nalgebra::Vector2;
use newheel_core::planner::{Planner, PlannerConfig, limit_speed, rate_limit};
use newheel_core::strategy::ModeSolution;
use newheel_schemas::{Pose2, Twist2};

/// A `cmd_vel` ticks the control at once (for teleop latency) unless the
/// last such extra tick is more recent than this, s; then as soon as this
/// much time has passed. At most 500 extra ticks a second however fast
/// `cmd_vel` arrives; teleop at its usual 10–100 Hz always acts at once.
pub const EXTRA_TICK_MIN_INTERVAL_S: f64 = 0.002;

/// What the robot is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Motion {
    /// Standing (or slowing down to stand).
    Idle,
    /// Going to the goal.
    Goal,
    /// Following a drive command, until `until` s if given.
    Drive {
        /// The twist, as commanded.
        twist: Twist2,
        /// When it ends, s.
        until: Option<f64>,
    },
    /// Following teleop, last heard at `at` s.
    CmdVel {
        /// The twist, as commanded.
        twist: Twist2,
        /// When it arrived, s.
        at: f64,
    },
}

/// The limits the intent is held to. SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntentLimits {
    /// Body acceleration for drive and teleop, m/s².
    pub max_accel: f64,
    /// Body yaw acceleration for drive and teleop, rad/s².
    pub max_yaw_accel: f64,
    /// A `cmd_vel` older than this stops the robot, s.
    pub cmd_vel_timeout: f64,
}

/// The motion-intent part of the body.
#[derive(Debug, Clone)]
pub struct Intent {
    limits: IntentLimits,
    planner: Planner,
    motion: Motion,
    goal: Option<Pose2>,
    goal_reached: bool,
    /// The twist realised last tick (about the origin).
    last_cmd: Twist2,
    /// A `cmd_vel` came too soon after a tick to tick at once: when the
    /// shell should tick for it, s.
    extra_tick_at: Option<f64>,
    /// When the last extra tick for a `cmd_vel` ran, s.
    last_extra_tick: Option<f64>,
}

/// What the intent says of one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wanted {
    /// The twist to realise, about the origin.
    pub twist: Twist2,
    /// The goal was reached in this tick.
    pub reached: Option<Pose2>,
}

impl Intent {
    /// Standing, with `planner` tuning and `limits`.
    pub fn new(planner: PlannerConfig, limits: IntentLimits) -> Self {
        Intent {
            limits,
            planner: Planner::new(planner),
            motion: Motion::Idle,
            goal: None,
            goal_reached: false,
            last_cmd: Twist2::ZERO,
            extra_tick_at: None,
            last_extra_tick: None,
        }
    }

    /// The planner's tuning (its speed limits are the body's).
    pub fn planner_config(&self) -> &PlannerConfig {
        self.planner.config()
    }

    /// What the robot is doing.
    pub fn motion(&self) -> Motion {
        self.motion
    }

    /// The go-to goal, if any.
    pub fn goal(&self) -> Option<Pose2> {
        self.goal
    }

    /// The last goal was reached.
    pub fn goal_reached(&self) -> bool {
        self.goal_reached
    }

    /// The twist realised last tick.
    pub fn last_cmd(&self) -> Twist2 {
        self.last_cmd
    }

    /// Goes to `goal`.
    pub fn go_to(&mut self, goal: Pose2) {
        self.goal = Some(goal);
        self.goal_reached = false;
        self.motion = Motion::Goal;
        self.planner.reset();
        self.planner.set_last(self.last_cmd);
    }

    /// Follows `twist` until `until` s.
    pub fn drive(&mut self, twist: Twist2, until: Option<f64>) {
        self.goal = None;
        self.goal_reached = false;
        self.motion = Motion::Drive { twist, until };
    }

    /// Stops and drops any goal.
    pub fn stop(&mut self) {
        self.goal = None;
        self.goal_reached = false;
        self.motion = Motion::Idle;
        self.planner.reset();
    }

    /// The odometry was reset: the planner starts afresh.
    pub fn reset_planner(&mut self) {
        self.planner.reset();
    }

    /// The robot cannot move: a goal or a drive is dropped rather than
    /// resumed, unasked, when wheels come back. The goal dropped, if any.
    pub fn abandon(&mut self) -> Option<Pose2> {
        let goal = self.goal.take();
        self.goal_reached = false;
        self.motion = Motion::Idle;
        goal
    }

    /// A teleop twist at `now`. Returns whether to tick at once: teleop
    /// latency, but at most every [`EXTRA_TICK_MIN_INTERVAL_S`] (then the
    /// tick is due at [`Intent::extra_tick_at`]).
    pub fn cmd_vel(&mut self, twist: Twist2, now: f64) -> bool {
        self.goal = None;
        self.goal_reached = false;
        self.motion = Motion::CmdVel { twist, at: now };
        match self.last_extra_tick {
            Some(t) if now - t < EXTRA_TICK_MIN_INTERVAL_S => {
                self.extra_tick_at = Some(t + EXTRA_TICK_MIN_INTERVAL_S);
                false
            }
            _ => {
                self.last_extra_tick = Some(now);
                true
            }
        }
    }

    /// When the shell should tick for a `cmd_vel` that came too soon.
    pub fn extra_tick_at(&self) -> Option<f64> {
        self.extra_tick_at
    }

    /// A tick ran at `now`: a pending extra tick is done.
    pub fn ticked(&mut self, now: f64) {
        if self.extra_tick_at.take().is_some() {
            self.last_extra_tick = Some(now);
        }
    }

    /// The twist for this tick at `now`, `dt` s after the last, in mode
    /// `sol` from odometry `pose`, within the body's speed limit measured
    /// at `centroid`.
    ///
    /// Fix (far ICR twice the speed limit): with an ICR of 1e300 (now
    /// refused beyond 1e4 m) the projected twist moved the robot at the
    /// wheels' own limit, twice the body's. The body's limit now holds
    /// after projection, whatever the mode and the centre.
    pub fn wanted(
        &mut self,
        now: f64,
        dt: f64,
        sol: &ModeSolution,
        pose: Pose2,
        centroid: Vector2<f64>,
    ) -> Wanted {
        let mut reached = None;
        let limited = |last: Twist2, t: Twist2, l: &IntentLimits| {
            rate_limit(last, t, l.max_accel, l.max_yaw_accel, dt)
        };
        let twist = match self.motion {
            Motion::Idle => limited(self.last_cmd, Twist2::ZERO, &self.limits),
            Motion::Goal => match self.goal {
                Some(goal) => {
                    let step = self.planner.step(pose, goal, sol, dt);
                    if step.reached() {
                        self.goal_reached = true;
                        self.motion = Motion::Idle;
                        reached = Some(goal);
                    }
                    step.twist
                }
                None => Twist2::ZERO,
            },
            Motion::Drive { twist, until } => {
                if until.is_some_and(|u| now >= u) {
                    self.motion = Motion::Idle;
                    limited(self.last_cmd, Twist2::ZERO, &self.limits)
                } else {
                    limited(self.last_cmd, sol.command_twist(twist, None), &self.limits)
                }
            }
            Motion::CmdVel { twist, at } => {
                if now - at > self.limits.cmd_vel_timeout {
                    self.motion = Motion::Idle;
                    limited(self.last_cmd, Twist2::ZERO, &self.limits)
                } else {
                    limited(self.last_cmd, sol.command_twist(twist, None), &self.limits)
                }
            }
        };
        let cfg = self.planner.config();
        Wanted {
            twist: limit_speed(twist, centroid, cfg.max_speed, cfg.max_yaw_rate),
            reached,
        }
    }

    /// The tick realised `twist`; with no model, it realised nothing.
    pub fn realised(&mut self, twist: Twist2) {
        if matches!(self.motion, Motion::Goal) {
            self.planner.set_last(twist);
        }
        self.last_cmd = twist;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn intent() -> Intent {
        Intent::new(
            PlannerConfig::default(),
            IntentLimits {
                max_accel: 1.0,
                max_yaw_accel: 3.0,
                cmd_vel_timeout: 0.5,
            },
        )
    }

    #[test]
    fn a_cmd_vel_flood_ticks_at_most_every_two_ms() {
        let mut i = intent();
        let t = Twist2 {
            vx: 0.1,
            vy: 0.0,
            wz: 0.0,
        };
        assert!(i.cmd_vel(t, 1.0));
        assert!(!i.cmd_vel(t, 1.0005));
        assert_eq!(i.extra_tick_at(), Some(1.0 + EXTRA_TICK_MIN_INTERVAL_S));
        i.ticked(1.002);
        assert_eq!(i.extra_tick_at(), None);
        assert!(!i.cmd_vel(t, 1.003), "the extra tick counts as the last");
        assert!(i.cmd_vel(t, 1.005));
    }

    #[test]
    fn abandoning_drops_the_goal_and_stands() {
        let mut i = intent();
        let g = Pose2 {
            x: 1.0,
            y: 0.0,
            theta: 0.0,
        };
        i.go_to(g);
        assert_eq!(i.abandon(), Some(g));
        assert_eq!(i.motion(), Motion::Idle);
        assert_eq!(i.goal(), None);
        assert_eq!(i.abandon(), None);
    }
}
