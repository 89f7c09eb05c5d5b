//! The group state one agent sees, and its fault/hold state machine.
//!
//! [`GroupState`] takes events (a fault of this arm, a hold asked by anyone, a resume, the end
//! of the path) and answers what they change; it publishes nothing and knows no role. The
//! control loop turns its answers into actions: a [`HoldStart`] is braked by the role (the
//! master slows the group's time law, a follower that cannot follow brakes on its own plan),
//! and a fault is told to the group.

use armada_protocol::{ArmState, FaultCode};

use crate::report::Outcome;

/// Where this agent's part of the run is.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Mode {
    /// Preparing / waiting for the start.
    Waiting,
    /// In the coordinated motion (including the approach).
    Running,
    /// Holding: following a braking leader, or braking on its own plan.
    Holding {
        /// Who asked for it: an arm (its fault, or a peer that vanished), or the issuer of a
        /// hold command (an operator's tool).
        by: String,
        /// Why (the fault or the command that asked for it).
        reason: String,
        /// Braking locally (the leader cannot be followed).
        local: bool,
    },
    /// The coordinated phase is over.
    Finished,
    /// Leaving the group (an open cell): braking to a stop along its own path.
    Leaving,
    /// Left the group: stopped; the agent exits and the group goes on.
    Left,
}

/// A fault of this arm.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Fault {
    /// Its class.
    pub code: FaultCode,
    /// What happened, with the values involved.
    pub reason: String,
}

impl Fault {
    /// A fault of class `code`.
    pub fn new(code: FaultCode, reason: impl Into<String>) -> Fault {
        Fault {
            code,
            reason: reason.into(),
        }
    }
}

/// A hold that has just begun: the role must brake (`local`: on its own plan).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct HoldStart {
    /// Brake along this arm's own plan instead of following the leader's braking stream.
    pub local: bool,
}

/// The mode and the fault (if any) of this arm.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct GroupState {
    mode: Mode,
    fault: Option<Fault>,
    /// Admitted into a running group and catching its constraint (not yet coupled).
    joining: bool,
}

impl GroupState {
    /// Waiting for the start, no fault.
    pub fn new() -> GroupState {
        GroupState {
            mode: Mode::Waiting,
            fault: None,
            joining: false,
        }
    }

    /// The current mode.
    pub fn mode(&self) -> &Mode {
        &self.mode
    }

    /// This arm's fault, once it has one (a fault is final).
    pub fn fault(&self) -> Option<&Fault> {
        self.fault.as_ref()
    }

    /// Whether the run is in its coordinated motion (not waiting, holding or done).
    pub fn running(&self) -> bool {
        self.mode == Mode::Running
    }

    /// Holding, finished or left: nothing more happens unless a resume comes.
    pub fn settled(&self) -> bool {
        self.fault.is_some()
            || matches!(
                self.mode,
                Mode::Finished | Mode::Holding { .. } | Mode::Left
            )
    }

    /// Whether this arm is catching its constraint after being admitted (open cells).
    pub fn joining(&self) -> bool {
        self.joining
    }

    /// Admitted (`true`) or coupled (`false`): while joining, running is reported as
    /// [`ArmState::Joining`].
    pub fn set_joining(&mut self, joining: bool) {
        self.joining = joining;
    }

    /// An operator asked this arm to leave: it may while it runs coupled (not holding,
    /// joining, faulted or done). Returns whether it now leaves.
    pub fn begin_leaving(&mut self) -> bool {
        if self.mode == Mode::Running && !self.joining && self.fault.is_none() {
            self.mode = Mode::Leaving;
            return true;
        }
        false
    }

    /// Whether it is braking to leave.
    pub fn leaving(&self) -> bool {
        self.mode == Mode::Leaving
    }

    /// It stopped: it has left the group.
    pub fn left(&mut self) {
        if self.mode == Mode::Leaving {
            self.mode = Mode::Left;
        }
    }

    /// The motion began (the first period at or after the start).
    pub fn begin_running(&mut self) -> bool {
        if self.mode == Mode::Waiting {
            self.mode = Mode::Running;
            return true;
        }
        false
    }

    /// The path is complete.
    pub fn finish(&mut self) -> bool {
        if self.mode == Mode::Running {
            self.mode = Mode::Finished;
            return true;
        }
        false
    }

    /// This arm faults. `None` if it had faulted already (the first fault is kept); otherwise
    /// the hold to begin (local for an arm that follows a leader: its own fault means it can no
    /// longer derive from it) and the reason to give the group.
    pub fn raise(&mut self, arm: &str, fault: Fault, follower: bool) -> Option<Option<HoldStart>> {
        if self.fault.is_some() {
            return None;
        }
        let reason = format!("{arm} fault: {}", fault.reason);
        self.fault = Some(fault);
        Some(self.hold(arm, reason, follower))
    }

    /// A hold is asked for. Returns the hold to begin, or `None` if nothing changes: a finished
    /// run, a local hold already braking, or a group hold asked again.
    pub fn hold(&mut self, by: &str, reason: String, local: bool) -> Option<HoldStart> {
        match &self.mode {
            Mode::Finished | Mode::Leaving | Mode::Left => return None,
            Mode::Holding { local: true, .. } => return None,
            Mode::Holding { local: false, .. } if !local => return None,
            _ => {}
        }
        self.mode = Mode::Holding {
            by: by.to_string(),
            reason,
            local,
        };
        Some(HoldStart { local })
    }

    /// Whether a resume may be acted on: holding with the group (not braking alone), no fault.
    pub fn resumable(&self) -> bool {
        matches!(self.mode, Mode::Holding { local: false, .. }) && self.fault.is_none()
    }

    /// Back to the motion after a hold.
    pub fn resume(&mut self) {
        self.mode = Mode::Running;
    }

    /// The state published in this arm's status (`ready`: preflight passed).
    pub fn state(&self, ready: bool) -> ArmState {
        if let Some(f) = &self.fault {
            return ArmState::Fault {
                code: f.code,
                reason: f.reason.clone(),
            };
        }
        match &self.mode {
            Mode::Waiting if ready => ArmState::Ready,
            Mode::Waiting => ArmState::Idle,
            Mode::Running if self.joining => ArmState::Joining,
            Mode::Running => ArmState::Running,
            Mode::Holding { reason, .. } => ArmState::Holding {
                reason: reason.clone(),
            },
            Mode::Finished => ArmState::Finished,
            Mode::Leaving => ArmState::Leaving,
            Mode::Left => ArmState::Left,
        }
    }

    /// How the run ended, as the report says it.
    pub fn outcome(&self) -> Outcome {
        if let Some(f) = &self.fault {
            return Outcome::Faulted {
                code: f.code.as_str().to_string(),
                reason: f.reason.clone(),
            };
        }
        match &self.mode {
            Mode::Finished => Outcome::Finished,
            Mode::Left => Outcome::Left,
            Mode::Holding { by, reason, .. } => Outcome::Held {
                by: by.clone(),
                reason: reason.clone(),
            },
            _ => Outcome::Shutdown,
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn leaving_brakes_then_left_is_final_and_ignores_holds() {
        let mut g = GroupState::new();
        g.begin_running();
        assert!(g.begin_leaving());
        assert_eq!(g.state(true), ArmState::Leaving);
        assert_eq!(g.hold("r1", "a peer faulted".into(), false), None);
        assert!(!g.settled());
        g.left();
        assert_eq!(g.state(true), ArmState::Left);
        assert!(g.settled());
        assert_eq!(g.outcome(), Outcome::Left);
        assert!(!g.begin_leaving());
    }

    use super::*;

    #[test]
    fn a_fault_is_final_and_holds() {
        let mut g = GroupState::new();
        assert!(g.begin_running());
        let first = Fault::new(FaultCode::VelocityLimit, "joint 1 too fast");
        assert_eq!(
            g.raise("r1", first.clone(), true),
            Some(Some(HoldStart { local: true }))
        );
        assert_eq!(g.fault(), Some(&first));
        // A second fault changes nothing; the first is reported.
        assert_eq!(
            g.raise("r1", Fault::new(FaultCode::IkFailure, "later"), true),
            None
        );
        assert!(!g.resumable());
        assert!(matches!(g.outcome(), Outcome::Faulted { code, .. } if code == "velocity_limit"));
        assert!(matches!(g.state(true), ArmState::Fault { .. }));
    }

    #[test]
    fn a_group_hold_can_become_local_but_not_back() {
        let mut g = GroupState::new();
        g.begin_running();
        assert_eq!(
            g.hold("armada-command", "operator".into(), false),
            Some(HoldStart { local: false })
        );
        assert_eq!(g.hold("armada-command", "again".into(), false), None);
        assert!(g.resumable());
        assert_eq!(
            g.hold("r1", "leader lost".into(), true),
            Some(HoldStart { local: true })
        );
        assert_eq!(g.hold("r2", "group".into(), false), None);
        assert!(!g.resumable());
    }

    #[test]
    fn resume_runs_again_and_finish_is_final() {
        let mut g = GroupState::new();
        assert_eq!(g.state(true), ArmState::Ready);
        g.set_joining(true);
        g.begin_running();
        assert_eq!(g.state(true), ArmState::Joining);
        assert!(!g.begin_leaving(), "a joining arm cannot leave");
        g.set_joining(false);
        assert_eq!(g.state(true), ArmState::Running);
        let mut g = GroupState::new();
        assert_eq!(g.state(false), ArmState::Idle);
        g.begin_running();
        g.hold("armada-command", "pause".into(), false);
        g.resume();
        assert!(g.running());
        assert!(g.finish());
        assert_eq!(g.hold("armada-command", "late".into(), false), None);
        assert_eq!(g.outcome(), Outcome::Finished);
        assert!(g.settled());
    }
}
