//! [`EgmSession`]: the sensor side of one EGM session, without sockets or threads. It takes
//! each datagram the controller sent, checks and records the robot's state, and writes the
//! correction to answer with. [`EgmDriver`](super::EgmDriver)'s receive thread runs it; the
//! benches time it.

use std::net::SocketAddr;

use prost::Message;

use super::proto::{
    EgmHeader, EgmJoints, EgmPlanned, EgmRobot, EgmSensor, EgmSpeedRef, MciStateType, MessageType,
    MotorStateType, RapidCtrlExecStateType,
};
use crate::clock::{add_seconds, seconds_between};
use crate::drivers::JointState;
use crate::drivers::plan::Plan;

/// Largest `EgmRobot` datagram accepted, bytes. A full joint-mode message is a few hundred
/// bytes; anything near an Ethernet frame is not from a controller.
pub const MAX_DATAGRAM: usize = 1400;

/// The robot's EGM cycle assumed until two messages measured it, s.
pub const DEFAULT_CYCLE: f64 = 0.004;

/// Why a datagram was not taken as the robot's state (it is counted and not answered).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Rejected {
    /// Longer than [`MAX_DATAGRAM`].
    #[error("datagram of {0} bytes is larger than an EgmRobot message")]
    TooLarge(usize),
    /// Not a protobuf `EgmRobot`.
    #[error("not an EgmRobot message")]
    Undecodable,
    /// No header, or a message type other than `MSGTYPE_DATA`.
    #[error("message type is not MSGTYPE_DATA")]
    WrongType,
    /// No feedback joints, or a count other than the arm's.
    #[error("feedback has {got} joints, the arm has {expected}")]
    WrongJointCount {
        /// Joints of the arm.
        expected: usize,
        /// Joints in the message.
        got: usize,
    },
    /// A feedback joint is NaN or infinite.
    #[error("feedback joint {0} is not finite")]
    NonFinite(usize),
    /// From an address other than the controller's (the first valid sender).
    #[error("from {0}, not from the controller")]
    OtherSender(SocketAddr),
}

/// The controller's states as the last valid `EgmRobot` reported them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RobotStatus {
    /// `motorState`, `MOTORS_UNDEFINED` when absent.
    pub motors: MotorStateType,
    /// `mciState`, `MCI_UNDEFINED` when absent.
    pub mci: MciStateType,
    /// `rapidExecState`, `RAPID_UNDEFINED` when absent.
    pub rapid: RapidCtrlExecStateType,
    /// `mciConvergenceMet`, `false` when absent.
    pub converged: bool,
}

impl RobotStatus {
    /// `None` when the robot can follow corrections (motors on, RAPID running, EGM's MCI
    /// running), else the reasons, the motors first.
    pub fn not_ready(&self) -> Option<String> {
        let mut why = Vec::new();
        if self.motors != MotorStateType::On {
            why.push(format!(
                "motors {} (EgmMotorState)",
                motors_name(self.motors)
            ));
        }
        if self.rapid != RapidCtrlExecStateType::Running {
            why.push(format!(
                "RAPID {} (EgmRapidCtrlExecState)",
                rapid_name(self.rapid)
            ));
        }
        if self.mci != MciStateType::Running {
            why.push(format!("EGM {} (EgmMCIState)", mci_name(self.mci)));
        }
        (!why.is_empty()).then(|| why.join(", "))
    }
}

fn motors_name(s: MotorStateType) -> &'static str {
    match s {
        MotorStateType::On => "on",
        MotorStateType::Off => "off",
        MotorStateType::Undefined => "state undefined",
    }
}

fn rapid_name(s: RapidCtrlExecStateType) -> &'static str {
    match s {
        RapidCtrlExecStateType::Running => "running",
        RapidCtrlExecStateType::Stopped => "stopped",
        RapidCtrlExecStateType::Undefined => "state undefined",
    }
}

fn mci_name(s: MciStateType) -> &'static str {
    match s {
        MciStateType::Running => "running",
        MciStateType::Stopped => "stopped",
        MciStateType::Error => "error",
        MciStateType::Undefined => "state undefined",
    }
}

/// The sensor side of one EGM session: the agent's stamped plan, the controller's address and
/// cycle, and the robot's newest state.
///
/// Time: the measured state is stamped with the datagram's receive time (the caller's clock,
/// the agent's `CLOCK_REALTIME`). `feedBack.time` is the controller's clock, which is not kept
/// in step with the agent's, so it only serves as the time base of the measured velocity (its
/// differences are free of network jitter). The correction answering a message is the plan
/// sampled at receive time + the robot's cycle: the controller applies it at its next cycle.
#[derive(Debug)]
pub struct EgmSession {
    dof: usize,
    plan: Plan,
    peer: Option<SocketAddr>,
    cycle: f64,
    last_header: Option<(u32, u32)>,
    measured: Option<JointState>,
    /// The previous feedback: (controller time µs if sent, receive time ns, positions rad).
    previous: Option<(Option<u64>, u64, Vec<f64>)>,
    status: Option<RobotStatus>,
    /// Corrections before the first command hold the robot's first measured joints.
    initial: Option<Vec<f64>>,
    /// After [`stop`](Self::stop): until when corrections are sent (ns) and what they hold.
    stopped: Option<(u64, Vec<f64>)>,
    seqno: u32,
    first_rx: Option<u64>,
    q: Vec<f64>,
    qd: Vec<f64>,
}

impl EgmSession {
    /// A session for an arm of `dof` joints, before any message.
    pub fn new(dof: usize) -> EgmSession {
        EgmSession {
            dof,
            plan: Plan::new(),
            peer: None,
            cycle: DEFAULT_CYCLE,
            last_header: None,
            measured: None,
            previous: None,
            status: None,
            initial: None,
            stopped: None,
            seqno: 0,
            first_rx: None,
            q: Vec::with_capacity(dof),
            qd: Vec::with_capacity(dof),
        }
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// The controller's address (the sender of the first valid message).
    pub fn peer(&self) -> Option<SocketAddr> {
        self.peer
    }

    /// The robot's cycle as measured from the headers of successive messages, s.
    pub fn cycle(&self) -> f64 {
        self.cycle
    }

    /// The newest measured state (rad, rad/s, stamped with its receive time).
    pub fn measured(&self) -> Option<&JointState> {
        self.measured.as_ref()
    }

    /// The controller's states from the newest valid message.
    pub fn status(&self) -> Option<RobotStatus> {
        self.status
    }

    /// Adds a stamped command (rad, ns since the Unix epoch); see [`Plan::push`].
    pub fn command(&mut self, positions: &[f64], at: u64) {
        self.plan.push(at, positions);
    }

    /// From `now` (ns) on, corrections hold the plan's joints at `now` with zero speed, for
    /// `hold` s, and then no correction is sent.
    pub fn stop(&mut self, now: u64, hold: f64) {
        let q = self.plan.positions_at_or(
            now,
            [
                self.initial.as_deref(),
                self.measured.as_ref().map(|m| m.positions.as_slice()),
            ],
        );
        self.stopped = Some((add_seconds(now, hold), q));
    }

    /// Takes one datagram `bytes` from `from`, received at `rx` (ns since the Unix epoch). On
    /// success the robot's state is recorded and `out` holds the encoded `EgmSensor` to send
    /// back to `from` (empty once the hold after [`stop`](Self::stop) is over).
    pub fn handle(
        &mut self,
        bytes: &[u8],
        from: SocketAddr,
        rx: u64,
        out: &mut Vec<u8>,
    ) -> Result<(), Rejected> {
        out.clear();
        if bytes.len() > MAX_DATAGRAM {
            return Err(Rejected::TooLarge(bytes.len()));
        }
        if self.peer.is_some_and(|p| p != from) {
            return Err(Rejected::OtherSender(from));
        }
        let robot = EgmRobot::decode(bytes).map_err(|_| Rejected::Undecodable)?;
        let header = robot.header.as_ref().ok_or(Rejected::WrongType)?;
        if header.mtype != Some(MessageType::Data as i32) {
            return Err(Rejected::WrongType);
        }
        let feedback = robot.feed_back.as_ref();
        let joints = feedback
            .and_then(|f| f.joints.as_ref())
            .map(|j| j.joints.as_slice())
            .unwrap_or(&[]);
        if joints.len() != self.dof {
            return Err(Rejected::WrongJointCount {
                expected: self.dof,
                got: joints.len(),
            });
        }
        if let Some(i) = joints.iter().position(|v| !v.is_finite()) {
            return Err(Rejected::NonFinite(i));
        }
        self.peer = Some(from);
        self.first_rx.get_or_insert(rx);
        self.measure_cycle(header);
        let positions: Vec<f64> = joints.iter().map(|d| d.to_radians()).collect();
        let controller_us = feedback
            .and_then(|f| f.time.as_ref())
            .map(|c| c.sec.saturating_mul(1_000_000).saturating_add(c.usec));
        let velocities = match &self.previous {
            Some((prev_us, prev_rx, prev_q)) => {
                let dt = match (controller_us, prev_us) {
                    (Some(a), Some(b)) if a > *b && a - b < 1_000_000 => (a - b) as f64 * 1e-6,
                    _ => seconds_between(*prev_rx, rx),
                };
                if dt > 0.0 && dt < 1.0 {
                    positions
                        .iter()
                        .zip(prev_q)
                        .map(|(q, p)| (q - p) / dt)
                        .collect()
                } else {
                    vec![0.0; self.dof]
                }
            }
            None => vec![0.0; self.dof],
        };
        self.previous = Some((controller_us, rx, positions.clone()));
        if self.initial.is_none() {
            self.initial = Some(positions.clone());
        }
        self.measured = Some(JointState {
            positions,
            velocities,
            stamp: rx,
        });
        let enum_or = |v: Option<i32>| v.unwrap_or(0);
        self.status = Some(RobotStatus {
            motors: MotorStateType::try_from(enum_or(robot.motor_state.map(|m| m.state)))
                .unwrap_or(MotorStateType::Undefined),
            mci: MciStateType::try_from(enum_or(robot.mci_state.map(|m| m.state)))
                .unwrap_or(MciStateType::Undefined),
            rapid: RapidCtrlExecStateType::try_from(enum_or(
                robot.rapid_exec_state.map(|m| m.state),
            ))
            .unwrap_or(RapidCtrlExecStateType::Undefined),
            converged: robot.mci_convergence_met.unwrap_or(false),
        });
        self.correct(rx, out);
        Ok(())
    }

    /// The robot's cycle from the header: controller time difference over sequence number
    /// difference (exact across lost messages), smoothed.
    fn measure_cycle(&mut self, header: &EgmHeader) {
        let (Some(seq), Some(tm)) = (header.seqno, header.tm) else {
            return;
        };
        if let Some((last_seq, last_tm)) = self.last_header {
            let dseq = seq.wrapping_sub(last_seq);
            let dtm = tm.wrapping_sub(last_tm);
            if (1..=100).contains(&dseq) && dtm > 0 && dtm < 1000 {
                let c = (f64::from(dtm) * 1e-3 / f64::from(dseq)).clamp(5e-4, 0.05);
                self.cycle += 0.2 * (c - self.cycle);
            }
        }
        self.last_header = Some((seq, tm));
    }

    /// Writes the `EgmSensor` for the robot's next cycle into `out`.
    fn correct(&mut self, rx: u64, out: &mut Vec<u8>) {
        let t = add_seconds(rx, self.cycle);
        self.q.clear();
        self.qd.clear();
        match &self.stopped {
            Some((until, _)) if rx > *until => return,
            Some((_, hold)) => {
                // Stopped before any command or state: hold the first measured joints.
                let hold = if hold.is_empty() {
                    self.initial.as_deref().unwrap_or(&[])
                } else {
                    hold
                };
                self.q.extend_from_slice(hold);
                self.qd.resize(self.dof, 0.0);
            }
            None => {
                if !self.plan.sample_into(t, &mut self.q, &mut self.qd) {
                    self.q
                        .extend_from_slice(self.initial.as_deref().unwrap_or(&[]));
                    self.qd.resize(self.dof, 0.0);
                }
                self.plan.prune(t);
            }
        }
        self.seqno = self.seqno.wrapping_add(1);
        let tm = self
            .first_rx
            .map(|f| (seconds_between(f, rx) * 1e3) as u64 as u32)
            .unwrap_or(0);
        let sensor = EgmSensor {
            header: Some(EgmHeader {
                seqno: Some(self.seqno),
                tm: Some(tm),
                mtype: Some(MessageType::Correction as i32),
            }),
            planned: Some(EgmPlanned {
                joints: Some(EgmJoints {
                    joints: self.q.iter().map(|r| r.to_degrees()).collect(),
                }),
                ..Default::default()
            }),
            speed_ref: Some(EgmSpeedRef {
                joints: Some(EgmJoints {
                    joints: self.qd.iter().map(|r| r.to_degrees()).collect(),
                }),
                ..Default::default()
            }),
        };
        // Encoding into a Vec cannot run out of space.
        let _ = sensor.encode(out);
    }
}
