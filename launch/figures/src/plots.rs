//! The figures of plans and runs: per-arm joint charts, relative-error charts, and every figure of
//! a plan written to a directory.

use std::path::Path;

use armada_motion::coupling::Coupling;
use armada_motion::{Cell, Plan, Role};
use nalgebra::Isometry3;

use crate::FiguresError;
use crate::chart::{Chart, stack_svg};

fn write(path: &Path, text: &str) -> Result<(), FiguresError> {
    std::fs::write(path, text).map_err(|source| FiguresError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// How many samples back a velocity looks for one at least a nominal period earlier.
const LOOK_BACK: usize = 8;

/// Joint-angle and joint-velocity charts of one arm from joint vectors at `times` (s), on a
/// plain time axis (a plan's): [`joint_charts_on`] with `times` as both the axis and the clock.
pub fn joint_charts(
    title: &str,
    times: &[f64],
    joints: &[Vec<f64>],
    period: f64,
) -> (Chart, Chart) {
    joint_charts_on(title, "t (s)", times, times, joints, period)
}

/// Joint-angle and joint-velocity charts of one arm: sample `k` drawn at `x[k]` (e.g. the
/// group's phase, labelled `x_label`), taken at wall time `clock[k]` (s).
///
/// Velocities are differences over at least 0.9 × `period` of the clock (the nominal sample
/// period, s): each sample against the nearest earlier one that far back (within a few
/// samples), so a sample stamped just after the one before it — a late measurement — cannot
/// divide a period's motion by a tiny step. A sample with no such predecessor has no velocity
/// point.
pub fn joint_charts_on(
    title: &str,
    x_label: &str,
    x: &[f64],
    clock: &[f64],
    joints: &[Vec<f64>],
    period: f64,
) -> (Chart, Chart) {
    let mut angles = Chart::new(format!("{title}: joint angles"), x_label, "angle (rad)");
    let mut speeds = Chart::new(
        format!("{title}: joint velocities"),
        x_label,
        "velocity (rad/s)",
    );
    let dof = joints.first().map_or(0, Vec::len);
    let min_dt = if period.is_finite() && period > 0.0 {
        0.9 * period
    } else {
        1e-9
    };
    for j in 0..dof {
        // A sample without joint j (a short vector) is a gap in the line, not a panic.
        let q = |k: usize| joints[k].get(j).copied().unwrap_or(f64::NAN);
        let n = joints.len().min(x.len()).min(clock.len());
        let pts = (0..n).map(|k| (x[k], q(k))).collect();
        let vel = (1..n)
            .filter_map(|k| {
                let earlier = (k.saturating_sub(LOOK_BACK)..k)
                    .rev()
                    .find(|&i| clock[k] - clock[i] >= min_dt)?;
                Some((x[k], (q(k) - q(earlier)) / (clock[k] - clock[earlier])))
            })
            .collect();
        angles = angles.with_series(format!("j{}", j + 1), pts);
        speeds = speeds.with_series(format!("j{}", j + 1), vel);
    }
    (angles, speeds)
}

/// Relative-position (mm) and attitude (deg) error charts of one slave: `(t, xyz mm, rpy deg)`
/// rows.
pub fn error_charts(
    title: &str,
    x_label: &str,
    rows: &[(f64, [f64; 3], [f64; 3])],
) -> (Chart, Chart) {
    let mut pos = Chart::new(
        format!("{title}: relative position error vs constraint"),
        x_label,
        "error (mm)",
    );
    let mut rot = Chart::new(
        format!("{title}: relative attitude error vs constraint"),
        x_label,
        "error (deg)",
    );
    for (c, name) in ["x", "y", "z"].iter().enumerate() {
        pos = pos.with_series(*name, rows.iter().map(|r| (r.0, r.1[c])).collect());
    }
    for (c, name) in ["roll", "pitch", "yaw"].iter().enumerate() {
        rot = rot.with_series(*name, rows.iter().map(|r| (r.0, r.2[c])).collect());
    }
    (pos, rot)
}

/// Joint angles and velocities per arm, world TCP paths, relative-pose errors.
///
/// A plan's sample period, s (its first step; 0 for a plan of fewer than two samples).
fn plan_period(plan: &Plan) -> f64 {
    match plan.times.as_slice() {
        [a, b, ..] => b - a,
        _ => 0.0,
    }
}

/// Writes `DIR/joint-angles.svg`, `DIR/joint-velocities.svg`, `DIR/tcp-paths.svg` and, when a
/// slave has a relative error, `DIR/relative-error.svg`; `DIR` is created if missing.
pub fn write_figures(plan: &Plan, dir: &Path) -> Result<(), FiguresError> {
    std::fs::create_dir_all(dir).map_err(|source| FiguresError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut angle_charts = Vec::new();
    let mut speed_charts = Vec::new();
    for ap in &plan.arms {
        let (angles, speeds) = joint_charts(&ap.id, &plan.times, &ap.joints, plan_period(plan));
        angle_charts.push(angles);
        speed_charts.push(speeds);
    }
    write(
        &dir.join("joint-angles.svg"),
        &stack_svg(&angle_charts, 900, 360),
    )?;
    write(
        &dir.join("joint-velocities.svg"),
        &stack_svg(&speed_charts, 900, 360),
    )?;

    let mut top =
        Chart::new("TCP paths in the world frame (top view)", "x (m)", "y (m)").equal_aspect(true);
    let mut side =
        Chart::new("TCP paths in the world frame (side view)", "x (m)", "z (m)").equal_aspect(true);
    for ap in &plan.arms {
        let xy = ap
            .world
            .iter()
            .map(|w| (w.translation.x, w.translation.y))
            .collect();
        let xz = ap
            .world
            .iter()
            .map(|w| (w.translation.x, w.translation.z))
            .collect();
        top = top.with_series(ap.id.clone(), xy);
        side = side.with_series(ap.id.clone(), xz);
    }
    write(
        &dir.join("tcp-paths.svg"),
        &stack_svg(&[top, side], 900, 600),
    )?;

    let first = plan.times.iter().position(|t| *t >= -1e-12).unwrap_or(0);
    let mut charts = Vec::new();
    for ap in plan.arms.iter().filter(|a| !a.relative_error.is_empty()) {
        let rows: Vec<(f64, [f64; 3], [f64; 3])> = plan.times[first..]
            .iter()
            .zip(&ap.relative_error)
            .map(|(t, (p, r))| (*t, p.map(|v| v * 1e3), r.map(f64::to_degrees)))
            .collect();
        let (pos, rot) = error_charts(&ap.id, "t (s)", &rows);
        charts.push(pos);
        charts.push(rot);
    }
    if !charts.is_empty() {
        write(
            &dir.join("relative-error.svg"),
            &stack_svg(&charts, 900, 300),
        )?;
    }
    Ok(())
}

/// The relative path of slave `slave` in the TCP frame of its leader `leader`, seen along the
/// frame's z axis (x–y) and along its y axis (x–z), in mm.
pub fn relative_path_charts(slave: &str, leader: &str, poses: &[Isometry3<f64>]) -> (Chart, Chart) {
    let view = |a: usize, b: usize| -> Vec<(f64, f64)> {
        poses
            .iter()
            .map(|p| (p.translation.vector[a] * 1e3, p.translation.vector[b] * 1e3))
            .collect()
    };
    let xy = Chart::new(
        format!("{slave} in {leader}'s TCP frame (x–y)"),
        "x (mm)",
        "y (mm)",
    )
    .equal_aspect(true)
    .with_series(slave, view(0, 1));
    let xz = Chart::new(
        format!("{slave} in {leader}'s TCP frame (x–z)"),
        "x (mm)",
        "z (mm)",
    )
    .equal_aspect(true)
    .with_series(slave, view(0, 2));
    (xy, xz)
}

/// Writes `DIR/relative-paths.svg`: the commanded relative path (t ≥ 0) of every slave with
/// a superposition coupling, in its leader's TCP frame ([`relative_path_charts`]). Writes
/// nothing when the cell has no such slave; `DIR` is created if missing.
pub fn write_relative_paths(cell: &Cell, plan: &Plan, dir: &Path) -> Result<(), FiguresError> {
    let first = plan.times.iter().position(|t| *t >= -1e-12).unwrap_or(0);
    let mut charts = Vec::new();
    for (i, arm) in cell.arms.iter().enumerate() {
        let Role::Slave {
            leader, coupling, ..
        } = &arm.role
        else {
            continue;
        };
        if matches!(coupling, Coupling::Rigid { .. }) {
            continue;
        }
        let Some(poses) = armada_motion::output::relative_poses(cell, plan, i) else {
            continue;
        };
        let leader = cell.arms.get(*leader).map_or("leader", |l| l.id.as_str());
        let (xy, xz) =
            relative_path_charts(arm.id.as_str(), leader, poses.get(first..).unwrap_or(&[]));
        charts.push(xy);
        charts.push(xz);
    }
    if charts.is_empty() {
        return Ok(());
    }
    std::fs::create_dir_all(dir).map_err(|source| FiguresError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    write(
        &dir.join("relative-paths.svg"),
        &stack_svg(&charts, 900, 600),
    )
}

/// Writes `DIR/clearance.svg`: every checked pair's least distance over the plan (mm, from
/// [`armada_motion::clearance::series`]), with the cell's clearance as a line. Writes nothing
/// when no pair is checked.
pub fn write_clearance(cell: &Cell, plan: &Plan, dir: &Path) -> Result<(), FiguresError> {
    let series = armada_motion::clearance::series(cell, plan, 600);
    if series.is_empty() {
        return Ok(());
    }
    std::fs::create_dir_all(dir).map_err(|source| FiguresError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut chart = Chart::new(
        format!(
            "least distance between collision bodies per pair (clearance {:.0} mm)",
            cell.clearance * 1e3
        ),
        "t (s)",
        "distance (mm)",
    );
    let (mut t0, mut t1) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in &series {
        let label = if s.a == s.b {
            format!("{} (self)", s.a)
        } else {
            format!("{}–{}", s.a, s.b)
        };
        for (t, _) in &s.points {
            t0 = t0.min(*t);
            t1 = t1.max(*t);
        }
        chart = chart.with_series(label, s.points.iter().map(|(t, d)| (*t, d * 1e3)).collect());
    }
    if t0 <= t1 {
        let c = cell.clearance * 1e3;
        chart = chart.with_series("clearance", vec![(t0, c), (t1, c)]);
    }
    write(&dir.join("clearance.svg"), &stack_svg(&[chart], 900, 420))
}
