//! Real-arm drivers against their controller emulators: `armada robot-sim` processes on the
//! robot side, `armada launch` on the agents' side.

use std::path::PathBuf;
use std::time::Duration;

use armada_e2e::{Process, run_armada, serial, workspace_root};
use armada_motion::Cell;

const T: Duration = Duration::from_secs(240);

/// A copy of `paper-circle-egm.toml` whose agents listen on free loopback ports, with its
/// URDF paths made absolute; returns the cell file and the two listen ports.
fn egm_cell(name: &str) -> (PathBuf, Cell) {
    let root = workspace_root();
    let mut text =
        std::fs::read_to_string(root.join("launch/cells/paper-circle-egm.toml")).unwrap();
    for fixed in ["127.0.0.1:6511", "127.0.0.1:6512"] {
        let free = std::net::UdpSocket::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap();
        text = text.replace(fixed, &free.to_string());
    }
    text = text.replace(
        "../../agents/robots",
        root.join("agents/robots").to_str().unwrap(),
    );
    let dir = std::env::temp_dir().join(format!("armada-egm-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("paper-circle-egm.toml");
    std::fs::write(&path, text).unwrap();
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
    let urdf = workspace_root().join("agents/robots/abb_irb2600_12_165.urdf");
    cell.arms
        .iter()
        .enumerate()
        .map(|(i, arm)| {
            let armada_motion::DriverSpec::Egm(e) = &arm.driver else {
                panic!("{} is not on EGM", arm.id);
            };
            let joints: Vec<String> = arm
                .home
                .iter()
                .zip(offset(i))
                .map(|(q, d)| format!("{}", q + d))
                .collect();
            let sensor = e.listen.to_string();
            let joints = format!("--joints={}", joints.join(","));
            let mut args: Vec<String> = [
                "robot-sim",
                "egm",
                "--sensor",
                &sensor,
                "--urdf",
                urdf.to_str().unwrap(),
                &joints,
                "--seconds",
                "200",
                "--comm-timeout",
                "5",
            ]
            .iter()
            .map(|s| s.to_string())
            .collect();
            args.extend(extra(i));
            let args: Vec<&str> = args.iter().map(String::as_str).collect();
            Process::spawn(&format!("egm-{}", arm.id), &args).unwrap()
        })
        .collect()
}

/// `armada launch` of the cell at `path` into `out` beside it, cut at `until` s if given.
fn launch(path: &std::path::Path, until: Option<&str>) -> (armada_e2e::Output, PathBuf) {
    let out = path.with_file_name("out");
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
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let r1 = report["slaves"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["arm"] == "r1")
        .unwrap();
    eprintln!("relative error of r1 on EGM (max mm): {}", r1["max"]);
    for c in 0..3 {
        let e = r1["max"][c].as_f64().unwrap().abs();
        assert!(e < 5.0, "axis {c}: {e} mm relative error");
    }
    for mut s in sims {
        s.kill();
    }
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

/// Launches the EGM cell with r1's controller misbehaving as `fault` says, and returns what the
/// launcher printed; the launch must fail.
fn launch_with_r1(name: &str, fault: &[&str]) -> String {
    let (path, cell) = egm_cell(name);
    let fault: Vec<String> = fault.iter().map(|s| s.to_string()).collect();
    let sims = emulators_with(
        &cell,
        |_| vec![0.0; 6],
        |i| if i == 1 { fault.clone() } else { Vec::new() },
    );
    let (run, _) = launch(&path, Some("3.0"));
    for mut s in sims {
        s.kill();
    }
    assert_ne!(run.code(), Some(0), "{run:?}");
    format!("{run:?}")
}

#[test]
fn a_controller_that_goes_silent_holds_the_group_with_the_arm_and_the_reason() {
    let _serial = serial();
    let text = launch_with_r1("silent", &["--silent-from", "3.5"]);
    assert!(
        text.contains("r1") && text.contains("no state from the arm"),
        "{text}"
    );
}

#[test]
fn motors_off_holds_the_group_with_the_arm_and_the_reason() {
    let _serial = serial();
    let text = launch_with_r1("motors", &["--motors-off-at", "3.5"]);
    assert!(text.contains("r1") && text.contains("motors off"), "{text}");
}
