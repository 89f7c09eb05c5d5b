//! One arm's agent: [`run`] reads as the run's sequence — load the cell, preflight, open the
//! session and declare its keys, build the shared context and the role, run the control loop,
//! report.
//!
//! The master runs its task on the group's [`Schedule`](crate::Schedule) and publishes,
//! `preview` periods ahead, the pose each period is to reach; a slave subscribes to its
//! leader's pose key only, applies the coupling law, solves its own IK near its previous
//! solution, checks its limits and commands its driver at the stamped time. Every agent
//! publishes its own poses (so chains work), joints and status; any fault anywhere puts the
//! whole group into a controlled hold.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use armada_motion::plan::Setup;
use armada_motion::{Cell, Preflight, Role as CellRole};
use armada_protocol::{Calibration, FaultCode, Stream, key};
use nalgebra::{Isometry3, Translation3, Vector3};
use zenoh::Wait;

use crate::control::{self, Exit, LoopSettings, Role};
use crate::ctx::{Ctx, Stats};
use crate::drivers::{self, ArmDriver, SimServo, SimServoConfig};
use crate::error::{AgentError, zenoh_err};
use crate::events::Inbox;
use crate::faults::{Fault, GroupState};
use crate::homing::Homing;
use crate::report::RunReport;
use crate::role::follower::Follower;
use crate::role::master::{Master, Withhold};
use crate::security::SessionSecurity;
use crate::session::ZenohOptions;
use crate::wire::to_wire_pose;
use crate::wiring::{Answers, JointsSeen, Out, subscribe};

/// How a run of one agent is set up.
#[derive(Debug, Clone)]
pub struct AgentConfig {
    /// The cell file.
    pub cell: PathBuf,
    /// The arm of the cell this agent runs.
    pub arm: String,
    /// Zenoh options. Their `security` is filled in from the cell (this arm's identity) when it
    /// is `None` and the cell's security is on.
    pub zenoh: ZenohOptions,
    /// How long the master waits for every arm to be ready, and a slave for the start.
    pub start_timeout: Duration,
    /// How long an agent stays up after finishing or faulting without being told to shut down.
    pub linger: Duration,
    /// Stop the coordinated phase after this many seconds (shortened runs for tests).
    pub until: Option<f64>,
    /// Fault injection for tests: at this phase time stop publishing and commanding, but stay
    /// alive (a hung agent).
    pub hang_at: Option<f64>,
    /// Fault injection for tests: at this phase time exit the process abruptly (a crash).
    pub crash_at: Option<f64>,
    /// Fault injection for tests: at this phase time (s) the control loop sleeps once for this
    /// long (s), as a host that does not run the process would stall it.
    pub stall_at: Option<(f64, f64)>,
    /// Fault injection for tests (a master): at this phase time (s) its planned samples are
    /// held back for this long (s), then every one still ahead is sent at once, as a link that
    /// stopped delivering for a while would do.
    pub withhold: Option<(f64, f64)>,
    /// Fault injection for tests: publish a calibration whose base is off by this much (m).
    pub calibration_error: Option<f64>,
    /// Benchmarks: write per-sample timing records to this file at exit ([`crate::timing`]).
    pub timing: Option<PathBuf>,
    /// Benchmarks: streaming without preview, for comparison. The master publishes each pose
    /// at its own execution time and slaves command the newest leader pose they have, however
    /// old. Every agent of the group must be started with it.
    pub follow_latest: bool,
}

impl AgentConfig {
    /// Defaults for `arm` of `cell`.
    pub fn new(cell: impl Into<PathBuf>, arm: impl Into<String>) -> AgentConfig {
        AgentConfig {
            cell: cell.into(),
            arm: arm.into(),
            zenoh: ZenohOptions::default(),
            start_timeout: Duration::from_secs(30),
            linger: Duration::from_secs(30),
            until: None,
            hang_at: None,
            stall_at: None,
            withhold: None,
            crash_at: None,
            calibration_error: None,
            timing: None,
            follow_latest: false,
        }
    }
}

/// The calibration arm `i` publishes (its base shifted by `base_error` m along x, for tests).
fn calibration_of(cell: &Cell, i: usize, base_error: f64) -> Result<Calibration, AgentError> {
    let arm = &cell.arms[i];
    let base = Isometry3::from_parts(
        Translation3::from(arm.base.translation.vector + Vector3::new(base_error, 0.0, 0.0)),
        arm.base.rotation,
    );
    Ok(Calibration::new(
        arm.id.clone(),
        to_wire_pose(&base),
        to_wire_pose(&arm.tool),
        arm.chain().name().to_string(),
        arm.model_hash,
    ))
}

/// Preflight of the whole group's derived path (each agent checks it itself), streamed one
/// period at a time: nothing of the path is kept (running derives this arm's joints when it
/// needs them, [`Setup::joints_at`]), so an agent's memory grows neither with the cell's length
/// nor with its number of arms. A failed preflight gives `None` (nothing will move) and the
/// fault to report.
fn preflight(cell: &Cell, until: Option<f64>) -> (Option<Preflight>, Setup, Option<Fault>) {
    match armada_motion::preflight(cell, until).and_then(|p| Ok((p, Setup::new(cell)?))) {
        Ok((p, s)) => (Some(p), s, None),
        Err(e) => {
            let n = cell.arms.len();
            let setup = Setup {
                path: armada_motion::trajectory::MasterPath::new(Isometry3::identity(), Vec::new()),
                relative: vec![None; n],
                start_joints: cell.arms.iter().map(|a| a.home.clone()).collect(),
                approach: 0.0,
                approaching: vec![false; n],
            };
            let fault = Fault::new(FaultCode::PreflightFailed, e.to_string());
            (None, setup, Some(fault))
        }
    }
}

/// Runs one arm until the group finishes, a shutdown arrives, `stop` is set, or it faults.
///
/// Returns the run report; a fault is reported in it (and was published to the group), not
/// as an `Err`. `Err` means the agent could not run at all (bad cell, unknown arm, Zenoh), or
/// test fault injection crashed it ([`AgentError::InjectedCrash`]).
pub fn run(cfg: &AgentConfig, stop: &AtomicBool) -> Result<RunReport, AgentError> {
    let span = tracing::info_span!("agent", arm = %cfg.arm);
    let _enter = span.enter();
    let cell = Cell::load(&cfg.cell)?;
    let Some(me) = cell.index_of(&cfg.arm) else {
        return Err(AgentError::UnknownArm {
            arm: cfg.arm.clone(),
            cell: cfg.cell.display().to_string(),
            arms: cell.arms.iter().map(|a| a.id.to_string()).collect(),
        });
    };
    let cell_name = cell.name.clone();
    let id = cell.arms[me].id.clone();
    let (preflight, setup, preflight_fault) = preflight(&cell, cfg.until);

    // The session (a secured cell: this arm's certificate and the cell's access control),
    // then everything this arm publishes and listens to.
    let mut zenoh = cfg.zenoh.clone();
    if zenoh.security.is_none() {
        zenoh.security = SessionSecurity::of_cell(&cell, cell.arms[me].id.as_str())?;
    }
    let session = zenoh.open()?;
    let dof = cell.arms[me].chain().dof();
    let out = Out::declare(&session, &cell_name, &id, dof)?;
    let mut inbox = Inbox::new();
    let bad = Arc::new(AtomicU64::new(0));
    let n = cell.arms.len();
    let joints_seen: JointsSeen = (0..n).map(|_| AtomicU64::new(0)).collect();
    let peer_joints: crate::proximity::PeerJoints = Arc::new(std::sync::Mutex::new(vec![
        crate::proximity::Joints::default();
        n
    ]));
    let proximity = crate::proximity::Monitor::new(&cell, me, peer_joints.clone());
    let subscriptions = subscribe(
        &session,
        &cell,
        &cell_name,
        me,
        &inbox,
        &bad,
        &joints_seen,
        proximity.as_ref().map(|m| &m.peers),
    )?;
    let calibration = calibration_of(&cell, me, cfg.calibration_error.unwrap_or(0.0))?;
    let answers = Answers::declare(
        &session,
        key::arm(&cell_name, &id, Stream::Calibration),
        &calibration,
    )?;
    let expected = (0..n)
        .map(|i| calibration_of(&cell, i, 0.0))
        .collect::<Result<Vec<_>, _>>()?;

    let mut role = match &cell.arms[me].role {
        CellRole::Master { .. } => {
            let mut m = Master::new(expected, joints_seen, inbox.tx.clone());
            m.withhold = cfg.withhold.map(|(at, s)| Withhold::At(at, s));
            Role::Master(Box::new(m))
        }
        CellRole::Slave { leader, track, .. } => {
            Role::Follower(Box::new(Follower::new(*leader, *track)))
        }
    };
    let home = cell.arms[me].home.clone();
    // The arm's driver from its cell `driver` table; one that cannot open (a port in use, a
    // kind not built) leaves the simulated servo standing in, with the fault reported.
    let (driver, driver_fault): (Box<dyn ArmDriver>, Option<Fault>) =
        match drivers::open(&cell.arms[me].driver, &home) {
            Ok(d) => (d, None),
            Err(e) => (
                Box::new(SimServo::new(&home, SimServoConfig::default())),
                Some(Fault::new(FaultCode::Driver, e.to_string())),
            ),
        };
    let period = cell.period;
    let period_ns = ((period * 1e9).round() as u64).max(1);
    let lead_of = |i: usize| {
        let reserve = f64::from(cell.deadline) * period;
        let timing = drivers::declared_timing(&cell.arms[i].driver);
        u64::from(timing.lead_periods(period, reserve)) * period_ns
    };
    let lead_ns = lead_of(me);
    let lead_max_ns = (0..n).map(lead_of).max().unwrap_or(0);
    let delay_ns = (driver.delay().max(0.0) * 1e9).round() as u64;
    tracing::info!(
        lead_ms = lead_ns as f64 * 1e-6,
        delay_ms = delay_ns as f64 * 1e-6,
        cell_lead_ms = lead_max_ns as f64 * 1e-6,
        "commanding ahead by the driver's delay"
    );
    // `comply`: every arm follows the others' displacements, except one that tracks its
    // leader's measured pose (the displacement reaches it through its leader).
    let tracks_measured = matches!(
        cell.arms[me].role,
        CellRole::Slave {
            track: armada_motion::Track::Measured,
            ..
        }
    );
    let comply = (cell.disturbance.reaction == armada_motion::Reaction::Comply && !tracks_measured)
        .then(|| {
            let bases = cell.arms.iter().map(|a| a.base).collect();
            crate::disturbance::Comply::new(bases, me)
        });
    let timing = cfg
        .timing
        .as_ref()
        .map(crate::timing::TimingLog::new)
        .transpose()?;
    let mut ctx = Ctx {
        me,
        id,
        cell_name,
        preflight,
        setup,
        period,
        period_ns,
        preview: if cfg.follow_latest { 0 } else { cell.preview },
        deadline: cell.deadline,
        out,
        driver,
        group: GroupState::new(),
        pending_hold: None,
        start_at: None,
        phase: f64::NEG_INFINITY,
        prev_q: home.clone(),
        prev_prev_q: home,
        solved_in_a_row: 0,
        alive: vec![false; n],
        statuses: vec![None; n],
        members: cell
            .arms
            .iter()
            .map(|a| match a.join {
                armada_motion::Join::Start => armada_protocol::Membership::In,
                armada_motion::Join::AnyTime => armada_protocol::Membership::Absent,
            })
            .collect(),
        stats: Stats::default(),
        bad: bad.clone(),
        ticks: 0,
        missed: 0,
        timing,
        follow_latest: cfg.follow_latest,
        hung: false,
        shutdown: false,
        push: None,
        watch: crate::disturbance::Watch::new(&cell.disturbance),
        comply,
        comply_offset: nalgebra::Isometry3::identity(),
        last_refusal_said: 0,
        commanded: std::collections::VecDeque::with_capacity(crate::ctx::HISTORY),
        status_seq: 0,
        last_status: None,
        last_status_sent: Instant::now(),
        jac: nalgebra::Matrix6xX::zeros(dof),
        homing: None,
        resumed_at: 0,
        lead_ns,
        lead_max_ns,
        delay_ns,
        history: std::collections::VecDeque::with_capacity(crate::ctx::HISTORY),
        first_hold_at: None,
        stalls: crate::ctx::Stalls::default(),
        stalled_on_purpose: false,
        late_expected_until: 0,
        proximity,
        cell,
    };
    ctx.out.calibration(&calibration);
    let _token = session
        .liveliness()
        .declare_token(key::arm(&ctx.cell_name, &ctx.id, Stream::Alive))
        .wait()
        .map_err(zenoh_err("declaring the liveliness token"))?;
    // The arm's first state: the agent is not ready before it.
    if let Some(f) = driver_fault {
        ctx.raise_fault(f);
    } else {
        match ctx.driver.connect(cfg.start_timeout) {
            // An arm that joins a running group catches its constraint from where it stands.
            Ok(state) if ctx.arm().join == armada_motion::Join::AnyTime => {
                ctx.prev_q.clone_from(&state.positions);
                ctx.prev_prev_q.clone_from(&state.positions);
            }
            Ok(state) => {
                let home = ctx.arm().home.clone();
                match Homing::plan(ctx.arm().chain(), &state.positions, &home) {
                    Ok(Some(h)) => {
                        tracing::info!(seconds = h.duration, "approaching home first");
                        ctx.prev_q.clone_from(&state.positions);
                        ctx.prev_prev_q.clone_from(&state.positions);
                        ctx.homing = Some(h);
                    }
                    Ok(None) => {}
                    Err(e) => ctx.raise(FaultCode::JointLimit, e.to_string()),
                }
            }
            Err(e) => ctx.raise(FaultCode::Driver, e.to_string()),
        }
    }
    if let Some(f) = preflight_fault {
        ctx.raise_fault(f);
    }

    let settings = LoopSettings {
        start_timeout: cfg.start_timeout,
        linger: cfg.linger,
        hang_at: cfg.hang_at,
        stall_at: cfg.stall_at,
        crash_at: cfg.crash_at,
    };
    let exit = control::run(
        &mut ctx, &mut role, &mut inbox, &answers, &session, &settings, stop,
    );
    let outcome = match exit {
        Exit::Ended(outcome) => outcome,
        Exit::Crash(phase) => return Err(AgentError::InjectedCrash { phase }),
    };
    ctx.driver.stop();
    ctx.publish_status(true);
    drop(subscriptions);
    let report = RunReport {
        arm: ctx.id.to_string(),
        outcome,
        ticks: ctx.ticks,
        missed_periods: ctx.missed,
        leader_sample_lead_us: ctx.stats.lead.summary(),
        measured_sample_age_us: ctx.stats.age.summary(),
        compute_us: ctx.stats.compute.summary(),
        solve_us: ctx.stats.solve.summary(),
        bad_packets: bad.load(Ordering::Relaxed),
        driver_bad_packets: ctx.driver.bad_packets(),
        first_hold_unix_nanos: ctx.first_hold_at,
        host_stalls: ctx.stalls.count,
        longest_host_stall_ms: ctx.stalls.longest_ms,
        phase: ctx.phase,
    };
    let _ = session.close().wait();
    if let Some(t) = ctx.timing.take() {
        if t.dropped() > 0 {
            tracing::warn!(
                dropped = t.dropped(),
                "timing records were dropped (the writer fell behind)"
            );
        }
        t.finish()?;
    }
    Ok(report)
}
