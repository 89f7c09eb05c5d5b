//! The message types that travel inside a frame, and [`Message`], the enum over all of them.
//!
//! Units are SI throughout (metres, radians, seconds). Field order is part of the wire format:
//! the payload is the bincode encoding of the struct, fields in declaration order, so never
//! reorder fields or enum variants; add new ones only behind a new protocol version.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::{ProtocolError, clip};
use crate::hash::Fnv1a64;
use crate::ids::ArmId;
use crate::validate::{
    PoseFields, Validate, check_all_finite, check_finite, check_pose, check_text, pose_fields,
};

/// Maximum number of joints in a [`JointSample`].
pub const MAX_JOINTS: usize = 16;

/// When a sample is meant to be executed.
///
/// Every arm executes a pose at its stamped time, so a slave can cancel the transport delay of
/// its leader's samples (the leader publishes where it *will* be).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct Stamp {
    /// Wall-clock (`CLOCK_REALTIME`) execution time, nanoseconds since the Unix epoch.
    pub unix_nanos: u64,
    /// Seconds since the start of the coordinated phase; negative during the approach.
    pub phase_time: f64,
}

/// A rigid transform: a translation and a unit quaternion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct Pose {
    /// Translation `[x, y, z]`, metres.
    pub translation: [f64; 3],
    /// Rotation as a unit quaternion `[w, x, y, z]`.
    pub quat: [f64; 4],
}

impl Pose {
    /// The identity transform.
    pub const IDENTITY: Pose = Pose {
        translation: [0.0; 3],
        quat: [1.0, 0.0, 0.0, 0.0],
    };
}

/// Whether a [`PoseSample`] is the arm's plan or what it measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub enum PoseSource {
    /// The pose the arm is commanded to be at (its time law), published ahead of time.
    Planned,
    /// The pose the arm actually is at, from its encoders via forward kinematics.
    Measured,
}

/// One sample of an arm's TCP motion, in the arm's base frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct PoseSample {
    /// The arm the sample is of.
    pub arm: ArmId,
    /// Sequence number, increasing by one per sample on this stream.
    pub seq: u64,
    /// The time the pose is for.
    pub stamp: Stamp,
    /// TCP pose in the arm's base frame.
    pub pose: Pose,
    /// TCP velocity `[vx, vy, vz, wx, wy, wz]` in the arm's base frame: m/s, then rad/s.
    pub velocity: [f64; 6],
    /// Plan or measurement.
    pub source: PoseSource,
}

/// One sample of an arm's joint state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct JointSample {
    /// The arm the sample is of.
    pub arm: ArmId,
    /// Sequence number, increasing by one per sample on this stream.
    pub seq: u64,
    /// The time the state is for.
    pub stamp: Stamp,
    /// Joint positions: rad for revolute joints, m for prismatic ones. 1 to [`MAX_JOINTS`].
    pub positions: Vec<f64>,
    /// Joint velocities (rad/s or m/s); same length as `positions`.
    pub velocities: Vec<f64>,
}

/// Why an arm faulted. The wire carries the variant index (declaration order, from 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub enum FaultCode {
    /// No inverse-kinematics solution for a required pose.
    IkFailure,
    /// A joint position limit would be or was exceeded.
    JointLimit,
    /// A joint velocity limit would be or was exceeded.
    VelocityLimit,
    /// A joint acceleration limit would be or was exceeded.
    AccelerationLimit,
    /// The leader's samples are older than the allowed deadline.
    StaleLeader,
    /// A peer's liveliness token disappeared.
    LostPeer,
    /// A peer process exited.
    PeerExited,
    /// The pre-motion check of the whole derived path failed.
    PreflightFailed,
    /// A peer's calibration (base, tool or model) differs from the expected one.
    CalibrationMismatch,
    /// The arm's driver (real or simulated servo) reported an error.
    Driver,
    /// An operator stopped the arm.
    Operator,
    /// A bug or an unexpected internal state.
    Internal,
    /// The agent's own host did not run it for longer than the cell allows (its control loop
    /// stalled): the arm's commands ran out, or its peers saw it go quiet.
    HostStall,
    /// An arm could not join a running group (open cells): the master refused it (its
    /// calibration differs from the master's copy, its leader is not in the group…) or it
    /// cannot reach its moving constraint within its limits. The group goes on without it.
    JoinRefused,
    /// At run time the arm came, or was about to come, closer to another arm or an obstacle
    /// than the cell's clearance.
    CollisionRisk,
}

impl FaultCode {
    /// Every fault code, in wire order.
    pub const ALL: [FaultCode; 15] = [
        Self::IkFailure,
        Self::JointLimit,
        Self::VelocityLimit,
        Self::AccelerationLimit,
        Self::StaleLeader,
        Self::LostPeer,
        Self::PeerExited,
        Self::PreflightFailed,
        Self::CalibrationMismatch,
        Self::Driver,
        Self::Operator,
        Self::Internal,
        Self::HostStall,
        Self::JoinRefused,
        Self::CollisionRisk,
    ];

    /// A stable `snake_case` name, for logs and configuration.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::IkFailure => "ik_failure",
            Self::JointLimit => "joint_limit",
            Self::VelocityLimit => "velocity_limit",
            Self::AccelerationLimit => "acceleration_limit",
            Self::StaleLeader => "stale_leader",
            Self::LostPeer => "lost_peer",
            Self::PeerExited => "peer_exited",
            Self::PreflightFailed => "preflight_failed",
            Self::CalibrationMismatch => "calibration_mismatch",
            Self::Driver => "driver",
            Self::Operator => "operator",
            Self::Internal => "internal",
            Self::HostStall => "host_stall",
            Self::JoinRefused => "join_refused",
            Self::CollisionRisk => "collision_risk",
        }
    }
}

impl fmt::Display for FaultCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Error returned when parsing an unknown [`FaultCode`] name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown fault code `{found}`")]
pub struct UnknownFaultCode {
    /// The offending name (clipped to 80 characters).
    pub found: String,
}

impl FromStr for FaultCode {
    type Err = UnknownFaultCode;
    fn from_str(s: &str) -> Result<Self, UnknownFaultCode> {
        Self::ALL
            .into_iter()
            .find(|c| c.as_str() == s)
            .ok_or_else(|| UnknownFaultCode { found: clip(s, 80) })
    }
}

/// The state of one arm's agent.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub enum ArmState {
    /// Started, not yet prepared for the task.
    Idle,
    /// Prepared (pre-flight check passed), waiting for the group's start.
    Ready,
    /// Executing the coordinated motion.
    Running,
    /// Stopped on the path in a controlled way, able to resume.
    Holding {
        /// Why it holds (free text, at most [`MAX_TEXT_BYTES`](crate::MAX_TEXT_BYTES)).
        reason: String,
    },
    /// Stopped by a fault; the group must stop.
    Fault {
        /// The class of fault.
        code: FaultCode,
        /// Details: arm, time, joint, limit… (free text, at most
        /// [`MAX_TEXT_BYTES`](crate::MAX_TEXT_BYTES)).
        reason: String,
    },
    /// The coordinated phase is complete; the arm rests at the end of its path.
    Finished,
    /// An arm that joins a running group (`join = "any-time"`): admitted by the master, it is
    /// catching its moving constraint (a joint-space approach that ends on it); it is coupled,
    /// and `Running`, once there.
    Joining,
    /// Leaving the group (`armada command leave`): braking along its own path to a stop.
    Leaving,
    /// Left the group: stopped, its agent exits; the group goes on without it.
    Left,
}

impl ArmState {
    /// A stable lower-case name of the state, without its fields.
    pub const fn name(&self) -> &'static str {
        match self {
            Self::Idle => "idle",
            Self::Ready => "ready",
            Self::Running => "running",
            Self::Holding { .. } => "holding",
            Self::Fault { .. } => "fault",
            Self::Finished => "finished",
            Self::Joining => "joining",
            Self::Leaving => "leaving",
            Self::Left => "left",
        }
    }
}

/// An arm's state report, on change and as a heartbeat.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct ArmStatus {
    /// The arm reporting.
    pub arm: ArmId,
    /// Sequence number, increasing by one per report.
    pub seq: u64,
    /// When the report was made.
    pub stamp: Stamp,
    /// The arm's state.
    pub state: ArmState,
}

/// What a [`GroupCommand`] tells every arm of a cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub enum Command {
    /// Start the coordinated motion; phase time 0 is at the given wall-clock time.
    Start {
        /// Start time, nanoseconds since the Unix epoch (`CLOCK_REALTIME`).
        at_unix_nanos: u64,
    },
    /// Stop along the path and hold.
    Hold {
        /// Why (free text, at most [`MAX_TEXT_BYTES`](crate::MAX_TEXT_BYTES)).
        reason: String,
    },
    /// Continue after a hold.
    Resume,
    /// Stop and exit.
    Shutdown,
    /// Push one arm off its plan (a jog, an external disturbance; the simulated driver applies
    /// it): its TCP is displaced by `offset`, ramped in and out smoothly over `duration`,
    /// starting when received. Slaves that track the measured pose follow it.
    Disturb {
        /// The arm to push.
        arm: ArmId,
        /// Peak displacement of the TCP in the arm's base frame, m.
        offset: [f64; 3],
        /// Duration of the push, s (> 0).
        duration: f64,
    },
    /// One arm leaves the running group (an open cell): it brakes along its own path to a
    /// stop and its agent exits; the rest go on. An arm that others follow, or the master,
    /// does not leave.
    Leave {
        /// The arm to leave.
        arm: ArmId,
    },
}

/// A command to the whole group of a cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct GroupCommand {
    /// Sequence number, increasing by one per command from this issuer.
    pub seq: u64,
    /// Who sent it (free text, at most [`MAX_TEXT_BYTES`](crate::MAX_TEXT_BYTES)), e.g.
    /// `"launch@host1"` or an arm id.
    pub issuer: String,
    /// The command.
    pub command: Command,
}

/// Where an arm is and what it is, so peers can check they agree on the cell's geometry.
///
/// Build it with [`Calibration::new`], which computes [`hash`](Self::hash). The codec rejects a
/// calibration whose hash does not match its other fields, on encode and on decode, so a field
/// changed after construction is caught; call [`rehash`](Self::rehash) after a deliberate change.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct Calibration {
    /// The arm described.
    pub arm: ArmId,
    /// The arm's base pose in the cell's world frame (`W_B`).
    pub base: Pose,
    /// The TCP pose in the chain's tip frame (`tip_T_tcp`).
    pub tool: Pose,
    /// The kinematic model's name (free text, at most
    /// [`MAX_TEXT_BYTES`](crate::MAX_TEXT_BYTES)), e.g. `"abb_irb2600_12_165"`.
    pub model: String,
    /// A hash of the model supplied by the caller, e.g. [`fnv1a64`](crate::fnv1a64) of the URDF
    /// text.
    pub model_hash: u64,
    /// FNV-1a 64 over the canonical bytes of every other field; see
    /// [`compute_hash`](Self::compute_hash).
    pub hash: u64,
}

const BASE_FIELDS: PoseFields = pose_fields!("base");
const TOOL_FIELDS: PoseFields = pose_fields!("tool");
const POSE_FIELDS: PoseFields = pose_fields!("pose");

impl Calibration {
    /// Domain-separation prefix of the canonical bytes hashed by
    /// [`compute_hash`](Self::compute_hash).
    pub const HASH_DOMAIN: &'static [u8] = b"armada/calibration/v1";

    /// Build a calibration and compute its hash.
    pub fn new(
        arm: ArmId,
        base: Pose,
        tool: Pose,
        model: impl Into<String>,
        model_hash: u64,
    ) -> Self {
        let mut cal = Calibration {
            arm,
            base,
            tool,
            model: model.into(),
            model_hash,
            hash: 0,
        };
        cal.rehash();
        cal
    }

    /// The hash of every field but `hash`: FNV-1a 64 over [`HASH_DOMAIN`](Self::HASH_DOMAIN),
    /// then the arm id (u64 LE byte length, then its bytes), the base translation and quaternion
    /// and the tool translation and quaternion (each `f64` as its IEEE-754 bits, u64 LE), the
    /// model (u64 LE byte length, then its bytes) and `model_hash` (u64 LE).
    pub fn compute_hash(&self) -> u64 {
        let mut h = Fnv1a64::new();
        h.write(Self::HASH_DOMAIN);
        h.write_str(self.arm.as_str());
        for pose in [&self.base, &self.tool] {
            for v in pose.translation.iter().chain(&pose.quat) {
                h.write_u64(v.to_bits());
            }
        }
        h.write_str(&self.model);
        h.write_u64(self.model_hash);
        h.finish()
    }

    /// Recompute [`hash`](Self::hash) after changing a field.
    pub fn rehash(&mut self) {
        self.hash = self.compute_hash();
    }

    /// `Ok(())` if [`hash`](Self::hash) matches the other fields, else
    /// [`ProtocolError::BadCalibrationHash`].
    pub fn verify_hash(&self) -> Result<(), ProtocolError> {
        let expected = self.compute_hash();
        if expected == self.hash {
            Ok(())
        } else {
            Err(ProtocolError::BadCalibrationHash {
                expected,
                found: self.hash,
            })
        }
    }
}

/// A slave asking the master to slow the group's time law, because at full speed it would
/// exceed a limit. The master applies the smallest factor asked for to every arm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct SpeedRequest {
    /// The arm asking.
    pub arm: ArmId,
    /// Sequence number, increasing by one per request.
    pub seq: u64,
    /// Speed factor in (0, 1]; 1 means full speed.
    pub factor: f64,
}

/// A target pose for a live master (`task = "live"`), from any client: a teleoperator, a
/// vision tracker, an outside planner. Published on `armada/<cell>/<master>/target`, in this
/// envelope or as JSON (`application/json`, [`decode_target_json`](crate::decode_target_json)).
/// The master turns the stream of targets into a smooth path within its limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct Target {
    /// The master the target is for.
    pub arm: ArmId,
    /// Sequence number, increasing per target from one client (0 when the client counts
    /// nothing; the master orders by `unix_nanos`).
    pub seq: u64,
    /// The time the pose is for (or was taken at), ns since the Unix epoch; 0 = on arrival.
    pub unix_nanos: u64,
    /// The master's TCP target in its base frame.
    pub pose: Pose,
    /// The target's own TCP velocity `[vx, vy, vz, wx, wy, wz]` in the base frame, m/s and
    /// rad/s, if it moves (a tracked object): the master leads the pose along it.
    pub velocity: Option<[f64; 6]>,
}

/// Where a disturbance of an arm stands (see [`Disturbance`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub enum DisturbanceState {
    /// Displaced, but below the cell's threshold: not (or no longer) a disturbance event, sent
    /// so that complying arms follow the displacement from its start without a step.
    Small,
    /// The displacement just crossed the threshold: a disturbance begins.
    Begins,
    /// The disturbance lasts.
    Lasts,
    /// The disturbance is over (the arm is back within the threshold's floor).
    Ends,
}

/// An arm's own report that it is displaced from its command: its measured TCP against its
/// commanded TCP at the same time, beyond a floor (a tenth of the cell's `[disturbance]`
/// threshold). Published on `armada/<cell>/<arm>/disturbance` every period while displaced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct Disturbance {
    /// The displaced arm.
    pub arm: ArmId,
    /// Sequence number.
    pub seq: u64,
    /// The time of the measured state compared.
    pub stamp: Stamp,
    /// The displacement `T_measured · T_commanded⁻¹`, in the arm's base frame.
    pub offset: Pose,
    /// The displacement's rate `[vx, vy, vz, wx, wy, wz]`, base frame, m/s and rad/s.
    pub velocity: [f64; 6],
    /// The largest displacement of this disturbance so far, m.
    pub peak: f64,
    /// The event's state.
    pub state: DisturbanceState,
}

/// A live master's word that it refused a target (outside its workspace, non-finite, out of
/// order, for another arm, or while the group is not moving), on
/// `armada/<cell>/<master>/target-rejected`, so that the client and the run record see why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct TargetRejected {
    /// The live master.
    pub arm: ArmId,
    /// Sequence number.
    pub seq: u64,
    /// When it refused it (and the phase then).
    pub stamp: Stamp,
    /// Targets it has refused in this run, this one included.
    pub rejected: u64,
    /// Why (free text, at most [`MAX_TEXT_BYTES`](crate::MAX_TEXT_BYTES)).
    pub reason: String,
}

/// Where one arm stands in an open cell's group (see [`Roster`]).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub enum Membership {
    /// Not in the group (a `join = "any-time"` arm that has not joined, or has not been seen).
    Absent,
    /// Admitted, catching its constraint; not yet coupled.
    Joining,
    /// In the group: coupled, and a fault or loss of it holds everyone.
    In,
    /// Leaving: braking to a stop along its own path.
    Leaving,
    /// Left the group; its agent is gone or going.
    Left,
    /// Asked to join and refused (or failed while joining); the group went on without it.
    Refused {
        /// Why (free text, at most [`MAX_TEXT_BYTES`](crate::MAX_TEXT_BYTES)), naming the
        /// mismatch or the check that failed.
        reason: String,
    },
}

impl Membership {
    /// A stable lower-case name, without its fields.
    pub const fn name(&self) -> &'static str {
        match self {
            Self::Absent => "absent",
            Self::Joining => "joining",
            Self::In => "in",
            Self::Leaving => "leaving",
            Self::Left => "left",
            Self::Refused { .. } => "refused",
        }
    }
}

/// One arm's entry in a [`Roster`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct RosterEntry {
    /// The arm.
    pub arm: ArmId,
    /// Where it stands.
    pub membership: Membership,
}

/// The master's word on who is in the group (an open cell's arms join and leave while it
/// runs), on `armada/<cell>/<master>/roster`: on every change and every
/// [`STATUS_HEARTBEAT`](crate::key::STATUS_HEARTBEAT). Every arm of the cell has an entry,
/// in cell order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct Roster {
    /// The master.
    pub arm: ArmId,
    /// Sequence number, increasing by one per roster published.
    pub seq: u64,
    /// When it was published (and the group's phase then).
    pub stamp: Stamp,
    /// The group's start (phase time 0 of its time law), ns since the Unix epoch; 0 before
    /// the start.
    pub start_unix_nanos: u64,
    /// Every arm of the cell, in cell order (at most [`MAX_ROSTER`]).
    pub members: Vec<RosterEntry>,
}

/// Most entries a [`Roster`] carries.
pub const MAX_ROSTER: usize = 64;

/// The one-byte kind tag of a frame (the byte after the version in the header).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum MessageKind {
    /// [`PoseSample`], tag 1.
    PoseSample = 1,
    /// [`JointSample`], tag 2.
    JointSample = 2,
    /// [`ArmStatus`], tag 3.
    ArmStatus = 3,
    /// [`GroupCommand`], tag 4.
    GroupCommand = 4,
    /// [`Calibration`], tag 5.
    Calibration = 5,
    /// [`SpeedRequest`], tag 6.
    SpeedRequest = 6,
    /// [`Target`], tag 7.
    Target = 7,
    /// [`Disturbance`], tag 8.
    Disturbance = 8,
    /// [`TargetRejected`], tag 9.
    TargetRejected = 9,
    /// [`Roster`], tag 10.
    Roster = 10,
}

impl MessageKind {
    /// Every kind, in tag order.
    pub const ALL: [MessageKind; 10] = [
        Self::PoseSample,
        Self::JointSample,
        Self::ArmStatus,
        Self::GroupCommand,
        Self::Calibration,
        Self::SpeedRequest,
        Self::Target,
        Self::Disturbance,
        Self::TargetRejected,
        Self::Roster,
    ];

    /// The kind's tag byte.
    pub const fn tag(self) -> u8 {
        self as u8
    }

    /// The kind with tag `tag`, if any (0 is reserved and never a kind).
    pub const fn from_tag(tag: u8) -> Option<Self> {
        Some(match tag {
            1 => Self::PoseSample,
            2 => Self::JointSample,
            3 => Self::ArmStatus,
            4 => Self::GroupCommand,
            5 => Self::Calibration,
            6 => Self::SpeedRequest,
            7 => Self::Target,
            8 => Self::Disturbance,
            9 => Self::TargetRejected,
            10 => Self::Roster,
            _ => return None,
        })
    }

    /// The kind's name, e.g. `"PoseSample"`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::PoseSample => "PoseSample",
            Self::JointSample => "JointSample",
            Self::ArmStatus => "ArmStatus",
            Self::GroupCommand => "GroupCommand",
            Self::Calibration => "Calibration",
            Self::SpeedRequest => "SpeedRequest",
            Self::Target => "Target",
            Self::Disturbance => "Disturbance",
            Self::TargetRejected => "TargetRejected",
            Self::Roster => "Roster",
        }
    }
}

impl fmt::Display for MessageKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Any protocol message. (Its serde form, externally tagged by kind, is for recordings and
/// tools such as JSON logs; the wire codec frames each kind's body itself.)
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub enum Message {
    /// A TCP pose sample.
    PoseSample(PoseSample),
    /// A joint state sample.
    JointSample(JointSample),
    /// An arm state report.
    ArmStatus(ArmStatus),
    /// A command to the group.
    GroupCommand(GroupCommand),
    /// An arm's calibration.
    Calibration(Calibration),
    /// A request to slow the group.
    SpeedRequest(SpeedRequest),
    /// A live master's target.
    Target(Target),
    /// An arm's displacement from its command.
    Disturbance(Disturbance),
    /// A live master refused a target.
    TargetRejected(TargetRejected),
    /// Who is in the group.
    Roster(Roster),
}

impl Message {
    /// The message's kind.
    pub const fn kind(&self) -> MessageKind {
        match self {
            Self::PoseSample(_) => MessageKind::PoseSample,
            Self::JointSample(_) => MessageKind::JointSample,
            Self::ArmStatus(_) => MessageKind::ArmStatus,
            Self::GroupCommand(_) => MessageKind::GroupCommand,
            Self::Calibration(_) => MessageKind::Calibration,
            Self::SpeedRequest(_) => MessageKind::SpeedRequest,
            Self::Target(_) => MessageKind::Target,
            Self::Disturbance(_) => MessageKind::Disturbance,
            Self::TargetRejected(_) => MessageKind::TargetRejected,
            Self::Roster(_) => MessageKind::Roster,
        }
    }

    /// The arm the message is from or about; `None` for a [`GroupCommand`].
    pub fn arm(&self) -> Option<&ArmId> {
        match self {
            Self::PoseSample(m) => Some(&m.arm),
            Self::JointSample(m) => Some(&m.arm),
            Self::ArmStatus(m) => Some(&m.arm),
            Self::GroupCommand(_) => None,
            Self::Calibration(m) => Some(&m.arm),
            Self::SpeedRequest(m) => Some(&m.arm),
            Self::Target(m) => Some(&m.arm),
            Self::Disturbance(m) => Some(&m.arm),
            Self::TargetRejected(m) => Some(&m.arm),
            Self::Roster(m) => Some(&m.arm),
        }
    }
}

mod sealed {
    pub trait Sealed {}
}

/// A message type that can be a frame's payload: one of the ten kinds.
///
/// Used by the typed helpers [`decode_as`](crate::decode_as) and
/// [`encode_body_into`](crate::encode_body_into). Sealed: only this crate's types implement it.
pub trait MessageBody: Validate + Serialize + Into<Message> + sealed::Sealed + Sized {
    /// The kind tag of this type.
    const KIND: MessageKind;

    /// The body if `msg` is of this kind.
    fn from_message(msg: Message) -> Option<Self>;
}

macro_rules! body {
    ($t:ident) => {
        impl sealed::Sealed for $t {}

        impl MessageBody for $t {
            const KIND: MessageKind = MessageKind::$t;

            fn from_message(msg: Message) -> Option<Self> {
                match msg {
                    Message::$t(m) => Some(m),
                    _ => None,
                }
            }
        }

        impl From<$t> for Message {
            fn from(m: $t) -> Message {
                Message::$t(m)
            }
        }
    };
}

body!(PoseSample);
body!(JointSample);
body!(ArmStatus);
body!(GroupCommand);
body!(Calibration);
body!(SpeedRequest);
body!(Target);
body!(Disturbance);
body!(TargetRejected);
body!(Roster);

const VELOCITY_FIELDS: [&str; 6] = [
    "velocity[0]",
    "velocity[1]",
    "velocity[2]",
    "velocity[3]",
    "velocity[4]",
    "velocity[5]",
];

macro_rules! indexed16 {
    ($p:literal) => {
        [
            concat!($p, "[0]"),
            concat!($p, "[1]"),
            concat!($p, "[2]"),
            concat!($p, "[3]"),
            concat!($p, "[4]"),
            concat!($p, "[5]"),
            concat!($p, "[6]"),
            concat!($p, "[7]"),
            concat!($p, "[8]"),
            concat!($p, "[9]"),
            concat!($p, "[10]"),
            concat!($p, "[11]"),
            concat!($p, "[12]"),
            concat!($p, "[13]"),
            concat!($p, "[14]"),
            concat!($p, "[15]"),
        ]
    };
}

const POSITION_FIELDS: [&str; MAX_JOINTS] = indexed16!("positions");
const JOINT_VELOCITY_FIELDS: [&str; MAX_JOINTS] = indexed16!("velocities");

impl Validate for Stamp {
    fn validate(&self) -> Result<(), ProtocolError> {
        check_finite(self.phase_time, "stamp.phase_time")
    }
}

impl Validate for PoseSample {
    fn validate(&self) -> Result<(), ProtocolError> {
        self.stamp.validate()?;
        check_pose(&self.pose.translation, &self.pose.quat, &POSE_FIELDS)?;
        check_all_finite(&self.velocity, &VELOCITY_FIELDS)
    }
}

impl Validate for JointSample {
    fn validate(&self) -> Result<(), ProtocolError> {
        let (np, nv) = (self.positions.len(), self.velocities.len());
        if np != nv {
            return Err(ProtocolError::LengthMismatch {
                positions: np,
                velocities: nv,
            });
        }
        if np == 0 || np > MAX_JOINTS {
            return Err(ProtocolError::JointCount {
                len: np,
                max: MAX_JOINTS,
            });
        }
        self.stamp.validate()?;
        for (values, names) in [
            (&self.positions, &POSITION_FIELDS),
            (&self.velocities, &JOINT_VELOCITY_FIELDS),
        ] {
            values
                .iter()
                .zip(names)
                .try_for_each(|(&v, &name)| check_finite(v, name))?;
        }
        Ok(())
    }
}

impl Validate for ArmStatus {
    fn validate(&self) -> Result<(), ProtocolError> {
        self.stamp.validate()?;
        match &self.state {
            ArmState::Idle
            | ArmState::Ready
            | ArmState::Running
            | ArmState::Finished
            | ArmState::Joining
            | ArmState::Leaving
            | ArmState::Left => Ok(()),
            ArmState::Holding { reason } | ArmState::Fault { reason, .. } => {
                check_text(reason, "state.reason")
            }
        }
    }
}

impl Validate for GroupCommand {
    fn validate(&self) -> Result<(), ProtocolError> {
        check_text(&self.issuer, "issuer")?;
        match &self.command {
            Command::Hold { reason } => check_text(reason, "command.reason"),
            Command::Disturb {
                offset, duration, ..
            } => {
                const FIELDS: [&str; 3] = [
                    "command.offset[0]",
                    "command.offset[1]",
                    "command.offset[2]",
                ];
                for (v, f) in offset.iter().zip(FIELDS) {
                    check_finite(*v, f)?;
                }
                check_finite(*duration, "command.duration")?;
                if *duration <= 0.0 {
                    return Err(ProtocolError::DurationNotPositive {
                        duration: *duration,
                    });
                }
                Ok(())
            }
            Command::Start { .. } | Command::Resume | Command::Shutdown | Command::Leave { .. } => {
                Ok(())
            }
        }
    }
}

impl Validate for Calibration {
    fn validate(&self) -> Result<(), ProtocolError> {
        check_pose(&self.base.translation, &self.base.quat, &BASE_FIELDS)?;
        check_pose(&self.tool.translation, &self.tool.quat, &TOOL_FIELDS)?;
        check_text(&self.model, "model")?;
        self.verify_hash()
    }
}

impl Validate for SpeedRequest {
    fn validate(&self) -> Result<(), ProtocolError> {
        check_finite(self.factor, "factor")?;
        if self.factor > 0.0 && self.factor <= 1.0 {
            Ok(())
        } else {
            Err(ProtocolError::SpeedFactorOutOfRange {
                factor: self.factor,
            })
        }
    }
}

const OFFSET_FIELDS: PoseFields = pose_fields!("offset");

impl Validate for Target {
    fn validate(&self) -> Result<(), ProtocolError> {
        check_pose(&self.pose.translation, &self.pose.quat, &POSE_FIELDS)?;
        match &self.velocity {
            Some(v) => check_all_finite(v, &VELOCITY_FIELDS),
            None => Ok(()),
        }
    }
}

impl Validate for Disturbance {
    fn validate(&self) -> Result<(), ProtocolError> {
        self.stamp.validate()?;
        check_pose(&self.offset.translation, &self.offset.quat, &OFFSET_FIELDS)?;
        check_all_finite(&self.velocity, &VELOCITY_FIELDS)?;
        check_finite(self.peak, "peak")
    }
}

impl Validate for TargetRejected {
    fn validate(&self) -> Result<(), ProtocolError> {
        self.stamp.validate()?;
        check_text(&self.reason, "reason")
    }
}

impl Validate for Roster {
    fn validate(&self) -> Result<(), ProtocolError> {
        self.stamp.validate()?;
        if self.members.len() > MAX_ROSTER {
            return Err(ProtocolError::RosterLength {
                len: self.members.len(),
                max: MAX_ROSTER,
            });
        }
        for m in &self.members {
            if let Membership::Refused { reason } = &m.membership {
                check_text(reason, "members.membership.reason")?;
            }
        }
        Ok(())
    }
}

impl Validate for Message {
    fn validate(&self) -> Result<(), ProtocolError> {
        match self {
            Self::PoseSample(m) => m.validate(),
            Self::JointSample(m) => m.validate(),
            Self::ArmStatus(m) => m.validate(),
            Self::GroupCommand(m) => m.validate(),
            Self::Calibration(m) => m.validate(),
            Self::SpeedRequest(m) => m.validate(),
            Self::Target(m) => m.validate(),
            Self::Disturbance(m) => m.validate(),
            Self::TargetRejected(m) => m.validate(),
            Self::Roster(m) => m.validate(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fault_code_names_are_unique_and_parse_back() {
        for code in FaultCode::ALL {
            assert_eq!(code.as_str().parse::<FaultCode>(), Ok(code));
        }
        let mut names: Vec<_> = FaultCode::ALL.iter().map(|c| c.as_str()).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), FaultCode::ALL.len());
        assert!("nope".parse::<FaultCode>().is_err());
    }

    #[test]
    fn kind_tags_round_trip_and_zero_is_reserved() {
        for kind in MessageKind::ALL {
            assert_eq!(MessageKind::from_tag(kind.tag()), Some(kind));
        }
        assert_eq!(MessageKind::from_tag(0), None);
        assert_eq!(MessageKind::from_tag(11), None);
    }

    #[test]
    fn field_name_tables_are_indexed_correctly() {
        assert_eq!(POSITION_FIELDS[15], "positions[15]");
        assert_eq!(JOINT_VELOCITY_FIELDS[0], "velocities[0]");
        assert_eq!(POSE_FIELDS.quat[3], "pose.quat[3]");
        assert_eq!(BASE_FIELDS.translation[1], "base.translation[1]");
        assert_eq!(TOOL_FIELDS.quat_whole, "tool.quat");
    }
}
