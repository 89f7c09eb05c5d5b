//! The one error type of this crate.

use std::time::Duration;

/// What can go wrong while supervising a child process.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SupervisorError {
    /// The operating system refused to start the program.
    #[error("cannot start {name} ({program}): {source}")]
    Spawn {
        /// The process's name (an arm id, a test's label).
        name: String,
        /// The program that was to run, as given to the `Command`.
        program: String,
        /// Why it could not start.
        source: std::io::Error,
    },
    /// A thread reading one of the child's pipes could not be started (the child is killed).
    #[error("cannot start the {pipe} reader of {name}: {source}")]
    Reader {
        /// The process's name.
        name: String,
        /// `stdout` or `stderr`.
        pipe: &'static str,
        /// Why the thread could not start.
        source: std::io::Error,
    },
    /// Waiting for the child or signalling it failed.
    #[error("{name} (pid {pid}): cannot {what}: {source}")]
    Wait {
        /// The process's name.
        name: String,
        /// Its process id.
        pid: u32,
        /// `wait for it` or `kill it`.
        what: &'static str,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The child did not exit by its deadline; it has been killed and reaped.
    #[error("{name} (pid {pid}) did not exit within {:.3} s; killed", .after.as_secs_f64())]
    Timeout {
        /// The process's name.
        name: String,
        /// Its process id (no longer running).
        pid: u32,
        /// How long it was given.
        after: Duration,
    },
    /// The child's last JSON line on stdout is not a run report.
    #[error("{name}: stdout line {line} is not a run report ({source}): {text}")]
    BadReport {
        /// The process's name.
        name: String,
        /// The line's number on the child's stdout, from 1.
        line: usize,
        /// The line itself (its first 200 characters).
        text: String,
        /// What the JSON parser said.
        source: serde_json::Error,
    },
    /// The child printed no JSON line on stdout.
    #[error("{name} printed no run report (no JSON line among its {lines} stdout lines)")]
    NoReport {
        /// The process's name.
        name: String,
        /// How many lines it did print.
        lines: usize,
    },
}
