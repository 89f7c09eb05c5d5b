//! Helpers for armada's multi-process end-to-end tests.
//!
//! The tests in `tests/tests/` run the real `armada` binary as separate processes, the way a user
//! does, and read what it prints or writes. This library finds that binary and runs it with a
//! bounded wall-clock time so that a hung process can never hang CI.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

pub mod netns;

/// What one bounded run of the `armada` binary produced.
#[derive(Debug)]
pub struct Output {
    /// The exit status, or `None` if the process was killed at the deadline.
    pub status: Option<ExitStatus>,
    /// Everything written to standard output, as UTF-8 (lossy).
    pub stdout: String,
    /// Everything written to standard error, as UTF-8 (lossy).
    pub stderr: String,
}

impl Output {
    /// The exit code, or `None` if the process was killed or ended by a signal.
    pub fn code(&self) -> Option<i32> {
        self.status.and_then(|s| s.code())
    }
}

/// The workspace root (the directory holding the top-level `Cargo.toml`).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."))
}

/// Path of the `armada` binary, brought up to date on first use.
///
/// `ARMADA_BIN` overrides it. Otherwise it is `target/<profile>/armada` next to the running test
/// executable, rebuilt once per test process with the cargo that runs the tests (a no-op when it
/// is current): `cargo test` builds other packages' binaries only for their own tests, so a
/// binary left from an earlier build could otherwise be stale.
pub fn armada_bin() -> PathBuf {
    static BUILT: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    BUILT
        .get_or_init(|| {
            if let Some(p) = std::env::var_os("ARMADA_BIN") {
                return PathBuf::from(p);
            }
            let exe = std::env::current_exe().unwrap_or_default();
            // target/<profile>/deps/<test-binary> → target/<profile>/armada
            let profile_dir = exe
                .parent()
                .and_then(Path::parent)
                .map(Path::to_path_buf)
                .unwrap_or_default();
            let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
            let release = profile_dir.file_name().is_some_and(|n| n == "release");
            let mut cmd = Command::new(cargo);
            cmd.args(["build", "--quiet", "-p", "armada-launch", "--bin", "armada"])
                .current_dir(workspace_root());
            if release {
                cmd.arg("--release");
            }
            if let Some(target) = profile_dir.parent() {
                cmd.env("CARGO_TARGET_DIR", target);
            }
            let _ = cmd.status();
            profile_dir.join(format!("armada{}", std::env::consts::EXE_SUFFIX))
        })
        .clone()
}

/// Runs `armada ARGS...` from the workspace root, killing it after `timeout`.
///
/// Standard input is closed. Output is read after the process ends, so keep it small (the
/// commands tested here print at most a few kilobytes; larger results go to files).
pub fn run_armada(args: &[&str], timeout: Duration) -> std::io::Result<Output> {
    let mut cmd = Command::new(armada_bin());
    cmd.args(args);
    run_bounded(cmd, timeout)
}

/// Runs `armada ARGS...` inside the network namespace `ns` (`ip netns exec NS armada ARGS...`,
/// needs root), from the workspace root, killing it after `timeout`; otherwise as [`run_armada`].
pub fn run_armada_in(ns: &str, args: &[&str], timeout: Duration) -> std::io::Result<Output> {
    let mut cmd = Command::new("ip");
    cmd.args(["netns", "exec", ns]).arg(armada_bin()).args(args);
    run_bounded(cmd, timeout)
}

fn run_bounded(mut cmd: Command, timeout: Duration) -> std::io::Result<Output> {
    let mut child = cmd
        .current_dir(workspace_root())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()?;
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait()? {
            break Some(status);
        }
        if start.elapsed() > timeout {
            child.kill()?;
            child.wait()?;
            break None;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let mut stdout = Vec::new();
    let mut stderr = Vec::new();
    if let Some(mut out) = child.stdout.take() {
        out.read_to_end(&mut stdout)?;
    }
    if let Some(mut err) = child.stderr.take() {
        err.read_to_end(&mut stderr)?;
    }
    Ok(Output {
        status,
        stdout: String::from_utf8_lossy(&stdout).into_owned(),
        stderr: String::from_utf8_lossy(&stderr).into_owned(),
    })
}

/// An `armada` child process that is killed when dropped (tests never leave processes behind).
#[derive(Debug)]
pub struct Process {
    /// The child.
    pub child: std::process::Child,
    /// A name for messages.
    pub name: String,
}

impl Process {
    /// Starts `armada ARGS...` from the workspace root; stdout is piped, stderr inherited.
    pub fn spawn(name: &str, args: &[&str]) -> std::io::Result<Process> {
        let mut cmd = Command::new(armada_bin());
        cmd.args(args);
        Process::start(name, cmd)
    }

    /// Starts `armada ARGS...` inside the network namespace `ns` (`ip netns exec NS armada
    /// ARGS...`, needs root); otherwise as [`Process::spawn`]. `ip netns exec` replaces itself
    /// with `armada`, so [`Process::kill`] kills the agent itself.
    pub fn spawn_in(ns: &str, name: &str, args: &[&str]) -> std::io::Result<Process> {
        let mut cmd = Command::new("ip");
        cmd.args(["netns", "exec", ns]).arg(armada_bin()).args(args);
        Process::start(name, cmd)
    }

    fn start(name: &str, mut cmd: Command) -> std::io::Result<Process> {
        if std::env::var_os("ARMADA_LOG").is_none() {
            // Faults are the point of many tests: keep their logs to errors.
            cmd.env("ARMADA_LOG", "error");
        }
        let child = cmd
            .current_dir(workspace_root())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()?;
        Ok(Process {
            child,
            name: name.to_string(),
        })
    }

    /// Starts `armada agent` for `arm` of `cell`, connected to `endpoint`, plus `extra` flags.
    pub fn agent(
        cell: &str,
        arm: &str,
        endpoint: &str,
        extra: &[&str],
    ) -> std::io::Result<Process> {
        let mut args = vec![
            "agent",
            "--cell",
            cell,
            "--arm",
            arm,
            "--connect",
            endpoint,
            "--linger",
            "5",
            "--start-timeout",
            "40",
        ];
        args.extend_from_slice(extra);
        Process::spawn(arm, &args)
    }

    /// Kills it with SIGKILL (no chance to clean up, like a crash).
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    /// Waits for it to exit, at most `timeout`; kills it past that. Returns the exit code and
    /// what it printed on stdout.
    pub fn finish(mut self, timeout: Duration) -> (Option<i32>, String) {
        let start = Instant::now();
        let code = loop {
            match self.child.try_wait() {
                Ok(Some(s)) => break s.code(),
                Ok(None) if start.elapsed() < timeout => {
                    std::thread::sleep(Duration::from_millis(10))
                }
                _ => {
                    self.kill();
                    break None;
                }
            }
        };
        let mut out = String::new();
        if let Some(mut o) = self.child.stdout.take() {
            let _ = o.read_to_string(&mut out);
        }
        (code, out)
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// One multi-process scenario at a time: on two cores, several groups of 200 Hz agents in a
/// debug build would starve each other into (correctly detected) stale-data faults.
pub fn serial() -> std::sync::MutexGuard<'static, ()> {
    static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());
    SERIAL.lock().unwrap_or_else(|p| p.into_inner())
}
