//! Operator commands (`newheel/<robot>/cmd`). Every command is validated
//! in full before anything changes: a refused command changes nothing.

use newheel_core::geom::wrap_angle;
use newheel_core::strategy::solve_mode;
use newheel_schemas::bounds::Sig;
use newheel_schemas::{
    Command, CommandReply, DriveCommand, ErrorCode, FailureFlags, FailureKind, Pose2, Validate,
    WheelId,
};

use crate::core::{BodyAction, BodyCore, Motion, RefusalKind};

impl BodyCore {
    /// Checks a drive or cmd_vel twist: finite and within the configured
    /// speed and yaw-rate bounds.
    pub fn check_drive(&self, d: &DriveCommand) -> Result<(), CommandReply> {
        d.validate()
            .map_err(|e| CommandReply::error(ErrorCode::OutOfRange, e.to_string()))?;
        let t = d.twist();
        let v = t.vx.hypot(t.vy);
        if v > self.cfg.max_speed {
            return Err(CommandReply::error(
                ErrorCode::OutOfRange,
                format!(
                    "speed {} m/s is over the limit of {} m/s",
                    Sig(v),
                    Sig(self.cfg.max_speed)
                ),
            ));
        }
        if t.wz.abs() > self.cfg.max_yaw_rate {
            return Err(CommandReply::error(
                ErrorCode::OutOfRange,
                format!(
                    "yaw rate {} rad/s is over the limit of {} rad/s",
                    Sig(t.wz),
                    Sig(self.cfg.max_yaw_rate)
                ),
            ));
        }
        Ok(())
    }

    fn known_wheel(&self, wheel: &WheelId) -> Result<(), CommandReply> {
        match self.roster.get(wheel) {
            Some(e) if !e.ejected => Ok(()),
            Some(_) => Err(CommandReply::error(
                ErrorCode::UnknownWheel,
                format!("wheel {wheel} was ejected"),
            )),
            None => {
                let known: Vec<String> = self
                    .roster
                    .entries()
                    .filter(|e| !e.ejected)
                    .map(|e| e.info.id.to_string())
                    .collect();
                Err(CommandReply::error(
                    ErrorCode::UnknownWheel,
                    format!(
                        "robot {} has no wheel {wheel} (it has: {})",
                        self.cfg.robot,
                        if known.is_empty() {
                            "none".to_owned()
                        } else {
                            known.join(", ")
                        }
                    ),
                ))
            }
        }
    }

    fn mobile(&self) -> Result<(), CommandReply> {
        match self.solution() {
            None => Err(CommandReply::error(
                ErrorCode::Infeasible,
                format!("robot {} has no wheels online", self.cfg.robot),
            )),
            Some(s) if s.dof() == 0 => Err(CommandReply::error(
                ErrorCode::Infeasible,
                format!(
                    "robot {} is immobile in its current configuration",
                    self.cfg.robot
                ),
            )),
            Some(_) => Ok(()),
        }
    }

    fn mode_detail(&self) -> String {
        match self.solution() {
            Some(s) => format!("mode {} ({} DOF)", s.mode.as_str(), s.dof()),
            None => "no wheels".to_owned(),
        }
    }

    /// Handles a command at body time `now` s and returns the reply. On
    /// success the effect reaches the wheels at once (an extra tick).
    pub fn command(&mut self, now: f64, cmd: Command, out: &mut Vec<BodyAction>) -> CommandReply {
        self.now = now;
        // The decoder checks ranges already; in-process callers (the
        // simulator's fast mode) get the same checks here.
        let reply = match cmd.validate() {
            Err(e) => CommandReply::error(ErrorCode::OutOfRange, e.to_string()),
            Ok(()) => match self.apply(now, cmd, out) {
                Ok(r) | Err(r) => r,
            },
        };
        match &reply {
            CommandReply::Ack { .. } => self.tick_now(now, out),
            CommandReply::Error { .. } => {
                let c = RefusalKind::Command.counter(&mut self.refused);
                *c = c.saturating_add(1);
            }
        }
        reply
    }

    fn apply(
        &mut self,
        now: f64,
        cmd: Command,
        out: &mut Vec<BodyAction>,
    ) -> Result<CommandReply, CommandReply> {
        match cmd {
            Command::Drive(d) => {
                self.check_drive(&d)?;
                self.mobile()?;
                self.goal = None;
                self.goal_reached = false;
                self.motion = Motion::Drive {
                    twist: d.twist(),
                    until: d.duration.map(|s| now + s),
                };
                Ok(CommandReply::ack(format!(
                    "driving vx {:.3} m/s, vy {:.3} m/s, wz {:.3} rad/s{}; {}",
                    d.vx,
                    d.vy,
                    d.wz,
                    d.duration
                        .map(|s| format!(" for {s} s"))
                        .unwrap_or_default(),
                    self.mode_detail()
                )))
            }
            Command::Goto(g) => {
                // In range (checked above); the heading is wrapped.
                let pose = Pose2 {
                    x: g.x,
                    y: g.y,
                    theta: wrap_angle(g.theta),
                };
                self.mobile()?;
                self.goal = Some(pose);
                self.goal_reached = false;
                self.motion = Motion::Goal;
                self.planner.reset();
                self.planner.set_last(self.last_cmd);
                Ok(CommandReply::ack(format!(
                    "going to ({:.3}, {:.3}, {:.3}); {}",
                    pose.x,
                    pose.y,
                    pose.theta,
                    self.mode_detail()
                )))
            }
            Command::Stop => {
                self.goal = None;
                self.goal_reached = false;
                self.motion = Motion::Idle;
                self.planner.reset();
                Ok(CommandReply::ack("stopping"))
            }
            Command::Mode(m) => {
                if let Some(model) = self.model() {
                    solve_mode(model, m.mode, m.icr, self.cfg.terrain)
                        .map_err(|e| CommandReply::error(ErrorCode::Infeasible, e.to_string()))?;
                }
                self.request = m.mode;
                self.icr = m.icr;
                self.reconfigure(out, &format!("mode {} requested", m.mode.as_str()));
                Ok(CommandReply::ack(self.mode_detail()))
            }
            Command::Fail(f) => {
                self.known_wheel(&f.wheel)?;
                let entry = self.roster.get(&f.wheel);
                // A declared steering failure holds the wheel's current angle.
                let angle = entry
                    .and_then(|e| {
                        e.state
                            .map(|s| newheel_core::geom::wrap_angle(s.heading - e.info.mount.yaw))
                    })
                    .unwrap_or(0.0);
                if let Some(e) = self.roster.get_mut(&f.wheel) {
                    let mut flags = e.operator;
                    if matches!(f.kind, FailureKind::Steer | FailureKind::Both)
                        && !flags.steer_failed
                    {
                        f.kind.apply(&mut flags, angle);
                    } else {
                        let keep = flags.steer_angle;
                        f.kind.apply(&mut flags, keep);
                    }
                    e.operator = flags;
                }
                self.log_fault(
                    Some(f.wheel.clone()),
                    Some(f.kind),
                    format!(
                        "{} {} failure declared by an operator",
                        f.wheel,
                        f.kind.as_str()
                    ),
                );
                self.reconfigure(out, &format!("{} {} failed", f.wheel, f.kind.as_str()));
                Ok(CommandReply::ack(self.mode_detail()))
            }
            Command::Repair(w) => {
                self.known_wheel(&w.wheel)?;
                if let Some(e) = self.roster.get_mut(&w.wheel) {
                    e.operator = FailureFlags::HEALTHY;
                    e.detected = FailureFlags::HEALTHY;
                }
                let still = self
                    .roster
                    .get(&w.wheel)
                    .is_some_and(|e| e.info.failures.any());
                self.log_fault(
                    Some(w.wheel.clone()),
                    None,
                    format!("{} repaired by an operator", w.wheel),
                );
                self.reconfigure(out, &format!("{} repaired", w.wheel));
                Ok(CommandReply::ack(format!(
                    "{}{}",
                    self.mode_detail(),
                    if still {
                        format!("; {} still reports a hardware failure", w.wheel)
                    } else {
                        String::new()
                    }
                )))
            }
            Command::SetPose(p) => {
                let p = Pose2 {
                    theta: wrap_angle(p.theta),
                    ..p
                };
                self.set_pose(p);
                self.planner.reset();
                Ok(CommandReply::ack(format!(
                    "odometry set to ({:.3}, {:.3}, {:.3})",
                    p.x, p.y, p.theta
                )))
            }
            Command::Eject(w) => {
                self.known_wheel(&w.wheel)?;
                let remaining = self
                    .roster
                    .entries()
                    .filter(|e| !e.ejected && e.info.id != w.wheel)
                    .count();
                if remaining == 0 {
                    return Err(CommandReply::error(
                        ErrorCode::Infeasible,
                        format!(
                            "refusing to eject {}: it is the robot's last wheel",
                            w.wheel
                        ),
                    ));
                }
                if let Some(e) = self.roster.get_mut(&w.wheel) {
                    e.ejected = true;
                }
                self.log_fault(Some(w.wheel.clone()), None, format!("{} ejected", w.wheel));
                out.push(BodyAction::Release {
                    wheel: w.wheel.clone(),
                });
                self.reconfigure(out, &format!("{} ejected", w.wheel));
                Ok(CommandReply::ack(format!(
                    "{} ejected; {}",
                    w.wheel,
                    self.mode_detail()
                )))
            }
        }
    }
}
