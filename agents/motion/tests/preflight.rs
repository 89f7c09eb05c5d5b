//! Each preflight failure class, and group time scaling.

use armada_motion::plan::Setup;
use armada_motion::{Cell, LimitKind, MotionError, plan, preflight};

use crate::common::*;

/// A single-arm cell (the master alone) with a given task and options.
fn single(name: &str, extra: &str, task: &str) -> Cell {
    single_with(name, extra, task, &robot("abb_irb2600_12_165.urdf"))
}

fn single_with(name: &str, extra: &str, task: &str, urdf: &str) -> Cell {
    let text = format!(
        r#"
name = "{name}"
period = 0.005
{extra}

[[arm]]
id = "m"
urdf = "{urdf}"
tool = {{ xyz = [0.0, 0.0, 0.2] }}
home = [0.0, 0.069833094868, 0.146458654673, 0.0, 1.354504577253, -3.14159265359]
task = [ {task} ]
"#
    );
    Cell::load(temp_cell(name, &text)).unwrap()
}

const DOWN: &str = "rpy = [3.141592653589793, 0.0, 0.0]";

#[test]
fn unreachable_names_arm_and_time() {
    let cell = single(
        "far",
        "",
        &format!("{{ to = {{ xyz = [3.0, 0.0, 0.9], {DOWN} }}, duration = 4.0 }}"),
    );
    match plan(&cell) {
        Err(MotionError::Unreachable { arm, time, .. }) => {
            assert_eq!(arm, "m");
            assert!(time > 0.0 && time < 4.0, "{time}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn position_limit_names_the_joint() {
    // The same arm with joint 1 limited to ±0.5 rad; the task swings the TCP to 45° around it,
    // which every IK branch can only reach outside that range.
    let text = std::fs::read_to_string(robot("abb_irb2600_12_165.urdf")).unwrap();
    let j1 = r#"<limit lower="-3.141592653589793" upper="3.141592653589793""#;
    assert!(text.contains(j1));
    let narrowed = text.replacen(j1, r#"<limit lower="-0.5" upper="0.5""#, 1);
    let urdf = temp_cell("narrow-urdf", "");
    let urdf = urdf.with_file_name("narrow.urdf");
    std::fs::write(&urdf, narrowed).unwrap();
    let cell = single_with(
        "narrow",
        "",
        &format!("{{ to = {{ xyz = [0.8, 0.8, 0.9], {DOWN} }}, duration = 6.0 }}"),
        &urdf.display().to_string(),
    );
    match plan(&cell) {
        Err(
            e @ MotionError::Limit {
                kind: LimitKind::Position,
                ..
            },
        ) => {
            let MotionError::Limit {
                joint,
                arm,
                limit,
                value,
                ..
            } = &e
            else {
                unreachable!()
            };
            assert_eq!(arm, "m");
            assert_eq!(*joint, 1);
            assert_eq!(*limit, 0.5);
            assert!(*value > 0.5);
            assert!(e.to_string().contains("joint 1 position"), "{e}");
        }
        other => panic!("{other:?}"),
    }
}

const FAST: &str =
    "{ to = { xyz = [0.4, 0.9, 0.6], rpy = [3.141592653589793, 0.0, 1.2] }, duration = 0.4 }";

#[test]
fn velocity_limit_without_time_scaling() {
    let cell = single("fast", "time_scaling = false", FAST);
    match plan(&cell) {
        Err(
            e @ MotionError::Limit {
                kind: LimitKind::Velocity,
                ..
            },
        ) => {
            let MotionError::Limit { value, limit, .. } = &e else {
                unreachable!()
            };
            assert!(value > limit);
            assert!(e.to_string().contains("velocity"));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn acceleration_limit_without_time_scaling() {
    let cell = single(
        "gentle",
        "time_scaling = false",
        "{ to = { xyz = [1.0, 0.05, 0.9], rpy = [3.141592653589793, 0.0, 0.0] }, duration = 0.5 }",
    );
    // Same path, but an acceleration limit far below what the quintic needs.
    let mut cell = cell;
    for a in cell.arms[0].acceleration.iter_mut() {
        *a = 0.01;
    }
    match plan(&cell) {
        Err(MotionError::Limit {
            kind: LimitKind::Acceleration,
            joint,
            ..
        }) => assert!(joint >= 1),
        other => panic!("{other:?}"),
    }
}

#[test]
fn time_scaling_slows_the_group_to_the_slowest_arm() {
    let cell = single("scaled", "time_scaling = true", FAST);
    let p = plan(&cell).unwrap();
    assert!(p.time_scale > 1.5, "factor {}", p.time_scale);
    let s = &p.summary[0];
    assert_eq!(s.time_scale, p.time_scale);
    let joints = cell.arms[0].chain().joints();
    assert!(
        s.max_joint_speed <= joints[s.max_joint_speed_joint - 1].limits.velocity * (1.0 + 1e-9)
    );
    // The coordinated phase got longer by the factor.
    let end = *p.times.last().unwrap();
    assert!(
        (end - 0.4 * p.time_scale).abs() <= cell.period + 1e-9,
        "{end}"
    );
}

#[test]
fn branch_flip_is_a_hard_failure() {
    // The tool turns 4.5 rad one way about the vertical, then 9 rad the other way: joint 6
    // (±400°, starting at −180°) runs out of range on one of the two swings, and the only
    // solutions left are a 2π rewind or a wrist flip, a jump no arm can make in one period.
    let mut task = Vec::new();
    for yaw in [-1.5, -3.0, -4.5, -3.0, -1.5, 0.0, 1.5, 3.0, 4.5] {
        task.push(format!(
            "{{ to = {{ xyz = [1.0, 0.0, 0.9], rpy = [3.141592653589793, 0.0, {yaw}] }}, duration = 1.5 }}"
        ));
    }
    let cell = single("flip", "time_scaling = true", &task.join(", "));
    match plan(&cell) {
        Err(MotionError::BranchFlip {
            arm, step, joint, ..
        }) => {
            assert_eq!(arm, "m");
            assert!(joint == 4 || joint == 6, "joint {joint}");
            assert!(step > 3.0, "step {step}");
        }
        other => panic!("{other:?}"),
    }
}

/// The streaming preflight and the kept plan agree: same time scale, approach, end, sample
/// count and summary, to the bit; a failing cell fails alike.
#[test]
fn streaming_preflight_is_the_kept_plan_without_its_samples() {
    let mut cells: Vec<Cell> = std::fs::read_dir(cells_dir())
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| Cell::load(p).unwrap())
        .collect();
    cells.push(single("scaled-stream", "time_scaling = true", FAST));
    assert!(cells.len() >= 5);
    for cell in &cells {
        let p = plan(cell).unwrap();
        let s = preflight(cell, None).unwrap();
        assert_eq!(s.time_scale, p.time_scale, "{}", cell.name);
        assert_eq!(s.approach, p.approach, "{}", cell.name);
        assert_eq!(s.end, *p.times.last().unwrap(), "{}", cell.name);
        assert_eq!(s.samples, p.times.len(), "{}", cell.name);
        assert_eq!(s.summary, p.summary, "{}", cell.name);
    }
    let fast = single("fast-stream", "time_scaling = false", FAST);
    assert_eq!(
        preflight(&fast, None).unwrap_err().to_string(),
        plan(&fast).unwrap_err().to_string()
    );
    let short = preflight(&cells[0], Some(0.5)).unwrap();
    assert!(short.end <= 0.5 + cells[0].period, "{}", short.end);
}

/// `Setup::joints_at` computes what the kept plan holds at its samples (approach included),
/// so an agent needs none of them kept.
#[test]
fn joints_at_any_phase_are_the_plans_joints() {
    for name in ["paper-carry", "paper-circle", "four-arm-carry", "chain"] {
        let cell = Cell::load(cells_dir().join(format!("{name}.toml"))).unwrap();
        let p = plan(&cell).unwrap();
        let setup = Setup::new(&cell).unwrap();
        let end = *p.times.last().unwrap();
        for (i, ap) in p.arms.iter().enumerate() {
            for k in (1..p.times.len()).step_by(97) {
                let q = setup
                    .joints_at(&cell, i, p.times[k], end, p.time_scale, &ap.joints[k - 1])
                    .unwrap();
                for (a, b) in q.iter().zip(&ap.joints[k]) {
                    assert!(
                        (a - b).abs() < 1e-9,
                        "{name}/{} t {}: {a} {b}",
                        ap.id,
                        p.times[k]
                    );
                }
            }
            // Past either end: clamped to the first and last samples.
            let first = setup
                .joints_at(&cell, i, -1e3, end, p.time_scale, &ap.joints[0])
                .unwrap();
            assert_eq!(first, ap.joints[0], "{name}/{}", ap.id);
            let last = setup
                .joints_at(
                    &cell,
                    i,
                    end + 5.0,
                    end,
                    p.time_scale,
                    ap.joints.last().unwrap(),
                )
                .unwrap();
            for (a, b) in last.iter().zip(ap.joints.last().unwrap()) {
                assert!((a - b).abs() < 1e-9, "{name}/{}: end {a} {b}", ap.id);
            }
        }
    }
}
