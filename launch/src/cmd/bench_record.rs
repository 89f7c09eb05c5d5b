//! `armada bench record`: the run recorder's memory against the recorded run's length.
//!
//! It writes the bench's generated cell (one master, N − 1 slaves; see `armada bench latency`)
//! to the output directory, then feeds synthetic messages of that cell — at every period each
//! arm's planned and measured pose and joints, a status every 0.1 s — through the recorder the
//! launcher uses (`run.mcap`, the CSVs, the report's statistics and figure series) as fast as
//! it goes, and prints the process's resident memory (VmRSS, and its peak VmHWM, from
//! /proc/self/status) at every tenth of the run. Flat figures mean memory does not grow with
//! the run's length.

use std::time::Instant;

use anyhow::Context as _;
use armada_motion::Cell;

use super::bench::{ROBOT, cell_text};
use crate::cli::RecordBenchArgs;
use crate::exit::input;
use crate::record::synthetic::Synthetic;
use crate::record::{Meta, Recorder};

/// `VmRSS` and `VmHWM` of this process, KiB.
fn memory_kib() -> (u64, u64) {
    let text = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |name: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|v| v.split_whitespace().next())
            .and_then(|v| v.parse().ok())
            .unwrap_or(0)
    };
    (field("VmRSS:"), field("VmHWM:"))
}

/// Runs the bench.
pub fn record(a: &RecordBenchArgs) -> anyhow::Result<()> {
    if a.arms < 2 || a.rate.is_nan() || a.rate <= 0.0 || a.seconds.is_nan() || a.seconds <= 0.0 {
        return Err(input(
            "--arms must be at least 2, --rate and --seconds positive",
        ));
    }
    let (dir, temporary) = match &a.out {
        Some(d) => (d.clone(), false),
        None => (
            std::env::temp_dir().join(format!("armada-bench-record-{}", std::process::id())),
            true,
        ),
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let cell_path = dir.join("cell.toml");
    std::fs::write(dir.join("robot.urdf"), ROBOT)
        .with_context(|| format!("writing {}", dir.join("robot.urdf").display()))?;
    // The cell's own path is short; the synthetic run is as long as asked.
    std::fs::write(&cell_path, cell_text(a.arms - 1, a.rate, 10.0, 10, 10))
        .with_context(|| format!("writing {}", cell_path.display()))?;
    let cell = Cell::load(&cell_path)?;

    let (rss0, _) = memory_kib();
    println!(
        "armada bench record: {} arms at {} Hz, {} s recorded into {}",
        a.arms,
        a.rate,
        a.seconds,
        dir.display()
    );
    println!("before recording: VmRSS {:.1} MiB", rss0 as f64 / 1024.0);
    println!("| run time (s) | messages | run.mcap (MiB) | VmRSS (MiB) | VmHWM (MiB) | wall (s) |");
    println!("|---:|---:|---:|---:|---:|---:|");
    let started = Instant::now();
    let mut recorder = Recorder::create(&cell, &dir)?;
    let mut run = Synthetic::new(&cell, a.rate, a.seconds)?;
    let periods = run.periods();
    let mut batch = Vec::new();
    let mut period = 0u64;
    let report = |period: u64, recorder: &Recorder| {
        let (rss, hwm) = memory_kib();
        let mcap = std::fs::metadata(dir.join("run.mcap")).map_or(0, |m| m.len());
        println!(
            "| {:.0} | {} | {:.1} | {:.1} | {:.1} | {:.1} |",
            period as f64 / a.rate,
            recorder.count(),
            mcap as f64 / (1024.0 * 1024.0),
            rss as f64 / 1024.0,
            hwm as f64 / 1024.0,
            started.elapsed().as_secs_f64()
        );
    };
    let step = (periods / 10).max(1);
    loop {
        run.next_period(&mut batch);
        if batch.is_empty() {
            break;
        }
        for r in &batch {
            recorder.record(r)?;
        }
        period += 1;
        if period.is_multiple_of(step) {
            report(period, &recorder);
        }
    }
    let meta = Meta {
        cell_path: cell_path.clone(),
        agent_reports: Default::default(),
        dropped_messages: 0,
    };
    let count = recorder.count();
    let done = recorder.finish(&meta)?;
    let (rss, hwm) = memory_kib();
    println!(
        "after the report: VmRSS {:.1} MiB, VmHWM {:.1} MiB; {count} messages, {} \
         compared over {}, {:.1} s",
        rss as f64 / 1024.0,
        hwm as f64 / 1024.0,
        super::count(done.slaves.len() as u64, "slave"),
        super::count(
            done.slaves.first().map_or(0, |s| s.samples) as u64,
            "sample"
        ),
        started.elapsed().as_secs_f64()
    );
    if temporary {
        std::fs::remove_dir_all(&dir).with_context(|| format!("removing {}", dir.display()))?;
    }
    Ok(())
}
