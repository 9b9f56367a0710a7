//! One physics step ([`step`]): actuators, loads, external forces, contact
//! impulses and integration, in the order the [module doc](super) gives.
//! This is the simulator's hot loop: it allocates nothing for robots of up
//! to eight modules, and the contact solver ([`super::solve`]) has no
//! division or square root in its inner loops unless it clamps.

use nalgebra::Vector2;
use newheel_core::geom::{unit, wrap_angle};
use smallvec::SmallVec;

use super::solve::{Contact, Motion, solve_contacts};
use super::{Module, ROTOR_MASS_KG, Robot, SERVO_SPEED_BAND_MPS, SLIP_SPEED_FLOOR, STEER_TAU};
use crate::terrain::{Ground, Terrain};

/// Per-module values of one step, kept on the stack for robots of up to
/// eight modules (the step allocates nothing then).
type Supports<T> = SmallVec<[T; 8]>;

/// Minimum-norm static loads of supports at `pos` for weight `w` at `cog`
/// (negative supports dropped and re-solved).
fn loads(pos: &[Vector2<f64>], cog: Vector2<f64>, w: f64) -> Supports<f64> {
    use nalgebra::{Matrix3, Vector3};
    let n = pos.len();
    let mut out: Supports<f64> = smallvec::smallvec![0.0; n];
    let mut active: Supports<bool> = smallvec::smallvec![true; n];
    for _ in 0..n.max(1) {
        let mut aat = Matrix3::zeros();
        for (p, _) in pos.iter().zip(&active).filter(|(_, a)| **a) {
            let a = Vector3::new(1.0, p.x, p.y);
            aat += a * a.transpose();
        }
        let b = Vector3::new(w, w * cog.x, w * cog.y);
        let lambda = aat
            .try_inverse()
            .map(|i| i * b)
            .or_else(|| aat.pseudo_inverse(1e-12).ok().map(|p| p * b))
            .unwrap_or_else(Vector3::zeros);
        let mut worst: Option<usize> = None;
        for i in 0..n {
            out[i] = if active[i] {
                lambda.dot(&Vector3::new(1.0, pos[i].x, pos[i].y))
            } else {
                0.0
            };
            if out[i] < -1e-9 && worst.is_none_or(|k| out[i] < out[k]) {
                worst = Some(i);
            }
        }
        match worst {
            Some(k) => active[k] = false,
            None => break,
        }
    }
    for l in out.iter_mut() {
        *l = l.max(0.0);
    }
    out
}

/// Advances `robot` on `terrain` by `dt` s.
pub fn step(robot: &mut Robot, terrain: &Terrain, dt: f64) {
    if robot.tipped {
        robot.velocity = Vector2::zeros();
        robot.omega = 0.0;
        return;
    }
    let (mass, cog, inertia) = robot.mass_properties();
    let theta = robot.pose.theta;
    // One sine and cosine of the heading for every rotation of the step.
    let (st, ct) = theta.sin_cos();
    let mut body = Motion {
        theta,
        st,
        ct,
        v: Vector2::zeros(),
        w: robot.omega,
        mass,
        inertia,
        inv_mass: 1.0 / mass,
        inv_inertia: 1.0 / inertia,
    };
    // 1. Actuators.
    for m in robot.modules.iter_mut().filter(|m| m.attached) {
        actuate(m, dt);
    }
    // 2. Loads: gravity in the body frame; the slope's pull at the centre of
    // mass height moves the load towards the downhill wheels.
    let gravity = terrain.gravity();
    let (g_normal, g_plane_world) = if terrain.slope == 0.0 {
        (gravity, Vector2::zeros())
    } else {
        let (s, c) = terrain.slope.sin_cos();
        (gravity * c, unit(terrain.downhill) * (gravity * s))
    };
    let g_plane_body = Vector2::new(
        ct * g_plane_world.x + st * g_plane_world.y,
        -st * g_plane_world.x + ct * g_plane_world.y,
    );
    let eff_cog = cog + g_plane_body * (robot.cog_height / g_normal.max(1e-6));
    let idx: Supports<usize> = (0..robot.modules.len())
        .filter(|&k| robot.modules[k].attached)
        .collect();
    let ld = support_loads(robot, &idx, terrain, eff_cog, mass * g_normal);
    // Velocity of the centre of mass (world).
    let r_cog = body.rot(cog);
    body.v = robot.velocity + Vector2::new(-robot.omega * r_cog.y, robot.omega * r_cog.x);
    // 3. External forces: slope pull, then rolling resistance per wheel.
    body.v += g_plane_world * dt;
    let mut contacts: Supports<Contact> = SmallVec::new();
    for (j, &k) in idx.iter().enumerate() {
        robot.modules[k].load = ld[j];
        if let Some(c) = contact(robot, k, cog, terrain, &mut body, dt) {
            contacts.push(c);
        }
    }
    // 4. Contact constraints: one direct solve, or sequential impulses.
    solve_contacts(&mut robot.modules, &contacts, &mut body);
    for c in &contacts {
        let m = &mut robot.modules[c.k];
        m.force = (c.along * m.impulse.x + c.across * m.impulse.y) / dt;
        m.drive_force = m.impulse.x / dt;
        if c.drives {
            let v = body.at(c.r).dot(&c.along);
            (m.rim_speed, m.motor_force) = rotor(m, c, v, dt);
        } else {
            m.motor_force = 0.0;
        }
        if m.drives() {
            m.energy += (m.drive_force * m.rim_speed).max(0.0) * dt;
        }
    }
    // 5. Integrate: back from the centre of mass to the body origin.
    let w = body.w;
    robot.velocity = body.v - Vector2::new(-w * r_cog.y, w * r_cog.x);
    robot.omega = w;
    robot.pose.x += robot.velocity.x * dt;
    robot.pose.y += robot.velocity.y * dt;
    robot.pose.theta = wrap_angle(robot.pose.theta + w * dt);
}

/// Steering and drive follow their commands within the module's limits.
fn actuate(m: &mut Module, dt: f64) {
    let lim = m.limits;
    if m.fault.steer || lim.passive {
        m.steer_rate = 0.0;
    } else {
        let want = m
            .cmd
            .steer_rate
            .clamp(-lim.max_steer_rate, lim.max_steer_rate);
        m.steer_rate += (want - m.steer_rate) * (dt / STEER_TAU).min(1.0);
        m.steer += m.steer_rate * dt;
        match lim.steer_limits {
            Some([lo, hi]) if m.steer < lo || m.steer > hi => {
                m.steer = m.steer.clamp(lo, hi);
                m.steer_rate = 0.0;
            }
            Some(_) => {}
            None => m.steer = wrap_angle(m.steer),
        }
    }
    if !m.drives() {
        m.rim_speed = 0.0;
    }
}

/// Normal loads of the attached modules `idx`, N (cached on level ground).
fn support_loads(
    robot: &mut Robot,
    idx: &[usize],
    terrain: &Terrain,
    eff_cog: Vector2<f64>,
    weight: f64,
) -> Supports<f64> {
    let level = terrain.slope == 0.0;
    if let (Some(cached), true) = (&robot.level_loads, level)
        && cached.len() == idx.len()
    {
        return SmallVec::from_slice(cached);
    }
    let pos: Supports<Vector2<f64>> = idx
        .iter()
        .map(|&k| Vector2::new(robot.modules[k].mount.x, robot.modules[k].mount.y))
        .collect();
    let hull = newheel_core::stability::convex_hull(&pos);
    if newheel_core::stability::signed_margin(&hull, eff_cog) < 1e-6 {
        robot.tipped = true;
    }
    let ld = loads(&pos, eff_cog, weight);
    if level {
        robot.level_loads = Some(ld.to_vec());
    }
    ld
}

/// Applies module `k`'s rolling resistance to `body` and returns its
/// contact constraint (`None` for a passive caster, which only rolls).
fn contact(
    robot: &mut Robot,
    k: usize,
    cog: Vector2<f64>,
    terrain: &Terrain,
    body: &mut Motion,
    dt: f64,
) -> Option<Contact> {
    let origin = Vector2::new(robot.pose.x, robot.pose.y);
    let m = &mut robot.modules[k];
    m.impulse = Vector2::zeros();
    let mount = Vector2::new(m.mount.x, m.mount.y);
    let r = body.rot(mount - cog);
    let world = origin + body.rot(mount);
    let vc = body.at(r);
    if m.limits.passive && vc.norm() > 1e-6 {
        // A caster trails its velocity.
        m.steer = wrap_angle(vc.y.atan2(vc.x) - body.theta - m.mount.yaw);
    }
    let along = unit(body.theta + m.mount.yaw + m.steer);
    let across = Vector2::new(-along.y, along.x);
    let ground = ground_under(m, terrain, world, vc.dot(&along), vc.dot(&across));
    if m.drives() || m.limits.passive {
        let vl = vc.dot(&along);
        let rr = ground.rolling * m.load * (vl / vl.abs().max(0.01));
        let f = -along * rr;
        body.v += f * (dt * body.inv_mass);
        body.w += (r.x * f.y - r.y * f.x) * dt * body.inv_inertia;
    }
    if m.limits.passive {
        return None;
    }
    let drives = m.drives();
    // The soft constraints' stiffnesses: lateral, the damping c the
    // cornering stiffness gives at this speed (γ = 1 / (c·dt));
    // longitudinal, the servo and tyre in series.
    let damping = ground.cornering_stiffness * m.load / vc.norm().max(SLIP_SPEED_FLOOR);
    let Servo {
        a: servo_a,
        b: servo_b,
        tyre_c,
        v_target,
        stiff_l,
    } = servo(m, ground.slip_damping, dt);
    let cap = ground.mu * m.load * dt;
    Some(Contact {
        k,
        r,
        along,
        across,
        drives,
        servo_a,
        servo_b,
        tyre_c,
        v_target,
        stiff_l,
        stiff_t: (damping * dt).max(1e-12),
        fmax: m.limits.max_drive_force * dt,
        cap,
        cap2: cap * cap,
        drag_l: (ground.drag_long * m.load * dt).max(1e-12),
        drag_t: (ground.drag_lat * m.load * dt).max(1e-12),
    })
}

/// The contact coefficients under module `m` at world point `at`, its
/// ground speed `vl` along and `vt` across the wheel: rigid ground's, or
/// a soil's for this step (and its sinkage).
fn ground_under(
    m: &mut Module,
    terrain: &Terrain,
    at: Vector2<f64>,
    vl: f64,
    vt: f64,
) -> newheel_core::strategy::TerrainParams {
    match terrain.ground(at.x, at.y) {
        Ground::Rigid(p) => {
            m.sinkage = 0.0;
            p
        }
        Ground::Soil(soil) => super::soil_contact::ground(m, soil, terrain.gravity(), vl, vt),
    }
}

/// The rim speed after the step and the motor's force, N.
///
/// While the tyre grips: the servo's implicit solve at the contact's
/// final speed `v_ground` (the rim is what the tyre law says, exactly what
/// odometry should read), with the motor's force at its limit if the solve
/// asks for more. Once the ground took less than the tyre law asks (the
/// friction circle clipped the impulse), the rotor's own balance: m_r (v⁺ − v)/dt = F_motor − F_tyre, with
/// F_motor the servo's F_ff + K (v_cmd − v⁺) within the force limit.
///
/// Fix (a slipping tyre stalled the motor): the rim used to follow the
/// tyre law even when the impulse had been clipped, so a healthy drive
/// pushing harder than μ·N stood still at full current, like a seized
/// one, and the wheel's stall detector flagged it. It now spins up on what
/// the ground does not take.
fn rotor(m: &Module, c: &Contact, v_ground: f64, dt: f64) -> (f64, f64) {
    let tyre = m.drive_force;
    let inertia = ROTOR_MASS_KG / dt;
    let lim = m.limits.max_drive_force;
    let slides = m.impulse.norm() >= c.cap * (1.0 - 1e-6);
    if !slides {
        let rim = (c.servo_a + c.tyre_c * v_ground) / c.servo_b;
        let motor = c.tyre_c * (rim - v_ground) + inertia * (rim - m.rim_speed);
        if motor.abs() <= lim {
            return (rim, motor);
        }
        // The motor at its limit and the tyre gripping: the rim settles
        // where the tyre passes what the motor gives,
        // m_r (v⁺ − v)/dt = F_max − c (v⁺ − v_ground). Balancing the rotor
        // against the impulse the solver clipped at F_max instead froze
        // the rim wherever it was (a drive stuck at −0.42 m/s for 15 s
        // against a −0.25 m/s command, issue 17).
        let motor = motor.clamp(-lim, lim);
        let rim = (inertia * m.rim_speed + motor + c.tyre_c * v_ground) / (inertia + c.tyre_c);
        return (rim, motor);
    }
    let gain = c.servo_b - inertia - c.tyre_c;
    let free = (c.servo_a - tyre) / (inertia + gain);
    let servo = c.servo_a - inertia * m.rim_speed - gain * free;
    if servo.abs() <= lim {
        (free, servo)
    } else {
        let motor = servo.clamp(-lim, lim);
        (m.rim_speed + (motor - tyre) / inertia, motor)
    }
}

/// The drive servo and the tyre of a rolling wheel, implicit in the rim
/// speed (see [`Contact`]).
struct Servo {
    a: f64,
    b: f64,
    tyre_c: f64,
    v_target: f64,
    stiff_l: f64,
}

fn servo(m: &Module, slip_damping: f64, dt: f64) -> Servo {
    // Servo and tyre in series, implicit in the rim speed:
    // m_r (v⁺ − v)/dt = F_ff + K (v_cmd − v⁺) − c (v⁺ − v_ground) gives
    // v⁺ = (a + c·v_ground) / b, so the tyre force c (v⁺ − v_ground) is a
    // soft constraint towards a / (b − c) with damping c (b − c) / b.
    let tyre_c = (slip_damping * m.load).max(1e-9);
    let gain = m.limits.max_drive_force / SERVO_SPEED_BAND_MPS;
    let v_cmd = m
        .cmd
        .drive_speed
        .clamp(-m.limits.max_speed, m.limits.max_speed);
    let ff = m
        .cmd
        .drive_force
        .clamp(-m.limits.max_drive_force, m.limits.max_drive_force);
    let inertia = ROTOR_MASS_KG / dt;
    let servo_a = inertia * m.rim_speed + ff + gain * v_cmd;
    let servo_b = inertia + gain + tyre_c;
    let v_target = servo_a / (servo_b - tyre_c);
    let c_eff = tyre_c * (servo_b - tyre_c) / servo_b;
    Servo {
        a: servo_a,
        b: servo_b,
        tyre_c,
        v_target,
        stiff_l: (c_eff * dt).max(1e-12),
    }
}
