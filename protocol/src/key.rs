//! Zenoh key expressions: every key armada uses is built and parsed here, and only here.
//!
//! ```text
//! armada/<cell>/<arm>/<stream>            per-arm streams (Stream::as_str)
//! armada/<cell>/_group/start               Start: the master only
//! armada/<cell>/_group/hold/<identity>     Hold: any member, on the key of its own identity
//! armada/<cell>/_group/resume              Resume: operators only
//! armada/<cell>/_group/shutdown            Shutdown: operators only
//! armada/<cell>/_group/disturb             Disturb: operators only
//! ```
//!
//! Each group command kind has its own key ([`GroupTopic`]), so a secured cell's access-control
//! list can say who may send which (`docs/SECURITY.md`), and a receiver can check that a
//! command came on the key of its kind ([`GroupTopic::carries`]).
//!
//! `_group` can never collide with an arm id, because arm ids may not start with `_`. Every
//! segment is `[A-Za-z0-9_-]`, so keys contain none of Zenoh's special characters (`*`, `$`,
//! `?`, `#`) and need no escaping.

use std::fmt;
use std::str::FromStr;
use std::time::Duration;

use crate::error::SegmentProblem;
use crate::error::{KeyProblem, ProtocolError, clip};
use crate::ids::{ArmId, CellName};
use crate::message::{Command, MessageKind, PoseSource};
use crate::validate::segment_problem;

/// The first segment of every armada key.
pub const ROOT: &str = "armada";

/// The reserved segment, in the arm position, of keys that address the whole group.
pub const GROUP_SEGMENT: &str = "_group";

/// The segment after `_group` of the start key.
pub const START_SEGMENT: &str = "start";

/// The segment after `_group` of the hold keys (the sender's identity follows it).
pub const HOLD_SEGMENT: &str = "hold";

/// The segment after `_group` of the resume key.
pub const RESUME_SEGMENT: &str = "resume";

/// The segment after `_group` of the shutdown key.
pub const SHUTDOWN_SEGMENT: &str = "shutdown";

/// The segment after `_group` of the disturb key.
pub const DISTURB_SEGMENT: &str = "disturb";

/// The segment after `_group` of the leave key.
pub const LEAVE_SEGMENT: &str = "leave";

/// How often an agent republishes its [`ArmStatus`](crate::ArmStatus) when nothing changes.
pub const STATUS_HEARTBEAT: Duration = Duration::from_secs(1);

/// One per-arm stream: the last segment of `armada/<cell>/<arm>/<stream>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Stream {
    /// `pose-planned`: [`PoseSample`](crate::PoseSample)s with
    /// [`PoseSource::Planned`], at the control rate.
    PosePlanned,
    /// `pose-measured`: [`PoseSample`](crate::PoseSample)s with
    /// [`PoseSource::Measured`], at the control rate.
    PoseMeasured,
    /// `joints`: [`JointSample`](crate::JointSample)s, at the control rate.
    Joints,
    /// `status`: [`ArmStatus`](crate::ArmStatus), on change and every [`STATUS_HEARTBEAT`].
    Status,
    /// `calibration`: the arm's [`Calibration`](crate::Calibration), at start-up and on change
    /// (late joiners need it, so keep it available, e.g. with a queryable).
    Calibration,
    /// `speed`: [`SpeedRequest`](crate::SpeedRequest)s, when a slave needs the group slower.
    Speed,
    /// `alive`: the agent's Zenoh liveliness token (no messages).
    Alive,
    /// `target`: [`Target`](crate::Target)s for a live master, from any client, in the
    /// envelope or as JSON (`application/json`).
    Target,
    /// `disturbance`: [`Disturbance`](crate::Disturbance)s, every period while the arm is
    /// displaced from its command.
    Disturbance,
    /// `target-rejected`: a live master's [`TargetRejected`](crate::TargetRejected)s.
    TargetRejected,
    /// `roster`: the master's [`Roster`](crate::Roster) (who is in the group), on change and
    /// every [`STATUS_HEARTBEAT`].
    Roster,
}

impl Stream {
    /// Every stream.
    pub const ALL: [Stream; 11] = [
        Self::PosePlanned,
        Self::PoseMeasured,
        Self::Joints,
        Self::Status,
        Self::Calibration,
        Self::Speed,
        Self::Alive,
        Self::Target,
        Self::Disturbance,
        Self::TargetRejected,
        Self::Roster,
    ];

    /// The stream's key segment.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::PosePlanned => "pose-planned",
            Self::PoseMeasured => "pose-measured",
            Self::Joints => "joints",
            Self::Status => "status",
            Self::Calibration => "calibration",
            Self::Speed => "speed",
            Self::Alive => "alive",
            Self::Target => "target",
            Self::Disturbance => "disturbance",
            Self::TargetRejected => "target-rejected",
            Self::Roster => "roster",
        }
    }

    /// The pose stream that carries samples of `source`.
    pub const fn for_pose(source: PoseSource) -> Self {
        match source {
            PoseSource::Planned => Self::PosePlanned,
            PoseSource::Measured => Self::PoseMeasured,
        }
    }

    /// The message kind published on the stream; `None` for [`Stream::Alive`], which is a
    /// liveliness token.
    pub const fn message_kind(self) -> Option<MessageKind> {
        match self {
            Self::PosePlanned | Self::PoseMeasured => Some(MessageKind::PoseSample),
            Self::Joints => Some(MessageKind::JointSample),
            Self::Status => Some(MessageKind::ArmStatus),
            Self::Calibration => Some(MessageKind::Calibration),
            Self::Speed => Some(MessageKind::SpeedRequest),
            Self::Target => Some(MessageKind::Target),
            Self::Disturbance => Some(MessageKind::Disturbance),
            Self::TargetRejected => Some(MessageKind::TargetRejected),
            Self::Roster => Some(MessageKind::Roster),
            Self::Alive => None,
        }
    }

    /// The QoS its publisher uses; `None` for [`Stream::Alive`] (liveliness tokens have none).
    pub const fn qos(self) -> Option<Qos> {
        match self {
            Self::PosePlanned
            | Self::PoseMeasured
            | Self::Joints
            | Self::Target
            | Self::Disturbance => Some(Qos::REAL_TIME),
            Self::TargetRejected => Some(Qos::CONTROL),
            Self::Status | Self::Speed | Self::Roster => Some(Qos::HEARTBEAT),
            Self::Calibration => Some(Qos::CONFIG),
            Self::Alive => None,
        }
    }
}

impl fmt::Display for Stream {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Stream {
    type Err = ProtocolError;
    fn from_str(s: &str) -> Result<Self, ProtocolError> {
        Self::ALL
            .into_iter()
            .find(|st| st.as_str() == s)
            .ok_or_else(|| ProtocolError::UnknownStream { found: clip(s, 80) })
    }
}

/// The key a group command is put on: one per [`Command`] kind, and for a hold one per
/// sender.
///
/// A hold's key names its sender's identity (an arm id, or an operator identity such as
/// `_launcher`), so a secured cell lets each member hold the group on its own key only; the
/// other kinds have one key each, which the access-control list grants to the master
/// ([`GroupTopic::Start`]) or to operators ([`GroupTopic::Resume`], [`GroupTopic::Shutdown`],
/// [`GroupTopic::Disturb`], [`GroupTopic::Leave`]).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum GroupTopic {
    /// `_group/start`: [`Command::Start`], sent by the master.
    Start,
    /// `_group/hold/<identity>`: [`Command::Hold`], sent by `identity`.
    Hold {
        /// The sender's identity: an arm id or an operator identity (which starts with `_`).
        identity: String,
    },
    /// `_group/resume`: [`Command::Resume`], sent by operators.
    Resume,
    /// `_group/shutdown`: [`Command::Shutdown`], sent by operators.
    Shutdown,
    /// `_group/disturb`: [`Command::Disturb`], sent by operators.
    Disturb,
    /// `_group/leave`: [`Command::Leave`], sent by operators.
    Leave,
}

impl GroupTopic {
    /// The topic `command` is sent on by `identity` (which only a hold's key names).
    pub fn of(command: &Command, identity: &str) -> GroupTopic {
        match command {
            Command::Start { .. } => Self::Start,
            Command::Hold { .. } => Self::Hold {
                identity: identity.to_string(),
            },
            Command::Resume => Self::Resume,
            Command::Shutdown => Self::Shutdown,
            Command::Disturb { .. } => Self::Disturb,
            Command::Leave { .. } => Self::Leave,
        }
    }

    /// Whether `command` is of the kind this topic carries (a receiver drops any other).
    pub fn carries(&self, command: &Command) -> bool {
        matches!(
            (self, command),
            (Self::Start, Command::Start { .. })
                | (Self::Hold { .. }, Command::Hold { .. })
                | (Self::Resume, Command::Resume)
                | (Self::Shutdown, Command::Shutdown)
                | (Self::Disturb, Command::Disturb { .. })
                | (Self::Leave, Command::Leave { .. })
        )
    }

    /// Whether a receiver takes `c` from this topic's key: its command is of the topic's kind
    /// ([`GroupTopic::carries`]) and, when the key names a sender (a hold), its `issuer` is
    /// that sender. Anything else is dropped (and counted as a bad packet by the agents).
    pub fn admits(&self, c: &crate::message::GroupCommand) -> bool {
        self.carries(&c.command) && self.identity().is_none_or(|id| id == c.issuer)
    }

    /// The identity the key names, if any (a hold's sender).
    pub fn identity(&self) -> Option<&str> {
        match self {
            Self::Hold { identity } => Some(identity),
            _ => None,
        }
    }

    /// The key's segments after `_group`: `start`, `hold/<identity>`, `resume`, ….
    fn write_path(&self, f: &mut impl fmt::Write) -> fmt::Result {
        match self {
            Self::Start => f.write_str(START_SEGMENT),
            Self::Hold { identity } => write!(f, "{HOLD_SEGMENT}/{identity}"),
            Self::Resume => f.write_str(RESUME_SEGMENT),
            Self::Shutdown => f.write_str(SHUTDOWN_SEGMENT),
            Self::Disturb => f.write_str(DISTURB_SEGMENT),
            Self::Leave => f.write_str(LEAVE_SEGMENT),
        }
    }
}

/// Why `s` is not an identity: an arm id, or an operator identity — the same segment rule, but
/// with a leading `_` allowed. `None` when it is one.
pub fn identity_problem(s: &str) -> Option<SegmentProblem> {
    match segment_problem(s) {
        Some(SegmentProblem::Reserved) | None => None,
        Some(p) => Some(p),
    }
}

/// Whether lost samples are retransmitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Reliability {
    /// Lost samples are not retransmitted (the next sample supersedes them).
    BestEffort,
    /// Lost samples are retransmitted.
    Reliable,
}

/// What a publisher does when the network cannot keep up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Congestion {
    /// Drop the sample (never block a control loop).
    Drop,
    /// Block the publisher until the sample can be sent.
    Block,
}

/// Transport priority, highest first (a subset of Zenoh's priorities, same names).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Priority {
    /// Zenoh `RealTime`.
    RealTime,
    /// Zenoh `InteractiveHigh`.
    InteractiveHigh,
    /// Zenoh `Data` (the default).
    Data,
}

/// The QoS of a publication, stated here so every agent maps it to Zenoh the same way.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Qos {
    /// Retransmission.
    pub reliability: Reliability,
    /// Behaviour on congestion.
    pub congestion: Congestion,
    /// Transport priority.
    pub priority: Priority,
    /// Send immediately, without batching.
    pub express: bool,
}

impl Qos {
    /// Control-rate samples: best effort, drop on congestion, real-time priority, express.
    pub const REAL_TIME: Qos = Qos {
        reliability: Reliability::BestEffort,
        congestion: Congestion::Drop,
        priority: Priority::RealTime,
        express: true,
    };
    /// A live master's refusals: reliable, block, interactive-high priority, express.
    pub const CONTROL: Qos = Qos {
        reliability: Reliability::Reliable,
        congestion: Congestion::Block,
        priority: Priority::InteractiveHigh,
        express: true,
    };
    /// State that is repeated while it holds (status every heartbeat, speed requests every
    /// period, the roster): reliable, but **drop** on congestion (the next one supersedes it; its
    /// sender's control loop never waits on a congested or cut link), interactive-high
    /// priority, express.
    pub const HEARTBEAT: Qos = Qos {
        reliability: Reliability::Reliable,
        congestion: Congestion::Drop,
        priority: Priority::InteractiveHigh,
        express: true,
    };
    /// Group commands: reliable, block, real-time priority (a hold must not queue behind
    /// telemetry), express.
    pub const COMMAND: Qos = Qos {
        reliability: Reliability::Reliable,
        congestion: Congestion::Block,
        priority: Priority::RealTime,
        express: true,
    };
    /// Calibration: reliable, block, data priority, batched.
    pub const CONFIG: Qos = Qos {
        reliability: Reliability::Reliable,
        congestion: Congestion::Block,
        priority: Priority::Data,
        express: false,
    };
}

/// `armada/<cell>/<arm>/<stream>`: one arm's stream.
pub fn arm(cell: &CellName, arm: &ArmId, stream: Stream) -> String {
    format!("{ROOT}/{cell}/{arm}/{stream}")
}

/// `armada/<cell>/_group/<topic>`: the key of one kind of group command (see [`GroupTopic`]).
pub fn group(cell: &CellName, topic: &GroupTopic) -> String {
    let mut k = format!("{ROOT}/{cell}/{GROUP_SEGMENT}/");
    // Writing into a String cannot fail.
    let _ = topic.write_path(&mut k);
    k
}

/// `armada/<cell>/_group/**`: every group command key of a cell (what every agent subscribes
/// to).
pub fn group_wildcard(cell: &CellName) -> String {
    format!("{ROOT}/{cell}/{GROUP_SEGMENT}/**")
}

/// `armada/<cell>/*/<stream>`: one stream of every arm of a cell (e.g. every arm's `alive`
/// token). Never matches a group command key.
pub fn all_arms(cell: &CellName, stream: Stream) -> String {
    format!("{ROOT}/{cell}/*/{stream}")
}

/// `armada/<cell>/<arm>/*`: every stream of one arm.
pub fn arm_streams(cell: &CellName, arm: &ArmId) -> String {
    format!("{ROOT}/{cell}/{arm}/*")
}

/// `armada/<cell>/**`: everything in a cell.
pub fn cell_wildcard(cell: &CellName) -> String {
    format!("{ROOT}/{cell}/**")
}

/// A parsed concrete (wildcard-free) armada key.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum ParsedKey {
    /// `armada/<cell>/<arm>/<stream>`.
    Arm {
        /// The cell.
        cell: CellName,
        /// The arm.
        arm: ArmId,
        /// The stream.
        stream: Stream,
    },
    /// `armada/<cell>/_group/<topic>`: a group command key.
    Group {
        /// The cell.
        cell: CellName,
        /// Which command kind (and for a hold, whose).
        topic: GroupTopic,
    },
}

impl ParsedKey {
    /// The key's cell.
    pub fn cell(&self) -> &CellName {
        match self {
            Self::Arm { cell, .. } | Self::Group { cell, .. } => cell,
        }
    }

    /// The key's arm, if it is a per-arm key.
    pub fn arm(&self) -> Option<&ArmId> {
        match self {
            Self::Arm { arm, .. } => Some(arm),
            Self::Group { .. } => None,
        }
    }

    /// The message kind published on the key; `None` for a liveliness token.
    pub fn message_kind(&self) -> Option<MessageKind> {
        match self {
            Self::Arm { stream, .. } => stream.message_kind(),
            Self::Group { .. } => Some(MessageKind::GroupCommand),
        }
    }

    /// The QoS of publications on the key; `None` for a liveliness token.
    pub fn qos(&self) -> Option<Qos> {
        match self {
            Self::Arm { stream, .. } => stream.qos(),
            Self::Group { .. } => Some(Qos::COMMAND),
        }
    }
}

impl fmt::Display for ParsedKey {
    /// The key expression, as [`arm`] or [`group`] build it.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Arm { cell, arm, stream } => write!(f, "{ROOT}/{cell}/{arm}/{stream}"),
            Self::Group { cell, topic } => {
                write!(f, "{ROOT}/{cell}/{GROUP_SEGMENT}/")?;
                topic.write_path(f)
            }
        }
    }
}

impl FromStr for ParsedKey {
    type Err = ProtocolError;
    fn from_str(s: &str) -> Result<Self, ProtocolError> {
        parse(s)
    }
}

/// Parse a concrete armada key. Anything else — another root, a wrong number of segments, an
/// invalid cell, arm or identity, an unknown stream or group topic, a wildcard — is
/// [`ProtocolError::InvalidKey`].
pub fn parse(key: &str) -> Result<ParsedKey, ProtocolError> {
    let bad = |problem| ProtocolError::InvalidKey {
        key: clip(key, 256),
        problem,
    };
    let segments: Vec<&str> = key.splitn(6, '/').collect();
    let (root, cell, arm, rest) = match segments[..] {
        [root, cell, arm, last] => (root, cell, arm, [last, ""]),
        [root, cell, GROUP_SEGMENT, topic, identity] => {
            (root, cell, GROUP_SEGMENT, [topic, identity])
        }
        _ => {
            let found = key.split('/').count();
            return Err(bad(KeyProblem::SegmentCount { found }));
        }
    };
    if root != ROOT {
        return Err(bad(KeyProblem::Root {
            found: clip(root, 80),
        }));
    }
    if let Some(p) = segment_problem(cell) {
        return Err(bad(KeyProblem::Cell(p)));
    }
    let cell = CellName::new(cell)?;
    if arm == GROUP_SEGMENT {
        let topic = match (rest[0], segments.len()) {
            (START_SEGMENT, 4) => GroupTopic::Start,
            (RESUME_SEGMENT, 4) => GroupTopic::Resume,
            (SHUTDOWN_SEGMENT, 4) => GroupTopic::Shutdown,
            (DISTURB_SEGMENT, 4) => GroupTopic::Disturb,
            (LEAVE_SEGMENT, 4) => GroupTopic::Leave,
            (HOLD_SEGMENT, 5) => {
                if let Some(p) = identity_problem(rest[1]) {
                    return Err(bad(KeyProblem::Identity(p)));
                }
                GroupTopic::Hold {
                    identity: rest[1].to_string(),
                }
            }
            (found, _) => {
                return Err(bad(KeyProblem::GroupTopic {
                    found: clip(found, 80),
                }));
            }
        };
        return Ok(ParsedKey::Group { cell, topic });
    }
    if let Some(p) = segment_problem(arm) {
        return Err(bad(KeyProblem::Arm(p)));
    }
    let arm = ArmId::new(arm)?;
    let last = rest[0];
    let stream = last.parse::<Stream>().map_err(|_| {
        bad(KeyProblem::Stream {
            found: clip(last, 80),
        })
    })?;
    Ok(ParsedKey::Arm { cell, arm, stream })
}
