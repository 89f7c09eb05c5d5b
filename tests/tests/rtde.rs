//! Universal Robots RTDE: the emulator (`armada robot-sim rtde`) against a third-party client
//! (ur_rtde's `RTDEReceiveInterface`), and `armada launch` with one arm on RTDE.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use armada_e2e::{Process, python_with, run_armada, serial, workspace_root};

const T: Duration = Duration::from_secs(240);

/// The start joints of the fidelity test's robot, rad.
const JOINTS: [f64; 6] = [0.1, -1.2, 1.0, -0.5, 0.3, 0.2];

/// Starts `armada robot-sim rtde` on `ip` with `extra` flags and waits (at most 60 s) for its
/// listening line.
pub(crate) fn robot_sim(name: &str, ip: &str, joints: &[f64], extra: &[&str]) -> Process {
    let urdf = workspace_root().join("agents/robots/abb_irb2600_12_165.urdf");
    let joints: Vec<String> = joints.iter().map(|q| q.to_string()).collect();
    let joints = format!("--joints={}", joints.join(","));
    let mut args = vec![
        "robot-sim",
        "rtde",
        "--listen",
        ip,
        "--urdf",
        urdf.to_str().unwrap(),
        &joints,
        "--seconds",
        "200",
    ];
    args.extend_from_slice(extra);
    let p = Process::spawn(name, &args).unwrap();
    let end = Instant::now() + Duration::from_secs(60);
    while !p
        .process()
        .stdout_lines()
        .iter()
        .any(|l| l.contains("rtde_emulator"))
    {
        assert!(Instant::now() < end, "{name} did not start listening");
        std::thread::sleep(Duration::from_millis(20));
    }
    p
}

/// A free TCP port on `ip`.
pub(crate) fn free_port(ip: &str) -> u16 {
    std::net::TcpListener::bind((ip, 0))
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Runs `python script args...`, killed after `timeout`; returns its stdout.
fn run_python(python: &Path, script: &Path, args: &[&str], timeout: Duration) -> String {
    let mut child = Command::new(python)
        .arg(script)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let end = Instant::now() + timeout;
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut out = String::new();
            std::io::Read::read_to_string(child.stdout.as_mut().unwrap(), &mut out).unwrap();
            assert!(status.success(), "{script:?} failed ({status}): {out}");
            return out;
        }
        if Instant::now() > end {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{script:?} did not finish within {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

const RECEIVE: &str = r#"
import json, sys, time
import rtde_receive
host, frequency, which = sys.argv[1], float(sys.argv[2]), sys.argv[3]
names = ["timestamp", "actual_q", "actual_qd", "robot_mode", "safety_mode"]
r = rtde_receive.RTDEReceiveInterface(host, frequency, names if which == "listed" else [])
stamps, q, qd, modes = [], None, None, set()
t0 = time.time()
while time.time() - t0 < 1.0:
    t = r.getTimestamp()
    if not stamps or t != stamps[-1]:
        stamps.append(t)
    q, qd = r.getActualQ(), r.getActualQd()
    modes.add((r.getRobotMode(), r.getSafetyMode()))
    time.sleep(0.0005)
wall = time.time() - t0
r.disconnect()
print(json.dumps({"stamps": stamps, "wall": wall, "q": q, "qd": qd, "modes": sorted(modes)}))
"#;

#[test]
fn ur_rtde_reads_the_emulator_s_state_at_500_hz() {
    let Some(python) = python_with("rtde_receive") else {
        eprintln!(
            "skipped: no Python with ur_rtde (install with pip install ur_rtde==1.6.5, or set \
             ARMADA_PYTHON)"
        );
        return;
    };
    let _serial = serial();
    let ip = "127.0.0.57";
    let mut sim = robot_sim("rtde-57", ip, &JOINTS, &[]);
    let dir = std::env::temp_dir().join(format!("armada-ur-rtde-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let script = dir.join("receive.py");
    std::fs::write(&script, RECEIVE).unwrap();
    // The variables listed, then ur_rtde's default list (every variable it knows).
    for which in ["listed", "default"] {
        let out = run_python(
            &python,
            &script,
            &[ip, "500", which],
            Duration::from_secs(30),
        );
        let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
        let q: Vec<f64> = serde_json::from_value(v["q"].clone()).unwrap();
        for (a, b) in q.iter().zip(JOINTS) {
            assert!((a - b).abs() < 1e-4, "{which}: actual_q {q:?}");
        }
        let qd: Vec<f64> = serde_json::from_value(v["qd"].clone()).unwrap();
        assert!(
            qd.iter().all(|x| x.abs() < 1e-3),
            "{which}: actual_qd {qd:?}"
        );
        assert_eq!(
            v["modes"],
            serde_json::json!([[7, 1]]),
            "{which}: robot, safety mode"
        );
        let stamps: Vec<f64> = serde_json::from_value(v["stamps"].clone()).unwrap();
        let wall = v["wall"].as_f64().unwrap();
        let span = stamps.last().unwrap() - stamps[0];
        // The controller's clock runs with the wall clock, in steps of its 2 ms cycle.
        assert!(
            (span - wall).abs() < 0.1,
            "{which}: {span} s of timestamps in {wall} s"
        );
        let steps: Vec<f64> = stamps.windows(2).map(|w| w[1] - w[0]).collect();
        for d in &steps {
            let cycles = d / 0.002;
            assert!(
                cycles >= 0.99 && (cycles - cycles.round()).abs() < 0.01,
                "{which}: step {d}"
            );
        }
        let one_cycle = steps.iter().filter(|d| (*d - 0.002).abs() < 1e-6).count();
        eprintln!(
            "ur_rtde ({which}): {} distinct timestamps in {wall:.3} s, {one_cycle} one cycle apart",
            stamps.len()
        );
        assert!(
            one_cycle * 2 > steps.len(),
            "{which}: most steps are one 2 ms cycle"
        );
    }
    sim.kill();
}

/// A copy of `paper-circle.toml` with r1 (the slave) on RTDE at `ip`, free ports, and its URDF
/// paths made absolute; returns the cell file.
fn rtde_cell(name: &str, ip: &str) -> PathBuf {
    let driver = format!(
        "follows = \"r2\"\ndriver = {{ kind = \"rtde\", host = \"{ip}\", rtde_port = {}, \
         script_port = {} }}",
        free_port(ip),
        free_port(ip)
    );
    armada_e2e::cell_copy(
        "launch/cells/paper-circle.toml",
        &format!("rtde-{name}"),
        "paper-circle-rtde.toml",
        |text| {
            assert!(text.contains("follows = \"r2\""));
            armada_e2e::shared_cores(text.replace("follows = \"r2\"", &driver))
        },
    )
    .unwrap()
}

/// The emulator for r1 of the cell at `path`, with `extra` flags.
fn r1_sim(path: &Path, extra: &[&str]) -> Process {
    let cell = armada_motion::Cell::load(path).unwrap();
    let arm = cell.arms.iter().find(|a| a.id == "r1").unwrap();
    let armada_motion::DriverSpec::Rtde(r) = &arm.driver else {
        panic!("r1 is not on RTDE");
    };
    let (rtde, script) = (r.rtde_port.to_string(), r.script_port.to_string());
    let mut args = vec!["--rtde-port", &rtde, "--script-port", &script];
    args.extend_from_slice(extra);
    robot_sim("rtde-r1", &r.host, &arm.home, &args)
}

fn launch(path: &Path, until: &str) -> (armada_e2e::Output, PathBuf) {
    let out = path.with_file_name("out");
    let args = [
        "launch",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--until",
        until,
    ];
    (run_armada(&args, T).unwrap(), out)
}

#[test]
fn paper_circle_runs_with_the_slave_on_an_rtde_controller() {
    let _serial = serial();
    let path = rtde_cell("run", "127.0.0.58");
    let mut sim = r1_sim(&path, &[]);
    let (run, out) = launch(&path, "2.0");
    sim.kill();
    assert_eq!(run.code(), Some(0), "{run:?}");
    let rtde = crate::drivers::errors(&crate::drivers::report(&out), "r1");
    let sim = crate::drivers::all_sim("rtde-run", "2.0");
    // servoj's modelled 50 ms lag, commanded ahead by the driver's declared delay: as close
    // as a simulated arm.
    crate::drivers::close_to_sim("r1 on RTDE", rtde, sim);
}

#[test]
fn a_ur_protective_stop_holds_the_group_with_the_arm_and_the_reason() {
    let _serial = serial();
    let path = rtde_cell("protective", "127.0.0.59");
    let mut sim = r1_sim(&path, &["--protective-stop-at", "3.5"]);
    let (run, out) = launch(&path, "3.0");
    let printed = sim.process().stdout();
    sim.kill();
    assert_ne!(run.code(), Some(0), "{run:?}");
    let text = format!("{run:?}");
    assert!(
        text.contains("r1") && text.contains("protective stop"),
        "{text}"
    );
    // The next data package says so: the group holds within an update period and 2 control
    // periods of the stop.
    let stopped = printed
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .find_map(|v| v["protective_stop_since_unix_nanos"].as_u64())
        .unwrap_or_else(|| panic!("the emulator did not print its stop: {printed}"));
    let report = crate::drivers::report(&out);
    for arm in ["r1", "r2"] {
        let held = report["agents"][arm]["first_hold_unix_nanos"]
            .as_u64()
            .unwrap_or_else(|| panic!("{arm} never held: {}", report["agents"]));
        let after = (held as f64 - stopped as f64) * 1e-9;
        eprintln!("{arm} held {:.1} ms after the protective stop", after * 1e3);
        assert!(
            (0.0..=0.002 + 2.0 * 0.005).contains(&after),
            "{arm} held {after:.4} s after the protective stop"
        );
    }
}
