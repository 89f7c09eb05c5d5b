//! decode ∘ encode = id, for every message kind.

use armada_protocol::{
    ArmStatus, Calibration, Disturbance, GroupCommand, JointSample, Message, MessageBody,
    PoseSample, Roster, SpeedRequest, Target, TargetRejected, decode, decode_as, decode_header,
    encode, encode_body_into, encode_into, fixtures,
};
use proptest::prelude::*;

use crate::strategies;

/// Encode `body` both ways, decode it both ways, and check every path gives it back.
fn check_round_trip<T>(body: T) -> Result<(), TestCaseError>
where
    T: MessageBody + Clone + PartialEq + std::fmt::Debug,
{
    let msg: Message = body.clone().into();
    let frame = encode(&msg).map_err(|e| TestCaseError::fail(e.to_string()))?;
    prop_assert_eq!(decode_header(&frame).unwrap().kind, T::KIND);
    prop_assert_eq!(decode(&frame).unwrap(), msg);
    prop_assert_eq!(decode_as::<T>(&frame).unwrap(), body.clone());

    let mut buf = vec![0xEE; 3];
    encode_body_into(&body, &mut buf).unwrap();
    prop_assert_eq!(&buf, &frame);
    Ok(())
}

proptest! {
    #[test]
    fn pose_sample(m in strategies::pose_sample()) {
        check_round_trip::<PoseSample>(m)?;
    }

    #[test]
    fn joint_sample(m in strategies::joint_sample()) {
        check_round_trip::<JointSample>(m)?;
    }

    #[test]
    fn arm_status(m in strategies::arm_status()) {
        check_round_trip::<ArmStatus>(m)?;
    }

    #[test]
    fn group_command(m in strategies::group_command()) {
        check_round_trip::<GroupCommand>(m)?;
    }

    #[test]
    fn calibration(m in strategies::calibration()) {
        prop_assert!(m.verify_hash().is_ok());
        check_round_trip::<Calibration>(m)?;
    }

    #[test]
    fn speed_request(m in strategies::speed_request()) {
        check_round_trip::<SpeedRequest>(m)?;
    }

    #[test]
    fn target(m in strategies::target()) {
        check_round_trip::<Target>(m)?;
    }

    #[test]
    fn target_rejected(m in strategies::target_rejected()) {
        check_round_trip::<TargetRejected>(m)?;
    }

    #[test]
    fn roster(m in strategies::roster()) {
        check_round_trip::<Roster>(m)?;
    }

    #[test]
    fn disturbance(m in strategies::disturbance()) {
        check_round_trip::<Disturbance>(m)?;
    }

    /// One buffer reused across messages of every kind and size always holds exactly the last
    /// frame.
    #[test]
    fn encode_into_reuses_one_buffer(msgs in prop::collection::vec(strategies::message(), 1..8)) {
        let mut buf = Vec::new();
        for m in &msgs {
            encode_into(m, &mut buf).unwrap();
            prop_assert_eq!(&buf, &encode(m).unwrap());
            prop_assert_eq!(&decode(&buf).unwrap(), m);
        }
    }

    /// Floats travel bit for bit (signed zeros, subnormals, extremes).
    #[test]
    fn floats_are_bit_exact(m in strategies::pose_sample()) {
        let back: PoseSample = decode_as(&encode(&m.clone().into()).unwrap()).unwrap();
        prop_assert_eq!(back.stamp.phase_time.to_bits(), m.stamp.phase_time.to_bits());
        for (a, b) in back.velocity.iter().zip(&m.velocity) {
            prop_assert_eq!(a.to_bits(), b.to_bits());
        }
        for (a, b) in back.pose.translation.iter().zip(&m.pose.translation) {
            prop_assert_eq!(a.to_bits(), b.to_bits());
        }
    }
}

#[test]
fn every_fixture_round_trips() {
    let all = fixtures::one_of_each();
    assert_eq!(all.len(), armada_protocol::MessageKind::ALL.len());
    for (m, kind) in all.iter().zip(armada_protocol::MessageKind::ALL) {
        assert_eq!(m.kind(), kind);
        assert_eq!(&decode(&encode(m).unwrap()).unwrap(), m);
    }
}

#[test]
fn message_arm_is_the_body_arm() {
    for m in fixtures::one_of_each() {
        match &m {
            Message::GroupCommand(_) => assert_eq!(m.arm(), None),
            _ => assert_eq!(m.arm().map(|a| a.as_str()), Some("master")),
        }
    }
}

/// The sizes `docs/PROTOCOL.md` quotes for the largest messages.
#[test]
fn largest_valid_messages_have_the_documented_sizes() {
    let long = "é".repeat(512); // 1024 bytes
    let arm = armada_protocol::ArmId::new("a".repeat(64)).unwrap();
    let cal = Calibration::new(
        arm.clone(),
        fixtures::pose(),
        fixtures::pose(),
        long.clone(),
        0,
    );
    assert_eq!(encode(&cal.into()).unwrap().len(), 1239);
    let cmd = GroupCommand {
        seq: 1,
        issuer: long.clone(),
        command: armada_protocol::Command::Hold { reason: long },
    };
    assert_eq!(encode(&cmd.into()).unwrap().len(), 2083);
    let js = JointSample {
        arm,
        seq: u64::MAX,
        stamp: fixtures::stamp(),
        positions: vec![1.0; 16],
        velocities: vec![-1.0; 16],
    };
    assert_eq!(encode(&js.into()).unwrap().len(), 55 + 64 + 16 * 16);
}

/// The sizes `docs/PROTOCOL.md` §3 quotes for a target (with and without its velocity) and a
/// disturbance.
#[test]
fn targets_and_disturbances_have_the_documented_sizes() {
    let mut t = fixtures::target();
    let arm = t.arm.as_str().len();
    assert_eq!(encode(&t.clone().into()).unwrap().len(), 136 + arm);
    t.velocity = None;
    assert_eq!(encode(&t.into()).unwrap().len(), 88 + arm);
    let d = fixtures::disturbance();
    assert_eq!(encode(&d.into()).unwrap().len(), 155 + arm);
}

/// The size `docs/PROTOCOL.md` §3 quotes for a target refusal.
#[test]
fn a_target_refusal_has_the_documented_size() {
    let r = fixtures::target_rejected();
    let n = 55 + r.arm.as_str().len() + r.reason.len();
    assert_eq!(encode(&r.into()).unwrap().len(), n);
}
