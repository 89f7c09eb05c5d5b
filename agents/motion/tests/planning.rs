//! Every shipped cell plans, and the outputs keep their exact contract.

use armada_motion::{Cell, output, plan};

use crate::common::*;

fn shipped_cells() -> Vec<std::path::PathBuf> {
    let mut cells: Vec<_> = std::fs::read_dir(cells_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    cells.sort();
    cells
}

#[test]
fn every_shipped_cell_plans_cleanly() {
    let cells = shipped_cells();
    for required in ["paper-carry", "paper-circle", "four-arm-carry", "chain"] {
        assert!(
            cells.iter().any(|c| c.file_stem().unwrap() == required),
            "launch/cells/{required}.toml is missing"
        );
    }
    for path in cells {
        let cell = Cell::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let p = plan(&cell).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        for s in &p.summary {
            let arm = cell.arm(&s.id).unwrap();
            assert!(
                s.max_relative_position_error < 1e-9,
                "{}: {}",
                path.display(),
                s.id
            );
            assert!(
                s.max_relative_rotation_error < 1e-9,
                "{}: {}",
                path.display(),
                s.id
            );
            let vmax = arm.chain().joints()[s.max_joint_speed_joint - 1]
                .limits
                .velocity;
            assert!(s.max_joint_speed <= vmax * (1.0 + 1e-9));
            assert!(s.min_limit_margin >= 0.0);
        }
    }
}

#[test]
fn plan_outputs_follow_the_contract() {
    let cell = Cell::load(cells_dir().join("paper-circle.toml")).unwrap();
    let p = plan(&cell).unwrap();
    let dir = std::env::temp_dir().join(format!("armada-plan-out-{}", std::process::id()));
    output::write_plan(&cell, &p, &dir).unwrap();
    let mut t_columns = Vec::new();
    for arm in &cell.arms {
        let text = std::fs::read_to_string(dir.join(format!("{}.csv", arm.id))).unwrap();
        let mut lines = text.lines();
        // A slave's pose in its leader's TCP frame follows its joints.
        let slave = !arm.is_master();
        let relative = if slave {
            ",rx,ry,rz,rqw,rqx,rqy,rqz"
        } else {
            ""
        };
        assert_eq!(
            lines.next().unwrap(),
            format!("t,x,y,z,qw,qx,qy,qz,j1,j2,j3,j4,j5,j6{relative}")
        );
        let rows: Vec<Vec<f64>> = lines
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect();
        // Every multiple of the period, approach rows (t < 0) first, through the end.
        for (k, r) in rows.iter().enumerate() {
            assert_eq!(r.len(), if slave { 21 } else { 14 });
            let expected = p.times[0] + k as f64 * cell.period;
            assert!((r[0] - expected).abs() < 1e-9, "row {k}: t = {}", r[0]);
        }
        assert!(rows[0][0] < 0.0);
        assert!(rows.last().unwrap()[0] >= 10.0 - 1e-9);
        // The pose is the arm's own base frame TCP from its joints.
        for r in rows.iter().step_by(97) {
            let tcp = arm.tcp(&r[8..14]).unwrap();
            assert!((tcp.translation.x - r[1]).abs() < 1e-9);
            assert!((tcp.translation.z - r[3]).abs() < 1e-9);
        }
        t_columns.push(rows.iter().map(|r| r[0]).collect::<Vec<_>>());
    }
    assert_eq!(t_columns[0], t_columns[1], "arms share the t column");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    for a in summary["arms"].as_array().unwrap() {
        for key in [
            "max_joint_speed",
            "max_joint_speed_joint",
            "max_joint_acceleration",
            "max_joint_acceleration_joint",
            "min_limit_margin",
            "min_manipulability",
            "time_scale",
        ] {
            assert!(a.get(key).is_some(), "summary lacks {key}");
        }
    }
    // The figures of a plan are armada-figures' (its tests/plan.rs checks them).
    let _ = std::fs::remove_dir_all(&dir);
}
