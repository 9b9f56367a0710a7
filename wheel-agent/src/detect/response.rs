//! What healthy motors do with the commands as they were sent: each
//! command acts from the moment it was sent until the next one, through
//! the motor's first-order response. The detectors compare the readings
//! with this, not with the newest command alone: a wheel commands its
//! motors on every reading and again on every setpoint, and a setpoint
//! that lands just before a reading has acted for a sliver of the time
//! since the reading before.

/// The time constants and limits of the healthy response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Motors {
    /// Steering rate response, s.
    pub steer_tau_s: f64,
    /// Drive speed response, s.
    pub drive_tau_s: f64,
    /// Drive acceleration limit, m/s².
    pub max_accel: f64,
}

/// The model, advanced on the wheel's own clock.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct Response {
    /// Wheel time the model stands at, s (`None` before the first event).
    at: Option<f64>,
    /// The commanded steering rate in force since `at`, rad/s.
    steer_u: f64,
    /// The commanded rim speed in force since `at`, m/s.
    drive_u: f64,
    /// The steering rate a healthy motor has at `at`, rad/s.
    pub steer_rate: f64,
    /// Since the last [`Response::take_steer`]: the travel a healthy motor
    /// made, rad, and the commanded rate's integral, rad.
    steer_travel: f64,
    steer_commanded: f64,
    /// The rim speed a healthy drive has at `at`, m/s (`None` until seen).
    pub drive_speed: Option<f64>,
}

impl Response {
    /// Follows the commands in force up to wheel time `to` s (never back).
    pub fn advance(&mut self, to: f64, m: &Motors) {
        let Some(at) = self.at.replace(to) else {
            return;
        };
        let h = to - at;
        if !(h > 0.0 && h.is_finite()) {
            // Out of order or a clock step: stand at the later time.
            self.at = Some(at.max(to));
            return;
        }
        let u = self.steer_u;
        let decay = (-h / m.steer_tau_s.max(1e-6)).exp();
        self.steer_travel += u * h + (self.steer_rate - u) * m.steer_tau_s * (1.0 - decay);
        self.steer_commanded += u * h;
        self.steer_rate = u + (self.steer_rate - u) * decay;
        if let Some(v) = self.drive_speed {
            let u = self.drive_u;
            let decay = (-h / m.drive_tau_s.max(1e-6)).exp();
            let step = m.max_accel * h;
            self.drive_speed = Some(v + ((u - v) * (1.0 - decay)).clamp(-step, step));
        }
    }

    /// A command sent at wheel time `now` s: the ones before it have acted
    /// until then, this one acts from then on.
    pub fn command(&mut self, now: f64, steer_rate: f64, drive_speed: f64, m: &Motors) {
        self.advance(now, m);
        self.steer_u = steer_rate;
        self.drive_u = drive_speed;
    }

    /// The steering travel and commanded travel since the last call, rad;
    /// the next interval starts from zero.
    pub fn take_steer(&mut self) -> (f64, f64) {
        let t = (self.steer_travel, self.steer_commanded);
        self.steer_travel = 0.0;
        self.steer_commanded = 0.0;
        t
    }

    /// The steering is not judged (failed, holding, no usable reading): a
    /// healthy motor is taken to stand still from here.
    pub fn rest_steer(&mut self) {
        self.steer_rate = 0.0;
        self.take_steer();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const M: Motors = Motors {
        steer_tau_s: 0.03,
        drive_tau_s: 0.05,
        max_accel: 2.0,
    };

    #[test]
    fn each_command_acts_for_the_time_until_the_next() {
        let mut r = Response {
            steer_rate: 1.0,
            ..Response::default()
        };
        r.command(0.0, 1.0, 0.0, &M);
        r.command(0.018, 1.0, 0.0, &M);
        r.command(0.018, -1.0, 0.0, &M);
        r.advance(0.02, &M);
        let (travel, commanded) = r.take_steer();
        assert!((commanded - (0.018 - 0.002)).abs() < 1e-12, "{commanded}");
        // The motor was at +1 rad/s and lags the reversal.
        assert!(travel > commanded && travel < 0.02, "{travel}");
        assert_eq!(r.take_steer(), (0.0, 0.0));
    }

    #[test]
    fn piecewise_segments_compose_to_one() {
        let (mut a, mut b) = (Response::default(), Response::default());
        a.command(0.0, 2.0, 0.5, &M);
        b.command(0.0, 2.0, 0.5, &M);
        a.drive_speed = Some(0.0);
        b.drive_speed = Some(0.0);
        for k in 1..=10 {
            a.advance(k as f64 * 0.002, &M);
        }
        b.advance(0.02, &M);
        let (ta, tb) = (a.take_steer().0, b.take_steer().0);
        assert!((ta - tb).abs() < 1e-12, "{ta} vs {tb}");
        assert!((a.steer_rate - b.steer_rate).abs() < 1e-12);
        // The drive's acceleration limit binds (0.04 m/s in 20 ms) either
        // way: the same speed.
        for r in [a, b] {
            assert!((r.drive_speed.unwrap_or(0.0) - 0.04).abs() < 1e-12, "{r:?}");
        }
    }

    #[test]
    fn time_running_backwards_moves_nothing() {
        let mut r = Response::default();
        r.command(1.0, 3.0, 0.0, &M);
        r.advance(0.5, &M);
        assert_eq!(r.take_steer(), (0.0, 0.0));
        r.advance(1.01, &M);
        assert!(r.take_steer().1 > 0.0);
    }
}
