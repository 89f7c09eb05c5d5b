//! An arm's `driver` table in the cell file: what moves the arm — the simulated servo, an ABB
//! controller over EGM, or a Universal Robots controller over RTDE — with its settings checked
//! when the cell is read.
//!
//! ```toml
//! driver = { kind = "sim", bandwidth_hz = 25.0, damping = 1.0, delay = 0.001, noise = 1e-6, seed = 7 }
//! driver = { kind = "sim", start = [0.5, 0.0, 0.0, 0.0, 0.5, 0.0] }   # the arm stands elsewhere
//! driver = { kind = "egm", listen = "0.0.0.0:6511", timeout = 0.05, delay = 0.02, stop_hold = 0.2 }
//! driver = { kind = "rtde", host = "192.168.0.10", rtde_port = 30004, script_port = 30002,
//!            lookahead = 0.1, gain = 300, frequency = 500, delay = 0.05, timeout = 0.05 }
//! ```
//!
//! Without a table an arm is simulated with [`SimSpec::default`].

use std::net::{IpAddr, SocketAddr};

use serde::Deserialize;

/// Smallest `servoj` look-ahead time the URScript manual allows, s.
pub const RTDE_LOOKAHEAD_MIN: f64 = 0.03;
/// Largest `servoj` look-ahead time the URScript manual allows, s.
pub const RTDE_LOOKAHEAD_MAX: f64 = 0.2;
/// Smallest `servoj` gain the URScript manual allows.
pub const RTDE_GAIN_MIN: f64 = 100.0;
/// Largest `servoj` gain the URScript manual allows.
pub const RTDE_GAIN_MAX: f64 = 2000.0;
/// Highest RTDE update rate (e-Series controllers), Hz.
pub const RTDE_FREQUENCY_MAX: f64 = 500.0;

/// What drives an arm.
#[derive(Debug, Clone, PartialEq)]
pub enum DriverSpec {
    /// The in-process simulated servo (`kind = "sim"`, the default).
    Sim(SimSpec),
    /// An ABB controller streaming over Externally Guided Motion (`kind = "egm"`).
    Egm(EgmSpec),
    /// A Universal Robots controller over RTDE with a `servoj` script (`kind = "rtde"`).
    Rtde(RtdeSpec),
}

impl Default for DriverSpec {
    fn default() -> Self {
        DriverSpec::Sim(SimSpec::default())
    }
}

/// Settings of the simulated servo: each joint follows its delayed command as a second-order
/// system, and its measurement carries seeded Gaussian noise.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSpec {
    /// Closed-loop bandwidth of each joint, Hz (> 0; default 25).
    pub bandwidth_hz: f64,
    /// Damping ratio (> 0; 1 = critically damped, the default).
    pub damping: f64,
    /// Pure command delay, s (≥ 0; default 0.001).
    pub delay: f64,
    /// Standard deviation of the measurement noise, rad (≥ 0; default 1e-6).
    pub noise: f64,
    /// Seed of the noise generator (default 7).
    pub seed: u64,
    /// Where the simulated arm stands when its agent starts, rad (default: its `home`): an arm
    /// found elsewhere approaches its home before the start, or, joining a running group,
    /// catches its constraint from there.
    pub start: Option<Vec<f64>>,
}

impl Default for SimSpec {
    fn default() -> Self {
        SimSpec {
            bandwidth_hz: 25.0,
            damping: 1.0,
            delay: 0.001,
            noise: 1e-6,
            seed: 7,
            start: None,
        }
    }
}

/// Settings of an ABB EGM connection: the controller sends its state to `listen` over UDP and
/// takes the corrections in the replies.
#[derive(Debug, Clone, PartialEq)]
pub struct EgmSpec {
    /// The UDP address the agent listens on (the one configured in the controller's
    /// transmission protocol), e.g. `0.0.0.0:6511`; the port is not 0.
    pub listen: SocketAddr,
    /// How long without a message from the controller before the arm faults, s (> 0); `None`
    /// leaves it to the driver.
    pub timeout: Option<f64>,
    /// The robot's command-to-motion delay (EGM's filter and the drives), s (≥ 0): the agent
    /// commands this much ahead. `None` leaves it to the driver's default.
    pub delay: Option<f64>,
    /// How long the driver keeps answering with the stop position after a stop, s (> 0);
    /// `None` leaves it to the driver.
    pub stop_hold: Option<f64>,
}

/// Settings of a Universal Robots RTDE connection.
#[derive(Debug, Clone, PartialEq)]
pub struct RtdeSpec {
    /// The controller's IP address or DNS name.
    pub host: String,
    /// The RTDE port (default 30004).
    pub rtde_port: u16,
    /// The port the `servoj` script is sent to (default 30002, the secondary interface).
    pub script_port: u16,
    /// `servoj` look-ahead time, s, in [0.03, 0.2] (default 0.1).
    pub lookahead: f64,
    /// `servoj` proportional gain, in [100, 2000] (default 300).
    pub gain: f64,
    /// RTDE update rate, Hz, in (0, 500] (default 500).
    pub frequency: f64,
    /// The robot's command-to-motion delay (`servoj`'s look-ahead and gain), s (≥ 0): the
    /// agent commands this much ahead. `None` leaves it to the driver's default.
    pub delay: Option<f64>,
    /// How long without a state from the controller before the arm faults, s (> 0); `None`
    /// leaves it to the driver.
    pub timeout: Option<f64>,
}

/// The `driver` table as written.
#[derive(Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub(crate) enum DriverFile {
    Sim {
        bandwidth_hz: Option<f64>,
        damping: Option<f64>,
        delay: Option<f64>,
        noise: Option<f64>,
        seed: Option<u64>,
        start: Option<Vec<f64>>,
    },
    Egm {
        listen: String,
        timeout: Option<f64>,
        delay: Option<f64>,
        stop_hold: Option<f64>,
    },
    Rtde {
        host: String,
        rtde_port: Option<u16>,
        script_port: Option<u16>,
        lookahead: Option<f64>,
        gain: Option<f64>,
        frequency: Option<f64>,
        delay: Option<f64>,
        timeout: Option<f64>,
    },
}

/// A rejected value: the key inside the `driver` table and what is wrong with it.
pub(crate) type Rejected = (&'static str, String);

impl DriverFile {
    /// Checks every value and fills in the defaults.
    pub(crate) fn resolve(&self) -> Result<DriverSpec, Rejected> {
        Ok(match self {
            DriverFile::Sim {
                bandwidth_hz,
                damping,
                delay,
                noise,
                seed,
                start,
            } => {
                let d = SimSpec::default();
                DriverSpec::Sim(SimSpec {
                    bandwidth_hz: positive("bandwidth_hz", bandwidth_hz.unwrap_or(d.bandwidth_hz))?,
                    damping: positive("damping", damping.unwrap_or(d.damping))?,
                    delay: non_negative("delay", delay.unwrap_or(d.delay))?,
                    noise: non_negative("noise", noise.unwrap_or(d.noise))?,
                    seed: seed.unwrap_or(d.seed),
                    start: start.clone(),
                })
            }
            DriverFile::Egm {
                listen,
                timeout,
                delay,
                stop_hold,
            } => {
                let addr: SocketAddr = listen.trim().parse().map_err(|e| {
                    (
                        "listen",
                        format!("`{listen}` is not a socket address such as 0.0.0.0:6511: {e}"),
                    )
                })?;
                if addr.port() == 0 {
                    return Err((
                        "listen",
                        format!("`{listen}` needs the port the controller sends to, not 0"),
                    ));
                }
                DriverSpec::Egm(EgmSpec {
                    listen: addr,
                    timeout: timeout.map(|t| positive("timeout", t)).transpose()?,
                    delay: delay.map(delay_within).transpose()?,
                    stop_hold: stop_hold.map(|t| positive("stop_hold", t)).transpose()?,
                })
            }
            DriverFile::Rtde {
                host,
                rtde_port,
                script_port,
                lookahead,
                gain,
                frequency,
                delay,
                timeout,
            } => {
                if let Err(why) = check_host(host) {
                    return Err(("host", format!("`{host}`: {why}")));
                }
                let lookahead = within(
                    "lookahead",
                    lookahead.unwrap_or(0.1),
                    RTDE_LOOKAHEAD_MIN,
                    RTDE_LOOKAHEAD_MAX,
                    "s (servoj lookahead_time)",
                )?;
                let gain = within(
                    "gain",
                    gain.unwrap_or(300.0),
                    RTDE_GAIN_MIN,
                    RTDE_GAIN_MAX,
                    "(servoj gain)",
                )?;
                let frequency = positive("frequency", frequency.unwrap_or(RTDE_FREQUENCY_MAX))?;
                if frequency > RTDE_FREQUENCY_MAX {
                    return Err((
                        "frequency",
                        format!("{frequency} Hz is above RTDE's {RTDE_FREQUENCY_MAX} Hz"),
                    ));
                }
                DriverSpec::Rtde(RtdeSpec {
                    host: host.trim().to_string(),
                    rtde_port: port("rtde_port", rtde_port.unwrap_or(30004))?,
                    script_port: port("script_port", script_port.unwrap_or(30002))?,
                    lookahead,
                    gain,
                    frequency,
                    delay: delay.map(delay_within).transpose()?,
                    timeout: timeout.map(|t| positive("timeout", t)).transpose()?,
                })
            }
        })
    }
}

/// Longest command-to-motion delay a driver may declare, s: a robot that lags more than this
/// is not one to coordinate with others.
pub const DELAY_MAX: f64 = 0.5;

fn delay_within(d: f64) -> Result<f64, Rejected> {
    within("delay", d, 0.0, DELAY_MAX, "s")
}

fn positive(key: &'static str, v: f64) -> Result<f64, Rejected> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err((key, format!("{v} must be a positive finite number")))
    }
}

fn non_negative(key: &'static str, v: f64) -> Result<f64, Rejected> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err((key, format!("{v} must be a finite number ≥ 0")))
    }
}

fn within(key: &'static str, v: f64, lo: f64, hi: f64, unit: &str) -> Result<f64, Rejected> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err((key, format!("{v} {unit} must be in [{lo}, {hi}]")))
    }
}

fn port(key: &'static str, p: u16) -> Result<u16, Rejected> {
    if p == 0 {
        Err((key, "port 0 is not a port a controller listens on".into()))
    } else {
        Ok(p)
    }
}

/// An IP address, or a DNS name: dot-separated labels of 1–63 ASCII letters, digits and `-`,
/// not starting or ending with `-`, 253 bytes at most.
fn check_host(host: &str) -> Result<(), &'static str> {
    let host = host.trim();
    if host.parse::<IpAddr>().is_ok() {
        return Ok(());
    }
    if host.is_empty() || host.len() > 253 {
        return Err("a host name has 1–253 characters");
    }
    let host = host.strip_suffix('.').unwrap_or(host);
    for label in host.split('.') {
        if label.is_empty() || label.len() > 63 {
            return Err("each dot-separated part of a host name has 1–63 characters");
        }
        if !label
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-')
        {
            return Err("not an IP address, and a host name has only letters, digits, `-` and `.`");
        }
        if label.starts_with('-') || label.ends_with('-') {
            return Err("a part of a host name does not start or end with `-`");
        }
    }
    Ok(())
}
