//! The crate's one error type, [`ProtocolError`].
//!
//! Every way a frame, a message or a key expression can be wrong has its own variant with
//! structured fields, so callers can match on the class of failure (and tests can assert it)
//! instead of parsing a message string.

use std::fmt;

use crate::message::MessageKind;

/// Everything that can go wrong while building, encoding, decoding or parsing protocol data.
///
/// Decoding never panics: each malformed input maps to one of these variants.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProtocolError {
    /// The input ended before a complete frame was read.
    #[error("truncated frame: needed at least {needed} bytes, got {got}")]
    Truncated {
        /// How many bytes the decoder needed at the point it stopped (a lower bound: the decoder
        /// has no look-ahead past the field it was reading).
        needed: usize,
        /// How many bytes the input had.
        got: usize,
    },

    /// The frame does not start with [`MAGIC`](crate::MAGIC).
    #[error("bad magic: expected {:?}, found {found:?}", crate::MAGIC)]
    BadMagic {
        /// The first four bytes of the input.
        found: [u8; 4],
    },

    /// The frame's protocol version is not one this build can decode.
    #[error("unsupported protocol version {found}; this build supports version(s) {supported:?}")]
    UnsupportedVersion {
        /// The version in the frame header.
        found: u16,
        /// The versions this build decodes ([`SUPPORTED_VERSIONS`](crate::SUPPORTED_VERSIONS)).
        supported: &'static [u16],
    },

    /// The frame's kind byte names no known message kind.
    #[error("unknown message kind {found}")]
    UnknownKind {
        /// The kind byte in the frame header.
        found: u8,
    },

    /// A typed decode ([`decode_as`](crate::decode_as)) found a valid frame of another kind.
    #[error("expected a {expected} frame, found a {found} frame")]
    UnexpectedKind {
        /// The kind the caller asked for.
        expected: MessageKind,
        /// The kind in the frame header.
        found: MessageKind,
    },

    /// A floating-point field is NaN or infinite.
    #[error("field `{field}` is not finite")]
    NonFinite {
        /// The field's path inside the message, e.g. `pose.translation[2]`.
        field: &'static str,
    },

    /// A quaternion's norm is further than [`QUAT_NORM_TOLERANCE`](crate::QUAT_NORM_TOLERANCE)
    /// from 1.
    #[error("quaternion `{field}` is not unit: norm {norm}")]
    NonUnitQuaternion {
        /// The quaternion's path inside the message, e.g. `pose.quat`.
        field: &'static str,
        /// Its Euclidean norm.
        norm: f64,
    },

    /// The input (or an encoded message) is longer than [`MAX_FRAME`](crate::MAX_FRAME); checked
    /// before any decoding.
    #[error("frame of {len} bytes exceeds the maximum of {max}")]
    Oversize {
        /// The frame's length in bytes.
        len: usize,
        /// The maximum frame length, [`MAX_FRAME`](crate::MAX_FRAME).
        max: usize,
    },

    /// The payload could not be decoded as the message kind in the header.
    #[error("malformed {kind} payload: {detail}")]
    Payload {
        /// The kind named by the frame header.
        kind: MessageKind,
        /// The underlying codec's description of the problem.
        detail: String,
    },

    /// The payload decoded, but bytes were left over after it.
    #[error("{extra} trailing byte(s) after a {kind} payload")]
    TrailingBytes {
        /// The kind named by the frame header.
        kind: MessageKind,
        /// How many bytes were left over.
        extra: usize,
    },

    /// The message could not be encoded (the codec refused it).
    #[error("cannot encode a {kind}: {detail}")]
    Encode {
        /// The kind being encoded.
        kind: MessageKind,
        /// The underlying codec's description of the problem.
        detail: String,
    },

    /// A string that must be a key-expression segment (a cell name or an arm id) is not one.
    #[error("invalid {field} `{value}`: {problem}")]
    InvalidSegment {
        /// What the string is: `"arm"` or `"cell"`.
        field: &'static str,
        /// The offending string (clipped to 80 characters).
        value: String,
        /// What is wrong with it.
        problem: SegmentProblem,
    },

    /// A free-text field (a reason, an issuer, a model name) is longer than allowed.
    #[error("field `{field}` is {len} bytes long; the maximum is {max}")]
    TextTooLong {
        /// The field's path inside the message, e.g. `state.reason`.
        field: &'static str,
        /// Its length in bytes (UTF-8).
        len: usize,
        /// The maximum, [`MAX_TEXT_BYTES`](crate::MAX_TEXT_BYTES).
        max: usize,
    },

    /// A [`Calibration`](crate::Calibration)'s `hash` does not match its other fields.
    #[error("calibration hash mismatch: carried {found:#018x}, computed {expected:#018x}")]
    BadCalibrationHash {
        /// The hash computed from the calibration's fields.
        expected: u64,
        /// The hash the calibration carries.
        found: u64,
    },

    /// A [`JointSample`](crate::JointSample)'s positions and velocities differ in length.
    #[error("joint sample has {positions} positions but {velocities} velocities")]
    LengthMismatch {
        /// Number of positions.
        positions: usize,
        /// Number of velocities.
        velocities: usize,
    },

    /// A [`JointSample`](crate::JointSample) has no joints or more than
    /// [`MAX_JOINTS`](crate::MAX_JOINTS).
    #[error("joint sample has {len} joints; it must have 1 to {max}")]
    JointCount {
        /// Number of joints in the sample.
        len: usize,
        /// The maximum, [`MAX_JOINTS`](crate::MAX_JOINTS).
        max: usize,
    },

    /// A [`Roster`](crate::Roster) has more entries than [`MAX_ROSTER`](crate::MAX_ROSTER).
    #[error("roster has {len} entries; at most {max}")]
    RosterLength {
        /// Entries in the roster.
        len: usize,
        /// The maximum, [`MAX_ROSTER`](crate::MAX_ROSTER).
        max: usize,
    },

    /// A [`SpeedRequest`](crate::SpeedRequest)'s factor is outside (0, 1].
    #[error("speed factor {factor} is outside (0, 1]")]
    SpeedFactorOutOfRange {
        /// The factor carried.
        factor: f64,
    },

    /// A disturbance's duration is not positive.
    #[error("disturbance duration {duration} s must be positive")]
    DurationNotPositive {
        /// The duration carried, s.
        duration: f64,
    },

    /// A stream name is not one of [`Stream::ALL`](crate::Stream::ALL).
    #[error("unknown stream `{found}`")]
    UnknownStream {
        /// The offending name (clipped to 80 characters).
        found: String,
    },

    /// A key expression is not of the shape `armada/<cell>/<arm>/<stream>` or
    /// `armada/<cell>/_group/command`.
    #[error("invalid key expression `{key}`: {problem}")]
    InvalidKey {
        /// The offending key (clipped to 256 characters).
        key: String,
        /// What is wrong with it.
        problem: KeyProblem,
    },
}

/// Why a string is not a valid key-expression segment (see [`ArmId`](crate::ArmId)).
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SegmentProblem {
    /// The string is empty.
    Empty,
    /// The string is longer than [`MAX_SEGMENT_LEN`](crate::MAX_SEGMENT_LEN).
    TooLong {
        /// Its length in bytes.
        len: usize,
    },
    /// The string contains a character outside `[A-Za-z0-9_-]`.
    InvalidChar {
        /// The first offending character.
        ch: char,
        /// Its byte offset in the string.
        index: usize,
    },
    /// The string starts with `_`, which is reserved for protocol segments such as `_group`.
    Reserved,
}

impl fmt::Display for SegmentProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Empty => f.write_str("it is empty"),
            Self::TooLong { len } => write!(
                f,
                "it is {len} bytes long; the maximum is {}",
                crate::MAX_SEGMENT_LEN
            ),
            Self::InvalidChar { ch, index } => write!(
                f,
                "character {ch:?} at byte {index} is not one of [A-Za-z0-9_-]"
            ),
            Self::Reserved => f.write_str("a leading `_` is reserved for protocol segments"),
        }
    }
}

/// Why a key expression does not parse (see [`key::parse`](crate::key::parse)).
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum KeyProblem {
    /// The first segment is not [`key::ROOT`](crate::key::ROOT).
    Root {
        /// The first segment found (clipped to 80 characters).
        found: String,
    },
    /// The key does not have four `/`-separated segments (five for a hold key).
    SegmentCount {
        /// How many segments it has.
        found: usize,
    },
    /// The cell segment is not a valid cell name.
    Cell(SegmentProblem),
    /// The arm segment is neither a valid arm id nor `_group`.
    Arm(SegmentProblem),
    /// The last segment of an arm key is not a known stream.
    Stream {
        /// The segment found (clipped to 80 characters).
        found: String,
    },
    /// The segments after `_group` are not a group topic (`start`, `hold/<identity>`,
    /// `resume`, `shutdown`, `disturb`).
    GroupTopic {
        /// The segment after `_group` (clipped to 80 characters).
        found: String,
    },
    /// The identity segment of a hold key is neither an arm id nor an operator identity.
    Identity(SegmentProblem),
}

impl fmt::Display for KeyProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Root { found } => write!(
                f,
                "it must start with `{}/`, found `{found}`",
                crate::key::ROOT
            ),
            Self::SegmentCount { found } => {
                write!(
                    f,
                    "it must have 4 `/`-separated segments (5 for a hold), found {found}"
                )
            }
            Self::Cell(p) => write!(f, "bad cell segment: {p}"),
            Self::Arm(p) => write!(f, "bad arm segment: {p}"),
            Self::Stream { found } => write!(
                f,
                "unknown stream `{found}` (expected one of {})",
                crate::key::Stream::ALL.map(|s| s.as_str()).join(", ")
            ),
            Self::GroupTopic { found } => write!(
                f,
                "unknown group topic `{found}` (expected `{}`, `{}/<identity>`, `{}`, `{}` or `{}`)",
                crate::key::START_SEGMENT,
                crate::key::HOLD_SEGMENT,
                crate::key::RESUME_SEGMENT,
                crate::key::SHUTDOWN_SEGMENT,
                crate::key::DISTURB_SEGMENT,
            ),
            Self::Identity(p) => write!(f, "bad identity segment: {p}"),
        }
    }
}

/// Clip `s` to at most `max` characters for inclusion in an error, marking the cut with `…`.
pub(crate) fn clip(s: &str, max: usize) -> String {
    match s.char_indices().nth(max) {
        None => s.to_owned(),
        Some((cut, _)) => {
            let mut out = String::with_capacity(cut + 3);
            out.push_str(&s[..cut]);
            out.push('…');
            out
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clip_keeps_short_strings_and_cuts_long_ones_on_char_boundaries() {
        assert_eq!(clip("abc", 3), "abc");
        assert_eq!(clip("abcd", 3), "abc…");
        assert_eq!(clip("ééé", 2), "éé…");
        assert_eq!(clip("", 0), "");
    }

    #[test]
    fn unsupported_version_message_names_the_supported_versions() {
        let e = ProtocolError::UnsupportedVersion {
            found: 7,
            supported: &[1, 2],
        };
        assert_eq!(
            e.to_string(),
            "unsupported protocol version 7; this build supports version(s) [1, 2]"
        );
    }
}
