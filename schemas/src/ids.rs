//! Checked identifiers.
//!
//! Every id that becomes part of a Zenoh key expression is a single key
//! *chunk*: it must not contain `/`, wildcards (`*`, `$*`), `?`, `#` or `@`.
//! We are stricter than Zenoh and accept only `[A-Za-z0-9_.-]`, 1 to 64
//! bytes, not starting with `.` or `-`, so an id is always safe in a key, a
//! file name, a URDF link name and a shell argument.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// Longest id we accept, in bytes.
pub const MAX_ID_LEN: usize = 64;

/// Why a string is not a valid id.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum IdError {
    /// The id is the empty string.
    #[error("{kind} id is empty")]
    Empty {
        /// Which kind of id was being parsed.
        kind: &'static str,
    },
    /// The id is longer than [`MAX_ID_LEN`].
    #[error("{kind} id is {len} bytes long; the limit is {MAX_ID_LEN}")]
    TooLong {
        /// Which kind of id was being parsed.
        kind: &'static str,
        /// Its length in bytes.
        len: usize,
    },
    /// The id contains a character that is not allowed in a key chunk.
    #[error(
        "{kind} id {id:?} contains {ch:?}; only ASCII letters, digits, '_', '-' and '.' are allowed"
    )]
    BadChar {
        /// Which kind of id was being parsed.
        kind: &'static str,
        /// The offending id.
        id: String,
        /// The first offending character.
        ch: char,
    },
    /// The id starts with `.` or `-`.
    #[error("{kind} id {id:?} must not start with '.' or '-'")]
    BadStart {
        /// Which kind of id was being parsed.
        kind: &'static str,
        /// The offending id.
        id: String,
    },
}

fn check(kind: &'static str, s: &str) -> Result<(), IdError> {
    if s.is_empty() {
        return Err(IdError::Empty { kind });
    }
    if s.len() > MAX_ID_LEN {
        return Err(IdError::TooLong { kind, len: s.len() });
    }
    if let Some(ch) = s
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.')))
    {
        return Err(IdError::BadChar {
            kind,
            id: s.to_owned(),
            ch,
        });
    }
    if s.starts_with(['.', '-']) {
        return Err(IdError::BadStart {
            kind,
            id: s.to_owned(),
        });
    }
    Ok(())
}

macro_rules! checked_id {
    ($(#[$doc:meta])* $name:ident, $kind:literal) => {
        $(#[$doc])*
        #[derive(Clone, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
        #[serde(try_from = "String", into = "String")]
        pub struct $name(String);

        impl $name {
            /// Checks `s` and wraps it.
            pub fn new(s: impl Into<String>) -> Result<Self, IdError> {
                let s = s.into();
                check($kind, &s)?;
                Ok(Self(s))
            }

            /// The id as a string slice (always a valid key chunk).
            pub fn as_str(&self) -> &str {
                &self.0
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(&self.0)
            }
        }

        impl fmt::Debug for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "{}({:?})", stringify!($name), self.0)
            }
        }

        impl FromStr for $name {
            type Err = IdError;
            fn from_str(s: &str) -> Result<Self, IdError> {
                Self::new(s)
            }
        }

        impl TryFrom<String> for $name {
            type Error = IdError;
            fn try_from(s: String) -> Result<Self, IdError> {
                Self::new(s)
            }
        }

        impl From<$name> for String {
            fn from(id: $name) -> String {
                id.0
            }
        }

        impl AsRef<str> for $name {
            fn as_ref(&self) -> &str {
                &self.0
            }
        }
    };
}

checked_id!(
    /// The id of one robot (one body agent). Appears in every robot key.
    RobotId,
    "robot"
);
checked_id!(
    /// The id of one wheel module. Unique across the whole network, because a
    /// module can be moved from one robot to another.
    WheelId,
    "wheel"
);

/// A per-process instance id, so that two processes announcing the same
/// wheel never share a liveliness key (zenoh issue #1617).
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct InstanceId(pub u64);

impl InstanceId {
    /// The key chunk form: 16 lowercase hex digits.
    pub fn to_chunk(self) -> String {
        format!("{:016x}", self.0)
    }

    /// Parses the key chunk form written by [`InstanceId::to_chunk`].
    pub fn from_chunk(s: &str) -> Option<Self> {
        if s.len() != 16 {
            return None;
        }
        u64::from_str_radix(s, 16).ok().map(InstanceId)
    }
}

impl fmt::Display for InstanceId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.to_chunk())
    }
}

impl fmt::Debug for InstanceId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "InstanceId({})", self.to_chunk())
    }
}

impl crate::bounds::Validate for RobotId {
    /// Checked on deserialisation already.
    fn validate(&self) -> Result<(), crate::bounds::RangeError> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepts_plain_ids() {
        for s in ["r1", "w_front-left", "a.b", "X9", &"a".repeat(MAX_ID_LEN)] {
            assert!(RobotId::new(s).is_ok(), "{s}");
        }
    }

    #[test]
    fn refuses_ids_that_are_not_single_key_chunks() {
        for s in [
            "", "a/b", "*", "a*", "$*", "a?b", "a#", "a@b", "sp ace", "-x", ".x", "é",
        ] {
            assert!(WheelId::new(s).is_err(), "{s:?} was accepted");
        }
        assert!(matches!(
            WheelId::new("a".repeat(MAX_ID_LEN + 1)),
            Err(IdError::TooLong { .. })
        ));
    }

    #[test]
    fn serde_refuses_bad_ids() {
        let bad: Result<WheelId, _> = serde_json::from_str("\"a/b\"");
        assert!(bad.is_err());
        let good: WheelId = serde_json::from_str("\"w1\"").unwrap();
        assert_eq!(good.as_str(), "w1");
    }

    #[test]
    fn instance_chunk_round_trips() {
        let id = InstanceId(0xdead_beef_0000_0001);
        assert_eq!(InstanceId::from_chunk(&id.to_chunk()), Some(id));
        assert_eq!(InstanceId::from_chunk("xyz"), None);
    }
}
