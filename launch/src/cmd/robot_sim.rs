//! `armada robot-sim`: the controller side of a robot protocol, with the simulated servo's
//! dynamics behind it — what tests and users without a robot run against a cell's driver.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use armada_agent::drivers::egm::{EgmEmulator, EgmEmulatorConfig};
use armada_agent::drivers::rtde::proto::ControllerVersion;
use armada_agent::drivers::rtde::{RtdeEmulator, RtdeEmulatorConfig};

use super::parse;
use crate::cli::{RobotSimArgs, RobotSimKind};
use crate::exit::input;

/// Runs one emulated controller until its time is up or Ctrl-C; prints a JSON line when it
/// listens and one with its counts at the end.
pub fn run(args: &RobotSimArgs) -> anyhow::Result<()> {
    match &args.kind {
        RobotSimKind::Egm(a) => egm(a),
        RobotSimKind::Rtde(a) => rtde(a),
    }
}

fn egm(a: &crate::cli::EgmSimArgs) -> anyhow::Result<()> {
    let sensor: SocketAddr = a.sensor.parse().map_err(|e| {
        input(format!(
            "--sensor {}: not an address (host:port): {e}",
            a.sensor
        ))
    })?;
    let chain = armada_kinematics::Chain::from_urdf_file(&a.urdf, None, None)
        .map_err(|e| input(format!("{}: {e}", a.urdf.display())))?;
    let joints = parse::numbers(&a.joints, "--joints")?;
    if joints.len() != chain.dof() {
        return Err(input(format!(
            "--joints: {} values for a {}-joint arm ({})",
            joints.len(),
            chain.dof(),
            a.urdf.display()
        )));
    }
    let check = |v: f64, flag: &str, lo: f64, hi: f64| -> anyhow::Result<f64> {
        if v.is_finite() && (lo..=hi).contains(&v) {
            Ok(v)
        } else {
            Err(input(format!("{flag}: {v} is outside [{lo}, {hi}]")))
        }
    };
    let mut cfg = EgmEmulatorConfig::new(sensor, &joints);
    cfg.cycle = check(a.cycle, "--cycle", 0.001, 0.1)?;
    cfg.loss = check(a.loss, "--loss", 0.0, 1.0)?;
    cfg.jitter = check(a.jitter, "--jitter", 0.0, 0.1)?;
    cfg.servo.delay = check(a.delay, "--delay", 0.0, 1.0)?;
    cfg.comm_timeout = check(a.comm_timeout, "--comm-timeout", 0.001, 3600.0)?;
    cfg.max_duration = check(a.seconds, "--seconds", 0.0, 86_400.0)?;
    cfg.silent_from = a.silent_from;
    cfg.motors_off_at = a.motors_off_at;
    cfg.garbage = check(a.garbage, "--garbage", 0.0, 1.0)?;
    cfg.seed = a.seed;
    let emu = EgmEmulator::start(cfg).context("starting the EGM emulator")?;
    println!(
        "{}",
        serde_json::json!({ "egm_emulator": emu.local_addr().to_string(), "sensor": sensor.to_string() })
    );
    let interrupted = super::launch::ctrl_c_flag();
    let end = Instant::now() + Duration::from_secs_f64(a.seconds);
    let (mut silent_told, mut motors_told) = (false, false);
    while Instant::now() < end && !interrupted.load(std::sync::atomic::Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(20));
        // The injected faults, when they happen (tests time the group's reaction from them).
        if let Some(at) = emu.silent_since().filter(|_| !silent_told) {
            silent_told = true;
            println!("{}", serde_json::json!({ "silent_since_unix_nanos": at }));
        }
        if let Some(at) = emu.motors_off_since().filter(|_| !motors_told) {
            motors_told = true;
            println!(
                "{}",
                serde_json::json!({ "motors_off_since_unix_nanos": at })
            );
        }
    }
    let summary = serde_json::json!({
        "robot_messages": emu.robot_messages(),
        "corrections": emu.corrections(),
        "bad_corrections": emu.bad_corrections(),
        "garbage_sent": emu.garbage_sent(),
        "joints": emu.state().positions,
    });
    emu.stop();
    println!("{summary}");
    Ok(())
}

/// Checks that `v` is finite and in `[lo, hi]`, naming `flag` otherwise.
fn check(v: f64, flag: &str, lo: f64, hi: f64) -> anyhow::Result<f64> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(input(format!("{flag}: {v} is outside [{lo}, {hi}]")))
    }
}

/// `5.11.0` or `5.11.0.108249` as a controller version.
fn controller_version(text: &str) -> anyhow::Result<ControllerVersion> {
    let parts: Vec<&str> = text.trim().split('.').collect();
    let nums: Option<Vec<u32>> = parts.iter().map(|p| p.parse().ok()).collect();
    match nums.as_deref() {
        Some([major, minor, bugfix]) | Some([major, minor, bugfix, _]) if *major >= 1 => {
            Ok(ControllerVersion {
                major: *major,
                minor: *minor,
                bugfix: *bugfix,
                build: nums.as_ref().and_then(|n| n.get(3)).copied().unwrap_or(0),
            })
        }
        _ => Err(input(format!(
            "--controller-version {text}: not a version such as 5.11.0 (e-Series) or 3.15.7 (CB3)"
        ))),
    }
}

fn rtde(a: &crate::cli::RtdeSimArgs) -> anyhow::Result<()> {
    let ip: std::net::IpAddr = a.listen.trim().parse().map_err(|e| {
        input(format!(
            "--listen {}: not an IP address such as 127.0.0.57: {e}",
            a.listen
        ))
    })?;
    let chain = armada_kinematics::Chain::from_urdf_file(&a.urdf, None, None)
        .map_err(|e| input(format!("{}: {e}", a.urdf.display())))?;
    let joints = parse::numbers(&a.joints, "--joints")?;
    if joints.len() != chain.dof() || joints.len() != armada_agent::drivers::rtde::DOF {
        return Err(input(format!(
            "--joints: {} values for a {}-joint arm ({}); a UR arm has 6",
            joints.len(),
            chain.dof(),
            a.urdf.display()
        )));
    }
    let version = controller_version(&a.controller_version)?;
    let mut cfg = RtdeEmulatorConfig::new(&joints);
    cfg.listen_ip = ip;
    cfg.rtde_port = a.rtde_port;
    cfg.script_port = a.script_port;
    cfg.frequency = check(a.frequency, "--frequency", 1.0, version.max_frequency())?;
    cfg.version = version;
    cfg.jitter = check(a.jitter, "--jitter", 0.0, 0.1)?;
    cfg.extra_delay = check(a.delay, "--delay", 0.0, 1.0)?;
    cfg.max_duration = check(a.seconds, "--seconds", 0.0, 86_400.0)?;
    if let Some(t) = a.silent_from {
        cfg.silent_from = Some(check(t, "--silent-from", 0.0, 86_400.0)?);
    }
    if let Some(t) = a.protective_stop_at {
        cfg.protective_stop_at = Some(check(t, "--protective-stop-at", 0.0, 86_400.0)?);
    }
    cfg.seed = a.seed;
    cfg.servo.seed = a.seed;
    let emu = RtdeEmulator::start(cfg).context("starting the RTDE emulator")?;
    println!(
        "{}",
        serde_json::json!({
            "rtde_emulator": emu.rtde_addr().to_string(),
            "script": emu.script_addr().to_string(),
            "controller_version": version.to_string(),
        })
    );
    let interrupted = super::launch::ctrl_c_flag();
    let end = Instant::now() + Duration::from_secs_f64(a.seconds);
    let mut stop_told = false;
    while Instant::now() < end && !interrupted.load(std::sync::atomic::Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(20));
        // The injected fault, when it happens (tests time the group's reaction from it).
        if let Some(at) = emu.protective_stop_since().filter(|_| !stop_told) {
            stop_told = true;
            println!(
                "{}",
                serde_json::json!({ "protective_stop_since_unix_nanos": at })
            );
        }
    }
    let summary = serde_json::json!({
        "clients": emu.clients(),
        "data_packages": emu.data_packages(),
        "input_packages": emu.input_packages(),
        "bad_packets": emu.bad_packets(),
        "programs_run": emu.programs_run(),
        "programs_ignored": emu.programs_ignored(),
        "watchdog_stops": emu.watchdog_stops(),
        "safety_mode": emu.safety_mode(),
        "joints": emu.state().map(|s| s.positions),
    });
    emu.stop();
    println!("{summary}");
    Ok(())
}
