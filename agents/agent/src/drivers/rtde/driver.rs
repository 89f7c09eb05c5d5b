//! [`RtdeDriver`]: a Universal Robots arm over RTDE with armada's `servoj` program, behind
//! [`ArmDriver`].

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::proto::{
    ClientPacket, ControllerPacket, ControllerVersion, Level, PROTOCOL_VERSION, PacketType,
    ProtoError, Recipe, StreamDecoder, split,
};
use super::script::{DEFAULT_BASE, DEFAULT_WATCHDOG_HZ, ServoProgram};
use super::session::{DOF, RtdeSession, input_names, output_names};
use crate::clock::unix_nanos;
use crate::drivers::common::{link, lock};
use crate::drivers::{ArmDriver, DriverError, JointState};

/// The standard RTDE port.
pub const RTDE_PORT: u16 = 30004;
/// The secondary interface's port, which takes URScript programs.
pub const SCRIPT_PORT: u16 = 30002;

/// Default silence before the arm faults, s (the cell key `timeout`).
pub const DEFAULT_TIMEOUT: f64 = 0.05;

/// Default time `stop()` holds the stop position before asking for `stopj`, s (and as long
/// again answering while the program ends).
pub const DEFAULT_STOP_HOLD: f64 = 0.1;

/// Largest RTDE packet the driver accepts, bytes: its own output package is 133 bytes, and
/// a controller's text message at most about 520.
pub const MAX_PACKET: usize = 4096;

/// How often the receive thread looks at its shutdown flag when no package comes.
const POLL: Duration = Duration::from_millis(5);

/// The command-to-motion delay of `servoj` with `lookahead` (s) and `gain`, as armada models
/// it, s: `0.5 · lookahead · 300 / gain`. `servoj` smooths its target over the look-ahead
/// window (the robot lags by about half of it) and a higher gain follows more tightly. At
/// the defaults (0.1 s, 300) that is 0.05 s. The [`RtdeEmulator`](super::RtdeEmulator)
/// lags by exactly this; on a robot, measure it (command a small step, time the measured
/// response) and set the cell's `delay`.
pub fn servoj_lag(lookahead: f64, gain: f64) -> f64 {
    0.5 * lookahead * 300.0 / gain
}

/// Settings of an [`RtdeDriver`].
#[derive(Debug, Clone, PartialEq)]
pub struct RtdeConfig {
    /// The controller's address or name (cell key `host`).
    pub host: String,
    /// The RTDE port (cell key `rtde_port`, 30004).
    pub rtde_port: u16,
    /// The port the program is sent to (cell key `script_port`, 30002).
    pub script_port: u16,
    /// Update rate, Hz (cell key `frequency`): the output recipe's frequency and `servoj`'s
    /// `t` = 1/frequency.
    pub frequency: f64,
    /// `servoj`'s `lookahead_time`, s (cell key `lookahead`).
    pub lookahead: f64,
    /// `servoj`'s `gain` (cell key `gain`).
    pub gain: f64,
    /// The declared command-to-motion delay [`delay`](ArmDriver::delay) reports, s (cell key
    /// `delay`; default [`servoj_lag`]).
    pub delay: f64,
    /// Silence after connect before [`health`](ArmDriver::health) faults, s (cell key
    /// `timeout`).
    pub timeout: f64,
    /// How long `stop()` holds before `stopj`, s.
    pub stop_hold: f64,
    /// The first of the eight registers the program uses (default 24).
    pub base_register: u32,
    /// The program's RTDE watchdog rate, Hz: it stops when no package came for 1/this s.
    pub watchdog_hz: f64,
}

impl RtdeConfig {
    /// Defaults for the controller at `host`: standard ports, 500 Hz, `servoj` look-ahead
    /// 0.1 s and gain 300.
    pub fn new(host: &str) -> RtdeConfig {
        RtdeConfig {
            host: host.to_string(),
            rtde_port: RTDE_PORT,
            script_port: SCRIPT_PORT,
            frequency: 500.0,
            lookahead: 0.1,
            gain: 300.0,
            delay: servoj_lag(0.1, 300.0),
            timeout: DEFAULT_TIMEOUT,
            stop_hold: DEFAULT_STOP_HOLD,
            base_register: DEFAULT_BASE,
            watchdog_hz: DEFAULT_WATCHDOG_HZ,
        }
    }
}

/// What the receive thread and the agent's calls share.
#[derive(Debug)]
struct Shared {
    session: Mutex<Option<RtdeSession>>,
    /// Signalled on each valid data package.
    arrived: Condvar,
    last_valid: Mutex<Option<Instant>>,
    bad: AtomicU64,
    answered: AtomicU64,
    shutdown: AtomicBool,
    link_error: Mutex<Option<String>>,
}

/// A Universal Robots arm guided over RTDE.
///
/// [`connect`](ArmDriver::connect) does the whole set-up within its timeout: TCP to
/// `host:rtde_port` (retried until the controller accepts), protocol version 2, the
/// controller's version (a `frequency` above what it runs is refused: 125 Hz on CB3, 500 Hz
/// on e-Series), the output recipe (`timestamp`, `actual_q`, `actual_qd`, `robot_mode`,
/// `safety_mode`, `runtime_state`, the program's state register), the input recipe (the
/// program's counter, mode and joint registers), start; then a receive thread, then the
/// program ([`ServoProgram`]) over TCP to `host:script_port`; it returns once the program
/// reports it runs. The thread answers every data package at once with one input package (the
/// controller clocks the loop, as with EGM): the agent's plan at receive time + 1/frequency.
///
/// Packages that do not decode, or carry another recipe id, are counted in
/// [`bad_packets`](Self::bad_packets) and never answered; a broken framing ends the
/// connection (`health()` → [`DriverError::Link`]). Text messages are logged.
///
/// [`stop`](ArmDriver::stop) holds the plan's joints at the time of the call for
/// [`RtdeConfig::stop_hold`] s, then sets the stop mode (the program runs `stopj` and ends)
/// and answers as long again. When the agent dies the program's RTDE watchdog stops it.
#[derive(Debug)]
pub struct RtdeDriver {
    cfg: RtdeConfig,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    peer: Option<SocketAddr>,
    version: Option<ControllerVersion>,
    connected: bool,
    stopped: bool,
    stopped_at: Option<Instant>,
}

impl RtdeDriver {
    /// A driver for the controller `cfg` names; nothing is sent before
    /// [`connect`](ArmDriver::connect).
    pub fn new(cfg: RtdeConfig) -> RtdeDriver {
        RtdeDriver {
            cfg,
            shared: Arc::new(Shared {
                session: Mutex::new(None),
                arrived: Condvar::new(),
                last_valid: Mutex::new(None),
                bad: AtomicU64::new(0),
                answered: AtomicU64::new(0),
                shutdown: AtomicBool::new(false),
                link_error: Mutex::new(None),
            }),
            thread: None,
            peer: None,
            version: None,
            connected: false,
            stopped: false,
            stopped_at: None,
        }
    }

    /// Packages rejected so far (undecodable, another recipe): counted, never answered.
    pub fn bad_packets(&self) -> u64 {
        self.shared.bad.load(Ordering::Relaxed)
    }

    /// Input packages sent so far.
    pub fn packages_answered(&self) -> u64 {
        self.shared.answered.load(Ordering::Relaxed)
    }

    /// The controller's version, once connected.
    pub fn controller_version(&self) -> Option<ControllerVersion> {
        self.version
    }

    /// The controller's RTDE address, once connected.
    pub fn peer(&self) -> Option<SocketAddr> {
        self.peer
    }

    /// The program sent, once connected.
    pub fn program(&self) -> Option<ServoProgram> {
        lock(&self.shared.session)
            .as_ref()
            .map(|s| s.program().clone())
    }

    /// The settings it runs with.
    pub fn config(&self) -> &RtdeConfig {
        &self.cfg
    }

    fn resolve(&self, port: u16) -> Result<SocketAddr, DriverError> {
        (self.cfg.host.as_str(), port)
            .to_socket_addrs()
            .map_err(link("resolving the controller's address"))?
            .next()
            .ok_or_else(|| DriverError::Link {
                what: "resolving the controller's address",
                detail: format!("`{}` has no address", self.cfg.host),
            })
    }

    /// The handshake; returns the stream (started) and the session.
    fn handshake(
        &mut self,
        deadline: Instant,
    ) -> Result<(TcpStream, StreamDecoder, RtdeSession), DriverError> {
        let addr = self.resolve(self.cfg.rtde_port)?;
        let mut stream = loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match TcpStream::connect_timeout(&addr, left.max(Duration::from_millis(1))) {
                Ok(s) => break s,
                Err(e) if left > Duration::from_millis(100) => {
                    tracing::debug!(%addr, error = %e, "RTDE port not open yet; retrying");
                    std::thread::sleep(Duration::from_millis(100));
                }
                Err(e) => {
                    return Err(DriverError::Silent {
                        seconds: 0.0,
                        detail: format!("no RTDE connection to {addr}: {e}"),
                    });
                }
            }
        };
        self.peer = Some(addr);
        stream
            .set_nodelay(true)
            .map_err(link("setting TCP_NODELAY on the RTDE connection"))?;
        let mut decoder = StreamDecoder::new(MAX_PACKET);
        let mut ask = |p: ClientPacket, expect: PacketType| {
            request(&mut stream, &mut decoder, &p, expect, deadline)
        };
        let refused = |what: &'static str, detail: String| DriverError::Refused { what, detail };

        match ask(
            ClientPacket::RequestProtocolVersion {
                version: PROTOCOL_VERSION,
            },
            PacketType::RequestProtocolVersion,
        )? {
            ControllerPacket::ProtocolVersion { accepted: true } => {}
            _ => {
                return Err(refused(
                    "RTDE protocol version 2",
                    "the controller speaks an older RTDE (protocol version 1)".into(),
                ));
            }
        }
        let ControllerPacket::UrcontrolVersion(version) = ask(
            ClientPacket::GetUrcontrolVersion,
            PacketType::GetUrcontrolVersion,
        )?
        else {
            return Err(refused("its URControl version", "no version reply".into()));
        };
        tracing::info!(%version, %addr, "UR controller");
        self.version = Some(version);
        if self.cfg.frequency > version.max_frequency() {
            return Err(refused(
                "the update rate",
                format!(
                    "{} Hz asked, a controller {version} runs RTDE at {} Hz at most",
                    self.cfg.frequency,
                    version.max_frequency()
                ),
            ));
        }
        let token = ((unix_nanos() / 1000) % 1_000_000_000) as i32 + 1;
        let mut program =
            ServoProgram::new(token, self.cfg.frequency, self.cfg.lookahead, self.cfg.gain);
        program.base = self.cfg.base_register;
        program.watchdog_hz = self.cfg.watchdog_hz;

        let outs = output_names(&program);
        let ControllerPacket::SetupOutputs(reply) = ask(
            ClientPacket::SetupOutputs {
                frequency: self.cfg.frequency,
                names: outs.clone(),
            },
            PacketType::SetupOutputs,
        )?
        else {
            return Err(refused("the output recipe", "no setup reply".into()));
        };
        let names: Vec<&str> = outs.iter().map(String::as_str).collect();
        let output = Recipe::from_reply(&names, &reply)
            .map_err(|e| refused("the output recipe", e.to_string()))?;
        let ins = input_names(&program);
        let ControllerPacket::SetupInputs(reply) = ask(
            ClientPacket::SetupInputs { names: ins.clone() },
            PacketType::SetupInputs,
        )?
        else {
            return Err(refused("the input recipe", "no setup reply".into()));
        };
        let names: Vec<&str> = ins.iter().map(String::as_str).collect();
        let input = Recipe::from_reply(&names, &reply)
            .map_err(|e| refused("the input recipe", e.to_string()))?;
        if output.id == 0 || input.id == 0 {
            return Err(refused(
                "the recipes",
                format!("recipe ids {} (outputs), {} (inputs)", output.id, input.id),
            ));
        }
        let session = RtdeSession::new(program, output, input)
            .map_err(|e| refused("the recipes", e.to_string()))?;
        match ask(ClientPacket::Start, PacketType::Start)? {
            ControllerPacket::Start { accepted: true } => {}
            _ => {
                return Err(refused(
                    "to start synchronisation",
                    "start not accepted".into(),
                ));
            }
        }
        Ok((stream, decoder, session))
    }

    fn send_script(&self, text: &str, deadline: Instant) -> Result<(), DriverError> {
        let addr = self.resolve(self.cfg.script_port)?;
        let left = deadline
            .saturating_duration_since(Instant::now())
            .max(Duration::from_millis(100));
        let mut s = TcpStream::connect_timeout(&addr, left)
            .map_err(link("connecting to the controller's script port"))?;
        s.set_write_timeout(Some(left))
            .map_err(link("setting the script port's write timeout"))?;
        s.write_all(text.as_bytes())
            .map_err(link("sending the servo program"))?;
        let _ = s.shutdown(std::net::Shutdown::Write);
        Ok(())
    }
}

/// Sends `p` and reads until a packet of type `expect` (text messages logged, data packages
/// skipped), at most until `deadline`.
fn request(
    stream: &mut TcpStream,
    decoder: &mut StreamDecoder,
    p: &ClientPacket,
    expect: PacketType,
    deadline: Instant,
) -> Result<ControllerPacket, DriverError> {
    let mut out = Vec::new();
    p.encode(&mut out).map_err(|e| DriverError::Refused {
        what: "encoding a request",
        detail: e.to_string(),
    })?;
    stream
        .write_all(&out)
        .map_err(link("sending an RTDE request"))?;
    let mut buf = [0u8; 2048];
    loop {
        while let Some(packet) = decoder.next_packet().map_err(proto_link)? {
            let (t, _) = split(packet).map_err(proto_link)?;
            let decoded = ControllerPacket::decode(packet).map_err(proto_link)?;
            if let ControllerPacket::TextMessage(m) = &decoded {
                log_text(m);
            }
            if t == expect {
                return Ok(decoded);
            }
        }
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Err(DriverError::Silent {
                seconds: 0.0,
                detail: format!("no reply of type {:?} from the controller", expect),
            });
        }
        stream
            .set_read_timeout(Some(left))
            .map_err(link("setting the RTDE read timeout"))?;
        match stream.read(&mut buf) {
            Ok(0) => {
                return Err(DriverError::Link {
                    what: "the RTDE handshake",
                    detail: "the controller closed the connection".into(),
                });
            }
            Ok(n) => decoder.push(&buf[..n]),
            Err(e) if is_timeout(&e) => {}
            Err(e) => return Err(link("reading an RTDE reply")(e)),
        }
    }
}

fn proto_link(e: ProtoError) -> DriverError {
    DriverError::Link {
        what: "decoding the controller's RTDE reply",
        detail: e.to_string(),
    }
}

fn is_timeout(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
    )
}

fn log_text(m: &super::proto::Text) {
    match m.level {
        Level::Exception | Level::Error => {
            tracing::error!(source = %m.source, "controller: {}", m.message)
        }
        Level::Warning => tracing::warn!(source = %m.source, "controller: {}", m.message),
        Level::Info => tracing::info!(source = %m.source, "controller: {}", m.message),
    }
}

/// The receive thread: packages as they come, each answered at once, until shutdown or the
/// connection breaks.
fn receive(mut stream: TcpStream, mut decoder: StreamDecoder, shared: &Shared) {
    let fail = |what: String| {
        tracing::warn!("RTDE connection: {what}");
        *lock(&shared.link_error) = Some(what);
        shared.arrived.notify_all();
    };
    if let Err(e) = stream.set_read_timeout(Some(POLL)) {
        return fail(e.to_string());
    }
    let mut buf = vec![0u8; 8192];
    let mut out = Vec::with_capacity(128);
    while !shared.shutdown.load(Ordering::Relaxed) {
        match stream.read(&mut buf) {
            Ok(0) => return fail("the controller closed the connection".into()),
            Ok(n) => decoder.push(&buf[..n]),
            Err(e) if is_timeout(&e) => continue,
            Err(e) => return fail(e.to_string()),
        }
        let rx = unix_nanos();
        loop {
            let packet = match decoder.next_packet() {
                Ok(Some(p)) => p,
                Ok(None) => break,
                Err(e) => {
                    shared.bad.fetch_add(1, Ordering::Relaxed);
                    return fail(format!("framing lost: {e}"));
                }
            };
            match split(packet) {
                Ok((PacketType::DataPackage, payload)) => {
                    let result = match lock(&shared.session).as_mut() {
                        Some(s) => s.handle(payload, rx, &mut out),
                        None => continue,
                    };
                    match result {
                        Ok(()) => {
                            *lock(&shared.last_valid) = Some(Instant::now());
                            shared.arrived.notify_all();
                            if !out.is_empty() {
                                if let Err(e) = stream.write_all(&out) {
                                    return fail(e.to_string());
                                }
                                shared.answered.fetch_add(1, Ordering::Relaxed);
                            }
                        }
                        Err(rejected) => {
                            shared.bad.fetch_add(1, Ordering::Relaxed);
                            tracing::trace!(%rejected, "RTDE data package rejected");
                        }
                    }
                }
                Ok((PacketType::TextMessage, _)) => match ControllerPacket::decode(packet) {
                    Ok(ControllerPacket::TextMessage(m)) => log_text(&m),
                    _ => {
                        shared.bad.fetch_add(1, Ordering::Relaxed);
                    }
                },
                Ok((t, _)) => {
                    tracing::debug!(?t, "RTDE packet ignored after start");
                }
                Err(e) => {
                    shared.bad.fetch_add(1, Ordering::Relaxed);
                    tracing::trace!(%e, "RTDE packet rejected");
                }
            }
        }
    }
}

impl ArmDriver for RtdeDriver {
    fn dof(&self) -> usize {
        DOF
    }

    /// The handshake, the receive thread and the program, within `timeout`; returns the first
    /// state once the program runs. A robot that cannot move then (a protective stop, the
    /// program not started) is [`DriverError::Arm`] with its reason.
    fn connect(&mut self, timeout: Duration) -> Result<JointState, DriverError> {
        let deadline = Instant::now() + timeout;
        if self.thread.is_none() {
            let (stream, decoder, session) = self.handshake(deadline)?;
            let text = session.program().text();
            *lock(&self.shared.session) = Some(session);
            let shared = self.shared.clone();
            let port = self.cfg.rtde_port;
            self.thread = Some(
                std::thread::Builder::new()
                    .name(format!("rtde-{port}"))
                    .spawn(move || receive(stream, decoder, &shared))
                    .map_err(link("starting the RTDE receive thread"))?,
            );
            self.send_script(&text, deadline)?;
        }
        let mut session = lock(&self.shared.session);
        loop {
            if let Some(m) = session
                .as_ref()
                .filter(|s| s.not_ready().is_none())
                .and_then(|s| s.measured())
            {
                let m = m.clone();
                drop(session);
                self.connected = true;
                return Ok(m);
            }
            if let Some(e) = lock(&self.shared.link_error).clone() {
                return Err(DriverError::Link {
                    what: "the RTDE connection",
                    detail: e,
                });
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                let peer = self.peer.map(|p| p.to_string()).unwrap_or_default();
                return Err(match session.as_ref().and_then(|s| s.not_ready()) {
                    Some(reason) => DriverError::Arm { reason },
                    None => DriverError::Silent {
                        seconds: timeout.as_secs_f64(),
                        detail: format!("no RTDE data package from {peer}"),
                    },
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
        if positions.len() != DOF {
            return Err(DriverError::WrongJointCount {
                expected: DOF,
                got: positions.len(),
            });
        }
        if let Some(joint) = positions.iter().position(|v| !v.is_finite()) {
            return Err(DriverError::NonFinite { joint });
        }
        if let Some(s) = lock(&self.shared.session).as_mut() {
            s.command(positions, at);
        }
        Ok(())
    }

    /// The newest measured state; before the first package, zeros stamped 0.
    fn read(&mut self) -> JointState {
        lock(&self.shared.session)
            .as_ref()
            .and_then(|s| s.measured().cloned())
            .unwrap_or_else(|| JointState {
                positions: vec![0.0; DOF],
                velocities: vec![0.0; DOF],
                stamp: 0,
            })
    }

    /// After connect: `Link` once the connection broke, `Silent` when no valid package came
    /// for the configured timeout, otherwise `Arm` naming what the newest package reports
    /// (robot mode, safety mode, program state).
    fn health(&self) -> Result<(), DriverError> {
        if self.connected {
            if let Some(e) = lock(&self.shared.link_error).clone() {
                return Err(DriverError::Link {
                    what: "the RTDE connection",
                    detail: e,
                });
            }
            let last = *lock(&self.shared.last_valid);
            if last.is_none_or(|t| t.elapsed().as_secs_f64() > self.cfg.timeout) {
                let peer = self.peer.map(|p| p.to_string()).unwrap_or_default();
                return Err(DriverError::Silent {
                    seconds: self.cfg.timeout,
                    detail: format!("RTDE data packages from {peer}"),
                });
            }
        }
        match lock(&self.shared.session)
            .as_ref()
            .and_then(|s| s.not_ready())
        {
            Some(reason) => Err(DriverError::Arm { reason }),
            None => Ok(()),
        }
    }

    fn stop(&mut self) {
        if !self.stopped {
            self.stopped = true;
            self.stopped_at = Some(Instant::now());
            if let Some(s) = lock(&self.shared.session).as_mut() {
                s.stop(unix_nanos(), self.cfg.stop_hold);
            }
        }
    }

    fn delay(&self) -> f64 {
        self.cfg.delay
    }

    /// One update period: each answer is the plan at the controller's next cycle.
    fn horizon(&self) -> f64 {
        1.0 / self.cfg.frequency
    }
}

impl Drop for RtdeDriver {
    /// After [`stop`](ArmDriver::stop), first answers until the program has been asked to end
    /// (at most twice the stop hold).
    fn drop(&mut self) {
        if let (Some(at), true) = (self.stopped_at, self.thread.is_some()) {
            let end = at + Duration::from_secs_f64(2.0 * self.cfg.stop_hold);
            let left = end.saturating_duration_since(Instant::now());
            if lock(&self.shared.link_error).is_none() && !left.is_zero() {
                std::thread::sleep(left);
            }
        }
        self.shared.shutdown.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
