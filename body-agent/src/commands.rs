//! Operator commands (`newheel/<robot>/cmd`). Every command is validated
//! in full before anything changes: a refused command changes nothing.

use newheel_core::geom::wrap_angle;
use newheel_schemas::bounds::Sig;
use newheel_schemas::{
    Command, CommandReply, DriveCommand, ErrorCode, FailCommand, FailureFlags, FailureKind,
    GotoCommand, ModeCommand, Pose2, Validate, WheelId,
};

use crate::core::BodyCore;
use crate::event::BodyAction;
use crate::faults::RefusalKind;

type Reply = Result<CommandReply, CommandReply>;

impl BodyCore {
    /// Checks a drive or cmd_vel twist: in range, and within the
    /// configured speed and yaw-rate bounds.
    ///
    /// # Errors
    ///
    /// The refusal to send back.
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
        let roster = self.discovery.roster();
        match roster.get(wheel) {
            Some(e) if !e.ejected => Ok(()),
            Some(_) => Err(CommandReply::error(
                ErrorCode::UnknownWheel,
                format!("wheel {wheel} was ejected"),
            )),
            None => {
                let known: Vec<String> = roster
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
            CommandReply::Error { .. } => self.faults.count(RefusalKind::Command),
        }
        reply
    }

    fn apply(&mut self, now: f64, cmd: Command, out: &mut Vec<BodyAction>) -> Reply {
        match cmd {
            Command::Drive(d) => self.drive(now, d),
            Command::Goto(g) => self.goto(g),
            Command::Stop => {
                self.intent.stop();
                Ok(CommandReply::ack("stopping"))
            }
            Command::Mode(m) => self.mode(m, out),
            Command::Fail(f) => self.fail(f, out),
            Command::Repair(w) => self.repair(&w.wheel, out),
            Command::SetPose(p) => {
                let p = Pose2 {
                    theta: wrap_angle(p.theta),
                    ..p
                };
                self.set_pose(p);
                self.intent.reset_planner();
                Ok(CommandReply::ack(format!(
                    "odometry set to ({:.3}, {:.3}, {:.3})",
                    p.x, p.y, p.theta
                )))
            }
            Command::Eject(w) => self.eject(&w.wheel, out),
        }
    }

    fn drive(&mut self, now: f64, d: DriveCommand) -> Reply {
        self.check_drive(&d)?;
        self.mobile()?;
        self.intent.drive(d.twist(), d.duration.map(|s| now + s));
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

    fn goto(&mut self, g: GotoCommand) -> Reply {
        self.mobile()?;
        // In range (checked before); the heading is wrapped.
        let pose = Pose2 {
            x: g.x,
            y: g.y,
            theta: wrap_angle(g.theta),
        };
        self.intent.go_to(pose);
        Ok(CommandReply::ack(format!(
            "going to ({:.3}, {:.3}, {:.3}); {}",
            pose.x,
            pose.y,
            pose.theta,
            self.mode_detail()
        )))
    }

    fn mode(&mut self, m: ModeCommand, out: &mut Vec<BodyAction>) -> Reply {
        self.reconfig
            .check_mode(m.mode, m.icr)
            .map_err(|e| CommandReply::error(ErrorCode::Infeasible, e.to_string()))?;
        self.reconfig.request_mode(m.mode, m.icr);
        self.reconfigure(out, &format!("mode {} requested", m.mode.as_str()));
        Ok(CommandReply::ack(self.mode_detail()))
    }

    fn fail(&mut self, f: FailCommand, out: &mut Vec<BodyAction>) -> Reply {
        self.known_wheel(&f.wheel)?;
        if let Some(e) = self.discovery.roster_mut().get_mut(&f.wheel) {
            // A declared steering failure holds the wheel's current angle.
            let angle = e
                .state
                .map_or(0.0, |s| wrap_angle(s.heading - e.info.mount.yaw));
            let mut flags = e.operator;
            if matches!(f.kind, FailureKind::Steer | FailureKind::Both) && !flags.steer_failed {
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

    fn repair(&mut self, wheel: &WheelId, out: &mut Vec<BodyAction>) -> Reply {
        self.known_wheel(wheel)?;
        let mut still = false;
        if let Some(e) = self.discovery.roster_mut().get_mut(wheel) {
            e.operator = FailureFlags::HEALTHY;
            e.detected = FailureFlags::HEALTHY;
            still = e.info.failures.any();
        }
        self.log_fault(
            Some(wheel.clone()),
            None,
            format!("{wheel} repaired by an operator"),
        );
        self.reconfigure(out, &format!("{wheel} repaired"));
        Ok(CommandReply::ack(format!(
            "{}{}",
            self.mode_detail(),
            if still {
                format!("; {wheel} still reports a hardware failure")
            } else {
                String::new()
            }
        )))
    }

    fn eject(&mut self, wheel: &WheelId, out: &mut Vec<BodyAction>) -> Reply {
        self.known_wheel(wheel)?;
        let roster = self.discovery.roster_mut();
        let remaining = roster
            .entries()
            .filter(|e| !e.ejected && &e.info.id != wheel)
            .count();
        if remaining == 0 {
            return Err(CommandReply::error(
                ErrorCode::Infeasible,
                format!("refusing to eject {wheel}: it is the robot's last wheel"),
            ));
        }
        // A body that would tip without the wheel keeps it (issue 17).
        if let Some(model) = self.reconfig.control().map(|c| c.model())
            && model.index_of(wheel).is_some()
            && let Err(unstable) = newheel_core::stability::check_ejection(
                model,
                wheel,
                model.body().stability_margin_m,
            )
        {
            self.log_fault(
                Some(wheel.clone()),
                None,
                format!("ejection refused: {unstable}"),
            );
            return Err(CommandReply::error(
                ErrorCode::Infeasible,
                format!("refusing: {unstable}; it is kept and dragged"),
            ));
        }
        let roster = self.discovery.roster_mut();
        if let Some(e) = roster.get_mut(wheel) {
            e.ejected = true;
        }
        self.log_fault(Some(wheel.clone()), None, format!("{wheel} ejected"));
        out.push(BodyAction::Release {
            wheel: wheel.clone(),
        });
        self.reconfigure(out, &format!("{wheel} ejected"));
        Ok(CommandReply::ack(format!(
            "{wheel} ejected; {}",
            self.mode_detail()
        )))
    }
}
