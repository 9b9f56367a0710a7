//! One control tick (mode projection + IK + FK) for 3, 4, 16 and 64 wheels,
//! beside a baseline that does what a textbook implementation does: builds
//! the 2N×3 matrix and takes its nalgebra SVD pseudo-inverse every tick, and
//! re-derives the feasible set (an eigen-decomposition) every tick.
//!
//! Run: `cargo bench -p newheel-core --bench control_tick`.

// Benchmark fixtures are built from constants; a panic is a broken bench.
#![allow(clippy::unwrap_used)]

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use newheel_core::kinematics::{
    FkOutput, ForwardKinematics, IkOutput, InverseKinematics, WheelMeasurement, fk_svd_baseline,
};
use newheel_core::model::{BodyParams, RobotModel, Wheel};
use newheel_core::modes::FeasibleSet;
use newheel_core::strategy::{TerrainParams, solve_mode};
use newheel_core::tick::ControlCore;
use newheel_schemas::{ModeRequest, RobotId, Twist2, WheelId};

/// N wheels on a slightly irregular ring (no symmetry to exploit).
fn ring(n: usize, stuck: bool) -> RobotModel {
    let wheels = (0..n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64 + 0.05 * (i as f64 * 1.7).sin();
            let r = 0.4 + 0.05 * (i as f64 * 2.3).cos();
            let mut w = Wheel::new(
                WheelId::new(format!("w{i}")).unwrap(),
                r * a.cos() + 0.03,
                r * a.sin(),
            );
            w.limits.max_speed = 2.0;
            if stuck && i == 0 {
                w.failures.steer_failed = true;
            }
            w
        })
        .collect();
    RobotModel::new(
        RobotId::new("bench").unwrap(),
        BodyParams::default(),
        wheels,
    )
    .unwrap()
}

fn measurements(model: &RobotModel, twist: Twist2) -> Vec<WheelMeasurement> {
    let out = InverseKinematics::new(model).solve(twist, None);
    out.wheels
        .iter()
        .map(|t| WheelMeasurement {
            heading: t.heading + 0.01,
            speed: t.speed * 0.99,
            valid: true,
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let twist = Twist2 {
        vx: 0.4,
        vy: 0.1,
        wz: 0.3,
    };
    for (label, stuck) in [("omni", false), ("ackermann", true)] {
        let mut g = c.benchmark_group(format!("tick/{label}"));
        g.warm_up_time(Duration::from_millis(500))
            .measurement_time(Duration::from_secs(2))
            .sample_size(50);
        for n in [3usize, 4, 16, 64] {
            let model = ring(n, stuck);
            let sol =
                solve_mode(&model, ModeRequest::Auto, None, TerrainParams::default()).unwrap();
            let meas = measurements(&model, twist);
            let mut core = ControlCore::new(model.clone(), sol.clone(), TerrainParams::default());
            g.bench_with_input(BenchmarkId::new("newheel", n), &n, |b, _| {
                b.iter(|| {
                    let out = core.tick(black_box(twist), black_box(&meas));
                    black_box(out.fk.twist)
                })
            });
            let mut ik = InverseKinematics::new(&model);
            let mut ik_out = IkOutput::default();
            let headings: Vec<(f64, f64)> = meas
                .iter()
                .map(|m| (m.heading.cos(), m.heading.sin()))
                .collect();
            let scale = model.characteristic_radius();
            g.bench_with_input(BenchmarkId::new("svd_baseline", n), &n, |b, _| {
                b.iter(|| {
                    let feasible = FeasibleSet::new(sol.feasible.constraints().to_vec(), scale);
                    let t = feasible.project(black_box(twist));
                    ik.solve_into(t, Some(&headings), &mut ik_out);
                    black_box(fk_svd_baseline(&model, black_box(&meas)))
                })
            });
        }
        g.finish();
    }
    // Forward kinematics alone: closed-form normal equations against the
    // SVD pseudo-inverse of the 2N×3 matrix.
    let mut g = c.benchmark_group("fk");
    g.warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .sample_size(50);
    for n in [3usize, 4, 16, 64] {
        let model = ring(n, false);
        let meas = measurements(&model, twist);
        let fk = ForwardKinematics::new(&model);
        let mut out = FkOutput::default();
        g.bench_with_input(BenchmarkId::new("newheel", n), &n, |b, _| {
            b.iter(|| {
                fk.solve_into(black_box(&meas), &mut out);
                black_box(out.twist)
            })
        });
        g.bench_with_input(BenchmarkId::new("svd_baseline", n), &n, |b, _| {
            b.iter(|| black_box(fk_svd_baseline(&model, black_box(&meas))))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
