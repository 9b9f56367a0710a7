//! `newheel solve`: the offline dry run.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::Args;
use nalgebra::Vector2;
use newheel_schemas::{ModeRequest, Twist2, Vec2};
use serde::Serialize;

use newheel_core::geom::icr_of;
use newheel_core::model::RobotModel;
use newheel_core::strategy::{EjectReason, TerrainParams, solve_mode};
use newheel_core::tick::ControlCore;
use newheel_formats::description::RobotDescription;
use newheel_net::out::emit;
use newheel_net::parse::{FailSpec, parse_fail, parse_mode, parse_pair, parse_triple};

/// Arguments of `newheel solve`.
#[derive(Debug, Clone, Args)]
pub struct SolveArgs {
    /// Robot description file (TOML; see config/robots/).
    #[arg(long, value_name = "FILE.toml")]
    pub robot: PathBuf,
    /// Body twist VX,VY,WZ in m/s, m/s, rad/s. In omni and steered drag,
    /// (VX, VY) is the body-frame velocity of the centre of rotation (the
    /// mode's centre unless --icr is given). In the line modes (ackermann,
    /// tricycle, diff, dead drag: a stuck steering relocates the front,
    /// paper V-B) it is read in the front frame: VX along the front
    /// (parallel to the stuck wheel, the direction nearer the body's +x),
    /// and VY becomes yaw rate, ω = WZ + VY / L, with L the distance from
    /// the mode's centre to the farthest wheel (so a full-scale VY spins
    /// that wheel at full-scale speed). A pure forward twist never turns.
    #[arg(long, value_name = "VX,VY,WZ", allow_hyphen_values = true, value_parser = parse_triple)]
    pub twist: [f64; 3],
    /// Centre of rotation X,Y in the body frame, m. In omni mode the twist is
    /// about it; in ackermann, tricycle and diff modes it is a point on the
    /// axle line.
    #[arg(long, value_name = "X,Y", allow_hyphen_values = true, value_parser = parse_pair)]
    pub icr: Option<[f64; 2]>,
    /// Motion mode: auto (the failure strategy picks), omni, ackermann,
    /// tricycle or diff.
    #[arg(long, value_name = "MODE", default_value = "auto", value_parser = parse_mode)]
    pub mode: ModeRequest,
    /// Declare a failure: WHEEL:steer|drive|both, with =ANGLE (rad,
    /// relative to the mount yaw) for where failed steering is stuck
    /// (default: the file's steer_angle, else 0). Repeatable.
    #[arg(long, value_name = "WHEEL:KIND", value_parser = parse_fail)]
    pub fail: Vec<FailSpec>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// One wheel in the report.
#[derive(Debug, Clone, Serialize)]
pub struct WheelReport {
    /// Wheel id.
    pub id: String,
    /// Heading, body frame, rad.
    pub heading: f64,
    /// Signed rim speed, m/s.
    pub speed: f64,
    /// Steering angle relative to the mount yaw, rad.
    pub steer_angle: f64,
    /// Flipped 180° with the speed reversed.
    pub flipped: bool,
    /// Speed about zero; last heading held.
    pub held: bool,
    /// Steering limits prevented the wanted heading.
    pub steer_limited: bool,
    /// Feed-forward drive force to share a dragged wheel's load, N.
    pub force: f64,
    /// Failure flags.
    pub steer_failed: bool,
    /// Failure flags.
    pub drive_failed: bool,
}

/// One rule for the rotation centre of a drag, with its forces.
#[derive(Debug, Clone, Serialize)]
pub struct CentreReport {
    /// The centre, body frame, m.
    pub centre: Vec2,
    /// Peak functional-wheel force rotating exactly about it, N.
    pub peak_force_n: f64,
    /// Worst peak force for an ICR anywhere in the error disc, N.
    pub worst_peak_force_n: f64,
}

/// How the robot drags its failed wheels (present when it does).
#[derive(Debug, Clone, Serialize)]
pub struct DragReport {
    /// Travel direction with the least peak force, body frame, rad.
    pub travel_heading: f64,
    /// Peak functional-wheel force translating that way, N.
    pub peak_force_translate_n: f64,
    /// The centre in use: least worst-case peak force over the error disc,
    /// with the locked wheel's scrub torque.
    pub robust: CentreReport,
    /// The least-force centre without error (on a dead wheel, the wheel
    /// itself): a knife edge.
    pub knife_edge: CentreReport,
    /// The paper's rule, "away from the failed wheel": the functional
    /// wheels' centroid (on the axle line in the line modes).
    pub away: CentreReport,
    /// Radius of the ICR error disc, m.
    pub icr_error_m: f64,
    /// The smallest functional-wheel force capacity, N.
    pub capacity_n: f64,
}

fn centre_report(c: &newheel_core::strategy::robust::CentreChoice) -> CentreReport {
    CentreReport {
        centre: Vec2 {
            x: c.centre.x,
            y: c.centre.y,
        },
        peak_force_n: c.peak_n,
        worst_peak_force_n: c.worst_peak_n,
    }
}

/// One ejection recommendation.
#[derive(Debug, Clone, Serialize)]
pub struct EjectReport {
    /// Wheel id.
    pub wheel: String,
    /// Why.
    pub reason: String,
}

/// The whole `solve` result (the `--json` output).
#[derive(Debug, Clone, Serialize)]
pub struct SolveReport {
    /// Robot id.
    pub robot: String,
    /// Mode in effect.
    pub mode: String,
    /// Mode asked for.
    pub requested_mode: String,
    /// Feasible DOF.
    pub dof: u8,
    /// Twist the wheels realise, about the body origin (after projection
    /// and desaturation).
    pub twist: Twist2,
    /// Desaturation factor applied.
    pub scale: f64,
    /// ICR of the realised twist, body frame, m (null when translating).
    pub icr: Option<Vec2>,
    /// Body-frame heading of the nominal front, rad.
    pub front: f64,
    /// The front frame the twist was read in (line modes: vx along the
    /// front through its origin, vy becomes yaw rate vy / remap_radius);
    /// null when the twist is in the body frame.
    pub front_frame: Option<newheel_schemas::FrontFrame>,
    /// The drag plan, when a wheel is dragged.
    pub drag: Option<DragReport>,
    /// Ejections refused because the robot would tip without the wheel.
    pub eject_refused: Vec<String>,
    /// Per-wheel commands.
    pub wheels: Vec<WheelReport>,
    /// Ejection advice.
    pub eject: Vec<EjectReport>,
    /// Why the strategy decided as it did.
    pub notes: Vec<String>,
}

fn apply_failures(model: RobotModel, fails: &[FailSpec]) -> Result<RobotModel> {
    let mut model = model;
    for f in fails {
        let Some(w) = model.wheel(&f.wheel) else {
            let known: Vec<String> = model.wheels().iter().map(|w| w.id.to_string()).collect();
            bail!(
                "--fail {}: no such wheel (the robot has {})",
                f.wheel,
                known.join(", ")
            );
        };
        let mut flags = w.failures;
        let angle = f.angle.unwrap_or(flags.steer_angle);
        f.kind.apply(&mut flags, angle);
        model = model
            .with_failures(&f.wheel, flags)
            .with_context(|| format!("--fail {}", f.wheel))?;
    }
    Ok(model)
}

/// Computes the report for `args` on `model`.
pub fn solve_report(model: RobotModel, args: &SolveArgs) -> Result<SolveReport> {
    let model = apply_failures(model, &args.fail)?;
    let icr = args.icr.map(|[x, y]| Vec2 { x, y });
    let sol = solve_mode(&model, args.mode, icr, TerrainParams::default())
        .context("cannot apply the mode")?;
    let [vx, vy, wz] = args.twist;
    let twist = Twist2 { vx, vy, wz };
    // Fix (`solve --twist 1e300,0,0` printed NaN speeds and exited 0): the
    // twist is held to the same range as a drive command on the wire.
    twist.check("--twist").context("out of range")?;
    let wanted = sol.command_twist(twist, icr.map(|p| Vector2::new(p.x, p.y)));
    let mut core = ControlCore::new(model.clone(), sol.clone(), TerrainParams::default());
    let invalid = vec![newheel_core::kinematics::WheelMeasurement::default(); model.len()];
    let out = core.tick(wanted, &invalid);
    // Without measured headings the tick does no cosine scaling: this is
    // the steady state the wheels settle at.
    let realised = out.ik.twist;
    let wheels = model
        .wheels()
        .iter()
        .zip(&out.ik.wheels)
        .zip(out.forces)
        .map(|((w, t), f)| WheelReport {
            id: w.id.to_string(),
            heading: t.heading,
            speed: t.speed,
            steer_angle: t.steer_angle,
            flipped: t.flipped,
            held: t.held,
            steer_limited: t.steer_limited,
            force: *f,
            steer_failed: w.failures.steer_failed,
            drive_failed: w.failures.drive_failed,
        })
        .collect();
    let eject = sol
        .eject
        .iter()
        .map(|(id, r)| EjectReport {
            wheel: id.to_string(),
            reason: match r {
                EjectReason::Immobilises { dof, dof_without } => {
                    format!("keeping it leaves {dof} DOF; without it {dof_without}")
                }
                EjectReason::TooMuchDrag { needed, capacity } => {
                    format!(
                        "dragging it needs {needed:.1} N per wheel; a wheel gives {capacity:.1} N"
                    )
                }
            },
        })
        .collect();
    Ok(SolveReport {
        robot: model.id().to_string(),
        mode: sol.mode.as_str().to_owned(),
        requested_mode: sol.requested.as_str().to_owned(),
        dof: sol.dof(),
        twist: realised,
        scale: out.ik.scale,
        icr: icr_of(realised, 1e-9).map(|c| Vec2 { x: c.x, y: c.y }),
        front: sol.front,
        front_frame: sol.front_frame(),
        drag: sol.drag.as_ref().map(|d| DragReport {
            travel_heading: d.travel_heading,
            peak_force_translate_n: d.peak_force_translate,
            robust: centre_report(&d.robust),
            knife_edge: centre_report(&d.knife_edge),
            away: centre_report(&d.away),
            icr_error_m: d.icr_error_m,
            capacity_n: d.capacity,
        }),
        eject_refused: sol.eject_refused.iter().map(|u| u.to_string()).collect(),
        wheels,
        eject,
        notes: sol.notes.clone(),
    })
}

fn table(r: &SolveReport) -> String {
    use std::fmt::Write as _;
    let mut o = String::new();
    let _ = writeln!(
        o,
        "robot {}: {} wheels, mode {} (requested {}), {} DOF",
        r.robot,
        r.wheels.len(),
        r.mode,
        r.requested_mode,
        r.dof
    );
    let _ = writeln!(
        o,
        "twist about the body origin: vx {:+.4} m/s, vy {:+.4} m/s, wz {:+.4} rad/s (desaturation x{:.3})",
        r.twist.vx, r.twist.vy, r.twist.wz, r.scale
    );
    match r.icr {
        Some(c) => {
            let _ = writeln!(o, "centre of rotation: ({:+.4}, {:+.4}) m", c.x, c.y);
        }
        None => {
            let _ = writeln!(
                o,
                "centre of rotation: none (pure translation or standing still)"
            );
        }
    }
    let _ = writeln!(o);
    let _ = writeln!(
        o,
        "{:<12} {:>12} {:>9} {:>11} {:>10}  notes",
        "wheel", "heading/rad", "deg", "speed m/s", "force N"
    );
    for w in &r.wheels {
        let mut flags = Vec::new();
        if w.steer_failed {
            flags.push("steer failed");
        }
        if w.drive_failed {
            flags.push("drive failed");
        }
        if w.flipped {
            flags.push("flipped");
        }
        if w.held {
            flags.push("held");
        }
        if w.steer_limited {
            flags.push("at steer limit");
        }
        let _ = writeln!(
            o,
            "{:<12} {:>12.4} {:>9.1} {:>11.4} {:>10.2}  {}",
            w.id,
            w.heading,
            w.heading.to_degrees(),
            w.speed,
            w.force,
            flags.join(", ")
        );
    }
    if !r.eject.is_empty() {
        let _ = writeln!(o);
        for e in &r.eject {
            let _ = writeln!(o, "EJECT RECOMMENDED: {}: {}", e.wheel, e.reason);
        }
    }
    let _ = writeln!(o);
    let _ = writeln!(o, "why:");
    for n in &r.notes {
        let _ = writeln!(o, "  - {n}");
    }
    o
}

/// Runs `newheel solve`.
pub fn run(args: &SolveArgs) -> Result<ExitCode> {
    let desc = RobotDescription::load(&args.robot)?;
    let model = desc.to_model(&args.robot.display().to_string())?;
    let report = solve_report(model, args)?;
    if args.json {
        emit(&serde_json::to_string_pretty(&report).context("encoding the report")?)?;
    } else {
        emit(&table(&report))?;
    }
    Ok(ExitCode::SUCCESS)
}
