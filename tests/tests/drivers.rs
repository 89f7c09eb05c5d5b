//! Real-arm drivers against their controller emulators: `armada robot-sim` processes on the
//! robot side, `armada launch` on the agents' side.

use std::path::PathBuf;
use std::time::Duration;

use armada_e2e::{
    Process, cell_copy, egm_emulator, free_udp, run_armada, serial, shared_cores, workspace_root,
};
use armada_motion::Cell;

const T: Duration = Duration::from_secs(240);

/// A copy of `paper-circle-egm.toml` whose agents listen on free loopback ports, with its
/// URDF paths made absolute; returns the cell file and the two listen ports.
fn egm_cell(name: &str) -> (PathBuf, Cell) {
    let path = cell_copy(
        "launch/cells/paper-circle-egm.toml",
        &format!("egm-{name}"),
        "paper-circle-egm.toml",
        |text| {
            let mut text = shared_cores(text);
            for fixed in ["127.0.0.1:6511", "127.0.0.1:6512"] {
                text = text.replace(fixed, &free_udp().unwrap());
            }
            text
        },
    )
    .unwrap();
    let cell = Cell::load(&path).unwrap();
    (path, cell)
}

/// One emulated EGM controller per arm of `cell`, at the arm's home plus `offset[arm]` (rad).
fn emulators(cell: &Cell, offset: impl Fn(usize) -> Vec<f64>) -> Vec<Process> {
    emulators_with(cell, offset, |_| Vec::new())
}

/// As [`emulators`], with extra `armada robot-sim egm` options per arm.
fn emulators_with(
    cell: &Cell,
    offset: impl Fn(usize) -> Vec<f64>,
    extra: impl Fn(usize) -> Vec<String>,
) -> Vec<Process> {
    cell.arms
        .iter()
        .enumerate()
        .map(|(i, arm)| {
            let armada_motion::DriverSpec::Egm(e) = &arm.driver else {
                panic!("{} is not on EGM", arm.id);
            };
            let joints: Vec<f64> = arm.home.iter().zip(offset(i)).map(|(q, d)| q + d).collect();
            let sensor = e.listen.to_string();
            egm_emulator(&format!("egm-{}", arm.id), &sensor, &joints, &extra(i)).unwrap()
        })
        .collect()
}

/// `armada launch` of the cell at `path` into `out` beside it, cut at `until` s if given.
fn launch(path: &std::path::Path, until: Option<&str>) -> (armada_e2e::Output, PathBuf) {
    launch_into(path, "out", until)
}

/// As [`launch`], into the directory `name` beside the cell.
fn launch_into(
    path: &std::path::Path,
    name: &str,
    until: Option<&str>,
) -> (armada_e2e::Output, PathBuf) {
    let out = path.with_file_name(name);
    let mut args = vec![
        "launch",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    if let Some(u) = until {
        args.extend(["--until", u]);
    }
    (run_armada(&args, T).unwrap(), out)
}

/// The run's report.json.
pub(crate) fn report(out: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap()
}

/// A slave's largest and RMS error per axis (x, y, z mm) in a report.
pub(crate) fn errors(report: &serde_json::Value, arm: &str) -> ([f64; 3], [f64; 3]) {
    let s = report["slaves"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["arm"] == arm)
        .unwrap();
    (
        [0, 1, 2].map(|c| s["max"][c].as_f64().unwrap()),
        [0, 1, 2].map(|c| s["rms"][c].as_f64().unwrap()),
    )
}

/// A slave's largest error per axis (x, y, z mm) in a report.
pub(crate) fn max_error(report: &serde_json::Value, arm: &str) -> [f64; 3] {
    errors(report, arm).0
}

/// A driven run's errors against the all-sim run's: RMS within 0.2 mm, the largest within 0.5
/// mm (the all-sim run's own largest error moves by a few tenths from run to run on two shared
/// cores: a moment's stall of one process).
pub(crate) fn close_to_sim(what: &str, driven: ([f64; 3], [f64; 3]), sim: ([f64; 3], [f64; 3])) {
    eprintln!("{what}: largest / RMS error (mm) {driven:?}, all sim {sim:?}");
    for c in 0..3 {
        let d = (driven.1[c] - sim.1[c]).abs();
        assert!(d <= 0.2, "{what} axis {c} RMS: {driven:?} against {sim:?}");
        let d = driven.0[c].abs() - sim.0[c].abs();
        assert!(d <= 0.5, "{what} axis {c} max: {driven:?} against {sim:?}");
    }
}

/// `paper-circle` with both arms simulated, cut at `until`: the reference the driven runs are
/// held to.
pub(crate) fn all_sim(name: &str, until: &str) -> ([f64; 3], [f64; 3]) {
    let root = workspace_root();
    let dir = std::env::temp_dir().join(format!("armada-egm-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("sim");
    let cell = root.join("launch/cells/paper-circle.toml");
    let args = [
        "launch",
        cell.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--until",
        until,
    ];
    let run = run_armada(&args, T).unwrap();
    assert_eq!(run.code(), Some(0), "{run:?}");
    errors(&report(&out), "r1")
}

#[test]
fn paper_circle_runs_on_two_egm_controllers_and_one_away_from_home_approaches_it() {
    let _serial = serial();
    let (path, cell) = egm_cell("run");
    // r2 (the master) stands 5° away from its home on joint 1: it approaches home first.
    let sims = emulators(&cell, |i| {
        let mut d = vec![0.0; 6];
        if i == 0 {
            d[0] = 5f64.to_radians();
        }
        d
    });
    let (run, out) = launch(&path, Some("2.0"));
    assert_eq!(run.code(), Some(0), "{run:?}");
    for mut s in sims {
        s.kill();
    }
    let egm = errors(&report(&out), "r1");
    let sim = all_sim("run", "2.0");
    // The EGM robots lag 20 ms behind their corrections; commanded ahead by the driver's
    // declared delay, they track as closely as simulated arms.
    close_to_sim("r1 on EGM", egm, sim);
}

#[test]
fn loss_jitter_and_random_datagrams_on_the_egm_links_are_survived_and_counted() {
    let _serial = serial();
    let (path, _) = egm_cell("lossy");
    // The loss is the emulator's; a 50 ms stall of one of its processes on two shared cores
    // is not: 0.1 s of silence before an arm faults.
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("kind = \"egm\",", "kind = \"egm\", timeout = 0.1,");
    std::fs::write(&path, text).unwrap();
    let cell = Cell::load(&path).unwrap();
    // Every controller loses 5 % of the datagrams each way and sends ±1 ms off its cycle;
    // r1's also sends a random datagram after 5 % of its cycles, and a stranger sends random
    // datagrams to r1's port from elsewhere.
    let sims = emulators_with(
        &cell,
        |_| vec![0.0; 6],
        |i| {
            let mut a: Vec<String> = ["--loss", "0.05", "--jitter", "0.001", "--seed"]
                .iter()
                .map(|s| s.to_string())
                .collect();
            a.push(format!("{}", 40 + i));
            if i == 1 {
                a.extend(["--garbage".to_string(), "0.05".to_string()]);
            }
            a
        },
    );
    let armada_motion::DriverSpec::Egm(r1) = &cell.arms[1].driver else {
        panic!("r1 is not on EGM");
    };
    let target = r1.listen;
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let stranger = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let socket = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
            let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
            let mut sent = 0u64;
            // At most 60 s of one datagram every 10 ms.
            for _ in 0..6000 {
                if stop.load(std::sync::atomic::Ordering::Relaxed) {
                    break;
                }
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                let n = 1 + (x % 300) as usize;
                let bytes: Vec<u8> = (0..n).map(|k| (x >> (k % 8 * 8)) as u8).collect();
                if socket.send_to(&bytes, target).is_ok() {
                    sent += 1;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
            sent
        })
    };
    let (run, out) = launch(&path, Some("2.0"));
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let stranger_sent = stranger.join().unwrap();
    for mut s in sims {
        s.kill();
    }
    assert_eq!(run.code(), Some(0), "{run:?}");
    let report = report(&out);
    let bad = report["agents"]["r1"]["driver_bad_packets"]
        .as_u64()
        .unwrap();
    eprintln!("r1's driver refused {bad} datagrams ({stranger_sent} from a stranger)");
    assert!(
        bad > stranger_sent / 2,
        "{bad} refused, {stranger_sent} sent by the stranger alone"
    );
    assert_eq!(
        report["agents"]["r2"]["driver_bad_packets"].as_u64(),
        Some(0)
    );
    let e = max_error(&report, "r1");
    assert!(e.iter().all(|v| v.abs() < 5.0), "{e:?} mm");
}

#[test]
fn a_robot_outside_its_joint_limits_refuses_the_start() {
    let _serial = serial();
    let (path, cell) = egm_cell("limits");
    // r1's joint 3 beyond its upper limit (the IRB 2600's axis 3 ends at 75°).
    let limit = cell.arms[1].chain().joints()[2].limits.upper;
    let beyond = limit - cell.arms[1].home[2] + 0.05;
    let sims = emulators(&cell, |i| {
        let mut d = vec![0.0; 6];
        if i == 1 {
            d[2] = beyond;
        }
        d
    });
    let (run, _) = launch(&path, None);
    assert_ne!(run.code(), Some(0), "{run:?}");
    let text = format!("{run:?}");
    assert!(
        text.contains("joint 3") && text.contains("outside its limits"),
        "{text}"
    );
    for mut s in sims {
        s.kill();
    }
}

/// What a launch with r1's controller misbehaving left: the launcher's output, the report, and
/// the time the fault was injected (ns since the epoch, as the emulator printed it under `key`).
struct Faulted {
    text: String,
    report: serde_json::Value,
    injected: u64,
}

/// Launches the EGM cell with r1's controller misbehaving as `fault` says; the launch must
/// fail.
fn launch_with_r1(name: &str, fault: &[&str], key: &str) -> Faulted {
    let (path, cell) = egm_cell(name);
    let fault: Vec<String> = fault.iter().map(|s| s.to_string()).collect();
    let sims = emulators_with(
        &cell,
        |_| vec![0.0; 6],
        |i| if i == 1 { fault.clone() } else { Vec::new() },
    );
    let (run, out) = launch(&path, Some("3.0"));
    let printed = sims[1].process().stdout();
    for mut s in sims {
        s.kill();
    }
    assert_ne!(run.code(), Some(0), "{run:?}");
    let injected = printed
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .find_map(|v| v[key].as_u64())
        .unwrap_or_else(|| {
            panic!("the emulator did not print {key} (it printed {printed}); the launch: {run:?}")
        });
    Faulted {
        text: format!("{run:?}"),
        report: report(&out),
        injected,
    }
}

/// Each arm's hold began within `bound` s of the injected fault.
fn held_within(f: &Faulted, bound: f64) {
    for arm in ["r1", "r2"] {
        let held = f.report["agents"][arm]["first_hold_unix_nanos"]
            .as_u64()
            .unwrap_or_else(|| panic!("{arm} never held: {}", f.report["agents"]));
        let after = (held as f64 - f.injected as f64) * 1e-9;
        eprintln!("{arm} held {:.1} ms after the fault", after * 1e3);
        assert!(
            (0.0..=bound).contains(&after),
            "{arm} held {after:.4} s after the fault, bound {bound} s"
        );
    }
}

#[test]
fn a_controller_that_goes_silent_holds_the_group_with_the_arm_and_the_reason() {
    let _serial = serial();
    let f = launch_with_r1(
        "silent",
        &["--silent-from", "3.5"],
        "silent_since_unix_nanos",
    );
    assert!(
        f.text.contains("r1") && f.text.contains("no state from the arm"),
        "{}",
        f.text
    );
    // The driver's timeout (0.05 s) + 2 periods (0.005 s): the group holds within it.
    held_within(&f, 0.05 + 2.0 * 0.005);
}

#[test]
fn motors_off_holds_the_group_with_the_arm_and_the_reason() {
    let _serial = serial();
    let f = launch_with_r1(
        "motors",
        &["--motors-off-at", "3.5"],
        "motors_off_since_unix_nanos",
    );
    assert!(
        f.text.contains("r1") && f.text.contains("motors off"),
        "{}",
        f.text
    );
    // The next robot message says so: within a cycle and 2 periods.
    held_within(&f, 0.004 + 2.0 * 0.005);
}

/// The EGM emulator's fidelity: abb-robot-client's `EGM` class (the sensor side of a
/// third-party EGM client, with its own `egm_pb2`) reads the emulated robot's state in degrees
/// and drives it with its corrections.
#[test]
fn abb_robot_clients_egm_sensor_reads_and_drives_the_emulator() {
    let Some(python) = armada_e2e::python_with("abb_robot_client.egm") else {
        eprintln!(
            "skipped: no Python with abb-robot-client (pip install abb-robot-client==0.4.0, \
             or set ARMADA_PYTHON)"
        );
        return;
    };
    let _serial = serial();
    let root = workspace_root();
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let start: [f64; 6] = [0.1, -0.2, 0.3, 0.0, 0.5, -0.1];
    let joints = start.map(|q| q.to_string()).join(",");
    let urdf = root.join("agents/robots/abb_irb2600_12_165.urdf");
    let emu = Process::spawn(
        "egm-python",
        &[
            "robot-sim",
            "egm",
            "--sensor",
            &format!("127.0.0.1:{port}"),
            "--urdf",
            urdf.to_str().unwrap(),
            &format!("--joints={joints}"),
            "--seconds",
            "6",
            "--comm-timeout",
            "10",
        ],
    )
    .unwrap();
    let step_deg: f64 = 5.0;
    let out = std::process::Command::new(&python)
        .arg(root.join("tests/scripts/abb_egm_sensor.py"))
        .args([
            "--port",
            &port.to_string(),
            "--step",
            "5",
            "--seconds",
            "2.5",
        ])
        .output()
        .unwrap();
    let (code, printed) = emu.finish(Duration::from_secs(20));
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(code, Some(0), "{printed}");
    let client: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&out.stdout).trim()).unwrap();
    eprintln!("abb-robot-client saw: {client}");
    let deg = |v: &serde_json::Value| -> Vec<f64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    // 2.5 s of 4 ms cycles.
    assert!(client["states"].as_u64().unwrap() > 300, "{client}");
    assert_eq!(client["motors_on"], true);
    assert_eq!(client["rapid_running"], true);
    assert_eq!(client["seqno_increasing"], true);
    for (got, want) in deg(&client["first_deg"]).iter().zip(start) {
        assert!(
            (got - want.to_degrees()).abs() < 0.01,
            "{got}° vs {want} rad"
        );
    }
    let last = deg(&client["last_deg"]);
    assert!(
        (last[0] - (start[0].to_degrees() + step_deg)).abs() < 0.2,
        "joint 1 at {}°",
        last[0]
    );
    // The emulator's own account, in rad: it followed the client's degrees.
    let summary: serde_json::Value = printed
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .find(|v| v.get("corrections").is_some())
        .unwrap_or_else(|| panic!("no summary in {printed}"));
    assert_eq!(summary["bad_corrections"], 0, "{summary}");
    assert!(summary["corrections"].as_u64().unwrap() > 300, "{summary}");
    let q1 = summary["joints"][0].as_f64().unwrap();
    assert!(
        (q1 - (start[0] + step_deg.to_radians())).abs() < 0.005,
        "joint 1 at {q1} rad"
    );
}
