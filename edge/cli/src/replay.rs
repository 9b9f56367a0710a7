//! `newheel replay FILE.mcap [--plot OUT.svg] [--robot ROBOT] [--json]`:
//! what a recording holds (channels, schemas, counts, span) and, with
//! `--plot`, the trajectory plot rebuilt from it (the same figure as
//! `sim-agent run --plot`).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;
use newheel_schemas::RobotId;

use newheel_formats::record::Recording;
use newheel_net::out::emit;
use newheel_net::parse::parse_robot;

/// Arguments of `newheel replay`.
#[derive(Debug, Clone, Args)]
pub struct ReplayArgs {
    /// The MCAP file (from `newheel record` or `sim-agent --record`). A
    /// file cut off mid-run is read up to its last complete chunk.
    #[arg(value_name = "FILE.mcap")]
    pub file: PathBuf,

    /// Write the trajectory plot (SVG): ground truth when recorded,
    /// odometry otherwise; a wheel's heading over the modes below it.
    #[arg(long, value_name = "OUT.svg")]
    pub plot: Option<PathBuf>,

    /// The robot to plot, when the recording holds more than one.
    #[arg(long, value_name = "ROBOT", value_parser = parse_robot)]
    pub robot: Option<RobotId>,

    /// Print the channel table as JSON.
    #[arg(long)]
    pub json: bool,
}

/// A recording's table of channels, for people.
pub fn describe(rec: &Recording) -> String {
    let mut o = String::new();
    let span = rec.span_ns().map_or(0.0, |(a, b)| (b - a) as f64 * 1e-9);
    let _ = writeln!(
        o,
        "{} messages on {} channels over {span:.1} s; {}",
        rec.messages.len(),
        rec.channels.len(),
        match (&rec.truncated, rec.complete) {
            (_, true) => "closed cleanly (summary and index present)".to_owned(),
            (Some(why), false) => format!("cut off ({why}); read up to the last complete chunk"),
            (None, false) => "no summary (cut off between chunks)".to_owned(),
        }
    );
    let _ = writeln!(o, "{:<44} {:<26} {:>8}", "topic", "schema", "messages");
    for c in rec.channels.values() {
        let _ = writeln!(o, "{:<44} {:<26} {:>8}", c.topic, c.schema, c.count);
    }
    o
}

/// Runs `newheel replay`.
pub fn run(args: &ReplayArgs) -> Result<ExitCode> {
    let rec =
        Recording::open(&args.file).with_context(|| format!("reading {}", args.file.display()))?;
    if args.json {
        let channels: Vec<_> = rec
            .channels
            .values()
            .map(|c| {
                serde_json::json!({"topic": c.topic, "schema": c.schema,
                    "schema_encoding": c.schema_encoding, "encoding": c.encoding, "count": c.count})
            })
            .collect();
        let v = serde_json::json!({"complete": rec.complete, "truncated": rec.truncated,
            "messages": rec.messages.len(), "channels": channels});
        emit(&serde_json::to_string_pretty(&v).context("encoding the table")?)?;
    } else {
        emit(describe(&rec).trim_end())?;
    }
    if let Some(out) = &args.plot {
        let trace = rec
            .trace(args.robot.as_ref())
            .with_context(|| format!("rebuilding the trajectory from {}", args.file.display()))?;
        newheel_formats::plot::write_svg(&trace, out)
            .with_context(|| format!("plotting to {}", out.display()))?;
        eprintln!(
            "wrote {} ({} samples of {})",
            out.display(),
            trace.samples.len(),
            trace.scenario
        );
    }
    Ok(ExitCode::SUCCESS)
}
