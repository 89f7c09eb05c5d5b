//! ABB Externally Guided Motion (EGM), joint mode: the [`EgmDriver`] that guides an arm on an
//! IRB controller, and the [`EgmEmulator`] that plays the controller for tests.
//!
//! The protocol (ABB's `egm.proto`, [`proto`]): the controller's EGM UC device sends an
//! `EgmRobot` datagram every EGM cycle (4 ms by default) to the sensor (here, the agent); the
//! sensor answers each with an `EgmSensor` whose `planned.joints` the robot moves to at its
//! next cycle. Joints are in degrees on the wire and rad in armada: [`EgmSession`] converts.
//!
//! - [`proto`]: the messages, as prost derive structs (no `protoc` at build time).
//! - [`EgmSession`]: one datagram in, one correction out; no sockets (benched).
//! - [`EgmDriver`]: the session on a UDP socket and a receive thread, behind
//!   [`ArmDriver`](crate::drivers::ArmDriver).
//! - [`EgmEmulator`]: the controller's side with a [`SimServo`](crate::drivers::SimServo)
//!   behind it, and loss, jitter, delay, silence and motors-off to inject.
//!
//! docs/DRIVERS.md describes the robot's set-up.

mod driver;
mod emulator;
pub mod proto;
mod session;

pub use crate::drivers::plan::{MAX_COMMANDS, Plan};
pub use driver::{DEFAULT_DELAY, DEFAULT_STOP_HOLD, DEFAULT_TIMEOUT, EgmConfig, EgmDriver};
pub use emulator::{CONVERGENCE_DEG, EgmEmulator, EgmEmulatorConfig};
pub use session::{DEFAULT_CYCLE, EgmSession, MAX_DATAGRAM, Rejected, RobotStatus};
