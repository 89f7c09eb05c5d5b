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
    /// A session identity that is neither an arm of the cell nor the launcher.
    #[error("identity `{identity}` is not in cell {cell}; identities are: {}", .identities.join(", "))]
    UnknownIdentity {
        /// The identity asked for.
        identity: String,
        /// The cell file.
        cell: String,
        /// The identities the cell has (its arm ids and the launcher's).
        identities: Vec<String>,
    },
    /// A certificate or key of a secured cell is missing or unusable.
    #[error(
        "{}: {detail} (the cell's security is on; `armada certs CELL` writes the development certificates)",
        .path.display()
    )]
    Certificate {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong with it.
        detail: String,
    },
    /// Writing the development certificates would replace existing files.
    #[error("refusing to overwrite {}; `armada certs --force` replaces them", .paths.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "))]
    CertificatesExist {
        /// The files that are already there.
        paths: Vec<std::path::PathBuf>,
    },
    /// `armada certs --operator NAME` for a name the cell's `[security] operators` does not
    /// list (the access-control list would grant its certificate nothing).
    #[error("operator `{name}` is not in `[security] operators` of {cell} (operators: {}); add it there first", if .operators.is_empty() { "none".to_string() } else { .operators.join(", ") })]
    UnknownOperator {
        /// The name asked for.
        name: String,
        /// The cell file.
        cell: String,
        /// The operator names the cell lists.
        operators: Vec<String>,
    },
    /// A certificate could not be generated (an unusable subject name, a signing failure).
    #[error("cannot make the certificate of `{identity}`: {detail}")]
    CertificateGeneration {
        /// The identity (common name) being certified, or `CA`.
        identity: String,
        /// What the certificate library said.
        detail: String,
    },
    /// A name to certify is neither an IP address nor a DNS name.
    #[error("`{name}` cannot be a certificate's subject alternative name: {detail}")]
    CertificateName {
        /// The name given.
        name: String,
        /// What is wrong with it.
        detail: &'static str,
    },
    /// A file could not be written.
    #[error("cannot write {}: {source}", .path.display())]
    Write {
        /// The file or directory.
        path: std::path::PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// An endpoint other than `quic/` was given for a cell whose security is on.
    #[error(
        "zenoh option {option}: `{endpoint}` is not a quic/ endpoint (QUIC: TLS 1.3 with the cell's certificates), and cell {cell} has its security on"
    )]
    InsecureEndpoint {
        /// The option (`--listen`, `--connect`).
        option: &'static str,
        /// The endpoint given.
        endpoint: String,
        /// The cell's name.
        cell: String,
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
    /// Test fault injection (`AgentConfig::crash_at`): the agent stopped at once, as a crash
    /// would, without braking or telling the group (its peers see its liveliness go).
    #[error("crashed on purpose at phase {phase:.3} s (test fault injection)")]
    InjectedCrash {
        /// The phase time reached, s.
        phase: f64,
    },
}

/// Zenoh errors are boxed trait objects; keep their text and say what we were doing.
pub(crate) fn zenoh_err(what: &'static str) -> impl FnOnce(zenoh::Error) -> AgentError {
    move |e| AgentError::Zenoh {
        what,
        detail: e.to_string(),
    }
}
