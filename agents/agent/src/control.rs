//! The control loop: it waits for each period's tick on the group's grid, hands every event
//! from the network to the role (or to the shared context), runs the role's tick, commands
//! the driver and publishes telemetry, and ends the run when the group is done.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use armada_protocol::{ArmState, Command, FaultCode, GroupCommand, Membership, Roster};

use armada_motion::OnStall;

use crate::clock::unix_nanos;
use crate::ctx::{Ctx, Push};
use crate::events::{Event, Inbox};
use crate::faults::Mode;
use crate::report::Outcome;
use crate::role::follower::Follower;
use crate::role::master::Master;
use crate::wiring::Answers;

/// What this agent does in the group.
pub(crate) enum Role {
    /// Runs the group's time law and publishes the planned path.
    Master(Box<Master>),
    /// Derives its path from its leader's.
    Follower(Box<Follower>),
}

impl Role {
    /// Whether this arm's leader can no longer be followed (never, for the master).
    fn leader_lost(&self, ctx: &Ctx) -> bool {
        match self {
            Role::Master(_) => false,
            Role::Follower(f) => f.leader_lost(ctx),
        }
    }

    /// This agent's own loop was stalled; its tick for execution time `w` runs `late_ns` late
    /// (`on_stall = "rebase"`).
    fn rebase(&mut self, ctx: &mut Ctx, w: u64, late_ns: u64) {
        if let Role::Master(m) = self {
            m.rebase(ctx, w, late_ns);
        }
    }

    /// Brakes for a hold that began.
    fn brake_pending(&mut self, ctx: &mut Ctx) {
        let Some(h) = ctx.pending_hold.take() else {
            return;
        };
        match self {
            Role::Master(m) => m.brake(ctx),
            Role::Follower(f) => f.brake(ctx, h.local),
        }
    }
}

/// Limits and test fault injection of the loop.
#[derive(Debug, Clone)]
pub(crate) struct LoopSettings {
    /// How long to wait for the start before faulting.
    pub start_timeout: Duration,
    /// How long to stay up once finished or faulted.
    pub linger: Duration,
    /// Fault injection: at this phase stop publishing and commanding (a hung agent).
    pub hang_at: Option<f64>,
    /// Fault injection: at this phase end the run at once, as a crash would.
    pub crash_at: Option<f64>,
    /// Fault injection: at this phase (s) stall the loop once for this long (s).
    pub stall_at: Option<(f64, f64)>,
}

/// How the loop ended.
pub(crate) enum Exit {
    /// The run ended (finished, shut down, faulted, or lingered out).
    Ended(Outcome),
    /// Fault injection: a crash at this phase.
    Crash(f64),
}

/// Handles one event from the network, then brakes for any hold it began.
fn on_event(ctx: &mut Ctx, role: &mut Role, ev: Event) {
    match ev {
        Event::LeaderPlanned(p, received) => {
            if let Role::Follower(f) = role {
                f.on_planned(ctx, &p, received);
            }
        }
        Event::LeaderMeasured(p, received) => {
            if let Role::Follower(f) = role {
                f.on_measured(ctx, &p, received);
            }
        }
        Event::Command(c) => on_command(ctx, role, c),
        Event::Status(s) => {
            let Some(i) = ctx.index_of(s.arm.as_str()) else {
                return;
            };
            // A fault of an arm not in the group (joining, leaving, refused) holds nobody.
            if i != ctx.me
                && ctx.in_group(i)
                && let ArmState::Fault { code, reason } = &s.state
            {
                let why = format!("arm {} faulted ({}): {reason}", s.arm, code.as_str());
                if ctx.start_at.is_some()
                    && !matches!(ctx.group.mode(), Mode::Holding { .. } | Mode::Finished)
                {
                    // Judged on the statuses before this one: a leader's own fault arrives
                    // again as its hold command, which then finds it faulted.
                    let local = role.leader_lost(ctx);
                    ctx.hold(s.arm.as_str(), why, local);
                } else if ctx.start_at.is_none() && matches!(role, Role::Master(_)) {
                    tracing::warn!(arm = s.arm.as_str(), code = code.as_str(), %reason, "peer cannot start");
                }
            }
            ctx.statuses[i] = Some(s.state);
        }
        Event::Speed(s) => {
            if let Role::Master(m) = role {
                m.on_speed(ctx, &s);
            }
        }
        Event::Alive(arm, up) => on_alive(ctx, role, &arm, up),
        Event::Target(t) => {
            if let Role::Master(m) = role
                && let Some(why) = m.on_target(ctx, t)
            {
                ctx.target_refused(&why, m.live_counts().map_or(0, |c| c.1));
            }
        }
        Event::Disturbance(d) => {
            if let (Some(c), Some(i)) = (ctx.comply.as_mut(), ctx.cell.index_of(d.arm.as_str())) {
                c.on_report(i, &d);
            }
        }
        Event::Roster(r) => on_roster(ctx, role, &r),
        Event::Calibration(c) => {
            if let (Role::Master(m), Some(i)) = (&mut *role, ctx.index_of(c.arm.as_str())) {
                m.on_calibration(i, c);
            }
        }
    }
    role.brake_pending(ctx);
}

/// The master's roster: who is in the group. This arm takes the others' entries as they are;
/// its own tells it that it was admitted (with the group's start, it begins to catch its
/// constraint) or refused (it faults `join_refused`, holding nobody).
fn on_roster(ctx: &mut Ctx, role: &mut Role, r: &Roster) {
    if r.arm != ctx.cell.arms[ctx.cell.master].id || matches!(role, Role::Master(_)) {
        ctx.bad.fetch_add(1, Ordering::Relaxed);
        return;
    }
    for e in &r.members {
        let Some(i) = ctx.index_of(e.arm.as_str()) else {
            continue;
        };
        if i != ctx.me {
            ctx.members[i] = e.membership.clone();
            continue;
        }
        match (&ctx.members[i], &e.membership) {
            (Membership::Absent, Membership::Joining) if r.start_unix_nanos > 0 => {
                ctx.members[i] = Membership::Joining;
                ctx.group.set_joining(true);
                ctx.start_at = Some(r.start_unix_nanos);
                tracing::info!(
                    start = r.start_unix_nanos,
                    "admitted: catching the constraint"
                );
                ctx.publish_status(true);
            }
            (Membership::Absent | Membership::Joining, Membership::Refused { reason }) => {
                ctx.members[i] = e.membership.clone();
                ctx.raise(
                    FaultCode::JoinRefused,
                    format!("the master refused it: {reason}"),
                );
                role.brake_pending(ctx);
            }
            _ => {}
        }
    }
}

/// Why arm `i` may not leave the group now (`None`: it may): the master, an arm that others
/// in (or joining) the group follow, or one not in it cannot.
pub(crate) fn leave_refusal(ctx: &Ctx, i: usize) -> Option<String> {
    let arm = &ctx.cell.arms[i];
    if arm.is_master() {
        return Some(format!(
            "arm {} is the master: the group cannot go on without it",
            arm.id
        ));
    }
    let followers: Vec<&str> = ctx
        .cell
        .arms
        .iter()
        .enumerate()
        .filter(|(j, a)| {
            matches!(&a.role, armada_motion::Role::Slave { leader, .. } if *leader == i)
                && matches!(ctx.members[*j], Membership::In | Membership::Joining)
        })
        .map(|(_, a)| a.id.as_str())
        .collect();
    if !followers.is_empty() {
        return Some(format!(
            "arm {} is followed by {}: they must leave first",
            arm.id,
            followers.join(", ")
        ));
    }
    if !ctx.in_group(i) {
        return Some(format!(
            "arm {} is not in the group ({})",
            arm.id,
            ctx.members[i].name()
        ));
    }
    None
}

/// An operator asks arm `arm` to leave: every agent marks it leaving (its going then holds
/// nobody); the arm itself brakes along its own path to a stop.
fn on_leave(ctx: &mut Ctx, role: &mut Role, arm: &str) {
    let Some(i) = ctx.index_of(arm) else {
        return;
    };
    if let Some(why) = leave_refusal(ctx, i) {
        tracing::warn!(arm, %why, "leave refused");
        return;
    }
    if i != ctx.me {
        ctx.members[i] = Membership::Leaving;
        if let Role::Master(m) = role {
            m.roster_changed();
        }
        return;
    }
    if let Role::Follower(f) = role
        && ctx.group.begin_leaving()
    {
        ctx.members[i] = Membership::Leaving;
        tracing::info!("leaving the group: braking to a stop along its own path");
        f.brake(ctx, true);
        ctx.publish_status(true);
    }
}

/// An arm's liveliness token came or went; one that goes during the run stops the group.
fn on_alive(ctx: &mut Ctx, role: &mut Role, arm: &str, up: bool) {
    let Some(i) = ctx.index_of(arm) else {
        return;
    };
    ctx.alive[i] = up;
    if !ctx.in_group(i) {
        // Joining, leaving, left or absent: its coming and going holds nobody.
        if let Role::Master(m) = role
            && ctx.start_at.is_some()
        {
            m.on_member_alive(ctx, i, up);
        }
        return;
    }
    if up || ctx.start_at.is_none() || *ctx.group.mode() == Mode::Finished {
        return;
    }
    if matches!(ctx.statuses[i], Some(ArmState::Finished)) {
        return;
    }
    let why = format!("arm {arm} left the group (its liveliness token is gone)");
    match role {
        Role::Follower(f) if f.leader() == i => ctx.raise(FaultCode::PeerExited, why),
        Role::Master(_) => ctx.raise(FaultCode::PeerExited, why),
        Role::Follower(_) => ctx.hold(arm, why, false),
    }
}

/// A group command.
fn on_command(ctx: &mut Ctx, role: &mut Role, c: GroupCommand) {
    match c.command {
        Command::Start { at_unix_nanos } => {
            if ctx.start_at.is_none() && ctx.group.fault().is_none() && ctx.ready() {
                ctx.start_at = Some(at_unix_nanos);
                if let Role::Master(m) = role {
                    m.on_start(ctx);
                }
                tracing::info!(at = at_unix_nanos, "start");
            }
        }
        Command::Hold { reason } => {
            if ctx.issuer_outside(&c.issuer) {
                tracing::debug!(
                    issuer = c.issuer,
                    "a hold from an arm not in the group: ignored"
                );
                return;
            }
            if ctx.start_at.is_some() {
                let local = role.leader_lost(ctx);
                ctx.hold(&c.issuer, reason, local);
            }
        }
        Command::Resume => {
            if !ctx.group.resumable() {
                return;
            }
            if let Role::Master(m) = role
                && !m.resume(ctx)
            {
                return;
            }
            ctx.group.resume();
            ctx.publish_status(true);
        }
        Command::Shutdown => {
            // A live cell runs until it is shut down: that is its end, said before this agent
            // leaves, so a follower that sees it go before its own shutdown arrives knows it
            // finished rather than vanished.
            if ctx.cell.is_live() && ctx.group.finish() {
                ctx.publish_status(true);
            }
            ctx.shutdown = true;
        }
        Command::Leave { arm } => on_leave(ctx, role, arm.as_str()),
        Command::Disturb {
            arm,
            offset,
            duration,
        } => {
            if arm == ctx.id.as_str() {
                ctx.push = Some(Push {
                    at: unix_nanos(),
                    offset,
                    duration,
                });
            }
        }
    }
}

/// One control period at wall time `w`; `Some` when fault injection ends the run.
fn tick(ctx: &mut Ctx, role: &mut Role, w: u64, settings: &LoopSettings) -> Option<Exit> {
    ctx.ticks += 1;
    let started = ctx.start_at.is_some();
    if let Some(at) = settings.crash_at
        && started
        && ctx.phase >= at
    {
        tracing::error!(
            phase = ctx.phase,
            "crashing on purpose (test fault injection)"
        );
        return Some(Exit::Crash(ctx.phase));
    }
    if let Some(at) = settings.hang_at
        && started
        && ctx.phase >= at
    {
        if !ctx.hung {
            tracing::error!(
                phase = ctx.phase,
                "hanging on purpose (test fault injection)"
            );
        }
        ctx.hung = true;
    }
    if ctx.hung {
        return None;
    }
    // Before its own start, the master publishes for a follower that leads further ahead.
    if let (Some(s), Role::Master(m)) = (ctx.start_at, &mut *role)
        && w < s
        && ctx.lead_max_ns > ctx.lead_ns
    {
        m.publish_ahead(ctx, w, s);
    }
    if let Some(c) = ctx.comply.as_mut() {
        // A displacement report older than the deadline is no longer followed.
        let fresh = u64::from(ctx.deadline) * ctx.period_ns;
        ctx.comply_offset = c.offset_at(w, fresh);
    }
    let (q, solved) = match (ctx.start_at, &mut *role) {
        (Some(s), Role::Master(m)) if w >= s => m.tick(ctx, w, s),
        (Some(s), Role::Follower(f)) if w >= s => f.tick(ctx, w),
        _ => match ctx.homing.as_mut() {
            // Before the start, an arm found away from home approaches it.
            Some(h) if ctx.group.fault().is_none() => {
                let (q, done) = h.at(w);
                if done {
                    ctx.homing = None;
                    tracing::info!("at home");
                    ctx.publish_status(true);
                }
                (q, false)
            }
            _ => (ctx.prev_q.clone(), false),
        },
    };
    role.brake_pending(ctx);
    ctx.apply_push(&q);
    crate::proximity::check(ctx);
    role.brake_pending(ctx);
    ctx.apply(&q, w, solved);
    if let Role::Master(m) = role {
        m.check_peers(ctx, w);
    }
    role.brake_pending(ctx);
    ctx.publish_status(false);
    None
}

/// A tick `late_ns` late for execution time `w`: `deadline` periods or more while the group
/// moves is a host stall, counted, and a `host_stall` fault when the cell says `hold`.
fn on_stall(ctx: &mut Ctx, role: &mut Role, late_ns: u64, w: u64) {
    let limit = u64::from(ctx.deadline) * ctx.period_ns;
    if w.saturating_sub(ctx.lead_ns) <= ctx.late_expected_until {
        return;
    }
    let moving = ctx.start_at.is_some_and(|s| w >= s) && ctx.group.running();
    if !moving || !ctx.stalls.begins(late_ns, limit) {
        return;
    }
    let ms = late_ns as f64 * 1e-6;
    match ctx.cell.on_stall {
        OnStall::Hold => {
            // The group brakes: the master along the path it published (its arm catches up
            // with it, where the followers went), a stalled follower on its own plan from
            // where it was commanded (its fault is local).
            ctx.raise(
                FaultCode::HostStall,
                format!(
                    "this agent's control loop ran {ms:.0} ms late (its host did not run it; the \
                 cell allows {:.0} ms)",
                    limit as f64 * 1e-6
                ),
            );
            role.brake_pending(ctx);
        }
        OnStall::Ride => tracing::warn!(
            late_ms = ms,
            "host stall ridden out (on_stall = \"ride\"): the missed periods are computed now"
        ),
        OnStall::Rebase => {
            tracing::warn!(
                late_ms = ms,
                "host stall ridden out (on_stall = \"rebase\"): the missed periods are computed \
                 now, the group's path goes on from where it was published"
            );
            role.rebase(ctx, w, late_ns);
        }
    }
}

/// The arms that are not ready, and why if they faulted (a peer that refused to start, e.g.
/// on a calibration mismatch, says so in its status).
fn not_ready(ctx: &Ctx) -> Vec<String> {
    ctx.cell
        .arms
        .iter()
        .zip(&ctx.statuses)
        .filter(|(a, s)| {
            a.join == armada_motion::Join::Start && !matches!(s, Some(ArmState::Ready))
        })
        .map(|(a, s)| match s {
            Some(ArmState::Fault { code, reason }) => {
                format!("{} ({}: {reason})", a.id, code.as_str())
            }
            _ => a.id.to_string(),
        })
        .collect()
}

/// Runs the loop until the group is done, a shutdown arrives, `stop` is set, or fault
/// injection ends it.
pub(crate) fn run(
    ctx: &mut Ctx,
    role: &mut Role,
    inbox: &mut Inbox,
    answers: &Answers,
    session: &zenoh::Session,
    settings: &LoopSettings,
    stop: &AtomicBool,
) -> Exit {
    let period_ns = ctx.period_ns;
    let launched = Instant::now();
    let mut settled_since: Option<Instant> = None;
    let mut next = unix_nanos() + period_ns;
    ctx.publish_status(true);
    loop {
        // Wait for the tick, handing every arriving event to the loop as it comes.
        loop {
            let now = unix_nanos();
            if now >= next {
                break;
            }
            let wait = Duration::from_nanos((next - now).min(1_000_000));
            match inbox.rx.recv_timeout(wait) {
                Ok(ev) => on_event(ctx, role, ev),
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
        }
        while let Ok(ev) = inbox.rx.try_recv() {
            on_event(ctx, role, ev);
        }
        for ev in inbox.take_quiet() {
            on_event(ctx, role, ev);
        }
        answers.answer();
        if stop.load(Ordering::Relaxed) {
            // The host program stops this agent: mid-run, the group is told to hold (rather
            // than finding the arm gone).
            if ctx.start_at.is_some() && !ctx.group.settled() {
                ctx.raise(
                    FaultCode::Operator,
                    "stopped by its host program while the group was moving".into(),
                );
            }
            return Exit::Ended(ctx.group.outcome());
        }
        if ctx.shutdown {
            return Exit::Ended(ctx.group.outcome());
        }
        // The period's execution time: the loop's time plus this arm's lead (its driver
        // needs its commands that far ahead).
        let w = next + ctx.lead_ns;
        let now = unix_nanos();
        if ctx.start_at.is_some() && now > next + period_ns {
            ctx.missed += 1;
        }
        if ctx.start_at.is_some() && now > next + 2 * period_ns {
            // This loop could not run: what peers did not send meanwhile is not their silence.
            ctx.resumed_at = now;
        }
        on_stall(ctx, role, now.saturating_sub(next), w);
        let t0 = Instant::now();
        if let Some(exit) = tick(ctx, role, w, settings) {
            return exit;
        }
        if ctx.start_at.is_some_and(|s| w >= s) {
            ctx.stats.compute.push(t0.elapsed().as_secs_f64() * 1e6);
        }
        // Fault injection: the host does not run this loop for a while, between two periods
        // (where a real stall descheduling it finds it waiting).
        if let Some((at, seconds)) = settings.stall_at
            && ctx.start_at.is_some_and(|s| w >= s)
            && ctx.phase >= at
            && !ctx.stalled_on_purpose
        {
            tracing::error!(
                phase = ctx.phase,
                seconds,
                "stalling on purpose (test fault injection)"
            );
            ctx.stalled_on_purpose = true;
            std::thread::sleep(Duration::from_secs_f64(seconds));
        }

        // The next tick: on the group's grid once a start is known (the loop's grid is the
        // group's shifted by this arm's lead, a whole number of periods).
        next = match ctx.start_at.map(|s| s.saturating_sub(ctx.lead_ns)) {
            Some(s) if next + period_ns >= s => {
                let from = (next + 1).max(s);
                s + (from - s).div_ceil(period_ns) * period_ns
            }
            Some(s) if next + period_ns < s && next + 2 * period_ns > s => s,
            _ => next + period_ns,
        };
        let now = unix_nanos();
        // Riding out a host stall, the periods missed are computed (up to a second of them):
        // skipping would make the path jump.
        let far = if ctx.cell.on_stall != OnStall::Hold && ctx.start_at.is_some() {
            (1_000_000_000 / period_ns).max(10)
        } else {
            10
        };
        if next + far * period_ns < now {
            // Far behind (the process was stopped): skip ahead instead of bursting. Only
            // periods of the run count as missed (not waiting for the start). A stall that
            // long is judged first, as the late tick would have been (skipped, it is not late).
            on_stall(ctx, role, now - next, next + ctx.lead_ns);
            let skipped = (now - next) / period_ns;
            if ctx.start_at.is_some_and(|s| next + ctx.lead_ns >= s) {
                ctx.missed += skipped;
                ctx.resumed_at = now;
            }
            next += skipped * period_ns;
        }

        if let Role::Master(m) = role {
            if ctx.start_at.is_none() {
                m.try_start(ctx, session);
            } else {
                m.open_cell(ctx, session);
            }
            role.brake_pending(ctx);
        }
        // Bounded waiting: no start in time, or nobody shuts us down after the end.
        if ctx.start_at.is_none()
            && ctx.group.fault().is_none()
            && launched.elapsed() > settings.start_timeout
        {
            let reason = if ctx.arm().join == armada_motion::Join::AnyTime {
                format!(
                    "not admitted into the running group within {:.0} s (is its master running, \
                     and in reach?)",
                    settings.start_timeout.as_secs_f64()
                )
            } else {
                format!(
                    "no start within {:.0} s; not ready: {}",
                    settings.start_timeout.as_secs_f64(),
                    not_ready(ctx).join(", ")
                )
            };
            ctx.raise(FaultCode::LostPeer, reason);
            role.brake_pending(ctx);
        }
        match (ctx.group.settled(), settled_since) {
            (true, None) => settled_since = Some(Instant::now()),
            (true, Some(since)) if since.elapsed() > settings.linger => {
                return Exit::Ended(ctx.group.outcome());
            }
            (false, Some(_)) => settled_since = None,
            _ => {}
        }
    }
}
