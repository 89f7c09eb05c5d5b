//! Per-sample timing records for benchmarks (`armada bench`): when the master published each
//! planned sample, when a slave received it, which sample each control period used.
//!
//! Every time is wall-clock Unix nanoseconds (the same clock on every process of one host).
//! Records fill a preallocated chunk; a full chunk goes to a writer thread, which appends it to
//! the file as CSV in small batches with pauses between them and hands the emptied chunk back. The control loop never allocates or writes,
//! and the log's memory is a few chunks however long the run (soak runs measure the agent, not
//! its records):
//!
//! ```text
//! kind,a,b,c
//! pub,<stamp>,<publish time>,
//! recv,<stamp>,<callback time>,<control-loop time>
//! use,<period time>,<stamp used>,<phase used (s)>
//! ```
//!
//! Within each kind the records are in the order they happened; kinds interleave.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

use crate::error::AgentError;

/// Records per chunk (~0.5 MiB): 16 s of one kind at 1 kHz.
pub const CHUNK: usize = 1 << 14;

/// Chunks in the log: one filling, the others with the writer or waiting for it.
const CHUNKS: usize = 4;

/// Records the writer formats between two pauses (~0.1 ms of work).
const BATCH: usize = 256;

/// The writer's pause after each batch: a chunk drains in ~70 ms, it fills in seconds.
const BATCH_PAUSE: std::time::Duration = std::time::Duration::from_millis(1);

#[derive(Debug, Clone, Copy, Default)]
enum Record {
    #[default]
    None,
    Published(u64, u64),
    Received(u64, u64, u64),
    Used(u64, u64, f64),
}

/// The timing records of one agent, streamed to their file.
#[derive(Debug)]
pub struct TimingLog {
    path: PathBuf,
    chunk: Vec<Record>,
    full: Option<SyncSender<Vec<Record>>>,
    empty: Receiver<Vec<Record>>,
    writer: Option<JoinHandle<std::io::Result<()>>>,
    dropped: u64,
}

impl TimingLog {
    /// A log written to `path` (created now, so a path that cannot be written fails before
    /// the run).
    pub fn new(path: impl Into<PathBuf>) -> Result<TimingLog, AgentError> {
        let path = path.into();
        let io = |e: std::io::Error| AgentError::Io {
            path: path.display().to_string(),
            detail: e.to_string(),
        };
        let file = std::fs::File::create(&path).map_err(io)?;
        let (full, chunks) = sync_channel::<Vec<Record>>(CHUNKS);
        let (back, empty) = sync_channel::<Vec<Record>>(CHUNKS);
        for _ in 1..CHUNKS {
            // Cannot fail: the channel has room for every chunk and its receiver is here.
            let _ = back.send(resident(CHUNK));
        }
        let writer = std::thread::Builder::new()
            .name("timing-log".into())
            .spawn(move || write_chunks(file, &chunks, &back))
            .map_err(io)?;
        Ok(TimingLog {
            path,
            chunk: resident(CHUNK),
            full: Some(full),
            empty,
            writer: Some(writer),
            dropped: 0,
        })
    }

    fn push(&mut self, r: Record) {
        if self.chunk.len() == self.chunk.capacity() {
            // Hand the full chunk over for an emptied one; with none back yet (the writer is
            // two chunks behind) the record is counted, not kept: nothing allocates here.
            let Ok(fresh) = self.empty.try_recv() else {
                self.dropped += 1;
                return;
            };
            let done = std::mem::replace(&mut self.chunk, fresh);
            if let Some(full) = &self.full
                && full.try_send(done).is_err()
            {
                self.dropped += CHUNK as u64;
            }
        }
        self.chunk.push(r);
    }

    /// The master published the sample for execution time `stamp` at `at`.
    pub fn published(&mut self, stamp: u64, at: u64) {
        self.push(Record::Published(stamp, at));
    }

    /// A slave's subscriber callback got the sample for `stamp` at `callback`; its control
    /// loop took it at `handled`.
    pub fn received(&mut self, stamp: u64, callback: u64, handled: u64) {
        self.push(Record::Received(stamp, callback, handled));
    }

    /// The control period at `period` commanded the leader sample stamped `stamp` (phase
    /// `phase` s); with preview and stamped execution `stamp == period`.
    pub fn used(&mut self, period: u64, stamp: u64, phase: f64) {
        self.push(Record::Used(period, stamp, phase));
    }

    /// Records that were counted but not kept (the writer fell behind).
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Writes what is left and closes the file.
    pub fn finish(mut self) -> Result<(), AgentError> {
        let io = |e: std::io::Error| AgentError::Io {
            path: self.path.display().to_string(),
            detail: e.to_string(),
        };
        if let Some(full) = self.full.take() {
            let last = std::mem::take(&mut self.chunk);
            // The writer only stops early on an error, which its join reports.
            let _ = full.send(last);
        }
        match self.writer.take().map(JoinHandle::join) {
            Some(Ok(result)) => result.map_err(io),
            Some(Err(_)) => Err(io(std::io::Error::other("the timing writer panicked"))),
            None => Ok(()),
        }
    }
}

/// The writer thread: appends every chunk it gets and hands it back empty.
fn write_chunks(
    file: std::fs::File,
    chunks: &Receiver<Vec<Record>>,
    back: &SyncSender<Vec<Record>>,
) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(file);
    writeln!(w, "kind,a,b,c")?;
    while let Ok(mut chunk) = chunks.recv() {
        for batch in chunk.chunks(BATCH) {
            for r in batch {
                match r {
                    Record::Published(s, at) => writeln!(w, "pub,{s},{at},")?,
                    Record::Received(s, cb, h) => writeln!(w, "recv,{s},{cb},{h}")?,
                    Record::Used(p, s, ph) => writeln!(w, "use,{p},{s},{ph}")?,
                    Record::None => {}
                }
            }
            // This thread inherits the agent's real-time priority (`chrt -f`): writing a whole
            // chunk at once would hold a core for milliseconds, and with every agent of a
            // bench filling its chunk in the same second, stall them all. A pause after each
            // small batch lets the control loops run.
            std::thread::sleep(BATCH_PAUSE);
        }
        chunk.clear();
        // The log may be gone (its last chunk needs no return).
        let _ = back.try_send(chunk);
    }
    w.flush()
}

/// An empty vector whose storage is already touched: no page faults on the control path.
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

/// Reads a file written by a [`TimingLog`]; errors name the file and line.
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
        let mut log = TimingLog::new(&path).unwrap();
        log.published(10, 3);
        log.received(10, 5, 6);
        log.used(10, 10, 0.25);
        log.finish().unwrap();
        let r = read(&path).unwrap();
        assert_eq!(r.published, vec![(10, 3)]);
        assert_eq!(r.received, vec![(10, 5, 6)]);
        assert_eq!(r.used, vec![(10, 10, 0.25)]);
        // Many chunks: every record arrives, in order, none dropped.
        let mut log = TimingLog::new(&path).unwrap();
        let n = 5 * CHUNK as u64 + 17;
        for i in 0..n {
            log.used(i, i + 1, 0.5);
            if i % CHUNK as u64 == 0 {
                // As a control loop would (one record per period): the writer gets time to
                // drain a chunk before the next one fills.
                std::thread::sleep(std::time::Duration::from_millis(200));
            }
        }
        assert_eq!(log.dropped(), 0);
        log.finish().unwrap();
        let r = read(&path).unwrap();
        assert_eq!(r.used.len() as u64, n);
        assert!(r.used.iter().enumerate().all(|(i, u)| u.0 == i as u64));
        std::fs::write(&path, "kind,a,b,c\nrecv,1,x,3\n").unwrap();
        let e = read(&path).unwrap_err().to_string();
        assert!(e.contains("t.csv:2"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
