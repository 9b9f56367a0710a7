use super::*;
use newheel_schemas::{Mount, WheelId, WheelLimits};
use proptest::prelude::*;

/// A rolling contact at `r` from the centre of mass, its wheel pointing
/// at `heading`, with compliances γ `gammas` (along, across), (m/s)/(N·s).
fn rolling(k: usize, r: Vector2<f64>, heading: f64, gammas: (f64, f64), v_target: f64) -> Contact {
    let along = Vector2::new(heading.cos(), heading.sin());
    Contact {
        k,
        r,
        along,
        across: Vector2::new(-along.y, along.x),
        drives: true,
        servo_a: 0.0,
        servo_b: 1.0,
        tyre_c: 0.0,
        v_target,
        stiff_l: 1.0 / gammas.0,
        stiff_t: 1.0 / gammas.1,
        fmax: 1e9,
        cap: 1e9,
        cap2: 1e18,
        drag_l: 1.0,
        drag_t: 1.0,
    }
}

/// The body's inverse mass, 1/kg, and inverse inertia, 1/(kg·m²).
const INV: (f64, f64) = (0.1, 2.0);

fn motion(v: Vector2<f64>, w: f64) -> Motion {
    Motion {
        theta: 0.0,
        st: 0.0,
        ct: 1.0,
        v,
        w,
        mass: 1.0 / INV.0,
        inertia: 1.0 / INV.1,
        inv_mass: INV.0,
        inv_inertia: INV.1,
    }
}

fn modules(n: usize) -> Vec<Module> {
    (0..n)
        .map(|k| {
            let id = WheelId::new(format!("w{}", k + 1)).unwrap();
            Module::new(id, WheelLimits::default(), Mount::default())
        })
        .collect()
}

fn arb_contacts() -> impl Strategy<Value = Vec<Contact>> {
    let one = (
        -0.6..0.6f64,
        -0.6..0.6f64,
        -3.2..3.2f64,
        // Compliances from a stiff servo to a soft tyre, (m/s)/(N·s).
        0.05..50.0f64,
        0.05..50.0f64,
        -1.0..1.0f64,
    );
    prop::collection::vec(one, 1..7).prop_map(|v| {
        v.into_iter()
            .enumerate()
            .map(|(k, (x, y, h, gl, g, t))| rolling(k, Vector2::new(x, y), h, (gl, g), t))
            .collect()
    })
}

proptest! {
    /// The direct solve is the fixed point sequential impulses converge
    /// to, not an approximation of it.
    #[test]
    fn the_direct_solve_is_where_sequential_impulses_converge(
        contacts in arb_contacts(),
        vx in -1.0..1.0f64,
        vy in -1.0..1.0f64,
        w in -2.0..2.0f64,
    ) {
        let n = contacts.len();
        let (mut exact, mut iterated) = (modules(n), modules(n));
        let mut a = motion(Vector2::new(vx, vy), w);
        let mut b = motion(Vector2::new(vx, vy), w);
        prop_assert!(solve_contacts(&mut exact, &contacts, &mut a));
        gauss_seidel(&mut iterated, &contacts, &mut b, 2_000);
        prop_assert!((a.v - b.v).norm() < 1e-7, "{:?} vs {:?}", a.v, b.v);
        prop_assert!((a.w - b.w).abs() < 1e-7, "{} vs {}", a.w, b.w);
        for (p, q) in exact.iter().zip(&iterated) {
            prop_assert!((p.impulse - q.impulse).norm() < 1e-7, "{:?} vs {:?}", p.impulse, q.impulse);
        }
    }
}

#[test]
fn a_contact_past_its_friction_circle_falls_back_to_clamped_impulses() {
    let mut contacts: Vec<Contact> = (0..4)
        .map(|k| {
            let a = std::f64::consts::FRAC_PI_2 * k as f64 + 0.7;
            rolling(
                k,
                0.3 * Vector2::new(a.cos(), a.sin()),
                0.0,
                (0.5, 0.5),
                1.0,
            )
        })
        .collect();
    for c in &mut contacts {
        c.cap = 0.05;
        c.cap2 = c.cap * c.cap;
    }
    let mut ms = modules(4);
    let mut body = motion(Vector2::zeros(), 0.0);
    assert!(!solve_contacts(&mut ms, &contacts, &mut body));
    for m in &ms {
        assert!(m.impulse.norm() <= 0.05 + 1e-12, "{:?}", m.impulse);
        assert!(m.impulse.x > 0.0, "the drives still push: {:?}", m.impulse);
    }
}

#[test]
fn a_locked_wheel_is_solved_by_sequential_impulses() {
    let mut contacts = vec![
        rolling(0, Vector2::new(0.3, 0.0), 0.0, (0.5, 0.5), 0.5),
        rolling(1, Vector2::new(-0.3, 0.0), 0.0, (0.5, 0.5), 0.5),
    ];
    let locked = &mut contacts[1];
    locked.drives = false;
    (locked.drag_l, locked.drag_t) = (0.02, 0.05);
    let mut ms = modules(2);
    let mut body = motion(Vector2::new(0.5, 0.0), 0.0);
    assert!(!solve_contacts(&mut ms, &contacts, &mut body));
    // It slides, held back at its drag along the tread.
    assert!((ms[1].impulse.x + 0.02).abs() < 1e-9, "{:?}", ms[1].impulse);
}
