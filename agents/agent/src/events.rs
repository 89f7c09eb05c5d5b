//! The hand-over from Zenoh's callbacks to the control loop.
//!
//! Callbacks run on Zenoh's worker threads: they decode, validate and put an [`Event`]
//! into a [`Sink`], and never block or publish. Urgent events wake the loop through its
//! channel; leader samples that are needed only at a later period wait in a quiet queue the
//! loop takes at its next tick.

use std::collections::VecDeque;
use std::sync::mpsc;
use std::sync::{Arc, Mutex};

use armada_protocol::{
    ArmStatus, Calibration, Disturbance, GroupCommand, PoseSample, Roster, SpeedRequest, Target,
};

/// Something a Zenoh callback hands to the control loop (receive times in ns since the epoch).
#[derive(Debug)]
pub(crate) enum Event {
    /// A planned pose sample of this arm's leader, and when it arrived.
    LeaderPlanned(PoseSample, u64),
    /// A measured pose sample of this arm's leader, and when it arrived.
    LeaderMeasured(PoseSample, u64),
    /// A group command.
    Command(GroupCommand),
    /// Any arm's status.
    Status(ArmStatus),
    /// An arm asks the group to slow down.
    Speed(SpeedRequest),
    /// An arm's liveliness token appeared (`true`) or went away.
    Alive(String, bool),
    /// An arm's calibration (published, or the reply to a query).
    Calibration(Calibration),
    /// An arm's displacement from its command (`reaction = "comply"`).
    Disturbance(Disturbance),
    /// A target for this live master, or why one did not decode.
    Target(Result<Target, String>),
    /// The master's roster (who is in the group).
    Roster(Roster),
}

/// Most leader samples a quiet hand-over holds between two control periods (four seconds of
/// a 1 kHz leader, two when the measured stream shares it: only a stopped control loop gets
/// there; the oldest go first).
pub(crate) const QUIET_MAX: usize = 4096;

/// The queue of events taken at the next period without waking the loop.
pub(crate) type Quiet = Arc<Mutex<VecDeque<Event>>>;

/// Where a subscriber callback puts its events.
#[derive(Clone)]
pub(crate) enum Sink {
    /// Into the control loop's channel, waking it (commands, status, anything urgent).
    Wake(mpsc::Sender<Event>),
    /// Into a queue the control loop takes at its next period without being woken: the
    /// leader's planned samples of an arm nobody follows, and any leader's measured samples.
    /// With preview they are needed `preview` periods after they arrive (measured ones are
    /// used at the tick), and not waking the loop for each saves a thread wake-up per sample.
    Quiet(Quiet),
}

impl Sink {
    /// Hands `ev` over; never blocks on the loop (a full quiet queue drops its oldest).
    pub fn put(&self, ev: Event) {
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

/// The loop's end of the hand-over: its channel and the quiet queue (with the buffer the
/// queue is swapped into each period, so taking it allocates nothing).
pub(crate) struct Inbox {
    /// Events that wake the loop.
    pub rx: mpsc::Receiver<Event>,
    /// A sender into the same channel (for replies to the loop's own queries).
    pub tx: mpsc::Sender<Event>,
    /// Events that wait for the next period.
    pub quiet: Quiet,
    taken: VecDeque<Event>,
}

impl Inbox {
    /// A new channel and an empty quiet queue.
    pub fn new() -> Inbox {
        let (tx, rx) = mpsc::channel();
        Inbox {
            rx,
            tx,
            quiet: Arc::new(Mutex::new(VecDeque::with_capacity(64))),
            taken: VecDeque::with_capacity(64),
        }
    }

    /// The quiet events that arrived since the last call, in arrival order.
    pub fn take_quiet(&mut self) -> std::collections::vec_deque::Drain<'_, Event> {
        if let Ok(mut q) = self.quiet.lock() {
            std::mem::swap(&mut *q, &mut self.taken);
        }
        self.taken.drain(..)
    }
}
