//! The control tick (mode projection + IK + FK) for 4, 16 and 64 wheels,
//! against the SVD-every-tick baseline: what a textbook implementation does
//! each tick, namely solve the motion mode from the failure flags (the
//! decision tree and the null space of the stacked constraints), project,
//! run IK, and solve FK with the nalgebra SVD pseudo-inverse of the 2N×3
//! matrix. newheel solves the mode once per reconfiguration and solves FK in
//! closed form. Medians of batch means, both in the same run.
//!
//! The criterion benches (`cargo bench -p newheel-core --bench
//! control_tick`) give the same comparison with confidence intervals.

use std::hint::black_box;
use std::time::Instant;

use anyhow::Result;
use newheel_core::kinematics::{IkOutput, InverseKinematics, WheelMeasurement, fk_svd_baseline};
use newheel_core::model::{BodyParams, RobotModel, Wheel};
use newheel_core::strategy::{TerrainParams, solve_mode};
use newheel_core::tick::ControlCore;
use newheel_schemas::{ModeRequest, RobotId, Twist2, WheelId};

use super::{Figure, Goal, Size, median, progress};

/// N wheels on a slightly irregular ring (no symmetry to exploit).
fn ring(n: usize) -> Result<RobotModel> {
    let mut wheels = Vec::with_capacity(n);
    for i in 0..n {
        let a = std::f64::consts::TAU * i as f64 / n as f64 + 0.05 * (i as f64 * 1.7).sin();
        let r = 0.4 + 0.05 * (i as f64 * 2.3).cos();
        let mut w = Wheel::new(
            WheelId::new(format!("w{i}"))?,
            r * a.cos() + 0.03,
            r * a.sin(),
        );
        w.limits.max_speed = 2.0;
        wheels.push(w);
    }
    Ok(RobotModel::new(
        RobotId::new("bench")?,
        BodyParams::default(),
        wheels,
    )?)
}

/// Median over `batches` of the mean time of one call in a batch of
/// `per_batch`, ns.
fn time_ns(batches: usize, per_batch: usize, mut f: impl FnMut()) -> f64 {
    for _ in 0..per_batch {
        f();
    }
    let mut means = Vec::with_capacity(batches);
    for _ in 0..batches {
        let t0 = Instant::now();
        for _ in 0..per_batch {
            f();
        }
        means.push(t0.elapsed().as_nanos() as f64 / per_batch as f64);
    }
    median(&means)
}

/// Runs the benchmark.
pub fn run(size: Size) -> Result<Vec<Figure>> {
    let twist = Twist2 {
        vx: 0.4,
        vy: 0.1,
        wz: 0.3,
    };
    let batches = size.pick(15, 51);
    let mut out = Vec::new();
    for n in [4usize, 16, 64] {
        progress("tick", &format!("{n} wheels"));
        let model = ring(n)?;
        let terrain = TerrainParams::default();
        let sol = solve_mode(&model, ModeRequest::Auto, None, terrain)?;
        let meas: Vec<WheelMeasurement> = InverseKinematics::new(&model)
            .solve(twist, None)
            .wheels
            .iter()
            .map(|t| WheelMeasurement {
                heading: t.heading + 0.01,
                speed: t.speed * 0.99,
                valid: true,
            })
            .collect();
        let per_batch = (20_000 / n).max(200);
        let mut core = ControlCore::new(model.clone(), sol.clone(), terrain);
        let ours = time_ns(batches, per_batch, || {
            let o = core.tick(black_box(twist), black_box(&meas));
            black_box(o.fk.twist);
        });
        let mut ik = InverseKinematics::new(&model);
        let mut ik_out = IkOutput::default();
        let base = time_ns(batches, per_batch / 4 + 1, || {
            let headings: Vec<(f64, f64)> = meas
                .iter()
                .map(|m| (m.heading.cos(), m.heading.sin()))
                .collect();
            if let Ok(s) = solve_mode(black_box(&model), ModeRequest::Auto, None, terrain) {
                let t = s.feasible.project(black_box(twist));
                ik.solve_into(t, Some(&headings), &mut ik_out);
            }
            black_box(fk_svd_baseline(&model, black_box(&meas)));
        });
        out.push(Figure::with_baseline(
            "tick",
            &format!("tick_{n}_wheels"),
            ours,
            "ns",
            Some(base),
            Goal::SpeedupAtLeast(10.0),
        ));
        if n == 4 {
            out.push(Figure::new(
                "tick",
                "tick_4_wheels_us",
                ours / 1000.0,
                "us",
                Goal::AtMost(1.0),
            ));
        }
    }
    Ok(out)
}
