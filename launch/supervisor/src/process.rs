//! One supervised child process.

use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

use armada_agent::RunReport;

use crate::SupervisorError;
use crate::lines::{self, ReaderConfig, Shared};

/// How long the pipes are given to reach their end once the child has exited. The child's own
/// output is already in the pipe then; only a grandchild that inherited the pipe can hold it
/// open longer, and the supervisor does not wait for that.
const DRAIN: Duration = Duration::from_secs(1);

/// How often a waiting call looks whether the child has exited.
const POLL: Duration = Duration::from_millis(5);

/// Characters of an offending stdout line quoted in [`SupervisorError::BadReport`].
const QUOTE: usize = 200;

/// How a child's output is kept; [`Options::default`] suits an `armada agent`.
#[derive(Debug, Clone)]
pub struct Options {
    stdout_cap: usize,
    stderr_cap: usize,
    max_line: usize,
    tee_stderr: Option<String>,
}

impl Default for Options {
    /// 16 MiB of stdout lines, the last 64 KiB of stderr, lines of up to 1 MiB, stderr not
    /// forwarded.
    fn default() -> Options {
        Options {
            stdout_cap: 16 << 20,
            stderr_cap: 64 << 10,
            max_line: 1 << 20,
            tee_stderr: None,
        }
    }
}

impl Options {
    /// Keeps at most `bytes` of stdout lines (the newest; older lines are dropped).
    pub fn stdout_cap(mut self, bytes: usize) -> Options {
        self.stdout_cap = bytes;
        self
    }

    /// Keeps at most `bytes` of stderr lines (the newest).
    pub fn stderr_cap(mut self, bytes: usize) -> Options {
        self.stderr_cap = bytes;
        self
    }

    /// Keeps at most `bytes` of any one line of either pipe; the rest of the line is dropped.
    pub fn max_line(mut self, bytes: usize) -> Options {
        self.max_line = bytes.max(1);
        self
    }

    /// Also writes every stderr line of the child to this process's stderr as it arrives, after
    /// `prefix` (e.g. `"[r2] "`), so interleaved logs of many children stay readable.
    pub fn tee_stderr(mut self, prefix: impl Into<String>) -> Options {
        self.tee_stderr = Some(prefix.into());
        self
    }
}

/// A child process whose stdout and stderr are read line by line while it runs, which is
/// killed at a deadline or when dropped, and whose last JSON line is its run report.
///
/// Standard input is closed; stdout and stderr are always piped to the reader threads, whatever
/// the `Command` said. Dropping it kills (SIGKILL) and reaps the child if it still runs, so no
/// zombie and no orphan is left behind. Processes the child itself started are not followed:
/// a grandchild that kept one of the pipes open keeps its reader thread, not the caller, waiting.
#[derive(Debug)]
pub struct AgentProcess {
    name: String,
    child: Child,
    pid: u32,
    status: Option<ExitStatus>,
    stdout: Arc<Shared>,
    stderr: Arc<Shared>,
}

impl AgentProcess {
    /// Starts `cmd` as `name` with the default [`Options`].
    pub fn spawn(name: impl Into<String>, cmd: Command) -> Result<AgentProcess, SupervisorError> {
        AgentProcess::spawn_with(name, cmd, &Options::default())
    }

    /// Starts `cmd` as `name`, keeping its output as `options` say.
    pub fn spawn_with(
        name: impl Into<String>,
        mut cmd: Command,
        options: &Options,
    ) -> Result<AgentProcess, SupervisorError> {
        let name = name.into();
        let mut child = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|source| SupervisorError::Spawn {
                name: name.clone(),
                program: cmd.get_program().to_string_lossy().into_owned(),
                source,
            })?;
        let pid = child.id();
        let stdout = Shared::new(options.stdout_cap);
        let stderr = Shared::new(options.stderr_cap);
        let pipes = (child.stdout.take(), child.stderr.take());
        let process = AgentProcess {
            name,
            child,
            pid,
            status: None,
            stdout: stdout.clone(),
            stderr: stderr.clone(),
        };
        let plain = ReaderConfig {
            max_line: options.max_line,
            tee: None,
        };
        let teed = ReaderConfig {
            tee: options.tee_stderr.clone(),
            ..plain.clone()
        };
        // On an error the process is dropped, which kills and reaps the child.
        if let Some(pipe) = pipes.0 {
            process.reader("stdout", move || lines::pump(pipe, &stdout, &plain))?;
        }
        if let Some(pipe) = pipes.1 {
            process.reader("stderr", move || lines::pump(pipe, &stderr, &teed))?;
        }
        Ok(process)
    }

    /// Starts one reader thread; it ends by itself at the pipe's end (not joined).
    fn reader(
        &self,
        pipe: &'static str,
        run: impl FnOnce() + Send + 'static,
    ) -> Result<(), SupervisorError> {
        std::thread::Builder::new()
            .name(format!("{pipe}-{}", self.pid))
            .spawn(run)
            .map(drop)
            .map_err(|source| SupervisorError::Reader {
                name: self.name.clone(),
                pipe,
                source,
            })
    }

    /// The name it was started with.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Its process id (for `/proc/PID/...`; the id stays reserved until it is reaped).
    pub fn pid(&self) -> u32 {
        self.pid
    }

    /// How it exited, if it has been seen to exit (no system call; see [`Self::try_status`]).
    pub fn status(&self) -> Option<ExitStatus> {
        self.status
    }

    /// Reaps it if it has exited, without blocking: `None` while it runs.
    pub fn try_status(&mut self) -> Result<Option<ExitStatus>, SupervisorError> {
        if self.status.is_none() {
            self.status = self
                .child
                .try_wait()
                .map_err(|e| self.error("wait for it", e))?;
        }
        Ok(self.status)
    }

    /// Whether it still runs (reaping it if it has exited).
    pub fn is_running(&mut self) -> Result<bool, SupervisorError> {
        Ok(self.try_status()?.is_none())
    }

    /// Waits at most `timeout` for it to exit. Past that it is killed and reaped, and the
    /// answer is [`SupervisorError::Timeout`] ([`Self::status`] then says how it ended).
    /// Either way its output has been read to the end (or for at most a second more).
    pub fn wait_deadline(&mut self, timeout: Duration) -> Result<ExitStatus, SupervisorError> {
        self.wait(Instant::now() + timeout, timeout)
    }

    /// As [`Self::wait_deadline`], with the deadline as an instant (one deadline for a group).
    pub fn wait_until(&mut self, deadline: Instant) -> Result<ExitStatus, SupervisorError> {
        self.wait(deadline, deadline.saturating_duration_since(Instant::now()))
    }

    /// Waits until `deadline`, which is `after` from now.
    fn wait(&mut self, deadline: Instant, after: Duration) -> Result<ExitStatus, SupervisorError> {
        loop {
            if let Some(s) = self.try_status()? {
                self.drain();
                return Ok(s);
            }
            let now = Instant::now();
            if now >= deadline {
                self.kill()?;
                return Err(SupervisorError::Timeout {
                    name: self.name.clone(),
                    pid: self.pid,
                    after,
                });
            }
            std::thread::sleep(POLL.min(deadline - now));
        }
    }

    /// Kills it (SIGKILL: no chance to clean up, like a crash) and reaps it; returns how it
    /// ended (its own exit status if it had already exited).
    pub fn kill(&mut self) -> Result<ExitStatus, SupervisorError> {
        if let Some(s) = self.try_status()? {
            return Ok(s);
        }
        // A failed kill is an error only if the child still runs (a blocking wait would hang).
        if let Err(e) = self.child.kill()
            && self.try_status()?.is_none()
        {
            return Err(self.error("kill it", e));
        }
        let status = match self.status {
            Some(s) => s,
            None => self
                .child
                .wait()
                .map_err(|e| self.error("wait for it", e))?,
        };
        self.status = Some(status);
        self.drain();
        Ok(status)
    }

    fn error(&self, what: &'static str, source: std::io::Error) -> SupervisorError {
        SupervisorError::Wait {
            name: self.name.clone(),
            pid: self.pid,
            what,
            source,
        }
    }

    /// Gives both pipes up to [`DRAIN`] to reach their end.
    fn drain(&self) {
        let until = Instant::now() + DRAIN;
        drop(self.stdout.wait_until(until, |b| b.eof));
        drop(self.stderr.wait_until(until, |b| b.eof));
    }

    /// Whether both pipes have reached their end (all output has been read).
    pub fn output_complete(&self) -> bool {
        self.stdout.lock().eof && self.stderr.lock().eof
    }

    /// The stdout lines kept so far (all of them unless more than the cap was printed).
    pub fn stdout_lines(&self) -> Vec<String> {
        self.stdout.lock().lines.iter().cloned().collect()
    }

    /// The stdout lines kept so far, each followed by a newline.
    pub fn stdout(&self) -> String {
        joined(&self.stdout)
    }

    /// The stderr lines kept so far (the newest, within the cap), each followed by a newline.
    pub fn stderr(&self) -> String {
        joined(&self.stderr)
    }

    /// How many stdout lines have been read so far (including any dropped past the cap).
    pub fn stdout_line_count(&self) -> usize {
        self.stdout.lock().total()
    }

    /// Waits at most `timeout` for a stdout line that satisfies `pred` (one already read
    /// counts); `None` if none came by then or stdout ended without one.
    pub fn wait_for_line(
        &self,
        timeout: Duration,
        mut pred: impl FnMut(&str) -> bool,
    ) -> Option<String> {
        let mut seen = 0;
        let mut found = None;
        drop(self.stdout.wait_until(Instant::now() + timeout, |b| {
            let first = seen.max(b.dropped) - b.dropped;
            found = b.lines.iter().skip(first).find(|l| pred(l)).cloned();
            seen = b.total();
            found.is_some() || b.eof
        }));
        found
    }

    /// Its run report: the last stdout line that is a JSON object (`{...}`), parsed as an
    /// [`armada_agent::RunReport`]. Call it after the process has exited (e.g. after
    /// [`Self::wait_deadline`]); while it runs, only the lines read so far are looked at.
    pub fn report(&self) -> Result<RunReport, SupervisorError> {
        let b = self.stdout.lock();
        let Some((i, text)) = b
            .lines
            .iter()
            .enumerate()
            .rev()
            .find(|(_, l)| l.trim_start().starts_with('{'))
        else {
            return Err(SupervisorError::NoReport {
                name: self.name.clone(),
                lines: b.total(),
            });
        };
        serde_json::from_str(text).map_err(|source| SupervisorError::BadReport {
            name: self.name.clone(),
            line: b.dropped + i + 1,
            text: text.chars().take(QUOTE).collect(),
            source,
        })
    }
}

fn joined(shared: &Shared) -> String {
    let b = shared.lock();
    let mut s = String::with_capacity(b.lines.iter().map(|l| l.len() + 1).sum());
    for l in &b.lines {
        s.push_str(l);
        s.push('\n');
    }
    s
}

impl Drop for AgentProcess {
    fn drop(&mut self) {
        // Reaps it (at once after SIGKILL); the reader threads end with the pipes. A child
        // that cannot be killed is left rather than waited for without bound.
        if self.status.is_none()
            && matches!(self.child.try_wait(), Ok(None))
            && self.child.kill().is_ok()
        {
            let _ = self.child.wait();
        }
    }
}
