//! Logging setup shared by every newheel binary.
//!
//! Logs go to stderr (stdout stays free for a binary's own output, e.g.
//! JSON), filtered by `RUST_LOG` with the usual `tracing-subscriber`
//! directive syntax. Without `RUST_LOG` (or with an invalid one) the filter
//! is [`DEFAULT_FILTER`]: everything at `info` except Zenoh, at `warn`
//! (its `info` level describes its own internals at length; failed
//! connections are still reported as warnings).

use std::io::IsTerminal;

use tracing_subscriber::EnvFilter;

/// The filter used when `RUST_LOG` is unset or invalid.
pub const DEFAULT_FILTER: &str = "info,zenoh=warn";

/// Installs the global `tracing` subscriber: human-readable lines on
/// stderr, coloured only when stderr is a terminal, filtered by `RUST_LOG`
/// (default [`DEFAULT_FILTER`]).
///
/// Safe to call more than once, and when another subscriber is already
/// installed (e.g. by a test harness): later calls do nothing.
pub fn init_logging() {
    let (filter, bad_rust_log) = match EnvFilter::try_from_default_env() {
        Ok(filter) => (filter, None),
        Err(err) => {
            // Unset is the normal case; only a set-but-invalid value is
            // worth reporting.
            let bad = std::env::var_os(EnvFilter::DEFAULT_ENV).map(|_| err.to_string());
            (EnvFilter::new(DEFAULT_FILTER), bad)
        }
    };
    let installed = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .try_init()
        .is_ok();
    if installed && let Some(err) = bad_rust_log {
        tracing::warn!("ignoring invalid RUST_LOG ({err}); using {DEFAULT_FILTER:?}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn init_logging_twice_keeps_the_first_subscriber() {
        init_logging();
        assert!(
            tracing::dispatcher::has_been_set(),
            "a global subscriber is set"
        );
        // The second call must neither panic nor replace it.
        init_logging();
        assert!(tracing::dispatcher::has_been_set());
    }

    #[test]
    fn default_filter_parses() {
        assert!(EnvFilter::try_new(DEFAULT_FILTER).is_ok());
    }
}
