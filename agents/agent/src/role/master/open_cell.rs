//! The master's part in an open cell (`join = "any-time"`, `docs/PROTOCOL.md` §6.11): the
//! admission of joiners against its copy of their calibration, their membership as it changes,
//! and the roster it publishes.

use std::time::Instant;

use armada_motion::Join;
use armada_protocol::{ArmState, Calibration, Membership, Roster, RosterEntry, Stamp, key};

use super::{CALIBRATION_QUERY_EVERY, Master};
use crate::clock::unix_nanos;
use crate::ctx::Ctx;
use crate::faults::Mode;

impl Master {
    /// An open cell, once started: admits the arms that ask to join (alive and ready; their
    /// calibration must match the master's copy and their leader be in the group), takes a
    /// joiner in once it reports it is coupled, and a leaver out once it left; publishes the
    /// roster on every change and every heartbeat.
    pub fn open_cell(&mut self, ctx: &mut Ctx, session: &zenoh::Session) {
        let mut changed = false;
        let mut ask = false;
        for i in 0..ctx.cell.arms.len() {
            let next = match (&ctx.members[i], &ctx.statuses[i]) {
                (Membership::Absent, Some(ArmState::Ready)) if ctx.alive[i] => {
                    match self.admission(ctx, i) {
                        Admission::Wait => None,
                        Admission::AskCalibration => {
                            ask = true;
                            None
                        }
                        Admission::Admit => Some(Membership::Joining),
                        Admission::Refuse(reason) => Some(Membership::Refused { reason }),
                    }
                }
                (Membership::Joining, Some(ArmState::Running)) => Some(Membership::In),
                (Membership::Joining, Some(ArmState::Fault { code, reason })) => {
                    Some(Membership::Refused {
                        reason: format!("{}: {reason}", code.as_str()),
                    })
                }
                (Membership::Leaving, Some(ArmState::Left)) => Some(Membership::Left),
                _ => None,
            };
            if let Some(m) = next {
                self.say_membership(ctx, i, &m);
                ctx.members[i] = m;
                changed = true;
            }
        }
        if ask
            && self
                .last_calibration_query
                .is_none_or(|t| t.elapsed() > CALIBRATION_QUERY_EVERY)
        {
            self.last_calibration_query = Some(Instant::now());
            self.ask_calibrations(ctx, session);
        }
        if changed {
            self.roster_sent = None;
        }
        self.publish_roster(ctx);
    }

    /// Whether arm `i`, alive and ready, may join now.
    fn admission(&self, ctx: &Ctx, i: usize) -> Admission {
        let arm = &ctx.cell.arms[i];
        if arm.join != Join::AnyTime {
            // An arm of the start that came back: its loss held the group; not readmitted.
            return Admission::Refuse(format!(
                "arm {} joins at the start (`join = \"start\"`); only `join = \"any-time\"` \
                 arms join a running group",
                arm.id
            ));
        }
        let Some(got) = &self.calibrations[i] else {
            return Admission::AskCalibration;
        };
        if got.hash != self.expected[i].hash {
            return Admission::Refuse(calibration_mismatch(&self.expected[i], got));
        }
        if ctx.cell.is_live() {
            return Admission::Refuse(
                "joining a cell with a live master is not supported: its path is not known                  ahead to catch"
                    .into(),
            );
        }
        if let armada_motion::Role::Slave { leader, .. } = arm.role
            && !ctx.in_group(leader)
        {
            return Admission::Refuse(format!(
                "its leader {} is not in the group",
                ctx.cell.arms[leader].id
            ));
        }
        match ctx.group.mode() {
            Mode::Running => Admission::Admit,
            Mode::Finished => Admission::Refuse("the group's path is over".into()),
            // Holding (or not yet moving): admitted once the group moves.
            _ => Admission::Wait,
        }
    }

    /// The roster changed elsewhere (a leave): published at the next period.
    pub fn roster_changed(&mut self) {
        self.roster_sent = None;
    }

    /// Logs a change of arm `i`'s membership.
    fn say_membership(&self, ctx: &Ctx, i: usize, m: &Membership) {
        let arm = ctx.cell.arms[i].id.as_str();
        match m {
            Membership::Refused { reason } => {
                tracing::warn!(arm, %reason, "join refused");
            }
            other => tracing::info!(arm, membership = other.name(), "roster"),
        }
    }

    /// Arm `i`, not in the group, came (`up`) or went: a joiner or leaver that went is out, and
    /// one that came back after leaving or a refusal may ask again.
    pub fn on_member_alive(&mut self, ctx: &mut Ctx, i: usize, up: bool) {
        let next = match (&ctx.members[i], up) {
            (Membership::Joining, false) => Some(Membership::Refused {
                reason: "its agent went away while joining".into(),
            }),
            (Membership::Leaving, false) => Some(Membership::Left),
            (Membership::Left | Membership::Refused { .. }, true) => {
                self.calibrations[i] = None;
                ctx.statuses[i] = None;
                Some(Membership::Absent)
            }
            _ => None,
        };
        if let Some(m) = next {
            self.say_membership(ctx, i, &m);
            ctx.members[i] = m;
        }
        // A newcomer needs the roster now (it carries the group's start).
        self.roster_sent = None;
    }

    /// The roster, when it changed or its heartbeat is due.
    fn publish_roster(&mut self, ctx: &mut Ctx) {
        if self
            .roster_sent
            .is_some_and(|t| t.elapsed() < key::STATUS_HEARTBEAT)
        {
            return;
        }
        self.roster_seq += 1;
        let members = ctx
            .cell
            .arms
            .iter()
            .zip(&ctx.members)
            .map(|(a, m)| RosterEntry {
                arm: a.id.clone(),
                membership: clip_reason(m.clone()),
            })
            .collect();
        let roster = Roster {
            arm: ctx.id.clone(),
            seq: self.roster_seq,
            stamp: Stamp {
                unix_nanos: unix_nanos(),
                phase_time: ctx.published_phase(),
            },
            start_unix_nanos: ctx.start_at.unwrap_or(0),
            members,
        };
        ctx.out.roster(&roster);
        self.roster_sent = Some(Instant::now());
    }
}

/// Whether an arm asking to join may.
enum Admission {
    /// Not now (the group holds); asked again.
    Wait,
    /// Its calibration has not arrived: ask for it.
    AskCalibration,
    /// In: it may catch its constraint.
    Admit,
    /// Refused, and why.
    Refuse(String),
}

/// A refusal's reason cut to what a roster carries.
fn clip_reason(m: Membership) -> Membership {
    match m {
        Membership::Refused { mut reason } if reason.len() > armada_protocol::MAX_TEXT_BYTES => {
            let mut cut = armada_protocol::MAX_TEXT_BYTES;
            while !reason.is_char_boundary(cut) {
                cut -= 1;
            }
            reason.truncate(cut);
            Membership::Refused { reason }
        }
        other => other,
    }
}

/// What differs between the master's copy of an arm's calibration (`want`) and the one the
/// arm publishes (`got`), in words: the base and tool (by how much), the model.
pub(crate) fn calibration_mismatch(want: &Calibration, got: &Calibration) -> String {
    let mut parts = Vec::new();
    for (what, w, g) in [
        ("base", &want.base, &got.base),
        ("tool", &want.tool, &got.tool),
    ] {
        let (Some(w), Some(g)) = (
            crate::wire::from_wire_pose(w),
            crate::wire::from_wire_pose(g),
        ) else {
            parts.push(format!("its {what} is not a rigid transform"));
            continue;
        };
        let moved = (g.translation.vector - w.translation.vector).norm();
        let turned = w.rotation.angle_to(&g.rotation).to_degrees();
        if moved > 0.0 || turned > 0.0 {
            parts.push(format!(
                "its {what} is {:.1} mm and {turned:.2}° from the master's copy",
                moved * 1e3
            ));
        }
    }
    if got.model != want.model || got.model_hash != want.model_hash {
        parts.push(format!(
            "its model is {} ({:016x}), the master's copy says {} ({:016x})",
            got.model, got.model_hash, want.model, want.model_hash
        ));
    }
    if parts.is_empty() {
        parts.push("its arm id differs".into());
    }
    format!(
        "arm {} publishes calibration hash {:016x}, the master's copy is {:016x}: {}",
        want.arm,
        got.hash,
        want.hash,
        parts.join("; ")
    )
}
