//! # armada-supervisor
//!
//! Runs armada's child processes — one `armada agent` per arm under `armada launch` and
//! `armada bench`, any `armada` subcommand in the end-to-end tests — and keeps them in hand:
//!
//! - [`AgentProcess`]: starts a [`std::process::Command`] (so a caller can wrap it in
//!   `ip netns exec`, `chrt`, set its environment or directory) under a name such as the arm
//!   id. One thread per pipe reads stdout and stderr line by line *while* the child runs, so a
//!   child printing more than a pipe holds never blocks; the lines are kept in buffers bounded
//!   in bytes ([`Options`]), and stderr can be forwarded to the parent's stderr with a prefix.
//!   [`AgentProcess::wait_deadline`] waits for the exit or kills at the deadline;
//!   [`AgentProcess::kill`] kills and reaps; dropping the handle kills and reaps too, so no
//!   zombie and no orphan is left behind.
//! - [`AgentProcess::report`]: the agent's run report — the last JSON line of its stdout —
//!   as the typed [`armada_agent::RunReport`], or an error naming the process and the line.
//! - [`Supervisor`]: a group of processes with one deadline for all; the stragglers are killed.
//! - [`SupervisorError`]: every failure, with the process's name and pid.
//!
//! ```no_run
//! use std::process::Command;
//! use std::time::Duration;
//! use armada_supervisor::{AgentProcess, Options};
//!
//! # fn main() -> Result<(), armada_supervisor::SupervisorError> {
//! let mut cmd = Command::new("armada");
//! cmd.args(["agent", "--cell", "launch/cells/chain.toml", "--arm", "r1"]);
//! let mut agent = AgentProcess::spawn_with("r1", cmd, &Options::default().tee_stderr("[r1] "))?;
//! let status = agent.wait_deadline(Duration::from_secs(60))?; // killed and reaped past 60 s
//! let report = agent.report()?;                                // the typed RunReport
//! println!("{status}: {} ticks, {} missed", report.ticks, report.missed_periods);
//! # Ok(()) }
//! ```

mod error;
mod group;
mod lines;
mod process;

pub use armada_agent::RunReport;
pub use error::SupervisorError;
pub use group::Supervisor;
pub use process::{AgentProcess, Options};
