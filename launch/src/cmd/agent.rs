//! `armada agent` and `armada disturb`.

use std::os::unix::process::CommandExt as _;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use armada_agent::{AGENT_ZENOH_RUNTIME, AgentConfig, Monitor, Outcome, ZenohOptions};
use armada_protocol::{ArmId, Command};

use super::parse;
use crate::cli::{AgentArgs, DisturbArgs, ZenohArgs};
use crate::exit::input;

/// The Zenoh options of a subcommand.
pub fn zenoh_options(z: &ZenohArgs) -> ZenohOptions {
    ZenohOptions {
        listen: z.listen.clone(),
        connect: z.connect.clone(),
        config: z.config.clone(),
        security: None,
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
    cfg.start_timeout = seconds(args.start_timeout, "--start-timeout")?;
    cfg.linger = seconds(args.linger, "--linger")?;
    cfg.until = args.until;
    cfg.hang_at = args.hang_at;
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
    if let Outcome::Faulted { code, reason } = &report.outcome {
        return Err(anyhow::Error::new(Faulted(format!(
            "arm {} faulted ({code}): {reason}",
            report.arm
        ))));
    }
    Ok(())
}

/// An agent run that ended in a fault (exit status 5).
#[derive(Debug)]
pub struct Faulted(pub String);

impl std::fmt::Display for Faulted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Faulted {}

/// Sends a disturbance command to a running cell.
pub fn disturb(args: &DisturbArgs) -> anyhow::Result<()> {
    let cell = armada_motion::Cell::load(&args.cell)?;
    if cell.arm(&args.arm).is_none() {
        return Err(input(format!(
            "--arm: `{}` is not an arm of {}",
            args.arm,
            args.cell.display()
        )));
    }
    let offset = parse::numbers(&args.offset, "--offset")?;
    let [x, y, z] = offset[..] else {
        return Err(input("--offset: expected x,y,z"));
    };
    if !(args.duration.is_finite() && args.duration > 0.0) {
        return Err(input(format!(
            "--duration: {} s must be positive",
            args.duration
        )));
    }
    let mut options = zenoh_options(&args.zenoh);
    // A secured cell: the operator's identity (the launcher's certificate by default).
    options.security = args.operator.security(&cell)?;
    let monitor = Monitor::open(cell.name.as_str(), &options)?;
    // Give the session a moment to meet its peers before publishing.
    std::thread::sleep(Duration::from_millis(500));
    monitor.send(Command::Disturb {
        arm: ArmId::new(args.arm.clone())?,
        offset: [x, y, z],
        duration: args.duration,
    })?;
    std::thread::sleep(Duration::from_millis(200));
    println!("disturbance sent to {}", args.arm);
    Ok(())
}
