//! `armada command`: an operator's group command (hold, resume, shutdown) to a running cell,
//! and what `armada command` and `armada disturb` share: finding the addressed arms in reach
//! and saying which of them showed that they acted.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context as _;
use armada_agent::{Log, Monitor, ZenohOptions, unix_nanos};
use armada_protocol::{ArmState, Command, Stream, key};
use clap::{Args, ValueEnum};

use super::agent::zenoh_options;
use super::operator::OperatorArgs;
use crate::cli::ZenohArgs;
use crate::exit::input;

/// Which group command to send.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Action {
    /// Every arm stops along its path and holds (`Command::Hold`).
    Hold,
    /// Continue after a hold (`Command::Resume`; refused after a fault, see PROTOCOL.md §6.7).
    Resume,
    /// Every agent stops and exits (`Command::Shutdown`).
    Shutdown,
    /// One arm (`--arm`) leaves the running group (`Command::Leave`): it brakes along its own
    /// path to a stop and exits, the others go on. Not the master, nor an arm others follow.
    Leave,
}

impl Action {
    fn name(self) -> &'static str {
        match self {
            Action::Hold => "hold",
            Action::Resume => "resume",
            Action::Shutdown => "shutdown",
            Action::Leave => "leave",
        }
    }
}

/// `armada command`.
#[derive(Debug, Args)]
pub struct CommandArgs {
    /// The command.
    #[arg(value_enum, value_name = "COMMAND")]
    pub action: Action,
    /// The cell file (TOML) of the running group.
    #[arg(long, value_name = "CELL")]
    pub cell: PathBuf,
    /// The arm a `leave` is for.
    #[arg(long, value_name = "ID")]
    pub arm: Option<String>,
    /// The reason a hold gives (shown in every arm's status).
    #[arg(
        long,
        value_name = "TEXT",
        default_value = "operator hold (armada command)"
    )]
    pub reason: String,
    /// How long to wait for every arm's agent to be in reach, and then for each to show that
    /// it acted (hold: its status says holding; resume: running; shutdown: its agent left), s.
    #[arg(long, value_name = "SECONDS", default_value_t = 3.0, alias = "wait")]
    pub timeout: f64,
    /// Zenoh options: connect to the agents (or a launcher or router that reaches them).
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// The operator identity in a secured cell.
    #[command(flatten)]
    pub operator: OperatorArgs,
}

/// Not every addressed arm showed that it acted on a command (exit status 7); the message
/// names the arms that did not.
#[derive(Debug)]
pub struct NotAcknowledged(pub String);

impl std::fmt::Display for NotAcknowledged {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for NotAcknowledged {}

/// `--timeout` as a duration.
pub(crate) fn timeout(v: f64) -> anyhow::Result<Duration> {
    if v.is_finite() && v >= 0.0 {
        Ok(Duration::from_secs_f64(v))
    } else {
        Err(input(format!(
            "--timeout: {v} is not a duration in seconds"
        )))
    }
}

/// Waits until every one of `arms` is in reach (its liveliness token seen), at most `timeout`;
/// returns those that are. Peers do not relay, so an arm whose token we see is one we talk to.
pub(crate) fn in_reach(monitor: &Monitor, arms: &[String], timeout: Duration) -> Vec<String> {
    let _ = monitor.wait_until(timeout, "every arm in reach", |l| {
        arms.iter().all(|a| l.alive.contains(a))
    });
    monitor.with_log(|l| {
        arms.iter()
            .filter(|a| l.alive.contains(*a))
            .cloned()
            .collect()
    })
}

/// The error (exit status 7) for the arms of `silent`, which did not show that they acted on
/// `what` within `timeout`.
pub(crate) fn not_acknowledged(what: &str, silent: &[String], timeout: Duration) -> anyhow::Error {
    anyhow::Error::new(NotAcknowledged(format!(
        "{what}: no acknowledgement within {} s from {}",
        timeout.as_secs_f64(),
        silent.join(", ")
    )))
}

/// An operator's link to one arm of a running cell (`armada disturb`, `armada target`).
pub(crate) struct ArmLink {
    /// The arm's id.
    pub arm: armada_protocol::ArmId,
    /// A monitor of the arm's own streams only, with the arm in reach.
    pub monitor: Monitor,
}

/// The index of `--arm` in the cell of `path`, or an input error naming the arm and the file.
pub(crate) fn arm_of(
    cell: &armada_motion::Cell,
    path: &std::path::Path,
    arm: &str,
) -> anyhow::Result<usize> {
    cell.index_of(arm).ok_or_else(|| {
        input(format!(
            "--arm: `{arm}` is not an arm of {}",
            path.display()
        ))
    })
}

/// The Zenoh options of an operator's short-lived session in `cell`: a Zenoh client of what it
/// connects to (a launcher's router, or an agent, which routes for it), so that it reaches every
/// arm however the agents are linked. A peer without `--connect`, where its configuration file
/// says, and in a secured cell: access control judges each message by the certificate of the
/// last hop, and the arms accept their peers' statuses and an operator's hold from those peers
/// and that operator only, not forwarded by a router (secured cells are launched as a mesh).
fn operator_options(
    zenoh: &ZenohArgs,
    cell: &armada_motion::Cell,
    limit: Duration,
) -> ZenohOptions {
    let mut options = zenoh_options(zenoh);
    if !options.connect.is_empty() && options.config.is_none() && !cell.security.tls {
        options.mode = armada_agent::Mode::Client;
        options.connect_timeout = Some(limit);
    }
    options
}

/// Opens the operator's monitor of `key_expr`. A client that reached nothing within its
/// timeout opens as a peer instead, so that who is not in reach is said as for a peer (and a
/// cell that comes up meanwhile is still found, by gossip).
fn open_operator(
    cell: &armada_motion::Cell,
    options: &ZenohOptions,
    key_expr: &str,
) -> anyhow::Result<Monitor> {
    match Monitor::open_on(cell.name.as_str(), options, key_expr) {
        Ok(m) => Ok(m),
        Err(e) if options.mode == armada_agent::Mode::Client => {
            tracing::debug!(error = %e, "nothing reached as a client; as a peer");
            let peer = ZenohOptions {
                mode: armada_agent::Mode::Peer,
                ..options.clone()
            };
            Ok(Monitor::open_on(cell.name.as_str(), &peer, key_expr)?)
        }
        Err(e) => Err(e.into()),
    }
}

/// Opens a monitor of `arm`'s streams as the operator, and waits (at most `limit`) until the
/// arm is in reach; if it is not, the error (exit status 7) says that `what` was not sent.
pub(crate) fn reach_arm(
    cell: &armada_motion::Cell,
    arm: &str,
    zenoh: &ZenohArgs,
    operator: &OperatorArgs,
    limit: Duration,
    what: &str,
) -> anyhow::Result<ArmLink> {
    let id = armada_protocol::ArmId::new(arm.to_string())?;
    let mut options = operator_options(zenoh, cell, limit);
    // A secured cell: the operator's identity (the launcher's certificate by default).
    options.security = operator.security(cell)?;
    let monitor = open_operator(cell, &options, &key::arm_streams(&cell.name, &id))?;
    let arms = [arm.to_string()];
    if in_reach(&monitor, &arms, limit).is_empty() {
        println!("{arm}: not in reach");
        return Err(not_acknowledged(
            &format!("{what} not sent (check --connect)"),
            &arms,
            limit,
        ));
    }
    Ok(ArmLink { arm: id, monitor })
}

/// The latest status of `arm` received after `since` (ns since the epoch).
fn status_since(l: &Log, arm: &str, since: u64) -> Option<ArmState> {
    l.status(arm)
        .filter(|(at, _)| *at >= since)
        .map(|(_, s)| s.clone())
}

/// Whether `arm` showed, after `sent` (ns since the epoch), that it acted on `action`.
fn acted(l: &Log, arm: &str, action: Action, sent: u64) -> bool {
    match action {
        Action::Hold => matches!(status_since(l, arm, sent), Some(ArmState::Holding { .. })),
        Action::Resume => matches!(status_since(l, arm, sent), Some(ArmState::Running)),
        Action::Shutdown => !l.alive.contains(arm),
        Action::Leave => {
            matches!(
                status_since(l, arm, sent),
                Some(ArmState::Leaving | ArmState::Left)
            ) || !l.alive.contains(arm)
        }
    }
}

/// Why `arm` cannot leave the group of `cell`, going by the cell and by who is in reach
/// (`None`: it may ask): the master, or an arm that others in reach follow.
fn leave_refusal(cell: &armada_motion::Cell, i: usize, alive: &[String]) -> Option<String> {
    let arm = &cell.arms[i];
    if arm.is_master() {
        return Some(format!(
            "arm {} is the master of cell {}: the group cannot go on without it (shut the cell \
             down instead)",
            arm.id, cell.name
        ));
    }
    let followers: Vec<&str> = cell
        .arms
        .iter()
        .filter(|a| {
            matches!(&a.role, armada_motion::Role::Slave { leader, .. } if *leader == i)
                && alive.iter().any(|x| x == a.id.as_str())
        })
        .map(|a| a.id.as_str())
        .collect();
    (!followers.is_empty()).then(|| {
        format!(
            "arm {} cannot leave: {} follow{} it (they must leave first)",
            arm.id,
            followers.join(", "),
            if followers.len() == 1 { "s" } else { "" }
        )
    })
}

/// A state in words, with its reason if it has one.
pub(crate) fn state_words(s: &ArmState) -> String {
    match s {
        ArmState::Holding { reason } => format!("holding ({reason})"),
        ArmState::Fault { code, reason } => format!("fault ({}: {reason})", code.as_str()),
        other => other.name().to_string(),
    }
}

/// Sends the command once every arm is in reach (or `--timeout` is over), waits until every
/// arm it reached shows that it acted (at most `--timeout` again), and prints one line per
/// arm. Exit status 7, naming them, unless every arm of the cell acted.
pub fn run(args: &CommandArgs) -> anyhow::Result<()> {
    let cell = armada_motion::Cell::load(&args.cell)?;
    let limit = timeout(args.timeout)?;
    let mut options = operator_options(&args.zenoh, &cell, limit);
    // A secured cell: the operator's identity (the launcher's certificate by default).
    options.security = args.operator.security(&cell)?;
    // Statuses and liveliness are all it needs: no agent sends it its telemetry.
    let statuses = key::all_arms(&cell.name, Stream::Status);
    let monitor = open_operator(&cell, &options, &statuses)?;
    let name = args.action.name();
    if args.action == Action::Leave {
        return leave(args, &cell, &monitor, limit);
    }
    if args.arm.is_some() {
        return Err(input(format!("--arm is for `leave`, not `{name}`")));
    }
    // The arms of the start are addressed; those that join at any time, when they are there.
    let start: Vec<String> = cell
        .arms
        .iter()
        .filter(|a| a.join == armada_motion::Join::Start)
        .map(|a| a.id.to_string())
        .collect();
    let mut reached = in_reach(&monitor, &start, limit);
    let mut arms = start;
    for a in cell
        .arms
        .iter()
        .filter(|a| a.join == armada_motion::Join::AnyTime)
    {
        if monitor.with_log(|l| l.alive.contains(a.id.as_str())) {
            arms.push(a.id.to_string());
            reached.push(a.id.to_string());
        }
    }
    if reached.is_empty() {
        for a in &arms {
            println!("{a}: not in reach");
        }
        return Err(anyhow::Error::new(NotAcknowledged(format!(
            "{name} not sent: no agent of cell {} in reach within {} s (check --connect); \
             no answer from {}",
            cell.name,
            limit.as_secs_f64(),
            arms.join(", ")
        ))));
    }
    let command = match args.action {
        Action::Hold => Command::Hold {
            reason: args.reason.clone(),
        },
        Action::Resume => Command::Resume,
        Action::Shutdown => Command::Shutdown,
        Action::Leave => return Err(input("leave is sent by `leave`")),
    };
    let sent = unix_nanos();
    monitor
        .send(command)
        .with_context(|| format!("sending {name} to cell {}", cell.name))?;
    let _ = monitor.wait_until(limit, "every arm acted", |l| {
        reached.iter().all(|a| acted(l, a, args.action, sent))
    });
    let missing: Vec<&String> = arms.iter().filter(|a| !reached.contains(a)).collect();
    let mut line = format!(
        "{name} sent to cell {}; reached: {}",
        cell.name,
        reached.join(", ")
    );
    if !missing.is_empty() {
        let m: Vec<&str> = missing.iter().map(|s| s.as_str()).collect();
        line.push_str(&format!("; not in reach: {}", m.join(", ")));
    }
    println!("{line}");
    let silent: Vec<String> = monitor.with_log(|l| {
        let mut silent = Vec::new();
        for a in &arms {
            let status = l.status(a).map(|(_, s)| state_words(s));
            let ok = reached.contains(a) && acted(l, a, args.action, sent);
            let words = match (reached.contains(a), ok, args.action) {
                (false, _, _) => "not in reach".to_string(),
                (true, true, Action::Shutdown) => "exited".to_string(),
                (true, true, _) => status.unwrap_or_default(),
                (true, false, _) => format!(
                    "no acknowledgement (status: {})",
                    status.as_deref().unwrap_or("none seen")
                ),
            };
            if !ok {
                silent.push(a.clone());
            }
            println!("{a}: {words}");
        }
        silent
    });
    if silent.is_empty() {
        Ok(())
    } else {
        Err(not_acknowledged(
            &format!("{name} to cell {}", cell.name),
            &silent,
            limit,
        ))
    }
}

/// `armada command leave --arm ID`: refused here, with the reason, when the arm is the master
/// or others in reach follow it; otherwise sent, and acknowledged once the arm says it is
/// leaving (or has left).
fn leave(
    args: &CommandArgs,
    cell: &armada_motion::Cell,
    monitor: &Monitor,
    limit: Duration,
) -> anyhow::Result<()> {
    let Some(arm) = args.arm.as_deref() else {
        return Err(input("leave needs --arm ID (the arm that leaves)"));
    };
    let i = arm_of(cell, &args.cell, arm)?;
    let one = [arm.to_string()];
    if in_reach(monitor, &one, limit).is_empty() {
        println!("{arm}: not in reach");
        return Err(not_acknowledged(
            "leave not sent (check --connect)",
            &one,
            limit,
        ));
    }
    let alive: Vec<String> = monitor.with_log(|l| l.alive.iter().cloned().collect());
    if let Some(why) = leave_refusal(cell, i, &alive) {
        return Err(input(why));
    }
    let sent = unix_nanos();
    let id = armada_protocol::ArmId::new(arm.to_string())?;
    monitor
        .send(Command::Leave { arm: id })
        .with_context(|| format!("sending leave to cell {}", cell.name))?;
    let _ = monitor.wait_until(limit, "the arm acted", |l| {
        acted(l, arm, Action::Leave, sent)
    });
    let (ok, words) = monitor.with_log(|l| {
        let status = l.status(arm).map(|(_, s)| state_words(s));
        (
            acted(l, arm, Action::Leave, sent),
            status.unwrap_or_else(|| "none seen".into()),
        )
    });
    println!("leave sent to cell {}; {arm}: {words}", cell.name);
    if ok {
        Ok(())
    } else {
        Err(not_acknowledged(
            &format!("leave of {arm} (is it in the group, and running?)"),
            &one,
            limit,
        ))
    }
}
