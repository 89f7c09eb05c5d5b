//! Synthetic messages of a cell's run, as the launcher's monitor would receive them, for the
//! recorder's memory benchmark (`armada bench record`) and its tests: at every control period
//! each arm's planned and measured pose and its joints, a status heartbeat every 0.1 s, and at
//! the start the group's start command, each arm's calibration and a speed request.

use armada_agent::{Received, to_wire_pose};
use armada_motion::Cell;
use armada_protocol::{
    ArmId, ArmState, ArmStatus, Calibration, CellName, Command, GroupCommand, JointSample, Message,
    PoseSample, PoseSource, SpeedRequest, Stamp, Stream, key,
};

/// Generates the messages of a `seconds`-long run of `cell` at `rate` Hz, period by period.
pub struct Synthetic {
    cell: Cell,
    name: CellName,
    ids: Vec<ArmId>,
    rate: f64,
    periods: u64,
    k: u64,
    t0: u64,
    seq: u64,
}

impl Synthetic {
    /// A run starting now.
    pub fn new(cell: &Cell, rate: f64, seconds: f64) -> anyhow::Result<Synthetic> {
        let ids = cell
            .arms
            .iter()
            .map(|a| ArmId::new(a.id.clone()))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Synthetic {
            cell: cell.clone(),
            name: CellName::new(cell.name.clone())?,
            ids,
            rate,
            periods: (seconds * rate).round().max(1.0) as u64,
            k: 0,
            t0: armada_agent::unix_nanos(),
            seq: 0,
        })
    }

    /// Control periods in the run.
    pub fn periods(&self) -> u64 {
        self.periods
    }

    /// The messages of the next control period (empty after the last).
    pub fn next_period(&mut self, out: &mut Vec<Received>) {
        out.clear();
        if self.k >= self.periods {
            return;
        }
        let k = self.k;
        self.k += 1;
        let t = k as f64 / self.rate;
        let w = self.t0 + (t * 1e9) as u64;
        let stamp = Stamp {
            unix_nanos: w,
            phase_time: t,
        };
        if k == 0 {
            self.seq += 1;
            let start = Message::GroupCommand(GroupCommand {
                seq: self.seq,
                issuer: "bench".into(),
                command: Command::Start { at_unix_nanos: w },
            });
            out.push(self.received(
                key::group(&self.name, &armada_protocol::GroupTopic::Start),
                w,
                start,
            ));
            // The master's roster: every arm in.
            let master = self.ids[self.cell.master].clone();
            let roster = Message::Roster(armada_protocol::Roster {
                arm: master.clone(),
                seq: self.seq,
                stamp,
                start_unix_nanos: w,
                members: self
                    .ids
                    .iter()
                    .map(|id| armada_protocol::RosterEntry {
                        arm: id.clone(),
                        membership: armada_protocol::Membership::In,
                    })
                    .collect(),
            });
            self.push(out, &master, Stream::Roster, w, roster);
        }
        for (i, arm) in self.cell.arms.iter().enumerate() {
            let id = self.ids[i].clone();
            let q: Vec<f64> = arm
                .home
                .iter()
                .enumerate()
                .map(|(j, h)| h + 0.05 * (std::f64::consts::TAU * t / 10.0 + j as f64).sin())
                .collect();
            let Ok(tcp) = arm.tcp(&q) else {
                continue;
            };
            let pose = to_wire_pose(&tcp);
            self.seq += 1;
            if k == 0 {
                let cal = Calibration::new(
                    id.clone(),
                    to_wire_pose(&arm.base),
                    to_wire_pose(&nalgebra::Isometry3::identity()),
                    "synthetic",
                    1,
                );
                self.push(out, &id, Stream::Calibration, w, Message::Calibration(cal));
                let speed = Message::SpeedRequest(SpeedRequest {
                    arm: id.clone(),
                    seq: self.seq,
                    factor: 1.0,
                });
                self.push(out, &id, Stream::Speed, w, speed);
                // A live master's target and its refusal, and a small displacement.
                let target = Message::Target(armada_protocol::Target {
                    arm: id.clone(),
                    seq: self.seq,
                    unix_nanos: w,
                    pose,
                    velocity: None,
                });
                self.push(out, &id, Stream::Target, w, target);
                let refused = Message::TargetRejected(armada_protocol::TargetRejected {
                    arm: id.clone(),
                    seq: self.seq,
                    stamp,
                    rejected: 1,
                    reason: "synthetic".into(),
                });
                self.push(out, &id, Stream::TargetRejected, w, refused);
                let pushed = Message::Disturbance(armada_protocol::Disturbance {
                    arm: id.clone(),
                    seq: self.seq,
                    stamp,
                    offset: armada_protocol::Pose::IDENTITY,
                    velocity: [0.0; 6],
                    peak: 0.0,
                    state: armada_protocol::DisturbanceState::Small,
                });
                self.push(out, &id, Stream::Disturbance, w, pushed);
            }
            for (source, stream) in [
                (PoseSource::Planned, Stream::PosePlanned),
                (PoseSource::Measured, Stream::PoseMeasured),
            ] {
                let sample = Message::PoseSample(PoseSample {
                    arm: id.clone(),
                    seq: self.seq,
                    stamp,
                    pose,
                    velocity: [0.0; 6],
                    source,
                });
                self.push(out, &id, stream, w, sample);
            }
            let joints = Message::JointSample(JointSample {
                arm: id.clone(),
                seq: self.seq,
                stamp,
                velocities: vec![0.0; q.len()],
                positions: q,
            });
            self.push(out, &id, Stream::Joints, w, joints);
            if k.is_multiple_of((self.rate / 10.0).max(1.0) as u64) || k + 1 == self.periods {
                let state = if k + 1 == self.periods {
                    ArmState::Finished
                } else {
                    ArmState::Running
                };
                let status = Message::ArmStatus(ArmStatus {
                    arm: id.clone(),
                    seq: self.seq,
                    stamp,
                    state,
                });
                self.push(out, &id, Stream::Status, w, status);
            }
        }
    }

    fn push(&self, out: &mut Vec<Received>, arm: &ArmId, stream: Stream, at: u64, m: Message) {
        out.push(self.received(key::arm(&self.name, arm, stream), at, m));
    }

    fn received(&self, key: String, at: u64, message: Message) -> Received {
        Received { at, key, message }
    }
}
