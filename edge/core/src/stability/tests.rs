use super::*;
use crate::model::{BodyParams, Wheel};
use approx::assert_relative_eq;
use newheel_schemas::{RobotId, Vec2};

fn model(pts: &[(f64, f64)], mass: f64, cog: (f64, f64)) -> RobotModel {
    let wheels = pts
        .iter()
        .enumerate()
        .map(|(i, &(x, y))| Wheel::new(WheelId::new(format!("w{}", i + 1)).unwrap(), x, y))
        .collect();
    let body = BodyParams {
        mass,
        cog: Vec2 { x: cog.0, y: cog.1 },
        ..BodyParams::default()
    };
    RobotModel::new(RobotId::new("r").unwrap(), body, wheels).unwrap()
}

fn id(s: &str) -> WheelId {
    WheelId::new(s).unwrap()
}

const SQUARE: [(f64, f64); 4] = [(0.3, 0.3), (-0.3, 0.3), (-0.3, -0.3), (0.3, -0.3)];
const TRIANGLE: [(f64, f64); 3] = [(0.35, 0.0), (-0.175, 0.303109), (-0.175, -0.303109)];

#[test]
fn the_hull_drops_inner_and_collinear_points() {
    let pts: Vec<Vector2<f64>> = [(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (1.0, 1.0), (1.0, 0.3)]
        .iter()
        .map(|&(x, y)| Vector2::new(x, y))
        .collect();
    let h = convex_hull(&pts);
    assert_eq!(h.len(), 3, "{h:?}");
    assert_relative_eq!(
        signed_margin(&h, Vector2::new(1.0, 0.3)),
        0.3,
        epsilon = 1e-12
    );
    assert!(signed_margin(&h, Vector2::new(1.0, -0.2)) < 0.0);
}

#[test]
fn a_centred_square_stands_with_its_half_width() {
    let m = model(&SQUARE, 12.0, (0.0, 0.0));
    assert_relative_eq!(m.stability_margin(), 0.3, epsilon = 1e-12);
}

/// The triangle without a wheel stands on two: a line, never stable.
#[test]
fn no_ejection_of_a_three_wheeler_is_allowed() {
    let m = model(&TRIANGLE, 9.0, (0.0, 0.0));
    for w in ["w1", "w2", "w3"] {
        let e = check_ejection(&m, &id(w), STABILITY_MARGIN_M).unwrap_err();
        assert!(e.margin_m <= 0.0, "{e}");
        assert!(e.to_string().contains("would tip"), "{e}");
    }
}

/// The square's remaining modules pull the centre of mass away from the
/// missing corner: 0.061 m inside the diagonal, enough for the 0.05 m
/// margin; a heavier body leaves it on the knife edge.
#[test]
fn a_square_may_drop_a_corner_only_while_its_modules_balance_it() {
    let light = model(&SQUARE, 12.0, (0.0, 0.0));
    let margin = check_ejection(&light, &id("w2"), STABILITY_MARGIN_M).unwrap();
    assert_relative_eq!(margin, 0.3 * 3.0 / 21.0 * 2.0 / 2f64.sqrt(), epsilon = 1e-9);
    let heavy = model(&SQUARE, 60.0, (0.0, 0.0));
    assert!(check_ejection(&heavy, &id("w2"), STABILITY_MARGIN_M).is_err());
}

#[test]
fn an_off_centre_cog_refuses_the_ejection_on_its_side() {
    // asym5's layout with the body's weight towards the rear right.
    let pts = [
        (0.45, 0.1),
        (0.2, 0.35),
        (-0.3, 0.3),
        (-0.35, -0.25),
        (0.15, -0.3),
    ];
    let m = model(&pts, 15.0, (-0.15, -0.15));
    assert!(check_ejection(&m, &id("w4"), STABILITY_MARGIN_M).is_err());
    assert!(check_ejection(&m, &id("w1"), STABILITY_MARGIN_M).is_ok());
}

proptest::proptest! {
    /// Removing a support never widens the margin.
    #[test]
    fn dropping_a_wheel_never_helps_the_margin(
        x in -0.3f64..0.3, y in -0.3f64..0.3, k in 0usize..4,
    ) {
        let m = model(&SQUARE, 12.0, (x, y));
        let before = signed_margin(&m.support_polygon(), m.total_cog());
        let rest = m.without(&id(&format!("w{}", k + 1))).unwrap();
        let after = signed_margin(&rest.support_polygon(), m.total_cog());
        proptest::prop_assert!(after <= before + 1e-12);
    }
}

/// The margin is the robot's own (`BodyParams::stability_margin_m`): the
/// square drops a corner with 0.061 m to spare, enough for the default
/// 0.05 m and not for a tall body's 0.1 m; nonsense margins are refused.
#[test]
fn the_robots_own_stability_margin_decides() {
    let light = model(&SQUARE, 12.0, (0.0, 0.0));
    let m = light.body().stability_margin_m;
    assert_eq!(m, STABILITY_MARGIN_M);
    assert!(check_ejection(&light, &id("w2"), m).is_ok());
    let tall = RobotModel::new(
        light.id().clone(),
        BodyParams {
            stability_margin_m: 0.1,
            ..light.body().clone()
        },
        light.wheels().to_vec(),
    )
    .unwrap();
    let e = check_ejection(&tall, &id("w2"), tall.body().stability_margin_m).unwrap_err();
    assert!(e.to_string().contains("0.100 m is needed"), "{e}");
    for bad in [-0.01, 1.5, f64::NAN] {
        let r = RobotModel::new(
            light.id().clone(),
            BodyParams {
                stability_margin_m: bad,
                ..light.body().clone()
            },
            light.wheels().to_vec(),
        );
        assert!(r.is_err(), "{bad} accepted");
    }
}
