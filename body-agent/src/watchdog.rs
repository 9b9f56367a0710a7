//! The body's watchdog: wheels that go silent are lost and the robot
//! reconfigures, unless the silence is the body's own (it did not run:
//! nobody is lost), or every wheel went silent at once, which is the
//! body's link or a stall it could not see: then it holds (stops and
//! waits) and resumes with every wheel when states flow again (issue 18).

use newheel_schemas::Twist2;

use crate::core::BodyCore;
use crate::discovery::{STALL_HOLD_S, Silence};
use crate::event::BodyAction;

impl BodyCore {
    pub(crate) fn watchdog(&mut self, now: f64, out: &mut Vec<BodyAction>) {
        let lost = match self.discovery.watch(now) {
            Silence::Quiet => return,
            Silence::Lost(lost) => lost,
            Silence::Stalled { wheels, silent_s } => {
                let why = format!(
                    "link or body stall: all {wheels} wheels silent for {:.0} ms at once; \
                     holding (stopped) instead of reconfiguring, for up to {STALL_HOLD_S} s",
                    silent_s * 1e3
                );
                out.push(BodyAction::Warn(why.clone()));
                self.log_fault(None, None, why);
                return;
            }
            Silence::BodyStalled { gap_s } => {
                let why = format!(
                    "body stall: the body did not run for {:.0} ms (a frozen or starved \
                     process; the wheels kept their last setpoints); no wheel is lost for it",
                    gap_s * 1e3
                );
                out.push(BodyAction::Warn(why.clone()));
                self.log_fault(None, None, why);
                return;
            }
            Silence::Resumed { held_s } => {
                let why = format!(
                    "stall over: states flow again after {:.0} ms held; resuming with every wheel",
                    held_s * 1e3
                );
                out.push(BodyAction::Warn(why.clone()));
                self.log_fault(None, None, why);
                return;
            }
        };
        for (id, silent) in lost {
            out.push(BodyAction::Warn(format!(
                "{id}: lost (no state for {:.0} ms)",
                silent * 1e3
            )));
            self.log_fault(
                Some(id.clone()),
                None,
                format!("{id} lost: no state for {:.0} ms", silent * 1e3),
            );
            self.reconfigure(out, &format!("{id} lost"));
        }
    }

    /// A tick during a stall: every wheel is told to stand still (a hold
    /// that reaches them once the link is back), the planner does not
    /// move on, and the detectors rest (the states are stale).
    pub(crate) fn hold(&mut self, dt: f64, now: f64, out: &mut Vec<BodyAction>) {
        let measured = self.measurements();
        let gyros = self.gyros();
        let previous = self.intent.last_cmd();
        if let Some(tick) = self
            .reconfig
            .step(Twist2::ZERO, &measured, &gyros, previous, dt)
        {
            self.intent.realised(tick.realised);
            self.send_setpoints(now, tick.demands, out);
        }
    }
}
