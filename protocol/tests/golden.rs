//! The wire format pinned byte for byte, as documented in `docs/PROTOCOL.md`. A failure here
//! means the format changed: that needs a new protocol version, not a new expected value.

use armada_protocol::{
    ArmState, ArmStatus, Calibration, Command, FaultCode, GroupCommand, Message, encode, fixtures,
};

use crate::support::{POSE_SAMPLE_F64_FIELDS, POSE_SAMPLE_FRAME_LEN};

fn f64s(bytes: &[u8]) -> Vec<f64> {
    bytes
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

fn u64_at(frame: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(frame[at..at + 8].try_into().unwrap())
}

fn u32_at(frame: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(frame[at..at + 4].try_into().unwrap())
}

#[test]
fn pose_sample_layout() {
    let m = fixtures::pose_sample();
    let f = encode(&m.clone().into()).unwrap();
    assert_eq!(f.len(), POSE_SAMPLE_FRAME_LEN);
    assert_eq!(&f[0..7], b"ARMD\x01\x00\x01");
    assert_eq!(u64_at(&f, 7), 6); // arm id length
    assert_eq!(&f[15..21], b"master");
    assert_eq!(u64_at(&f, 21), m.seq);
    assert_eq!(u64_at(&f, 29), m.stamp.unix_nanos);
    assert_eq!(f64s(&f[37..45]), [m.stamp.phase_time]);
    assert_eq!(f64s(&f[45..69]), m.pose.translation);
    assert_eq!(f64s(&f[69..101]), m.pose.quat);
    assert_eq!(f64s(&f[101..149]), m.velocity);
    assert_eq!(u32_at(&f, 149), 0); // PoseSource::Planned
    assert_eq!(POSE_SAMPLE_F64_FIELDS[0], ("stamp.phase_time", 37));

    let measured = armada_protocol::PoseSample {
        source: armada_protocol::PoseSource::Measured,
        ..m
    };
    assert_eq!(u32_at(&encode(&measured.into()).unwrap(), 149), 1);
}

#[test]
fn joint_sample_layout() {
    let m = fixtures::joint_sample();
    let f = encode(&m.clone().into()).unwrap();
    assert_eq!(f[6], 2);
    assert_eq!(u64_at(&f, 45), 6); // positions length
    assert_eq!(f64s(&f[53..101]), m.positions);
    assert_eq!(u64_at(&f, 101), 6); // velocities length
    assert_eq!(f64s(&f[109..157]), m.velocities);
    assert_eq!(f.len(), 157);
}

/// Fault codes travel as their declaration index (u32), after the state's own variant index.
#[test]
fn fault_code_wire_indices_are_stable() {
    for (i, code) in FaultCode::ALL.into_iter().enumerate() {
        let st = ArmStatus {
            state: ArmState::Fault {
                code,
                reason: String::new(),
            },
            ..fixtures::arm_status()
        };
        let f = encode(&st.into()).unwrap();
        // header 7 + arm 14 + seq 8 + stamp 16 = 45: state variant, then code.
        assert_eq!(u32_at(&f, 45), 4, "Fault is ArmState variant 4");
        assert_eq!(u32_at(&f, 49), i as u32, "{code}");
    }
    assert_eq!(FaultCode::ALL[0], FaultCode::IkFailure);
    assert_eq!(FaultCode::ALL[11], FaultCode::Internal);
    assert_eq!(FaultCode::ALL[12], FaultCode::HostStall);
}

#[test]
fn state_and_command_variant_indices_are_stable() {
    let states = [
        ArmState::Idle,
        ArmState::Ready,
        ArmState::Running,
        ArmState::Holding {
            reason: String::new(),
        },
    ];
    for (i, state) in states.into_iter().enumerate() {
        let f = encode(
            &ArmStatus {
                state,
                ..fixtures::arm_status()
            }
            .into(),
        )
        .unwrap();
        assert_eq!(u32_at(&f, 45), i as u32);
    }
    let commands = [
        Command::Start { at_unix_nanos: 5 },
        Command::Hold {
            reason: String::new(),
        },
        Command::Resume,
        Command::Shutdown,
    ];
    for (i, command) in commands.into_iter().enumerate() {
        let cmd = GroupCommand {
            seq: 1,
            issuer: "op".into(),
            command,
        };
        let f = encode(&Message::from(cmd)).unwrap();
        // header 7 + seq 8 + issuer (8 + 2) = 25.
        assert_eq!(u32_at(&f, 25), i as u32);
    }
}

#[test]
fn calibration_hash_is_stable_and_last() {
    let cal = fixtures::calibration();
    assert_eq!(cal.hash, cal.compute_hash());
    assert_eq!(cal.hash, CALIBRATION_FIXTURE_HASH, "{:#018x}", cal.hash);
    let f = encode(&cal.clone().into()).unwrap();
    assert_eq!(u64_at(&f, f.len() - 8), cal.hash);
    assert_eq!(u64_at(&f, f.len() - 16), cal.model_hash);
    assert_eq!(
        Calibration::new(cal.arm, cal.base, cal.tool, cal.model, cal.model_hash).hash,
        CALIBRATION_FIXTURE_HASH
    );
}

/// FNV-1a 64 of the canonical bytes of `fixtures::calibration()`, computed independently of
/// this crate (a Python script following `docs/PROTOCOL.md`).
const CALIBRATION_FIXTURE_HASH: u64 = 0xc790_3d86_e7ec_e89d;

/// The committed fuzz seeds (`examples/write_fuzz_seeds.rs`) are today's encoding of the
/// fixtures: a format change without regenerating them fails here.
#[test]
fn fuzz_seeds_are_current() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus/decode");
    for msg in fixtures::one_of_each() {
        let path = dir.join(format!("{}.bin", msg.kind().as_str().to_lowercase()));
        let seed = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(
            seed,
            encode(&msg).unwrap(),
            "{} is stale: run `cargo run -p armada-protocol --example write_fuzz_seeds`",
            path.display()
        );
    }
}
