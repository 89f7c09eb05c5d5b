//! # armada-protocol
//!
//! The wire protocol of armada: the messages arm agents exchange, the Zenoh key expressions
//! they use, and the versioned codec that turns one into bytes and back. It knows bytes and keys
//! only — no Zenoh session, no kinematics — so every other crate can depend on it and agree on
//! the wire without agreeing on anything else. `docs/PROTOCOL.md` is the reference for the
//! byte layout, rates and QoS.
//!
//! ## A tour
//!
//! - **Names** — [`CellName`] and [`ArmId`] are validated key segments (`[A-Za-z0-9_-]`, 1–64
//!   bytes, no leading `_`).
//! - **Messages** — [`PoseSample`] (TCP pose + velocity for a stamped time, planned or
//!   measured), [`JointSample`], [`ArmStatus`] (with [`FaultCode`]s), [`GroupCommand`],
//!   [`Calibration`] (self-hashed), [`SpeedRequest`], a live master's [`Target`] (also as JSON
//!   for non-Rust clients: [`decode_target_json`]) and an arm's [`Disturbance`]; [`Message`] is
//!   the enum over all.
//! - **Codec** — [`encode`], [`encode_into`] (reuses a buffer), [`decode`], [`decode_as`] and
//!   [`decode_header`]. A frame is `b"ARMD"`, a u16 version, a kind byte, then a bincode 2
//!   payload. Both directions [`Validate`] the message; decoding never panics and every failure
//!   is a typed [`ProtocolError`].
//! - **Keys** — [`key`] builds `armada/<cell>/<arm>/<stream>` and the group command keys
//!   `armada/<cell>/_group/<topic>` (one per command kind, a hold's naming its sender:
//!   [`GroupTopic`]) and parses them back ([`key::parse`]); [`Stream`] lists the per-arm streams
//!   with their message kind and [`key::Qos`].
//!
//! ## Example: publish a pose sample
//!
//! ```
//! use armada_protocol::{
//!     decode_as, encode_body_into, key, ArmId, CellName, Pose, PoseSample, PoseSource,
//!     Stamp, Stream,
//! };
//!
//! let cell = CellName::new("carry")?;
//! let arm = ArmId::new("master")?;
//! let sample = PoseSample {
//!     arm: arm.clone(),
//!     seq: 42,
//!     stamp: Stamp { unix_nanos: 1_750_000_000_005_000_000, phase_time: 0.005 },
//!     // 1.7 m out, tool pointing down: 180° about x is the quaternion [w, x, y, z] = [0, 1, 0, 0].
//!     pose: Pose { translation: [1.7, 0.45, 0.03], quat: [0.0, 1.0, 0.0, 0.0] },
//!     velocity: [-0.02, 0.015, 0.01, 0.0, 0.0, 0.0],
//!     source: PoseSource::Planned,
//! };
//!
//! let key = key::arm(&cell, &arm, Stream::for_pose(sample.source));
//! assert_eq!(key, "armada/carry/master/pose-planned");
//!
//! let mut buf = Vec::new(); // keep one per publisher: encoding reuses it
//! encode_body_into(&sample, &mut buf)?;
//! assert_eq!(&buf[..4], b"ARMD");
//!
//! // The subscriber's side.
//! assert_eq!(decode_as::<PoseSample>(&buf)?, sample);
//! assert!(key::parse(&key)?.arm() == Some(&arm));
//! # Ok::<(), armada_protocol::ProtocolError>(())
//! ```

mod codec;
mod error;
pub mod fixtures;
mod hash;
mod ids;
mod json;
pub mod key;
mod message;
mod validate;

pub use codec::{
    HEADER_LEN, Header, MAGIC, MAX_FRAME, PROTOCOL_VERSION, SUPPORTED_VERSIONS, decode, decode_as,
    decode_header, encode, encode_body_into, encode_into,
};
pub use error::{KeyProblem, ProtocolError, SegmentProblem};
pub use hash::fnv1a64;
pub use ids::{ArmId, CellName};
pub use json::{decode_target_json, encode_target_json};
pub use key::{GroupTopic, Stream};
pub use message::{
    ArmState, ArmStatus, Calibration, Command, Disturbance, DisturbanceState, FaultCode,
    GroupCommand, JointSample, MAX_JOINTS, MAX_ROSTER, Membership, Message, MessageBody,
    MessageKind, Pose, PoseSample, PoseSource, Roster, RosterEntry, SpeedRequest, Stamp, Target,
    TargetRejected, UnknownFaultCode,
};
pub use validate::{
    MAX_SEGMENT_LEN, MAX_TEXT_BYTES, QUAT_NORM_TOLERANCE, Validate, segment_problem,
};
