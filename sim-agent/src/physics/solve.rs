//! The contact solver of one step ([`solve_contacts`]): the contacts'
//! per-step constants ([`Contact`]), the body's motion during the solve
//! ([`Motion`]), and two ways to the same impulses.
//!
//! - **Direct.** While every contact rolls and none reaches a limit, each
//!   is a linear soft constraint `J·v⁺ + γ·λ = t` on the body's three
//!   degrees of freedom, so `(M + Σ Jᵀ J / γ) v⁺ = M v₀ + Σ Jᵀ t / γ` is
//!   one 3×3 symmetric positive-definite solve and the impulses follow
//!   from `λ = (t − J·v⁺) / γ`. This is the fixed point sequential
//!   impulses iterate towards, reached exactly.
//! - **Sequential impulses** (projected Gauss–Seidel, [`ITERATIONS`]
//!   sweeps, each accumulated impulse clamped to its limit) when a wheel is
//!   locked, or the direct solution leaves a friction circle or a motor's
//!   force limit.
//!
//! The hot loop of the simulator: the inner loops have no allocation,
//! division or square root unless they clamp.

use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use smallvec::SmallVec;

use super::{ITERATIONS, Module};

/// Per-step constants of one contact, precomputed so the solvers' inner
/// loops have no division and no square root unless they clamp.
#[derive(Debug)]
pub(super) struct Contact {
    pub k: usize,
    pub r: Vector2<f64>,
    pub along: Vector2<f64>,
    pub across: Vector2<f64>,
    /// Rolling wheel (soft constraints, friction circle) or locked one
    /// (rigid, anisotropic Coulomb ellipse).
    pub drives: bool,
    /// Rolling wheel: the servo's and tyre's implicit terms (`a`, `b` of
    /// v_rim⁺ = (a + c·v) / b), the tyre's slip damping `c`, N per m/s,
    /// and the contact speed the pair drives towards, m/s.
    pub servo_a: f64,
    pub servo_b: f64,
    pub tyre_c: f64,
    pub v_target: f64,
    /// Rolling wheel: the stiffnesses (1/γ, N·s per m/s) of the soft
    /// constraints along and across the wheel.
    pub stiff_l: f64,
    pub stiff_t: f64,
    /// Rolling wheel: drive impulse limit, and the friction circle's
    /// radius and its square, N·s.
    pub fmax: f64,
    pub cap: f64,
    pub cap2: f64,
    /// Locked wheel: semi-axes of the friction ellipse along and across,
    /// N·s.
    pub drag_l: f64,
    pub drag_t: f64,
}

impl Contact {
    /// The rolling wheel's two rows: the constraint's direction in the
    /// body's (vx, vy, ω) space, its stiffness 1/γ and its target speed.
    fn rows(&self) -> [(Vector3<f64>, f64, f64); 2] {
        let j = |d: Vector2<f64>| Vector3::new(d.x, d.y, self.r.x * d.y - self.r.y * d.x);
        [
            (j(self.along), self.stiff_l, self.v_target),
            (j(self.across), self.stiff_t, 0.0),
        ]
    }
}

/// What sequential impulses need of a contact beyond [`Contact`], computed
/// only when they run: the compliances γ and 1 / (k + γ) along and across
/// a rolling wheel (k its effective inverse mass there), and a locked
/// wheel's inverse effective-mass matrix and the inverse semi-axes of its
/// friction ellipse, 1/(N·s).
struct Sequential {
    gamma_l: f64,
    inv_l: f64,
    gamma: f64,
    inv_t: f64,
    kinv: Matrix2<f64>,
    inv_al: f64,
    inv_at: f64,
}

impl Sequential {
    fn new(c: &Contact, body: &Motion) -> Self {
        let rp = Vector2::new(-c.r.y, c.r.x);
        let kmat = Matrix2::identity() * body.inv_mass + rp * rp.transpose() * body.inv_inertia;
        let (gamma_l, gamma) = (1.0 / c.stiff_l, 1.0 / c.stiff_t);
        Sequential {
            gamma_l,
            inv_l: 1.0 / (c.along.dot(&(kmat * c.along)) + gamma_l),
            gamma,
            inv_t: 1.0 / (c.across.dot(&(kmat * c.across)) + gamma),
            kinv: if c.drives {
                Matrix2::zeros()
            } else {
                kmat.try_inverse().unwrap_or_else(Matrix2::zeros)
            },
            inv_al: 1.0 / c.drag_l,
            inv_at: 1.0 / c.drag_t,
        }
    }
}

/// The body's state during a step: the rotation of its heading, and the
/// velocity of its centre of mass (world, m/s) and its yaw rate (rad/s).
pub(super) struct Motion {
    pub theta: f64,
    pub st: f64,
    pub ct: f64,
    pub v: Vector2<f64>,
    pub w: f64,
    pub mass: f64,
    pub inertia: f64,
    pub inv_mass: f64,
    pub inv_inertia: f64,
}

impl Motion {
    pub fn rot(&self, v: Vector2<f64>) -> Vector2<f64> {
        Vector2::new(self.ct * v.x - self.st * v.y, self.st * v.x + self.ct * v.y)
    }

    /// Velocity of a point at `r` from the centre of mass (world).
    pub fn at(&self, r: Vector2<f64>) -> Vector2<f64> {
        self.v + Vector2::new(-self.w * r.y, self.w * r.x)
    }

    /// Applies impulse `p` (N·s, world) at `r` from the centre of mass.
    pub fn push(&mut self, r: Vector2<f64>, p: Vector2<f64>) {
        self.v += p * self.inv_mass;
        self.w += (r.x * p.y - r.y * p.x) * self.inv_inertia;
    }
}

/// Solves `contacts` for the modules' impulses and the body's motion after
/// them: directly when it can ([module doc](self)), else by sequential
/// impulses. Returns whether the direct solve served.
pub(super) fn solve_contacts(
    modules: &mut [Module],
    contacts: &[Contact],
    body: &mut Motion,
) -> bool {
    if direct(modules, contacts, body) {
        return true;
    }
    for c in contacts {
        modules[c.k].impulse = Vector2::zeros();
    }
    gauss_seidel(modules, contacts, body, ITERATIONS);
    false
}

/// The direct solve; `false`, with nothing changed, when a wheel is locked
/// or the unclamped solution breaks a limit.
fn direct(modules: &mut [Module], contacts: &[Contact], body: &mut Motion) -> bool {
    if contacts.iter().any(|c| !c.drives) {
        return false;
    }
    let m = Vector3::new(body.mass, body.mass, body.inertia);
    let mut a = Matrix3::from_diagonal(&m);
    let mut b = m.component_mul(&Vector3::new(body.v.x, body.v.y, body.w));
    for c in contacts {
        for (j, stiffness, t) in c.rows() {
            a.ger(stiffness, &j, &j, 1.0);
            b.axpy(t * stiffness, &j, 1.0);
        }
    }
    let Some(chol) = a.cholesky() else {
        return false;
    };
    let v = chol.solve(&b);
    if !v.iter().all(|x| x.is_finite()) {
        return false;
    }
    // Twice over the contacts, checking before writing: cheaper than
    // keeping the impulses.
    let impulse = |c: &Contact| {
        let [(jl, sl, tl), (jt, st, tt)] = c.rows();
        Vector2::new((tl - jl.dot(&v)) * sl, (tt - jt.dot(&v)) * st)
    };
    let within = |c: &Contact| {
        let p = impulse(c);
        p.x.abs() <= c.fmax && p.norm_squared() <= c.cap2
    };
    if !contacts.iter().all(within) {
        return false;
    }
    for c in contacts {
        modules[c.k].impulse = impulse(c);
    }
    body.v = Vector2::new(v.x, v.y);
    body.w = v.z;
    true
}

/// `sweeps` sweeps of sequential impulses over `contacts`, from the
/// modules' current impulses, each accumulated impulse clamped to its
/// friction limit.
fn gauss_seidel(modules: &mut [Module], contacts: &[Contact], body: &mut Motion, sweeps: usize) {
    let seq: SmallVec<[Sequential; 8]> =
        contacts.iter().map(|c| Sequential::new(c, body)).collect();
    for _ in 0..sweeps {
        for (c, q) in contacts.iter().zip(&seq) {
            let m = &mut modules[c.k];
            let vc = body.at(c.r);
            let old = m.impulse;
            let acc = if c.drives {
                // Along and across: soft, the tyre's slip stiffnesses.
                let dl = (c.v_target - vc.dot(&c.along) - q.gamma_l * old.x) * q.inv_l;
                let dlat = -(vc.dot(&c.across) + q.gamma * old.y) * q.inv_t;
                let mut acc = old + Vector2::new(dl, dlat);
                acc.x = acc.x.clamp(-c.fmax, c.fmax);
                let n2 = acc.norm_squared();
                if n2 > c.cap2 {
                    acc *= c.cap / n2.sqrt();
                }
                acc
            } else {
                locked_impulse(q, old, vc, (c.along, c.across))
            };
            m.impulse = acc;
            let d = acc - old;
            body.push(c.r, c.along * d.x + c.across * d.y);
        }
    }
}

/// Below this sliding speed, m/s, a locked wheel whose sticking impulse
/// leaves its friction ellipse is scaled back onto it along that impulse;
/// above it the slide's own direction sets the force.
const SLIDE_DIRECTION_MIN_MPS: f64 = 1e-3;

/// A locked wheel's accumulated impulse (along, across), N·s: the impulse
/// that stops its contact point if that lies inside the friction ellipse
/// (it sticks); otherwise it slides, and the force is the point of the
/// ellipse that dissipates the most for the sliding velocity `vc` (the
/// maximum-dissipation principle: the force's direction is normal to the
/// ellipse where `−v` points, `P = −(A_l² v_l, A_t² v_t) / ‖(A_l v_l, A_t v_t)‖`).
/// Scaling the sticking impulse back instead would aim the friction
/// through the body's effective-mass coupling, not against the slide: a
/// wheel dragged straight along its tread then pulled sideways with
/// 40 % of its drag (dead-drag-3, issue 17).
fn locked_impulse(
    q: &Sequential,
    old: Vector2<f64>,
    vc: Vector2<f64>,
    (along, across): (Vector2<f64>, Vector2<f64>),
) -> Vector2<f64> {
    let p_world = q.kinv * (-vc);
    let acc = old + Vector2::new(p_world.dot(&along), p_world.dot(&across));
    let e = (acc.x * q.inv_al).powi(2) + (acc.y * q.inv_at).powi(2);
    if e <= 1.0 {
        return acc;
    }
    let (vl, vt) = (vc.dot(&along), vc.dot(&across));
    let (al, at) = (1.0 / q.inv_al, 1.0 / q.inv_at);
    let den = ((al * vl).powi(2) + (at * vt).powi(2)).sqrt();
    if vc.norm() < SLIDE_DIRECTION_MIN_MPS || den < 1e-15 {
        return acc / e.sqrt();
    }
    -Vector2::new(al * al * vl, at * at * vt) / den
}

#[cfg(test)]
mod tests;
