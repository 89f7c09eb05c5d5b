//! One test (at least) per error class: every malformed input maps to its own variant.

use armada_protocol::{
    ArmId, ArmState, ArmStatus, Calibration, Command, GroupCommand, HEADER_LEN, JointSample,
    MAX_FRAME, MAX_JOINTS, MAX_TEXT_BYTES, Message, MessageKind, PoseSample, ProtocolError,
    SUPPORTED_VERSIONS, SegmentProblem, SpeedRequest, decode, decode_as, decode_header, encode,
    fixtures,
};
use serde::Serialize;

use crate::support::{POSE_SAMPLE_F64_FIELDS, patch_f64, raw_frame};

fn frames() -> Vec<(MessageKind, Vec<u8>)> {
    fixtures::one_of_each()
        .iter()
        .map(|m| (m.kind(), encode(m).unwrap()))
        .collect()
}

fn pose_frame() -> Vec<u8> {
    encode(&fixtures::pose_sample().into()).unwrap()
}

// ---- truncated -------------------------------------------------------------------------

#[test]
fn every_proper_prefix_of_every_kind_is_truncated() {
    for (kind, frame) in frames() {
        for len in 0..frame.len() {
            match decode(&frame[..len]) {
                Err(ProtocolError::Truncated { needed, got }) => {
                    assert_eq!(got, len, "{kind} prefix {len}");
                    assert!(needed > got, "{kind} prefix {len}: needed {needed}");
                    assert!(
                        needed <= frame.len(),
                        "{kind} prefix {len}: needed {needed}"
                    );
                }
                other => panic!("{kind} prefix of {len} bytes: {other:?}"),
            }
        }
        assert!(decode(&frame).is_ok());
    }
}

#[test]
fn a_short_header_needs_the_whole_header() {
    assert_eq!(
        decode(b"ARMD\x01"),
        Err(ProtocolError::Truncated {
            needed: HEADER_LEN,
            got: 5
        })
    );
    assert_eq!(
        decode(&[]),
        Err(ProtocolError::Truncated {
            needed: HEADER_LEN,
            got: 0
        })
    );
}

// ---- header ----------------------------------------------------------------------------

#[test]
fn bad_magic_reports_the_bytes_found() {
    let mut frame = pose_frame();
    frame[..4].copy_from_slice(b"ARMX");
    assert_eq!(
        decode(&frame),
        Err(ProtocolError::BadMagic { found: *b"ARMX" })
    );
    // Checked as soon as four bytes are there.
    assert_eq!(
        decode(b"\0\0\0\0"),
        Err(ProtocolError::BadMagic { found: [0; 4] })
    );
}

#[test]
fn versions_0_and_2_are_unsupported_and_the_error_says_what_is() {
    for version in [0u16, 2, u16::MAX] {
        let mut frame = pose_frame();
        frame[4..6].copy_from_slice(&version.to_le_bytes());
        let err = decode(&frame).unwrap_err();
        assert_eq!(
            err,
            ProtocolError::UnsupportedVersion {
                found: version,
                supported: SUPPORTED_VERSIONS
            }
        );
        assert_eq!(
            err.to_string(),
            format!("unsupported protocol version {version}; this build supports version(s) [1]")
        );
    }
    assert_eq!(SUPPORTED_VERSIONS, &[1]);
}

#[test]
fn unknown_kinds_are_rejected() {
    for tag in [0u8, 11, 0x80, 0xFF] {
        let mut frame = pose_frame();
        frame[6] = tag;
        assert_eq!(
            decode(&frame),
            Err(ProtocolError::UnknownKind { found: tag })
        );
        assert_eq!(
            decode_header(&frame),
            Err(ProtocolError::UnknownKind { found: tag })
        );
    }
}

#[test]
fn decode_as_rejects_another_kind() {
    let frame = encode(&fixtures::speed_request().into()).unwrap();
    assert_eq!(
        decode_as::<PoseSample>(&frame),
        Err(ProtocolError::UnexpectedKind {
            expected: MessageKind::PoseSample,
            found: MessageKind::SpeedRequest
        })
    );
    assert!(decode_as::<SpeedRequest>(&frame).is_ok());
}

#[test]
fn a_kind_byte_that_names_another_valid_kind_is_a_payload_or_truncation_error() {
    // A pose sample's payload read as a joint sample: the bytes do not fit.
    let mut frame = pose_frame();
    frame[6] = MessageKind::JointSample.tag();
    assert!(matches!(
        decode(&frame),
        Err(ProtocolError::Truncated { .. } | ProtocolError::Payload { .. })
    ));
}

// ---- oversize --------------------------------------------------------------------------

#[test]
fn oversize_input_is_rejected_before_decoding() {
    let mut frame = pose_frame();
    frame.resize(MAX_FRAME + 1, 0);
    assert_eq!(
        decode(&frame),
        Err(ProtocolError::Oversize {
            len: MAX_FRAME + 1,
            max: MAX_FRAME
        })
    );
    // Even with garbage in the header: the length is checked first.
    let garbage = vec![0xFFu8; MAX_FRAME + 100];
    assert_eq!(
        decode(&garbage),
        Err(ProtocolError::Oversize {
            len: MAX_FRAME + 100,
            max: MAX_FRAME
        })
    );
    // Exactly MAX_FRAME is not oversize (here: trailing bytes).
    frame.truncate(MAX_FRAME);
    assert!(matches!(
        decode(&frame),
        Err(ProtocolError::TrailingBytes { .. })
    ));
}

// ---- trailing bytes --------------------------------------------------------------------

#[test]
fn trailing_bytes_are_rejected_for_every_kind() {
    for (kind, mut frame) in frames() {
        frame.push(0);
        assert_eq!(
            decode(&frame),
            Err(ProtocolError::TrailingBytes { kind, extra: 1 })
        );
        frame.extend([1, 2, 3]);
        assert_eq!(
            decode(&frame),
            Err(ProtocolError::TrailingBytes { kind, extra: 4 })
        );
    }
}

// ---- malformed payload -----------------------------------------------------------------

#[test]
fn an_unknown_enum_variant_is_a_payload_error() {
    let mut frame = pose_frame();
    // `source` is the last field: a u32 variant index.
    let at = frame.len() - 4;
    frame[at..].copy_from_slice(&9u32.to_le_bytes());
    match decode(&frame) {
        Err(ProtocolError::Payload { kind, detail }) => {
            assert_eq!(kind, MessageKind::PoseSample);
            assert!(!detail.is_empty());
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn invalid_utf8_in_a_string_is_a_payload_error() {
    let mut frame = pose_frame();
    frame[15] = 0xFF; // first byte of the arm id
    assert!(matches!(
        decode(&frame),
        Err(ProtocolError::Payload {
            kind: MessageKind::PoseSample,
            ..
        })
    ));
}

#[test]
fn a_huge_length_prefix_does_not_allocate_and_is_an_error() {
    let mut frame = pose_frame();
    frame[7..15].copy_from_slice(&u64::MAX.to_le_bytes()); // arm id length
    assert!(matches!(
        decode(&frame),
        Err(ProtocolError::Payload { .. } | ProtocolError::Truncated { .. })
    ));
    let mut frame = encode(&fixtures::joint_sample().into()).unwrap();
    // positions length, after header(7) + arm(8 + 6) + seq(8) + stamp(16).
    frame[45..53].copy_from_slice(&(1u64 << 60).to_le_bytes());
    assert!(matches!(
        decode(&frame),
        Err(ProtocolError::Payload { .. } | ProtocolError::Truncated { .. })
    ));
}

// ---- non-finite ------------------------------------------------------------------------

#[test]
fn nan_and_infinities_in_each_pose_sample_float_are_named_on_decode() {
    for (field, offset) in POSE_SAMPLE_F64_FIELDS {
        for bad in [f64::NAN, -f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut frame = pose_frame();
            patch_f64(&mut frame, offset, bad);
            assert_eq!(
                decode(&frame),
                Err(ProtocolError::NonFinite { field }),
                "{field} = {bad}"
            );
        }
    }
}

/// Set the pose sample's float named `field` (as in the error) to `v`.
fn set_pose_field(m: &mut PoseSample, field: &str, v: f64) {
    let (name, index) = field
        .trim_end_matches(']')
        .split_once('[')
        .unwrap_or((field, "0"));
    let i: usize = index.parse().unwrap();
    match name {
        "stamp.phase_time" => m.stamp.phase_time = v,
        "pose.translation" => m.pose.translation[i] = v,
        "pose.quat" => m.pose.quat[i] = v,
        "velocity" => m.velocity[i] = v,
        other => panic!("unknown field {other}"),
    }
}

#[test]
fn nan_and_infinities_in_each_pose_sample_float_are_named_on_encode() {
    for (field, _) in POSE_SAMPLE_F64_FIELDS {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut m = fixtures::pose_sample();
            set_pose_field(&mut m, field, bad);
            assert_eq!(
                encode(&m.into()),
                Err(ProtocolError::NonFinite { field }),
                "{field} = {bad}"
            );
        }
    }
}

#[test]
fn non_finite_floats_of_the_other_kinds_are_named() {
    let mut js = fixtures::joint_sample();
    js.positions[5] = f64::NAN;
    assert_eq!(
        decode(&raw_frame(MessageKind::JointSample, &js)),
        Err(ProtocolError::NonFinite {
            field: "positions[5]"
        })
    );
    let mut js = fixtures::joint_sample();
    js.velocities[0] = f64::INFINITY;
    assert_eq!(
        encode(&js.into()),
        Err(ProtocolError::NonFinite {
            field: "velocities[0]"
        })
    );
    let mut st = fixtures::arm_status();
    st.stamp.phase_time = f64::NEG_INFINITY;
    assert_eq!(
        decode(&raw_frame(MessageKind::ArmStatus, &st)),
        Err(ProtocolError::NonFinite {
            field: "stamp.phase_time"
        })
    );
    let mut cal = fixtures::calibration();
    cal.tool.translation[2] = f64::NAN;
    cal.rehash();
    assert_eq!(
        decode(&raw_frame(MessageKind::Calibration, &cal)),
        Err(ProtocolError::NonFinite {
            field: "tool.translation[2]"
        })
    );
    let mut sr = fixtures::speed_request();
    sr.factor = f64::NAN;
    assert_eq!(
        decode(&raw_frame(MessageKind::SpeedRequest, &sr)),
        Err(ProtocolError::NonFinite { field: "factor" })
    );
}

// ---- non-unit quaternion ---------------------------------------------------------------

#[test]
fn a_non_unit_quaternion_reports_its_norm() {
    // Fixture quaternion is [0, 1, 0, 0]; w = 0.5 makes the norm sqrt(1.25).
    let mut frame = pose_frame();
    patch_f64(&mut frame, 69, 0.5);
    match decode(&frame) {
        Err(ProtocolError::NonUnitQuaternion { field, norm }) => {
            assert_eq!(field, "pose.quat");
            assert!((norm - 1.25f64.sqrt()).abs() < 1e-12, "{norm}");
        }
        other => panic!("{other:?}"),
    }
    let mut m = fixtures::pose_sample();
    m.pose.quat = [0.0; 4];
    assert_eq!(
        encode(&m.into()),
        Err(ProtocolError::NonUnitQuaternion {
            field: "pose.quat",
            norm: 0.0
        })
    );
}

#[test]
fn quaternion_tolerance_is_1e_minus_6() {
    let mut m = fixtures::pose_sample();
    m.pose.quat = [0.0, 1.0 + 0.5e-6, 0.0, 0.0];
    assert!(encode(&m.clone().into()).is_ok());
    m.pose.quat = [0.0, 1.0 - 2e-6, 0.0, 0.0];
    assert!(matches!(
        encode(&m.into()),
        Err(ProtocolError::NonUnitQuaternion { .. })
    ));
}

#[test]
fn calibration_quaternions_are_checked_and_named() {
    let mut cal = fixtures::calibration();
    cal.base.quat = [0.9, 0.0, 0.0, 0.0];
    cal.rehash();
    assert!(matches!(
        decode(&raw_frame(MessageKind::Calibration, &cal)),
        Err(ProtocolError::NonUnitQuaternion {
            field: "base.quat",
            ..
        })
    ));
    let mut cal = fixtures::calibration();
    cal.tool.quat = [2.0, 0.0, 0.0, 0.0];
    cal.rehash();
    assert!(matches!(
        encode(&cal.into()),
        Err(ProtocolError::NonUnitQuaternion {
            field: "tool.quat",
            ..
        })
    ));
}

// ---- calibration hash ------------------------------------------------------------------

#[test]
fn a_calibration_with_a_wrong_hash_is_rejected_on_decode() {
    let mut frame = encode(&fixtures::calibration().into()).unwrap();
    let good = fixtures::calibration().hash;
    // The hash is the last field.
    let at = frame.len() - 8;
    frame[at..].copy_from_slice(&(good ^ 1).to_le_bytes());
    assert_eq!(
        decode(&frame),
        Err(ProtocolError::BadCalibrationHash {
            expected: good,
            found: good ^ 1
        })
    );
}

#[test]
fn a_field_changed_after_construction_breaks_the_hash_until_rehashed() {
    let mut cal = fixtures::calibration();
    cal.base.translation[0] += 0.001;
    assert!(matches!(
        cal.verify_hash(),
        Err(ProtocolError::BadCalibrationHash { .. })
    ));
    assert!(matches!(
        encode(&cal.clone().into()),
        Err(ProtocolError::BadCalibrationHash { .. })
    ));
    // A decoder sees the same on a frame made without validation.
    assert!(matches!(
        decode(&raw_frame(MessageKind::Calibration, &cal)),
        Err(ProtocolError::BadCalibrationHash { .. })
    ));
    cal.rehash();
    assert!(cal.verify_hash().is_ok());
    assert!(encode(&cal.into()).is_ok());
}

#[test]
fn the_hash_covers_every_other_field() {
    let base = fixtures::calibration();
    let changes: [fn(&mut Calibration); 6] = [
        |c| c.arm = ArmId::new("other").unwrap(),
        |c| c.base.quat = [0.0, 0.0, 0.0, 1.0],
        |c| c.tool.translation[2] = -c.tool.translation[2],
        |c| c.model.push('x'),
        |c| c.model_hash ^= 1 << 63,
        |c| c.base.translation[1] = 0.0, // was 0.4
    ];
    for change in changes {
        let mut c = base.clone();
        change(&mut c);
        assert_ne!(c.compute_hash(), base.hash, "{c:?}");
    }
}

// ---- segments --------------------------------------------------------------------------

#[test]
fn an_invalid_arm_id_in_a_frame_is_an_invalid_segment() {
    // The arm id `master` is at bytes 15..21 of every fixture frame but the group command.
    for (kind, frame) in frames() {
        if kind == MessageKind::GroupCommand {
            continue;
        }
        let mut reserved = frame.clone();
        reserved[15] = b'_';
        assert_eq!(
            decode(&reserved),
            Err(ProtocolError::InvalidSegment {
                field: "arm",
                value: "_aster".into(),
                problem: SegmentProblem::Reserved
            }),
            "{kind}"
        );
        let mut slash = frame.clone();
        slash[17] = b'/';
        assert_eq!(
            decode(&slash),
            Err(ProtocolError::InvalidSegment {
                field: "arm",
                value: "ma/ter".into(),
                problem: SegmentProblem::InvalidChar { ch: '/', index: 2 }
            }),
            "{kind}"
        );
    }
}

#[test]
fn an_empty_or_long_arm_id_in_a_frame_is_an_invalid_segment() {
    #[derive(Serialize)]
    struct LooseSpeed {
        arm: String,
        seq: u64,
        factor: f64,
    }
    let frame = |arm: String| {
        raw_frame(
            MessageKind::SpeedRequest,
            &LooseSpeed {
                arm,
                seq: 1,
                factor: 0.5,
            },
        )
    };
    assert!(matches!(
        decode(&frame(String::new())),
        Err(ProtocolError::InvalidSegment {
            problem: SegmentProblem::Empty,
            ..
        })
    ));
    assert!(matches!(
        decode(&frame("a".repeat(65))),
        Err(ProtocolError::InvalidSegment {
            problem: SegmentProblem::TooLong { len: 65 },
            ..
        })
    ));
    assert!(decode(&frame("a".repeat(64))).is_ok());
}

#[test]
fn names_are_validated_on_construction_and_on_serde_deserialize() {
    for bad in ["", "_group", "a b", "a/b", "*", "**", "é", &"x".repeat(65)] {
        assert!(ArmId::new(bad).is_err(), "{bad:?}");
        assert!(armada_protocol::CellName::try_from(bad).is_err(), "{bad:?}");
        let json = serde_json::to_string(bad).unwrap();
        assert!(serde_json::from_str::<ArmId>(&json).is_err(), "{bad:?}");
        assert!(
            serde_json::from_str::<armada_protocol::CellName>(&json).is_err(),
            "{bad:?}"
        );
    }
    let arm: ArmId = serde_json::from_str("\"left-2_b\"").unwrap();
    assert_eq!(arm, "left-2_b");
    assert_eq!(serde_json::to_string(&arm).unwrap(), "\"left-2_b\"");
    let err = serde_json::from_str::<ArmId>("\"_x\"")
        .unwrap_err()
        .to_string();
    assert!(err.contains("reserved"), "{err}");
}

// ---- free text -------------------------------------------------------------------------

#[test]
fn free_text_over_1024_bytes_is_rejected_and_1024_is_accepted() {
    let ok = "r".repeat(MAX_TEXT_BYTES);
    let long = "r".repeat(MAX_TEXT_BYTES + 1);
    let status = |reason: &str| {
        Message::from(ArmStatus {
            state: ArmState::Holding {
                reason: reason.into(),
            },
            ..fixtures::arm_status()
        })
    };
    assert!(encode(&status(&ok)).is_ok());
    let too_long = ProtocolError::TextTooLong {
        field: "state.reason",
        len: MAX_TEXT_BYTES + 1,
        max: MAX_TEXT_BYTES,
    };
    assert_eq!(encode(&status(&long)), Err(too_long.clone()));
    let Message::ArmStatus(st) = status(&long) else {
        unreachable!()
    };
    assert_eq!(
        decode(&raw_frame(MessageKind::ArmStatus, &st)),
        Err(too_long)
    );

    let cmd = GroupCommand {
        issuer: long.clone(),
        ..fixtures::group_command()
    };
    assert!(matches!(
        decode(&raw_frame(MessageKind::GroupCommand, &cmd)),
        Err(ProtocolError::TextTooLong {
            field: "issuer",
            ..
        })
    ));
    let cmd = GroupCommand {
        command: Command::Hold {
            reason: long.clone(),
        },
        ..fixtures::group_command()
    };
    assert!(matches!(
        encode(&cmd.into()),
        Err(ProtocolError::TextTooLong {
            field: "command.reason",
            ..
        })
    ));
    let mut cal = fixtures::calibration();
    cal.model = long;
    cal.rehash();
    assert!(matches!(
        encode(&cal.into()),
        Err(ProtocolError::TextTooLong { field: "model", .. })
    ));
}

// ---- joints ----------------------------------------------------------------------------

#[test]
fn joint_vectors_of_different_length_are_a_length_mismatch() {
    let mut js = fixtures::joint_sample();
    js.velocities.pop();
    let want = ProtocolError::LengthMismatch {
        positions: 6,
        velocities: 5,
    };
    assert_eq!(
        decode(&raw_frame(MessageKind::JointSample, &js)),
        Err(want.clone())
    );
    assert_eq!(encode(&js.into()), Err(want));
}

#[test]
fn zero_or_more_than_16_joints_is_a_joint_count_error() {
    for n in [0, MAX_JOINTS + 1, 100] {
        let js = JointSample {
            positions: vec![0.0; n],
            velocities: vec![0.0; n],
            ..fixtures::joint_sample()
        };
        let want = ProtocolError::JointCount {
            len: n,
            max: MAX_JOINTS,
        };
        assert_eq!(
            decode(&raw_frame(MessageKind::JointSample, &js)),
            Err(want.clone())
        );
        assert_eq!(encode(&js.into()), Err(want));
    }
    let js = JointSample {
        positions: vec![0.0; MAX_JOINTS],
        velocities: vec![0.0; MAX_JOINTS],
        ..fixtures::joint_sample()
    };
    assert!(encode(&js.into()).is_ok());
}

// ---- speed factor ----------------------------------------------------------------------

#[test]
fn speed_factor_must_be_in_zero_one() {
    for factor in [0.0, -0.0, -0.5, 1.0 + f64::EPSILON, 2.0, f64::MAX] {
        let sr = SpeedRequest {
            factor,
            ..fixtures::speed_request()
        };
        let want = ProtocolError::SpeedFactorOutOfRange { factor };
        assert_eq!(
            decode(&raw_frame(MessageKind::SpeedRequest, &sr)),
            Err(want.clone())
        );
        assert_eq!(encode(&sr.into()), Err(want));
    }
    for factor in [1.0, 0.5, f64::MIN_POSITIVE, f64::from_bits(1)] {
        let sr = SpeedRequest {
            factor,
            ..fixtures::speed_request()
        };
        assert!(encode(&sr.into()).is_ok(), "{factor}");
    }
    let sr = SpeedRequest {
        factor: f64::INFINITY,
        ..fixtures::speed_request()
    };
    assert_eq!(
        encode(&sr.into()),
        Err(ProtocolError::NonFinite { field: "factor" })
    );
}

// ---- messages ----------------------------------------------------------------------------

#[test]
fn every_error_has_a_message() {
    let errors = [
        decode(&[]).unwrap_err(),
        decode(b"XXXXXXXX").unwrap_err(),
        decode(&vec![0; MAX_FRAME + 1]).unwrap_err(),
        ArmId::new("_x").unwrap_err(),
        "nope".parse::<armada_protocol::Stream>().unwrap_err(),
        armada_protocol::key::parse("armada/c").unwrap_err(),
    ];
    for e in errors {
        assert!(!e.to_string().is_empty(), "{e:?}");
    }
}

#[test]
fn disturbance_must_be_finite_and_last() {
    use armada_protocol::{ArmId, Command, GroupCommand, Message, ProtocolError, encode};
    let cmd = |offset: [f64; 3], duration: f64| {
        Message::GroupCommand(GroupCommand {
            seq: 1,
            issuer: "test".into(),
            command: Command::Disturb {
                arm: ArmId::new("r1").unwrap(),
                offset,
                duration,
            },
        })
    };
    assert!(encode(&cmd([0.01, 0.0, 0.0], 1.0)).is_ok());
    assert!(matches!(
        encode(&cmd([f64::NAN, 0.0, 0.0], 1.0)),
        Err(ProtocolError::NonFinite {
            field: "command.offset[0]"
        })
    ));
    assert!(matches!(
        encode(&cmd([0.0; 3], 0.0)),
        Err(ProtocolError::DurationNotPositive { .. })
    ));
}
