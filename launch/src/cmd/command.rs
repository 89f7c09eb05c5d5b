//! `armada command`: an operator's group command (hold, resume, shutdown) to a running cell.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context as _;
use armada_agent::Monitor;
use armada_protocol::Command;
use clap::{Args, ValueEnum};

use super::agent::zenoh_options;
use super::operator::OperatorArgs;
use crate::cli::ZenohArgs;
use crate::exit::input;

/// Which group command to send.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Action {
    /// Every arm stops along its path and holds (`Command::Hold`).
    Hold,
    /// Continue after a hold (`Command::Resume`; refused after a fault, see PROTOCOL.md §6.7).
    Resume,
    /// Every agent stops and exits (`Command::Shutdown`).
    Shutdown,
}

/// `armada command`.
#[derive(Debug, Args)]
pub struct CommandArgs {
    /// The command.
    #[arg(value_enum, value_name = "COMMAND")]
    pub action: Action,
    /// The cell file (TOML) of the running group.
    #[arg(long, value_name = "CELL")]
    pub cell: PathBuf,
    /// The reason a hold gives (shown in every arm's status).
    #[arg(
        long,
        value_name = "TEXT",
        default_value = "operator hold (armada command)"
    )]
    pub reason: String,
    /// How long to wait for every arm's agent to be in reach before sending, s.
    #[arg(long, value_name = "SECONDS", default_value_t = 3.0)]
    pub wait: f64,
    /// Zenoh options: connect to the agents (or a launcher or router that reaches them).
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// The operator identity in a secured cell.
    #[command(flatten)]
    pub operator: OperatorArgs,
}

/// Sends the command once every arm is in reach (or `--wait` is over) and prints which arms it
/// reached; an error (exit 1) if none was.
pub fn run(args: &CommandArgs) -> anyhow::Result<()> {
    let cell = armada_motion::Cell::load(&args.cell)?;
    if !(args.wait.is_finite() && args.wait >= 0.0) {
        return Err(input(format!(
            "--wait: {} is not a duration in seconds",
            args.wait
        )));
    }
    let mut options = zenoh_options(&args.zenoh);
    options.security = args.operator.security(&cell)?;
    let monitor = Monitor::open(cell.name.as_str(), &options)?;
    let arms: Vec<String> = cell.arms.iter().map(|a| a.id.to_string()).collect();
    // Peers do not relay, so an arm whose liveliness token we see is one we talk to directly.
    let _ = monitor.wait_until(
        Duration::from_secs_f64(args.wait),
        "every arm in reach",
        |l| arms.iter().all(|a| l.alive.contains(a)),
    );
    let (reached, missing): (Vec<String>, Vec<String>) = monitor.with_log(|l| {
        arms.iter()
            .cloned()
            .partition(|a: &String| l.alive.contains(a))
    });
    if reached.is_empty() {
        anyhow::bail!(
            "no agent of cell {} in reach within {} s (check --connect)",
            cell.name,
            args.wait
        );
    }
    let (name, command) = match args.action {
        Action::Hold => (
            "hold",
            Command::Hold {
                reason: args.reason.clone(),
            },
        ),
        Action::Resume => ("resume", Command::Resume),
        Action::Shutdown => ("shutdown", Command::Shutdown),
    };
    monitor
        .send(command)
        .with_context(|| format!("sending {name} to cell {}", cell.name))?;
    // The command is reliable and blocking; give the session a moment to flush it.
    std::thread::sleep(Duration::from_millis(300));
    let mut line = format!(
        "{name} sent to cell {}; reached: {}",
        cell.name,
        reached.join(", ")
    );
    if !missing.is_empty() {
        line.push_str(&format!("; not in reach: {}", missing.join(", ")));
    }
    println!("{line}");
    Ok(())
}
