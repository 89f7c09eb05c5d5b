//! What a run leaves behind: per-arm CSVs of commanded and measured samples, `run.mcap` with
//! every message on its Zenoh key, and the report (Markdown, JSON, SVG figures) of the
//! relative-pose errors the paper tabulates (its Tables 4.1, 4.2 and Figures 4.3, 4.4).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use armada_agent::{Received, from_wire_pose};
use armada_figures::{Chart, error_charts, joint_charts, stack_svg};
use armada_motion::output::{csv_header, csv_row};
use armada_motion::plan::{Setup, tip_target};
use armada_motion::pose::relative_error;
use armada_motion::{Cell, Role};
use armada_protocol::{ArmState, Message, PoseSample, PoseSource};
use nalgebra::Isometry3;

/// Topic of the run's metadata message in `run.mcap` (cell path and text, agent reports).
pub const META_TOPIC: &str = "armada-launch/meta";

/// The run's metadata.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Meta {
    /// The cell file (absolute path at the time of the run).
    pub cell_path: PathBuf,
    /// The agents' exit reports (JSON as they printed them), by arm.
    pub agent_reports: BTreeMap<String, serde_json::Value>,
}

/// Writes every message to `path` as MCAP: one JSON channel per Zenoh key, plus the metadata.
pub fn write_mcap(path: &Path, messages: &[Received], meta: &Meta) -> anyhow::Result<()> {
    let file =
        std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    let mut w = mcap::Writer::new(BufWriter::new(file))?;
    let mut channels: BTreeMap<String, u16> = BTreeMap::new();
    let mut schemas: BTreeMap<&'static str, u16> = BTreeMap::new();
    let mut seq = 0u32;
    for r in messages {
        let kind = r.message.kind().as_str();
        let schema = match schemas.get(kind) {
            Some(id) => *id,
            None => {
                let id = w.add_schema(
                    &format!("armada.{kind}"),
                    "jsonschema",
                    br#"{"type":"object"}"#,
                )?;
                schemas.insert(kind, id);
                id
            }
        };
        let channel = match channels.get(&r.key) {
            Some(id) => *id,
            None => {
                let id = w.add_channel(schema, &r.key, "json", &BTreeMap::new())?;
                channels.insert(r.key.clone(), id);
                id
            }
        };
        let data = serde_json::to_vec(&r.message)?;
        seq = seq.wrapping_add(1);
        let publish_time = match &r.message {
            Message::PoseSample(p) => p.stamp.unix_nanos,
            Message::JointSample(j) => j.stamp.unix_nanos,
            Message::ArmStatus(s) => s.stamp.unix_nanos,
            _ => r.at,
        };
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: channel,
                sequence: seq,
                log_time: r.at,
                publish_time,
            },
            &data,
        )?;
    }
    let meta_schema = w.add_schema("armada.Meta", "jsonschema", br#"{"type":"object"}"#)?;
    let meta_channel = w.add_channel(meta_schema, META_TOPIC, "json", &BTreeMap::new())?;
    let last = messages.last().map_or(0, |r| r.at);
    w.write_to_known_channel(
        &mcap::records::MessageHeader {
            channel_id: meta_channel,
            sequence: seq.wrapping_add(1),
            log_time: last,
            publish_time: last,
        },
        &serde_json::to_vec(meta)?,
    )?;
    w.finish()?;
    Ok(())
}

/// Reads a `run.mcap` written by [`write_mcap`].
pub fn read_mcap(path: &Path) -> anyhow::Result<(Vec<Received>, Meta)> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut messages = Vec::new();
    let mut meta = None;
    for m in mcap::MessageStream::new(&bytes)? {
        let m = m?;
        if m.channel.topic == META_TOPIC {
            meta = Some(serde_json::from_slice::<Meta>(&m.data)?);
            continue;
        }
        let message: Message = serde_json::from_slice(&m.data)
            .with_context(|| format!("{}: bad message on {}", path.display(), m.channel.topic))?;
        messages.push(Received {
            at: m.log_time,
            key: m.channel.topic.clone(),
            message,
        });
    }
    let meta = meta.with_context(|| format!("{}: no {META_TOPIC} record", path.display()))?;
    Ok((messages, meta))
}

/// The latest version of each sample per execution time, in time order.
fn by_stamp<'a>(messages: &'a [Received], arm: &str, source: PoseSource) -> Vec<&'a PoseSample> {
    let mut m: BTreeMap<u64, &PoseSample> = BTreeMap::new();
    for r in messages {
        if let Message::PoseSample(p) = &r.message
            && p.arm.as_str() == arm
            && p.source == source
        {
            m.insert(p.stamp.unix_nanos, p);
        }
    }
    m.into_values().collect()
}

/// One slave's relative-pose error samples: (wall s since start, phase s, xyz mm, rpy deg).
type ErrorRow = (f64, f64, [f64; 3], [f64; 3]);

/// Each slave's error curve, by arm id.
type Curves = Vec<(String, Vec<ErrorRow>)>;

/// Everything the report says about one slave.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SlaveErrors {
    /// The slave.
    pub arm: String,
    /// Its leader.
    pub leader: String,
    /// Number of samples compared.
    pub samples: usize,
    /// Per component (x, y, z mm; roll, pitch, yaw deg): the signed value of largest magnitude.
    pub max: [f64; 6],
    /// Phase time at which each maximum occurs, s.
    pub max_at: [f64; 6],
    /// Root mean square per component.
    pub rms: [f64; 6],
}

/// The run's report data.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Report {
    /// The cell's name.
    pub cell: String,
    /// Per slave errors of the measured TCP against its constraint on the leader's measured TCP.
    pub slaves: Vec<SlaveErrors>,
    /// Holds and faults: (phase s, arm, state, reason).
    pub events: Vec<(f64, String, String, String)>,
    /// The agents' own reports (sample lead/age, compute time, missed periods).
    pub agents: BTreeMap<String, serde_json::Value>,
}

fn measured_world(
    cell: &Cell,
    arm: &str,
    messages: &[Received],
) -> Vec<(u64, f64, Isometry3<f64>)> {
    let Some(a) = cell.arm(arm) else {
        return Vec::new();
    };
    by_stamp(messages, arm, PoseSource::Measured)
        .into_iter()
        .filter_map(|p| {
            from_wire_pose(&p.pose).map(|t| (p.stamp.unix_nanos, p.stamp.phase_time, a.base * t))
        })
        .collect()
}

/// Computes the report from recorded messages.
pub fn report(cell: &Cell, messages: &[Received], meta: &Meta) -> anyhow::Result<(Report, Curves)> {
    let setup = Setup::new(cell)?;
    let scale = armada_motion::plan(cell)
        .map(|p| p.time_scale)
        .unwrap_or(1.0);
    let start = messages.first().map_or(0, |r| r.at);
    // Only samples after the group's start command count (before it every arm rests).
    let started = messages
        .iter()
        .find_map(|r| match &r.message {
            Message::GroupCommand(g) => match g.command {
                armada_protocol::Command::Start { at_unix_nanos } => Some(at_unix_nanos),
                _ => None,
            },
            _ => None,
        })
        .unwrap_or(u64::MAX);
    let mut slaves = Vec::new();
    let mut curves = Vec::new();
    for (i, arm) in cell.arms.iter().enumerate() {
        let (Role::Slave { leader, .. }, Some(rel)) = (&arm.role, setup.relative[i]) else {
            continue;
        };
        let leader_id = cell.arms[*leader].id.as_str();
        let lead = measured_world(cell, leader_id, messages);
        let mine = measured_world(cell, arm.id.as_str(), messages);
        let mut lead_by_phase: BTreeMap<i64, Isometry3<f64>> = BTreeMap::new();
        let mut repeated: std::collections::BTreeSet<i64> = std::collections::BTreeSet::new();
        for (_, phase, pose) in &lead {
            let key = (phase * 1e9).round() as i64;
            if lead_by_phase.insert(key, *pose).is_some() {
                repeated.insert(key);
            }
        }
        for k in &repeated {
            lead_by_phase.remove(k);
        }
        let mut rows: Vec<ErrorRow> = Vec::new();
        let mut mine_count: BTreeMap<i64, usize> = BTreeMap::new();
        for (_, phase, _) in &mine {
            *mine_count.entry((phase * 1e9).round() as i64).or_default() += 1;
        }
        for (w, phase, pose) in &mine {
            // The coordinated phase while it advances (not the approach, not resting at the
            // end or in a hold, where the phase repeats).
            if *phase < 0.0
                || *w < started
                || mine_count.get(&((phase * 1e9).round() as i64)) != Some(&1)
            {
                continue;
            }
            // Compare the two arms' measurements of the same control period (same phase); a
            // phase that repeats (a hold, the rest at the end) has no unique period to compare.
            let key = (phase * 1e9).round() as i64;
            let Some(l) = lead_by_phase.get(&key).copied() else {
                continue;
            };
            let u = setup.path.sample(*phase, scale).progress;
            let constraint = l * rel.at(u);
            let (p, r) = relative_error(&constraint, pose);
            rows.push((
                (*w as f64 - start as f64) * 1e-9,
                *phase,
                p.map(|v| v * 1e3),
                r.map(f64::to_degrees),
            ));
        }
        let mut max = [0.0f64; 6];
        let mut max_at = [0.0f64; 6];
        let mut sq = [0.0f64; 6];
        for (_, phase, p, r) in &rows {
            for c in 0..6 {
                let v = if c < 3 { p[c] } else { r[c - 3] };
                if v.abs() > max[c].abs() {
                    max[c] = v;
                    max_at[c] = *phase;
                }
                sq[c] += v * v;
            }
        }
        let n = rows.len().max(1) as f64;
        slaves.push(SlaveErrors {
            arm: arm.id.to_string(),
            leader: leader_id.to_string(),
            samples: rows.len(),
            max,
            max_at,
            rms: sq.map(|s| (s / n).sqrt()),
        });
        curves.push((arm.id.to_string(), rows));
    }
    let mut events = Vec::new();
    let mut last: BTreeMap<String, String> = BTreeMap::new();
    for r in messages {
        if let Message::ArmStatus(s) = &r.message {
            let name = s.state.name().to_string();
            if last.get(s.arm.as_str()) == Some(&name) {
                continue;
            }
            last.insert(s.arm.as_str().to_string(), name.clone());
            let reason = match &s.state {
                ArmState::Holding { reason } => reason.clone(),
                ArmState::Fault { code, reason } => format!("{}: {reason}", code.as_str()),
                _ => continue,
            };
            events.push((s.stamp.phase_time, s.arm.as_str().to_string(), name, reason));
        }
    }
    Ok((
        Report {
            cell: cell.name.to_string(),
            slaves,
            events,
            agents: meta.agent_reports.clone(),
        },
        curves,
    ))
}

/// Writes `<arm>.csv` (commanded) and `<arm>.measured.csv` for every arm.
pub fn write_csvs(cell: &Cell, messages: &[Received], dir: &Path) -> anyhow::Result<()> {
    for arm in &cell.arms {
        let dof = arm.chain().dof();
        // Commanded: the arm's planned samples it executed (up to its last measurement).
        let last_measured = by_stamp(messages, arm.id.as_str(), PoseSource::Measured)
            .last()
            .map_or(0, |p| p.stamp.unix_nanos);
        let mut text = csv_header(dof);
        text.push('\n');
        let mut prev = arm.home.clone();
        for p in by_stamp(messages, arm.id.as_str(), PoseSource::Planned) {
            if p.stamp.unix_nanos > last_measured {
                break;
            }
            let Some(tcp) = from_wire_pose(&p.pose) else {
                continue;
            };
            // The commanded joints: the same IK the agent runs, near the previous row.
            let q = arm
                .solver
                .solve_near(&tip_target(arm, &tcp), &prev, None)
                .unwrap_or_else(|_| prev.clone());
            csv_row(&mut text, p.stamp.phase_time, &tcp, &q);
            prev = q;
        }
        std::fs::write(dir.join(format!("{}.csv", arm.id)), text)?;

        let mut text = csv_header(dof);
        text.push('\n');
        for r in messages {
            if let Message::JointSample(j) = &r.message
                && j.arm.as_str() == arm.id
                && let Ok(tcp) = arm.tcp(&j.positions)
            {
                csv_row(&mut text, j.stamp.phase_time, &tcp, &j.positions);
            }
        }
        std::fs::write(dir.join(format!("{}.measured.csv", arm.id)), text)?;
    }
    Ok(())
}

/// Writes report.md, report.json and the figures.
pub fn write_report(
    cell: &Cell,
    messages: &[Received],
    meta: &Meta,
    dir: &Path,
) -> anyhow::Result<Report> {
    let (report, curves) = report(cell, messages, meta)?;
    std::fs::write(
        dir.join("report.json"),
        serde_json::to_string_pretty(&report)?,
    )?;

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
    let _ = writeln!(
        md,
        "\n## Figures\n\n![joint angles](joint-angles.svg)\n![joint velocities](joint-velocities.svg)\n\
         ![TCP paths](tcp-paths.svg)\n![relative error](relative-error.svg)"
    );
    std::fs::write(dir.join("report.md"), md)?;

    // Figures: joints from the commanded CSV data, paths and errors from the measurements.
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
    for arm in &cell.arms {
        let joints: Vec<(f64, Vec<f64>)> = messages
            .iter()
            .filter_map(|r| match &r.message {
                Message::JointSample(j) if j.arm.as_str() == arm.id => {
                    Some((j.stamp.unix_nanos as f64 * 1e-9, j.positions.clone()))
                }
                _ => None,
            })
            .collect();
        let t0 = joints.first().map_or(0.0, |j| j.0);
        let times: Vec<f64> = joints.iter().map(|(t, _)| t - t0).collect();
        let joints: Vec<Vec<f64>> = joints.into_iter().map(|(_, q)| q).collect();
        let (angles, speeds) = joint_charts(&format!("{} (measured)", arm.id), &times, &joints);
        angle_charts.push(angles);
        speed_charts.push(speeds);
        let world = measured_world(cell, arm.id.as_str(), messages);
        top = top.with_series(
            arm.id.clone(),
            world
                .iter()
                .map(|(_, _, p)| (p.translation.x, p.translation.y))
                .collect(),
        );
        side = side.with_series(
            arm.id.clone(),
            world
                .iter()
                .map(|(_, _, p)| (p.translation.x, p.translation.z))
                .collect(),
        );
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
    for (arm, rows) in &curves {
        let rows: Vec<(f64, [f64; 3], [f64; 3])> = rows.iter().map(|r| (r.1, r.2, r.3)).collect();
        let (pos, att) = error_charts(arm, "phase t (s)", &rows);
        err_charts.push(pos);
        err_charts.push(att);
    }
    std::fs::write(
        dir.join("relative-error.svg"),
        stack_svg(&err_charts, 900, 300),
    )?;
    Ok(report)
}
