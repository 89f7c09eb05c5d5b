//! Validated names that become key-expression segments: [`CellName`] and [`ArmId`].
//!
//! Both follow the same rule: 1–[`MAX_SEGMENT_LEN`](crate::MAX_SEGMENT_LEN) bytes of
//! `[A-Za-z0-9_-]`, not starting with `_` (a leading `_` is reserved for protocol segments such
//! as `_group`, so an arm can never be named like one). A value of either type is valid by
//! construction, including when deserialized with serde.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::error::ProtocolError;
use crate::validate::check_segment;

macro_rules! segment_newtype {
    ($(#[$doc:meta])* $name:ident, $field:literal) => {
        $(#[$doc])*
        #[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub struct $name(String);

        impl $name {
            /// Validate `s` and wrap it.
            pub fn new(s: impl Into<String>) -> Result<Self, ProtocolError> {
                let s = s.into();
                check_segment(&s, $field)?;
                Ok(Self(s))
            }

            /// Wrap a name known to be valid (a literal in this crate); checked in debug builds.
            #[allow(dead_code, reason = "generated for every name type, used by some")]
            pub(crate) fn from_trusted(s: &'static str) -> Self {
                debug_assert!(crate::validate::segment_problem(s).is_none(), "invalid name {s:?}");
                Self(s.to_owned())
            }

            /// The name as a string slice.
            pub fn as_str(&self) -> &str {
                &self.0
            }

            /// Unwrap into the inner `String`.
            pub fn into_string(self) -> String {
                self.0
            }
        }

        impl TryFrom<&str> for $name {
            type Error = ProtocolError;
            fn try_from(s: &str) -> Result<Self, ProtocolError> {
                Self::new(s)
            }
        }

        impl TryFrom<String> for $name {
            type Error = ProtocolError;
            fn try_from(s: String) -> Result<Self, ProtocolError> {
                Self::new(s)
            }
        }

        impl FromStr for $name {
            type Err = ProtocolError;
            fn from_str(s: &str) -> Result<Self, ProtocolError> {
                Self::new(s)
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(&self.0)
            }
        }

        impl AsRef<str> for $name {
            fn as_ref(&self) -> &str {
                &self.0
            }
        }

        impl From<$name> for String {
            fn from(id: $name) -> String {
                id.0
            }
        }

        impl PartialEq<str> for $name {
            fn eq(&self, other: &str) -> bool {
                self.0 == other
            }
        }

        impl PartialEq<&str> for $name {
            fn eq(&self, other: &&str) -> bool {
                self.0 == *other
            }
        }

        impl PartialEq<String> for $name {
            fn eq(&self, other: &String) -> bool {
                self.0 == *other
            }
        }

        impl PartialEq<$name> for str {
            fn eq(&self, other: &$name) -> bool {
                *self == other.0
            }
        }

        impl PartialEq<$name> for &str {
            fn eq(&self, other: &$name) -> bool {
                **self == other.0
            }
        }

        impl PartialEq<$name> for String {
            fn eq(&self, other: &$name) -> bool {
                *self == other.0
            }
        }

        impl Serialize for $name {
            fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
                serializer.serialize_str(&self.0)
            }
        }

        /// A string matching the segment rule (the JSON form of the name).
        #[cfg(feature = "schema")]
        impl schemars::JsonSchema for $name {
            fn schema_name() -> std::borrow::Cow<'static, str> {
                stringify!($name).into()
            }

            fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
                schemars::json_schema!({
                    "type": "string",
                    "minLength": 1,
                    "maxLength": crate::MAX_SEGMENT_LEN,
                    "pattern": "^[A-Za-z0-9-][A-Za-z0-9_-]*$"
                })
            }
        }

        impl<'de> Deserialize<'de> for $name {
            fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
                let s = String::deserialize(deserializer)?;
                Self::new(s).map_err(serde::de::Error::custom)
            }
        }
    };
}

segment_newtype!(
    /// The name of a cell: the group of arms that share one coordinated task and one key space
    /// (`armada/<cell>/…`).
    ///
    /// ```
    /// use armada_protocol::CellName;
    /// let cell = CellName::new("carry-demo")?;
    /// assert_eq!(cell.as_str(), "carry-demo");
    /// assert!(CellName::new("bad/cell").is_err());
    /// # Ok::<(), armada_protocol::ProtocolError>(())
    /// ```
    CellName,
    "cell"
);

segment_newtype!(
    /// The id of one arm inside a cell (`armada/<cell>/<arm>/…`).
    ///
    /// ```
    /// use armada_protocol::ArmId;
    /// let arm: ArmId = "irb2600_left".parse()?;
    /// assert_eq!(arm.to_string(), "irb2600_left");
    /// assert!(ArmId::new("_group").is_err()); // reserved
    /// # Ok::<(), armada_protocol::ProtocolError>(())
    /// ```
    ArmId,
    "arm"
);
