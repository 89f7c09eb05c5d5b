//! Zenoh declarations of one agent: its publishers ([`Out`]), the subscriptions whose
//! callbacks feed the control loop ([`subscribe`]), the calibration queryable ([`Answers`]) and
//! the liveliness token.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use armada_motion::{Cell, Role, Track};
use armada_protocol::key::{Congestion, ParsedKey, Priority, Qos};
use armada_protocol::{
    ArmId, ArmStatus, CellName, Disturbance, DisturbanceState, GroupCommand, GroupTopic,
    JointSample, Message, MessageBody, PoseSample, PoseSource, SpeedRequest, Stamp, Stream,
    encode_body_into, key,
};
use zenoh::Wait;

use crate::clock::unix_nanos;
use crate::error::{AgentError, zenoh_err};
use crate::events::{Event, Inbox, Sink};

type Publisher = zenoh::pubsub::Publisher<'static>;

/// This arm's publishers, with the messages it sends kept between periods (their id and
/// buffers are allocated once, not per sample).
pub(crate) struct Out {
    planned: Publisher,
    measured: Publisher,
    joints: Publisher,
    status: Publisher,
    speed: Publisher,
    disturbance: Publisher,
    target_rejected: Publisher,
    /// `_group/start` (only the master's puts pass a secured cell's access control).
    start: Publisher,
    /// `_group/hold/<this arm>`.
    hold: Publisher,
    calibration: Publisher,
    /// `roster` (only the master's puts pass a secured cell's access control: it is its key).
    roster: Publisher,
    buf: Vec<u8>,
    pose: PoseSample,
    joint: JointSample,
    speed_msg: SpeedRequest,
    disturbance_msg: Disturbance,
    seq: u64,
    /// Messages that could not be encoded (a defect: every outgoing field is finite by then).
    pub unencodable: u64,
}

/// Declares a publisher with the QoS of its stream.
fn declare(session: &zenoh::Session, key: String, qos: Qos) -> Result<Publisher, AgentError> {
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

impl Out {
    /// Declares every publisher of arm `id`.
    pub fn declare(
        session: &zenoh::Session,
        cell: &CellName,
        id: &ArmId,
        dof: usize,
    ) -> Result<Out, AgentError> {
        let stamp = Stamp {
            unix_nanos: 0,
            phase_time: 0.0,
        };
        Ok(Out {
            planned: declare(
                session,
                key::arm(cell, id, Stream::PosePlanned),
                Qos::REAL_TIME,
            )?,
            measured: declare(
                session,
                key::arm(cell, id, Stream::PoseMeasured),
                Qos::REAL_TIME,
            )?,
            joints: declare(session, key::arm(cell, id, Stream::Joints), Qos::REAL_TIME)?,
            // Repeated while they hold: dropped rather than waited for on a congested or cut
            // link (a control loop that waits there stops commanding its arm).
            status: declare(session, key::arm(cell, id, Stream::Status), Qos::HEARTBEAT)?,
            speed: declare(session, key::arm(cell, id, Stream::Speed), Qos::HEARTBEAT)?,
            disturbance: declare(
                session,
                key::arm(cell, id, Stream::Disturbance),
                Qos::REAL_TIME,
            )?,
            target_rejected: declare(
                session,
                key::arm(cell, id, Stream::TargetRejected),
                Qos::CONTROL,
            )?,
            start: declare(session, key::group(cell, &GroupTopic::Start), Qos::COMMAND)?,
            hold: declare(
                session,
                key::group(
                    cell,
                    &GroupTopic::Hold {
                        identity: id.to_string(),
                    },
                ),
                Qos::COMMAND,
            )?,
            calibration: declare(
                session,
                key::arm(cell, id, Stream::Calibration),
                Qos::CONFIG,
            )?,
            roster: declare(session, key::arm(cell, id, Stream::Roster), Qos::HEARTBEAT)?,
            buf: Vec::with_capacity(512),
            pose: PoseSample {
                arm: id.clone(),
                seq: 0,
                stamp,
                pose: armada_protocol::Pose {
                    translation: [0.0; 3],
                    quat: [1.0, 0.0, 0.0, 0.0],
                },
                velocity: [0.0; 6],
                source: PoseSource::Planned,
            },
            joint: JointSample {
                arm: id.clone(),
                seq: 0,
                stamp,
                positions: Vec::with_capacity(dof),
                velocities: Vec::with_capacity(dof),
            },
            speed_msg: SpeedRequest {
                arm: id.clone(),
                seq: 0,
                factor: 1.0,
            },
            disturbance_msg: Disturbance {
                arm: id.clone(),
                seq: 0,
                stamp,
                offset: armada_protocol::Pose::IDENTITY,
                velocity: [0.0; 6],
                peak: 0.0,
                state: DisturbanceState::Small,
            },
            seq: 0,
            unencodable: 0,
        })
    }

    fn next_seq(&mut self) -> u64 {
        self.seq += 1;
        self.seq
    }

    fn put<T: MessageBody>(
        publisher: &Publisher,
        buf: &mut Vec<u8>,
        body: &T,
        unencodable: &mut u64,
    ) {
        match encode_body_into(body, buf) {
            Ok(()) => {
                if let Err(e) = publisher.put(buf.as_slice()).wait() {
                    tracing::debug!(error = %e, "put failed");
                }
            }
            Err(e) => {
                *unencodable += 1;
                tracing::warn!(error = %e, "message not encoded");
            }
        }
    }

    /// Publishes a pose of this arm for execution (or measurement) time `w` at phase `t`.
    pub fn pose(
        &mut self,
        source: PoseSource,
        w: u64,
        t: f64,
        pose: &nalgebra::Isometry3<f64>,
        velocity: [f64; 6],
    ) {
        let seq = self.next_seq();
        let p = &mut self.pose;
        p.seq = seq;
        p.stamp = Stamp {
            unix_nanos: w,
            phase_time: t,
        };
        p.pose = crate::wire::to_wire_pose(pose);
        p.velocity = velocity;
        p.source = source;
        let publisher = match source {
            PoseSource::Planned => &self.planned,
            PoseSource::Measured => &self.measured,
        };
        Self::put(publisher, &mut self.buf, &self.pose, &mut self.unencodable);
    }

    /// Publishes this arm's measured joints.
    pub fn joints(&mut self, stamp: Stamp, positions: &[f64], velocities: &[f64]) {
        let seq = self.next_seq();
        let j = &mut self.joint;
        j.seq = seq;
        j.stamp = stamp;
        j.positions.clear();
        j.positions.extend_from_slice(positions);
        j.velocities.clear();
        j.velocities.extend_from_slice(velocities);
        Self::put(
            &self.joints,
            &mut self.buf,
            &self.joint,
            &mut self.unencodable,
        );
    }

    /// Asks the master to cap the group's speed at `factor`.
    pub fn speed(&mut self, factor: f64) {
        let seq = self.next_seq();
        self.speed_msg.seq = seq;
        self.speed_msg.factor = factor;
        Self::put(
            &self.speed,
            &mut self.buf,
            &self.speed_msg,
            &mut self.unencodable,
        );
    }

    /// Reports this arm's displacement from its command, measured at `stamp` (phase `t`).
    pub fn disturbance(&mut self, r: &crate::disturbance::Report, stamp: u64, t: f64) {
        let seq = self.next_seq();
        let d = &mut self.disturbance_msg;
        d.seq = seq;
        d.stamp = Stamp {
            unix_nanos: stamp,
            phase_time: t,
        };
        d.offset = crate::wire::to_wire_pose(&r.offset);
        d.velocity = r.velocity;
        d.peak = r.peak;
        d.state = r.state;
        Self::put(
            &self.disturbance,
            &mut self.buf,
            &self.disturbance_msg,
            &mut self.unencodable,
        );
    }

    /// Says that this live master refused a target (`rejected` so far) and why.
    pub fn target_rejected(&mut self, why: &str, rejected: u64, t: f64) {
        let mut reason = why.to_string();
        if reason.len() > armada_protocol::MAX_TEXT_BYTES {
            let mut cut = armada_protocol::MAX_TEXT_BYTES;
            while !reason.is_char_boundary(cut) {
                cut -= 1;
            }
            reason.truncate(cut);
        }
        let msg = armada_protocol::TargetRejected {
            arm: self.pose.arm.clone(),
            seq: self.next_seq(),
            stamp: Stamp {
                unix_nanos: unix_nanos(),
                phase_time: t,
            },
            rejected,
            reason,
        };
        Self::put(
            &self.target_rejected,
            &mut self.buf,
            &msg,
            &mut self.unencodable,
        );
    }

    /// Publishes this arm's status.
    pub fn status(&mut self, status: &ArmStatus) {
        Self::put(&self.status, &mut self.buf, status, &mut self.unencodable);
    }

    /// Sends a command to the whole group, as `issuer` (this arm's id), on the key of its
    /// kind. An agent sends only starts and holds; the other kinds are operators' and are
    /// not sent.
    pub fn command(&mut self, issuer: &str, command: armada_protocol::Command) {
        let seq = self.next_seq();
        let publisher = match GroupTopic::of(&command, issuer) {
            GroupTopic::Start => &self.start,
            GroupTopic::Hold { .. } => &self.hold,
            other => {
                tracing::warn!(?other, "an agent does not send operator commands");
                return;
            }
        };
        let msg = GroupCommand {
            seq,
            issuer: issuer.to_string(),
            command,
        };
        Self::put(publisher, &mut self.buf, &msg, &mut self.unencodable);
    }

    /// Publishes this arm's calibration.
    pub fn calibration(&mut self, c: &armada_protocol::Calibration) {
        Self::put(&self.calibration, &mut self.buf, c, &mut self.unencodable);
    }

    /// Publishes the group's roster (the master).
    pub fn roster(&mut self, r: &armada_protocol::Roster) {
        Self::put(&self.roster, &mut self.buf, r, &mut self.unencodable);
    }
}

/// This arm's calibration queryable, answered by the control loop.
pub(crate) struct Answers {
    queryable: zenoh::query::Queryable<zenoh::handlers::RingChannelHandler<zenoh::query::Query>>,
    key: String,
    bytes: Vec<u8>,
}

/// Most calibration queries waiting for the control loop (the oldest go first).
const QUERIES_MAX: usize = 64;

impl Answers {
    /// Declares the queryable of `key`, answered with `calibration`.
    pub fn declare(
        session: &zenoh::Session,
        key: String,
        calibration: &armada_protocol::Calibration,
    ) -> Result<Answers, AgentError> {
        let bytes = armada_protocol::encode(&Message::Calibration(calibration.clone()))?;
        // Queries wait in a ring the control loop empties each period: Zenoh runs on two
        // worker threads, so its callback must not block (a full ring drops the oldest query,
        // whose asker asks again) and replying is left to the loop.
        Ok(Answers {
            queryable: session
                .declare_queryable(key.clone())
                .with(zenoh::handlers::RingChannel::new(QUERIES_MAX))
                .wait()
                .map_err(zenoh_err("declaring the calibration queryable"))?,
            key,
            bytes,
        })
    }

    /// Answers the calibration queries that arrived (a few per peer at start-up).
    pub fn answer(&self) {
        while let Ok(Some(query)) = self.queryable.try_recv() {
            if let Err(e) = query.reply(self.key.as_str(), self.bytes.as_slice()).wait() {
                tracing::debug!(error = %e, "calibration reply failed");
            }
        }
    }
}

/// Whether a group command that arrived on `key` is taken: the key is a group command key
/// whose topic admits it ([`GroupTopic::admits`]: the kind of its key, and a hold's issuer the
/// identity its key names), and a start comes from the master. Access control (a secured
/// cell) decides who may put on each key; this check holds in unsecured cells too.
pub(crate) fn admit_command(key: &str, c: &GroupCommand, master: &ArmId) -> bool {
    match key::parse(key) {
        Ok(ParsedKey::Group { topic, .. }) => {
            topic.admits(c) && (topic != GroupTopic::Start || c.issuer == master.as_str())
        }
        _ => false,
    }
}

/// The subscription to every group command key of the cell: commands that [`admit_command`]
/// refuses, and frames that are not group commands, are counted in `bad` and dropped.
fn group_commands(
    session: &zenoh::Session,
    cell: &CellName,
    me: &ArmId,
    master: &ArmId,
    tx: Sink,
    bad: &Arc<AtomicU64>,
) -> Result<zenoh::pubsub::Subscriber<()>, AgentError> {
    let bad = bad.clone();
    let (me, master) = (me.clone(), master.clone());
    session
        .declare_subscriber(key::group_wildcard(cell))
        .callback(move |sample| {
            let key = sample.key_expr().as_str();
            match armada_protocol::decode(&sample.payload().to_bytes()) {
                Ok(Message::GroupCommand(c)) if admit_command(key, &c, &master) => {
                    tx.put(Event::Command(c));
                }
                Ok(Message::GroupCommand(c)) => {
                    tracing::debug!(arm = me.as_str(), key, issuer = c.issuer, command = ?c.command, "group command not of its key: dropped");
                    bad.fetch_add(1, Ordering::Relaxed);
                }
                _ => {
                    bad.fetch_add(1, Ordering::Relaxed);
                }
            }
        })
        .wait()
        .map_err(zenoh_err("declaring the group command subscriber"))
}

/// A live master's targets: in the envelope, or as JSON when the sample's encoding is
/// `application/json` (`armada_protocol::decode_target_json`). One that does not decode is
/// handed over as the reason, so the master counts and reports it.
fn live_targets(
    session: &zenoh::Session,
    key_expr: String,
    tx: Sink,
) -> Result<zenoh::pubsub::Subscriber<()>, AgentError> {
    session
        .declare_subscriber(key_expr)
        .callback(move |sample| {
            let bytes = sample.payload().to_bytes();
            let json = *sample.encoding() == zenoh::bytes::Encoding::APPLICATION_JSON;
            let decoded = if json {
                armada_protocol::decode_target_json(&bytes)
            } else {
                armada_protocol::decode_as::<armada_protocol::Target>(&bytes)
            };
            let what = if json { "JSON target" } else { "target" };
            tx.put(Event::Target(decoded.map_err(|e| format!("{what}: {e}"))));
        })
        .wait()
        .map_err(zenoh_err("declaring the target subscriber"))
}

/// The subscriptions of one agent; dropping them ends the callbacks.
pub(crate) struct Subscriptions {
    _subs: Vec<zenoh::pubsub::Subscriber<()>>,
    _alive: zenoh::pubsub::Subscriber<()>,
}

/// When each arm's joint stream last arrived (ns since the epoch), by arm index: written by
/// the master's joints callback, read by its staleness check.
pub(crate) type JointsSeen = Arc<[AtomicU64]>;

/// Declares what arm `me` of `cell` listens to. A slave nobody follows takes its leader's
/// samples at its next period; one that is followed passes each on at once (so a chain keeps
/// its preview), woken for each. The master also watches every arm's joint stream
/// (`joints_seen`) and their speed requests.
#[allow(clippy::too_many_arguments)]
pub(crate) fn subscribe(
    session: &zenoh::Session,
    cell: &Cell,
    cell_name: &CellName,
    me: usize,
    inbox: &Inbox,
    bad: &Arc<AtomicU64>,
    joints_seen: &JointsSeen,
    peer_joints: Option<&crate::proximity::PeerJoints>,
) -> Result<Subscriptions, AgentError> {
    let sub = |key_expr: String, tx: Sink, f: fn(Message, u64) -> Option<Event>| {
        let bad = bad.clone();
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
    let wake = Sink::Wake(inbox.tx.clone());
    let quiet = Sink::Quiet(inbox.quiet.clone());
    let mut subs = Vec::new();
    if let Role::Slave { leader, track, .. } = &cell.arms[me].role {
        let followed = cell
            .arms
            .iter()
            .any(|a| matches!(&a.role, Role::Slave { leader, .. } if *leader == me));
        let lid = &cell.arms[*leader].id;
        subs.push(sub(
            key::arm(cell_name, lid, Stream::PosePlanned),
            if followed {
                wake.clone()
            } else {
                quiet.clone()
            },
            |m, r| match m {
                Message::PoseSample(p) => Some(Event::LeaderPlanned(p, r)),
                _ => None,
            },
        )?);
        if *track == Track::Measured {
            subs.push(sub(
                key::arm(cell_name, lid, Stream::PoseMeasured),
                quiet.clone(),
                |m, r| match m {
                    Message::PoseSample(p) => Some(Event::LeaderMeasured(p, r)),
                    _ => None,
                },
            )?);
        }
    }
    subs.push(group_commands(
        session,
        cell_name,
        &cell.arms[me].id,
        &cell.arms[cell.master].id,
        wake.clone(),
        bad,
    )?);
    subs.push(sub(
        key::all_arms(cell_name, Stream::Status),
        wake.clone(),
        |m, _| match m {
            Message::ArmStatus(s) => Some(Event::Status(s)),
            _ => None,
        },
    )?);
    if !cell.arms[me].is_master() {
        subs.push(sub(
            key::arm(cell_name, &cell.arms[cell.master].id, Stream::Roster),
            wake.clone(),
            |m, _| match m {
                Message::Roster(r) => Some(Event::Roster(r)),
                _ => None,
            },
        )?);
    }
    subs.push(sub(
        key::all_arms(cell_name, Stream::Calibration),
        wake.clone(),
        |m, _| match m {
            Message::Calibration(c) => Some(Event::Calibration(c)),
            _ => None,
        },
    )?);
    // Every arm's joint stream, when this agent watches it: the master for each arm's freshness,
    // the distance monitor for where each arm is. One subscription for both, written by the
    // callback itself (N arms at the control rate must not wake the control loop N times a
    // period; the monitor's lock is held for a copy, never across a wait).
    let seen = cell.arms[me].is_master().then(|| joints_seen.clone());
    let peers = peer_joints.cloned();
    if seen.is_some() || peers.is_some() {
        let ids: Vec<ArmId> = cell.arms.iter().map(|a| a.id.clone()).collect();
        let bad_joints = bad.clone();
        subs.push(
            session
                .declare_subscriber(key::all_arms(cell_name, Stream::Joints))
                .callback(move |sample| {
                    let received = unix_nanos();
                    let j = match armada_protocol::decode(&sample.payload().to_bytes()) {
                        Ok(Message::JointSample(j)) => j,
                        Ok(_) => return,
                        Err(_) => {
                            bad_joints.fetch_add(1, Ordering::Relaxed);
                            return;
                        }
                    };
                    let Some(i) = ids.iter().position(|a| *a == j.arm) else {
                        return;
                    };
                    if let Some(t) = seen.as_ref().and_then(|s| s.get(i)) {
                        t.store(received, Ordering::Relaxed);
                    }
                    if let Some(peers) = &peers
                        && let Ok(mut all) = peers.lock()
                        && let Some(slot) = all.get_mut(i)
                        && j.stamp.unix_nanos >= slot.stamp
                    {
                        slot.stamp = j.stamp.unix_nanos;
                        slot.positions.clone_from(&j.positions);
                        slot.velocities.clone_from(&j.velocities);
                    }
                })
                .wait()
                .map_err(zenoh_err("declaring a subscriber"))?,
        );
    }
    if cell.arms[me].is_master() {
        subs.push(sub(
            key::all_arms(cell_name, Stream::Speed),
            wake.clone(),
            |m, _| match m {
                Message::SpeedRequest(s) => Some(Event::Speed(s)),
                _ => None,
            },
        )?);
    }
    if cell.arms[me].is_master() && cell.is_live() {
        subs.push(live_targets(
            session,
            key::arm(cell_name, &cell.arms[me].id, Stream::Target),
            quiet.clone(),
        )?);
    }
    if cell.disturbance.reaction == armada_motion::Reaction::Comply {
        // Taken at the next period: the follow advances once a period anyway.
        subs.push(sub(
            key::all_arms(cell_name, Stream::Disturbance),
            quiet.clone(),
            |m, _| match m {
                Message::Disturbance(d) => Some(Event::Disturbance(d)),
                _ => None,
            },
        )?);
    }
    let alive_tx = inbox.tx.clone();
    let alive = session
        .liveliness()
        .declare_subscriber(key::all_arms(cell_name, Stream::Alive))
        .history(true)
        .callback(move |sample| {
            if let Ok(ParsedKey::Arm { arm, .. }) = key::parse(sample.key_expr().as_str()) {
                let put = sample.kind() == zenoh::sample::SampleKind::Put;
                let _ = alive_tx.send(Event::Alive(arm.as_str().to_string(), put));
            }
        })
        .wait()
        .map_err(zenoh_err("declaring the liveliness subscriber"))?;
    Ok(Subscriptions {
        _subs: subs,
        _alive: alive,
    })
}

/// Which arms each arm of `cell` must be linked with directly, by index (symmetric, sorted):
/// what its subscriptions need from others when no gossip links every pair and peers do not
/// route for each other (`armada launch`'s agents, [`crate::ZenohOptions::links_only`]).
///
/// - its leader (the samples it follows) and the master (start, roster, holds, speed and
///   joints; the master relays every member's hold to the group);
///   the master is thus linked with every arm;
/// - every arm the run-time distance monitor checks it against (their joints);
/// - every arm, in a cell whose arms comply with each other's disturbances (their reports).
///
/// What it does not need directly (a sibling's status, liveliness, fault) reaches it through
/// the master: the master holds the group for any member's fault or loss.
pub fn links(cell: &Cell) -> Vec<Vec<usize>> {
    let n = cell.arms.len();
    let mut linked = vec![vec![false; n]; n];
    let mut link = |a: usize, b: usize| {
        if a != b && a < n && b < n {
            linked[a][b] = true;
            linked[b][a] = true;
        }
    };
    let comply = cell.disturbance.reaction == armada_motion::Reaction::Comply;
    for (i, arm) in cell.arms.iter().enumerate() {
        link(i, cell.master);
        if let Role::Slave { leader, .. } = &arm.role {
            link(i, *leader);
        }
        for j in armada_motion::clearance::Proximity::new(cell, i).arms(cell) {
            link(i, j);
        }
        if comply {
            for j in 0..n {
                link(i, j);
            }
        }
    }
    linked
        .into_iter()
        .map(|row| (0..n).filter(|&j| row[j]).collect())
        .collect()
}

#[cfg(test)]
mod tests {
    use armada_protocol::{ArmId, Command, GroupCommand};

    use super::admit_command;

    fn command(issuer: &str, command: Command) -> GroupCommand {
        GroupCommand {
            seq: 1,
            issuer: issuer.into(),
            command,
        }
    }

    #[test]
    fn commands_are_admitted_only_on_the_key_of_their_kind_and_sender() {
        let master = ArmId::new("m").unwrap();
        let hold = || Command::Hold { reason: "r".into() };
        let start = Command::Start { at_unix_nanos: 1 };
        let ok = [
            ("armada/c/_group/hold/east", command("east", hold())),
            (
                "armada/c/_group/hold/_launcher",
                command("_launcher", hold()),
            ),
            ("armada/c/_group/start", command("m", start.clone())),
            (
                "armada/c/_group/resume",
                command("_launcher", Command::Resume),
            ),
            (
                "armada/c/_group/shutdown",
                command("anyone", Command::Shutdown),
            ),
        ];
        for (key, c) in &ok {
            assert!(admit_command(key, c, &master), "{key}: {c:?}");
        }
        let refused = [
            // A resume or shutdown on a member's own hold key.
            (
                "armada/c/_group/hold/east",
                command("east", Command::Resume),
            ),
            (
                "armada/c/_group/hold/east",
                command("east", Command::Shutdown),
            ),
            // A hold in another's name.
            ("armada/c/_group/hold/east", command("m", hold())),
            // A start from a slave, or on another key.
            ("armada/c/_group/start", command("east", start.clone())),
            ("armada/c/_group/resume", command("m", start)),
            // Not a group key at all.
            ("armada/c/east/status", command("east", hold())),
        ];
        for (key, c) in &refused {
            assert!(!admit_command(key, c, &master), "{key}: {c:?}");
        }
    }
}
