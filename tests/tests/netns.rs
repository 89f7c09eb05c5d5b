//! Faults across hosts: the paper circle cell with each arm's agent in its own network
//! namespace (Linux, root and iproute2; skipped otherwise), Zenoh over TCP across a switched
//! veth network (`armada_e2e::netns`). Robot 1 (the pen, slave) runs on `h1`, robot 2 (the
//! board, master) on `h2`. A `Monitor` in the test process watches both over their observer
//! links, which the tests never cut.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use armada_agent::{BRAKE_TIME, Log, Monitor, ZenohOptions, unix_nanos};
use armada_e2e::netns::{self, Hosts};
use armada_e2e::{Process, run_armada_in, serial, workspace_root};
use armada_motion::Cell;
use armada_protocol::{ArmState, Command, FaultCode, Message, PoseSource};

const CELL: &str = "launch/cells/paper-circle.toml";
/// Where each arm runs.
const PLACES: [(&str, &str); 2] = [("r1", "h1"), ("r2", "h2")];
/// The port every agent listens on, on each of its host's addresses.
const AGENT_PORT: u16 = 7447;
const T: Duration = Duration::from_secs(60);

/// The hosts, or `None` (and a note) where namespaces cannot be made.
fn hosts() -> Option<Hosts> {
    if !netns::available() {
        eprintln!("skipped: needs root and iproute2");
        return None;
    }
    Some(Hosts::new(&["h1", "h2"]).unwrap())
}

fn other(arm: &str) -> &'static str {
    PLACES.iter().find(|(a, _)| *a != arm).unwrap().0
}

/// The agents' endpoints on the cell network.
fn agent_endpoints(net: &Hosts) -> Vec<String> {
    net.hosts()
        .iter()
        .map(|h| format!("tcp/{}:{AGENT_PORT}", h.addr))
        .collect()
}

/// One agent per arm, each in its host's namespace, and a monitor in the test process.
/// Field order is drop order: processes first.
struct Group {
    procs: BTreeMap<String, Process>,
    monitor: Monitor,
    cell: Cell,
}

impl Group {
    /// Starts both agents with `--until until`, `extra` flags for every agent and `odd` flags
    /// for one arm.
    fn start(net: &Hosts, until: f64, extra: &[&str], odd: Option<(&str, &[&str])>) -> Group {
        let cell = Cell::load(workspace_root().join(CELL)).unwrap();
        // The monitor listens on the test's end of every observer link; each agent connects to
        // its own host's.
        let observers: BTreeMap<String, String> = net
            .hosts()
            .iter()
            .map(|h| {
                let l = std::net::TcpListener::bind((h.observer_addr.as_str(), 0)).unwrap();
                let port = l.local_addr().unwrap().port();
                (h.name.clone(), format!("tcp/{}:{port}", h.observer_addr))
            })
            .collect();
        let monitor = Monitor::open(
            cell.name.as_str(),
            &ZenohOptions {
                listen: observers.values().cloned().collect(),
                ..Default::default()
            },
        )
        .unwrap();
        let until = until.to_string();
        let mut procs = BTreeMap::new();
        for (arm, host) in PLACES {
            let h = net.host(host).unwrap();
            let mut args: Vec<String> = [
                "agent",
                "--cell",
                CELL,
                "--arm",
                arm,
                "--until",
                &until,
                "--listen",
                &format!("tcp/{}:{AGENT_PORT}", h.addr),
                "--listen",
                &format!("tcp/{}:{AGENT_PORT}", h.observer_link_addr),
                "--connect",
                &observers[host],
            ]
            .iter()
            .map(|s| s.to_string())
            .collect();
            for ep in agent_endpoints(net) {
                if !ep.contains(&format!("/{}:", h.addr)) {
                    args.extend(["--connect".to_string(), ep]);
                }
            }
            args.extend(extra.iter().map(|s| s.to_string()));
            if let Some((odd_arm, flags)) = odd
                && odd_arm == arm
            {
                args.extend(flags.iter().map(|s| s.to_string()));
            }
            let args: Vec<&str> = args.iter().map(String::as_str).collect();
            procs.insert(
                arm.to_string(),
                Process::spawn_in(&h.ns, arm, &args).unwrap(),
            );
        }
        Group {
            procs,
            monitor,
            cell,
        }
    }

    /// Every arm's latest status, for failure messages.
    fn states(&self) -> String {
        self.monitor.with_log(|l| {
            self.cell
                .arms
                .iter()
                .map(|a| {
                    format!(
                        "{}: {:?}",
                        a.id,
                        l.status(a.id.as_str()).map(|(_, s)| s.clone())
                    )
                })
                .collect::<Vec<_>>()
                .join("; ")
        })
    }

    /// Waits until both arms run and the master's phase passed `t`.
    fn wait_running_past(&self, t: f64) {
        self.monitor
            .wait_until(T, "both arms running", |l| {
                PLACES
                    .iter()
                    .all(|(a, _)| l.status(a).is_some_and(|(_, s)| s.name() == "running"))
                    && l.poses("r2", PoseSource::Measured)
                        .last()
                        .is_some_and(|(_, p)| p.stamp.phase_time > t)
            })
            .unwrap_or_else(|e| panic!("{e}: {}", self.states()));
    }

    /// Waits until `arm` reports a fault with `code`; returns its reason.
    fn wait_fault(&self, arm: &str, code: FaultCode, timeout: Duration) -> String {
        self.monitor
            .wait_until(timeout, "the fault", |l| fault(l, arm) == Some(code))
            .unwrap_or_else(|e| panic!("{e} of {arm}, {code:?}: {}", self.states()));
        self.monitor.with_log(|l| match l.status(arm) {
            Some((_, ArmState::Fault { reason, .. })) => reason.clone(),
            _ => String::new(),
        })
    }

    /// Shuts the group down from the monitor; each arm's exit code and run report (`null`
    /// for a process that printed none).
    fn shutdown(self) -> BTreeMap<String, (Option<i32>, serde_json::Value)> {
        self.monitor.send(Command::Shutdown).unwrap();
        self.procs
            .into_iter()
            .map(|(arm, p)| {
                let (code, out) = p.finish(Duration::from_secs(20));
                (arm, (code, report(&out)))
            })
            .collect()
    }
}

/// Whether `armada command` said it reached both arms.
fn reached_both(stdout: &str) -> bool {
    stdout
        .split("reached: ")
        .nth(1)
        .and_then(|r| r.lines().next())
        .is_some_and(|r| {
            let arms: Vec<&str> = r.split(';').next().unwrap_or("").split(", ").collect();
            PLACES.iter().all(|(a, _)| arms.contains(a))
        })
}

/// The run report an agent printed (its last line of JSON), or `null`.
fn report(stdout: &str) -> serde_json::Value {
    stdout
        .lines()
        .rev()
        .find(|l| l.starts_with('{'))
        .and_then(|l| serde_json::from_str(l).ok())
        .unwrap_or_default()
}

/// The fault code `arm` reports now, if any.
fn fault(l: &Log, arm: &str) -> Option<FaultCode> {
    match l.status(arm) {
        Some((_, ArmState::Fault { code, .. })) => Some(*code),
        _ => None,
    }
}

/// When (receive time, ns) `arm` first reported a hold or a fault at or after `since`.
fn first_hold(l: &Log, arm: &str, since: u64) -> Option<u64> {
    l.statuses(arm)
        .into_iter()
        .find(|(at, s)| {
            *at >= since && matches!(s, ArmState::Holding { .. } | ArmState::Fault { .. })
        })
        .map(|(at, _)| at)
}

/// The phase of `arm`'s last joint sample stamped at or before `t`.
fn phase_at(l: &Log, arm: &str, t: u64) -> f64 {
    l.joints(arm)
        .into_iter()
        .rfind(|(_, j)| j.stamp.unix_nanos <= t)
        .map(|(_, j)| j.stamp.phase_time)
        .unwrap()
}

/// Asserts that `arm` did not move from `from` (ns) on: its measured joints stay within
/// 1e-4 rad (the servo's noise is 1e-6 rad), its phase is constant, and every planned pose it
/// published for an execution time from `from` on is the same. Returns the sample count.
fn assert_still(l: &Log, arm: &str, from: u64, what: &str) -> usize {
    let joints: Vec<_> = l
        .joints(arm)
        .into_iter()
        .filter(|(_, j)| j.stamp.unix_nanos >= from)
        .map(|(_, j)| j)
        .collect();
    assert!(
        joints.len() > 20,
        "{what}: {arm}: only {} joint samples",
        joints.len()
    );
    let first = &joints[0];
    for j in &joints {
        for (q, q0) in j.positions.iter().zip(&first.positions) {
            assert!(
                (q - q0).abs() < 1e-4,
                "{what}: {arm} moved {} rad ({} s after the window opened)",
                q - q0,
                (j.stamp.unix_nanos - first.stamp.unix_nanos) as f64 * 1e-9
            );
        }
        assert_eq!(
            j.stamp.phase_time, first.stamp.phase_time,
            "{what}: {arm}'s phase"
        );
    }
    let planned: Vec<_> = l
        .poses(arm, PoseSource::Planned)
        .into_iter()
        .filter(|(_, p)| p.stamp.unix_nanos >= from)
        .map(|(_, p)| p)
        .collect();
    for p in &planned {
        assert_eq!(
            p.pose, planned[0].pose,
            "{what}: {arm}'s planned pose changed"
        );
        assert_eq!(
            p.stamp.phase_time, planned[0].stamp.phase_time,
            "{what}: {arm}"
        );
    }
    joints.len()
}

fn ns(t: f64) -> u64 {
    (t * 1e9) as u64
}

/// How long after the last data an arm may take to hold (PROTOCOL.md §6.9), plus slack for
/// scheduling on a loaded two-core debug build: a slave (stale leader) and the master (stale
/// peer joints).
fn hold_bound(cell: &Cell, arm: &str) -> f64 {
    let periods = if arm == cell.arms[cell.master].id {
        2 * cell.deadline + 2
    } else {
        cell.preview + cell.deadline + 1
    };
    f64::from(periods) * cell.period + 0.1
}

/// `armada command ACTION` from `host`, connected to every agent over the cell network; checks
/// that it exits with `code` (0: every arm acted; 7: not every arm did).
fn command(net: &Hosts, host: &str, action: &[&str], code: i32) -> String {
    let mut args = vec!["command"];
    args.extend_from_slice(action);
    args.extend(["--cell", CELL]);
    let eps = agent_endpoints(net);
    for ep in &eps {
        args.extend(["--connect", ep.as_str()]);
    }
    let out = run_armada_in(&net.host(host).unwrap().ns, &args, T).unwrap();
    assert_eq!(out.code(), Some(code), "armada {args:?}: {out:?}");
    out.stdout
}

#[test]
fn the_paper_circle_runs_across_two_namespaces_with_a_hosts_file() {
    let _serial = serial();
    let Some(net) = hosts() else { return };
    let dir = std::env::temp_dir().join(format!("armada-netns-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // The example cell, each arm given its machine.
    let robots = workspace_root().join("agents/robots");
    let mut text = std::fs::read_to_string(workspace_root().join(CELL))
        .unwrap()
        .replace("../../agents/robots", robots.to_str().unwrap());
    for (arm, host) in PLACES {
        let id = format!("id = \"{arm}\"\n");
        assert!(text.contains(&id));
        text = text.replace(&id, &format!("{id}machine = \"{host}\"\n"));
    }
    let cell_path = dir.join("paper-circle.toml");
    std::fs::write(&cell_path, text).unwrap();
    let mut hosts_file = String::new();
    for h in net.hosts() {
        let others: Vec<String> = net
            .hosts()
            .iter()
            .filter(|o| o.name != h.name)
            .map(|o| format!("\"tcp/{}:{AGENT_PORT}\"", o.addr))
            .collect();
        hosts_file.push_str(&format!(
            "[machine.{}]\nlisten = [\"tcp/{a}:{AGENT_PORT}\"]\nagents = \"tcp/{a}:0\"\nconnect = [{}]\n\n",
            h.name,
            others.join(", "),
            a = h.addr
        ));
    }
    let hosts_path = dir.join("hosts.toml");
    std::fs::write(&hosts_path, hosts_file).unwrap();

    let launchers: Vec<_> = net
        .hosts()
        .iter()
        .map(|h| {
            let ns = h.ns.clone();
            let args: Vec<String> = [
                "launch",
                cell_path.to_str().unwrap(),
                "--hosts",
                hosts_path.to_str().unwrap(),
                "--host",
                &h.name,
                "--until",
                "1.0",
                "--out",
                dir.join(&h.name).to_str().unwrap(),
            ]
            .iter()
            .map(|s| s.to_string())
            .collect();
            std::thread::spawn(move || {
                let a: Vec<&str> = args.iter().map(String::as_str).collect();
                run_armada_in(&ns, &a, Duration::from_secs(120)).unwrap()
            })
        })
        .collect();
    let outs: Vec<_> = launchers.into_iter().map(|t| t.join().unwrap()).collect();
    for (h, out) in net.hosts().iter().zip(&outs) {
        assert_eq!(out.code(), Some(0), "{}: {out:?}", h.name);
    }
    for (arm, host) in PLACES {
        let report: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join(host).join("report.json")).unwrap(),
        )
        .unwrap();
        // Each host ran only its own arm and saw the whole cell over the veth network.
        let agents = report["agents"].as_object().unwrap();
        assert_eq!(agents.keys().collect::<Vec<_>>(), vec![arm], "{host}");
        assert_eq!(agents[arm]["outcome"], "finished", "{host}");
        let s = &report["slaves"][0];
        assert_eq!(s["arm"], "r1");
        assert!(s["samples"].as_u64().unwrap() > 150, "{host}: {s}");
        // The same bounds as on loopback: a shortened loopback run stays near 0.1 mm, the
        // full one (README) under 0.9 mm.
        eprintln!(
            "{host}: r1 relative error (x, y, z mm; roll, pitch, yaw °): max {}, rms {}",
            s["max"], s["rms"]
        );
        for c in 0..3 {
            let max = s["max"][c].as_f64().unwrap().abs();
            let rms = s["rms"][c].as_f64().unwrap();
            assert!(max < 1.0, "{host}: axis {c}: max {max} mm");
            assert!(rms < 0.5, "{host}: axis {c}: rms {rms} mm");
        }
        if arm == "r1" {
            // The leader's samples crossed the link ahead of their execution time.
            let lead = &agents[arm]["leader_sample_lead_us"];
            assert!(lead["count"].as_u64().unwrap() > 150, "{lead}");
            assert!(lead["p50"].as_f64().unwrap() > 0.0, "{lead}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_cut_link_holds_both_arms_and_nothing_moves_after_it_is_restored() {
    let _serial = serial();
    let Some(net) = hosts() else { return };
    let g = Group::start(
        &net,
        6.0,
        &["--linger", "30", "--start-timeout", "30"],
        None,
    );
    g.wait_running_past(0.5);
    let cut_at = unix_nanos();
    net.cut("h1").unwrap();
    // Each side detects the silence by its own deadline: the slave has no leader samples,
    // the master no joint samples of the slave.
    let r1 = g.wait_fault("r1", FaultCode::StaleLeader, Duration::from_secs(2));
    let r2 = g.wait_fault("r2", FaultCode::LostPeer, Duration::from_secs(2));
    assert!(r1.contains("r2") && r2.contains("r1"), "{r1} / {r2}");
    let mut settled = cut_at;
    for (arm, _) in PLACES {
        let bound = hold_bound(&g.cell, arm);
        let at = g.monitor.with_log(|l| first_hold(l, arm, cut_at)).unwrap();
        let reaction = (at - cut_at) as f64 * 1e-9;
        eprintln!(
            "{arm} held {:.1} ms after the cut (bound {:.0} ms)",
            reaction * 1e3,
            bound * 1e3
        );
        assert!(
            reaction < bound,
            "{arm} held {reaction} s after the cut (bound {bound} s)"
        );
        settled = settled.max(cut_at + ns(bound + BRAKE_TIME + 0.2));
    }
    // No arm keeps moving on stale data: after the brake (and the servo settling) everything
    // is still, and no arm got further than the brake allows.
    std::thread::sleep(Duration::from_secs_f64(
        (settled as f64 - unix_nanos() as f64).max(0.0) * 1e-9 + 0.5,
    ));
    g.monitor.with_log(|l| {
        for (arm, _) in PLACES {
            assert_still(l, arm, settled, "while cut");
            let moved = phase_at(l, arm, unix_nanos()) - phase_at(l, arm, cut_at);
            let bound = hold_bound(&g.cell, arm) + BRAKE_TIME;
            assert!(
                moved < bound,
                "{arm} went on for {moved} s of phase after the cut"
            );
        }
    });
    // Restore the link: nothing moves by itself.
    net.restore("h1").unwrap();
    assert!(net.is_connected("h1"));
    std::thread::sleep(Duration::from_millis(1500));
    g.monitor.with_log(|l| {
        for (arm, _) in PLACES {
            assert_still(l, arm, settled, "after the restore");
        }
    });
    // An explicit resume, sent from h1 across the restored link to both agents, is refused:
    // both arms faulted, and a fault is final for the run (DEPLOYMENT.md §5): no arm
    // acknowledges it.
    let sent = command(&net, "h1", &["resume"], 7);
    assert!(reached_both(&sent), "{sent}");
    std::thread::sleep(Duration::from_millis(800));
    g.monitor.with_log(|l| {
        for (arm, _) in PLACES {
            assert!(
                fault(l, arm).is_some(),
                "{arm} resumed: {:?}",
                l.status(arm)
            );
            assert_still(l, arm, settled, "after the resume");
        }
    });
    let ends = g.shutdown();
    for (arm, code) in [("r1", "stale_leader"), ("r2", "lost_peer")] {
        let (exit, report) = &ends[arm];
        assert_eq!(*exit, Some(5), "{arm}: {report}");
        assert_eq!(report["outcome"], "faulted", "{arm}: {report}");
        assert_eq!(report["code"], code, "{arm}: {report}");
    }
}

#[test]
fn an_operator_hold_across_hosts_stops_both_arms_until_resumed() {
    let _serial = serial();
    let Some(net) = hosts() else { return };
    let g = Group::start(
        &net,
        2.0,
        &["--linger", "10", "--start-timeout", "30"],
        None,
    );
    g.wait_running_past(0.3);
    let sent = command(&net, "h1", &["hold", "--reason", "netns test hold"], 0);
    assert!(reached_both(&sent), "{sent}");
    g.monitor
        .wait_until(Duration::from_secs(2), "both hold", |l| {
            PLACES.iter().all(|(a, _)| {
                matches!(l.status(a), Some((_, ArmState::Holding { reason })) if reason.contains("netns test hold"))
            })
        })
        .unwrap_or_else(|e| panic!("{e}: {}", g.states()));
    let held_at = unix_nanos();
    std::thread::sleep(Duration::from_secs_f64(BRAKE_TIME + 1.0));
    let phase = g.monitor.with_log(|l| {
        for (arm, _) in PLACES {
            assert_still(l, arm, held_at + ns(BRAKE_TIME + 0.2), "holding");
        }
        phase_at(l, "r2", unix_nanos())
    });
    assert!(phase < 2.0, "the hold came too late to test: phase {phase}");
    // Resumed from the other host, both arms move again and finish the run.
    let sent = command(&net, "h2", &["resume"], 0);
    assert!(reached_both(&sent), "{sent}");
    g.monitor
        .wait_until(T, "both finished", |l| {
            PLACES
                .iter()
                .all(|(a, _)| l.status(a).is_some_and(|(_, s)| s.name() == "finished"))
        })
        .unwrap_or_else(|e| panic!("{e}: {}", g.states()));
    for (arm, (exit, report)) in g.shutdown() {
        assert_eq!(exit, Some(0), "{arm}: {report}");
        assert_eq!(report["outcome"], "finished", "{arm}: {report}");
    }
}

#[test]
fn killing_either_agent_holds_the_other_with_the_reason() {
    let _serial = serial();
    let Some(net) = hosts() else { return };
    for victim in ["r1", "r2"] {
        let survivor = other(victim);
        let mut g = Group::start(
            &net,
            4.0,
            &["--linger", "10", "--start-timeout", "30"],
            None,
        );
        g.wait_running_past(0.5);
        let killed_at = unix_nanos();
        g.procs.get_mut(victim).unwrap().kill();
        let why = g.wait_fault(survivor, FaultCode::PeerExited, Duration::from_secs(2));
        assert!(why.contains(victim), "{why}");
        // The kill closes the victim's TCP connections at once: no lease to wait for.
        let at = g
            .monitor
            .with_log(|l| first_hold(l, survivor, killed_at))
            .unwrap();
        let reaction = (at - killed_at) as f64 * 1e-9;
        assert!(
            reaction < 0.2,
            "{survivor} held {reaction} s after the kill"
        );
        assert!(g.monitor.with_log(|l| !l.alive.contains(victim)));
        std::thread::sleep(Duration::from_secs_f64(BRAKE_TIME + 0.8));
        g.monitor
            .with_log(|l| assert_still(l, survivor, at + ns(BRAKE_TIME + 0.2), "after the kill"));
        let ends = g.shutdown();
        let (exit, report) = &ends[survivor];
        assert_eq!(*exit, Some(5), "{survivor}: {report}");
        assert_eq!(report["code"], "peer_exited", "{survivor}: {report}");
        assert!(
            report["reason"].as_str().unwrap().contains(victim),
            "{report}"
        );
        assert_eq!(ends[victim].0, None, "{victim} was killed");
    }
}

#[test]
fn a_hung_agent_in_another_namespace_holds_the_group_with_the_reason() {
    let _serial = serial();
    let Some(net) = hosts() else { return };
    // A hung slave is caught by the master's peer deadline, a hung master by the slave's.
    for (hung, code, name) in [
        ("r1", FaultCode::LostPeer, "lost_peer"),
        ("r2", FaultCode::StaleLeader, "stale_leader"),
    ] {
        let survivor = other(hung);
        let g = Group::start(
            &net,
            4.0,
            &["--linger", "10", "--start-timeout", "30"],
            Some((hung, &["--hang-at", "0.5"])),
        );
        let why = g.wait_fault(survivor, code, T);
        assert!(why.contains(hung), "{why}");
        // Hung, not dead: its liveliness token stays.
        assert!(
            g.monitor.with_log(|l| l.alive.contains(hung)),
            "{hung} is gone"
        );
        let at = g.monitor.with_log(|l| first_hold(l, survivor, 0)).unwrap();
        std::thread::sleep(Duration::from_secs_f64(BRAKE_TIME + 0.8));
        g.monitor
            .with_log(|l| assert_still(l, survivor, at + ns(BRAKE_TIME + 0.2), "after the hang"));
        let ends = g.shutdown();
        let (exit, report) = &ends[survivor];
        assert_eq!(*exit, Some(5), "{survivor}: {report}");
        assert_eq!(report["code"], name, "{survivor}: {report}");
        assert!(
            report["reason"].as_str().unwrap().contains(hung),
            "{report}"
        );
    }
}

#[test]
fn a_calibration_mismatch_across_namespaces_stops_the_group_before_it_starts() {
    let _serial = serial();
    let Some(net) = hosts() else { return };
    let g = Group::start(
        &net,
        2.0,
        &["--linger", "10", "--start-timeout", "4"],
        Some(("r1", &["--calibration-error", "0.01"])),
    );
    let why = g.wait_fault("r2", FaultCode::CalibrationMismatch, T);
    assert!(why.contains("r1"), "{why}");
    // The master told the group why (its hold command carries the reason) and nothing started.
    std::thread::sleep(Duration::from_millis(500));
    g.monitor.with_log(|l| {
        let mut hold = None;
        for r in &l.messages {
            if let Message::GroupCommand(c) = &r.message {
                assert!(
                    !matches!(c.command, Command::Start { .. }),
                    "the group started"
                );
                if let Command::Hold { reason } = &c.command {
                    hold = Some(reason.clone());
                }
            }
        }
        let hold = hold.unwrap_or_default();
        assert!(
            hold.contains("calibration_mismatch") && hold.contains("r1"),
            "{hold}"
        );
        for arm in &g.cell.arms {
            for (_, j) in l.joints(arm.id.as_str()) {
                for (q, h) in j.positions.iter().zip(&arm.home) {
                    assert!((q - h).abs() < 1e-4, "{} moved", arm.id);
                }
            }
        }
    });
    // The slave never gets a start and gives up after its start timeout.
    let started = Instant::now();
    g.monitor
        .wait_until(Duration::from_secs(10), "r1 gives up", |l| {
            fault(l, "r1").is_some()
        })
        .unwrap_or_else(|e| panic!("{e}: {}", g.states()));
    assert!(started.elapsed() < Duration::from_secs(10));
    let ends = g.shutdown();
    let (exit, report) = &ends["r2"];
    assert_eq!(*exit, Some(5), "r2: {report}");
    assert_eq!(report["code"], "calibration_mismatch", "r2: {report}");
    // Its report names the master's reason too.
    let (exit, report) = &ends["r1"];
    assert_eq!(*exit, Some(5), "r1: {report}");
    let reason = report["reason"].as_str().unwrap();
    assert!(
        reason.contains("no start") && reason.contains("calibration_mismatch"),
        "{reason}"
    );
}
