//! Valid example messages, one per kind, for tests, fuzz seeds and documentation.
//!
//! The values come from the paper's carry scene: a master moving its TCP from
//! (1.700, 0.450, 0.030) m with the tool pointing down (180° about x, quaternion `[0, 1, 0, 0]`).

use crate::ids::ArmId;
use crate::message::{
    ArmState, ArmStatus, Calibration, Command, Disturbance, DisturbanceState, FaultCode,
    GroupCommand, JointSample, Membership, Message, Pose, PoseSample, PoseSource, Roster,
    RosterEntry, SpeedRequest, Stamp, Target, TargetRejected,
};

/// The arm id used by every fixture: `master`.
pub fn arm() -> ArmId {
    ArmId::from_trusted("master")
}

/// A stamp 5 ms into the coordinated phase.
pub fn stamp() -> Stamp {
    Stamp {
        unix_nanos: 1_750_000_000_005_000_000,
        phase_time: 0.005,
    }
}

/// The carry scene's first pose, tool pointing down.
pub fn pose() -> Pose {
    Pose {
        translation: [1.7, 0.45, 0.03],
        quat: [0.0, 1.0, 0.0, 0.0],
    }
}

/// A planned pose sample moving at 0.025 m/s towards point B.
pub fn pose_sample() -> PoseSample {
    PoseSample {
        arm: arm(),
        seq: 1,
        stamp: stamp(),
        pose: pose(),
        velocity: [-0.02, 0.015, 0.01, 0.0, 0.0, 0.0],
        source: PoseSource::Planned,
    }
}

/// A six-joint sample.
pub fn joint_sample() -> JointSample {
    JointSample {
        arm: arm(),
        seq: 1,
        stamp: stamp(),
        positions: vec![0.1, -0.4, 0.6, 0.0, 1.2, -3.5],
        velocities: vec![0.01, 0.0, -0.02, 0.0, 0.005, 0.0],
    }
}

/// A fault report.
pub fn arm_status() -> ArmStatus {
    ArmStatus {
        arm: arm(),
        seq: 7,
        stamp: stamp(),
        state: ArmState::Fault {
            code: FaultCode::JointLimit,
            reason: "joint 3 at 2.95 rad exceeds limit 2.90 rad at t=4.215 s".to_owned(),
        },
    }
}

/// A hold command.
pub fn group_command() -> GroupCommand {
    GroupCommand {
        seq: 3,
        issuer: "launch@cell-host".to_owned(),
        command: Command::Hold {
            reason: "operator pause".to_owned(),
        },
    }
}

/// A calibration with the hash computed.
pub fn calibration() -> Calibration {
    Calibration::new(
        arm(),
        Pose {
            translation: [0.0, 0.4, 0.0],
            quat: [1.0, 0.0, 0.0, 0.0],
        },
        Pose {
            translation: [0.0, 0.0, 0.12],
            quat: [1.0, 0.0, 0.0, 0.0],
        },
        "abb_irb2600_12_165",
        crate::fnv1a64(b"<robot name=\"irb2600\"/>"),
    )
}

/// A request to run at 80 % speed.
pub fn speed_request() -> SpeedRequest {
    SpeedRequest {
        arm: arm(),
        seq: 2,
        factor: 0.8,
    }
}

/// A target 10 cm along x of the carry's first pose, moving at 5 cm/s along x.
pub fn target() -> Target {
    Target {
        arm: arm(),
        seq: 3,
        unix_nanos: 1_750_000_000_005_000_000,
        pose: Pose {
            translation: [1.8, 0.45, 0.03],
            quat: [0.0, 1.0, 0.0, 0.0],
        },
        velocity: Some([0.05, 0.0, 0.0, 0.0, 0.0, 0.0]),
    }
}

/// A push of 12 mm along y that has just crossed the threshold.
pub fn disturbance() -> Disturbance {
    Disturbance {
        arm: arm(),
        seq: 4,
        stamp: stamp(),
        offset: Pose {
            translation: [0.0, 0.012, 0.0],
            quat: [1.0, 0.0, 0.0, 0.0],
        },
        velocity: [0.0, 0.02, 0.0, 0.0, 0.0, 0.0],
        peak: 0.012,
        state: DisturbanceState::Begins,
    }
}

/// The master's word that it refused its second target.
pub fn target_rejected() -> TargetRejected {
    TargetRejected {
        arm: arm(),
        seq: 5,
        stamp: stamp(),
        rejected: 2,
        reason: "target z = 0.812 m outside the workspace [-0.2, 0.6] m".into(),
    }
}

/// The master's roster of an open cell: itself in, `north` catching its grasp, `south`
/// refused.
pub fn roster() -> Roster {
    let entry = |id: &str, membership| RosterEntry {
        arm: ArmId::new(id).unwrap_or_else(|_| arm()),
        membership,
    };
    Roster {
        arm: arm(),
        seq: 6,
        stamp: stamp(),
        start_unix_nanos: 1_750_000_000_000_000_000,
        members: vec![
            RosterEntry {
                arm: arm(),
                membership: Membership::In,
            },
            entry("north", Membership::Joining),
            entry(
                "south",
                Membership::Refused {
                    reason: "its base is 5.0 mm and 0.00° from the master's copy".into(),
                },
            ),
        ],
    }
}

/// One valid message of every kind, in tag order.
pub fn one_of_each() -> Vec<Message> {
    vec![
        pose_sample().into(),
        joint_sample().into(),
        arm_status().into(),
        group_command().into(),
        calibration().into(),
        speed_request().into(),
        target().into(),
        disturbance().into(),
        target_rejected().into(),
        roster().into(),
    ]
}
