//! The property every fuzz target checks: decoding arbitrary bytes as
//! postcard and as JSON never panics, and anything accepted re-encodes to
//! a payload that decodes again (postcard: to the same bytes).

use newheel_schemas::{WireFormat, decode, encode};
use serde::Serialize;
use serde::de::DeserializeOwned;

/// Decodes `data` as `T` in both formats and checks the round trip.
pub fn check<T: Serialize + DeserializeOwned>(data: &[u8]) {
    if let Ok(v) = decode::<T>(data, WireFormat::Postcard) {
        let again = encode(&v, WireFormat::Postcard).expect("encode");
        let back: T = decode(&again, WireFormat::Postcard).expect("re-decode postcard");
        assert_eq!(encode(&back, WireFormat::Postcard).expect("encode"), again);
    }
    if let Ok(v) = decode::<T>(data, WireFormat::Json) {
        let again = encode(&v, WireFormat::Json).expect("encode");
        decode::<T>(&again, WireFormat::Json).expect("re-decode JSON");
    }
}
