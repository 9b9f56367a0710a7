//! Property tests of every network decoder with random and mutated bytes.
//!
//! For each wire type, valid postcard and JSON encodings of the values in
//! [`samples`] are mutated (bit flips, byte overwrites with edge values,
//! insertions, deletions, truncation, extension, splices of two encodings,
//! JSON token swaps) or replaced by random bytes, and decoded. The
//! properties: no decoder panics, and whatever a decoder accepts
//! re-encodes to a payload that decodes again (postcard: to the very same
//! bytes). [`CASES`] cases per type; each case decodes one mutated postcard
//! payload and one mutated JSON payload. Run in `--release`: all 14 types,
//! 1.4 million cases, take about 2 s on one core.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod samples;

use newheel_schemas::{
    ActuatorCommand, Command, CommandReply, Coupling, DriveCommand, Pose2, RobotId, RobotStatus,
    SensorReading, SimReply, SimRequest, Validate, WheelInfo, WheelSetpoint, WheelState,
    WireFormat, decode, encode,
};
use proptest::prelude::*;
use serde::Serialize;
use serde::de::DeserializeOwned;

/// Cases per wire type (each case is one postcard and one JSON decode).
const CASES: u32 = 100_000;

/// Bytes that often sit on a boundary of a decoder: zero, varint
/// continuation bits, the sign bit, NaN/infinity exponent bytes, JSON
/// structure.
const EDGE_BYTES: [u8; 12] = [
    0x00, 0x01, 0x7f, 0x80, 0xff, 0xfe, 0xf0, b'"', b'{', b'[', b'\\', b'-',
];

/// JSON fragments swapped in for a number or a string.
const JSON_TOKENS: [&str; 12] = [
    "1e999",
    "-1e999",
    "NaN",
    "null",
    "\"\"",
    "\"a/b\"",
    "\"*\"",
    "[]",
    "{}",
    "18446744073709551616",
    "-1",
    "\"\\ud800\"",
];

/// One mutation, drawn from cheap integer strategies.
#[derive(Debug, Clone)]
struct Mutation {
    seed: usize,
    other: usize,
    op: u8,
    pos: usize,
    pos2: usize,
    byte: u8,
    extra: u64,
}

fn mutation() -> impl Strategy<Value = Mutation> {
    (
        any::<(u8, u8, u8)>(),
        any::<(u16, u16)>(),
        any::<(u8, u64)>(),
    )
        .prop_map(|((seed, other, op), (pos, pos2), (byte, extra))| Mutation {
            seed: seed as usize,
            other: other as usize,
            op: op % 10,
            pos: pos as usize,
            pos2: pos2 as usize,
            byte,
            extra,
        })
}

/// Applies `m` to one of `seeds` (`json` enables the token swap).
fn mutate(seeds: &[Vec<u8>], m: &Mutation, json: bool) -> Vec<u8> {
    let mut b = seeds[m.seed % seeds.len()].clone();
    let other = &seeds[m.other % seeds.len()];
    let at = |len: usize, p: usize| if len == 0 { 0 } else { p % (len + 1) };
    let extra = m.extra.to_le_bytes();
    match m.op {
        // Flip one to four bits.
        0 => {
            for k in 0..=(m.byte % 4) as usize {
                if !b.is_empty() {
                    let i = (m.pos + k * m.pos2) % b.len();
                    b[i] ^= 1 << ((m.extra >> (3 * k)) & 7);
                }
            }
        }
        // Overwrite a byte with an edge value.
        1 => {
            if !b.is_empty() {
                let i = m.pos % b.len();
                b[i] = EDGE_BYTES[m.byte as usize % EDGE_BYTES.len()];
            }
        }
        // Truncate.
        2 => b.truncate(at(b.len(), m.pos)),
        // Extend with up to 8 random bytes.
        3 => b.extend_from_slice(&extra[..=(m.byte % 8) as usize]),
        // Insert up to 8 random bytes.
        4 => {
            let i = at(b.len(), m.pos);
            let ins = &extra[..=(m.byte % 8) as usize];
            b.splice(i..i, ins.iter().copied());
        }
        // Delete a range.
        5 => {
            let i = at(b.len(), m.pos);
            let j = (i + 1 + m.pos2 % 8).min(b.len());
            b.drain(i..j);
        }
        // Splice a prefix of this seed onto a suffix of another.
        6 => {
            let i = at(b.len(), m.pos);
            let j = at(other.len(), m.pos2);
            b.truncate(i);
            b.extend_from_slice(&other[j..]);
        }
        // Overwrite eight bytes (a whole f64 or u64) with random bits.
        7 => {
            if b.len() >= 8 {
                let i = m.pos % (b.len() - 7);
                b[i..i + 8].copy_from_slice(&extra);
            }
        }
        // JSON: replace the token that starts at a boundary with an odd one;
        // postcard: a maximal varint (a huge length or enum tag).
        8 => {
            let i = at(b.len(), m.pos);
            if json {
                let end = b[i..]
                    .iter()
                    .position(|c| matches!(c, b',' | b'}' | b']' | b':'))
                    .map_or(b.len(), |k| i + k);
                let tok = JSON_TOKENS[m.byte as usize % JSON_TOKENS.len()];
                b.splice(i..end, tok.bytes());
            } else {
                let huge = [0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x01];
                b.splice(i..i, huge[(m.byte % 10) as usize..].iter().copied());
            }
        }
        // Pure random bytes, up to 24 of them.
        _ => {
            b.clear();
            let n = (m.byte % 24) as usize;
            for k in 0..n {
                b.push(
                    (m.extra.rotate_left(k as u32 * 7) as u8)
                        ^ (m.pos2 as u8).wrapping_mul(k as u8),
                );
            }
        }
    }
    b
}

/// Seeds of `values` in both formats.
fn seeds<T: Serialize>(values: &[T]) -> (Vec<Vec<u8>>, Vec<Vec<u8>>) {
    let enc = |f| values.iter().map(|v| encode(v, f).unwrap()).collect();
    (enc(WireFormat::Postcard), enc(WireFormat::Json))
}

/// The properties, for one postcard and one JSON payload:
/// - nothing panics;
/// - what is accepted satisfies the range checks, and re-encodes to
///   something accepted again;
/// - what serde alone would take but is out of range is refused (the
///   decoder accepts exactly the in-range values).
fn check<T: Serialize + DeserializeOwned + Validate>(postcard: &[u8], json: &[u8]) {
    let raw_postcard = postcard::take_from_bytes::<T>(postcard)
        .ok()
        .filter(|(_, rest)| rest.is_empty())
        .map(|(v, _)| v);
    let decoded = decode::<T>(postcard, WireFormat::Postcard);
    assert_eq!(
        decoded.is_ok(),
        postcard.len() <= newheel_schemas::MAX_PAYLOAD_BYTES
            && raw_postcard.is_some_and(|v| v.validate().is_ok()),
        "postcard: accepted iff it parses and is in range"
    );
    if let Ok(v) = decoded {
        v.validate().expect("accepted postcard is in range");
        let again = encode(&v, WireFormat::Postcard).unwrap();
        let back: T = decode(&again, WireFormat::Postcard).expect("re-encoded postcard decodes");
        assert_eq!(encode(&back, WireFormat::Postcard).unwrap(), again);
    }
    if let Ok(v) = decode::<T>(json, WireFormat::Json) {
        v.validate().expect("accepted JSON is in range");
        let again = encode(&v, WireFormat::Json).unwrap();
        decode::<T>(&again, WireFormat::Json).expect("re-encoded JSON decodes");
    }
}

macro_rules! fuzz_type {
    ($name:ident, $ty:ty, $values:expr) => {
        proptest! {
            #![proptest_config(ProptestConfig {
                cases: CASES,
                failure_persistence: None,
                ..ProptestConfig::default()
            })]
            #[test]
            fn $name(m in mutation()) {
                thread_local! {
                    static SEEDS: (Vec<Vec<u8>>, Vec<Vec<u8>>) = seeds(&$values);
                }
                SEEDS.with(|(pc, js)| {
                    check::<$ty>(&mutate(pc, &m, false), &mutate(js, &m, true));
                });
            }
        }
    };
}

fuzz_type!(command, Command, samples::commands());
fuzz_type!(command_reply, CommandReply, samples::replies());
fuzz_type!(drive_command, DriveCommand, samples::drives());
fuzz_type!(wheel_info, WheelInfo, samples::infos());
fuzz_type!(wheel_setpoint, WheelSetpoint, samples::setpoints());
fuzz_type!(wheel_state, WheelState, samples::states());
fuzz_type!(robot_status, RobotStatus, samples::statuses());
fuzz_type!(
    actuator_command,
    ActuatorCommand,
    samples::actuator_commands()
);
fuzz_type!(sensor_reading, SensorReading, samples::sensor_readings());
fuzz_type!(coupling, Coupling, samples::couplings());
fuzz_type!(sim_request, SimRequest, samples::sim_requests());
fuzz_type!(sim_reply, SimReply, samples::sim_replies());
fuzz_type!(pose, Pose2, samples::poses());
fuzz_type!(robot_id, RobotId, samples::robot_ids());

/// The mutator itself produces what it claims (so the properties above
/// are exercised on broken input, not only on the seeds).
#[test]
fn mutations_break_most_seeds() {
    let (pc, js) = seeds(&samples::statuses());
    let mut refused = [0u32; 2];
    for op in 0..10u8 {
        for pos in 0..50u16 {
            let m = Mutation {
                seed: 1,
                other: 0,
                op,
                pos: pos as usize * 7,
                pos2: 3,
                byte: pos as u8,
                extra: 0x0123_4567_89ab_cdef ^ pos as u64,
            };
            refused[0] += decode::<RobotStatus>(&mutate(&pc, &m, false), WireFormat::Postcard)
                .is_err() as u32;
            refused[1] +=
                decode::<RobotStatus>(&mutate(&js, &m, true), WireFormat::Json).is_err() as u32;
        }
    }
    // 500 mutations each; most must be refused.
    assert!(refused[0] > 250 && refused[1] > 250, "{refused:?}");
}

/// Hand-written hostile JSON: deep nesting, huge numbers, ids that are not
/// key chunks, duplicate fields.
#[test]
fn hostile_json_is_refused() {
    let deep = "[".repeat(10_000);
    let cases: &[&[u8]] = &[
        deep.as_bytes(),
        br#"{"drive": {"vx": 1e999, "vy": 0, "wz": 0}}"#,
        br#"{"drive": {"vx": NaN, "vy": 0, "wz": 0}}"#,
        br#"{"eject": {"wheel": "w1/*"}}"#,
        br#"{"eject": {"wheel": "**"}}"#,
        br#"{"eject": {"wheel": ""}}"#,
        br#"{"eject": {"wheel": "w1", "wheel": "w2"}}"#,
        br#"{"goto": {"x": 1, "y": 2}}"#,
        b"\"stop\" trailing",
        b"\xff\xfe",
    ];
    for c in cases {
        assert!(
            decode::<Command>(c, WireFormat::Json).is_err(),
            "{:?}",
            String::from_utf8_lossy(&c[..c.len().min(60)])
        );
    }
}

/// Regression (finite nonsense accepted): an ICR of 1e300, a goal heading
/// of 1e300 rad and a 1e300 m/s twist decoded and reached the body.
#[test]
fn finite_nonsense_commands_are_refused_with_the_field() {
    for (c, field) in [
        (
            &br#"{"mode": {"mode": "omni", "icr": {"x": 1e300, "y": 0}}}"#[..],
            "mode.icr.x",
        ),
        (
            br#"{"mode": {"mode": "ackermann", "icr": {"x": 0, "y": 1e154}}}"#,
            "mode.icr.y",
        ),
        (
            br#"{"goto": {"x": 1, "y": 2, "theta": 1e300}}"#,
            "goto.theta",
        ),
        (br#"{"drive": {"vx": 1e300, "vy": 0, "wz": 0}}"#, "drive.vx"),
        (
            br#"{"set_pose": {"x": 1e9, "y": 0, "theta": 0}}"#,
            "set_pose.x",
        ),
    ] {
        let e = decode::<Command>(c, WireFormat::Json).unwrap_err();
        let text = e.to_string();
        assert!(text.contains(field), "{text}");
        assert!(text.len() < 120, "numbers are short: {text}");
    }
}

/// Regression (fake wheels with finite nonsense admitted): mount x = 1e9,
/// max_speed 1e300 or 1e-9, state_period 1e9 or 1e-9, and a setpoint force
/// of 1e300 N, all decoded.
#[test]
fn fake_wheels_with_finite_nonsense_are_refused() {
    let base = samples::infos().remove(0);
    let mut cases: Vec<(WheelInfo, &str)> = Vec::new();
    let mut push = |f: fn(&mut WheelInfo), field: &'static str| {
        let mut i = base.clone();
        f(&mut i);
        cases.push((i, field));
    };
    push(|i| i.mount.x = 1e9, "info.mount.x");
    push(|i| i.limits.max_speed = 1e300, "info.limits.max_speed");
    push(|i| i.limits.max_speed = 1e-9, "info.limits.max_speed");
    push(|i| i.state_period = 1e9, "info.state_period");
    push(|i| i.state_period = 1e-9, "info.state_period");
    push(|i| i.limits.radius = 1e3, "info.limits.radius");
    push(|i| i.limits.mass = 0.0, "info.limits.mass");
    for (info, field) in cases {
        for f in [WireFormat::Postcard, WireFormat::Json] {
            let bytes = encode(&info, f).unwrap();
            let e = decode::<WheelInfo>(&bytes, f).unwrap_err();
            assert!(e.to_string().contains(field), "{f:?}: {e}");
        }
    }
    let mut sp = samples::setpoints().remove(0);
    sp.force = 1e300;
    let bytes = encode(&sp, WireFormat::Postcard).unwrap();
    assert!(decode::<WheelSetpoint>(&bytes, WireFormat::Postcard).is_err());
}

/// Regression (NaN state accepted): a state with a NaN heading or speed
/// decoded, and marked its wheel online with `heading: null`.
#[test]
fn nan_states_are_refused() {
    for f in [
        (|s: &mut WheelState| s.heading = f64::NAN) as fn(&mut WheelState),
        |s| s.speed = f64::NAN,
        |s| s.speed = f64::INFINITY,
        |s| s.current = f64::NAN,
    ] {
        let mut st = samples::states().remove(0);
        f(&mut st);
        let bytes = encode(&st, WireFormat::Postcard).unwrap();
        assert!(decode::<WheelState>(&bytes, WireFormat::Postcard).is_err());
    }
}
