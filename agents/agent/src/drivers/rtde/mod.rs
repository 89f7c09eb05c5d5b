//! Universal Robots Real-Time Data Exchange (RTDE) with a `servoj` control script: the
//! [`RtdeDriver`] that guides a UR arm (CB3 or e-Series), and the [`RtdeEmulator`] that plays
//! the controller for tests.
//!
//! The protocol (UR's RTDE guide, support article 22229; [`proto`]): the client connects to
//! TCP 30004, agrees protocol version 2, asks the controller's version, sets up an output
//! recipe (the variables the controller sends, and how often) and an input recipe (the
//! registers the client writes), and starts; the controller then sends one data package per
//! update (500 Hz on e-Series, 125 Hz on CB3), and the client answers each with an input
//! package. The motion itself is a URScript program ([`script`]) sent to the secondary
//! interface (TCP 30002): it reads the joint registers and runs `servoj` every period, with
//! an RTDE watchdog that stops it when the agent goes silent.
//!
//! - [`proto`]: packets, data types, recipes, the TCP stream decoder; no sockets.
//! - [`variables`]: the variables table and the `robot_mode` / `safety_mode` /
//!   `runtime_state` values.
//! - [`script`]: the `servoj` program's text, and its parser (for the emulator).
//! - [`RtdeSession`]: one data package in, one input package out; no sockets (benched).
//! - [`RtdeDriver`]: the handshake, the script, the session on a TCP socket and a receive
//!   thread, behind [`ArmDriver`](crate::drivers::ArmDriver).
//! - [`RtdeEmulator`]: the controller's side with a [`SimServo`](crate::drivers::SimServo)
//!   behind it, and jitter, delay, silence and a protective stop to inject.
//!
//! docs/DRIVERS.md describes the robot's set-up.

mod driver;
mod emulator;
pub mod proto;
pub mod script;
mod session;
#[cfg(test)]
mod tests;
pub mod variables;

pub use driver::{
    DEFAULT_STOP_HOLD, DEFAULT_TIMEOUT, MAX_PACKET, RTDE_PORT, RtdeConfig, RtdeDriver, SCRIPT_PORT,
    servoj_lag,
};
pub use emulator::{MAX_CLIENTS, RtdeEmulator, RtdeEmulatorConfig};
pub use session::{DOF, Rejected, RobotStatus, RtdeSession, input_names, output_names};
