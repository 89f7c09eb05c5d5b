//! One arm's agent: the process that runs one arm of a cell.
//!
//! The master runs its task on the group's [`Schedule`] and publishes, `preview` periods ahead,
//! the pose each period is to reach; a slave subscribes to its leader's pose key only, applies
//! the coupling law, solves its own IK near its previous solution, checks its limits and
//! commands its driver at the stamped time. Every agent publishes its own poses (so chains
//! work), joints and status; any fault anywhere puts the whole group into a controlled hold.

use std::collections::{HashMap, HashSet, VecDeque};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use armada_motion::coupling::Relative;
use armada_motion::plan::{Setup, tip_target};
use armada_motion::{Cell, Plan, Role, Track, plan_with};
use armada_protocol::key::{ParsedKey, Qos};
use armada_protocol::{
    ArmId, ArmState, ArmStatus, Calibration, CellName, Command, FaultCode, GroupCommand,
    JointSample, Message, PoseSample, PoseSource, SpeedRequest, Stamp, Stream, key,
};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use zenoh::Wait;

use crate::clock::{add_seconds, seconds_between, unix_nanos};
use crate::driver::{ArmDriver, SimServo, SimServoConfig};
use crate::error::{AgentError, zenoh_err};
use crate::schedule::Schedule;
use crate::security::SessionSecurity;
use crate::session::ZenohOptions;
use crate::stats::{Samples, Summary};
use crate::wire::{from_wire_pose, to_wire_pose};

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
    /// The simulated servo's settings.
    pub servo: SimServoConfig,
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
            servo: SimServoConfig::default(),
            start_timeout: Duration::from_secs(30),
            linger: Duration::from_secs(30),
            until: None,
            hang_at: None,
            crash_at: None,
            calibration_error: None,
            timing: None,
            follow_latest: false,
        }
    }
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum Outcome {
    /// The coordinated phase completed and the group was shut down (or lingered out).
    Finished,
    /// A shutdown command (or Ctrl-C) ended the run early.
    Shutdown,
    /// This arm or the group faulted.
    Faulted {
        /// Fault class.
        code: String,
        /// Details.
        reason: String,
    },
}

/// What an agent reports at exit.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunReport {
    /// The arm.
    pub arm: String,
    /// How the run ended.
    #[serde(flatten)]
    pub outcome: Outcome,
    /// Control periods executed.
    pub ticks: u64,
    /// Periods whose tick started more than one period late.
    pub missed_periods: u64,
    /// Age of the leader samples when used, µs: execution time minus the time each was
    /// received for planned samples (how early it arrived, positive = ahead), or receive time
    /// minus its stamp for measured samples.
    pub leader_sample_lead_us: Option<Summary>,
    /// Apparent clock offset to peers, µs: receive time minus send stamp of measured samples
    /// (transport latency plus clock offset; on one host, latency alone).
    pub measured_sample_age_us: Option<Summary>,
    /// Time per control period spent on everything but waiting (coupling law, IK, checks,
    /// driver, publishing), µs.
    pub compute_us: Option<Summary>,
    /// Time per control period spent deriving the pose (coupling law) and solving and checking
    /// its IK, µs.
    pub solve_us: Option<Summary>,
    /// Packets that failed to decode or validate (counted and dropped).
    pub bad_packets: u64,
    /// Highest phase time reached, s.
    pub phase: f64,
}

/// When each peer's joint stream last arrived (wall-clock ns), by arm id.
type JointsSeen = Arc<std::sync::Mutex<HashMap<String, u64>>>;

/// Something a Zenoh callback hands to the control loop.
#[derive(Debug)]
enum Event {
    LeaderPlanned(PoseSample, u64),
    LeaderMeasured(PoseSample, u64),
    Command(GroupCommand),
    Status(ArmStatus),
    Speed(SpeedRequest),
    Alive(String, bool),
    Calibration(Calibration),
}

/// Most calibration queries waiting for the control loop (the oldest go first).
const QUERIES_MAX: usize = 64;

/// Most leader samples a quiet hand-over holds between two control periods (four seconds of
/// a 1 kHz leader, two when the measured stream shares it: only a stopped control loop gets
/// there; the oldest go first).
const QUIET_MAX: usize = 4096;

/// Where a subscriber callback puts its events.
#[derive(Clone)]
enum Sink {
    /// Into the control loop's channel, waking it (commands, status, anything urgent).
    Wake(mpsc::Sender<Event>),
    /// Into a queue the control loop takes at its next period without being woken: the
    /// leader's planned samples of an arm nobody follows, and any leader's measured samples.
    /// With preview they are needed `preview` periods after they arrive (measured ones are
    /// used at the tick), and not waking the loop for each saves a thread wake-up per sample.
    Quiet(Arc<std::sync::Mutex<VecDeque<Event>>>),
}

impl Sink {
    fn put(&self, ev: Event) {
        match self {
            Sink::Wake(tx) => {
                let _ = tx.send(ev);
            }
            Sink::Quiet(q) => {
                if let Ok(mut q) = q.lock() {
                    if q.len() >= QUIET_MAX {
                        q.pop_front();
                    }
                    q.push_back(ev);
                }
            }
        }
    }
}

/// A leader pose at a wall time (kept per execution time, newest version wins).
#[derive(Debug, Clone, Copy)]
struct Timed {
    unix: u64,
    phase: f64,
    pose: Isometry3<f64>,
    twist: [f64; 6],
    received: u64,
}

/// The group state as this agent sees it.
#[derive(Debug, Clone, PartialEq)]
enum Mode {
    /// Preparing / waiting for the start.
    Waiting,
    /// In the coordinated motion (including the approach).
    Running,
    /// Holding: following a braking leader, or braking on our own plan.
    Holding {
        reason: String,
        /// Braking locally (the leader cannot be followed).
        local: bool,
    },
    /// The coordinated phase is over.
    Finished,
}

fn fault_name(code: FaultCode) -> String {
    code.as_str().to_string()
}

/// Publishers for everything an agent sends.
struct Out {
    planned: zenoh::pubsub::Publisher<'static>,
    measured: zenoh::pubsub::Publisher<'static>,
    joints: zenoh::pubsub::Publisher<'static>,
    status: zenoh::pubsub::Publisher<'static>,
    speed: zenoh::pubsub::Publisher<'static>,
    command: zenoh::pubsub::Publisher<'static>,
    calibration: zenoh::pubsub::Publisher<'static>,
    buf: Vec<u8>,
}

impl Out {
    fn send(pubr: &zenoh::pubsub::Publisher<'static>, buf: &mut Vec<u8>, msg: &Message) {
        match armada_protocol::encode_into(msg, buf) {
            Ok(()) => {
                if let Err(e) = pubr.put(buf.as_slice()).wait() {
                    tracing::debug!(error = %e, "put failed");
                }
            }
            Err(e) => tracing::warn!(error = %e, "message not encoded"),
        }
    }
}

fn declare(
    session: &zenoh::Session,
    key: String,
    qos: Qos,
) -> Result<zenoh::pubsub::Publisher<'static>, AgentError> {
    use armada_protocol::key::{Congestion, Priority};
    let cc = match qos.congestion {
        Congestion::Drop => zenoh::qos::CongestionControl::Drop,
        Congestion::Block => zenoh::qos::CongestionControl::Block,
    };
    let prio = match qos.priority {
        Priority::RealTime => zenoh::qos::Priority::RealTime,
        Priority::InteractiveHigh => zenoh::qos::Priority::InteractiveHigh,
        Priority::Data => zenoh::qos::Priority::Data,
    };
    session
        .declare_publisher(key)
        .congestion_control(cc)
        .priority(prio)
        .express(qos.express)
        .wait()
        .map_err(zenoh_err("declaring a publisher"))
}

/// This arm's calibration queryable, answered by the control loop.
struct Answers {
    queryable: zenoh::query::Queryable<zenoh::handlers::RingChannelHandler<zenoh::query::Query>>,
    key: String,
    bytes: Vec<u8>,
}

/// Everything one agent knows and keeps between control periods.
struct Agent {
    cell: Cell,
    cell_name: CellName,
    me: usize,
    id: ArmId,
    plan: Plan,
    setup: Setup,
    relative: Option<Relative>,
    leader: Option<usize>,
    track: Track,
    period: f64,
    preview: u32,
    deadline: u32,
    out: Out,
    driver: Box<dyn ArmDriver>,
    mode: Mode,
    fault: Option<(FaultCode, String)>,
    seq: u64,
    status_seq: u64,
    last_status: Option<ArmState>,
    last_status_sent: Instant,
    /// Master: the group's time law (wall seconds since the start command → phase).
    schedule: Option<Schedule>,
    start_at: Option<u64>,
    speed_cap: f64,
    /// Slave: leader poses by execution time.
    leader_planned: VecDeque<Timed>,
    leader_measured: Option<Timed>,
    /// Slave: its own previously derived pose (for velocities), by phase.
    last_derived: Option<Timed>,
    /// Commanded joints of the previous period.
    prev_q: Vec<f64>,
    prev_prev_q: Vec<f64>,
    phase: f64,
    starved: u32,
    alive: HashSet<String>,
    ever_alive: HashSet<String>,
    statuses: HashMap<String, ArmState>,
    joints_seen: JointsSeen,
    /// Leader samples handed over without waking the loop ([`Sink::Quiet`]), and the buffer
    /// they are swapped into each period.
    quiet: Arc<std::sync::Mutex<VecDeque<Event>>>,
    quiet_taken: VecDeque<Event>,
    answers: Answers,
    calibrations: HashMap<String, u64>,
    expected_calibration: HashMap<String, u64>,
    disturbance: Option<(u64, [f64; 3], f64)>,
    lead: Samples,
    age: Samples,
    compute: Samples,
    bad: Arc<AtomicU64>,
    ticks: u64,
    missed: u64,
    /// Braking on our own plan: (schedule in wall seconds since the origin, origin).
    local_brake: Option<(Schedule, u64)>,
    /// Fault injection: stopped publishing and commanding.
    hung: bool,
    /// A shutdown command arrived.
    shutdown: bool,
    /// Master: when it last asked the group for calibrations.
    last_calibration_query: Option<Instant>,
    /// The control loop's own event channel (for replies to its queries).
    events: mpsc::Sender<Event>,
    /// Master: the latest execution time whose planned sample is published.
    published_until: Option<u64>,
    /// Jacobian storage for the measured twist, reused every period.
    jac: nalgebra::Matrix6xX<f64>,
    /// Coupling law + IK + checks per period, µs.
    solve_time: Samples,
    /// Benchmarks: per-sample timing records.
    timing: Option<crate::timing::TimingLog>,
    /// Benchmarks: stream without preview (see [`AgentConfig::follow_latest`]).
    follow_latest: bool,
}

fn calibration_of(cell: &Cell, i: usize, base_error: f64) -> Result<Calibration, AgentError> {
    let arm = &cell.arms[i];
    let base = Isometry3::from_parts(
        Translation3::from(arm.base.translation.vector + Vector3::new(base_error, 0.0, 0.0)),
        arm.base.rotation,
    );
    Ok(Calibration::new(
        ArmId::new(arm.id.clone())?,
        to_wire_pose(&base),
        to_wire_pose(&arm.tool),
        arm.chain().name().to_string(),
        arm.model_hash,
    ))
}

/// Runs one arm until the group finishes, a shutdown arrives, `stop` is set, or it faults.
///
/// Returns the run report; a fault is reported in it (and was published to the group), not
/// as an `Err`. `Err` means the agent could not run at all (bad cell, unknown arm, Zenoh).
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
    let cell_name = CellName::new(cell.name.clone())?;
    let id = ArmId::new(cell.arms[me].id.clone())?;
    // A secured cell: this arm's certificate and the cell's access control.
    let mut zenoh = cfg.zenoh.clone();
    if zenoh.security.is_none() {
        zenoh.security = SessionSecurity::of_cell(&cell, cell.arms[me].id.as_str())?;
    }
    let session = zenoh.open()?;

    // Preflight of the whole group's derived path (each agent checks it itself).
    let preflight = plan_with(&cell, cfg.until).and_then(|p| Ok((p, Setup::new(&cell)?)));

    let out = Out {
        planned: declare(
            &session,
            key::arm(&cell_name, &id, Stream::PosePlanned),
            Qos::REAL_TIME,
        )?,
        measured: declare(
            &session,
            key::arm(&cell_name, &id, Stream::PoseMeasured),
            Qos::REAL_TIME,
        )?,
        joints: declare(
            &session,
            key::arm(&cell_name, &id, Stream::Joints),
            Qos::REAL_TIME,
        )?,
        status: declare(
            &session,
            key::arm(&cell_name, &id, Stream::Status),
            Qos::CONTROL,
        )?,
        speed: declare(
            &session,
            key::arm(&cell_name, &id, Stream::Speed),
            Qos::CONTROL,
        )?,
        command: declare(&session, key::group_command(&cell_name), Qos::COMMAND)?,
        calibration: declare(
            &session,
            key::arm(&cell_name, &id, Stream::Calibration),
            Qos::CONFIG,
        )?,
        buf: Vec::with_capacity(512),
    };

    let (tx, rx) = mpsc::channel::<Event>();
    let bad = Arc::new(AtomicU64::new(0));
    let (leader, track, relative) = match &cell.arms[me].role {
        Role::Slave { leader, track, .. } => (Some(*leader), *track, None::<Relative>),
        Role::Master { .. } => (None, Track::Planned, None),
    };

    // Subscriptions: callbacks only decode and hand over.
    let mut subs = Vec::new();
    let sub =
        |key_expr: String, tx: Sink, bad: Arc<AtomicU64>, f: fn(Message, u64) -> Option<Event>| {
            session
                .declare_subscriber(key_expr)
                .callback(move |sample| {
                    let received = unix_nanos();
                    let bytes = sample.payload().to_bytes();
                    match armada_protocol::decode(&bytes) {
                        Ok(m) => {
                            if let Some(ev) = f(m, received) {
                                tx.put(ev);
                            }
                        }
                        Err(_) => {
                            bad.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                })
                .wait()
                .map_err(zenoh_err("declaring a subscriber"))
        };
    // A slave nobody follows takes its leader's samples at its next period; one that is
    // followed passes each on at once (so a chain keeps its preview), woken for each.
    let followed = cell
        .arms
        .iter()
        .any(|a| matches!(&a.role, Role::Slave { leader, .. } if *leader == me));
    let quiet = Arc::new(std::sync::Mutex::new(VecDeque::with_capacity(64)));
    let leader_sink = if followed {
        Sink::Wake(tx.clone())
    } else {
        Sink::Quiet(quiet.clone())
    };
    if let Some(l) = leader {
        let lid = ArmId::new(cell.arms[l].id.clone())?;
        subs.push(sub(
            key::arm(&cell_name, &lid, Stream::PosePlanned),
            leader_sink.clone(),
            bad.clone(),
            |m, r| match m {
                Message::PoseSample(p) => Some(Event::LeaderPlanned(p, r)),
                _ => None,
            },
        )?);
        if track == Track::Measured {
            subs.push(sub(
                key::arm(&cell_name, &lid, Stream::PoseMeasured),
                Sink::Quiet(quiet.clone()),
                bad.clone(),
                |m, r| match m {
                    Message::PoseSample(p) => Some(Event::LeaderMeasured(p, r)),
                    _ => None,
                },
            )?);
        }
    }
    subs.push(sub(
        key::group_command(&cell_name),
        Sink::Wake(tx.clone()),
        bad.clone(),
        |m, _| match m {
            Message::GroupCommand(c) => Some(Event::Command(c)),
            _ => None,
        },
    )?);
    subs.push(sub(
        key::all_arms(&cell_name, Stream::Status),
        Sink::Wake(tx.clone()),
        bad.clone(),
        |m, _| match m {
            Message::ArmStatus(s) => Some(Event::Status(s)),
            _ => None,
        },
    )?);
    subs.push(sub(
        key::all_arms(&cell_name, Stream::Calibration),
        Sink::Wake(tx.clone()),
        bad.clone(),
        |m, _| match m {
            Message::Calibration(c) => Some(Event::Calibration(c)),
            _ => None,
        },
    )?);
    // Master: when each peer's joint stream last arrived. Written by the callback itself, read
    // by the staleness check: N arms at the control rate must not wake the control loop N
    // times a period.
    let joints_seen: JointsSeen = Arc::new(std::sync::Mutex::new(HashMap::new()));
    if leader.is_none() {
        let seen = joints_seen.clone();
        let bad_joints = bad.clone();
        subs.push(
            session
                .declare_subscriber(key::all_arms(&cell_name, Stream::Joints))
                .callback(move |sample| {
                    let received = unix_nanos();
                    match armada_protocol::decode(&sample.payload().to_bytes()) {
                        Ok(Message::JointSample(j)) => {
                            if let Ok(mut m) = seen.lock() {
                                match m.get_mut(j.arm.as_str()) {
                                    Some(t) => *t = received,
                                    None => {
                                        m.insert(j.arm.as_str().to_string(), received);
                                    }
                                }
                            }
                        }
                        Ok(_) => {}
                        Err(_) => {
                            bad_joints.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                })
                .wait()
                .map_err(zenoh_err("declaring a subscriber"))?,
        );
        subs.push(sub(
            key::all_arms(&cell_name, Stream::Speed),
            Sink::Wake(tx.clone()),
            bad.clone(),
            |m, _| match m {
                Message::SpeedRequest(s) => Some(Event::Speed(s)),
                _ => None,
            },
        )?);
    }
    let alive_tx = tx.clone();
    let alive_sub = session
        .liveliness()
        .declare_subscriber(key::all_arms(&cell_name, Stream::Alive))
        .history(true)
        .callback(move |sample| {
            if let Ok(ParsedKey::Arm { arm, .. }) = key::parse(sample.key_expr().as_str()) {
                let put = sample.kind() == zenoh::sample::SampleKind::Put;
                let _ = alive_tx.send(Event::Alive(arm.as_str().to_string(), put));
            }
        })
        .wait()
        .map_err(zenoh_err("declaring the liveliness subscriber"))?;

    // Calibration: published once, and answered to anyone who asks.
    let calibration = calibration_of(&cell, me, cfg.calibration_error.unwrap_or(0.0))?;
    let calib_bytes = armada_protocol::encode(&Message::Calibration(calibration.clone()))?;
    let calib_key = key::arm(&cell_name, &id, Stream::Calibration);
    // Queries wait in a ring the control loop empties each period: Zenoh runs on one worker
    // thread, so its callback must not block (a full ring drops the oldest query, whose asker
    // asks again) and replying is left to the loop.
    let answers = Answers {
        queryable: session
            .declare_queryable(calib_key.clone())
            .with(zenoh::handlers::RingChannel::new(QUERIES_MAX))
            .wait()
            .map_err(zenoh_err("declaring the calibration queryable"))?,
        key: calib_key,
        bytes: calib_bytes,
    };

    let mut expected_calibration = HashMap::new();
    for i in 0..cell.arms.len() {
        let c = calibration_of(&cell, i, 0.0)?;
        expected_calibration.insert(cell.arms[i].id.to_string(), c.hash);
    }

    let home = cell.arms[me].home.clone();
    let driver: Box<dyn ArmDriver> = Box::new(SimServo::new(&home, cfg.servo.clone()));
    let (plan, setup, fault) = match preflight {
        Ok((mut p, s)) => {
            // Preflight needed every arm's path; running needs only this arm's joints. Keep
            // memory per agent independent of the group's size (a 10-minute 1 kHz plan of
            // four arms is ~0.5 GB in full).
            for (i, a) in p.arms.iter_mut().enumerate() {
                a.tcp = Vec::new();
                a.world = Vec::new();
                a.relative_error = Vec::new();
                if i != me {
                    a.joints = Vec::new();
                }
            }
            (p, s, None)
        }
        Err(e) => {
            let empty = Plan {
                times: vec![0.0],
                progress: vec![0.0],
                arms: Vec::new(),
                time_scale: 1.0,
                approach: 0.0,
                summary: Vec::new(),
            };
            // Nothing will move: a placeholder setup is enough to report the fault.
            let n = cell.arms.len();
            let setup = Setup {
                path: armada_motion::trajectory::MasterPath::new(Isometry3::identity(), Vec::new()),
                relative: vec![None; n],
                start_joints: cell.arms.iter().map(|a| a.home.clone()).collect(),
                approach: 0.0,
                approaching: vec![false; n],
            };
            (
                empty,
                setup,
                Some((FaultCode::PreflightFailed, e.to_string())),
            )
        }
    };
    let relative = relative.or_else(|| setup.relative[me]);
    let period = cell.period;
    let preview = if cfg.follow_latest { 0 } else { cell.preview };
    let timing = cfg.timing.as_ref().map(|p| {
        let seconds = plan.times.last().copied().unwrap_or(0.0) + plan.approach + 10.0;
        crate::timing::TimingLog::new(p, (seconds / period).ceil() as usize, leader.is_none())
    });
    let deadline = cell.deadline;
    let mut agent = Agent {
        me,
        id,
        cell_name,
        plan,
        setup,
        relative,
        leader,
        track,
        period,
        preview,
        deadline,
        out,
        driver,
        mode: Mode::Waiting,
        fault: None,
        seq: 0,
        status_seq: 0,
        last_status: None,
        last_status_sent: Instant::now(),
        schedule: None,
        start_at: None,
        speed_cap: 1.0,
        leader_planned: VecDeque::new(),
        leader_measured: None,
        last_derived: None,
        prev_q: home.clone(),
        prev_prev_q: home,
        phase: f64::NEG_INFINITY,
        starved: 0,
        alive: HashSet::new(),
        ever_alive: HashSet::new(),
        statuses: HashMap::new(),
        joints_seen,
        quiet,
        quiet_taken: VecDeque::with_capacity(64),
        answers,
        calibrations: HashMap::new(),
        expected_calibration,
        disturbance: None,
        lead: Samples::default(),
        age: Samples::default(),
        compute: Samples::default(),
        bad: bad.clone(),
        ticks: 0,
        missed: 0,
        local_brake: None,
        hung: false,
        shutdown: false,
        last_calibration_query: None,
        events: tx.clone(),
        published_until: None,
        jac: nalgebra::Matrix6xX::zeros(cell.arms[me].chain().dof()),
        solve_time: Samples::default(),
        timing,
        follow_latest: cfg.follow_latest,
        cell,
    };
    Out::send(
        &agent.out.calibration,
        &mut agent.out.buf,
        &Message::Calibration(calibration),
    );
    let _token = session
        .liveliness()
        .declare_token(key::arm(&agent.cell_name, &agent.id, Stream::Alive))
        .wait()
        .map_err(zenoh_err("declaring the liveliness token"))?;

    if let Some((code, reason)) = fault {
        agent.raise(code, reason);
    }
    let outcome = agent.control_loop(cfg, &session, &rx, stop);
    agent.driver.stop();
    agent.publish_status(true);
    drop(subs);
    drop(alive_sub);
    let report = RunReport {
        arm: agent.cell.arms[agent.me].id.to_string(),
        outcome,
        ticks: agent.ticks,
        missed_periods: agent.missed,
        leader_sample_lead_us: agent.lead.summary(),
        measured_sample_age_us: agent.age.summary(),
        compute_us: agent.compute.summary(),
        solve_us: agent.solve_time.summary(),
        bad_packets: bad.load(Ordering::Relaxed),
        phase: agent.phase,
    };
    let _ = session.close().wait();
    if let Some(t) = &agent.timing {
        t.write()?;
        if t.dropped() > 0 {
            tracing::warn!(
                dropped = t.dropped(),
                "timing records beyond the limit were dropped"
            );
        }
    }
    Ok(report)
}

impl Agent {
    fn is_master(&self) -> bool {
        self.leader.is_none()
    }

    fn end_phase(&self) -> f64 {
        self.plan.times.last().copied().unwrap_or(0.0)
    }

    fn arm_id(&self) -> &str {
        self.cell.arms[self.me].id.as_str()
    }

    /// Joints of this arm's offline plan at phase `t` (linear between samples).
    fn plan_joints(&self, t: f64) -> Vec<f64> {
        let Some(ap) = self.plan.arms.get(self.me) else {
            return self.prev_q.clone();
        };
        let times = &self.plan.times;
        if times.is_empty() || ap.joints.is_empty() {
            return self.prev_q.clone();
        }
        let x = ((t - times[0]) / self.period).clamp(0.0, (times.len() - 1) as f64);
        let i = (x.floor() as usize).min(times.len() - 1);
        let j = (i + 1).min(times.len() - 1);
        let f = x - i as f64;
        ap.joints[i]
            .iter()
            .zip(&ap.joints[j])
            .map(|(a, b)| a + (b - a) * f)
            .collect()
    }

    /// The master's TCP (in its base) and twist per second of phase at phase `t`.
    fn master_tcp(&self, t: f64) -> (Isometry3<f64>, [f64; 6]) {
        if t < 0.0 {
            return (*self.setup.path.start(), [0.0; 6]);
        }
        let s = self.setup.path.sample(t, self.plan.time_scale);
        (s.pose, s.twist)
    }

    fn progress(&self, t: f64) -> f64 {
        if t < 0.0 {
            0.0
        } else {
            self.setup.path.sample(t, self.plan.time_scale).progress
        }
    }

    /// The slave's TCP target in its own base from a leader TCP pose (leader base) at phase t.
    fn derive(&self, leader_tcp: &Isometry3<f64>, t: f64) -> Option<Isometry3<f64>> {
        let l = self.leader?;
        let rel = self.relative?;
        let me = &self.cell.arms[self.me];
        let w = self.cell.arms[l].base * leader_tcp * rel.at(self.progress(t));
        Some(me.base.inverse() * w)
    }

    /// The phase reported in stamps: before the group starts moving, one period before the
    /// first phase of the run (so no pre-start sample is mistaken for a coordinated one).
    fn published_phase(&self) -> f64 {
        if self.phase.is_finite() {
            self.phase
        } else {
            -self.plan.approach - self.period
        }
    }

    fn next_seq(&mut self) -> u64 {
        self.seq += 1;
        self.seq
    }

    fn state(&self) -> ArmState {
        if let Some((code, reason)) = &self.fault {
            return ArmState::Fault {
                code: *code,
                reason: reason.clone(),
            };
        }
        match &self.mode {
            Mode::Waiting => {
                if self.plan.arms.is_empty() {
                    ArmState::Idle
                } else {
                    ArmState::Ready
                }
            }
            Mode::Running => ArmState::Running,
            Mode::Holding { reason, .. } => ArmState::Holding {
                reason: reason.clone(),
            },
            Mode::Finished => ArmState::Finished,
        }
    }

    fn publish_status(&mut self, force: bool) {
        let state = self.state();
        let changed = self.last_status.as_ref() != Some(&state);
        if !(force || changed || self.last_status_sent.elapsed() >= Duration::from_millis(200)) {
            return;
        }
        self.status_seq += 1;
        let Ok(arm) = ArmId::new(self.arm_id().to_string()) else {
            return;
        };
        let msg = Message::ArmStatus(ArmStatus {
            arm,
            seq: self.status_seq,
            stamp: Stamp {
                unix_nanos: unix_nanos(),
                phase_time: self.published_phase(),
            },
            state: state.clone(),
        });
        Out::send(&self.out.status, &mut self.out.buf, &msg);
        self.last_status = Some(state);
        self.last_status_sent = Instant::now();
    }

    fn command_group(&mut self, command: Command) {
        let msg = Message::GroupCommand(GroupCommand {
            seq: self.next_seq(),
            issuer: self.arm_id().to_string(),
            command,
        });
        Out::send(&self.out.command, &mut self.out.buf, &msg);
    }

    /// This arm faults: it holds, tells the group why, and asks everyone to hold.
    fn raise(&mut self, code: FaultCode, reason: String) {
        if self.fault.is_some() {
            return;
        }
        tracing::error!(code = code.as_str(), %reason, "fault");
        self.fault = Some((code, reason.clone()));
        self.hold(
            format!("{} fault: {reason}", self.arm_id()),
            self.leader.is_some(),
        );
        self.publish_status(true);
        self.command_group(Command::Hold {
            reason: format!(
                "arm {} faulted ({}): {reason}",
                self.arm_id(),
                code.as_str()
            ),
        });
    }

    /// Enter a controlled hold, braking along the path: the master slows the group's time law
    /// to zero (slaves follow its braking stream); an arm that cannot follow its leader
    /// (`local`) brakes along its own plan instead.
    fn hold(&mut self, reason: String, local: bool) {
        let now = unix_nanos();
        match &self.mode {
            Mode::Finished => return,
            Mode::Holding { local: true, .. } => return,
            Mode::Holding { local: false, .. } if !local => return,
            _ => {}
        }
        if let (Some(s), Some(start)) = (self.schedule.as_mut(), self.start_at) {
            s.set_rate(seconds_between(start, now), 0.0);
            self.republish_window(now);
        }
        if local && self.local_brake.is_none() && self.phase.is_finite() {
            let rate = self.observed_rate();
            let mut s = Schedule::with_rate(0.0, self.phase, rate, BRAKE_TIME);
            s.set_rate(0.0, 0.0);
            self.local_brake = Some((s, now));
        }
        tracing::warn!(%reason, local, "holding");
        self.mode = Mode::Holding { reason, local };
        self.publish_status(true);
    }

    /// The leader's phase rate seen in its last two samples (1 if unknown).
    fn observed_rate(&self) -> f64 {
        let n = self.leader_planned.len();
        if n >= 2 {
            let a = &self.leader_planned[n - 2];
            let b = &self.leader_planned[n - 1];
            let dw = seconds_between(a.unix, b.unix);
            if dw > 0.0 {
                return ((b.phase - a.phase) / dw).clamp(0.0, 1.0);
            }
        }
        1.0
    }

    /// Master: (re)publish the planned samples for the next `preview` periods.
    fn republish_window(&mut self, now: u64) {
        let Some(start) = self.start_at else {
            return;
        };
        let period_ns = (self.period * 1e9).round() as u64;
        let k_now = now.saturating_sub(start) / period_ns.max(1);
        for j in 1..=u64::from(self.preview) {
            let w = start + (k_now + j) * period_ns;
            self.publish_planned_at(w);
        }
    }

    /// Master: the planned sample for execution time `w`.
    fn publish_planned_at(&mut self, w: u64) {
        let (Some(s), Some(start)) = (self.schedule, self.start_at) else {
            return;
        };
        let ws = seconds_between(start, w);
        let t = s.phase(ws).min(self.end_phase());
        let rate = if t >= self.end_phase() {
            0.0
        } else {
            s.rate(ws)
        };
        let (pose, twist) = self.master_tcp(t);
        let velocity = twist.map(|v| v * rate);
        if let Some(log) = self.timing.as_mut() {
            log.published(w, unix_nanos());
        }
        self.send_pose(PoseSource::Planned, w, t, &pose, velocity);
    }

    fn send_pose(
        &mut self,
        source: PoseSource,
        w: u64,
        t: f64,
        pose: &Isometry3<f64>,
        velocity: [f64; 6],
    ) {
        let Ok(arm) = ArmId::new(self.arm_id().to_string()) else {
            return;
        };
        let msg = Message::PoseSample(PoseSample {
            arm,
            seq: self.next_seq(),
            stamp: Stamp {
                unix_nanos: w,
                phase_time: t,
            },
            pose: to_wire_pose(pose),
            velocity,
            source,
        });
        let publisher = match source {
            PoseSource::Planned => &self.out.planned,
            PoseSource::Measured => &self.out.measured,
        };
        Out::send(publisher, &mut self.out.buf, &msg);
    }

    /// Handles one event from the network.
    fn on_event(&mut self, ev: Event) {
        match ev {
            Event::LeaderPlanned(p, received) => {
                if let Some(log) = self.timing.as_mut() {
                    log.received(p.stamp.unix_nanos, received, unix_nanos());
                }
                let t = p.stamp.phase_time;
                let Some(pose) = from_wire_pose(&p.pose) else {
                    self.bad.fetch_add(1, Ordering::Relaxed);
                    return;
                };
                let timed = Timed {
                    unix: p.stamp.unix_nanos,
                    phase: t,
                    pose,
                    twist: p.velocity,
                    received,
                };
                // Keep by execution time; a newer version (after a schedule change) replaces.
                // Samples arrive nearly in order: search from the newest end.
                let after = self
                    .leader_planned
                    .iter()
                    .rposition(|x| x.unix <= timed.unix);
                match after {
                    Some(i) if self.leader_planned[i].unix == timed.unix => {
                        self.leader_planned[i] = timed
                    }
                    Some(i) => self.leader_planned.insert(i + 1, timed),
                    None => self.leader_planned.push_front(timed),
                }
                while self.leader_planned.len() > 4096 {
                    self.leader_planned.pop_front();
                }
                // Pass our own derived pose on at once (chains keep their preview), unless we
                // brake on our own plan: then `slave_tick` publishes that plan's pose instead.
                if self.track == Track::Planned && !self.hung && self.local_brake.is_none() {
                    self.publish_derived(&timed);
                }
            }
            Event::LeaderMeasured(p, received) => {
                if let Some(pose) = from_wire_pose(&p.pose) {
                    self.age
                        .push(seconds_between(p.stamp.unix_nanos, received) * 1e6);
                    self.leader_measured = Some(Timed {
                        unix: p.stamp.unix_nanos,
                        phase: p.stamp.phase_time,
                        pose,
                        twist: p.velocity,
                        received,
                    });
                }
            }
            Event::Command(c) => self.on_command(c),
            Event::Status(s) => {
                let arm = s.arm.as_str().to_string();
                if arm != self.arm_id() {
                    if let ArmState::Fault { code, reason } = &s.state
                        && !matches!(self.mode, Mode::Holding { .. } | Mode::Finished)
                        && self.start_at.is_some()
                    {
                        let why = format!("arm {arm} faulted ({}): {reason}", code.as_str());
                        let local = self.leader_lost();
                        self.hold(why, local);
                    }
                    if let ArmState::Fault { code, reason } = &s.state
                        && self.is_master()
                        && self.start_at.is_none()
                    {
                        tracing::warn!(arm, code = code.as_str(), %reason, "peer cannot start");
                    }
                }
                self.statuses.insert(arm, s.state);
            }
            Event::Speed(s) => {
                if self.is_master() && s.factor < self.speed_cap {
                    self.speed_cap = s.factor;
                    tracing::info!(
                        arm = s.arm.as_str(),
                        factor = s.factor,
                        "group slowed on request"
                    );
                    if let (Some(sched), Some(start)) = (self.schedule.as_mut(), self.start_at)
                        && self.mode == Mode::Running
                    {
                        let now = unix_nanos();
                        sched.set_rate(seconds_between(start, now), s.factor);
                        self.republish_window(now);
                    }
                }
            }
            Event::Alive(arm, up) => {
                if up {
                    self.alive.insert(arm.clone());
                    self.ever_alive.insert(arm);
                } else {
                    self.alive.remove(&arm);
                    let finished = matches!(self.statuses.get(&arm), Some(ArmState::Finished))
                        || self.mode == Mode::Finished;
                    if self.start_at.is_some() && self.cell.index_of(&arm).is_some() && !finished {
                        let code = FaultCode::PeerExited;
                        let why =
                            format!("arm {arm} left the group (its liveliness token is gone)");
                        let leader_gone = self
                            .leader
                            .is_some_and(|l| self.cell.arms[l].id == arm.as_str());
                        if leader_gone {
                            self.raise(code, why);
                        } else if !matches!(self.mode, Mode::Finished) {
                            if self.is_master() {
                                self.raise(code, why);
                            } else {
                                self.hold(why, false);
                            }
                        }
                    }
                }
            }
            Event::Calibration(c) => {
                self.calibrations.insert(c.arm.as_str().to_string(), c.hash);
            }
        }
    }

    /// Handles the leader samples that arrived without waking the loop, in arrival order.
    fn take_quiet(&mut self) {
        if let Ok(mut q) = self.quiet.lock() {
            std::mem::swap(&mut *q, &mut self.quiet_taken);
        }
        while let Some(ev) = self.quiet_taken.pop_front() {
            self.on_event(ev);
        }
    }

    /// Answers the calibration queries that arrived (a few per peer at start-up).
    fn answer_queries(&mut self) {
        while let Ok(Some(query)) = self.answers.queryable.try_recv() {
            if let Err(e) = query
                .reply(self.answers.key.as_str(), self.answers.bytes.as_slice())
                .wait()
            {
                tracing::debug!(error = %e, "calibration reply failed");
            }
        }
    }

    /// Whether our leader can no longer be followed (gone or faulted).
    fn leader_lost(&self) -> bool {
        let Some(l) = self.leader else {
            return false;
        };
        let lid = self.cell.arms[l].id.as_str();
        !self.alive.contains(lid) || matches!(self.statuses.get(lid), Some(ArmState::Fault { .. }))
    }

    fn on_command(&mut self, c: GroupCommand) {
        match c.command {
            Command::Start { at_unix_nanos } => {
                if self.start_at.is_none() && self.fault.is_none() && !self.plan.arms.is_empty() {
                    self.start_at = Some(at_unix_nanos);
                    if self.is_master() {
                        self.schedule = Some(Schedule::new(0.0, -self.plan.approach, BRAKE_TIME));
                    }
                    tracing::info!(at = at_unix_nanos, "start");
                }
            }
            Command::Hold { reason } => {
                if self.start_at.is_some() {
                    let local = self.leader_lost();
                    self.hold(reason, local);
                }
            }
            Command::Resume => {
                let resumable =
                    matches!(self.mode, Mode::Holding { local: false, .. }) && self.fault.is_none();
                if !resumable {
                    return;
                }
                if self.is_master() {
                    let blocked = self.cell.arms.iter().any(|a| {
                        !self.alive.contains(a.id.as_str())
                            || matches!(
                                self.statuses.get(a.id.as_str()),
                                Some(ArmState::Fault { .. })
                            )
                    });
                    if blocked {
                        tracing::warn!("resume refused: an arm is gone or faulted");
                        return;
                    }
                    if let (Some(s), Some(start)) = (self.schedule.as_mut(), self.start_at) {
                        let now = unix_nanos();
                        s.set_rate(seconds_between(start, now), self.speed_cap);
                        self.republish_window(now);
                    }
                }
                self.mode = Mode::Running;
                self.publish_status(true);
            }
            Command::Shutdown => self.shutdown = true,
            Command::Disturb {
                arm,
                offset,
                duration,
            } => {
                if arm.as_str() == self.arm_id() {
                    self.disturbance = Some((unix_nanos(), offset, duration));
                }
            }
        }
    }
}

/// Shortest interval between two `joints` samples of an agent, s (250 Hz).
pub const JOINTS_PERIOD: f64 = 0.004;

/// Time a full stop from rate 1 (or a restart to it) takes, s.
pub const BRAKE_TIME: f64 = 0.3;

impl Agent {
    fn outcome(&self) -> Outcome {
        if let Some((code, reason)) = &self.fault {
            return Outcome::Faulted {
                code: fault_name(*code),
                reason: reason.clone(),
            };
        }
        match &self.mode {
            Mode::Finished => Outcome::Finished,
            Mode::Holding { reason, .. } => Outcome::Faulted {
                code: "group_hold".into(),
                reason: reason.clone(),
            },
            _ => Outcome::Shutdown,
        }
    }

    fn control_loop(
        &mut self,
        cfg: &AgentConfig,
        session: &zenoh::Session,
        rx: &mpsc::Receiver<Event>,
        stop: &AtomicBool,
    ) -> Outcome {
        let period_ns = (self.period * 1e9).round().max(1.0) as u64;
        let launched = Instant::now();
        let mut settled_since: Option<Instant> = None;
        let mut next = unix_nanos() + period_ns;
        self.publish_status(true);
        loop {
            // Wait for the tick, handing every arriving event to the loop as it comes.
            loop {
                let now = unix_nanos();
                if now >= next {
                    break;
                }
                let wait = Duration::from_nanos((next - now).min(1_000_000));
                match rx.recv_timeout(wait) {
                    Ok(ev) => self.on_event(ev),
                    Err(mpsc::RecvTimeoutError::Timeout) => {}
                    Err(mpsc::RecvTimeoutError::Disconnected) => break,
                }
            }
            while let Ok(ev) = rx.try_recv() {
                self.on_event(ev);
            }
            self.take_quiet();
            self.answer_queries();
            if stop.load(Ordering::Relaxed) || self.shutdown {
                return self.outcome();
            }
            let now = unix_nanos();
            let w = next;
            if self.start_at.is_some() && now > w + period_ns {
                self.missed += 1;
            }
            let t0 = Instant::now();
            self.tick(w, cfg);
            if self.start_at.is_some_and(|s| w >= s) {
                self.compute.push(t0.elapsed().as_secs_f64() * 1e6);
            }

            // The next tick: on the group's grid once a start is known.
            next = match self.start_at {
                Some(s) if w + period_ns >= s => {
                    let from = (w + 1).max(s);
                    s + (from - s).div_ceil(period_ns) * period_ns
                }
                Some(s) if w + period_ns < s && w + 2 * period_ns > s => s,
                _ => w + period_ns,
            };
            let now = unix_nanos();
            if next + 10 * period_ns < now {
                // Far behind (the process was stopped): skip ahead instead of bursting.
                let skipped = (now - next) / period_ns;
                // Only periods of the run count as missed (not waiting for the start).
                if self.start_at.is_some_and(|s| next >= s) {
                    self.missed += skipped;
                }
                next += skipped * period_ns;
            }

            if self.is_master() && self.start_at.is_none() {
                self.try_start(session);
            }
            // Bounded waiting: no start in time, or nobody shuts us down after the end.
            if self.start_at.is_none()
                && self.fault.is_none()
                && launched.elapsed() > cfg.start_timeout
            {
                // Name each arm that is not ready, and why if it faulted (a peer that
                // refused to start, e.g. on a calibration mismatch, says so in its status).
                let missing: Vec<String> = self
                    .cell
                    .arms
                    .iter()
                    .filter(|a| !matches!(self.statuses.get(a.id.as_str()), Some(ArmState::Ready)))
                    .map(|a| match self.statuses.get(a.id.as_str()) {
                        Some(ArmState::Fault { code, reason }) => {
                            format!("{} ({}: {reason})", a.id, code.as_str())
                        }
                        _ => a.id.to_string(),
                    })
                    .collect();
                self.raise(
                    FaultCode::LostPeer,
                    format!(
                        "no start within {:.0} s; not ready: {}",
                        cfg.start_timeout.as_secs_f64(),
                        missing.join(", ")
                    ),
                );
            }
            let settled =
                self.fault.is_some() || matches!(self.mode, Mode::Finished | Mode::Holding { .. });
            match (settled, settled_since) {
                (true, None) => settled_since = Some(Instant::now()),
                (true, Some(since)) if since.elapsed() > cfg.linger => return self.outcome(),
                (false, Some(_)) => settled_since = None,
                _ => {}
            }
        }
    }

    /// Master, before the start: start once every arm is alive, ready and agrees on the cell's
    /// calibration.
    fn try_start(&mut self, session: &zenoh::Session) {
        if self.fault.is_some() || self.mode != Mode::Waiting || self.plan.arms.is_empty() {
            return;
        }
        let missing_calibration = self
            .cell
            .arms
            .iter()
            .any(|a| !self.calibrations.contains_key(a.id.as_str()));
        if missing_calibration
            && self
                .last_calibration_query
                .is_none_or(|t| t.elapsed() > Duration::from_millis(300))
        {
            self.last_calibration_query = Some(Instant::now());
            let tx_bad = self.bad.clone();
            // Replies arrive asynchronously (our own is answered by this loop's next period):
            // into the loop's channel, whenever they come.
            let tx = self.events.clone();
            // Replies travel with the query's congestion control: drop, so that no agent's
            // control loop waits on a congested link to answer (we ask again in 300 ms).
            let _ = session
                .get(key::all_arms(&self.cell_name, Stream::Calibration))
                .congestion_control(zenoh::qos::CongestionControl::Drop)
                .callback(move |reply| {
                    if let Ok(sample) = reply.result() {
                        match armada_protocol::decode(&sample.payload().to_bytes()) {
                            Ok(Message::Calibration(c)) => {
                                let _ = tx.send(Event::Calibration(c));
                            }
                            _ => {
                                tx_bad.fetch_add(1, Ordering::Relaxed);
                            }
                        }
                    }
                })
                .wait();
        }
        for a in &self.cell.arms {
            if let (Some(got), Some(want)) = (
                self.calibrations.get(a.id.as_str()),
                self.expected_calibration.get(a.id.as_str()),
            ) && got != want
            {
                let why = format!(
                    "arm {} publishes calibration hash {got:016x}, this cell expects {want:016x}",
                    a.id
                );
                self.raise(FaultCode::CalibrationMismatch, why);
                return;
            }
        }
        let ready = self.cell.arms.iter().all(|a| {
            self.alive.contains(a.id.as_str())
                && self.calibrations.contains_key(a.id.as_str())
                && (a.id == self.cell.arms[self.me].id
                    || matches!(self.statuses.get(a.id.as_str()), Some(ArmState::Ready)))
        });
        if ready {
            let at = add_seconds(unix_nanos(), 0.25);
            self.command_group(Command::Start { at_unix_nanos: at });
            self.on_command(GroupCommand {
                seq: 0,
                issuer: String::new(),
                command: Command::Start { at_unix_nanos: at },
            });
        }
    }

    /// One control period at wall time `w`.
    fn tick(&mut self, w: u64, cfg: &AgentConfig) {
        self.ticks += 1;
        if let Some(at) = cfg.crash_at
            && self.start_at.is_some()
            && self.phase >= at
        {
            tracing::error!(
                phase = self.phase,
                "crashing on purpose (test fault injection)"
            );
            std::process::exit(101);
        }
        if let Some(at) = cfg.hang_at
            && self.start_at.is_some()
            && self.phase >= at
        {
            if !self.hung {
                tracing::error!(
                    phase = self.phase,
                    "hanging on purpose (test fault injection)"
                );
            }
            self.hung = true;
        }
        if self.hung {
            return;
        }
        let q = match self.start_at {
            Some(s) if w >= s => {
                if self.is_master() {
                    self.master_tick(w, s)
                } else {
                    self.slave_tick(w)
                }
            }
            _ => self.prev_q.clone(),
        };
        self.apply(&q);
        self.check_peers(w);
        self.publish_status(false);
    }

    /// Commands the driver, then publishes what it measures.
    fn apply(&mut self, q: &[f64]) {
        if let Err(e) = self.driver.command(q, self.period)
            && self.fault.is_none()
        {
            self.raise(FaultCode::Driver, e.to_string());
        }
        self.prev_prev_q = std::mem::replace(&mut self.prev_q, q.to_vec());
        let m = self.driver.read();
        let now = unix_nanos();
        let arm = &self.cell.arms[self.me];
        // The measured TCP twist, J·q̇ moved from the tip to the TCP (no allocation: the
        // Jacobian's storage is kept between periods).
        if let Ok(tip) = arm.chain().jacobian_into(&m.positions, &mut self.jac) {
            let tcp = tip * arm.tool;
            let mut v = nalgebra::Vector6::zeros();
            for (c, qd) in m.velocities.iter().enumerate() {
                v += self.jac.column(c) * *qd;
            }
            let w = Vector3::new(v[3], v[4], v[5]);
            let lever = tcp.translation.vector - tip.translation.vector;
            let lin = Vector3::new(v[0], v[1], v[2]) + w.cross(&lever);
            let phase = self.published_phase();
            self.send_pose(
                PoseSource::Measured,
                now,
                phase,
                &tcp,
                [lin.x, lin.y, lin.z, w.x, w.y, w.z],
            );
        }
        // Joint telemetry at most every JOINTS_PERIOD (every period at 200 Hz, every fourth
        // at 1 kHz): it is telemetry and the master's liveness signal, not the control path.
        let every = ((JOINTS_PERIOD / self.period).round() as u64).max(1);
        if !self.ticks.is_multiple_of(every) {
            return;
        }
        let Ok(id) = ArmId::new(self.arm_id().to_string()) else {
            return;
        };
        let msg = Message::JointSample(JointSample {
            arm: id,
            seq: self.next_seq(),
            stamp: Stamp {
                unix_nanos: now,
                phase_time: self.published_phase(),
            },
            positions: m.positions,
            velocities: m.velocities,
        });
        Out::send(&self.out.joints, &mut self.out.buf, &msg);
    }

    /// Master: any arm whose joint stream went stale while running faults the group.
    fn check_peers(&mut self, w: u64) {
        if !self.is_master() || self.start_at.is_none_or(|s| w < s) || self.mode != Mode::Running {
            return;
        }
        // Peer state streams are telemetry, not the control path: allow twice the deadline.
        let limit = f64::from(2 * self.deadline + 2) * self.period;
        let mut stale = None;
        let now = unix_nanos();
        if let Ok(seen) = self.joints_seen.lock() {
            for a in &self.cell.arms {
                if a.id == self.cell.arms[self.me].id {
                    continue;
                }
                match seen.get(a.id.as_str()) {
                    Some(t) if seconds_between(*t, now) > limit => stale = Some(a.id.clone()),
                    None => stale = Some(a.id.clone()),
                    _ => {}
                }
            }
        }
        if let Some(arm) = stale {
            self.raise(
                FaultCode::LostPeer,
                format!(
                    "arm {arm}'s joint stream is older than {:.0} ms",
                    limit * 1e3
                ),
            );
        }
    }

    /// Solves IK for a TCP target near the previous command and checks the speed.
    fn solve(&mut self, tcp: &Isometry3<f64>, t: f64) -> Option<Vec<f64>> {
        let arm = &self.cell.arms[self.me];
        let result = arm
            .solver
            .solve_near(&tip_target(arm, tcp), &self.prev_q, None);
        match result {
            Ok(q) => {
                for (j, &qj) in q.iter().enumerate() {
                    // Read per joint (no per-period allocation; `raise` needs `&mut self`).
                    let vmax = self.cell.arms[self.me].chain().joints()[j].limits.velocity;
                    let v = (qj - self.prev_q[j]).abs() / self.period;
                    if v > vmax * 1.02 {
                        self.raise(
                            FaultCode::VelocityLimit,
                            format!("joint {} would move at {v:.3} rad/s, limit {vmax:.3} at t = {t:.3} s", j + 1),
                        );
                        return None;
                    }
                    if v > vmax * 0.9 && self.leader.is_some() && self.track == Track::Measured {
                        let factor = (self.observed_rate() * 0.85 * vmax / v).clamp(0.05, 1.0);
                        self.request_speed(factor);
                    }
                }
                Some(q)
            }
            Err(e) => {
                let code = match e {
                    armada_kinematics::KinematicsError::JointLimit { .. } => FaultCode::JointLimit,
                    _ => FaultCode::IkFailure,
                };
                self.raise(code, format!("at t = {t:.3} s: {e}"));
                None
            }
        }
    }

    fn request_speed(&mut self, factor: f64) {
        let Ok(arm) = ArmId::new(self.arm_id().to_string()) else {
            return;
        };
        let msg = Message::SpeedRequest(SpeedRequest {
            arm,
            seq: self.next_seq(),
            factor,
        });
        Out::send(&self.out.speed, &mut self.out.buf, &msg);
    }

    fn master_tick(&mut self, w: u64, start: u64) -> Vec<f64> {
        let Some(sched) = self.schedule else {
            return self.prev_q.clone();
        };
        let ws = seconds_between(start, w);
        let end = self.end_phase();
        let mut t = sched.phase(ws);
        if t >= end {
            t = end;
            if self.mode == Mode::Running {
                self.mode = Mode::Finished;
                self.publish_status(true);
            }
        } else if self.mode == Mode::Waiting {
            self.mode = Mode::Running;
            self.publish_status(true);
        }
        self.phase = t;
        // Publish every execution time up to `preview` periods ahead not yet published (the
        // first tick publishes the whole window, so followers never start starved).
        let period_ns = (self.period * 1e9).round() as u64;
        let ahead = w + u64::from(self.preview) * period_ns;
        let mut next = self.published_until.map_or(w, |p| (p + period_ns).max(w));
        while next <= ahead {
            self.publish_planned_at(next);
            next += period_ns;
        }
        self.published_until = Some(ahead);
        if t < 0.0 || self.fault.is_some() {
            // Approach, or a fault: follow the preflighted plan along the (braking) schedule,
            // the same path the published samples describe and the followers brake along, so
            // a coupled load is not strained by a master standing still under braking slaves.
            return self.plan_joints(t);
        }
        let solve_started = Instant::now();
        let (tcp, _) = self.master_tcp(t);
        let Some(q) = self.solve(&tcp, t) else {
            return self.prev_q.clone();
        };
        self.solve_time
            .push(solve_started.elapsed().as_secs_f64() * 1e6);
        self.apply_disturbance(&tcp, &q);
        q
    }

    /// A requested push: the simulated arm is displaced by a smooth bump in TCP position.
    fn apply_disturbance(&mut self, tcp: &Isometry3<f64>, q: &[f64]) {
        let Some((at, offset, duration)) = self.disturbance else {
            return;
        };
        let s = seconds_between(at, unix_nanos()) / duration;
        let bump = if (0.0..=1.0).contains(&s) {
            (std::f64::consts::PI * s).sin().powi(2)
        } else {
            0.0
        };
        let pushed = Translation3::new(offset[0] * bump, offset[1] * bump, offset[2] * bump) * tcp;
        let arm = &self.cell.arms[self.me];
        let dq = match arm.solver.solve_near(&tip_target(arm, &pushed), q, None) {
            Ok(qp) => qp.iter().zip(q).map(|(a, b)| a - b).collect::<Vec<_>>(),
            Err(_) => vec![0.0; q.len()],
        };
        self.driver.set_external_offset(&dq);
        if s > 1.0 {
            self.driver.set_external_offset(&vec![0.0; q.len()]);
            self.disturbance = None;
        }
    }

    /// The leader's planned pose for execution time `w` (interpolated between samples).
    fn leader_at(&mut self, w: u64) -> Option<Timed> {
        if self.follow_latest {
            // Streaming without preview: the newest pose there is, however old.
            while self.leader_planned.len() > 1 {
                self.leader_planned.pop_front();
            }
            return self.leader_planned.back().copied().filter(|s| s.unix <= w);
        }
        while self.leader_planned.len() > 2
            && self
                .leader_planned
                .get(1)
                .is_some_and(|s| s.unix + 1_000_000_000 < w)
        {
            self.leader_planned.pop_front();
        }
        let i = self.leader_planned.iter().position(|s| s.unix >= w)?;
        let b = self.leader_planned[i];
        if b.unix == w || i == 0 {
            return (b.unix == w).then_some(b);
        }
        let a = self.leader_planned[i - 1];
        let f = (w - a.unix) as f64 / (b.unix - a.unix) as f64;
        let p = a
            .pose
            .translation
            .vector
            .lerp(&b.pose.translation.vector, f);
        let r = a.pose.rotation.slerp(&b.pose.rotation, f);
        Some(Timed {
            unix: w,
            phase: a.phase + (b.phase - a.phase) * f,
            pose: Isometry3::from_parts(Translation3::from(p), r),
            twist: b.twist,
            received: b.received,
        })
    }

    /// The leader's measured pose extrapolated with its velocity to wall time `w`.
    fn leader_measured_at(&self, w: u64) -> Option<(Isometry3<f64>, f64)> {
        let m = self.leader_measured?;
        let dt = seconds_between(m.unix, w);
        let v = Vector3::new(m.twist[0], m.twist[1], m.twist[2]);
        let om = Vector3::new(m.twist[3], m.twist[4], m.twist[5]);
        let p = m.pose.translation.vector + v * dt;
        let r = UnitQuaternion::from_scaled_axis(om * dt) * m.pose.rotation;
        Some((Isometry3::from_parts(Translation3::from(p), r), dt))
    }

    fn slave_tick(&mut self, w: u64) -> Vec<f64> {
        if let Some((brake, origin)) = self.local_brake {
            let t = brake.phase(seconds_between(origin, w));
            self.phase = t;
            let q = self.plan_joints(t);
            if let Ok(tcp) = self.cell.arms[self.me].tcp(&q) {
                self.send_pose(PoseSource::Planned, w, t, &tcp, [0.0; 6]);
            }
            return q;
        }
        if self.fault.is_some() {
            return self.prev_q.clone();
        }
        let Some(ls) = self.leader_at(w) else {
            self.starved += 1;
            if self.starved > self.deadline {
                let leader = self
                    .leader
                    .map(|l| self.cell.arms[l].id.to_string())
                    .unwrap_or_default();
                self.raise(
                    FaultCode::StaleLeader,
                    format!("no pose from leader {leader} for {} periods", self.starved),
                );
            }
            return self.prev_q.clone();
        };
        self.starved = 0;
        self.lead.push(seconds_between(ls.received, w) * 1e6);
        let t = ls.phase;
        self.phase = t;
        if self.mode == Mode::Waiting {
            self.mode = Mode::Running;
            self.publish_status(true);
        }
        if t < 0.0 {
            return self.plan_joints(t);
        }
        if let Some(log) = self.timing.as_mut() {
            log.used(w, ls.unix, ls.phase);
        }
        let solve_started = Instant::now();
        let leader_tcp = match self.track {
            Track::Planned => ls.pose,
            Track::Measured => match self.leader_measured_at(w) {
                Some((p, age)) if age <= f64::from(self.deadline) * self.period => p,
                _ => {
                    self.raise(
                        FaultCode::StaleLeader,
                        "the leader's measured pose is older than the deadline".into(),
                    );
                    return self.prev_q.clone();
                }
            },
        };
        let Some(target) = self.derive(&leader_tcp, t) else {
            return self.prev_q.clone();
        };
        let Some(q) = self.solve(&target, t) else {
            return self.prev_q.clone();
        };
        self.solve_time
            .push(solve_started.elapsed().as_secs_f64() * 1e6);
        if self.track == Track::Measured {
            self.send_pose(PoseSource::Planned, w, t, &target, [0.0; 6]);
        }
        let leader_done = self.leader.is_some_and(|l| {
            matches!(
                self.statuses.get(self.cell.arms[l].id.as_str()),
                Some(ArmState::Finished)
            )
        });
        if t >= self.end_phase() - 1e-9 && leader_done && self.mode == Mode::Running {
            self.mode = Mode::Finished;
            self.publish_status(true);
        }
        q
    }

    /// Slave: publish our own planned pose for a leader sample (so our followers can follow).
    fn publish_derived(&mut self, ls: &Timed) {
        let pose = if ls.phase < 0.0 {
            match self.cell.arms[self.me].tcp(&self.plan_joints(ls.phase)) {
                Ok(p) => p,
                Err(_) => return,
            }
        } else {
            match self.derive(&ls.pose, ls.phase) {
                Some(p) => p,
                None => return,
            }
        };
        let mut velocity = [0.0; 6];
        if let Some(prev) = self.last_derived
            && ls.unix > prev.unix
        {
            let dt = seconds_between(prev.unix, ls.unix);
            let v = (pose.translation.vector - prev.pose.translation.vector) / dt;
            let om = (pose.rotation * prev.pose.rotation.inverse()).scaled_axis() / dt;
            velocity = [v.x, v.y, v.z, om.x, om.y, om.z];
        }
        self.last_derived = Some(Timed { pose, ..*ls });
        self.send_pose(PoseSource::Planned, ls.unix, ls.phase, &pose, velocity);
    }
}
