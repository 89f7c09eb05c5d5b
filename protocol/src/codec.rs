//! The versioned envelope and the bincode codec.
//!
//! A frame is a 7-byte header followed by the payload:
//!
//! | offset | size | field                                                   |
//! |--------|------|---------------------------------------------------------|
//! | 0      | 4    | [`MAGIC`], `b"ARMD"`                                    |
//! | 4      | 2    | protocol version, u16 little-endian ([`PROTOCOL_VERSION`]) |
//! | 6      | 1    | message kind tag ([`MessageKind::tag`])                 |
//! | 7      | …    | bincode 2 payload: the message struct                   |
//!
//! The payload uses bincode's standard configuration with **fixed-width** little-endian integers
//! (u64 is always 8 bytes, sequence/string lengths are u64, enum variant indices are u32), so a
//! frame's layout does not depend on its values, and a decode limit of [`MAX_FRAME`] bytes, so
//! no length prefix can make the decoder allocate more than a frame's worth.
//!
//! Decoding checks, in order: the frame length against [`MAX_FRAME`], the magic, the version,
//! the kind, then decodes the payload, rejects trailing bytes, and validates the message
//! ([`Validate`]). Every failure is a typed [`ProtocolError`]; nothing panics.

use std::fmt;

use bincode::config::{Configuration, Fixint, Limit, LittleEndian};
use serde::de::{DeserializeOwned, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer};

use crate::error::ProtocolError;
use crate::ids::ArmId;
use crate::message::{
    ArmState, ArmStatus, Calibration, Disturbance, DisturbanceState, GroupCommand, JointSample,
    MAX_JOINTS, Membership, Message, MessageBody, MessageKind, Pose, PoseSample, PoseSource,
    Roster, RosterEntry, SpeedRequest, Stamp, Target, TargetRejected,
};
use crate::validate::Validate;

/// The four bytes every frame starts with.
pub const MAGIC: [u8; 4] = *b"ARMD";

/// The protocol version this build writes.
pub const PROTOCOL_VERSION: u16 = 1;

/// The protocol versions this build can decode.
pub const SUPPORTED_VERSIONS: &[u16] = &[PROTOCOL_VERSION];

/// Length of the frame header: magic, version, kind.
pub const HEADER_LEN: usize = 7;

/// Maximum length of a frame, header included (64 KiB). Longer input is rejected before
/// decoding; the largest valid message is a few KiB.
pub const MAX_FRAME: usize = 64 * 1024;

/// The bincode configuration of the payload (see the [module docs](self)).
type WireConfig = Configuration<LittleEndian, Fixint, Limit<MAX_FRAME>>;

const CONFIG: WireConfig = bincode::config::standard()
    .with_little_endian()
    .with_fixed_int_encoding()
    .with_limit::<MAX_FRAME>();

/// A decoded frame header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    /// The protocol version, one of [`SUPPORTED_VERSIONS`].
    pub version: u16,
    /// The message kind.
    pub kind: MessageKind,
}

/// Decode and check a frame's header without decoding its payload, e.g. to route a frame by
/// kind.
///
/// Checks the frame length against [`MAX_FRAME`], then the magic, version and kind.
pub fn decode_header(frame: &[u8]) -> Result<Header, ProtocolError> {
    let got = frame.len();
    if got > MAX_FRAME {
        return Err(ProtocolError::Oversize {
            len: got,
            max: MAX_FRAME,
        });
    }
    let truncated = ProtocolError::Truncated {
        needed: HEADER_LEN,
        got,
    };
    let Some((magic, rest)) = frame.split_first_chunk::<4>() else {
        return Err(truncated);
    };
    if *magic != MAGIC {
        return Err(ProtocolError::BadMagic { found: *magic });
    }
    let Some((version, rest)) = rest.split_first_chunk::<2>() else {
        return Err(truncated);
    };
    let version = u16::from_le_bytes(*version);
    if !SUPPORTED_VERSIONS.contains(&version) {
        return Err(ProtocolError::UnsupportedVersion {
            found: version,
            supported: SUPPORTED_VERSIONS,
        });
    }
    let Some(&tag) = rest.first() else {
        return Err(truncated);
    };
    let kind = MessageKind::from_tag(tag).ok_or(ProtocolError::UnknownKind { found: tag })?;
    Ok(Header { version, kind })
}

/// Encode a message into a new buffer.
///
/// Validates the message first ([`Validate`]); an invalid message is never encoded.
pub fn encode(msg: &Message) -> Result<Vec<u8>, ProtocolError> {
    let mut buf = Vec::with_capacity(128);
    encode_into(msg, &mut buf)?;
    Ok(buf)
}

/// Encode a message into `buf`, reusing its allocation (the hot path: keep one buffer per
/// publisher).
///
/// `buf` is cleared first and holds exactly the frame on success; on error it is left empty.
pub fn encode_into(msg: &Message, buf: &mut Vec<u8>) -> Result<(), ProtocolError> {
    match msg {
        Message::PoseSample(m) => encode_body_into(m, buf),
        Message::JointSample(m) => encode_body_into(m, buf),
        Message::ArmStatus(m) => encode_body_into(m, buf),
        Message::GroupCommand(m) => encode_body_into(m, buf),
        Message::Calibration(m) => encode_body_into(m, buf),
        Message::SpeedRequest(m) => encode_body_into(m, buf),
        Message::Target(m) => encode_body_into(m, buf),
        Message::Disturbance(m) => encode_body_into(m, buf),
        Message::TargetRejected(m) => encode_body_into(m, buf),
        Message::Roster(m) => encode_body_into(m, buf),
    }
}

/// [`encode_into`] for a typed body, without wrapping it in a [`Message`] first.
pub fn encode_body_into<T: MessageBody>(body: &T, buf: &mut Vec<u8>) -> Result<(), ProtocolError> {
    buf.clear();
    body.validate()?;
    buf.extend_from_slice(&MAGIC);
    buf.extend_from_slice(&PROTOCOL_VERSION.to_le_bytes());
    buf.push(T::KIND.tag());
    if let Err(e) = bincode::serde::encode_into_std_write(body, buf, CONFIG) {
        buf.clear();
        return Err(ProtocolError::Encode {
            kind: T::KIND,
            detail: e.to_string(),
        });
    }
    if buf.len() > MAX_FRAME {
        let len = buf.len();
        buf.clear();
        return Err(ProtocolError::Oversize {
            len,
            max: MAX_FRAME,
        });
    }
    Ok(())
}

/// Decode and validate one frame.
pub fn decode(frame: &[u8]) -> Result<Message, ProtocolError> {
    let header = decode_header(frame)?;
    let payload = frame.get(HEADER_LEN..).unwrap_or_default();
    let msg = decode_payload(header.kind, payload, frame.len())?;
    msg.validate()?;
    Ok(msg)
}

/// Decode one frame that must be of kind `T`, e.g. `decode_as::<PoseSample>(bytes)`.
///
/// A valid frame of another kind is [`ProtocolError::UnexpectedKind`] (checked from the header,
/// before the payload is decoded).
pub fn decode_as<T: MessageBody>(frame: &[u8]) -> Result<T, ProtocolError> {
    let header = decode_header(frame)?;
    if header.kind != T::KIND {
        return Err(ProtocolError::UnexpectedKind {
            expected: T::KIND,
            found: header.kind,
        });
    }
    let msg = decode(frame)?;
    let found = msg.kind();
    T::from_message(msg).ok_or(ProtocolError::UnexpectedKind {
        expected: T::KIND,
        found,
    })
}

fn decode_payload(
    kind: MessageKind,
    payload: &[u8],
    frame_len: usize,
) -> Result<Message, ProtocolError> {
    Ok(match kind {
        MessageKind::PoseSample => {
            Message::PoseSample(payload_from::<RawPoseSample>(kind, payload, frame_len)?.check()?)
        }
        MessageKind::JointSample => {
            Message::JointSample(payload_from::<RawJointSample>(kind, payload, frame_len)?.check()?)
        }
        MessageKind::ArmStatus => {
            Message::ArmStatus(payload_from::<RawArmStatus>(kind, payload, frame_len)?.check()?)
        }
        MessageKind::GroupCommand => {
            Message::GroupCommand(payload_from::<GroupCommand>(kind, payload, frame_len)?)
        }
        MessageKind::Calibration => {
            Message::Calibration(payload_from::<RawCalibration>(kind, payload, frame_len)?.check()?)
        }
        MessageKind::SpeedRequest => Message::SpeedRequest(
            payload_from::<RawSpeedRequest>(kind, payload, frame_len)?.check()?,
        ),
        MessageKind::Target => {
            Message::Target(payload_from::<RawTarget>(kind, payload, frame_len)?.check()?)
        }
        MessageKind::Disturbance => {
            Message::Disturbance(payload_from::<RawDisturbance>(kind, payload, frame_len)?.check()?)
        }
        MessageKind::TargetRejected => Message::TargetRejected(
            payload_from::<RawTargetRejected>(kind, payload, frame_len)?.check()?,
        ),
        MessageKind::Roster => {
            Message::Roster(payload_from::<RawRoster>(kind, payload, frame_len)?.check()?)
        }
    })
}

/// Decode exactly `payload` as a `T`.
fn payload_from<T: DeserializeOwned>(
    kind: MessageKind,
    payload: &[u8],
    frame_len: usize,
) -> Result<T, ProtocolError> {
    let (value, used) =
        bincode::serde::decode_from_slice::<T, _>(payload, CONFIG).map_err(|e| match e {
            bincode::error::DecodeError::UnexpectedEnd { additional } => ProtocolError::Truncated {
                needed: frame_len.saturating_add(additional),
                got: frame_len,
            },
            other => ProtocolError::Payload {
                kind,
                detail: other.to_string(),
            },
        })?;
    match payload.len().checked_sub(used) {
        Some(0) => Ok(value),
        Some(extra) => Err(ProtocolError::TrailingBytes { kind, extra }),
        // bincode never reports more bytes used than it was given; treat it as malformed.
        None => Err(ProtocolError::Payload {
            kind,
            detail: format!("decoder used {used} bytes of {}", payload.len()),
        }),
    }
}

// Decoding goes through these mirrors of the public structs, with the arm id as a plain
// `String`, so that an invalid arm id is reported as `ProtocolError::InvalidSegment` rather
// than as an opaque serde error. Their field order must equal the public structs' (the
// round-trip tests would fail otherwise).

#[derive(Deserialize)]
struct RawPoseSample {
    arm: String,
    seq: u64,
    stamp: Stamp,
    pose: Pose,
    velocity: [f64; 6],
    source: PoseSource,
}

#[derive(Deserialize)]
struct RawJointSample {
    arm: String,
    seq: u64,
    stamp: Stamp,
    #[serde(deserialize_with = "bounded_f64s")]
    positions: Vec<f64>,
    #[serde(deserialize_with = "bounded_f64s")]
    velocities: Vec<f64>,
}

#[derive(Deserialize)]
struct RawArmStatus {
    arm: String,
    seq: u64,
    stamp: Stamp,
    state: ArmState,
}

#[derive(Deserialize)]
struct RawCalibration {
    arm: String,
    base: Pose,
    tool: Pose,
    model: String,
    model_hash: u64,
    hash: u64,
}

#[derive(Deserialize)]
struct RawSpeedRequest {
    arm: String,
    seq: u64,
    factor: f64,
}

#[derive(Deserialize)]
struct RawTarget {
    arm: String,
    seq: u64,
    unix_nanos: u64,
    pose: Pose,
    velocity: Option<[f64; 6]>,
}

#[derive(Deserialize)]
struct RawDisturbance {
    arm: String,
    seq: u64,
    stamp: Stamp,
    offset: Pose,
    velocity: [f64; 6],
    peak: f64,
    state: DisturbanceState,
}

#[derive(Deserialize)]
struct RawTargetRejected {
    arm: String,
    seq: u64,
    stamp: Stamp,
    rejected: u64,
    reason: String,
}

#[derive(Deserialize)]
struct RawRosterEntry {
    arm: String,
    membership: Membership,
}

#[derive(Deserialize)]
struct RawRoster {
    arm: String,
    seq: u64,
    stamp: Stamp,
    start_unix_nanos: u64,
    members: Vec<RawRosterEntry>,
}

impl RawRoster {
    fn check(self) -> Result<Roster, ProtocolError> {
        let members = self
            .members
            .into_iter()
            .map(|e| {
                Ok(RosterEntry {
                    arm: ArmId::new(e.arm)?,
                    membership: e.membership,
                })
            })
            .collect::<Result<_, ProtocolError>>()?;
        Ok(Roster {
            arm: ArmId::new(self.arm)?,
            seq: self.seq,
            stamp: self.stamp,
            start_unix_nanos: self.start_unix_nanos,
            members,
        })
    }
}

impl RawTargetRejected {
    fn check(self) -> Result<TargetRejected, ProtocolError> {
        Ok(TargetRejected {
            arm: ArmId::new(self.arm)?,
            seq: self.seq,
            stamp: self.stamp,
            rejected: self.rejected,
            reason: self.reason,
        })
    }
}

impl RawTarget {
    fn check(self) -> Result<Target, ProtocolError> {
        Ok(Target {
            arm: ArmId::new(self.arm)?,
            seq: self.seq,
            unix_nanos: self.unix_nanos,
            pose: self.pose,
            velocity: self.velocity,
        })
    }
}

impl RawDisturbance {
    fn check(self) -> Result<Disturbance, ProtocolError> {
        Ok(Disturbance {
            arm: ArmId::new(self.arm)?,
            seq: self.seq,
            stamp: self.stamp,
            offset: self.offset,
            velocity: self.velocity,
            peak: self.peak,
            state: self.state,
        })
    }
}

impl RawPoseSample {
    fn check(self) -> Result<PoseSample, ProtocolError> {
        Ok(PoseSample {
            arm: ArmId::new(self.arm)?,
            seq: self.seq,
            stamp: self.stamp,
            pose: self.pose,
            velocity: self.velocity,
            source: self.source,
        })
    }
}

impl RawJointSample {
    fn check(self) -> Result<JointSample, ProtocolError> {
        Ok(JointSample {
            arm: ArmId::new(self.arm)?,
            seq: self.seq,
            stamp: self.stamp,
            positions: self.positions,
            velocities: self.velocities,
        })
    }
}

impl RawArmStatus {
    fn check(self) -> Result<ArmStatus, ProtocolError> {
        Ok(ArmStatus {
            arm: ArmId::new(self.arm)?,
            seq: self.seq,
            stamp: self.stamp,
            state: self.state,
        })
    }
}

impl RawCalibration {
    fn check(self) -> Result<Calibration, ProtocolError> {
        Ok(Calibration {
            arm: ArmId::new(self.arm)?,
            base: self.base,
            tool: self.tool,
            model: self.model,
            model_hash: self.model_hash,
            hash: self.hash,
        })
    }
}

impl RawSpeedRequest {
    fn check(self) -> Result<SpeedRequest, ProtocolError> {
        Ok(SpeedRequest {
            arm: ArmId::new(self.arm)?,
            seq: self.seq,
            factor: self.factor,
        })
    }
}

/// Deserialize a `Vec<f64>` without trusting its length prefix for the allocation (at most
/// [`MAX_JOINTS`] elements are reserved up front; a longer vector still decodes, bounded by the
/// frame, and is then rejected by validation as [`ProtocolError::JointCount`]).
fn bounded_f64s<'de, D: Deserializer<'de>>(deserializer: D) -> Result<Vec<f64>, D::Error> {
    struct BoundedF64s;

    impl<'de> Visitor<'de> for BoundedF64s {
        type Value = Vec<f64>;

        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str("a sequence of f64")
        }

        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<f64>, A::Error> {
            let mut out = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(MAX_JOINTS));
            while let Some(v) = seq.next_element()? {
                out.push(v);
            }
            Ok(out)
        }
    }

    deserializer.deserialize_seq(BoundedF64s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_layout_is_magic_version_le_kind() {
        let frame = encode(&crate::fixtures::speed_request().into()).unwrap();
        assert_eq!(&frame[..4], b"ARMD");
        assert_eq!(&frame[4..6], &[1, 0]);
        assert_eq!(frame[6], MessageKind::SpeedRequest.tag());
        assert_eq!(
            decode_header(&frame).unwrap(),
            Header {
                version: 1,
                kind: MessageKind::SpeedRequest
            }
        );
    }

    #[test]
    fn encode_into_clears_the_buffer_and_empties_it_on_error() {
        let mut buf = vec![0xAA; 1000];
        encode_into(&crate::fixtures::speed_request().into(), &mut buf).unwrap();
        assert_eq!(
            buf,
            encode(&crate::fixtures::speed_request().into()).unwrap()
        );
        let mut bad = crate::fixtures::speed_request();
        bad.factor = 2.0;
        assert!(encode_into(&bad.into(), &mut buf).is_err());
        assert!(buf.is_empty());
    }
}
