use super::*;
use crate::geom::wrap_angle;
use crate::kinematics::Odometry;

/// SplitMix64 with Box–Muller: deterministic noise without a dev-dependency.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// A simulated gyro: healthy with a bias until `fault_at` s, then `fault`.
#[derive(Clone, Copy)]
struct Gyro {
    bias: f64,
    fault_at: f64,
    fault: Fault,
}

#[derive(Clone, Copy)]
enum Fault {
    None,
    /// An extra bias, rad/s.
    Bias(f64),
    /// Reads this constant, rad/s.
    Stuck(f64),
}

fn healthy(bias: f64) -> Gyro {
    Gyro {
        bias,
        fault_at: f64::INFINITY,
        fault: Fault::None,
    }
}

/// One reading at 100 Hz sampling: σ = 0.005 / √0.01 = 0.05 rad/s.
const READING_SIGMA: f64 = 0.05;
const DT: f64 = 0.02;
/// The spec's biases.
const BIASES: [f64; 4] = [0.01, -0.005, 0.008, -0.012];
/// Wheels off the origin: centroid (0.3, 0), RMS lever 0.4 m.
const CENTROID: Vector2<f64> = Vector2::new(0.3, 0.0);

/// A scenario: the truth, what the wheel fit reports, the gyros.
struct Scenario {
    seconds: f64,
    truth: fn(f64) -> Twist2,
    /// The wheel fit's yaw rate given the true one (it gets the centroid's
    /// velocity right regardless).
    wheel_wz: fn(f64, f64) -> f64,
    yaw_rate_variance: f64,
    stationary: fn(f64) -> bool,
    gyros: Vec<Gyro>,
}

struct Outcome {
    filter: PoseFilter,
    truth: Pose2,
    wheel_only: Pose2,
    fused: Pose2,
    outvotes: Vec<(f64, Outvote)>,
    /// Mean fused wz − true wz over the last third, rad/s.
    late_rate_error: f64,
    used_last: usize,
}

impl Outcome {
    fn fused_heading_error(&self) -> f64 {
        wrap_angle(self.fused.theta - self.truth.theta)
    }
    fn wheel_heading_error(&self) -> f64 {
        wrap_angle(self.wheel_only.theta - self.truth.theta)
    }
    fn position_error(p: Pose2, t: Pose2) -> f64 {
        (p.x - t.x).hypot(p.y - t.y)
    }
}

fn run(s: &Scenario, seed: u64) -> Outcome {
    let mut rng = Rng(seed);
    let mut f = PoseFilter::new(FusionConfig::default(), Pose2::default(), s.gyros.len());
    let (mut truth, mut odom) = (Pose2::default(), Odometry::default());
    let (mut outvotes, mut late, mut late_n, mut used_last) = (Vec::new(), 0.0, 0, 0);
    let steps = (s.seconds / DT).round() as usize;
    let mut gyros = vec![None; s.gyros.len()];
    for k in 1..=steps {
        let t = k as f64 * DT;
        let tw = (s.truth)(t);
        truth = integrate_pose(truth, tw, DT);
        let wz = (s.wheel_wz)(t, tw.wz);
        // The fit has the centroid's velocity right: v_c = v_o + ω × c.
        let vc = crate::geom::point_velocity(tw, CENTROID);
        let fit = crate::geom::twist_at_origin(
            Twist2 {
                vx: vc.x,
                vy: vc.y,
                wz,
            },
            CENTROID,
        );
        for (g, out) in s.gyros.iter().zip(gyros.iter_mut()) {
            *out = Some(match g.fault {
                Fault::Stuck(v) if t >= g.fault_at => v,
                Fault::Bias(b) if t >= g.fault_at => {
                    tw.wz + g.bias + b + READING_SIGMA * rng.normal()
                }
                _ => tw.wz + g.bias + READING_SIGMA * rng.normal(),
            });
        }
        let input = WheelOdometryInput {
            twist: fit,
            centroid: CENTROID,
            yaw_rate_variance: s.yaw_rate_variance,
            stationary: (s.stationary)(t),
            valid: true,
        };
        odom.integrate(fit, DT);
        let out = f.step(DT, &input, &gyros);
        if let Some(o) = out.outvoted {
            outvotes.push((t, o));
        }
        if 3 * k >= 2 * steps {
            late += out.twist.wz - tw.wz;
            late_n += 1;
        }
        used_last = out.gyros_used;
    }
    Outcome {
        fused: f.pose(),
        filter: f,
        truth,
        wheel_only: odom.pose,
        outvotes,
        late_rate_error: late / late_n.max(1) as f64,
        used_last,
    }
}

fn forward_turning(_: f64) -> Twist2 {
    Twist2 {
        vx: 0.3,
        vy: 0.0,
        wz: 0.05,
    }
}
fn never(_: f64) -> bool {
    false
}
/// A dragged wheel makes the others slip: the fit sees no rotation.
fn slipping(_: f64, _: f64) -> f64 {
    0.0
}

fn drag_scenario(gyros: Vec<Gyro>) -> Scenario {
    Scenario {
        seconds: 20.0,
        truth: forward_turning,
        wheel_wz: slipping,
        yaw_rate_variance: wheel_yaw_variance(0.005, 0.4, true),
        stationary: never,
        gyros,
    }
}

#[test]
fn dragged_wheel_slip_heading_drift_is_corrected_by_gyros() {
    // The scenario that ended 0.46 rad off: the fit reports ω = 0 with small
    // residuals while the body turns at 0.05 rad/s for 20 s.
    let s = drag_scenario(BIASES.iter().map(|&b| healthy(b)).collect());
    for seed in [1, 2, 3] {
        let o = run(&s, seed);
        let (fe, we) = (o.fused_heading_error(), o.wheel_heading_error());
        let (fp, wp) = (
            Outcome::position_error(o.fused, o.truth),
            Outcome::position_error(o.wheel_only, o.truth),
        );
        eprintln!(
            "drag seed {seed}: heading fused {fe:.4} wheel {we:.4} rad; position fused {fp:.3} wheel {wp:.3} m"
        );
        assert!(fe.abs() < 0.05, "fused heading error {fe}");
        assert!(
            (we + 1.0).abs() < 1e-6,
            "wheel-only should be 1 rad off: {we}"
        );
        assert!(fp < 0.25 * wp, "fused position {fp} vs wheel {wp}");
        assert!(o.outvotes.is_empty());
        assert_eq!(o.used_last, 4);
        // θ's variance stays small with gyros.
        // θ's σ is the unobservable (under drag) bias prior times 20 s; the
        // error is well within it, and wheel-only would claim far less.
        let sigma = o.filter.covariance()[5].sqrt();
        assert!(sigma < 0.25 && fe.abs() < 3.0 * sigma, "σ {sigma}");
    }
}

fn sinusoid(t: f64) -> Twist2 {
    Twist2 {
        vx: 0.2,
        vy: 0.1,
        wz: 0.3 * (0.5 * t).sin(),
    }
}

#[test]
fn bias_is_learned_on_a_healthy_run() {
    // All four biased one way: the consensus bias is the median, 0.0225.
    let gyros = [0.02, 0.03, 0.025, 0.015].map(healthy).to_vec();
    let s = Scenario {
        seconds: 60.0,
        truth: sinusoid,
        wheel_wz: |_, w| w,
        yaw_rate_variance: wheel_yaw_variance(0.002, 0.4, false),
        stationary: never,
        gyros,
    };
    let o = run(&s, 7);
    let (b, var) = o.filter.bias();
    eprintln!(
        "healthy: bias {b:.4} (σ {:.4}), late rate error {:.5}, heading error {:.4}",
        var.sqrt(),
        o.late_rate_error,
        o.fused_heading_error()
    );
    assert!((b - 0.0225).abs() < 0.004, "bias {b}");
    assert!(var < 0.01 * 1e-4, "bias variance {var}");
    // The mean over 20 s of the fused rate's ~0.03 rad/s per-tick noise
    // has σ ≈ 0.001 rad/s: 0.004 is 4σ.
    assert!(o.late_rate_error.abs() < 0.004, "{}", o.late_rate_error);
}

#[test]
fn bias_is_learned_while_stationary() {
    let gyros = [0.02, 0.03, 0.025, 0.015].map(healthy).to_vec();
    let s = Scenario {
        seconds: 10.0,
        truth: |_| Twist2::ZERO,
        wheel_wz: |_, w| w,
        yaw_rate_variance: f64::INFINITY,
        stationary: |_| true,
        gyros,
    };
    let o = run(&s, 11);
    let (b, _) = o.filter.bias();
    eprintln!("stationary: bias {b:.4}");
    assert!((b - 0.0225).abs() < 0.003, "bias {b}");
    // The zero-velocity update holds the pose.
    assert_eq!(o.fused, Pose2::default());
}

#[test]
fn a_gyro_biased_by_half_a_radian_per_second_is_outvoted_within_a_second() {
    let mut gyros: Vec<Gyro> = BIASES.iter().map(|&b| healthy(b)).collect();
    gyros[2].fault_at = 5.0;
    gyros[2].fault = Fault::Bias(0.5);
    let o = run(&drag_scenario(gyros), 5);
    eprintln!(
        "bias 0.5: outvotes {:?}, heading error {:.4}",
        o.outvotes
            .iter()
            .map(|(t, v)| (t, v.index))
            .collect::<Vec<_>>(),
        o.fused_heading_error()
    );
    assert_eq!(o.outvotes.len(), 1, "reported once");
    let (t, v) = o.outvotes[0];
    assert_eq!(v.index, 2);
    assert!(t > 5.0 && t <= 6.0, "outvoted at {t}");
    assert!(v.deviation > v.threshold && v.persisted_s >= 0.5);
    assert!(o.filter.consensus().is_outvoted(2));
    assert_eq!(o.used_last, 3);
    assert!(o.fused_heading_error().abs() < 0.05);
}

#[test]
fn a_gyro_stuck_at_zero_while_turning_is_outvoted() {
    let mut gyros: Vec<Gyro> = BIASES.iter().map(|&b| healthy(b)).collect();
    gyros[1].fault_at = 10.0;
    gyros[1].fault = Fault::Stuck(0.0);
    let s = Scenario {
        truth: |_| Twist2 {
            vx: 0.3,
            vy: 0.0,
            wz: 0.3,
        },
        ..drag_scenario(gyros)
    };
    let o = run(&s, 9);
    eprintln!(
        "stuck: outvotes at {:?}, heading error {:.4}",
        o.outvotes.first().map(|x| x.0),
        o.fused_heading_error()
    );
    assert_eq!(o.outvotes.len(), 1);
    let (t, v) = o.outvotes[0];
    assert_eq!(v.index, 1);
    assert!(t > 10.0 && t <= 11.0, "outvoted at {t}");
    assert!(v.deviation < -0.1);
    assert!(o.fused_heading_error().abs() < 0.05);
}

#[test]
fn healthy_gyros_three_sigma_apart_are_never_outvoted() {
    let gyros = [0.03, -0.03, 0.0, 0.01].map(healthy).to_vec();
    for seed in [21, 22, 23] {
        let s = Scenario {
            seconds: 120.0,
            truth: sinusoid,
            wheel_wz: |_, w| w,
            yaw_rate_variance: wheel_yaw_variance(0.002, 0.4, false),
            stationary: never,
            gyros: gyros.clone(),
        };
        let o = run(&s, seed);
        assert!(o.outvotes.is_empty(), "seed {seed}: {:?}", o.outvotes);
        assert_eq!(o.used_last, 4);
    }
}

#[test]
fn two_disagreeing_gyros_fall_back_to_the_one_agreeing_with_the_wheels() {
    let mut gyros = vec![healthy(0.01), healthy(-0.005)];
    gyros[0].fault_at = 2.0;
    gyros[0].fault = Fault::Bias(0.3);
    let s = Scenario {
        seconds: 10.0,
        truth: sinusoid,
        wheel_wz: |_, w| w,
        yaw_rate_variance: wheel_yaw_variance(0.002, 0.4, false),
        stationary: never,
        gyros,
    };
    let o = run(&s, 3);
    assert_eq!(o.outvotes.len(), 1);
    let (t, v) = o.outvotes[0];
    assert_eq!(v.index, 0);
    assert!(t > 2.0 && t <= 3.0, "outvoted at {t}");
    assert_eq!(o.used_last, 1);
    assert!(o.fused_heading_error().abs() < 0.05);
}

#[test]
fn two_gyros_agreeing_against_the_wheels_are_both_kept() {
    // Trusted wheels 0.15 rad/s off (an undetected slip): the gyros agree
    // with each other, so neither is outvoted.
    let s = Scenario {
        seconds: 10.0,
        truth: forward_turning,
        wheel_wz: |_, w| w + 0.15,
        yaw_rate_variance: wheel_yaw_variance(0.002, 0.4, false),
        stationary: never,
        gyros: vec![healthy(0.01), healthy(-0.005)],
    };
    let o = run(&s, 4);
    assert!(o.outvotes.is_empty());
    assert_eq!(o.used_last, 2);
    // Two disagreeing gyros under drag (no wheel to judge): both kept.
    let mut gyros = vec![healthy(0.01), healthy(-0.005)];
    gyros[0].fault_at = 1.0;
    gyros[0].fault = Fault::Bias(0.3);
    let o = run(&drag_scenario(gyros), 4);
    assert!(o.outvotes.is_empty());
    assert_eq!(o.used_last, 2);
}

fn input(twist: Twist2) -> WheelOdometryInput {
    WheelOdometryInput {
        twist,
        centroid: CENTROID,
        yaw_rate_variance: 1e-3,
        stationary: false,
        valid: true,
    }
}

#[test]
fn one_gyro_is_used_as_is() {
    let mut f = PoseFilter::new(FusionConfig::default(), Pose2::default(), 3);
    let out = f.step(
        DT,
        &input(Twist2 {
            vx: 0.1,
            vy: 0.0,
            wz: 0.0,
        }),
        &[None, Some(0.2), None],
    );
    assert_eq!(out.gyros_used, 1);
    let (b, _) = f.bias();
    assert_eq!(out.twist.wz, 0.2 - b);
    assert!((out.twist.wz - 0.2).abs() < 0.01);
    // The origin's velocity re-derived about the centroid: the fit said
    // ω = 0, so the origin moves as the centroid does, minus ω × c.
    assert!((out.twist.vy - (0.0 - out.twist.wz * CENTROID.x)).abs() < 1e-12);
}

#[test]
fn nan_gyro_readings_count_as_none() {
    let mut a = PoseFilter::new(FusionConfig::default(), Pose2::default(), 4);
    let mut b = a.clone();
    for k in 0..200 {
        let w = input(Twist2 {
            vx: 0.2,
            vy: 0.0,
            wz: 0.1,
        });
        let g = 0.1 + 0.001 * (k % 7) as f64;
        let oa = a.step(
            DT,
            &w,
            &[Some(g), Some(f64::NAN), Some(g), Some(f64::INFINITY)],
        );
        let ob = b.step(DT, &w, &[Some(g), None, Some(g), None]);
        assert_eq!(oa, ob);
        assert_eq!(oa.gyros_used, 2);
    }
    assert_eq!(a.covariance(), b.covariance());
}

#[test]
fn reset_sets_the_pose_and_keeps_the_bias() {
    let gyros = [0.02, 0.03, 0.025, 0.015].map(healthy).to_vec();
    let s = Scenario {
        seconds: 10.0,
        truth: forward_turning,
        wheel_wz: |_, w| w,
        yaw_rate_variance: wheel_yaw_variance(0.002, 0.4, false),
        stationary: never,
        gyros,
    };
    let mut f = run(&s, 13).filter;
    let bias = f.bias();
    assert!(f.covariance()[0] > 0.0);
    let p = Pose2 {
        x: 1.0,
        y: -2.0,
        theta: 0.5,
    };
    f.reset(p);
    assert_eq!(f.pose(), p);
    assert_eq!(f.covariance(), [0.0; 6]);
    assert_eq!(f.bias(), bias);
}

#[test]
fn resize_keeps_the_bias_and_starts_the_gyro_tracks_afresh() {
    let mut gyros: Vec<Gyro> = BIASES.iter().map(|&b| healthy(b)).collect();
    gyros[3].fault_at = 0.0;
    gyros[3].fault = Fault::Bias(0.5);
    let mut f = run(&drag_scenario(gyros), 17).filter;
    assert!(f.consensus().is_outvoted(3));
    let (pose, bias) = (f.pose(), f.bias());
    f.resize(3);
    assert_eq!(f.consensus().len(), 3);
    assert!(!f.consensus().is_outvoted(3));
    assert_eq!((f.pose(), f.bias()), (pose, bias));
    // A fourth reading is ignored now.
    let out = f.step(
        DT,
        &input(Twist2::ZERO),
        &[Some(0.0), Some(0.0), Some(0.0), Some(9.0)],
    );
    assert_eq!(out.gyros_used, 3);
    assert!(out.twist.wz.abs() < 0.01);
}

#[test]
fn wheel_yaw_variance_grows_with_residuals_and_under_drag() {
    let base = wheel_yaw_variance(0.0, 0.4, false);
    assert_eq!(base, WHEEL_YAW_SIGMA_FLOOR.powi(2));
    assert!(wheel_yaw_variance(0.04, 0.4, false) > base + 0.009);
    assert_eq!(wheel_yaw_variance(0.0, 0.4, true), DRAG_YAW_VARIANCE);
    assert_eq!(wheel_yaw_variance(0.1, 0.0, false), f64::INFINITY);
    assert_eq!(wheel_yaw_variance(f64::NAN, 0.4, false), f64::INFINITY);
    let pts = [
        Vector2::new(0.0, 0.3),
        Vector2::new(0.6, 0.3),
        Vector2::new(0.6, -0.3),
        Vector2::new(0.0, -0.3),
    ];
    let (c, lever) = centroid_and_lever(pts).unwrap();
    assert!((c - CENTROID).norm() < 1e-12);
    assert!((lever - 0.18f64.sqrt()).abs() < 1e-12);
    assert!(centroid_and_lever(std::iter::empty()).is_none());
}

fn with_fault(index: usize, at: f64, fault: Fault) -> Vec<Gyro> {
    let mut g: Vec<Gyro> = BIASES.iter().map(|&b| healthy(b)).collect();
    g[index].fault_at = at;
    g[index].fault = fault;
    g
}

fn turning_fast(_: f64) -> Twist2 {
    Twist2 {
        vx: 0.3,
        vy: 0.0,
        wz: 0.3,
    }
}

#[test]
fn over_fifty_seeds_faults_are_outvoted_in_time_and_the_heading_holds() {
    // (name, scenario, fault onset s, heading rms bound rad, max bound rad)
    let cases = [
        (
            "drag",
            drag_scenario(BIASES.iter().map(|&b| healthy(b)).collect()),
            None,
            0.025,
            0.05,
        ),
        (
            "bias 0.5",
            drag_scenario(with_fault(2, 5.0, Fault::Bias(0.5))),
            Some(5.0),
            0.04,
            0.1,
        ),
        (
            "stuck",
            Scenario {
                truth: turning_fast,
                ..drag_scenario(with_fault(1, 10.0, Fault::Stuck(0.0)))
            },
            Some(10.0),
            0.04,
            0.1,
        ),
        (
            "stuck at 3 s",
            Scenario {
                truth: turning_fast,
                ..drag_scenario(with_fault(1, 3.0, Fault::Stuck(0.0)))
            },
            Some(3.0),
            0.05,
            0.1,
        ),
    ];
    for (name, s, onset, rms_bound, max_bound) in cases {
        let (mut sq, mut max, mut latest) = (0.0, 0.0f64, 0.0f64);
        for seed in 100..150 {
            let o = run(&s, seed);
            let e = o.fused_heading_error().abs();
            sq += e * e;
            max = max.max(e);
            match onset {
                None => assert!(o.outvotes.is_empty(), "{name} seed {seed}"),
                Some(t0) => {
                    assert_eq!(o.outvotes.len(), 1, "{name} seed {seed}");
                    latest = latest.max(o.outvotes[0].0 - t0);
                }
            }
        }
        let rms = (sq / 50.0).sqrt();
        eprintln!("{name}: heading rms {rms:.4} max {max:.4} rad, outvoted within {latest:.2} s");
        assert!(
            rms < rms_bound && max < max_bound,
            "{name}: rms {rms} max {max}"
        );
        assert!(latest <= 1.0, "{name}: outvoted {latest} s after the fault");
    }
}
