//! proptest strategies for valid protocol values: finite floats, unit quaternions, valid names.

use armada_protocol::{
    ArmId, ArmState, ArmStatus, Calibration, CellName, Command, Disturbance, DisturbanceState,
    FaultCode, GroupCommand, JointSample, MAX_JOINTS, Membership, Message, Pose, PoseSample,
    PoseSource, Roster, RosterEntry, SpeedRequest, Stamp, Stream, Target, TargetRejected,
};
use proptest::prelude::*;

/// Any finite f64: normal, subnormal or (signed) zero, over the whole range.
pub fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -10.0f64..10.0,
        1 => prop::num::f64::NORMAL | prop::num::f64::SUBNORMAL | prop::num::f64::ZERO,
    ]
}

/// A segment that satisfies the key-expression rule.
pub fn segment() -> impl Strategy<Value = String> {
    "[A-Za-z0-9-][A-Za-z0-9_-]{0,63}"
}

/// A valid arm id.
pub fn arm_id() -> impl Strategy<Value = ArmId> {
    segment().prop_map(|s| ArmId::new(s).unwrap())
}

/// A valid cell name.
pub fn cell_name() -> impl Strategy<Value = CellName> {
    segment().prop_map(|s| CellName::new(s).unwrap())
}

/// Free text of at most 1024 bytes, any Unicode.
pub fn text() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => any::<String>().prop_filter("at most 1024 bytes", |s| s.len() <= 1024),
        1 => Just("x".repeat(1024)),
        1 => Just(String::new()),
    ]
}

/// A unit quaternion `[w, x, y, z]`, normalised from a random direction.
pub fn unit_quat() -> impl Strategy<Value = [f64; 4]> {
    prop::array::uniform4(-1.0f64..1.0)
        .prop_filter("not too short to normalise", |q| {
            q.iter().map(|c| c * c).sum::<f64>() > 1e-2
        })
        .prop_map(|q| {
            let n = q.iter().map(|c| c * c).sum::<f64>().sqrt();
            q.map(|c| c / n)
        })
}

/// Any valid pose.
pub fn pose() -> impl Strategy<Value = Pose> {
    (prop::array::uniform3(finite()), unit_quat())
        .prop_map(|(translation, quat)| Pose { translation, quat })
}

/// Any valid stamp (phase time negative during the approach).
pub fn stamp() -> impl Strategy<Value = Stamp> {
    (any::<u64>(), finite()).prop_map(|(unix_nanos, phase_time)| Stamp {
        unix_nanos,
        phase_time,
    })
}

/// Any stream.
pub fn stream() -> impl Strategy<Value = Stream> {
    prop::sample::select(Stream::ALL.to_vec())
}

/// Any fault code.
pub fn fault_code() -> impl Strategy<Value = FaultCode> {
    prop::sample::select(FaultCode::ALL.to_vec())
}

/// Any valid pose sample.
pub fn pose_sample() -> impl Strategy<Value = PoseSample> {
    (
        arm_id(),
        any::<u64>(),
        stamp(),
        pose(),
        prop::array::uniform6(finite()),
        prop_oneof![Just(PoseSource::Planned), Just(PoseSource::Measured)],
    )
        .prop_map(|(arm, seq, stamp, pose, velocity, source)| PoseSample {
            arm,
            seq,
            stamp,
            pose,
            velocity,
            source,
        })
}

/// Any valid joint sample (1 to 16 joints).
pub fn joint_sample() -> impl Strategy<Value = JointSample> {
    (1..=MAX_JOINTS)
        .prop_flat_map(|n| {
            (
                arm_id(),
                any::<u64>(),
                stamp(),
                prop::collection::vec(finite(), n),
                prop::collection::vec(finite(), n),
            )
        })
        .prop_map(|(arm, seq, stamp, positions, velocities)| JointSample {
            arm,
            seq,
            stamp,
            positions,
            velocities,
        })
}

/// Any valid arm state.
pub fn arm_state() -> impl Strategy<Value = ArmState> {
    prop_oneof![
        Just(ArmState::Idle),
        Just(ArmState::Ready),
        Just(ArmState::Running),
        text().prop_map(|reason| ArmState::Holding { reason }),
        (fault_code(), text()).prop_map(|(code, reason)| ArmState::Fault { code, reason }),
        Just(ArmState::Finished),
        Just(ArmState::Joining),
        Just(ArmState::Leaving),
        Just(ArmState::Left),
    ]
}

/// Any valid status report.
pub fn arm_status() -> impl Strategy<Value = ArmStatus> {
    (arm_id(), any::<u64>(), stamp(), arm_state()).prop_map(|(arm, seq, stamp, state)| ArmStatus {
        arm,
        seq,
        stamp,
        state,
    })
}

/// Any valid group command.
pub fn group_command() -> impl Strategy<Value = GroupCommand> {
    let command = prop_oneof![
        any::<u64>().prop_map(|at_unix_nanos| Command::Start { at_unix_nanos }),
        text().prop_map(|reason| Command::Hold { reason }),
        Just(Command::Resume),
        Just(Command::Shutdown),
        (arm_id(), prop::array::uniform3(-1.0..1.0f64), 0.01..10.0f64).prop_map(
            |(arm, offset, duration)| Command::Disturb {
                arm,
                offset,
                duration
            }
        ),
        arm_id().prop_map(|arm| Command::Leave { arm }),
    ];
    (any::<u64>(), text(), command).prop_map(|(seq, issuer, command)| GroupCommand {
        seq,
        issuer,
        command,
    })
}

/// Any valid calibration (hash computed by `Calibration::new`).
pub fn calibration() -> impl Strategy<Value = Calibration> {
    (arm_id(), pose(), pose(), text(), any::<u64>()).prop_map(
        |(arm, base, tool, model, model_hash)| Calibration::new(arm, base, tool, model, model_hash),
    )
}

/// Any valid speed factor, in (0, 1], including exactly 1 and the smallest positive value.
pub fn speed_factor() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => (0.0f64..=1.0).prop_filter("positive", |f| *f > 0.0),
        1 => Just(1.0),
        1 => Just(f64::from_bits(1)),
    ]
}

/// Any valid speed request.
pub fn speed_request() -> impl Strategy<Value = SpeedRequest> {
    (arm_id(), any::<u64>(), speed_factor()).prop_map(|(arm, seq, factor)| SpeedRequest {
        arm,
        seq,
        factor,
    })
}

/// Any valid live-master target, with or without a velocity.
pub fn target() -> impl Strategy<Value = Target> {
    (
        arm_id(),
        any::<u64>(),
        any::<u64>(),
        pose(),
        prop::option::of(prop::array::uniform6(finite())),
    )
        .prop_map(|(arm, seq, unix_nanos, pose, velocity)| Target {
            arm,
            seq,
            unix_nanos,
            pose,
            velocity,
        })
}

/// Any valid disturbance report.
pub fn disturbance() -> impl Strategy<Value = Disturbance> {
    let state = prop_oneof![
        Just(DisturbanceState::Small),
        Just(DisturbanceState::Begins),
        Just(DisturbanceState::Lasts),
        Just(DisturbanceState::Ends),
    ];
    (
        arm_id(),
        any::<u64>(),
        stamp(),
        pose(),
        prop::array::uniform6(finite()),
        finite(),
        state,
    )
        .prop_map(
            |(arm, seq, stamp, offset, velocity, peak, state)| Disturbance {
                arm,
                seq,
                stamp,
                offset,
                velocity,
                peak,
                state,
            },
        )
}

/// Any valid target refusal.
pub fn target_rejected() -> impl Strategy<Value = TargetRejected> {
    (arm_id(), any::<u64>(), stamp(), any::<u64>(), "[ -~]{0,80}").prop_map(
        |(arm, seq, stamp, rejected, reason)| TargetRejected {
            arm,
            seq,
            stamp,
            rejected,
            reason,
        },
    )
}

/// Any membership of a roster entry.
pub fn membership() -> impl Strategy<Value = Membership> {
    prop_oneof![
        Just(Membership::Absent),
        Just(Membership::Joining),
        Just(Membership::In),
        Just(Membership::Leaving),
        Just(Membership::Left),
        text().prop_map(|reason| Membership::Refused { reason }),
    ]
}

/// Any valid roster.
pub fn roster() -> impl Strategy<Value = Roster> {
    let entry =
        (arm_id(), membership()).prop_map(|(arm, membership)| RosterEntry { arm, membership });
    (
        arm_id(),
        any::<u64>(),
        stamp(),
        any::<u64>(),
        prop::collection::vec(entry, 0..8),
    )
        .prop_map(|(arm, seq, stamp, start_unix_nanos, members)| Roster {
            arm,
            seq,
            stamp,
            start_unix_nanos,
            members,
        })
}

/// Any valid message of any kind.
pub fn message() -> impl Strategy<Value = Message> {
    prop_oneof![
        pose_sample().prop_map(Message::from),
        joint_sample().prop_map(Message::from),
        arm_status().prop_map(Message::from),
        group_command().prop_map(Message::from),
        calibration().prop_map(Message::from),
        speed_request().prop_map(Message::from),
        target().prop_map(Message::from),
        disturbance().prop_map(Message::from),
        target_rejected().prop_map(Message::from),
        roster().prop_map(Message::from),
    ]
}
