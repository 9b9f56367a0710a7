//! Rate-limited reporting of refusals: a flood of bad input must not
//! become a flood of log lines.
//!
//! Each kind of refusal (a bad `cmd_vel`, a forged setpoint, a fake token)
//! logs its first occurrence at once, then at most one line per
//! [`RefusalLog::WINDOW_S`] with the count since the last line and the
//! latest reason: "refused 18,734 cmd_vel puts in the last 1 s: drive.vx
//! is not a finite number (NaN)". Pure bookkeeping with time passed in;
//! the caller decides where the lines go.

use std::fmt::Write as _;

/// One kind of refusal.
#[derive(Debug, Clone)]
struct Kind {
    /// What was refused, plural ("cmd_vel puts").
    what: &'static str,
    /// When its last line was written, s.
    logged_at: f64,
    /// Refusals since that line.
    pending: u64,
    /// The latest reason.
    reason: String,
}

/// Counts refusals per kind and says when to log them.
#[derive(Debug, Clone, Default)]
pub struct RefusalLog {
    kinds: Vec<Kind>,
}

/// `n` with thousands separators: 18,734.
pub fn thousands(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::with_capacity(digits.len() + digits.len() / 3);
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

impl RefusalLog {
    /// At most one line per kind per this many seconds.
    pub const WINDOW_S: f64 = 1.0;

    /// An empty log.
    pub fn new() -> Self {
        Self::default()
    }

    /// Notes one refusal of `what` (plural, e.g. "cmd_vel puts") at `now`
    /// s because of `reason`. Returns the line to log, if one is due.
    pub fn note(
        &mut self,
        now: f64,
        what: &'static str,
        reason: impl std::fmt::Display,
    ) -> Option<String> {
        let k = match self.kinds.iter().position(|k| k.what == what) {
            Some(i) => &mut self.kinds[i],
            None => {
                self.kinds.push(Kind {
                    what,
                    logged_at: now,
                    pending: 0,
                    reason: String::new(),
                });
                return Some(format!("refused {what}: {reason}"));
            }
        };
        k.pending += 1;
        k.reason.clear();
        let _ = write!(k.reason, "{reason}");
        Self::due(k, now)
    }

    /// The summary lines whose window has passed (call it periodically, so
    /// the count of a flood that stopped is still logged).
    pub fn flush(&mut self, now: f64) -> Vec<String> {
        self.kinds
            .iter_mut()
            .filter_map(|k| Self::due(k, now))
            .collect()
    }

    fn due(k: &mut Kind, now: f64) -> Option<String> {
        if k.pending == 0 || now - k.logged_at < Self::WINDOW_S {
            return None;
        }
        let line = format!(
            "refused {} {} in the last {:.0} s: {}",
            thousands(k.pending),
            k.what,
            (now - k.logged_at).max(Self::WINDOW_S),
            k.reason
        );
        k.pending = 0;
        k.logged_at = now;
        Some(line)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Regression (log flood): 100,000 NaN `cmd_vel` puts in 0.2 s wrote
    /// 18,700 WARN lines. Now: the first at once, then one summary.
    #[test]
    fn a_flood_of_refusals_logs_one_line_per_second_with_a_count() {
        let mut log = RefusalLog::new();
        let mut lines = Vec::new();
        for k in 0..100_000u32 {
            let t = f64::from(k) * 2e-6;
            lines.extend(log.note(t, "cmd_vel puts", "drive.vx is not a finite number (NaN)"));
        }
        assert_eq!(lines.len(), 1, "{lines:?}");
        assert_eq!(
            lines[0],
            "refused cmd_vel puts: drive.vx is not a finite number (NaN)"
        );
        assert!(
            log.flush(0.5).is_empty(),
            "not before the window has passed"
        );
        let summary = log.flush(1.0);
        assert_eq!(
            summary,
            vec![
                "refused 99,999 cmd_vel puts in the last 1 s: drive.vx is not a finite number (NaN)"
            ]
        );
        assert!(log.flush(5.0).is_empty(), "nothing new");
    }

    #[test]
    fn kinds_are_counted_apart() {
        let mut log = RefusalLog::new();
        assert!(log.note(0.0, "states", "a").is_some());
        assert!(log.note(0.1, "tokens", "b").is_some());
        assert!(log.note(0.2, "states", "c").is_none());
        let lines = log.flush(1.5);
        assert_eq!(lines, vec!["refused 1 states in the last 2 s: c"]);
        assert_eq!(thousands(1_234_567), "1,234,567");
        assert_eq!(thousands(12), "12");
    }
}
