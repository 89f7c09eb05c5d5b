//! `<arm>.csv` (commanded) and `<arm>.measured.csv`, written row by row as samples arrive.
//!
//! Measured rows are the arm's joint samples in arrival order, with the TCP from forward
//! kinematics and a last column `unix_ns`: the instant the sample describes (arms on their own
//! controllers' cycles measure at different instants, so compare two arms by it, not by `t`). Commanded rows are the arm's planned samples it executed, in stamp order, with
//! the joints from the same IK the agent runs (near the previous row). A planned sample may be
//! published ahead of its time and revised until then, so planned samples wait in a small
//! window and are taken once the arm has measured [`SETTLE_NS`] past their stamp; at the end,
//! the planned samples up to the arm's last measurement are taken. Memory is bounded by the
//! preview window, not by the run's length.
//!
//! The IK of the commanded rows runs at the end, not while the agents run on the same cores:
//! during the run the settled planned samples go to a scratch file (`.<arm>.planned`, phase and
//! pose per line), which [`CsvWriters::finish`] reads back line by line into `<arm>.csv`.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufRead as _, BufReader, BufWriter, Write as _};
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use armada_agent::{Received, from_wire_pose};
use armada_motion::output::{csv_header, csv_row};
use armada_motion::plan::tip_target;
use armada_motion::{Arm, Cell};
use armada_protocol::{Message, Pose, PoseSource};

/// How long after its stamp a planned sample is taken as final, ns.
const SETTLE_NS: u64 = 500_000_000;

/// At most this many planned samples wait for their arm's measurements (an arm that never
/// measures would otherwise grow the window); the oldest is written beyond it.
const MAX_PENDING: usize = 100_000;

/// One arm's two CSV files.
struct ArmCsv {
    arm: usize,
    commanded: BufWriter<File>,
    measured: BufWriter<File>,
    /// The settled planned samples, waiting for their IK at the end.
    scratch: BufWriter<File>,
    scratch_path: PathBuf,
    /// Planned samples not yet written: stamp → (phase s, pose).
    pending: BTreeMap<u64, (f64, Pose)>,
    /// The stamp of the last commanded row written.
    written: Option<u64>,
    /// The newest measured stamp.
    last_measured: u64,
    /// The joints of the previous commanded row.
    prev: Vec<f64>,
}

/// Every arm's CSV files.
pub struct CsvWriters {
    arms: Vec<ArmCsv>,
    line: String,
}

fn create(path: &Path, header: &str) -> anyhow::Result<BufWriter<File>> {
    let file = File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    let mut w = BufWriter::new(file);
    writeln!(w, "{header}")?;
    Ok(w)
}

impl CsvWriters {
    /// Creates `<arm>.csv` and `<arm>.measured.csv` in `dir` for every arm of `cell`.
    pub fn create(cell: &Cell, dir: &Path) -> anyhow::Result<CsvWriters> {
        let mut arms = Vec::new();
        for (i, arm) in cell.arms.iter().enumerate() {
            let dof = arm.chain().dof();
            let scratch_path = dir.join(format!(".{}.planned", arm.id));
            let scratch = File::create(&scratch_path)
                .with_context(|| format!("cannot create {}", scratch_path.display()))?;
            arms.push(ArmCsv {
                arm: i,
                commanded: create(&dir.join(format!("{}.csv", arm.id)), &csv_header(dof))?,
                measured: create(
                    &dir.join(format!("{}.measured.csv", arm.id)),
                    &format!("{},unix_ns", csv_header(dof)),
                )?,
                scratch: BufWriter::new(scratch),
                scratch_path,
                pending: BTreeMap::new(),
                written: None,
                last_measured: 0,
                prev: arm.home.clone(),
            });
        }
        Ok(CsvWriters {
            arms,
            line: String::new(),
        })
    }

    /// Takes one message.
    pub fn record(&mut self, cell: &Cell, r: &Received) -> anyhow::Result<()> {
        let Some(id) = r.message.arm() else {
            return Ok(());
        };
        let Some(a) = self
            .arms
            .iter_mut()
            .find(|a| cell.arms[a.arm].id == id.as_str())
        else {
            return Ok(());
        };
        let arm = &cell.arms[a.arm];
        match &r.message {
            Message::PoseSample(p) if p.source == PoseSource::Planned => {
                let stamp = p.stamp.unix_nanos;
                if a.written.is_none_or(|w| stamp > w) {
                    a.pending.insert(stamp, (p.stamp.phase_time, p.pose));
                }
                if a.pending.len() > MAX_PENDING
                    && let Some((&first, _)) = a.pending.first_key_value()
                {
                    a.settle(first)?;
                }
            }
            Message::PoseSample(p) => {
                a.last_measured = a.last_measured.max(p.stamp.unix_nanos);
                a.settle(a.last_measured.saturating_sub(SETTLE_NS))?;
            }
            Message::JointSample(j) => {
                if let Ok(tcp) = arm.tcp(&j.positions) {
                    self.line.clear();
                    csv_row(&mut self.line, j.stamp.phase_time, &tcp, &j.positions);
                    if self.line.ends_with('\n') {
                        self.line.pop();
                    }
                    let _ = writeln!(self.line, ",{}", j.stamp.unix_nanos);
                    a.measured.write_all(self.line.as_bytes())?;
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// Takes the planned samples up to each arm's last measurement, writes the commanded rows
    /// and closes the files.
    pub fn finish(mut self, cell: &Cell) -> anyhow::Result<()> {
        for a in &mut self.arms {
            a.settle(a.last_measured)?;
            a.commanded_rows(&cell.arms[a.arm], &mut self.line)?;
            a.commanded.flush()?;
            a.measured.flush()?;
        }
        Ok(())
    }
}

impl ArmCsv {
    /// Moves every pending planned sample stamped at or before `upto` to the scratch file.
    fn settle(&mut self, upto: u64) -> anyhow::Result<()> {
        while let Some(entry) = self.pending.first_entry() {
            if *entry.key() > upto {
                break;
            }
            let (stamp, (phase, p)) = entry.remove_entry();
            self.written = Some(stamp);
            let [x, y, z] = p.translation;
            let [qw, qx, qy, qz] = p.quat;
            writeln!(self.scratch, "{phase},{x},{y},{z},{qw},{qx},{qy},{qz}")?;
        }
        Ok(())
    }

    /// Reads the scratch file back and writes a commanded row (with its IK) per sample.
    fn commanded_rows(&mut self, arm: &Arm, line: &mut String) -> anyhow::Result<()> {
        self.scratch.flush()?;
        let path = &self.scratch_path;
        let file = File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
        for (n, text) in BufReader::new(file).lines().enumerate() {
            let text = text?;
            let v: Vec<f64> = text
                .split(',')
                .map(str::parse)
                .collect::<Result<_, _>>()
                .with_context(|| format!("{}:{}: not a number", path.display(), n + 1))?;
            let [phase, x, y, z, qw, qx, qy, qz] = v[..] else {
                anyhow::bail!("{}:{}: expected 8 fields", path.display(), n + 1);
            };
            let pose = Pose {
                translation: [x, y, z],
                quat: [qw, qx, qy, qz],
            };
            let Some(tcp) = from_wire_pose(&pose) else {
                continue;
            };
            let q = arm
                .solver
                .solve_near(&tip_target(arm, &tcp), &self.prev, None)
                .unwrap_or_else(|_| self.prev.clone());
            line.clear();
            csv_row(line, phase, &tcp, &q);
            self.commanded.write_all(line.as_bytes())?;
            self.prev = q;
        }
        std::fs::remove_file(path).with_context(|| format!("cannot remove {}", path.display()))?;
        Ok(())
    }
}
