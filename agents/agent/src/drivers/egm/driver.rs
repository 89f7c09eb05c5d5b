//! [`EgmDriver`]: an arm on an ABB controller over EGM (joint mode), behind [`ArmDriver`].

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::session::{EgmSession, MAX_DATAGRAM};
use crate::clock::unix_nanos;
use crate::drivers::common::{link, lock};
use crate::drivers::{ArmDriver, DriverError, JointState};

/// Default silence before the arm faults, s (the cell key `timeout`).
pub const DEFAULT_TIMEOUT: f64 = 0.05;

/// Default declared command-to-motion delay, s. EGM smooths the corrections it receives with
/// a low-pass filter (`EGMActJoint \LpFilter`, in Hz) before its servo follows them, and the
/// drives add their own lag; a robot's real figure depends on the filter setting and the
/// load, so measure it (command a step, time the measured response) and configure it.
pub const DEFAULT_DELAY: f64 = 0.02;

/// Default time `stop()` keeps answering with the held position, s.
pub const DEFAULT_STOP_HOLD: f64 = 0.2;

/// How often the receive thread looks at its shutdown flag when no datagram comes, s.
const POLL: Duration = Duration::from_millis(5);

/// Settings of an [`EgmDriver`].
#[derive(Debug, Clone, PartialEq)]
pub struct EgmConfig {
    /// The UDP address the controller's EGM UC device sends to (cell key `listen`).
    pub listen: SocketAddr,
    /// Joints of the arm; every `EgmRobot` must carry this many feedback joints.
    pub dof: usize,
    /// Silence after connect before [`health`](ArmDriver::health) faults, s (cell key
    /// `timeout`).
    pub timeout: f64,
    /// The declared command-to-motion delay [`delay`](ArmDriver::delay) reports, s.
    pub delay: f64,
    /// How long corrections hold the stop position after [`stop`](ArmDriver::stop), s.
    pub stop_hold: f64,
}

impl EgmConfig {
    /// Defaults for an arm of `dof` joints listening on `listen`.
    pub fn new(listen: SocketAddr, dof: usize) -> EgmConfig {
        EgmConfig {
            listen,
            dof,
            timeout: DEFAULT_TIMEOUT,
            delay: DEFAULT_DELAY,
            stop_hold: DEFAULT_STOP_HOLD,
        }
    }
}

/// What the receive thread and the agent's calls share.
#[derive(Debug)]
struct Shared {
    session: Mutex<EgmSession>,
    /// Signalled on each valid robot message.
    arrived: Condvar,
    /// When the newest valid robot message arrived.
    last_valid: Mutex<Option<Instant>>,
    bad: AtomicU64,
    answered: AtomicU64,
    shutdown: AtomicBool,
    link_error: Mutex<Option<String>>,
}

/// An ABB arm guided over EGM in joint mode.
///
/// [`bind`](Self::bind) opens the UDP socket and starts a receive thread. For each `EgmRobot`
/// datagram from the controller the thread records the measured joints (degrees on the wire,
/// rad here), stamped with the receive time, and answers at once to the sender with an
/// `EgmSensor` correction: `planned.joints` (degrees) and `speedRef.joints` (degrees/s) are the
/// agent's stamped commands interpolated at receive time + the robot's cycle (measured from the
/// messages' headers, 4 ms until measured), holding the newest command past its stamp. Before
/// the first command the corrections hold the first measured joints.
///
/// Datagrams that are too large, not `EgmRobot`, not `MSGTYPE_DATA`, with the wrong joint
/// count or non-finite joints, or from a second sender once the controller's address is known,
/// are counted in [`bad_packets`](Self::bad_packets), never answered, and change nothing.
///
/// [`stop`](ArmDriver::stop) holds the plan's joints at the time of the call for
/// [`EgmConfig::stop_hold`] s (the agent has already braked, so the robot is at rest there),
/// then stops answering. The RAPID program's EGM communication timeout (`EGMSetupUC
/// \CommTimeout`) then ends the EGM motion on the controller, which is also what stops the
/// robot if the agent dies.
#[derive(Debug)]
pub struct EgmDriver {
    cfg: EgmConfig,
    local: SocketAddr,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    connected: bool,
    stopped: bool,
}

impl EgmDriver {
    /// Binds `cfg.listen` and starts answering the controller.
    pub fn bind(cfg: EgmConfig) -> Result<EgmDriver, DriverError> {
        let socket = UdpSocket::bind(cfg.listen).map_err(link("binding the EGM port"))?;
        socket
            .set_read_timeout(Some(POLL))
            .map_err(link("setting the EGM socket's read timeout"))?;
        let local = socket
            .local_addr()
            .map_err(link("reading the EGM socket's address"))?;
        let shared = Arc::new(Shared {
            session: Mutex::new(EgmSession::new(cfg.dof)),
            arrived: Condvar::new(),
            last_valid: Mutex::new(None),
            bad: AtomicU64::new(0),
            answered: AtomicU64::new(0),
            shutdown: AtomicBool::new(false),
            link_error: Mutex::new(None),
        });
        let thread = {
            let shared = shared.clone();
            std::thread::Builder::new()
                .name(format!("egm-{}", local.port()))
                .spawn(move || receive(&socket, &shared))
                .map_err(link("starting the EGM receive thread"))?
        };
        Ok(EgmDriver {
            cfg,
            local,
            shared,
            thread: Some(thread),
            connected: false,
            stopped: false,
        })
    }

    /// The bound address (its port is the OS's choice when `listen` had port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// Datagrams rejected so far (garbage, a second sender): counted, never answered.
    pub fn bad_packets(&self) -> u64 {
        self.shared.bad.load(Ordering::Relaxed)
    }

    /// Corrections sent so far.
    pub fn corrections_sent(&self) -> u64 {
        self.shared.answered.load(Ordering::Relaxed)
    }

    /// The controller's address, once a valid message came.
    pub fn peer(&self) -> Option<SocketAddr> {
        lock(&self.shared.session).peer()
    }

    /// The robot's cycle as measured from its messages, s ([`DEFAULT_CYCLE`](super::DEFAULT_CYCLE) until
    /// measured).
    pub fn cycle(&self) -> f64 {
        lock(&self.shared.session).cycle()
    }

    /// The newest socket error the receive thread saw (it keeps receiving after one).
    pub fn last_link_error(&self) -> Option<String> {
        lock(&self.shared.link_error).clone()
    }

    /// The settings it runs with.
    pub fn config(&self) -> &EgmConfig {
        &self.cfg
    }
}

/// The receive thread: one datagram at a time, answered at once, until shutdown.
fn receive(socket: &UdpSocket, shared: &Shared) {
    // One byte more than the largest accepted message, so an oversized datagram shows its size
    // instead of being cut to an acceptable one.
    let mut buf = vec![0u8; MAX_DATAGRAM + 1];
    let mut out = Vec::with_capacity(256);
    while !shared.shutdown.load(Ordering::Relaxed) {
        let (n, from) = match socket.recv_from(&mut buf) {
            Ok(r) => r,
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                continue;
            }
            Err(e) => {
                // An ICMP error reported on the socket, an interrupted call: note it and go
                // on; only silence or the robot's own states fault the arm.
                *lock(&shared.link_error) = Some(e.to_string());
                std::thread::sleep(POLL);
                continue;
            }
        };
        let rx = unix_nanos();
        let result = lock(&shared.session).handle(&buf[..n], from, rx, &mut out);
        match result {
            Ok(()) => {
                *lock(&shared.last_valid) = Some(Instant::now());
                shared.arrived.notify_all();
                if !out.is_empty() {
                    match socket.send_to(&out, from) {
                        Ok(_) => {
                            shared.answered.fetch_add(1, Ordering::Relaxed);
                        }
                        Err(e) => *lock(&shared.link_error) = Some(e.to_string()),
                    }
                }
            }
            Err(rejected) => {
                shared.bad.fetch_add(1, Ordering::Relaxed);
                tracing::trace!(%from, %rejected, "EGM datagram rejected");
            }
        }
    }
}

impl ArmDriver for EgmDriver {
    fn dof(&self) -> usize {
        self.cfg.dof
    }

    /// Waits for the first valid `EgmRobot` (at most `timeout`) and returns its state. Whether
    /// the robot can move (motors, RAPID, EGM running) is [`health`](ArmDriver::health)'s
    /// answer.
    fn connect(&mut self, timeout: Duration) -> Result<JointState, DriverError> {
        let deadline = Instant::now() + timeout;
        let mut session = lock(&self.shared.session);
        loop {
            if let Some(m) = session.measured() {
                let m = m.clone();
                drop(session);
                self.connected = true;
                return Ok(m);
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(DriverError::Silent {
                    seconds: timeout.as_secs_f64(),
                    detail: format!("no EgmRobot message on UDP {}", self.local),
                });
            }
            session = self
                .shared
                .arrived
                .wait_timeout(session, left)
                .map(|(g, _)| g)
                .unwrap_or_else(|e| e.into_inner().0);
        }
    }

    fn command(&mut self, positions: &[f64], at: u64) -> Result<(), DriverError> {
        if self.stopped {
            return Err(DriverError::Stopped);
        }
        if positions.len() != self.cfg.dof {
            return Err(DriverError::WrongJointCount {
                expected: self.cfg.dof,
                got: positions.len(),
            });
        }
        if let Some(joint) = positions.iter().position(|v| !v.is_finite()) {
            return Err(DriverError::NonFinite { joint });
        }
        lock(&self.shared.session).command(positions, at);
        Ok(())
    }

    /// The newest measured state; before the first robot message, zeros stamped 0.
    fn read(&mut self) -> JointState {
        lock(&self.shared.session)
            .measured()
            .cloned()
            .unwrap_or_else(|| JointState {
                positions: vec![0.0; self.cfg.dof],
                velocities: vec![0.0; self.cfg.dof],
                stamp: 0,
            })
    }

    /// After connect: `Silent` when no valid robot message came for the configured timeout;
    /// otherwise `Arm` naming what the newest message reports (motors off, RAPID stopped, EGM
    /// not running). Before connect only the robot's reported states count.
    fn health(&self) -> Result<(), DriverError> {
        if self.connected {
            let last = *lock(&self.shared.last_valid);
            let silent = last.is_none_or(|t| t.elapsed().as_secs_f64() > self.cfg.timeout);
            if silent {
                let peer = self.peer().map(|p| p.to_string());
                return Err(DriverError::Silent {
                    seconds: self.cfg.timeout,
                    detail: format!(
                        "EgmRobot messages from {} on UDP {}",
                        peer.as_deref().unwrap_or("the controller"),
                        self.local
                    ),
                });
            }
        }
        let status = lock(&self.shared.session).status();
        match status.and_then(|s| s.not_ready()) {
            Some(reason) => Err(DriverError::Arm { reason }),
            None => Ok(()),
        }
    }

    fn stop(&mut self) {
        if !self.stopped {
            self.stopped = true;
            lock(&self.shared.session).stop(unix_nanos(), self.cfg.stop_hold);
        }
    }

    fn delay(&self) -> f64 {
        self.cfg.delay
    }

    fn bad_packets(&self) -> u64 {
        EgmDriver::bad_packets(self)
    }

    /// One robot cycle: each correction is the plan at the robot's next cycle.
    fn horizon(&self) -> f64 {
        self.cycle()
    }
}

impl Drop for EgmDriver {
    fn drop(&mut self) {
        self.shared.shutdown.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
