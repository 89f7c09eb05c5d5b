//! A million hostile packets against a live `armada agent` process.

use std::time::{Duration, Instant};

use armada_agent::Monitor;
use armada_e2e::{Process, serial, workspace_root};
use armada_motion::Cell;
use armada_protocol::{
    ArmId, ArmState, ArmStatus, Message, Pose, PoseSample, PoseSource, Stamp, Stream,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use zenoh::Wait as _;

/// One packet that must not decode: random bytes, a truncated valid frame, or a valid frame
/// with a NaN written into its pose (and a bit flipped somewhere in the body).
fn hostile(rng: &mut ChaCha8Rng, valid: &[Vec<u8>]) -> Vec<u8> {
    match rng.random_range(0..3) {
        0 => (0..rng.random_range(0..300))
            .map(|_| rng.random())
            .collect(),
        1 => {
            let v = &valid[rng.random_range(0..valid.len())];
            v[..rng.random_range(0..v.len())].to_vec()
        }
        _ => {
            let mut b = valid[0].clone();
            let len = b.len();
            b[len - 80..len - 72].copy_from_slice(&f64::NAN.to_le_bytes());
            let at = rng.random_range(7..len);
            b[at] ^= 1 << rng.random_range(0..8);
            b
        }
    }
}

#[test]
fn a_million_hostile_packets_are_counted_and_dropped_by_a_live_agent() {
    let _serial = serial();
    let path = "tests/cells/turn-pair.toml";
    let cell = Cell::load(workspace_root().join(path)).unwrap();
    let hub = Monitor::hub(cell.name.as_str()).unwrap();
    let ep = hub.endpoint().unwrap().to_string();
    // The slave alone (its master never starts): it waits at home, commanding its home pose
    // every period, subscribed to its leader's pose, the group commands, every status and
    // every calibration — the keys the flood goes to.
    let slave = Process::spawn(
        "east",
        &[
            "agent",
            "--cell",
            path,
            "--arm",
            "east",
            "--connect",
            &ep,
            "--start-timeout",
            "600",
        ],
    )
    .unwrap();
    hub.wait_until(Duration::from_secs(60), "the slave is up", |l| {
        l.alive.contains("east") && l.joints("east").len() > 10
    })
    .unwrap();
    let home = cell.arm("east").unwrap().home.clone();

    let pose = Message::PoseSample(PoseSample {
        arm: ArmId::new("m").unwrap(),
        seq: 1,
        stamp: Stamp {
            unix_nanos: armada_agent::unix_nanos(),
            phase_time: 0.0,
        },
        pose: Pose {
            translation: [0.1, 0.2, 0.3],
            quat: [1.0, 0.0, 0.0, 0.0],
        },
        velocity: [0.0; 6],
        source: PoseSource::Planned,
    });
    let status = Message::ArmStatus(ArmStatus {
        arm: ArmId::new("m").unwrap(),
        seq: 1,
        stamp: Stamp {
            unix_nanos: 1,
            phase_time: 0.0,
        },
        state: ArmState::Ready,
    });
    let valid = vec![
        armada_protocol::encode(&pose).unwrap(),
        armada_protocol::encode(&status).unwrap(),
    ];
    // A session of its own with one declared publisher per key (the hub's session would also
    // deliver every packet to its own recording subscriber).
    let flood = armada_agent::ZenohOptions {
        connect: vec![ep.clone()],
        ..Default::default()
    }
    .open()
    .unwrap();
    let cell_name = armada_protocol::CellName::new(cell.name.clone()).unwrap();
    let m = ArmId::new("m").unwrap();
    let publishers: Vec<_> = [
        Stream::PosePlanned,
        Stream::PosePlanned,
        Stream::Status,
        Stream::Calibration,
    ]
    .into_iter()
    .map(|s| {
        flood
            .declare_publisher(armada_protocol::key::arm(&cell_name, &m, s))
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .wait()
            .unwrap()
    })
    .collect();
    std::thread::sleep(Duration::from_millis(500));
    let sent: u64 = 1_000_000;
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let started = Instant::now();
    for i in 0..sent {
        let bytes = hostile(&mut rng, &valid);
        // Every packet really is invalid, so the agent must count each one.
        assert!(
            armada_protocol::decode(&bytes).is_err(),
            "packet {i} decodes"
        );
        publishers[(i % publishers.len() as u64) as usize]
            .put(bytes)
            .wait()
            .unwrap();
        assert!(
            started.elapsed() < Duration::from_secs(600),
            "flood too slow: {i} packets"
        );
    }
    eprintln!("sent {sent} packets in {:?}", started.elapsed());
    std::thread::sleep(Duration::from_secs(2));
    // The arm never moved and never left its waiting state.
    let (worst, states) = hub.with_log(|l| {
        let worst = l
            .joints("east")
            .iter()
            .flat_map(|(_, j)| j.positions.iter().zip(&home).map(|(a, b)| (a - b).abs()))
            .fold(0.0f64, f64::max);
        let states: Vec<String> = l
            .statuses("east")
            .iter()
            .map(|(_, s)| s.name().to_string())
            .collect();
        (worst, states)
    });
    assert!(worst < 1e-4, "the waiting arm moved {worst} rad");
    assert!(
        states.iter().all(|s| s == "idle" || s == "ready"),
        "{states:?}"
    );
    hub.send(armada_protocol::Command::Shutdown).unwrap();
    let (code, out) = slave.finish(Duration::from_secs(30));
    assert_eq!(code, Some(0), "{out}");
    let report: serde_json::Value = serde_json::from_str(out.lines().last().unwrap()).unwrap();
    assert_eq!(report["bad_packets"].as_u64(), Some(sent), "{report}");
}
