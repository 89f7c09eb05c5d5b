//! Zenoh sessions the armada way: peer mode, multicast scouting off, listening on loopback with
//! an OS-chosen port unless told otherwise, so tests and the embedded default need no network.
//! A cell with its security on gets QUIC with mutual TLS and access control
//! ([`SessionSecurity`]).

use std::path::PathBuf;

use zenoh::Wait;

use crate::error::{AgentError, zenoh_err};
use crate::security::SessionSecurity;

/// The transport of secured cells: QUIC (TLS 1.3 with the cell's certificates). Zenoh 1.10's
/// `tls/` transport reads and writes one rustls stream from two tasks at once, which is unsound
/// (eclipse-zenoh/zenoh#2557) and here closed links within seconds under the agents' traffic;
/// the QUIC transport has no such problem and offers the same certificate names to access
/// control.
pub const SECURE_SCHEME: &str = "quic";

/// The Zenoh runtime layout of an agent process (the `ZENOH_RUNTIME` environment variable,
/// read by Zenoh when a process first uses it): every Zenoh runtime handed over to one
/// `net` runtime with two worker threads.
///
/// Zenoh's default runs five runtimes with six workers. A socket belongs to the reactor of
/// the runtime that opened it (`net` or `acc`) while its reader task runs on `rx`, so each
/// received sample woke three threads (reactor, reader, and an idle second `rx` worker), and
/// each published one a fourth (`tx`). One runtime serves an agent's few small samples per
/// period. It has two workers, not one: Zenoh closes a TCP link with `SO_LINGER` set, and that
/// `close` blocks its worker until the peer acknowledges; when any peer left (an `armada
/// command` exiting), a single worker stood still for 36–46 ms in about one departure of
/// three, and with it every leader sample in flight (docs/BENCHMARKS.md, "A peer's departure
/// stalls a one-worker agent"). `armada agent` applies it unless the variable is already set.
pub const AGENT_ZENOH_RUNTIME: &str = "(app: (handover: net), acc: (handover: net), \
     tx: (handover: net), rx: (handover: net), net: (worker_threads: 2))";

/// The Zenoh options every armada process takes (`--listen`, `--connect`, `--config`), and
/// the cell's security for this process's identity.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ZenohOptions {
    /// Endpoints to listen on, e.g. `tcp/127.0.0.1:0` (the default when empty; `quic/127.0.0.1:0`
    /// with security).
    pub listen: Vec<String>,
    /// Endpoints to connect to (the launcher's or the master's).
    pub connect: Vec<String>,
    /// A Zenoh JSON5 configuration file; `listen`/`connect` are applied on top of it.
    pub config: Option<PathBuf>,
    /// TLS and access control, for a cell whose security is on (applied on top of everything
    /// else; every endpoint given must then be `quic/`, see [`SECURE_SCHEME`]).
    pub security: Option<SessionSecurity>,
    /// How this session takes part in the cell's network.
    pub mode: Mode,
    /// Keep only the links this session opens (`connect`) and accepts: Zenoh's gossip off, so
    /// no link to every other peer it hears of. `armada launch` links its agents this way, along
    /// the cell's coupling graph ([`crate::links`]).
    pub links_only: bool,
    /// A client: how long its open keeps trying to connect before it fails (none: one try).
    pub connect_timeout: Option<std::time::Duration>,
}

/// A session's Zenoh mode.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Mode {
    /// A peer: links to others directly (an agent, a monitor).
    #[default]
    Peer,
    /// A router: routes between its clients and the peers linked to it, and to other routers
    /// (a cell's hub; it does not route between two of its peers, which are expected to be
    /// linked to each other).
    Router,
    /// A client of one router or peer that routes everything for it (an operator's command).
    Client,
}

/// Connection attempts every 0.1 s at first, then at most every 0.5 s (Zenoh's default: 1 s, then
/// up to 4 s): what a session links to may be a process still starting.
const QUICK_RETRY: &str = "{ period_init_ms: 100, period_max_ms: 500, period_increase_factor: 2 }";

fn endpoints_json(list: &[String], option: &'static str) -> Result<String, AgentError> {
    for e in list {
        if !e.contains('/') || e.contains('"') {
            return Err(AgentError::ZenohOption {
                option,
                detail: format!("`{e}` is not an endpoint like tcp/127.0.0.1:7447"),
            });
        }
    }
    Ok(format!(
        "[{}]",
        list.iter()
            .map(|e| format!("\"{e}\""))
            .collect::<Vec<_>>()
            .join(",")
    ))
}

impl ZenohOptions {
    /// Options that listen on `endpoint` and connect to nothing.
    pub fn listening(endpoint: impl Into<String>) -> Self {
        ZenohOptions {
            listen: vec![endpoint.into()],
            ..Default::default()
        }
    }

    /// The Zenoh configuration these options describe.
    pub fn to_config(&self) -> Result<zenoh::Config, AgentError> {
        let mut config = match &self.config {
            Some(p) => zenoh::Config::from_file(p).map_err(|e| AgentError::ZenohOption {
                option: "--config",
                detail: format!("{}: {e}", p.display()),
            })?,
            None => {
                let mut c = zenoh::Config::default();
                set(&mut c, "scouting/multicast/enabled", "false", "--config")?;
                c
            }
        };
        // A peer, unless told to route (a cell's hub) or the configuration file chooses (e.g.
        // `mode: "client"`, an agent linked to a router only).
        let file_mode = self.config.is_some() && config.get_json("mode").is_ok_and(|m| m != "null");
        match self.mode {
            Mode::Router => set(&mut config, "mode", "\"router\"", "--config")?,
            Mode::Client => set(&mut config, "mode", "\"client\"", "--config")?,
            Mode::Peer if !file_mode => set(&mut config, "mode", "\"peer\"", "--config")?,
            Mode::Peer => {}
        }
        if self.mode == Mode::Client {
            // Not there yet (a cell still starting): try again for `connect_timeout` before
            // the open fails.
            let ms = self.connect_timeout.map_or(0, |d| d.as_millis());
            set(
                &mut config,
                "connect/timeout_ms",
                &ms.to_string(),
                "--config",
            )?;
            set(&mut config, "connect/retry", QUICK_RETRY, "--config")?;
        }
        if self.links_only {
            set(&mut config, "scouting/gossip/enabled", "false", "--config")?;
            set(&mut config, "connect/retry", QUICK_RETRY, "--config")?;
        }
        // A client listens on nothing: it reaches the cell through what it connects to.
        let listen = if self.mode == Mode::Client {
            Vec::new()
        } else if self.listen.is_empty() && self.config.is_none() {
            let scheme = if self.security.is_some() {
                SECURE_SCHEME
            } else {
                "tcp"
            };
            vec![format!("{scheme}/127.0.0.1:0")]
        } else {
            self.listen.clone()
        };
        if let Some(sec) = &self.security {
            for (list, option) in [(&listen, "--listen"), (&self.connect, "--connect")] {
                if let Some(e) = list
                    .iter()
                    .find(|e| !e.starts_with(&format!("{SECURE_SCHEME}/")))
                {
                    return Err(AgentError::InsecureEndpoint {
                        option,
                        endpoint: e.clone(),
                        cell: sec.cell.clone(),
                    });
                }
            }
            sec.check_files()?;
            set(
                &mut config,
                "transport/link/tls",
                &sec.tls_json()?.to_string(),
                "--config",
            )?;
            set(
                &mut config,
                "access_control",
                &sec.access_control_json().to_string(),
                "--config",
            )?;
        }
        if !listen.is_empty() {
            set(
                &mut config,
                "listen/endpoints",
                &endpoints_json(&listen, "--listen")?,
                "--listen",
            )?;
        }
        if !self.connect.is_empty() {
            set(
                &mut config,
                "connect/endpoints",
                &endpoints_json(&self.connect, "--connect")?,
                "--connect",
            )?;
        }
        Ok(config)
    }

    /// Opens a session.
    pub fn open(&self) -> Result<zenoh::Session, AgentError> {
        zenoh::open(self.to_config()?)
            .wait()
            .map_err(zenoh_err("opening the session"))
    }
}

fn set(
    c: &mut zenoh::Config,
    key: &str,
    value: &str,
    option: &'static str,
) -> Result<(), AgentError> {
    c.insert_json5(key, value)
        .map_err(|e| AgentError::ZenohOption {
            option,
            detail: format!("{key} = {value}: {e}"),
        })
}

/// A free TCP port on 127.0.0.1 as a `tcp/` endpoint (bound and released; a hub listening on it
/// makes its endpoint known before anyone connects).
pub fn free_loopback_endpoint() -> Result<String, AgentError> {
    free_loopback_port().map(|port| format!("tcp/127.0.0.1:{port}"))
}

/// The same as [`free_loopback_endpoint`] for a secured listener: a free UDP port as
/// `quic/127.0.0.1:<port>`.
pub fn free_loopback_secure_endpoint() -> Result<String, AgentError> {
    let port = free_port("UDP", || {
        std::net::UdpSocket::bind("127.0.0.1:0")?.local_addr()
    })?;
    Ok(format!("{SECURE_SCHEME}/127.0.0.1:{port}"))
}

fn free_loopback_port() -> Result<u16, AgentError> {
    free_port("TCP", || {
        std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()
    })
}

/// The port of a socket `bind` opens on 127.0.0.1 (closed again when `bind` returns).
fn free_port(
    kind: &str,
    bind: impl FnOnce() -> std::io::Result<std::net::SocketAddr>,
) -> Result<u16, AgentError> {
    bind()
        .map(|a| a.port())
        .map_err(|e| AgentError::ZenohOption {
            option: "--listen",
            detail: format!("no free {kind} port on 127.0.0.1: {e}"),
        })
}
