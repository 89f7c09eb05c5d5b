//! A slave's role: it keeps its leader's pose samples by execution time, derives its own TCP
//! target from the coupling law at each period, passes its derived pose on (so a chain keeps
//! its preview), and brakes on its own plan when its leader can no longer be followed.

use std::collections::VecDeque;
use std::time::Instant;

use armada_motion::Track;
use armada_protocol::{ArmState, FaultCode, PoseSample, PoseSource};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::clock::{seconds_between, unix_nanos};
use crate::ctx::Ctx;
use crate::schedule::{BRAKE_TIME, Schedule};
use crate::wire::from_wire_pose;

/// Most leader samples kept (four seconds of a 1 kHz leader).
const KEPT_MAX: usize = 4096;

/// Samples older than this behind the execution time are dropped, ns.
const KEPT_BEHIND: u64 = 1_000_000_000;

/// A leader pose at a wall time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Timed {
    /// Execution (or measurement) time, ns since the epoch.
    pub unix: u64,
    /// Phase time, s.
    pub phase: f64,
    /// TCP pose in the leader's base.
    pub pose: Isometry3<f64>,
    /// TCP twist.
    pub twist: [f64; 6],
    /// When it arrived, ns since the epoch.
    pub received: u64,
}

/// Whether a sample stamped `stamp` that arrived at `received` is no further ahead than
/// `ahead` ns allows (a hostile or broken stamp is not followed; stamps near `u64::MAX`
/// cannot overflow).
pub(crate) fn stamp_plausible(stamp: u64, received: u64, ahead: u64) -> bool {
    stamp <= received.saturating_add(ahead)
}

/// The leader's planned samples by execution time (a newer version of one time replaces it).
#[derive(Debug, Default)]
pub(crate) struct LeaderBuffer {
    samples: VecDeque<Timed>,
}

impl LeaderBuffer {
    /// Keeps `s` by its execution time. Samples arrive nearly in order: the search starts at
    /// the newest end.
    pub fn insert(&mut self, s: Timed) {
        match self.samples.iter().rposition(|x| x.unix <= s.unix) {
            Some(i) if self.samples[i].unix == s.unix => self.samples[i] = s,
            Some(i) => self.samples.insert(i + 1, s),
            None => self.samples.push_front(s),
        }
        while self.samples.len() > KEPT_MAX {
            self.samples.pop_front();
        }
    }

    /// The leader's phase rate seen in its last two samples (1 if unknown).
    pub fn observed_rate(&self) -> f64 {
        let n = self.samples.len();
        if n >= 2 {
            let a = &self.samples[n - 2];
            let b = &self.samples[n - 1];
            let dw = seconds_between(a.unix, b.unix);
            if dw > 0.0 {
                return ((b.phase - a.phase) / dw).clamp(0.0, 1.0);
            }
        }
        1.0
    }

    /// The newest sample there is (however old), if it is not after `w`; older ones are
    /// dropped (streaming without preview).
    pub fn latest(&mut self, w: u64) -> Option<Timed> {
        while self.samples.len() > 1 {
            self.samples.pop_front();
        }
        self.samples.back().copied().filter(|s| s.unix <= w)
    }

    /// The pose for execution time `w`, interpolated between the samples around it; `None`
    /// when no sample is at or after `w`, or none before it to interpolate from.
    pub fn at(&mut self, w: u64) -> Option<Timed> {
        while self.samples.len() > 2
            && self
                .samples
                .get(1)
                .is_some_and(|s| s.unix.saturating_add(KEPT_BEHIND) < w)
        {
            self.samples.pop_front();
        }
        let i = self.samples.iter().position(|s| s.unix >= w)?;
        let b = self.samples[i];
        if b.unix == w || i == 0 {
            return (b.unix == w).then_some(b);
        }
        let a = self.samples[i - 1];
        let f = (w - a.unix) as f64 / (b.unix - a.unix) as f64;
        Some(Timed {
            unix: w,
            phase: a.phase + (b.phase - a.phase) * f,
            pose: a.pose.lerp_slerp(&b.pose, f),
            twist: b.twist,
            received: b.received,
        })
    }
}

/// A slave's state.
pub(crate) struct Follower {
    /// The leader's index in the cell.
    leader: usize,
    /// Planned or measured leader poses.
    track: Track,
    /// The leader's planned poses by execution time.
    planned: LeaderBuffer,
    /// The leader's newest measured pose.
    measured: Option<Timed>,
    /// Its own previously derived pose (for velocities).
    last_derived: Option<Timed>,
    /// Periods in a row without a leader sample for the execution time.
    starved: u32,
    /// Braking on its own plan: (schedule in wall seconds since the origin, origin).
    local_brake: Option<(Schedule, u64)>,
}

impl Follower {
    /// A follower of arm `leader`.
    pub fn new(leader: usize, track: Track) -> Follower {
        Follower {
            leader,
            track,
            planned: LeaderBuffer::default(),
            measured: None,
            last_derived: None,
            starved: 0,
            local_brake: None,
        }
    }

    /// The leader's index.
    pub fn leader(&self) -> usize {
        self.leader
    }

    /// How far ahead of its arrival a planned sample may be stamped, ns: the preview plus the
    /// deadline (the clock offset tolerated between hosts).
    fn planned_ahead(ctx: &Ctx) -> u64 {
        u64::from(ctx.preview + ctx.deadline + 1) * ctx.period_ns + ctx.lead_max_ns
    }

    /// How far ahead of its arrival a measured sample may be stamped, ns.
    fn measured_ahead(ctx: &Ctx) -> u64 {
        u64::from(ctx.deadline) * ctx.period_ns + ctx.lead_max_ns
    }

    /// A planned sample of the leader arrived.
    pub fn on_planned(&mut self, ctx: &mut Ctx, p: &PoseSample, received: u64) {
        if let Some(log) = ctx.timing.as_mut() {
            log.received(p.stamp.unix_nanos, received, unix_nanos());
        }
        let pose = from_wire_pose(&p.pose);
        let plausible = stamp_plausible(p.stamp.unix_nanos, received, Self::planned_ahead(ctx));
        let Some(pose) = pose.filter(|_| plausible) else {
            ctx.bad.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            return;
        };
        let timed = Timed {
            unix: p.stamp.unix_nanos,
            phase: p.stamp.phase_time,
            pose,
            twist: p.velocity,
            received,
        };
        self.planned.insert(timed);
        // Pass the derived pose on at once (chains keep their preview), unless braking on
        // its own plan: then the tick publishes that plan's pose instead.
        if self.track == Track::Planned && !ctx.hung && self.local_brake.is_none() {
            self.publish_derived(ctx, &timed);
        }
    }

    /// A measured sample of the leader arrived.
    pub fn on_measured(&mut self, ctx: &mut Ctx, p: &PoseSample, received: u64) {
        let plausible = stamp_plausible(p.stamp.unix_nanos, received, Self::measured_ahead(ctx));
        let Some(pose) = from_wire_pose(&p.pose).filter(|_| plausible) else {
            ctx.bad.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            return;
        };
        ctx.stats
            .age
            .push(seconds_between(p.stamp.unix_nanos, received) * 1e6);
        self.measured = Some(Timed {
            unix: p.stamp.unix_nanos,
            phase: p.stamp.phase_time,
            pose,
            twist: p.velocity,
            received,
        });
    }

    /// Whether the leader can no longer be followed (gone or faulted).
    pub fn leader_lost(&self, ctx: &Ctx) -> bool {
        ctx.gone_or_faulted(self.leader)
    }

    /// A hold began: an arm that cannot follow its leader (`local`) brakes along its own plan,
    /// at the rate its leader was moving; otherwise it follows the leader's braking stream.
    pub fn brake(&mut self, ctx: &Ctx, local: bool) {
        if local && self.local_brake.is_none() && ctx.phase.is_finite() {
            let rate = self.planned.observed_rate();
            let mut s = Schedule::with_rate(0.0, ctx.phase, rate, BRAKE_TIME);
            s.set_rate(0.0, 0.0);
            // From the last period commanded on (the driver has it): the braking continues
            // the motion without a step, also after a stall of this loop (then from the next
            // period to come).
            let coming = unix_nanos() + ctx.lead_ns;
            let origin = ctx.history.back().map_or(coming, |(w, _)| {
                (*w).max(coming.saturating_sub(ctx.period_ns))
            });
            self.local_brake = Some((s, origin));
        }
    }

    /// The slave's TCP target in its own base from a leader TCP pose (leader base) at phase t
    /// (a relative path runs on the phase, so it slows with the group): the coupling constraint ([`Setup::constraint_in_base`](armada_motion::plan::Setup)).
    fn derive(&self, ctx: &Ctx, leader_tcp: &Isometry3<f64>, t: f64) -> Option<Isometry3<f64>> {
        let (path_t, u) = ctx.setup.clock(t, ctx.time_scale());
        ctx.setup
            .constraint_in_base(&ctx.cell, ctx.me, leader_tcp, path_t, u)
    }

    /// The leader's measured pose extrapolated with its velocity to wall time `w`, and its age.
    fn measured_at(&self, w: u64) -> Option<(Isometry3<f64>, f64)> {
        let m = self.measured?;
        let dt = seconds_between(m.unix, w);
        let v = Vector3::new(m.twist[0], m.twist[1], m.twist[2]);
        let om = Vector3::new(m.twist[3], m.twist[4], m.twist[5]);
        let p = m.pose.translation.vector + v * dt;
        let r = UnitQuaternion::from_scaled_axis(om * dt) * m.pose.rotation;
        Some((Isometry3::from_parts(Translation3::from(p), r), dt))
    }

    /// One period at execution time `w`: the joints to command (and whether IK solved them).
    pub fn tick(&mut self, ctx: &mut Ctx, w: u64) -> (Vec<f64>, bool) {
        if let Some((brake, origin)) = self.local_brake {
            let t = brake.phase(seconds_between(origin, w));
            ctx.phase = t;
            let q = ctx.plan_joints(t);
            if let Ok(tcp) = ctx.arm().tcp(&q) {
                ctx.out.pose(PoseSource::Planned, w, t, &tcp, [0.0; 6]);
            }
            return (q, false);
        }
        if ctx.group.fault().is_some() {
            return (ctx.prev_q.clone(), false);
        }
        let sample = if ctx.follow_latest {
            self.planned.latest(w)
        } else {
            self.planned.at(w)
        };
        let Some(ls) = sample else {
            // The leader's silence counts, not this loop's own stall.
            if !ctx.in_stall_grace(unix_nanos()) {
                self.starved += 1;
            }
            if self.starved > ctx.deadline {
                let reason = format!(
                    "no pose from leader {} for {} periods",
                    ctx.cell.arms[self.leader].id, self.starved
                );
                ctx.raise(FaultCode::StaleLeader, reason);
            }
            return (ctx.prev_q.clone(), false);
        };
        self.starved = 0;
        // How long before this period's tick (the loop's time) the sample arrived.
        ctx.stats
            .lead
            .push(seconds_between(ls.received, w.saturating_sub(ctx.lead_ns)) * 1e6);
        let t = ls.phase;
        ctx.phase = t;
        if ctx.group.begin_running() {
            ctx.publish_status(true);
        }
        if t < 0.0 {
            return (ctx.plan_joints(t), false);
        }
        if let Some(log) = ctx.timing.as_mut() {
            log.used(w, ls.unix, ls.phase);
        }
        let solve_started = Instant::now();
        let leader_tcp = match self.track {
            Track::Planned => ls.pose,
            Track::Measured => {
                let limit = f64::from(ctx.deadline) * ctx.period;
                // The measurement is extrapolated over this arm's lead as well.
                let lead = ctx.lead_ns as f64 * 1e-9;
                match self.measured_at(w) {
                    Some((p, age)) if (-limit..=limit + lead).contains(&age) => p,
                    // Just after this loop's own stall the newest measurement may be old:
                    // the leader's planned pose stands in until a fresh one arrives.
                    _ if ctx.in_stall_grace(unix_nanos()) => ls.pose,
                    _ => {
                        ctx.raise(
                            FaultCode::StaleLeader,
                            "the leader's measured pose is older than the deadline".into(),
                        );
                        return (ctx.prev_q.clone(), false);
                    }
                }
            }
        };
        let Some(target) = self.derive(ctx, &leader_tcp, t) else {
            return (ctx.prev_q.clone(), false);
        };
        let Some(solved) = ctx.solve_or_raise(&target, t, solve_started) else {
            return (ctx.prev_q.clone(), false);
        };
        if self.track == Track::Measured {
            // Near a speed limit while following a measured (pushed) leader: ask the group to
            // slow down (the slowest arm sets the speed).
            if solved.velocity_ratio > 0.9 {
                let factor =
                    (self.planned.observed_rate() * 0.85 / solved.velocity_ratio).clamp(0.05, 1.0);
                ctx.out.speed(factor);
            }
            ctx.out.pose(PoseSource::Planned, w, t, &target, [0.0; 6]);
        }
        let leader_done = matches!(ctx.statuses[self.leader], Some(ArmState::Finished));
        if t >= ctx.end_phase() - 1e-9 && leader_done && ctx.group.finish() {
            ctx.publish_status(true);
        }
        (solved.q, true)
    }

    /// Publishes this arm's own planned pose for a leader sample (so its followers can
    /// follow), with the velocity from the previous derived pose.
    fn publish_derived(&mut self, ctx: &mut Ctx, ls: &Timed) {
        let pose = if ls.phase < 0.0 {
            match ctx.arm().tcp(&ctx.plan_joints(ls.phase)) {
                Ok(p) => p,
                Err(_) => return,
            }
        } else {
            match self.derive(ctx, &ls.pose, ls.phase) {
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
        ctx.out
            .pose(PoseSource::Planned, ls.unix, ls.phase, &pose, velocity);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn timed(unix: u64, x: f64) -> Timed {
        Timed {
            unix,
            phase: x,
            pose: Isometry3::translation(x, 0.0, 0.0),
            twist: [0.0; 6],
            received: unix,
        }
    }

    #[test]
    fn interpolates_between_samples_and_replaces_versions() {
        let mut b = LeaderBuffer::default();
        b.insert(timed(1_000, 0.0));
        b.insert(timed(3_000, 2.0));
        let s = b.at(2_000).unwrap();
        assert!((s.pose.translation.x - 1.0).abs() < 1e-12 && (s.phase - 1.0).abs() < 1e-12);
        b.insert(timed(3_000, 4.0));
        assert!((b.at(3_000).unwrap().pose.translation.x - 4.0).abs() < 1e-12);
        // Nothing at or after: no sample.
        assert!(b.at(3_001).is_none());
    }

    proptest! {
        /// Hostile stamps (anywhere in u64, near u64::MAX included) never panic the buffer,
        /// and a sample it returns is for the time asked.
        #[test]
        fn hostile_stamps_never_panic(stamps in proptest::collection::vec(any::<u64>(), 1..40), w in any::<u64>()) {
            let mut b = LeaderBuffer::default();
            for (i, s) in stamps.iter().enumerate() {
                b.insert(timed(*s, i as f64));
            }
            if let Some(s) = b.at(w) {
                prop_assert_eq!(s.unix, w);
            }
            b.observed_rate();
            let _ = b.latest(w);
        }

        /// A stamp further ahead of its arrival than allowed is refused; one within is kept,
        /// and near u64::MAX nothing overflows.
        #[test]
        fn future_stamps_are_refused(received in any::<u64>(), ahead in 0u64..10_000_000_000, extra in 1u64..u64::MAX) {
            prop_assert!(stamp_plausible(received, received, ahead));
            let within = received.saturating_add(ahead);
            prop_assert!(stamp_plausible(within, received, ahead));
            if let Some(beyond) = within.checked_add(extra) {
                prop_assert!(!stamp_plausible(beyond, received, ahead));
            }
        }
    }
}
