//! The run-time distance monitor: every period, while the group moves, an agent checks its own
//! arm against every other arm and obstacle of the cell
//! ([`Proximity`](armada_motion::clearance::Proximity): the same bodies and `allow` as the
//! preflight clearance).
//!
//! Where the arms are comes from what they measure: this arm's own driver, and every other
//! arm's `joints` stream (the latest sample of each, carried on with its velocities to now).
//! Two moments are checked: now, and the preview horizon ahead (the preview and this arm's
//! lead), every arm carried on along its measured velocity, so that an arm pushed towards
//! another is seen before it gets there. Closer than the cell's `slowdown` the arm asks the
//! group to slow down (the slowest request sets the speed); closer than `clearance` it faults
//! `collision_risk` and the group holds.

use std::sync::{Arc, Mutex};

use armada_protocol::FaultCode;

use crate::clock::{seconds_between, unix_nanos};
use crate::ctx::Ctx;

/// A peer's joint sample older than this is not used (its arm is not known to be anywhere), s.
const STALE: f64 = 0.25;

/// The longest a sample is carried on along its velocities, s (beyond, its position stands).
const CARRY_MAX: f64 = 0.1;

/// How often a near approach under `slowdown` is said in the log, ns.
const SAY_EVERY: u64 = 500_000_000;

/// One arm's latest measured joints: stamp (ns since the epoch), positions, velocities.
#[derive(Debug, Clone, Default)]
pub(crate) struct Joints {
    /// The time they describe, ns since the epoch (0: none yet).
    pub stamp: u64,
    /// Positions, rad.
    pub positions: Vec<f64>,
    /// Velocities, rad/s.
    pub velocities: Vec<f64>,
}

/// Every arm's latest measured joints, by index, written by the `joints` subscription.
pub(crate) type PeerJoints = Arc<Mutex<Vec<Joints>>>;

/// The monitor's state in an agent.
pub(crate) struct Monitor {
    /// The geometry check.
    proximity: armada_motion::clearance::Proximity,
    /// The latest joints of every arm.
    pub peers: PeerJoints,
    /// Every arm's joints now and at the horizon (this arm's own at its index).
    now: Vec<Option<Vec<f64>>>,
    horizon: Vec<Option<Vec<f64>>>,
    /// When a near approach was last said.
    said: u64,
}

impl Monitor {
    /// The monitor of arm `me` of `cell`, or `None` when there is nothing to check.
    pub fn new(cell: &armada_motion::Cell, me: usize, peers: PeerJoints) -> Option<Monitor> {
        let proximity = armada_motion::clearance::Proximity::new(cell, me);
        (!proximity.is_empty()).then(|| Monitor {
            proximity,
            peers,
            now: vec![None; cell.arms.len()],
            horizon: vec![None; cell.arms.len()],
            said: 0,
        })
    }
}

/// `positions` carried on along `velocities` for `dt` s, into `out`.
fn carry(out: &mut Option<Vec<f64>>, positions: &[f64], velocities: &[f64], dt: f64) {
    let v = out.get_or_insert_with(Vec::new);
    v.clear();
    v.extend(
        positions
            .iter()
            .zip(velocities.iter().chain(std::iter::repeat(&0.0)))
            .map(|(p, w)| p + w * dt),
    );
}

/// This period's check (see the module documentation), while the group moves.
pub(crate) fn check(ctx: &mut Ctx) {
    let Some(mut m) = ctx.proximity.take() else {
        return;
    };
    if ctx.start_at.is_some() && ctx.group.running() {
        watch(ctx, &mut m);
    }
    ctx.proximity = Some(m);
}

fn watch(ctx: &mut Ctx, m: &mut Monitor) {
    let now = unix_nanos();
    let horizon =
        f64::from(ctx.preview) * ctx.period + ctx.lead_ns as f64 * 1e-9 + 2.0 * ctx.period;
    if let Ok(peers) = m.peers.lock() {
        for (i, j) in peers.iter().enumerate() {
            let age = seconds_between(j.stamp, now);
            if i == ctx.me || j.stamp == 0 || age > STALE {
                m.now[i] = None;
                m.horizon[i] = None;
                continue;
            }
            let age = age.clamp(0.0, CARRY_MAX);
            carry(&mut m.now[i], &j.positions, &j.velocities, age);
            carry(
                &mut m.horizon[i],
                &j.positions,
                &j.velocities,
                (age + horizon).min(CARRY_MAX + horizon),
            );
        }
    }
    let mine = ctx.driver.read();
    carry(&mut m.now[ctx.me], &mine.positions, &mine.velocities, 0.0);
    carry(
        &mut m.horizon[ctx.me],
        &mine.positions,
        &mine.velocities,
        horizon,
    );
    let (clearance, slowdown) = (ctx.cell.clearance, ctx.cell.slowdown);
    let me = ctx.me;
    let mut nearest = None;
    for (at, when) in [(&m.now, 0.0), (&m.horizon, horizon)] {
        let Some(mine) = at[me].as_deref() else {
            continue;
        };
        let others = |i: usize| at[i].as_deref();
        if let Some(n) = m.proximity.nearest(&ctx.cell, mine, slowdown, others) {
            let closer =
                nearest
                    .as_ref()
                    .is_none_or(|(b, _): &(armada_motion::clearance::Near, f64)| {
                        n.distance < b.distance
                    });
            if closer {
                nearest = Some((n, when));
            }
        }
    }
    let Some((n, when)) = nearest else {
        return;
    };
    let what = if n.obstacle { "obstacle" } else { "arm" };
    let words = format!(
        "arm {} (link `{}`) and {what} {} (link `{}`) {} {:.3} m apart{}",
        ctx.id,
        n.link,
        n.other,
        n.other_link,
        if when > 0.0 { "would come" } else { "are" },
        n.distance,
        if when > 0.0 {
            format!(" within {:.0} ms", when * 1e3)
        } else {
            String::new()
        }
    );
    if n.distance < clearance {
        ctx.raise(
            FaultCode::CollisionRisk,
            format!("{words}, closer than the cell's clearance {clearance} m"),
        );
        return;
    }
    let factor = ((n.distance - clearance) / (slowdown - clearance).max(1e-9)).clamp(0.05, 1.0);
    if now.saturating_sub(m.said) >= SAY_EVERY {
        m.said = now;
        tracing::warn!(factor, "{words}: asking the group to slow down");
    }
    ctx.out.speed(factor);
}
