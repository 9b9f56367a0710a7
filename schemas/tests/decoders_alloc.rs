//! A postcard length prefix that claims a huge `Vec` or `String` must not
//! make the decoder allocate it: memory is bounded by the input length.
//! Measured with a counting global allocator, so this binary holds a single
//! test (nothing else allocates while it measures).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod samples;

use std::alloc::System;

use newheel_schemas::{
    CodecError, CommandReply, ErrorCode, MAX_PAYLOAD_BYTES, RobotStatus, SimRequest, Validate,
    WireFormat, decode, encode,
};
use serde::de::DeserializeOwned;
use stats_alloc::{INSTRUMENTED_SYSTEM, Region, StatsAlloc};

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

/// postcard's LEB128 varint of `n`.
fn varint(mut n: u64) -> Vec<u8> {
    let mut out = Vec::new();
    loop {
        let b = (n & 0x7f) as u8;
        n >>= 7;
        if n == 0 {
            out.push(b);
            return out;
        }
        out.push(b | 0x80);
    }
}

/// Bytes allocated while decoding `bytes` as `T` (postcard), and whether it
/// decoded.
fn allocated_by<T: DeserializeOwned + Validate>(bytes: &[u8], format: WireFormat) -> (usize, bool) {
    let region = Region::new(GLOBAL);
    let ok = decode::<T>(bytes, format).is_ok();
    (region.change().bytes_allocated, ok)
}

#[test]
fn huge_length_prefixes_allocate_nothing_and_oversized_payloads_are_not_decoded() {
    // RobotStatus ends with four Vec lengths (wheels, eject_recommended,
    // ejected, faults), each 0 in the empty sample, then the four refusal
    // counters (0 too).
    let empty = encode(&samples::statuses()[0], WireFormat::Postcard).unwrap();
    let head = &empty[..empty.len() - 8];
    for claim in [1u64 << 20, 1 << 32, u32::MAX as u64, u64::MAX >> 1] {
        for field in 0..4 {
            let mut b = head.to_vec();
            b.extend(std::iter::repeat_n(0u8, field));
            b.extend(varint(claim));
            b.extend(std::iter::repeat_n(0u8, 3 - field));
            b.extend([0u8; 4]);
            b.extend([1u8; 32]);
            let (bytes, ok) = allocated_by::<RobotStatus>(&b, WireFormat::Postcard);
            assert!(!ok, "claim {claim} in field {field} decoded");
            assert!(
                bytes < 4096,
                "claim {claim} in field {field}: {bytes} bytes allocated for {} input bytes",
                b.len()
            );
        }
    }

    // A String length prefix (CommandReply::Error's reason, SimRequest's
    // description) claiming more than the input.
    let reply = encode(
        &CommandReply::error(ErrorCode::Malformed, ""),
        WireFormat::Postcard,
    )
    .unwrap();
    let spawn = encode(&samples::sim_requests()[0], WireFormat::Postcard).unwrap();
    for claim in [1u64 << 20, 1 << 40, u64::MAX] {
        let mut b = reply[..reply.len() - 1].to_vec();
        b.extend(varint(claim));
        b.extend(b"abc");
        let (bytes, ok) = allocated_by::<CommandReply>(&b, WireFormat::Postcard);
        assert!(!ok && bytes < 1024, "reply claim {claim}: {bytes} bytes");

        let mut b = spawn[..1].to_vec();
        b.extend(varint(claim));
        b.extend(b"config/robots/x.toml");
        let (bytes, ok) = allocated_by::<SimRequest>(&b, WireFormat::Postcard);
        assert!(!ok && bytes < 1024, "spawn claim {claim}: {bytes} bytes");
    }

    // A claim that the input could satisfy preallocates at most what the
    // input could fill (serde's cautious cap, 1 MiB), and a 64 KiB payload of
    // zero-length faults decodes within a small multiple of its size.
    let mut b = head.to_vec();
    b.extend([0, 0, 0]);
    let n = 60_000usize;
    b.extend(varint(n as u64));
    b.extend(std::iter::repeat_n(0u8, n));
    let (bytes, _) = allocated_by::<RobotStatus>(&b, WireFormat::Postcard);
    assert!(
        bytes <= 2 << 20,
        "{bytes} bytes for a {} byte payload",
        b.len()
    );

    // Oversized payloads are refused before decoding: nothing is allocated
    // (the error itself is on the stack).
    let big = vec![0u8; MAX_PAYLOAD_BYTES + 1];
    for f in [WireFormat::Postcard, WireFormat::Json] {
        let region = Region::new(GLOBAL);
        let err = decode::<RobotStatus>(&big, f).unwrap_err();
        let bytes = region.change().bytes_allocated;
        assert!(matches!(err, CodecError::TooLarge { len } if len == MAX_PAYLOAD_BYTES + 1));
        assert_eq!(bytes, 0, "{f:?}: {bytes} bytes allocated before refusing");
    }
    // Exactly the limit is decoded (and refused for its content).
    let at_limit = vec![b' '; MAX_PAYLOAD_BYTES];
    assert!(matches!(
        decode::<RobotStatus>(&at_limit, WireFormat::Json),
        Err(CodecError::Json(_))
    ));
}
