//! report.json, report.md and the SVG figures, from the finished [`Report`] and [`Series`].

use std::fmt::Write as _;
use std::path::Path;

use armada_figures::{Chart, error_charts, joint_charts, stack_svg};
use armada_motion::Cell;

use super::numbers::{Report, Series};

/// Writes report.json, report.md and the figures into `dir`.
pub fn write_report(
    cell: &Cell,
    report: &Report,
    series: &Series,
    dir: &Path,
) -> anyhow::Result<()> {
    std::fs::write(
        dir.join("report.json"),
        serde_json::to_string_pretty(report)?,
    )?;
    std::fs::write(dir.join("report.md"), markdown(report))?;
    write_figures(cell, series, dir)
}

/// The report's Markdown text.
fn markdown(report: &Report) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# Run report: cell `{}`\n", report.cell);
    let _ = writeln!(
        md,
        "Relative-pose error of each slave's **measured** TCP against its constraint applied to its \
         leader's **measured** TCP (the paper's Tables 4.1 and 4.2), over the coordinated phase \
         while it advances. Maxima are signed, with the phase time they occur at.\n"
    );
    let _ = writeln!(
        md,
        "| slave | leader | x (mm) | y (mm) | z (mm) | roll (°) | pitch (°) | yaw (°) |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|");
    for s in &report.slaves {
        let cells: Vec<String> = (0..6)
            .map(|c| format!("{:.3} @ {:.2} s", s.max[c], s.max_at[c]))
            .collect();
        let _ = writeln!(
            md,
            "| {} (max) | {} | {} |",
            s.arm,
            s.leader,
            cells.join(" | ")
        );
        let rms: Vec<String> = s.rms.iter().map(|v| format!("{v:.3}")).collect();
        let _ = writeln!(
            md,
            "| {} (RMS) | {} | {} |",
            s.arm,
            s.leader,
            rms.join(" | ")
        );
    }
    let _ = writeln!(md, "\n## Leader samples and timing (from each agent)\n");
    let _ = writeln!(
        md,
        "| arm | outcome | lead p50 / p99 / max (µs) | compute p50 / p99 (µs) | missed periods |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|");
    for (arm, r) in &report.agents {
        let lead = &r["leader_sample_lead_us"];
        let comp = &r["compute_us"];
        let f = |v: &serde_json::Value| v.as_f64().map_or("—".to_string(), |x| format!("{x:.0}"));
        let _ = writeln!(
            md,
            "| {arm} | {} | {} / {} / {} | {} / {} | {} |",
            r["outcome"].as_str().unwrap_or("?"),
            f(&lead["p50"]),
            f(&lead["p99"]),
            f(&lead["max"]),
            f(&comp["p50"]),
            f(&comp["p99"]),
            r["missed_periods"]
        );
    }
    let _ = writeln!(md, "\n## Holds and faults\n");
    if report.events.is_empty() {
        let _ = writeln!(md, "None.");
    }
    for (t, arm, state, reason) in &report.events {
        let _ = writeln!(md, "- t = {t:.3} s: `{arm}` {state}: {reason}");
    }
    if report.dropped_messages > 0 {
        let _ = writeln!(
            md,
            "\n**{} dropped by the recorder** (its inbox was full); the figures above leave \
             {}.",
            crate::cmd::count(report.dropped_messages, "message"),
            if report.dropped_messages == 1 {
                "it out"
            } else {
                "them out"
            }
        );
    }
    let _ = writeln!(
        md,
        "\n## Figures\n\n![joint angles](joint-angles.svg)\n![joint velocities](joint-velocities.svg)\n\
         ![TCP paths](tcp-paths.svg)\n![relative error](relative-error.svg)"
    );
    md
}

/// Joint angles and velocities, TCP paths (top and side views) and each slave's error curves,
/// from the decimated series (at most a few thousand points each, whatever the run's length).
fn write_figures(cell: &Cell, series: &Series, dir: &Path) -> anyhow::Result<()> {
    let mut angle_charts = Vec::new();
    let mut speed_charts = Vec::new();
    let mut top = Chart::new(
        "Measured TCP paths in the world frame (top view)",
        "x (m)",
        "y (m)",
    )
    .equal_aspect(true);
    let mut side = Chart::new(
        "Measured TCP paths in the world frame (side view)",
        "x (m)",
        "z (m)",
    )
    .equal_aspect(true);
    for (i, arm) in cell.arms.iter().enumerate() {
        let joints = series.joints.get(i).map(|d| d.points()).unwrap_or_default();
        let times: Vec<f64> = joints.iter().map(|(t, _)| *t).collect();
        let q: Vec<Vec<f64>> = joints.iter().map(|(_, q)| q.clone()).collect();
        let (angles, speeds) = joint_charts(&format!("{} (measured)", arm.id), &times, &q);
        angle_charts.push(angles);
        speed_charts.push(speeds);
        let world = series.world.get(i).map(|d| d.points()).unwrap_or_default();
        top = top.with_series(arm.id.clone(), world.iter().map(|p| (p[0], p[1])).collect());
        side = side.with_series(arm.id.clone(), world.iter().map(|p| (p[0], p[2])).collect());
    }
    std::fs::write(
        dir.join("joint-angles.svg"),
        stack_svg(&angle_charts, 900, 320),
    )?;
    std::fs::write(
        dir.join("joint-velocities.svg"),
        stack_svg(&speed_charts, 900, 320),
    )?;
    std::fs::write(dir.join("tcp-paths.svg"), stack_svg(&[top, side], 900, 560))?;
    let mut err_charts = Vec::new();
    for (arm, rows) in &series.errors {
        let (pos, att) = error_charts(arm, "phase t (s)", rows.points());
        err_charts.push(pos);
        err_charts.push(att);
    }
    std::fs::write(
        dir.join("relative-error.svg"),
        stack_svg(&err_charts, 900, 300),
    )?;
    Ok(())
}
