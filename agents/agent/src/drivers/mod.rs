//! The hardware seam: the [`ArmDriver`] trait every arm is driven through, and the drivers
//! that implement it.
//!
//! - [`SimServo`] (`sim.rs`): the simulated arm every cell drives unless its `driver` table says
//!   otherwise.
//! - [`egm::EgmDriver`] (`egm/`): an ABB arm over Externally Guided Motion, and
//!   [`egm::EgmEmulator`], the controller's side for tests.
//! - [`rtde::RtdeDriver`] (`rtde/`): a Universal Robots arm over RTDE with a `servoj` control
//!   script, and [`rtde::RtdeEmulator`], the controller's side for tests.
//!
//! A driver owns the link to one arm. The agent talks to it in four verbs, in this order:
//! [`connect`](ArmDriver::connect) (wait for the arm's first state), then every control period
//! [`command`](ArmDriver::command) (the joints the arm must reach at a wall-clock execution
//! time) and [`read`](ArmDriver::read) (the latest measured state, stamped with the time it
//! describes), with [`health`](ArmDriver::health) asked each period, and finally
//! [`stop`](ArmDriver::stop). A driver that talks to a controller on its own cycle (ABB EGM at
//! 4 ms, UR RTDE at 2 ms) samples the stamped commands it was given at that cycle's times.

mod common;
pub mod egm;
mod plan;
pub mod rtde;
mod sim;

use std::time::Duration;

pub use plan::{MAX_COMMANDS, Plan};
pub use sim::{SimServo, SimServoConfig};

/// Measured joint state, stamped with the wall-clock time it describes.
#[derive(Debug, Clone, PartialEq)]
pub struct JointState {
    /// Positions, rad (or m).
    pub positions: Vec<f64>,
    /// Velocities, rad/s (or m/s).
    pub velocities: Vec<f64>,
    /// The time the state describes, ns since the Unix epoch.
    pub stamp: u64,
}

/// What a driver can fail with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DriverError {
    /// The command has the wrong number of joints.
    #[error("driver expects {expected} joints, got {got}")]
    WrongJointCount {
        /// Joints of the arm.
        expected: usize,
        /// Joints given.
        got: usize,
    },
    /// A commanded value is not finite.
    #[error("commanded joint {joint} is not finite")]
    NonFinite {
        /// 0-based joint index.
        joint: usize,
    },
    /// The driver is stopped and accepts no commands until restarted.
    #[error("driver is stopped")]
    Stopped,
    /// The arm sent no state within the time allowed.
    #[error("no state from the arm within {seconds} s ({detail})")]
    Silent {
        /// How long the driver waited, s.
        seconds: f64,
        /// What it was waiting on (a port, a host).
        detail: String,
    },
    /// The arm or its controller reports that it cannot move (motors off, a protective stop,
    /// its program stopped).
    #[error("the arm cannot move: {reason}")]
    Arm {
        /// The controller's reason, as it reported it.
        reason: String,
    },
    /// The cell asks for a driver this build cannot drive yet.
    #[error("driver kind `{kind}` is not available in this build ({detail})")]
    Unsupported {
        /// The cell's `driver.kind`.
        kind: &'static str,
        /// What to use instead.
        detail: &'static str,
    },
    /// The controller refused what the driver asked for (a protocol version, a variable it
    /// does not have or another client holds, an update rate above its own).
    #[error("the controller refused {what}: {detail}")]
    Refused {
        /// What was asked for.
        what: &'static str,
        /// The controller's answer, or why the request cannot be met.
        detail: String,
    },
    /// The link to the controller failed (a socket error).
    #[error("link to the controller: {what}: {detail}")]
    Link {
        /// What was being done.
        what: &'static str,
        /// The operating system's message.
        detail: String,
    },
}

/// An arm that takes joint position commands stamped with their execution time.
///
/// Each call's contract:
/// - [`connect`](Self::connect) blocks until the arm's first state arrives (at most `timeout`)
///   and returns it; the agent is not ready before it returns.
/// - [`command`](Self::command) gives the joints the arm must be at at wall-clock time `at`.
///   Successive calls carry increasing `at`; a driver on its own cycle interpolates between
///   them and never extrapolates past the newest.
/// - [`read`](Self::read) returns the newest measured state, stamped with the time it describes.
/// - [`health`](Self::health) is `Ok` while the arm can follow commands, and the reason once it
///   cannot (the agent then faults with [`DriverError`]'s text).
/// - [`stop`](Self::stop) brings the arm to a controlled standstill where it is; later commands
///   fail with [`DriverError::Stopped`]. The agent brakes along the path before it stops.
pub trait ArmDriver: Send {
    /// Number of joints.
    fn dof(&self) -> usize;
    /// Waits for the arm's first state (at most `timeout`) and returns it.
    fn connect(&mut self, timeout: Duration) -> Result<JointState, DriverError>;
    /// Commands the joints the arm must reach at `at`, ns since the Unix epoch.
    fn command(&mut self, positions: &[f64], at: u64) -> Result<(), DriverError>;
    /// The newest measured joint state.
    fn read(&mut self) -> JointState;
    /// `Ok` while the arm follows commands; the reason once it cannot.
    fn health(&self) -> Result<(), DriverError>;
    /// Stops the arm where it is; later commands fail with `Stopped`.
    fn stop(&mut self);
    /// The time from a command's execution time to the arm's measured motion, s (a filter, a
    /// lookahead, a servo delay). The agent commands this much ahead.
    fn delay(&self) -> f64 {
        0.0
    }
    /// How far past the present the driver samples its stamped commands, s: a driver on its
    /// controller's cycle answers each robot message with the commands for the robot's next
    /// cycle (EGM: one cycle; RTDE: one update period), so the newest command must be stamped
    /// at least this far ahead. The simulated servo steps at each command: 0.
    fn horizon(&self) -> f64 {
        0.0
    }
    /// Packets refused on the link to the controller so far (garbage, a second sender).
    fn bad_packets(&self) -> u64 {
        0
    }
    /// An external displacement of the joints (a push, a jog) on top of what is commanded; the
    /// simulated driver adds it to its physical position. Real arms ignore it.
    fn set_external_offset(&mut self, _offset: &[f64]) {}
}

/// Extra margin of the lead over a driver's delay and horizon, s, besides the stall reserve:
/// the control loop's own lateness (a tick a millisecond late) must not leave a controller's
/// cycle without a command.
pub const LEAD_MARGIN: f64 = 0.002;

/// A driver's timing as its cell table declares it: how long the arm takes to follow a
/// command, and how far past the present the driver samples commands. Every agent knows every
/// arm's timing from the cell file, so the master can publish its plan far enough ahead for
/// the arm that needs it most.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// Command-to-motion delay, s ([`ArmDriver::delay`]): each command is stamped this much
    /// before the time its pose is for.
    pub delay: f64,
    /// Sampling horizon, s ([`ArmDriver::horizon`]); 0 for a driver that steps at each
    /// command (the simulated servo).
    pub horizon: f64,
}

impl Timing {
    /// How many control periods of `period` s ahead of its loop's time an arm computes its
    /// poses: enough that, after stamping each command `delay` early, the newest command is
    /// still `horizon` past the present until the next period, plus [`LEAD_MARGIN`], plus a
    /// `reserve` (s) of commands for a stall of the loop shorter than the one that faults
    /// `host_stall` (the cell's `deadline`): a stall the agent rides out never leaves the
    /// robot without its commands. A driver that steps at each command needs none: it is
    /// commanded `delay` in the past.
    pub fn lead_periods(&self, period: f64, reserve: f64) -> u32 {
        if self.horizon <= 0.0 || period <= 0.0 {
            return 0;
        }
        let ahead = self.delay + self.horizon + period + LEAD_MARGIN + reserve.max(0.0);
        (ahead / period).ceil() as u32
    }
}

/// The timing an arm's `driver` table declares (the drivers' defaults where it says nothing).
pub fn declared_timing(spec: &armada_motion::driver::DriverSpec) -> Timing {
    use armada_motion::driver::DriverSpec;
    match spec {
        DriverSpec::Sim(s) => Timing {
            delay: s.delay,
            horizon: 0.0,
        },
        DriverSpec::Egm(e) => Timing {
            delay: e.delay.unwrap_or(egm::DEFAULT_DELAY),
            horizon: egm::DEFAULT_CYCLE,
        },
        DriverSpec::Rtde(r) => Timing {
            delay: r.delay.unwrap_or(rtde::servoj_lag(r.lookahead, r.gain)),
            horizon: 1.0 / r.frequency,
        },
    }
}

/// Opens the driver an arm's cell `driver` table asks for, at rest at `home` (the simulated
/// servo) or bound to its controller (EGM: the agent listens for the controller's messages;
/// RTDE: the driver connects to the controller in [`ArmDriver::connect`]).
pub fn open(
    spec: &armada_motion::driver::DriverSpec,
    home: &[f64],
) -> Result<Box<dyn ArmDriver>, DriverError> {
    use armada_motion::driver::DriverSpec;
    match spec {
        DriverSpec::Sim(s) => Ok(Box::new(SimServo::new(
            s.start.as_deref().unwrap_or(home),
            SimServoConfig {
                bandwidth_hz: s.bandwidth_hz,
                damping: s.damping,
                delay: s.delay,
                noise: s.noise,
                seed: s.seed,
            },
        ))),
        DriverSpec::Egm(e) => {
            let mut cfg = egm::EgmConfig::new(e.listen, home.len());
            if let Some(t) = e.timeout {
                cfg.timeout = t;
            }
            if let Some(d) = e.delay {
                cfg.delay = d;
            }
            if let Some(h) = e.stop_hold {
                cfg.stop_hold = h;
            }
            Ok(Box::new(egm::EgmDriver::bind(cfg)?))
        }
        DriverSpec::Rtde(r) => {
            if home.len() != rtde::DOF {
                return Err(DriverError::WrongJointCount {
                    expected: rtde::DOF,
                    got: home.len(),
                });
            }
            let mut cfg = rtde::RtdeConfig::new(&r.host);
            cfg.rtde_port = r.rtde_port;
            cfg.script_port = r.script_port;
            cfg.frequency = r.frequency;
            cfg.lookahead = r.lookahead;
            cfg.gain = r.gain;
            cfg.delay = r.delay.unwrap_or(rtde::servoj_lag(r.lookahead, r.gain));
            if let Some(t) = r.timeout {
                cfg.timeout = t;
            }
            Ok(Box::new(rtde::RtdeDriver::new(cfg)))
        }
    }
}
