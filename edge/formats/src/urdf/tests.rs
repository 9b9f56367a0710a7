use super::*;
use crate::description::RobotDescription;

/// Same ids, mounts, radii, limits, masses, centre of mass and total
/// yaw inertia, within 1e-9.
fn same(a: &RobotModel, b: &RobotModel) -> bool {
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * (1.0 + x.abs().max(y.abs()));
    let wheel = |v: &Wheel, w: &Wheel| {
        let (l, m) = (&v.limits, &w.limits);
        let steer = match (l.steer_limits, m.steer_limits) {
            (None, None) => true,
            (Some(p), Some(q)) => close(p[0], q[0]) && close(p[1], q[1]),
            _ => false,
        };
        let numbers = [
            (v.mount.x, w.mount.x),
            (v.mount.y, w.mount.y),
            (v.mount.yaw, w.mount.yaw),
            (l.radius, m.radius),
            (l.max_speed, m.max_speed),
            (l.max_accel, m.max_accel),
            (l.max_steer_rate, m.max_steer_rate),
            (l.max_drive_force, m.max_drive_force),
            (l.mass, m.mass),
        ];
        v.id == w.id && steer && l.passive == m.passive && numbers.iter().all(|p| close(p.0, p.1))
    };
    let (ca, cb) = (a.total_cog(), b.total_cog());
    a.id() == b.id()
        && a.len() == b.len()
        && a.wheels().iter().zip(b.wheels()).all(|(v, w)| wheel(v, w))
        && close(a.body().mass, b.body().mass)
        && close(ca.x, cb.x)
        && close(ca.y, cb.y)
        && close(a.total_inertia(), b.total_inertia())
}

#[test]
fn the_examples_round_trip_through_urdf_text() {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config/robots");
    for name in ["square4", "triangle3", "asym5"] {
        let m = RobotDescription::load_model(&dir.join(format!("{name}.toml"))).unwrap();
        let back = from_urdf_str(&to_urdf_string(&m).unwrap()).unwrap();
        assert!(same(&m, &back), "{name}:\n{m:#?}\n{back:#?}");
        // And again: the footprint became a box, nothing else moves.
        let again = from_urdf_str(&to_urdf_string(&back).unwrap()).unwrap();
        assert!(same(&back, &again), "{name}:\n{back:#?}\n{again:#?}");
    }
}
