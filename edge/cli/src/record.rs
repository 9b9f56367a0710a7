//! `newheel record ROBOT FILE.mcap [--duration S]`: one robot's traffic
//! over Zenoh into an MCAP file (see [`newheel_formats::record`] for the channels),
//! until Ctrl-C or `--duration`, then the summary and indexes.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Args;
use newheel_schemas::RobotId;

use super::remote::with_session;
use newheel_formats::record::Recorder;
use newheel_net::ZenohArgs;
use newheel_net::parse::{parse_robot, parse_seconds};
use newheel_net::record::{LiveOptions, record_live};

/// Arguments of `newheel record`.
#[derive(Debug, Clone, Args)]
pub struct RecordArgs {
    /// The robot id (e.g. r1).
    #[arg(value_name = "ROBOT", value_parser = parse_robot)]
    pub robot: RobotId,

    /// The MCAP file to write (created or overwritten).
    #[arg(value_name = "FILE.mcap")]
    pub file: PathBuf,

    /// Stop after this many seconds (fractions allowed) instead of at
    /// Ctrl-C.
    #[arg(long, value_name = "SECONDS", value_parser = parse_seconds)]
    pub duration: Option<Duration>,

    /// Close a chunk at least this often, in seconds: a recorder killed
    /// outright loses at most this much [default: 1].
    #[arg(long, value_name = "SECONDS", value_parser = parse_seconds, default_value = "1", hide_default_value = true)]
    pub flush_every: Duration,

    /// The Zenoh connection.
    #[command(flatten)]
    pub zenoh: ZenohArgs,
}

/// Runs `newheel record`.
pub fn run(args: &RecordArgs) -> Result<ExitCode> {
    let recorder = Recorder::create(&args.file, args.robot.clone())
        .with_context(|| format!("creating {}", args.file.display()))?;
    let opts = LiveOptions {
        flush_every: args.flush_every,
        ..LiveOptions::default()
    };
    let duration = args.duration;
    with_session(&args.zenoh, |session| async move {
        eprintln!(
            "recording {} into {} ({})",
            args.robot,
            args.file.display(),
            match duration {
                Some(d) => format!("for {:.1} s", d.as_secs_f64()),
                None => "Ctrl-C to stop".to_owned(),
            }
        );
        let stop = async move {
            match duration {
                Some(d) => tokio::select! {
                    () = tokio::time::sleep(d) => {}
                    _ = tokio::signal::ctrl_c() => {}
                },
                None => {
                    let _ = tokio::signal::ctrl_c().await;
                }
            }
        };
        let stats = record_live(&session, recorder, &opts, stop)
            .await
            .with_context(|| format!("recording into {}", args.file.display()))?;
        eprintln!(
            "wrote {}: {} messages on {} channels{}",
            args.file.display(),
            stats.messages,
            stats.channels,
            if stats.dropped > 0 {
                format!(", {} events dropped (queue full)", stats.dropped)
            } else {
                String::new()
            }
        );
        if stats.messages == 0 {
            eprintln!(
                "nothing from {} arrived: is it running and reachable?",
                args.robot
            );
            return Ok(ExitCode::from(1));
        }
        Ok(ExitCode::SUCCESS)
    })
}
