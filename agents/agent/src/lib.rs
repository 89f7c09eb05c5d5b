//! # armada-agent
//!
//! The process that runs one arm: every manipulator of a cell is an independent agent that
//! subscribes to its leader's pose key over Zenoh, computes its own constrained pose with the
//! coupling law, solves its own IK, checks its limits and drives its arm. Adding a slave is
//! launching one more agent; nothing in the master knows how many slaves exist.
//!
//! - [`run`]: one arm's agent (what `armada agent --cell CELL --arm ID` runs).
//! - [`ArmDriver`]: the hardware seam, with [`SimServo`] (a second-order servo with delay and
//!   noise) in-tree; real drivers implement the same trait.
//! - [`Schedule`]: the group's time law at run time (hold brakes it along the path, resume
//!   restarts it, a speed request caps it).
//! - [`timing`]: per-sample publish / receive / use records for benchmarks.
//! - [`Monitor`]: watches a cell's traffic and sends group commands (the launcher's and the
//!   tests' view of a run).
//! - [`ZenohOptions`], [`SessionSecurity`]: how every armada process opens its session; a cell
//!   with `[security] tls = true` gets QUIC with mutual TLS and access control (`docs/SECURITY.md`).
//!
//! ```no_run
//! use std::sync::atomic::AtomicBool;
//! use armada_agent::{run, AgentConfig, Monitor};
//!
//! # fn main() -> Result<(), armada_agent::AgentError> {
//! let hub = Monitor::hub("paper-circle")?;               // listens on a free loopback port
//! let mut cfg = AgentConfig::new("launch/cells/paper-circle.toml", "r2");
//! cfg.zenoh.connect = vec![hub.endpoint().unwrap_or_default().to_string()];
//! let report = run(&cfg, &AtomicBool::new(false))?;     // blocks until the run ends
//! println!("{} ticks, {} missed", report.ticks, report.missed_periods);
//! # Ok(()) }
//! ```
//!
//! Timing: the master publishes each pose `preview` periods before the wall-clock time it is
//! for, and every arm executes each pose at that time, so transport delay does not become
//! relative-pose error. Faults (IK, limits, stale or lost peers) put the whole group into a
//! controlled hold within two control periods of their detection.

mod agent;
mod catch_up;
mod clock;
mod control;
mod ctx;
mod disturbance;
pub mod drivers;
mod error;
mod events;
mod faults;
mod homing;
mod join;
mod monitor;
mod proximity;
mod report;
mod role;
mod schedule;
mod security;
mod session;
mod stats;
mod telemetry;
pub mod timing;
mod wire;
mod wiring;

pub use agent::{AgentConfig, run};
pub use clock::unix_nanos;
pub use drivers::{ArmDriver, DriverError, JointState, SimServo, SimServoConfig};
pub use error::AgentError;
pub use monitor::{Inbox, Log, Monitor, Received};
pub use report::{Outcome, RunReport};
pub use schedule::BRAKE_TIME;
pub use schedule::Schedule;
pub use security::{
    DevCertificates, LOOPBACK_NAMES, SessionSecurity, write_dev_certificates,
    write_operator_certificate,
};
pub use session::{
    AGENT_ZENOH_RUNTIME, Mode, SECURE_SCHEME, ZenohOptions, free_loopback_endpoint,
    free_loopback_secure_endpoint,
};
pub use stats::{MAX_SAMPLES, RESERVOIR, Samples, Summary};
pub use telemetry::JOINTS_PERIOD;
pub use wire::{from_wire_pose, to_wire_pose};
pub use wiring::links;
