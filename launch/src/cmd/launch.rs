//! `armada launch CELL` and `armada report DIR`.

use std::collections::BTreeMap;
use std::io::IsTerminal as _;
use std::path::{Path, PathBuf};
use std::process::Command as Process;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context as _;
use armada_agent::{Monitor, SessionSecurity, ZenohOptions};
use armada_motion::{Cell, plan_with};
use armada_protocol::{ArmState, Command, PoseSource};
use armada_supervisor::{Options, Supervisor, SupervisorError};

use super::agent::zenoh_options;
use crate::cli::{LaunchArgs, ReportArgs};
use crate::exit::input;
use crate::record::{self, Meta};

/// A launch that ended because an arm failed (exit status 6).
#[derive(Debug)]
pub struct ArmFailed(pub String);

impl std::fmt::Display for ArmFailed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ArmFailed {}

/// One machine of a hosts file.
#[derive(Debug, Clone, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Machine {
    /// Where this machine's launcher listens.
    #[serde(default)]
    pub listen: Vec<String>,
    /// Endpoint its agents listen on.
    pub agents: Option<String>,
    /// The other machines' launchers (or a router).
    #[serde(default)]
    pub connect: Vec<String>,
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct HostsFile {
    machine: BTreeMap<String, Machine>,
}

fn load_hosts(path: &Path) -> anyhow::Result<BTreeMap<String, Machine>> {
    let text =
        std::fs::read_to_string(path).map_err(|e| input(format!("{}: {e}", path.display())))?;
    let hosts: HostsFile =
        toml::from_str(&text).map_err(|e| input(format!("{}: {e}", path.display())))?;
    Ok(hosts.machine)
}

pub(crate) fn ctrl_c_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    std::thread::spawn(move || {
        if let Ok(rt) = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
        {
            rt.block_on(async {
                if tokio::signal::ctrl_c().await.is_ok() {
                    f.store(true, Ordering::Relaxed);
                }
            });
        }
    });
    flag
}

/// Runs a whole cell as separate agent processes and writes the run's record and report.
pub fn launch(args: &LaunchArgs) -> anyhow::Result<()> {
    let cell_path = std::fs::canonicalize(&args.cell)
        .map_err(|e| input(format!("{}: {e}", args.cell.display())))?;
    let cell = Cell::load(&cell_path)?;
    // Nothing starts unless the whole group's path passes preflight here first.
    let plan = plan_with(&cell, args.until).with_context(|| cell_path.display().to_string())?;
    let duration = plan.times.last().copied().unwrap_or(0.0) + plan.approach;

    // Which arms run here, and how this launcher is reached.
    let (arms, mut options, agent_listen): (Vec<String>, ZenohOptions, Option<String>) =
        match (&args.host, &args.hosts) {
            (Some(host), Some(path)) => {
                let machines = load_hosts(path)?;
                let Some(m) = machines.get(host) else {
                    return Err(input(format!(
                        "--host {host}: not in {}; machines: {}",
                        path.display(),
                        machines.keys().cloned().collect::<Vec<_>>().join(", ")
                    )));
                };
                let arms: Vec<String> = cell
                    .arms
                    .iter()
                    .filter(|a| a.machine.as_deref() == Some(host))
                    .map(|a| a.id.to_string())
                    .collect();
                if arms.is_empty() {
                    return Err(input(format!(
                        "no arm of {} has machine = \"{host}\"",
                        cell_path.display()
                    )));
                }
                let opts = ZenohOptions {
                    listen: m.listen.clone(),
                    connect: m.connect.clone(),
                    config: args.zenoh.config.clone(),
                    security: None,
                };
                (arms, opts, m.agents.clone())
            }
            (None, None) => {
                let arms = cell.arms.iter().map(|a| a.id.to_string()).collect();
                (arms, zenoh_options(&args.zenoh), None)
            }
            _ => return Err(input("--host and --hosts go together")),
        };
    // A secured cell: the launcher's certificate, QUIC endpoints only.
    options.security = SessionSecurity::of_cell(&cell, armada_motion::LAUNCHER_IDENTITY)?;
    if let (Some(sec), Some(l)) = (&options.security, &agent_listen)
        && !l.starts_with(&format!("{}/", armada_agent::SECURE_SCHEME))
    {
        return Err(input(format!(
            "{}: machine {}: agents = \"{l}\" is not a {}/ endpoint, and cell {} has its security on",
            args.hosts
                .as_deref()
                .map(|p| p.display().to_string())
                .unwrap_or_default(),
            args.host.as_deref().unwrap_or_default(),
            armada_agent::SECURE_SCHEME,
            sec.cell
        )));
    }
    let monitor = if options.listen.is_empty() && options.config.is_none() {
        let m = Monitor::hub_with(cell.name.as_str(), options.security.clone())?;
        options.listen = m
            .endpoint()
            .map(|e| vec![e.to_string()])
            .unwrap_or_default();
        m
    } else {
        Monitor::open(cell.name.as_str(), &options)?
    };
    let hub = options
        .listen
        .first()
        .cloned()
        .context("the launcher needs an endpoint to listen on (--listen)")?;

    // One process per arm.
    let exe = std::env::current_exe().context("cannot find the armada executable")?;
    let mut agents = Supervisor::new();
    for arm in &arms {
        let mut cmd = Process::new(&exe);
        cmd.arg("agent").arg("--cell").arg(&cell_path).args([
            "--arm",
            arm,
            "--connect",
            &hub,
            "--linger",
            "10",
            "--start-timeout",
            "60",
        ]);
        if let Some(l) = &agent_listen {
            cmd.args(["--listen", l]);
        }
        if let Some(c) = &args.zenoh.config {
            cmd.arg("--zenoh-config").arg(c);
        }
        if let Some(u) = args.until {
            cmd.args(["--until", &u.to_string()]);
        }
        if let Some((crash_arm, at)) = &args.crash
            && crash_arm == arm
        {
            cmd.args(["--crash-at", &at.to_string()]);
        }
        if std::env::var_os("ARMADA_LOG").is_none() {
            cmd.env("ARMADA_LOG", "error");
        }
        // Each agent's log lines reach the terminal as they come, marked with the arm.
        agents
            .spawn(
                arm,
                cmd,
                &Options::default().tee_stderr(format!("[{arm}] ")),
            )
            .with_context(|| format!("cannot start the agent of arm {arm}"))?;
    }

    let setup = armada_motion::plan::Setup::new(&cell)?;
    let mut worst_mm: f64 = 0.0;
    let interrupted = ctrl_c_flag();
    let progress = Progress::new(duration, std::io::stderr().is_terminal());
    let master = cell.arms[cell.master].id.to_string();
    let deadline = Instant::now() + Duration::from_secs_f64(duration * 3.0 + 90.0);
    let failure: Option<String> = loop {
        std::thread::sleep(Duration::from_millis(50));
        if let Some((arm, status)) = agents.first_failure()? {
            break Some(format!("arm {arm} exited ({status})"));
        }
        if let Some(e) = monitor.with_log(|l| latest_error_mm(l, &cell, &setup, plan.time_scale)) {
            worst_mm = worst_mm.max(e);
        }
        let (done, fault, phase) = monitor.with_log(|l| {
            let done = cell
                .arms
                .iter()
                .all(|a| matches!(l.status(a.id.as_str()), Some((_, ArmState::Finished))));
            let fault = cell
                .arms
                .iter()
                .find_map(|a| match l.status(a.id.as_str()) {
                    Some((_, ArmState::Fault { code, reason })) => Some(format!(
                        "arm {} faulted ({}): {reason}",
                        a.id,
                        code.as_str()
                    )),
                    _ => None,
                });
            let phase = l
                .poses(&master, PoseSource::Measured)
                .last()
                .map(|(_, p)| p.stamp.phase_time);
            (done, fault, phase)
        });
        progress.update(phase.unwrap_or(-plan.approach), worst_mm);
        if done {
            break None;
        }
        if let Some(f) = fault {
            break Some(f);
        }
        if interrupted.load(Ordering::Relaxed) {
            let _ = monitor.send(Command::Hold {
                reason: "interrupted (Ctrl-C)".into(),
            });
            break Some("interrupted (Ctrl-C)".into());
        }
        if Instant::now() > deadline {
            break Some(format!(
                "the run did not finish within {:.0} s",
                duration * 3.0 + 90.0
            ));
        }
    };
    progress.finish();
    if failure.is_some() {
        // Everyone else holds first (they react by themselves); give them a moment to say so.
        let _ = monitor.wait_until(Duration::from_secs(2), "the group holds", |l| {
            cell.arms.iter().all(|a| {
                !l.alive.contains(a.id.as_str())
                    || matches!(
                        l.status(a.id.as_str()),
                        Some((
                            _,
                            ArmState::Holding { .. } | ArmState::Fault { .. } | ArmState::Finished
                        ))
                    )
            })
        });
    }
    monitor.send(Command::Shutdown)?;
    // Past the deadline the stragglers are killed; their reports are missing from the record.
    agents.wait_all(Duration::from_secs(15))?;
    let mut reports = BTreeMap::new();
    for a in &agents {
        match a.report() {
            Ok(r) => {
                reports.insert(a.name().to_string(), serde_json::to_value(&r)?);
            }
            // An arm that crashed or was killed has none.
            Err(SupervisorError::NoReport { .. }) => {}
            Err(e) => eprintln!("armada launch: {e}"),
        }
    }

    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(cell.name.as_str()));
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let messages = monitor.drain();
    let meta = Meta {
        cell_path: cell_path.clone(),
        agent_reports: reports,
    };
    record::write_csvs(&cell, &messages, &dir)?;
    record::write_mcap(&dir.join("run.mcap"), &messages, &meta)?;
    let report = record::write_report(&cell, &messages, &meta, &dir)?;
    for s in &report.slaves {
        println!(
            "{}: max |error| {:.3} mm (x {:.3}, y {:.3}, z {:.3}), {:.4}° (roll {:.4}, pitch {:.4}, yaw {:.4})",
            s.arm,
            s.max[..3].iter().fold(0.0f64, |m, v| m.max(v.abs())),
            s.max[0],
            s.max[1],
            s.max[2],
            s.max[3..].iter().fold(0.0f64, |m, v| m.max(v.abs())),
            s.max[3],
            s.max[4],
            s.max[5]
        );
    }
    println!("wrote {}", dir.display());
    match failure {
        None => Ok(()),
        Some(why) => Err(anyhow::Error::new(ArmFailed(why))),
    }
}

/// `armada report DIR`: regenerates the report from `DIR/run.mcap`.
pub fn report(args: &ReportArgs) -> anyhow::Result<()> {
    let (messages, meta) =
        record::read_mcap(&args.dir.join("run.mcap")).map_err(|e| input(format!("{e:#}")))?;
    let cell = Cell::load(&meta.cell_path)?;
    let report = record::write_report(&cell, &messages, &meta, &args.dir)?;
    println!(
        "report for {} ({} slaves) written to {}",
        report.cell,
        report.slaves.len(),
        args.dir.display()
    );
    Ok(())
}

/// A progress bar on a terminal, plain lines otherwise.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: f64,
    last_line: std::cell::Cell<Option<Instant>>,
}

impl Progress {
    fn new(total: f64, terminal: bool) -> Progress {
        let bar = terminal.then(|| {
            let b = indicatif::ProgressBar::new((total * 1000.0).max(1.0) as u64);
            if let Ok(style) = indicatif::ProgressStyle::with_template("{bar:40} {msg}") {
                b.set_style(style);
            }
            b
        });
        Progress {
            bar,
            total,
            last_line: std::cell::Cell::new(None),
        }
    }

    fn update(&self, phase: f64, worst_mm: f64) {
        let msg = format!(
            "phase {phase:7.3} s of {:.3} s, worst relative error so far {worst_mm:.3} mm",
            self.total
        );
        match &self.bar {
            Some(b) => {
                b.set_position(((phase.max(0.0)) * 1000.0) as u64);
                b.set_message(msg);
            }
            None => {
                if self
                    .last_line
                    .get()
                    .is_none_or(|t| t.elapsed() > Duration::from_secs(1))
                {
                    eprintln!("armada launch: {msg}");
                    self.last_line.set(Some(Instant::now()));
                }
            }
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish();
        }
    }
}

/// The largest position error (mm) of any slave's latest measured TCP against its constraint on
/// its leader's measured TCP of the same control period, from the newest messages only.
fn latest_error_mm(
    log: &armada_agent::Log,
    cell: &Cell,
    setup: &armada_motion::plan::Setup,
    scale: f64,
) -> Option<f64> {
    use armada_protocol::Message;
    // Newest measured pose per arm and phase, from the tail of the log.
    let mut latest: BTreeMap<(String, i64), nalgebra::Isometry3<f64>> = BTreeMap::new();
    let mut newest: BTreeMap<String, (i64, f64)> = BTreeMap::new();
    for r in log.messages.iter().rev().take(400) {
        if let Message::PoseSample(p) = &r.message
            && p.source == PoseSource::Measured
            && p.stamp.phase_time >= 0.0
            && let Some(pose) = armada_agent::from_wire_pose(&p.pose)
        {
            let key = (p.stamp.phase_time * 1e9).round() as i64;
            latest
                .entry((p.arm.as_str().to_string(), key))
                .or_insert(pose);
            newest
                .entry(p.arm.as_str().to_string())
                .or_insert((key, p.stamp.phase_time));
        }
    }
    let mut worst: Option<f64> = None;
    for (i, arm) in cell.arms.iter().enumerate() {
        let armada_motion::Role::Slave { leader, .. } = &arm.role else {
            continue;
        };
        let Some((key, phase)) = newest.get(arm.id.as_str()) else {
            continue;
        };
        let l = &cell.arms[*leader];
        let (Some(mine), Some(theirs)) = (
            latest.get(&(arm.id.to_string(), *key)),
            latest.get(&(l.id.to_string(), *key)),
        ) else {
            continue;
        };
        let u = setup.path.sample(*phase, scale).progress;
        let Some(constraint) = setup.constraint(i, &(l.base * theirs), u) else {
            continue;
        };
        let (p, _) = armada_motion::pose::relative_error(&constraint, &(arm.base * mine));
        let e = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() * 1e3;
        worst = Some(worst.map_or(e, |w: f64| w.max(e)));
    }
    worst
}
