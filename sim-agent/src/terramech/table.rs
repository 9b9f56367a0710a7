//! The terramechanics contact tabulated, so the simulator's 1 kHz step
//! reads a few interpolations per wheel instead of solving the sinkage
//! and integrating the contact arc (about 40 solves of 33-point integrals).
//!
//! One table per (soil, wheel radius, width, gravity), built once per
//! process on first use (about 0.1 s) and shared: loads on a logarithmic
//! axis from 0.2 N to 5 kN, slip from −1 to 1 in steps of 0.05, and the
//! side-slip angle's sine on a grid dense near zero. Between nodes the
//! table is linear (bilinear in log load and slip), within 2 % of the
//! direct model (tested).
//!
//! [`SoilTable::ground`] turns a wheel's state into the rigid model's
//! contact coefficients for one step ([`TerrainParams`]): the simulator's
//! solver stays the same, and the coefficients are secants of the soil's
//! curves at the step's operating point.

use std::sync::{Arc, Mutex, OnceLock};

use newheel_core::strategy::TerrainParams;

use super::{WheelSize, drive, lateral, locked};
use crate::soil::Soil;

const LOAD_MIN_N: f64 = 0.2;
const LOAD_MAX_N: f64 = 5000.0;
const LOADS: usize = 28;
const SLIPS: usize = 41;
/// Sines of the side-slip angle tabulated (the lateral force rises
/// steeply at small angles).
const SIN_BETA: [f64; 13] = [
    0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.65, 0.8, 0.9, 1.0,
];
/// Tables kept at once (about 150 kB each): beyond, the oldest is
/// forgotten (modules using it keep their own handle), so modules of ever
/// new sizes from the network cannot grow the cache without bound.
const MAX_TABLES: usize = 64;
/// Below this slip the thrust's secant is its slope at zero.
const SLIP_SECANT_MIN: f64 = 0.01;

/// What identifies a table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableKey {
    /// The soil.
    pub soil: Soil,
    /// The wheel.
    pub wheel: WheelSize,
    /// Gravity, m/s².
    pub gravity: f64,
}

/// What the table holds per load and slip, read together (one node is
/// half a cache line): sinkage, m, and per newton of load the thrust, the
/// compaction resistance and the lateral force sliding sideways (sin β =
/// 1, the friction circle's share each step reads).
type Node = [f64; 4];
const SINKAGE: usize = 0;
const THRUST: usize = 1;
const RESISTANCE: usize = 2;
const LATERAL_SAT: usize = 3;

/// The tabulated contact of one wheel on one soil; per load and slip the
/// values are ratios to the load (sinkage in m).
#[derive(Debug)]
pub struct SoilTable {
    key: TableKey,
    /// [load][slip].
    nodes: Vec<Node>,
    /// Lateral force / load, [load][slip][sin β].
    lateral: Vec<f64>,
    /// Locked wheel: drag along / load, across / load, sinkage m, [load].
    locked: Vec<[f64; 3]>,
}

impl PartialEq for SoilTable {
    fn eq(&self, other: &Self) -> bool {
        self.key == other.key
    }
}

fn load_at(i: usize) -> f64 {
    let f = i as f64 / (LOADS - 1) as f64;
    (LOAD_MIN_N.ln() + f * (LOAD_MAX_N.ln() - LOAD_MIN_N.ln())).exp()
}

fn slip_at(i: usize) -> f64 {
    -1.0 + 2.0 * i as f64 / (SLIPS - 1) as f64
}

/// Index and weight of `x` on a uniform axis of `n` nodes over [lo, hi].
fn uniform(x: f64, lo: f64, hi: f64, n: usize) -> (usize, f64) {
    let f = ((x - lo) / (hi - lo)).clamp(0.0, 1.0) * (n - 1) as f64;
    // `f` is not negative, so the cast is its floor (and cheaper: without
    // SSE4.1, `floor` is a library call); NaN casts to 0.
    let i = (f as usize).min(n - 2);
    (i, f - i as f64)
}

/// Index and weight of `x` on the [`SIN_BETA`] axis.
fn on_sin_beta(x: f64) -> (usize, f64) {
    let x = x.clamp(0.0, 1.0);
    let i = SIN_BETA
        .partition_point(|&v| v <= x)
        .clamp(1, SIN_BETA.len() - 1)
        - 1;
    (i, (x - SIN_BETA[i]) / (SIN_BETA[i + 1] - SIN_BETA[i]))
}

/// A load located on one table's load axis, with what that table says at
/// the load alone: worth keeping while the load holds (on level ground it
/// changes only when a module comes or goes). From
/// [`SoilTable::locate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadAt {
    load: f64,
    i: usize,
    u: f64,
    /// Thrust per load at zero slip and at full slip.
    h0: f64,
    h_sat: f64,
    /// Locked wheel: drag along and across per load, sinkage m.
    locked: [f64; 3],
}

impl LoadAt {
    /// The load it locates, N.
    pub fn load(&self) -> f64 {
        self.load
    }

    /// A locked wheel's sinkage under this load, m.
    pub fn locked_sinkage(&self) -> f64 {
        self.locked[2]
    }
}

/// Load cell and weight of `load`, N, on the logarithmic load axis.
fn load_axis(load: f64) -> (usize, f64) {
    uniform(
        load.max(LOAD_MIN_N).ln(),
        LOAD_MIN_N.ln(),
        LOAD_MAX_N.ln(),
        LOADS,
    )
}

/// Where one load and slip fall on the table's axes: load cell `i` and
/// weight `u`, slip cell `k` and weight `w`.
#[derive(Debug, Clone, Copy)]
struct At {
    i: usize,
    u: f64,
    k: usize,
    w: f64,
}

impl At {
    /// Load cell `i`, weight `u`, at `slip`.
    fn new((i, u): (usize, f64), slip: f64) -> At {
        At { i, u, k: 0, w: 0.0 }.with_slip(slip)
    }

    /// The same load at another slip.
    fn with_slip(self, slip: f64) -> At {
        let (k, w) = uniform(slip, -1.0, 1.0, SLIPS);
        At { k, w, ..self }
    }
}

fn lerp(a: f64, b: f64, t: f64) -> f64 {
    a + (b - a) * t
}

fn lerp_node(a: Node, b: Node, t: f64) -> Node {
    std::array::from_fn(|j| lerp(a[j], b[j], t))
}

impl SoilTable {
    /// Builds the table (about 0.1 s).
    pub fn build(key: TableKey) -> Self {
        let soil = key.soil.params();
        let mut t = SoilTable {
            key,
            nodes: Vec::with_capacity(LOADS * SLIPS),
            lateral: Vec::with_capacity(LOADS * SLIPS * SIN_BETA.len()),
            locked: Vec::with_capacity(LOADS),
        };
        for i in 0..LOADS {
            let w = load_at(i);
            for k in 0..SLIPS {
                let s = slip_at(k);
                let d = drive(&soil, key.wheel, w, s);
                for sb in SIN_BETA {
                    t.lateral
                        .push(lateral(&soil, key.wheel, &d, s, sb, key.gravity) / w);
                }
                let sat = t.lateral.last().copied().unwrap_or(0.0);
                t.nodes
                    .push([d.sinkage_m, d.thrust_n / w, d.resistance_n / w, sat]);
            }
            let l = locked(&soil, key.wheel, w, key.gravity);
            t.locked.push([l.along_n / w, l.across_n / w, l.sinkage_m]);
        }
        t
    }

    /// The table of `key`, built on first use and shared (the last
    /// [`MAX_TABLES`] kept).
    pub fn get(key: TableKey) -> Arc<SoilTable> {
        static TABLES: OnceLock<Mutex<Vec<Arc<SoilTable>>>> = OnceLock::new();
        let cell = TABLES.get_or_init(|| Mutex::new(Vec::new()));
        // A poisoned lock only means another thread panicked mid-build:
        // the list itself is still valid.
        let mut list = cell.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(t) = list.iter().find(|t| t.key == key) {
            return t.clone();
        }
        let t = Arc::new(SoilTable::build(key));
        if list.len() >= MAX_TABLES {
            list.remove(0);
        }
        list.push(t.clone());
        t
    }

    /// Its key.
    pub fn key(&self) -> TableKey {
        self.key
    }

    /// Where `load` and `slip` fall on the axes.
    fn at(load: f64, slip: f64) -> At {
        At::new(load_axis(load), slip)
    }

    /// Locates `load`, N, on this table (see [`LoadAt`]).
    pub fn locate(&self, load: f64) -> LoadAt {
        let a = Self::at(load, 0.0);
        LoadAt {
            load,
            i: a.i,
            u: a.u,
            h0: self.node(a, SLIPS / 2)[THRUST],
            h_sat: self.node(a, SLIPS - 1)[THRUST],
            locked: self.locked_at(a),
        }
    }

    /// The node at slip node `k`, interpolated in load.
    fn node(&self, a: At, k: usize) -> Node {
        let v = &self.nodes;
        lerp_node(v[a.i * SLIPS + k], v[(a.i + 1) * SLIPS + k], a.u)
    }

    /// The node at `a`, interpolated in load and slip.
    fn read(&self, a: At) -> Node {
        lerp_node(self.node(a, a.k), self.node(a, a.k + 1), a.w)
    }

    /// The lateral force per load at `a` and side-slip sine `sin_beta`.
    fn lateral_at(&self, a: At, sin_beta: f64) -> f64 {
        let (b, x) = on_sin_beta(sin_beta);
        let nb = SIN_BETA.len();
        let cell = |i: usize, k: usize| {
            let row = &self.lateral[(i * SLIPS + k) * nb..];
            lerp(row[b], row[b + 1], x)
        };
        lerp(
            lerp(cell(a.i, a.k), cell(a.i, a.k + 1), a.w),
            lerp(cell(a.i + 1, a.k), cell(a.i + 1, a.k + 1), a.w),
            a.u,
        )
    }

    /// Sinkage, m, of a wheel under `load` N at `slip`.
    pub fn sinkage(&self, load: f64, slip: f64) -> f64 {
        self.read(Self::at(load, slip))[SINKAGE]
    }

    /// Thrust, N.
    pub fn thrust(&self, load: f64, slip: f64) -> f64 {
        self.read(Self::at(load, slip))[THRUST] * load
    }

    /// Compaction resistance, N.
    pub fn resistance(&self, load: f64, slip: f64) -> f64 {
        self.read(Self::at(load, slip))[RESISTANCE] * load
    }

    /// Lateral force, N, at side-slip sine `sin_beta`.
    pub fn lateral(&self, load: f64, slip: f64, sin_beta: f64) -> f64 {
        self.lateral_at(Self::at(load, slip), sin_beta) * load
    }

    /// The most drawbar pull the wheel gives at any slip from 0 to 1, N
    /// (the pull saturates, and slip–sinkage can take it back down).
    pub fn max_pull(&self, load: f64) -> f64 {
        let a = Self::at(load, 0.0);
        (SLIPS / 2..SLIPS)
            .map(|k| {
                let n = self.node(a, k);
                n[THRUST] - n[RESISTANCE]
            })
            .fold(f64::NEG_INFINITY, f64::max)
            * load
    }

    /// A locked wheel's sliding forces along and across, N, and sinkage, m.
    pub fn locked(&self, load: f64) -> [f64; 3] {
        let r = self.locked_at(Self::at(load, 0.0));
        [r[0] * load, r[1] * load, r[2]]
    }

    /// Per load: drag along and across, sinkage, m.
    fn locked_at(&self, a: At) -> [f64; 3] {
        let (p, q) = (self.locked[a.i], self.locked[a.i + 1]);
        [
            lerp(p[0], q[0], a.u),
            lerp(p[1], q[1], a.u),
            lerp(p[2], q[2], a.u),
        ]
    }

    /// The rigid model's coefficients equivalent, for one step, to this
    /// soil under a wheel with normal load `load` N, rim speed `rim` m/s and
    /// ground speed along / across the wheel `vl`, `vt` m/s, locked or not;
    /// and its sinkage rolling at that slip, m (a locked wheel's is
    /// [`SoilTable::locked`]'s).
    ///
    /// - the rolling resistance is the compaction resistance less the
    ///   thrust at zero slip (what acts with the tyre at rest relative to
    ///   the ground);
    /// - the slip damping is the thrust curve's secant from zero slip to
    ///   the step's slip, per m/s of slip speed (the solver's tyre force
    ///   `c·(v_rim − v)` is then the soil's thrust at that slip);
    /// - the cornering stiffness is the lateral force's secant per
    ///   `sin β` (the solver's lateral force `C·N·sin β`);
    /// - the friction circle is the soil's saturated thrust or lateral
    ///   force, whichever is larger;
    /// - a locked wheel's drag coefficients are its sliding forces.
    pub fn ground(
        &self,
        load: f64,
        rim: f64,
        vl: f64,
        vt: f64,
        floor: f64,
    ) -> (TerrainParams, f64) {
        self.ground_at(self.locate(load), rim, vl, vt, floor)
    }

    /// [`SoilTable::ground`] with the load located already, on this table.
    pub fn ground_at(
        &self,
        load: LoadAt,
        rim: f64,
        vl: f64,
        vt: f64,
        floor: f64,
    ) -> (TerrainParams, f64) {
        let v_ref = rim.abs().max(vl.abs()).max(floor);
        let dir = if rim.abs() >= vl.abs() {
            rim.signum()
        } else {
            vl.signum()
        };
        let slip = (dir * (rim - vl) / v_ref).clamp(-1.0, 1.0);
        // The load located once while it holds, one pair of slip weights
        // for every lookup: this runs per wheel per step. All values per
        // newton of load.
        let a = At::new((load.i, load.u), slip);
        let [drag_long, drag_lat, _] = load.locked;
        let here = self.read(a);
        let h0 = load.h0;
        let secant = if slip.abs() < SLIP_SECANT_MIN {
            (self.read(a.with_slip(SLIP_SECANT_MIN))[THRUST] - h0) / SLIP_SECANT_MIN
        } else {
            (here[THRUST] - h0) / slip
        };
        let speed = (vl * vl + vt * vt).sqrt();
        let sin_beta = if speed > floor { vt.abs() / speed } else { 0.0 };
        let sb = sin_beta.max(SIN_BETA[1]);
        let saturated = (load.h_sat - h0).max(here[LATERAL_SAT]);
        let params = TerrainParams {
            mu: saturated,
            rolling: (here[RESISTANCE] - h0).max(0.0),
            drag_long,
            drag_lat,
            cornering_stiffness: self.lateral_at(a, sb) / sb,
            slip_damping: (secant / v_ref).max(0.0),
            gravity: self.key.gravity,
        };
        // A rolling wheel's sinkage; a locked one's is the caller's to take
        // from `locked` (it knows whether the wheel is locked).
        (params, here[SINKAGE])
    }
}
