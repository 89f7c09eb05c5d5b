//! Integration tests of armada-agent: agents as threads of this process, on loopback.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use armada_agent::{AgentConfig, Monitor, Outcome, run};
use armada_protocol::{Command, Stream};
use rand::{Rng, SeedableRng};

mod egm;
mod security;
mod streaming;

fn cell_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/cells")
        .join(name)
}

#[test]
fn hostile_packets_are_counted_and_dropped_while_the_group_runs() {
    // The turn-pair cell with a relaxed stale-data deadline: every agent here shares this
    // process (and its Zenoh runtime) with the flood, in a debug build on two cores.
    let text = std::fs::read_to_string(cell_path("turn-pair.toml"))
        .unwrap()
        .replace("time_scaling = true", "time_scaling = true\ndeadline = 40")
        .replace(
            "../../agents/robots",
            PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("../robots")
                .to_str()
                .unwrap(),
        );
    let dir = std::env::temp_dir().join(format!("armada-agent-hostile-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("turn-pair.toml");
    std::fs::write(&path, text).unwrap();
    let hub = Monitor::hub("turn-pair").unwrap();
    let ep = hub.endpoint().unwrap().to_string();
    let stop = std::sync::Arc::new(AtomicBool::new(false));
    let agents: Vec<_> = ["m", "east"]
        .into_iter()
        .map(|arm| {
            let mut cfg = AgentConfig::new(&path, arm);
            cfg.zenoh.connect = vec![ep.clone()];
            cfg.until = Some(1.5);
            cfg.linger = Duration::from_secs(5);
            let stop = stop.clone();
            std::thread::spawn(move || run(&cfg, &stop).unwrap())
        })
        .collect();
    hub.wait_until(Duration::from_secs(60), "running", |l| {
        ["m", "east"]
            .iter()
            .all(|a| l.status(a).is_some_and(|(_, s)| s.name() == "running"))
    })
    .unwrap();
    // Random and mutated packets on the key the slave follows, while it follows it.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let valid = hub.with_log(|l| {
        let (_, p) = l
            .poses("m", armada_protocol::PoseSource::Planned)
            .pop()
            .unwrap();
        armada_protocol::encode(&armada_protocol::Message::PoseSample(p)).unwrap()
    });
    // Paced: every agent here shares this process's Zenoh runtime with the flood (separate
    // processes in production), so an unpaced flood would starve them all.
    let sent = 2_000;
    let t_send = std::time::Instant::now();
    for i in 0..sent {
        let bytes: Vec<u8> = if i % 2 == 0 {
            (0..rng.random_range(0..300))
                .map(|_| rng.random())
                .collect()
        } else {
            let mut b = valid.clone();
            let at = rng.random_range(7..b.len());
            b[at] ^= 1 << rng.random_range(0..8);
            // Keep it invalid: a truncated frame, or (when the flipped bit still decodes, as
            // a flip in a float's low bits does) one trailing byte. A valid sample with a
            // wrong pose is not what this test sends: the slave would follow it.
            if rng.random_bool(0.5) {
                b.truncate(at);
            } else if armada_protocol::decode(&b).is_ok() {
                b.push(0);
            }
            assert!(
                armada_protocol::decode(&b).is_err(),
                "packet {i} would decode"
            );
            b
        };
        hub.send_raw("m", Stream::PosePlanned, &bytes).unwrap();
        if i % 10 == 9 {
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    eprintln!("sent {sent} packets in {:?}", t_send.elapsed());
    let t0 = std::time::Instant::now();
    hub.wait_until(Duration::from_secs(60), "finished", |l| {
        ["m", "east"]
            .iter()
            .all(|a| l.status(a).is_some_and(|(_, s)| s.name() == "finished"))
    })
    .unwrap_or_else(|e| {
        let st = hub.with_log(|l| format!("{:?} {:?}", l.status("m"), l.status("east")));
        panic!("{e} after sending for {:?}: {st}", t0.elapsed())
    });
    hub.send(Command::Shutdown).unwrap();
    let reports: Vec<_> = agents.into_iter().map(|h| h.join().unwrap()).collect();
    for r in &reports {
        assert_eq!(r.outcome, Outcome::Finished, "{r:?}");
    }
    let east = &reports[1];
    assert!(east.bad_packets > 0, "{east:?}");
    assert!(east.bad_packets <= sent as u64);
    assert!(east.leader_sample_lead_us.is_some());
}

#[test]
fn arms_are_linked_with_their_leader_the_master_and_the_arms_they_check_distances_to() {
    // star-four: r2 the master, r1 and r4 follow it, r3 follows r1; distance checks off.
    let cell = armada_motion::Cell::load(cell_path("star-four.toml")).unwrap();
    let ids: Vec<&str> = cell.arms.iter().map(|a| a.id.as_str()).collect();
    assert_eq!(ids, ["r2", "r1", "r3", "r4"]);
    assert_eq!(
        armada_agent::links(&cell),
        vec![vec![1, 2, 3], vec![0, 2], vec![0, 1], vec![0]]
    );
    // four-arm-near: every arm has geometry within reach of every other, and complies with
    // the others' disturbances: every pair is linked.
    let cell = armada_motion::Cell::load(cell_path("four-arm-near.toml")).unwrap();
    let n = cell.arms.len();
    for (i, l) in armada_agent::links(&cell).iter().enumerate() {
        assert_eq!(
            *l,
            (0..n).filter(|&j| j != i).collect::<Vec<_>>(),
            "arm {i}"
        );
    }
}
