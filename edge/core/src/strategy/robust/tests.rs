use super::*;
use crate::model::{BodyParams, RobotModel, Wheel};
use crate::strategy::drag::TerrainParams;
use crate::strategy::loads::level_loads;
use crate::strategy::{DragPlan, solve_mode};
use newheel_schemas::{FailureFlags, ModeRequest, MotionMode, RobotId, Vec2, WheelId};
use proptest::prelude::*;

/// Steer stuck at 0 and drive failed.
const DEAD: FailureFlags = FailureFlags {
    steer_failed: true,
    steer_angle: 0.0,
    drive_failed: true,
};

fn wheel(id: &str, x: f64, y: f64) -> Wheel {
    Wheel::new(WheelId::new(id).unwrap(), x, y)
}

fn model(mass: f64, cog: (f64, f64), mut wheels: Vec<Wheel>, dead: &str) -> RobotModel {
    for w in &mut wheels {
        if w.id.as_str() == dead {
            w.failures = DEAD;
        }
    }
    let body = BodyParams {
        mass,
        cog: Vec2 { x: cog.0, y: cog.1 },
        ..BodyParams::default()
    };
    RobotModel::new(RobotId::new("r").unwrap(), body, wheels).unwrap()
}

/// config/robots/square4.toml with w3 (rear right) dead.
fn square4() -> RobotModel {
    let w = vec![
        wheel("w1", 0.3, 0.3),
        wheel("w2", -0.3, 0.3),
        wheel("w3", -0.3, -0.3),
        wheel("w4", 0.3, -0.3),
    ];
    model(12.0, (0.0, 0.0), w, "w3")
}

/// config/robots/triangle3.toml with w3 (rear right) dead.
fn triangle3() -> RobotModel {
    let w = vec![
        wheel("w1", 0.35, 0.0),
        wheel("w2", -0.175, 0.303109),
        wheel("w3", -0.175, -0.303109),
    ];
    model(9.0, (0.0, 0.0), w, "w3")
}

/// config/robots/asym5.toml with rear_right dead.
fn asym5() -> RobotModel {
    let mut w = vec![
        wheel("nose", 0.45, 0.1),
        wheel("left", 0.2, 0.35),
        wheel("rear_left", -0.3, 0.3),
        wheel("rear_right", -0.35, -0.25),
        wheel("right", 0.15, -0.3),
    ];
    w[0].limits.radius = 0.12;
    w[0].limits.max_speed = 1.2;
    w[1].mount.yaw = 0.5236;
    w[2].limits.steer_limits = Some([-2.0, 2.0]);
    w[3].limits.radius = 0.08;
    w[3].limits.max_speed = 0.8;
    model(15.0, (0.02, 0.01), w, "rear_right")
}

fn plan(m: &RobotModel) -> DragPlan {
    let s = solve_mode(m, ModeRequest::Auto, None, TerrainParams::default()).unwrap();
    assert_eq!(s.mode, MotionMode::DeadDrag);
    s.drag.unwrap()
}

fn dead_position(m: &RobotModel) -> Vector2<f64> {
    m.wheels()
        .iter()
        .find(|w| w.failures.drive_failed)
        .unwrap()
        .position()
}

#[test]
fn disc_sampling_is_centre_boundary_and_half_ring() {
    let d = disc_offsets(0.05);
    assert_eq!(d.len(), 1 + 2 * RING_SAMPLES);
    assert_eq!(d[0], Vector2::zeros());
    let on_boundary = d.iter().filter(|o| (o.norm() - 0.05).abs() < 1e-12).count();
    let on_half = d
        .iter()
        .filter(|o| (o.norm() - 0.025).abs() < 1e-12)
        .count();
    assert_eq!((on_boundary, on_half), (RING_SAMPLES, RING_SAMPLES));
}

/// Regression (knife-edge centre): the least-force centre sat on the dead
/// wheel, and a 5 mm ICR error multiplied the peak force.
#[test]
fn knife_edge_centre_sits_on_the_dead_wheel_and_is_fragile() {
    for m in [square4(), triangle3()] {
        let d = plan(&m);
        assert!((d.knife_edge.centre - dead_position(&m)).norm() < 1e-9);
        assert!(
            d.knife_edge.worst_peak_n > 5.0 * d.knife_edge.peak_n,
            "{d:?}"
        );
    }
}

#[test]
fn robust_centre_beats_the_knife_edge_under_icr_error_on_square4() {
    let m = square4();
    let d = plan(&m);
    assert!(
        d.robust.worst_peak_n < d.knife_edge.worst_peak_n - 1.0,
        "{:?} vs {:?}",
        d.robust,
        d.knife_edge
    );
    // The planner's centre is the robust one, off the dead wheel.
    assert_eq!(d.rotation_centre, d.robust.centre);
    assert_eq!(d.peak_force_rotate, d.robust.peak_n);
    assert!((d.rotation_centre - dead_position(&m)).norm() > ICR_ERROR_M);
    assert_eq!(d.icr_error_m, ICR_ERROR_M);
}

#[test]
fn robust_centre_beats_the_knife_edge_under_icr_error_on_triangle3() {
    let d = plan(&triangle3());
    assert!(
        d.robust.worst_peak_n < d.knife_edge.worst_peak_n - 1.0,
        "{:?} vs {:?}",
        d.robust,
        d.knife_edge
    );
    assert!(d.robust.worst_peak_n <= (1.0 + ROBUST_TOLERANCE) * d.away.worst_peak_n);
}

#[test]
fn triangle_robust_worst_case_stays_below_the_drive_force_limit() {
    let m = triangle3();
    let d = plan(&m);
    let limit = m.wheels()[0].limits.max_drive_force;
    assert!(d.knife_edge.worst_peak_n > limit, "{:?}", d.knife_edge);
    assert!(d.robust.worst_peak_n < limit, "{:?}", d.robust);
    assert!(d.robust.worst_peak_n < d.capacity, "{d:?}");
}

#[test]
fn robust_centre_lies_on_the_axle_line_in_dead_drag() {
    for m in [square4(), triangle3(), asym5()] {
        let d = plan(&m);
        let dead = m.wheels().iter().find(|w| w.failures.drive_failed).unwrap();
        let along = crate::geom::unit(dead.stuck_heading());
        for c in [d.robust.centre, d.away.centre, d.knife_edge.centre] {
            assert!((c - dead.position()).dot(&along).abs() < 1e-9, "{c:?}");
        }
    }
}

#[test]
fn compare_centres_finds_the_exhaustive_minimum() {
    let m = asym5();
    let p = DragProblem::new(&m, &level_loads(&m), TerrainParams::default());
    let cands: Vec<Vector2<f64>> = (-10..=10)
        .flat_map(|i| (-10..=10).map(move |j| Vector2::new(i as f64, j as f64) * 0.04))
        .collect();
    let cmp = p.compare_centres(&cands, Vector2::zeros(), ICR_ERROR_M);
    let worst: Vec<f64> = cands
        .iter()
        .map(|&c| p.worst_rotate(c, ICR_ERROR_M))
        .collect();
    let least = worst.iter().copied().fold(f64::INFINITY, f64::min);
    let r = cmp.robust;
    assert!((r.worst_peak_n - p.worst_rotate(r.centre, ICR_ERROR_M)).abs() < 1e-9);
    assert!(r.worst_peak_n <= least * (1.0 + ROBUST_TOLERANCE) + 1e-9);
    // No candidate within the tolerance is nearer the wheels.
    for (c, w) in cands.iter().zip(&worst) {
        if *w <= least * (1.0 + ROBUST_TOLERANCE) {
            assert!(p.reach(*c) >= p.reach(r.centre) - 1e-12, "{c:?}");
        }
    }
    // The exact least worst case is found (the tolerance is 0 above it).
    let exact = cands
        .iter()
        .zip(&worst)
        .find(|(_, w)| **w == least)
        .unwrap();
    assert!(exact.1 <= &r.worst_peak_n);
}

proptest! {
    #[test]
    fn worst_case_is_never_below_the_nominal_peak(
        x in -1.0f64..1.0,
        y in -1.0f64..1.0,
        rho in 0.0f64..0.2,
        which in 0usize..3,
    ) {
        let m = [square4(), triangle3(), asym5()][which].clone();
        let p = DragProblem::new(&m, &level_loads(&m), TerrainParams::default());
        let c = Vector2::new(x, y);
        prop_assert!(p.worst_rotate(c, rho) >= p.peak_rotate(c));
    }
}

/// The comparison table of BENCHMARKS.md (printed with `cargo test
/// --release -p newheel-core -- --nocapture centre_table`), and the order
/// it must show: under ICR error the robust centre is never worse than the
/// knife edge, and no worse than the paper's centre beyond the robust
/// rule's tolerance.
#[test]
fn centre_table() {
    println!(
        "| layout | rule | centre x, y (m) | nominal peak (N) | worst peak, {ICR_ERROR_M} m disc (N) |"
    );
    println!("|---|---|---|---|---|");
    for (name, m) in [
        ("square4 (w3 dead)", square4()),
        ("triangle3 (w3 dead)", triangle3()),
        ("asym5 (rear_right dead)", asym5()),
    ] {
        let d = plan(&m);
        for (rule, c) in [
            ("knife-edge", d.knife_edge),
            ("away", d.away),
            ("robust", d.robust),
        ] {
            println!(
                "| {name} | {rule} | ({:.3}, {:.3}) | {:.2} | {:.2} |",
                c.centre.x, c.centre.y, c.peak_n, c.worst_peak_n
            );
        }
        assert!(d.robust.worst_peak_n <= d.knife_edge.worst_peak_n, "{name}");
        assert!(
            d.robust.worst_peak_n <= d.away.worst_peak_n * (1.0 + ROBUST_TOLERANCE),
            "{name}"
        );
        let runs = 20;
        let t0 = std::time::Instant::now();
        for _ in 0..runs {
            std::hint::black_box(plan(&m));
        }
        let p = DragProblem::new(&m, &level_loads(&m), TerrainParams::default());
        println!(
            "solve_mode {name}: {:.2} ms; capacity {:.1} N; knife-edge worst over a 5 mm disc {:.2} N",
            t0.elapsed().as_secs_f64() * 1e3 / runs as f64,
            d.capacity,
            p.worst_rotate(d.knife_edge.centre, 0.005)
        );
    }
    // Steered drag (3 DOF, grid candidates): the slow path.
    let mut m = square4();
    let mut w = m.wheels().to_vec();
    w[2].failures = FailureFlags {
        steer_failed: false,
        steer_angle: 0.0,
        drive_failed: true,
    };
    m = RobotModel::new(RobotId::new("r").unwrap(), m.body().clone(), w).unwrap();
    let t0 = std::time::Instant::now();
    let s = solve_mode(&m, ModeRequest::Auto, None, TerrainParams::default()).unwrap();
    let d = s.drag.unwrap();
    println!(
        "solve_mode square4 steered drag: {:.2} ms; robust ({:.3}, {:.3}) {:.2}/{:.2} N, knife-edge ({:.3}, {:.3}) {:.2}/{:.2} N",
        t0.elapsed().as_secs_f64() * 1e3,
        d.robust.centre.x,
        d.robust.centre.y,
        d.robust.peak_n,
        d.robust.worst_peak_n,
        d.knife_edge.centre.x,
        d.knife_edge.centre.y,
        d.knife_edge.peak_n,
        d.knife_edge.worst_peak_n
    );
}
