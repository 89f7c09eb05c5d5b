//! The one error type of this crate.

use armada_motion::MotionError;
use armada_protocol::ProtocolError;

/// What can stop an agent or a monitor.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum AgentError {
    /// The cell could not be read, or its plan failed preflight.
    #[error(transparent)]
    Cell(#[from] MotionError),
    /// The arm id is not in the cell.
    #[error("arm `{arm}` is not in cell {cell}; arms are: {}", .arms.join(", "))]
    UnknownArm {
        /// The arm asked for.
        arm: String,
        /// The cell file.
        cell: String,
        /// The arms the cell has.
        arms: Vec<String>,
    },
    /// A name could not be used as a key-expression segment, or a message could not be encoded.
    #[error(transparent)]
    Protocol(#[from] ProtocolError),
    /// Zenoh refused something (opening the session, declaring a key, publishing).
    #[error("zenoh: {what}: {detail}")]
    Zenoh {
        /// What was being done.
        what: &'static str,
        /// Zenoh's message.
        detail: String,
    },
    /// A Zenoh option is malformed.
    #[error("zenoh option {option}: {detail}")]
    ZenohOption {
        /// The option (`--listen`, `--connect`, `--config`).
        option: &'static str,
        /// What is wrong.
        detail: String,
    },
    /// Waiting for something took longer than allowed.
    #[error("timed out after {seconds} s waiting for {what}")]
    Timeout {
        /// What was awaited.
        what: String,
        /// How long, s.
        seconds: f64,
    },
    /// A file the agent reads or writes (timing records) failed.
    #[error("{path}: {detail}")]
    Io {
        /// The file (with `:line` where one is known).
        path: String,
        /// What went wrong.
        detail: String,
    },
    /// The arm faulted (the group holds); the run ends with this error.
    #[error("arm `{arm}` faulted ({code}): {reason}")]
    Faulted {
        /// The arm.
        arm: String,
        /// Fault class name (see `armada_protocol::FaultCode::as_str`).
        code: &'static str,
        /// Details.
        reason: String,
    },
}

/// Zenoh errors are boxed trait objects; keep their text and say what we were doing.
pub(crate) fn zenoh_err(what: &'static str) -> impl FnOnce(zenoh::Error) -> AgentError {
    move |e| AgentError::Zenoh {
        what,
        detail: e.to_string(),
    }
}
