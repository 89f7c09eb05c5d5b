//! Per-sample timing records for benchmarks (`armada bench`): when the master published each
//! planned sample, when a slave received it, which sample each control period used.
//!
//! Every time is wall-clock Unix nanoseconds (the same clock on every process of one host).
//! Records are kept in memory, preallocated, and written once at exit as CSV:
//!
//! ```text
//! kind,a,b,c
//! pub,<stamp>,<publish time>,
//! recv,<stamp>,<callback time>,<control-loop time>
//! use,<period time>,<stamp used>,<phase used (s)>
//! ```

use std::io::Write as _;
use std::path::{Path, PathBuf};

use crate::error::AgentError;

/// Most records of each kind kept (a 10-minute run at 1 kHz); further ones are counted only.
pub const MAX_RECORDS: usize = 700_000;

/// The timing records of one agent.
#[derive(Debug)]
pub struct TimingLog {
    path: PathBuf,
    published: Vec<(u64, u64)>,
    received: Vec<(u64, u64, u64)>,
    used: Vec<(u64, u64, f64)>,
    dropped: u64,
}

impl TimingLog {
    /// An empty log to be written to `path`, with room for `capacity` records of each kind
    /// the agent writes: publish records for the master, receive and use records for a slave.
    pub fn new(path: impl Into<PathBuf>, capacity: usize, master: bool) -> TimingLog {
        let capacity = capacity.min(MAX_RECORDS);
        let (mine, theirs) = if master { (capacity, 0) } else { (0, capacity) };
        TimingLog {
            path: path.into(),
            published: resident(mine),
            received: resident(theirs),
            used: resident(theirs),
            dropped: 0,
        }
    }

    /// The master published the sample for execution time `stamp` at `at`.
    pub fn published(&mut self, stamp: u64, at: u64) {
        if self.published.len() < MAX_RECORDS {
            self.published.push((stamp, at));
        } else {
            self.dropped += 1;
        }
    }

    /// A slave's subscriber callback got the sample for `stamp` at `callback`; its control
    /// loop took it at `handled`.
    pub fn received(&mut self, stamp: u64, callback: u64, handled: u64) {
        if self.received.len() < MAX_RECORDS {
            self.received.push((stamp, callback, handled));
        } else {
            self.dropped += 1;
        }
    }

    /// The control period at `period` commanded the leader sample stamped `stamp` (phase
    /// `phase` s); with preview and stamped execution `stamp == period`.
    pub fn used(&mut self, period: u64, stamp: u64, phase: f64) {
        if self.used.len() < MAX_RECORDS {
            self.used.push((period, stamp, phase));
        } else {
            self.dropped += 1;
        }
    }

    /// Records beyond [`MAX_RECORDS`] that were counted but not kept.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Writes the CSV file.
    pub fn write(&self) -> Result<(), AgentError> {
        let io = |e: std::io::Error| AgentError::Io {
            path: self.path.display().to_string(),
            detail: e.to_string(),
        };
        let file = std::fs::File::create(&self.path).map_err(io)?;
        let mut w = std::io::BufWriter::new(file);
        writeln!(w, "kind,a,b,c").map_err(io)?;
        for (s, at) in &self.published {
            writeln!(w, "pub,{s},{at},").map_err(io)?;
        }
        for (s, cb, h) in &self.received {
            writeln!(w, "recv,{s},{cb},{h}").map_err(io)?;
        }
        for (p, s, ph) in &self.used {
            writeln!(w, "use,{p},{s},{ph}").map_err(io)?;
        }
        w.flush().map_err(io)
    }
}

/// An empty vector whose storage is already touched: no page faults on the control path, and
/// a process's resident memory does not grow as the log fills (soak runs measure the agent).
fn resident<T: Default + Clone>(capacity: usize) -> Vec<T> {
    // Written element by element (`vec![0; n]` would map zero pages without touching them).
    let mut v = Vec::with_capacity(capacity);
    v.resize(capacity, T::default());
    v.clear();
    v
}

/// Records read back from a timing file.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct TimingRecords {
    /// (stamp, publish time).
    pub published: Vec<(u64, u64)>,
    /// (stamp, callback time, control-loop time).
    pub received: Vec<(u64, u64, u64)>,
    /// (period time, stamp used, phase used).
    pub used: Vec<(u64, u64, f64)>,
}

/// Reads a file written by [`TimingLog::write`]; errors name the file and line.
pub fn read(path: &Path) -> Result<TimingRecords, AgentError> {
    let bad = |line: usize, detail: String| AgentError::Io {
        path: format!("{}:{line}", path.display()),
        detail,
    };
    let text = std::fs::read_to_string(path).map_err(|e| bad(0, e.to_string()))?;
    let mut r = TimingRecords::default();
    for (i, line) in text.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let int = |k: usize| -> Result<u64, AgentError> {
            f.get(k)
                .and_then(|v| v.parse().ok())
                .ok_or_else(|| bad(i + 1, format!("field {k} of `{line}` is not an integer")))
        };
        match f.first() {
            Some(&"pub") => r.published.push((int(1)?, int(2)?)),
            Some(&"recv") => r.received.push((int(1)?, int(2)?, int(3)?)),
            Some(&"use") => {
                let phase = f
                    .get(3)
                    .and_then(|v| v.parse().ok())
                    .ok_or_else(|| bad(i + 1, format!("phase of `{line}` is not a number")))?;
                r.used.push((int(1)?, int(2)?, phase));
            }
            _ => return Err(bad(i + 1, format!("unknown record `{line}`"))),
        }
    }
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip() {
        let dir = std::env::temp_dir().join(format!("armada-timing-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.csv");
        let mut log = TimingLog::new(&path, 4, false);
        log.published(10, 3);
        log.received(10, 5, 6);
        log.used(10, 10, 0.25);
        log.write().unwrap();
        let r = read(&path).unwrap();
        assert_eq!(r.published, vec![(10, 3)]);
        assert_eq!(r.received, vec![(10, 5, 6)]);
        assert_eq!(r.used, vec![(10, 10, 0.25)]);
        std::fs::write(&path, "kind,a,b,c\nrecv,1,x,3\n").unwrap();
        let e = read(&path).unwrap_err().to_string();
        assert!(e.contains("t.csv:2"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
