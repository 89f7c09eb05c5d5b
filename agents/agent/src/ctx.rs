//! [`Ctx`]: what every role may use — the arm (chain, IK, limits), its preflight, the driver, the
//! publishers, the group as this agent sees it, timing and statistics. It knows nothing of
//! roles: a role gets `&mut Ctx` on every call.

use std::sync::Arc;
use std::sync::atomic::AtomicU64;
use std::time::Instant;

use armada_motion::plan::{Setup, tip_target};
use armada_motion::{Arm, Cell, Preflight};
use armada_protocol::{ArmId, ArmState, CellName, Command, FaultCode, Membership};
use nalgebra::Isometry3;

use crate::drivers::ArmDriver;
use crate::faults::{Fault, GroupState, HoldStart};
use crate::stats::Samples;
use crate::timing::TimingLog;
use crate::wiring::Out;

/// Joint accelerations beyond this multiple of the cell's limit fault the arm at run time
/// (preflight checks the plan against the limit itself; the margin absorbs a hold's braking
/// ramp on top of the path's own acceleration).
pub(crate) const ACCELERATION_MARGIN: f64 = 1.5;

/// Joint speeds beyond this multiple of the limit fault the arm at run time.
pub(crate) const VELOCITY_MARGIN: f64 = 1.02;

/// Statistics of a run (bounded reservoirs).
#[derive(Default)]
pub(crate) struct Stats {
    /// Leader sample lead at use, µs.
    pub lead: Samples,
    /// Measured leader sample age at receipt, µs.
    pub age: Samples,
    /// Control period compute time, µs.
    pub compute: Samples,
    /// Coupling law + IK + checks, µs.
    pub solve: Samples,
}

/// A requested push on the simulated arm: when, TCP offset (m), duration (s).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Push {
    /// Start, ns since the epoch.
    pub at: u64,
    /// Peak TCP displacement, m.
    pub offset: [f64; 3],
    /// Length of the bump, s.
    pub duration: f64,
}

/// A solved joint command.
pub(crate) struct Solved {
    /// The joints.
    pub q: Vec<f64>,
    /// The largest joint speed against its limit (1 = at the limit).
    pub velocity_ratio: f64,
}

/// Everything one agent keeps between control periods, apart from its role's state.
pub(crate) struct Ctx {
    /// The cell.
    pub cell: Cell,
    /// This arm's index in the cell.
    pub me: usize,
    /// This arm's id.
    pub id: ArmId,
    /// The cell's name.
    pub cell_name: CellName,
    /// What the passed preflight says (`None`: it failed, nothing moves).
    pub preflight: Option<Preflight>,
    /// The master's path and the coupling captured at the start.
    pub setup: Setup,
    /// Control period, s.
    pub period: f64,
    /// Control period, ns.
    pub period_ns: u64,
    /// Periods of preview (0 when streaming without preview).
    pub preview: u32,
    /// Periods without data before a stale-data fault.
    pub deadline: u32,
    /// Publishers.
    pub out: Out,
    /// The arm.
    pub driver: Box<dyn ArmDriver>,
    /// The fault/hold state machine.
    pub group: GroupState,
    /// A hold that began and that the role has yet to brake for.
    pub pending_hold: Option<HoldStart>,
    /// The group's start (ns since the epoch), once known.
    pub start_at: Option<u64>,
    /// Phase time reached, s (−∞ before the motion).
    pub phase: f64,
    /// Commanded joints of the previous period.
    pub prev_q: Vec<f64>,
    /// Commanded joints of the period before (for the acceleration check).
    pub prev_prev_q: Vec<f64>,
    /// Periods the last two commands were solved in a row (the acceleration check needs 2).
    pub solved_in_a_row: u32,
    /// Which arms' liveliness tokens are present, by index.
    pub alive: Vec<bool>,
    /// Each arm's latest status, by index.
    pub statuses: Vec<Option<ArmState>>,
    /// Where each arm stands in the group, by index: the arms that join at the start are in
    /// it from the first; the others as the master's roster says (the master decides).
    pub members: Vec<Membership>,
    /// Run statistics.
    pub stats: Stats,
    /// Packets that failed to decode or validate.
    pub bad: Arc<AtomicU64>,
    /// Control periods executed.
    pub ticks: u64,
    /// Periods whose tick started more than one period late.
    pub missed: u64,
    /// Benchmarks: per-sample timing records.
    pub timing: Option<TimingLog>,
    /// Benchmarks: stream without preview.
    pub follow_latest: bool,
    /// Fault injection: stopped publishing and commanding.
    pub hung: bool,
    /// A shutdown command arrived.
    pub shutdown: bool,
    /// A push on the simulated arm, while it lasts.
    pub push: Option<Push>,
    /// This arm's own displacement from its command.
    pub watch: crate::disturbance::Watch,
    /// `reaction = "comply"`: the follow of the other arms' displacements (`None` otherwise,
    /// and for an arm that tracks its leader's measured pose, which gets them through it).
    pub comply: Option<crate::disturbance::Comply>,
    /// The world offset this period's targets are moved by (`comply`; else the identity).
    pub comply_offset: Isometry3<f64>,
    /// When a refused target was last said in the log, ns since the epoch.
    pub last_refusal_said: u64,
    /// The TCP poses commanded for the latest execution times, oldest first.
    pub commanded: std::collections::VecDeque<(u64, Isometry3<f64>)>,
    /// Status publishing: sequence, last state sent and when.
    pub status_seq: u64,
    /// The last state published.
    pub last_status: Option<ArmState>,
    /// When it was published.
    pub last_status_sent: Instant,
    /// Jacobian storage for the measured twist, reused every period.
    pub jac: nalgebra::Matrix6xX<f64>,
    /// The approach to `home` of an arm found elsewhere at start-up, while it lasts.
    pub homing: Option<crate::homing::Homing>,
    /// When this agent's own loop last resumed from a stall (a tick more than two periods
    /// late), ns since the epoch: peers' silence is measured from then, so a stall of this
    /// process (or of the whole machine) is not blamed on a leader or a peer.
    pub resumed_at: u64,
    /// How far this arm's execution times run ahead of its loop's time, ns (whole periods;
    /// [`Timing::lead_periods`](crate::drivers::Timing::lead_periods)).
    pub lead_ns: u64,
    /// The largest lead of any arm in the cell, ns: the master publishes this much further
    /// ahead, and a rate change takes effect after it.
    pub lead_max_ns: u64,
    /// This arm's command-to-motion delay, ns: each command is stamped this much before the
    /// time its pose is for.
    pub delay_ns: u64,
    /// The execution times of the latest periods and their phases, oldest first.
    pub history: std::collections::VecDeque<(u64, f64)>,
    /// When this agent began its first hold, ns since the epoch.
    pub first_hold_at: Option<u64>,
    /// Host stalls seen while the group moved.
    pub stalls: Stalls,
    /// Fault injection: the one stall asked for has happened.
    pub stalled_on_purpose: bool,
    /// The run-time distance monitor (`None`: nothing to check).
    pub proximity: Option<crate::proximity::Monitor>,
    /// The ticks due up to this time (ns since the epoch) ran late on this agent's own work,
    /// not its host's: a joiner planning its catch (while it stands). Not host stalls.
    pub late_expected_until: u64,
}

/// Host stalls an agent saw: its own ticks that ran `deadline` periods late or more.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Stalls {
    /// How many.
    pub count: u64,
    /// The longest, ms.
    pub longest_ms: f64,
    /// A stall is being caught up with: the ticks after it are late too until the loop has
    /// computed the periods it missed, and they are the same stall.
    pub open: bool,
}

impl Stalls {
    /// A tick `late_ns` late, `limit_ns` being a stall: whether it begins a new stall (counted
    /// then; the late ticks while catching up with it are not new ones).
    pub fn begins(&mut self, late_ns: u64, limit_ns: u64) -> bool {
        if late_ns < limit_ns {
            self.open = false;
            return false;
        }
        self.longest_ms = self.longest_ms.max(late_ns as f64 * 1e-6);
        if self.open {
            return false;
        }
        self.open = true;
        self.count += 1;
        true
    }
}

/// Smallest manipulability (`sqrt(det(J·Jᵀ))`) an arm of a live cell accepts ahead: closer to
/// a singularity, it holds the group before it gets there.
pub(crate) const SINGULARITY_MARGIN: f64 = 0.05;

/// Where a live master's TCP, at `pose` moving with `twist`, comes to rest at the latest if it
/// brakes `margin` s from now at its acceleration limits: the pose carried on along its twist
/// for half the braking time (which covers the braking distance v²/2a) plus the margin.
pub(crate) fn rest_pose(
    spec: &armada_motion::LiveSpec,
    pose: &Isometry3<f64>,
    twist: &[f64; 6],
    margin: f64,
) -> Isometry3<f64> {
    let v = nalgebra::Vector3::new(twist[0], twist[1], twist[2]);
    let w = nalgebra::Vector3::new(twist[3], twist[4], twist[5]);
    let braking = (v.norm() / (2.0 * spec.accel)).max(w.norm() / (2.0 * spec.angular_accel));
    let dt = braking + margin;
    Isometry3::from_parts(
        nalgebra::Translation3::from(pose.translation.vector + v * dt),
        nalgebra::UnitQuaternion::from_scaled_axis(w * dt) * pose.rotation,
    )
}

/// How long after its own stall an agent does not watch its arm for disturbances, ns.
const WATCH_AFTER_STALL_NS: u64 = 100_000_000;

/// Outside a complying cell, a disturbance under way is reported every this many periods
/// (its start and end always).
const REPORT_EVERY: u64 = 10;

/// Periods of (execution time, phase) kept to give measured states their phase.
pub(crate) const HISTORY: usize = 128;

impl Ctx {
    /// This arm.
    pub fn arm(&self) -> &Arm {
        &self.cell.arms[self.me]
    }

    /// The last phase of the path, s (a live master's path has none: +∞).
    pub fn end_phase(&self) -> f64 {
        if self.cell.is_live() {
            return f64::INFINITY;
        }
        self.preflight.as_ref().map_or(0.0, |p| p.end)
    }

    /// The group's time scale (1 = as specified).
    pub fn time_scale(&self) -> f64 {
        self.preflight.as_ref().map_or(1.0, |p| p.time_scale)
    }

    /// The approach's duration, s.
    pub fn approach(&self) -> f64 {
        self.preflight.as_ref().map_or(0.0, |p| p.approach)
    }

    /// Whether the arm can start: preflight passed, it stands at its home, and (a follower)
    /// its leader is in reach: the master sees every arm, but not whether each follower is
    /// linked with its own leader.
    pub fn ready(&self) -> bool {
        let leader_seen = match &self.arm().role {
            armada_motion::Role::Slave { leader, .. } => {
                self.alive.get(*leader).copied().unwrap_or(false)
            }
            armada_motion::Role::Master { .. } => true,
        };
        self.preflight.is_some() && self.homing.is_none() && leader_seen
    }

    /// This arm's planned joints at phase `t` (its approach, then its derived path from the
    /// master's, solved near the last commanded joints): what the offline plan holds at its
    /// samples, derived when needed (braking along the path, the approach) instead of kept.
    pub fn plan_joints(&self, t: f64) -> Vec<f64> {
        let Some(p) = &self.preflight else {
            return self.prev_q.clone();
        };
        match self
            .setup
            .joints_at(&self.cell, self.me, t, p.end, p.time_scale, &self.prev_q)
        {
            Ok(q) => q,
            Err(e) => {
                // Preflight solved this path; keep still rather than jump.
                tracing::warn!(error = %e, t, "planned joints not solved");
                self.prev_q.clone()
            }
        }
    }

    /// The phase reported in stamps: before the group starts moving, one period before the
    /// first phase of the run (so no pre-start sample is mistaken for a coordinated one).
    pub fn published_phase(&self) -> f64 {
        if self.phase.is_finite() {
            self.phase
        } else {
            -self.approach() - self.period
        }
    }

    /// Index of arm `id` in the cell.
    pub fn index_of(&self, id: &str) -> Option<usize> {
        self.cell.index_of(id)
    }

    /// Sends `command` to the whole group. An arm not in the group (joining, leaving) holds
    /// nobody: its holds are not sent.
    pub fn command_group(&mut self, command: Command) {
        if matches!(command, Command::Hold { .. }) && !self.in_group(self.me) {
            tracing::warn!(
                membership = self.members[self.me].name(),
                "not in the group: its hold is not sent"
            );
            return;
        }
        self.out.command(self.id.as_str(), command);
    }

    /// Whether arm `i` is in the group: its fault, or its loss, holds everyone.
    pub fn in_group(&self, i: usize) -> bool {
        matches!(self.members.get(i), Some(Membership::In))
    }

    /// Whether the issuer of a command is an arm of the cell that is not in the group (its
    /// holds are not followed).
    pub fn issuer_outside(&self, issuer: &str) -> bool {
        self.index_of(issuer).is_some_and(|i| !self.in_group(i))
    }

    /// This arm faults: it holds, tells the group why, and asks everyone to hold. An arm that
    /// follows a leader brakes on its own plan (it can no longer derive from the leader).
    pub fn raise(&mut self, code: FaultCode, reason: String) {
        let follower = !self.arm().is_master();
        let fault = Fault::new(code, reason.clone());
        let Some(hold) = self.group.raise(self.id.as_str(), fault, follower) else {
            return;
        };
        tracing::error!(code = code.as_str(), %reason, "fault");
        if let Some(h) = hold {
            self.begin_hold(h);
        }
        self.publish_status(true);
        let why = format!("arm {} faulted ({}): {reason}", self.id, code.as_str());
        self.command_group(Command::Hold { reason: why });
    }

    /// A fault found by a role.
    pub fn raise_fault(&mut self, f: Fault) {
        self.raise(f.code, f.reason);
    }

    /// Enter a controlled hold asked by `by` (an arm or a command's issuer), braking along the
    /// path (the role brakes: see [`Ctx::pending_hold`]).
    ///
    /// The master relays a hold another arm asked for to the whole group, under its own name
    /// and with the same reason: where the agents are linked only along the coupling graph
    /// ([`crate::links`]), an arm's hold reaches the master and the arm's own followers, and
    /// every other arm through the master. (An operator's hold reaches every arm itself.)
    pub fn hold(&mut self, by: &str, reason: String, local: bool) {
        if let Some(h) = self.group.hold(by, reason.clone(), local) {
            tracing::warn!(by, %reason, local, "holding");
            self.begin_hold(h);
            self.publish_status(true);
            if self.arm().is_master() && by != self.id.as_str() && self.index_of(by).is_some() {
                self.command_group(Command::Hold { reason });
            }
        }
    }

    fn begin_hold(&mut self, h: HoldStart) {
        self.first_hold_at
            .get_or_insert_with(crate::clock::unix_nanos);
        // A group hold that turns local keeps the local request.
        self.pending_hold = Some(match self.pending_hold {
            Some(p) if p.local => p,
            _ => h,
        });
    }

    /// Solves IK for a TCP target near the previous command and checks joint speed and
    /// acceleration against the arm's limits; a violation is returned as the fault to raise.
    pub fn solve(&mut self, tcp: &Isometry3<f64>, t: f64) -> Result<Solved, Fault> {
        let q = self.ik(tcp, t)?;
        self.check(q, t)
    }

    /// IK for a TCP target (shifted by a `comply` displacement) near the previous command,
    /// unchecked against the limits of a step.
    pub fn ik(&mut self, tcp: &Isometry3<f64>, t: f64) -> Result<Vec<f64>, Fault> {
        self.ik_near(tcp, t, None)
    }

    /// [`Ctx::ik`] near `seed` instead of the previous command, if given (a joiner solves its
    /// derived path near that path's last joints while its command carries the catch's offset).
    pub fn ik_near(
        &mut self,
        tcp: &Isometry3<f64>,
        t: f64,
        seed: Option<&[f64]>,
    ) -> Result<Vec<f64>, Fault> {
        // `comply`: the target moves with the displaced arm.
        let shifted;
        let tcp = match &self.comply {
            Some(c) if self.comply_offset != Isometry3::identity() => {
                shifted = c.shift(&self.comply_offset, tcp);
                &shifted
            }
            _ => tcp,
        };
        let arm = &self.cell.arms[self.me];
        arm.solver
            .solve_near(&tip_target(arm, tcp), seed.unwrap_or(&self.prev_q), None)
            .map_err(|e| {
                let code = match e {
                    armada_kinematics::KinematicsError::JointLimit { .. } => FaultCode::JointLimit,
                    _ => FaultCode::IkFailure,
                };
                Fault::new(code, format!("at t = {t:.3} s: {e}"))
            })
    }

    /// Checks the step from the previous commands to `q` against the arm's joint speed and
    /// acceleration limits.
    pub fn check(&self, q: Vec<f64>, t: f64) -> Result<Solved, Fault> {
        let arm = &self.cell.arms[self.me];
        let dt = self.period;
        // The acceleration check guards motion derived from the preflighted path: not at the
        // path's end (a run cut short by `until` stops there at once, by design), and not for
        // an arm tracking its leader's measured pose, whose reaction to an unplanned push is
        // bounded by the speed check and its speed requests instead.
        let tracks_measurement = matches!(
            arm.role,
            armada_motion::Role::Slave {
                track: armada_motion::Track::Measured,
                ..
            }
        );
        let check_acceleration =
            self.solved_in_a_row >= 2 && t < self.end_phase() && !tracks_measurement;
        let limits = StepLimits {
            velocity: arm.chain().joints().iter().map(|j| j.limits.velocity),
            acceleration: check_acceleration.then_some(arm.acceleration.as_slice()),
            dt,
            t,
        };
        let ratio = check_step(&q, &self.prev_q, &self.prev_prev_q, limits)?;
        Ok(Solved {
            q,
            velocity_ratio: ratio,
        })
    }

    /// [`Ctx::solve`], with a violation raised as this arm's fault, and the time since
    /// `started` (the coupling law included) recorded as the period's solve time on success.
    pub fn solve_or_raise(
        &mut self,
        tcp: &Isometry3<f64>,
        t: f64,
        started: std::time::Instant,
    ) -> Option<Solved> {
        match self.ik(tcp, t) {
            Ok(q) => self.check_or_raise(q, t, started),
            Err(f) => {
                self.raise_fault(f);
                None
            }
        }
    }

    /// [`Ctx::check`], with a violation raised as this arm's fault, and the time since
    /// `started` recorded as the period's solve time on success.
    pub fn check_or_raise(
        &mut self,
        q: Vec<f64>,
        t: f64,
        started: std::time::Instant,
    ) -> Option<Solved> {
        match self.check(q, t) {
            Ok(s) => {
                self.stats.solve.push(started.elapsed().as_secs_f64() * 1e6);
                Some(s)
            }
            Err(f) => {
                self.raise_fault(f);
                None
            }
        }
    }

    /// Commands the driver for execution time `w`, then publishes what it measures. `solved`:
    /// the command came from this period's IK (it counts towards the acceleration check).
    ///
    /// The command is stamped the driver's delay before `w`, so that the arm is at `q` at `w`.
    pub fn apply(&mut self, q: &[f64], w: u64, solved: bool) {
        let phase = self.published_phase();
        if self.history.back().is_some_and(|(last, _)| *last >= w) {
            self.history.clear();
        }
        if self.history.len() >= HISTORY {
            self.history.pop_front();
        }
        self.history.push_back((w, phase));
        if self.commanded.back().is_some_and(|(last, _)| *last >= w) {
            self.commanded.clear();
        }
        if self.commanded.len() >= HISTORY {
            self.commanded.pop_front();
        }
        if let Ok(tcp) = self.cell.arms[self.me].tcp(q) {
            self.commanded.push_back((w, tcp));
        }
        if let Err(e) = self.driver.command(q, w.saturating_sub(self.delay_ns)) {
            if self.group.fault().is_none() {
                self.raise(FaultCode::Driver, e.to_string());
            }
        } else if let Err(e) = self.driver.health()
            && self.group.fault().is_none()
        {
            self.raise(FaultCode::Driver, e.to_string());
        }
        self.solved_in_a_row = if solved {
            self.solved_in_a_row.saturating_add(1)
        } else {
            0
        };
        // Shift the command history without allocating: prev → prev_prev, q → prev.
        std::mem::swap(&mut self.prev_prev_q, &mut self.prev_q);
        self.prev_q.clear();
        self.prev_q.extend_from_slice(q);
        self.publish_measured();
        if self.out.unencodable > 0 && self.group.fault().is_none() {
            let n = self.out.unencodable;
            self.raise(
                FaultCode::Internal,
                format!("{n} outgoing message(s) could not be encoded"),
            );
        }
    }

    /// The phase this arm was to be at at wall time `stamp` (a measured state's time): linear
    /// between the periods around it, the nearest end outside them.
    pub fn phase_at(&self, stamp: u64) -> f64 {
        let h = &self.history;
        let (Some(first), Some(last)) = (h.front(), h.back()) else {
            return self.published_phase();
        };
        if stamp <= first.0 {
            return first.1;
        }
        if stamp >= last.0 {
            return last.1;
        }
        let i = h.partition_point(|(w, _)| *w <= stamp);
        let (w0, p0) = h[i - 1];
        let (w1, p1) = h[i];
        if w1 <= w0 || !p0.is_finite() || !p1.is_finite() {
            return p1;
        }
        p0 + (p1 - p0) * (stamp - w0) as f64 / (w1 - w0) as f64
    }

    /// The TCP commanded for wall time `stamp` (a measured state's time): between the periods
    /// around it; `None` outside the periods kept.
    pub fn commanded_at(&self, stamp: u64) -> Option<Isometry3<f64>> {
        let c = &self.commanded;
        let i = c.partition_point(|(w, _)| *w < stamp);
        let (w1, p1) = *c.get(i)?;
        if w1 == stamp {
            return Some(p1);
        }
        let (w0, p0) = *c.get(i.checked_sub(1)?)?;
        let f = (stamp - w0) as f64 / (w1 - w0) as f64;
        Some(p0.lerp_slerp(&p1, f))
    }

    /// Compares what the arm measured at `stamp` with what it was commanded for then, reports
    /// a displacement on the `disturbance` stream, and with `reaction = "hold"` holds the group
    /// when one begins while it moves.
    pub fn watch_own(&mut self, stamp: u64, phase: f64, measured: &Isometry3<f64>) {
        // Just after this loop's own stall the arm catches up with commands it was given
        // late: that lag is not a push.
        let now = crate::clock::unix_nanos();
        if now < self.resumed_at.saturating_add(WATCH_AFTER_STALL_NS) {
            return;
        }
        let Some(commanded) = self.commanded_at(stamp) else {
            return;
        };
        let Some(r) = self.watch.observe(stamp, measured, &commanded) else {
            return;
        };
        use armada_protocol::DisturbanceState as S;
        let comply = self.comply.is_some();
        // An arm moving with another's displacement (`comply`) lags its own moving command a
        // little: that lag is not a displacement for the others to follow (they would follow
        // each other's).
        let following = comply && self.comply_offset != Isometry3::identity();
        let send = match r.state {
            S::Begins | S::Ends => true,
            // Followed from its start only in a complying cell; elsewhere the record needs the
            // event, its peak and its end, not every period of it.
            S::Small => comply && !following,
            S::Lasts => comply || self.ticks.is_multiple_of(REPORT_EVERY),
        };
        if !send {
            return;
        }
        self.out.disturbance(&r, stamp, phase);
        if r.state == armada_protocol::DisturbanceState::Begins {
            tracing::warn!(
                distance_mm = r.distance * 1e3,
                angle_deg = r.angle.to_degrees(),
                "disturbance on this arm"
            );
            let moving = self.start_at.is_some() && self.group.running();
            if self.cell.disturbance.reaction == armada_motion::Reaction::Hold && moving {
                let why = format!(
                    "disturbance on arm {}: {:.1} mm, {:.2}° off its command",
                    self.id,
                    r.distance * 1e3,
                    r.angle.to_degrees()
                );
                let id = self.id.to_string();
                self.hold(&id, why.clone(), false);
                self.command_group(Command::Hold { reason: why });
            }
        }
    }

    /// A live master refused a target (`refused` so far): said in the log (at most a few times
    /// a second) and on the `target-rejected` stream.
    pub fn target_refused(&mut self, why: &str, refused: u64) {
        let now = crate::clock::unix_nanos();
        if now.saturating_sub(self.last_refusal_said) >= 200_000_000 {
            self.last_refusal_said = now;
            tracing::warn!(refused, %why, "target refused");
        }
        self.out
            .target_rejected(why, refused, self.published_phase());
    }

    /// A requested push on the simulated arm, at the joints `q` about to be commanded: the
    /// driver is given the joint offset that moves the TCP by the push's bump now.
    pub fn apply_push(&mut self, q: &[f64]) {
        let Some(d) = self.push else {
            return;
        };
        let s = crate::clock::seconds_between(d.at, crate::clock::unix_nanos()) / d.duration;
        let bump = if (0.0..=1.0).contains(&s) {
            (std::f64::consts::PI * s).sin().powi(2)
        } else {
            0.0
        };
        let arm = &self.cell.arms[self.me];
        let dq = match arm.tcp(q) {
            Ok(tcp) => {
                let o = d.offset;
                let pushed =
                    nalgebra::Translation3::new(o[0] * bump, o[1] * bump, o[2] * bump) * tcp;
                match arm.solver.solve_near(&tip_target(arm, &pushed), q, None) {
                    Ok(qp) => qp.iter().zip(q).map(|(a, b)| a - b).collect::<Vec<_>>(),
                    Err(_) => vec![0.0; q.len()],
                }
            }
            Err(_) => vec![0.0; q.len()],
        };
        self.driver.set_external_offset(&dq);
        if s > 1.0 {
            self.driver.set_external_offset(&vec![0.0; q.len()]);
            self.push = None;
        }
    }

    /// The earliest execution time a change of the group's time law may take effect from, ns:
    /// every arm may already have commanded its driver up to its own lead past `now` (and a
    /// period more for a follower computing ahead while the new samples travel). In a cell
    /// that leads nowhere, that is now.
    pub fn changeable_from(&self, now: u64) -> u64 {
        if self.lead_max_ns == 0 {
            now
        } else {
            now + self.lead_max_ns + self.period_ns
        }
    }

    /// Within `deadline` periods after this agent's own loop resumed from a stall.
    pub fn in_stall_grace(&self, now: u64) -> bool {
        now < self
            .resumed_at
            .saturating_add(u64::from(self.deadline) * self.period_ns)
    }

    /// Whether arm `i` is gone or faulted.
    pub fn gone_or_faulted(&self, i: usize) -> bool {
        !self.alive.get(i).copied().unwrap_or(false)
            || matches!(self.statuses.get(i), Some(Some(ArmState::Fault { .. })))
    }
}

/// The limits one joint step is checked against.
pub(crate) struct StepLimits<'a, V> {
    /// Each joint's speed limit.
    pub velocity: V,
    /// Each joint's acceleration limit, when acceleration is checked.
    pub acceleration: Option<&'a [f64]>,
    /// The period, s.
    pub dt: f64,
    /// The phase time (for the message), s.
    pub t: f64,
}

/// Checks the step `prev → q` (after `prev_prev → prev`) against speed and acceleration
/// limits; returns the largest speed against its limit, or the fault.
pub(crate) fn check_step<V: Iterator<Item = f64>>(
    q: &[f64],
    prev: &[f64],
    prev_prev: &[f64],
    limits: StepLimits<'_, V>,
) -> Result<f64, Fault> {
    let StepLimits {
        velocity,
        acceleration,
        dt,
        t,
    } = limits;
    let mut ratio = 0.0f64;
    for (j, vmax) in velocity.enumerate() {
        let v = (q[j] - prev[j]).abs() / dt;
        if v > vmax * VELOCITY_MARGIN {
            return Err(Fault::new(
                FaultCode::VelocityLimit,
                format!(
                    "joint {} would move at {v:.3} rad/s, limit {vmax:.3} at t = {t:.3} s",
                    j + 1
                ),
            ));
        }
        ratio = ratio.max(v / vmax);
        if let Some(&amax) = acceleration.and_then(|a| a.get(j)) {
            let a = (q[j] - 2.0 * prev[j] + prev_prev[j]).abs() / (dt * dt);
            if a > amax * ACCELERATION_MARGIN {
                return Err(Fault::new(
                    FaultCode::AccelerationLimit,
                    format!(
                        "joint {} would accelerate at {a:.1} rad/s², limit {amax:.1} at t = {t:.3} s",
                        j + 1
                    ),
                ));
            }
        }
    }
    Ok(ratio)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_late_ticks_catching_up_with_a_stall_are_that_stall() {
        let mut s = Stalls::default();
        let ms = 1_000_000;
        assert!(!s.begins(3 * ms, 10 * ms));
        assert!(s.begins(40 * ms, 10 * ms));
        // Catching up: every tick still late, one period less each time.
        for late in (11..40).rev() {
            assert!(!s.begins(late * ms, 10 * ms));
        }
        assert!(!s.begins(ms, 10 * ms));
        assert!(s.begins(12 * ms, 10 * ms));
        assert_eq!(s.count, 2);
        assert!((s.longest_ms - 40.0).abs() < 1e-9);
    }

    fn limits(accel: Option<&[f64]>) -> StepLimits<'_, std::vec::IntoIter<f64>> {
        StepLimits {
            velocity: vec![2.0, 2.0].into_iter(),
            acceleration: accel,
            dt: 0.01,
            t: 1.0,
        }
    }

    #[test]
    fn a_smooth_step_passes_with_its_speed_ratio() {
        let r = check_step(
            &[0.02, 0.0],
            &[0.01, 0.0],
            &[0.0, 0.0],
            limits(Some(&[10.0, 10.0])),
        );
        assert!((r.unwrap() - 0.5).abs() < 1e-12);
    }

    #[test]
    fn too_fast_and_too_sudden_steps_fault_with_their_joint() {
        let e = check_step(&[0.0, 0.03], &[0.0, 0.0], &[0.0, 0.0], limits(None)).unwrap_err();
        assert_eq!(e.code, FaultCode::VelocityLimit);
        assert!(
            e.reason.starts_with("joint 2 would move at 3.000 rad/s"),
            "{}",
            e.reason
        );
        // 0 → 0 → 0.015 rad in 10 ms periods: 150 rad/s² against 10 (×1.5).
        let e = check_step(
            &[0.015, 0.0],
            &[0.0, 0.0],
            &[0.0, 0.0],
            limits(Some(&[10.0, 10.0])),
        )
        .unwrap_err();
        assert_eq!(e.code, FaultCode::AccelerationLimit);
        assert!(
            e.reason.starts_with("joint 1 would accelerate at 150.0"),
            "{}",
            e.reason
        );
        // The same step passes when acceleration is not checked.
        assert!(check_step(&[0.015, 0.0], &[0.0, 0.0], &[0.0, 0.0], limits(None)).is_ok());
    }
}
