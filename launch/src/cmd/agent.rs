//! `armada agent`, and the Zenoh options every networked subcommand shares.

use std::os::unix::process::CommandExt as _;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use armada_agent::{AGENT_ZENOH_RUNTIME, AgentConfig, Outcome, ZenohOptions};

use crate::cli::{AgentArgs, ZenohArgs};
use crate::exit::input;

/// The Zenoh options of a subcommand.
pub fn zenoh_options(z: &ZenohArgs) -> ZenohOptions {
    ZenohOptions {
        listen: z.listen.clone(),
        connect: z.connect.clone(),
        config: z.config.clone(),
        security: None,
        mode: Default::default(),
        links_only: false,
        connect_timeout: None,
    }
}

fn seconds(v: f64, flag: &str) -> anyhow::Result<Duration> {
    if v.is_finite() && v >= 0.0 {
        Ok(Duration::from_secs_f64(v))
    } else {
        Err(input(format!("{flag}: {v} is not a duration in seconds")))
    }
}

/// Re-executes this process (same pid, arguments and scheduling) with `ZENOH_RUNTIME` set to
/// [`AGENT_ZENOH_RUNTIME`] when the variable is unset. Zenoh reads it once, at its first use;
/// changing the environment of a running process is not sound, hence the exec. Returns only
/// when the variable is already set or the exec failed (then Zenoh's default runtimes are
/// used, with a warning).
fn exec_with_agent_runtime() {
    if std::env::var_os("ZENOH_RUNTIME").is_some() {
        return;
    }
    // `/proc/self/exe` is this very binary even if its file was replaced since the start.
    let exe = match std::path::Path::new("/proc/self/exe").exists() {
        true => std::path::PathBuf::from("/proc/self/exe"),
        false => match std::env::current_exe() {
            Ok(exe) => exe,
            Err(e) => {
                tracing::error!(error = %e, "own executable not found; Zenoh's default runtimes");
                return;
            }
        },
    };
    let mut argv = std::env::args_os();
    let mut cmd = std::process::Command::new(exe);
    if let Some(arg0) = argv.next() {
        cmd.arg0(arg0);
    }
    let err = cmd
        .args(argv)
        .env("ZENOH_RUNTIME", AGENT_ZENOH_RUNTIME)
        .exec();
    tracing::error!(error = %err, "re-exec with one Zenoh runtime failed; Zenoh's defaults");
}

/// Runs one arm; prints its report as one line of JSON; exit 5 if it faulted.
pub fn run(args: &AgentArgs) -> anyhow::Result<()> {
    exec_with_agent_runtime();
    let mut cfg = AgentConfig::new(&args.cell, &args.arm);
    cfg.zenoh = zenoh_options(&args.zenoh);
    cfg.zenoh.links_only = args.no_gossip;
    cfg.start_timeout = seconds(args.start_timeout, "--start-timeout")?;
    cfg.linger = seconds(args.linger, "--linger")?;
    cfg.until = args.until;
    cfg.hang_at = args.hang_at;
    if let (Some(at), Some(seconds)) = (args.stall_at, args.stall_for) {
        if !(seconds.is_finite() && (0.0..=60.0).contains(&seconds)) {
            return Err(crate::exit::input(format!(
                "--stall-for: {seconds} is outside [0, 60] s"
            )));
        }
        cfg.stall_at = Some((at, seconds));
    }
    if let (Some(at), Some(seconds)) = (args.withhold_at, args.withhold_for) {
        if !(seconds.is_finite() && (0.0..=60.0).contains(&seconds)) {
            return Err(crate::exit::input(format!(
                "--withhold-for: {seconds} is outside [0, 60] s"
            )));
        }
        cfg.withhold = Some((at, seconds));
    }
    cfg.crash_at = args.crash_at;
    cfg.calibration_error = args.calibration_error;
    cfg.timing = args.timing.clone();
    cfg.follow_latest = args.follow_latest;
    let stop = AtomicBool::new(false);
    let report = match armada_agent::run(&cfg, &stop) {
        Ok(report) => report,
        Err(e @ armada_agent::AgentError::InjectedCrash { .. }) => {
            // The crash the tests asked for: no report, the status a crashing process has.
            tracing::error!("{e}");
            std::process::exit(101);
        }
        Err(e) => return Err(e.into()),
    };
    println!("{}", serde_json::to_string(&report)?);
    match &report.outcome {
        Outcome::Faulted { code, reason } => Err(anyhow::Error::new(Faulted(format!(
            "arm {} faulted ({code}): {reason}",
            report.arm
        )))),
        Outcome::Held { by, reason } => Err(anyhow::Error::new(Held(format!(
            "arm {} ended holding (asked by {by}): {reason}",
            report.arm
        )))),
        Outcome::Finished | Outcome::Shutdown | Outcome::Left => Ok(()),
    }
}

/// An agent run that ended while its group held (exit status 8).
#[derive(Debug)]
pub struct Held(pub String);

impl std::fmt::Display for Held {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Held {}

/// An agent run that ended in a fault (exit status 5).
#[derive(Debug)]
pub struct Faulted(pub String);

impl std::fmt::Display for Faulted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Faulted {}
