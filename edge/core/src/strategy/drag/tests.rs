use super::*;
use crate::model::{BodyParams, Wheel};
use crate::strategy::loads::level_loads;
use approx::assert_relative_eq;
use newheel_schemas::{RobotId, WheelId};

fn square_with(fail: usize, steer_too: bool) -> RobotModel {
    let pts = [(0.3, 0.3), (-0.3, 0.3), (-0.3, -0.3), (0.3, -0.3)];
    let mut wheels: Vec<Wheel> = pts
        .iter()
        .enumerate()
        .map(|(i, &(x, y))| Wheel::new(WheelId::new(format!("w{}", i + 1)).unwrap(), x, y))
        .collect();
    wheels[fail].failures.drive_failed = true;
    wheels[fail].failures.steer_failed = steer_too;
    RobotModel::new(RobotId::new("r").unwrap(), BodyParams::default(), wheels).unwrap()
}

#[test]
fn sideways_drag_costs_more_than_lengthwise() {
    let t = TerrainParams::default();
    let long = locked_wheel_force(&t, 0.0, 100.0, Vector2::new(1.0, 0.0));
    let lat = locked_wheel_force(&t, 0.0, 100.0, Vector2::new(0.0, 1.0));
    assert_relative_eq!(long.norm(), 50.0, epsilon = 1e-9);
    assert_relative_eq!(lat.norm(), 80.0, epsilon = 1e-9);
    assert!(long.x < 0.0 && lat.y < 0.0);
}

#[test]
fn allocation_balances_force_and_moment() {
    let a = ForceAllocator::new(vec![
        Vector2::new(0.3, 0.3),
        Vector2::new(-0.3, 0.3),
        Vector2::new(-0.3, -0.3),
    ]);
    let f = Vector2::new(-10.0, 3.0);
    let m = 1.5;
    let fs = a.allocate(f, m).unwrap();
    let sum: Vector2<f64> = fs.iter().sum();
    assert_relative_eq!(sum, -f, epsilon = 1e-9);
    let mom: f64 = fs.iter().zip(&a.pos).map(|(fi, p)| cross(*p, *fi)).sum();
    assert_relative_eq!(mom, -m, epsilon = 1e-9);
}

#[test]
fn best_translation_puts_the_drag_line_through_the_functional_centroid() {
    // w1 at (0.3, 0.3) dead; functional centroid at (−0.1, −0.1): the
    // line through both runs at 45°.
    let m = square_with(0, false);
    let p = DragProblem::new(&m, &level_loads(&m), TerrainParams::default());
    let (dir, peak) = p.best_translation();
    assert_relative_eq!(dir, std::f64::consts::FRAC_PI_4, epsilon = 1e-3);
    assert!(peak < p.peak_translate(0.0) - 1e-6);
}

#[test]
fn rotating_about_a_steered_dead_wheel_needs_least_force() {
    let m = square_with(0, false);
    let p = DragProblem::new(&m, &level_loads(&m), TerrainParams::default());
    let at_wheel = p.peak_rotate(Vector2::new(0.3, 0.3));
    let at_centre = p.peak_rotate(Vector2::zeros());
    assert!(at_wheel < 0.5 * at_centre, "{at_wheel} vs {at_centre}");
}

fn no_rolling() -> TerrainParams {
    TerrainParams {
        rolling: 0.0,
        ..TerrainParams::default()
    }
}

#[test]
fn pivoting_a_locked_wheel_in_place_needs_the_scrub_moment() {
    let t = TerrainParams::default();
    let r = newheel_schemas::wheel::DEFAULT_PATCH_RADIUS_M;
    let full = scrub_mu(&t) * 100.0 * 2.0 / 3.0 * r;
    let (f, tau) = locked_patch_wrench(&t, 0.3, 100.0, r, Vector2::zeros(), 0.7);
    assert_eq!(f, Vector2::zeros());
    assert_relative_eq!(tau, -full, epsilon = 1e-12);
    let (_, back) = locked_patch_wrench(&t, 0.3, 100.0, r, Vector2::zeros(), -2.0);
    assert_relative_eq!(back, full, epsilon = 1e-12);
    // The body pivoting about the dead wheel: the only external moment is
    // its scrub torque, which the functional wheels must balance.
    let m = square_with(2, true);
    let p = DragProblem::new(&m, &level_loads(&m), no_rolling());
    let c = m.wheels()[2].position();
    let (force, moment) = p.external(1.0, |q| Vector2::new(-(q - c).y, (q - c).x));
    let n = p.dragged[0].load;
    assert_relative_eq!(force.norm(), 0.0, epsilon = 1e-12);
    assert_relative_eq!(
        moment,
        -scrub_mu(&p.terrain) * n * 2.0 / 3.0 * r,
        epsilon = 1e-12
    );
    assert!(moment.abs() > 0.1, "{moment}");
    let shares = p.allocator.allocate(force, moment).unwrap();
    let applied: f64 = shares
        .iter()
        .zip(&p.functional)
        .map(|(s, f)| cross(f.1, *s))
        .sum();
    assert_relative_eq!(applied, -moment, epsilon = 1e-9);
}

#[test]
fn pure_translation_is_unchanged_by_scrub() {
    let t = TerrainParams::default();
    for (h, v) in [(0.0, (1.0, 0.0)), (0.4, (0.3, -2.0)), (-2.0, (-0.1, 0.05))] {
        let v = Vector2::new(v.0, v.1);
        let (f, tau) = locked_patch_wrench(&t, h, 80.0, 0.02, v, 0.0);
        assert_relative_eq!(f, locked_wheel_force(&t, h, 80.0, v), epsilon = 1e-12);
        assert_eq!(tau, 0.0);
    }
    // The whole problem: drag of the locked wheel plus rolling resistance.
    let m = square_with(2, true);
    let p = DragProblem::new(&m, &level_loads(&m), t);
    let u = Vector2::new(0.6, 0.8);
    let (force, moment) = p.external(0.0, |_| u);
    let d = p.dragged[0];
    let mut want = locked_wheel_force(&t, d.heading, d.load, u);
    let mut want_m = cross(d.position, want);
    for (_, q, load) in &p.functional {
        let f = -u * (t.rolling * load);
        want += f;
        want_m += cross(*q, f);
    }
    assert_relative_eq!(force, want, epsilon = 1e-12);
    assert_relative_eq!(moment, want_m, epsilon = 1e-12);
}

#[test]
fn scrub_fades_as_the_patch_slides_faster_than_it_spins() {
    let t = TerrainParams::default();
    let r_eff = scrub_radius(0.02);
    let v = Vector2::new(r_eff, 0.0);
    // |v| = s: both scaled by 1/√2.
    let (f, tau) = locked_patch_wrench(&t, 0.0, 10.0, 0.02, v, 1.0);
    assert_relative_eq!(f.norm(), 0.5 * 10.0 / 2f64.sqrt(), epsilon = 1e-12);
    assert_relative_eq!(
        tau,
        -scrub_mu(&t) * 10.0 * r_eff / 2f64.sqrt(),
        epsilon = 1e-12
    );
    let (_, far) = locked_patch_wrench(&t, 0.0, 10.0, 0.02, v * 100.0, 1.0);
    assert!(far.abs() < 0.011 * scrub_mu(&t) * 10.0 * r_eff);
}
