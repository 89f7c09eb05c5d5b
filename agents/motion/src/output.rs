//! Writing a plan's data: one CSV per arm and `summary.json` (its figures are drawn by
//! `armada-figures`).

use std::fmt::Write as _;
use std::path::Path;

use crate::plan::Plan;
use crate::pose::wxyz;
use crate::{Cell, MotionError};

fn write(path: &Path, text: &str) -> Result<(), MotionError> {
    std::fs::write(path, text).map_err(|source| MotionError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// The CSV header `t,x,y,z,qw,qx,qy,qz,j1,...,jn`.
pub fn csv_header(dof: usize) -> String {
    let mut h = String::from("t,x,y,z,qw,qx,qy,qz");
    for j in 1..=dof {
        let _ = write!(h, ",j{j}");
    }
    h
}

/// Appends one CSV row: time, TCP pose in the arm's base frame, joints.
pub fn csv_row(out: &mut String, t: f64, tcp: &nalgebra::Isometry3<f64>, q: &[f64]) {
    let p = tcp.translation.vector;
    let r = wxyz(&tcp.rotation);
    let _ = write!(
        out,
        "{t},{},{},{},{},{},{},{}",
        p.x, p.y, p.z, r[0], r[1], r[2], r[3]
    );
    for v in q {
        let _ = write!(out, ",{v}");
    }
    out.push('\n');
}

/// Writes `DIR/<arm>.csv` for every arm and `DIR/summary.json`; `DIR` is created if missing.
pub fn write_plan(cell: &Cell, plan: &Plan, dir: &Path) -> Result<(), MotionError> {
    std::fs::create_dir_all(dir).map_err(|source| MotionError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    for (arm, ap) in cell.arms.iter().zip(&plan.arms) {
        let mut text = csv_header(arm.chain().dof());
        text.push('\n');
        for (k, t) in plan.times.iter().enumerate() {
            csv_row(&mut text, *t, &ap.tcp[k], &ap.joints[k]);
        }
        write(&dir.join(format!("{}.csv", arm.id)), &text)?;
    }
    let summary = serde_json::json!({
        "cell": cell.name,
        "period": cell.period,
        "time_scale": plan.time_scale,
        "approach": plan.approach,
        "duration": plan.times.last().copied().unwrap_or(0.0),
        "arms": plan.summary,
    });
    let text = serde_json::to_string_pretty(&summary).map_err(|e| MotionError::Io {
        path: dir.join("summary.json"),
        source: std::io::Error::other(e),
    })?;
    write(&dir.join("summary.json"), &text)
}
