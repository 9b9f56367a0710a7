//! Simulator speed: the real-time factor of fast lockstep mode (the agents'
//! very cores and the physics in one process) for 1, 10 and 50 four-wheel
//! robots driving to a goal 25 m away while turning half a circle (they
//! drive the whole timed run: a parked robot would flatter the figure).
//! Beside it, the same robots with the physics alone (no agents, every
//! wheel rolling straight), the floor the cores add to; and for one robot
//! the same run on a soil (lunar regolith in lunar gravity, the
//! terramechanics contact read from its tables), timed in the same loop as
//! the rigid one.

use std::time::Instant;

use anyhow::{Context, Result};
use newheel_body_agent::BodyConfig;
use newheel_formats::description::RobotDescription;
use newheel_schemas::{Command, GotoCommand, Pose2};
use newheel_sim_agent::fast::FastSim;
use newheel_sim_agent::physics;
use newheel_sim_agent::terrain::Terrain;

use super::{Figure, Goal, Size, median, progress};

/// Simulated seconds per timed run: one robot runs 60 s (some 50 ms of
/// CPU; this machine's thread clock ticks every 4 ms, so a 10 s run of
/// 8–12 ms read 1250× or 833× by the tick alone), the fleets 10 s.
fn sim_secs(n: usize) -> f64 {
    if n == 1 { 60.0 } else { 10.0 }
}

/// Goal offset from each robot's start, m: at 0.5 m/s it takes some 52 s,
/// so a 60 s run is driven, not parked.
const GOAL_OFFSET_M: f64 = 18.0;

fn world(n: usize, terrain: Terrain, goal: bool) -> Result<FastSim> {
    let path = crate::robot_file("square4");
    let model = RobotDescription::load_model(&path)
        .with_context(|| format!("loading {}", path.display()))?;
    let mut sim = FastSim::new(terrain, 1e-3);
    for k in 0..n {
        // Robots 3 m apart on a grid: they never meet.
        let start = Pose2 {
            x: 3.0 * (k % 10) as f64,
            y: 3.0 * (k / 10) as f64,
            theta: 0.0,
        };
        let body = BodyConfig::new(model.id().clone());
        let r = sim.add_robot(&model, start, body);
        let _ = r;
    }
    sim.run_for(0.2);
    for r in (0..n).filter(|_| goal) {
        let p = sim.robots[r].physics.pose;
        sim.command(
            r,
            Command::Goto(GotoCommand {
                x: p.x + GOAL_OFFSET_M,
                y: p.y + GOAL_OFFSET_M,
                theta: 3.14,
            }),
        );
    }
    Ok(sim)
}

/// Lunar regolith in lunar gravity, a soil.
fn lunar() -> Terrain {
    Terrain::level(newheel_sim_agent::terrain::Preset::LunarRegolith)
}

/// Time this thread has spent on a CPU, s (`CLOCK_THREAD_CPUTIME_ID`,
/// which the kernel brings up to date when read, to the nanosecond): what
/// a run costs, whoever else shares the machine. `/proc/thread-self/
/// schedstat`, read before, advances only at the scheduler's 4 ms tick
/// here, so a 56 ms run read 1071× or 1000× by the tick alone.
pub fn thread_cpu_s() -> f64 {
    use nix::time::{ClockId, clock_gettime};
    clock_gettime(ClockId::CLOCK_THREAD_CPUTIME_ID)
        .map_or(f64::NAN, |t| t.tv_sec() as f64 + t.tv_nsec() as f64 * 1e-9)
}

/// Real-time factors of one timed run: (wall clock, on-CPU time).
fn time_agents(n: usize, terrain: Terrain) -> Result<(f64, f64)> {
    let mut sim = world(n, terrain, true)?;
    let (t0, c0) = (Instant::now(), thread_cpu_s());
    let secs = sim_secs(n);
    sim.run_for(secs);
    Ok((
        secs / t0.elapsed().as_secs_f64(),
        secs / (thread_cpu_s() - c0),
    ))
}

fn time_physics(n: usize) -> Result<f64> {
    // No goal: the wheels stand straight, and all roll at 0.4 m/s.
    let mut sim = world(n, Terrain::default(), false)?;
    for sr in &mut sim.robots {
        for m in &mut sr.physics.modules {
            m.cmd.drive_speed = 0.4;
            m.cmd.steer_rate = 0.0;
        }
    }
    let secs = sim_secs(n);
    let steps = (secs / sim.dt).round() as usize;
    let c0 = thread_cpu_s();
    for _ in 0..steps {
        for sr in &mut sim.robots {
            physics::step(&mut sr.physics, &sim.terrain, sim.dt);
        }
    }
    Ok(secs / (thread_cpu_s() - c0))
}

/// Runs the benchmark.
pub fn run(size: Size) -> Result<Vec<Figure>> {
    let mut out = Vec::new();
    for n in [1usize, 10, 50] {
        let reps = size.pick(if n == 50 { 1 } else { 3 }, if n == 50 { 3 } else { 7 });
        progress(
            "sim",
            &format!("{n} robot(s), {reps} run(s) of {} s simulated", sim_secs(n)),
        );
        let mut wall = Vec::new();
        let mut cpu = Vec::new();
        let mut phys = Vec::new();
        let mut soil = Vec::new();
        for _ in 0..reps {
            let (w, c) = time_agents(n, Terrain::default())?;
            wall.push(w);
            cpu.push(c);
            phys.push(time_physics(n)?);
            if n == 1 {
                soil.push(time_agents(n, lunar())?.1);
            }
        }
        let goal = |g: f64| if n == 1 { Goal::AtLeast(g) } else { Goal::None };
        // On-CPU real-time factor: the run's own CPU time, so it holds
        // still when others load the machine; the goal is judged on it.
        // The baseline is the physics alone (same on-CPU measure): `ratio`
        // is the share of the physics-only speed left with the agents'
        // cores in the loop.
        let mut f = Figure::with_baseline(
            "sim",
            &format!("rtf_cpu_{n}_robots"),
            median(&cpu),
            "x real time",
            Some(median(&phys)),
            goal(1000.0),
        );
        f.goal = f.goal.map(|g| format!("{g} (median of {reps})"));
        out.push(f);
        if n == 1 {
            // The soil's cost: the baseline is the rigid run of the same
            // loop, so `ratio` is the share of rigid-ground speed kept.
            let mut f = Figure::with_baseline(
                "sim",
                "rtf_cpu_1_robots_soil",
                median(&soil),
                "x real time",
                Some(median(&cpu)),
                Goal::AtLeast(1000.0),
            );
            f.goal = f.goal.map(|g| format!("{g} (median of {reps})"));
            out.push(f);
        }
        out.push(Figure::new(
            "sim",
            &format!("rtf_wall_{n}_robots"),
            median(&wall),
            "x real time",
            Goal::None,
        ));
    }
    out.push(Figure::new(
        "sim",
        "soil_table_build_ms",
        table_build_ms(),
        "ms",
        Goal::None,
    ));
    Ok(out)
}

/// What building one soil table costs (once per soil, wheel and gravity in
/// a process), ms of this thread's CPU.
fn table_build_ms() -> f64 {
    use newheel_sim_agent::soil::Soil;
    use newheel_sim_agent::terramech::WheelSize;
    use newheel_sim_agent::terramech::table::{SoilTable, TableKey};
    let key = TableKey {
        soil: Soil::Sand,
        // A size no run of this process uses, so it is built here.
        wheel: WheelSize {
            radius: 0.111,
            width: 0.097,
        },
        gravity: 9.80665,
    };
    let c0 = thread_cpu_s();
    let t = SoilTable::build(key);
    let ms = (thread_cpu_s() - c0) * 1e3;
    std::hint::black_box(t);
    ms
}

#[cfg(test)]
mod tests {
    use super::thread_cpu_s;

    /// Regression: the bench read its CPU time from
    /// `/proc/thread-self/schedstat`, which here advanced in 4 ms ticks, so
    /// one robot's 60 s run (some 36–56 ms of CPU) read 1071×, 1154× or
    /// 1250× by the tick alone.
    #[test]
    fn the_cpu_clock_is_finer_than_the_scheduler_tick() {
        let c0 = thread_cpu_s();
        assert!(c0.is_finite() && c0 > 0.0, "{c0}");
        let mut c1 = c0;
        for _ in 0..10_000_000 {
            c1 = thread_cpu_s();
            if c1 != c0 {
                break;
            }
        }
        assert!(c1 > c0, "the clock never moved");
        assert!(c1 - c0 < 1e-3, "the clock stepped by {} s", c1 - c0);
    }
}
