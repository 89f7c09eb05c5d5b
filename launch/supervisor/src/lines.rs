//! The lines read from one pipe of a child, and the thread that reads them.
//!
//! A reader thread drains its pipe as fast as the child writes, so the child never blocks on a
//! full pipe (64 KiB on Linux) however much it prints. What it reads is kept as lines in a
//! buffer bounded in bytes: past the bound the oldest lines are dropped (the newest — a run
//! report, an error message — are the ones callers want).

use std::collections::VecDeque;
use std::io::{Read, Write as _};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::Instant;

/// Lines kept from one pipe.
#[derive(Debug, Default)]
pub(crate) struct Buffer {
    /// The kept lines, oldest first, without their newline.
    pub lines: VecDeque<String>,
    /// Bytes held by `lines`, counting a newline after each.
    bytes: usize,
    /// Lines dropped from the front to stay within the bound.
    pub dropped: usize,
    /// The pipe reached its end (the child and everything sharing the pipe closed it).
    pub eof: bool,
}

impl Buffer {
    /// How many lines were read in all (kept and dropped).
    pub fn total(&self) -> usize {
        self.dropped + self.lines.len()
    }
}

/// A [`Buffer`] shared between its reader thread and the process handle.
#[derive(Debug)]
pub(crate) struct Shared {
    buffer: Mutex<Buffer>,
    changed: Condvar,
    /// Bytes of lines kept at most, counting a newline after each.
    cap: usize,
}

impl Shared {
    pub fn new(cap: usize) -> Arc<Shared> {
        Arc::new(Shared {
            buffer: Mutex::new(Buffer::default()),
            changed: Condvar::new(),
            cap,
        })
    }

    /// The buffer, locked (a reader that panicked leaves it usable).
    pub fn lock(&self) -> MutexGuard<'_, Buffer> {
        self.buffer.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn push(&self, new: Vec<String>, eof: bool) {
        let mut b = self.lock();
        for line in new {
            b.bytes += line.len() + 1;
            b.lines.push_back(line);
        }
        while b.bytes > self.cap
            && let Some(old) = b.lines.pop_front()
        {
            b.bytes -= old.len() + 1;
            b.dropped += 1;
        }
        b.eof |= eof;
        drop(b);
        self.changed.notify_all();
    }

    /// Waits until `done` holds for the buffer or `deadline` passes; returns the buffer either
    /// way, locked.
    pub fn wait_until(
        &self,
        deadline: Instant,
        mut done: impl FnMut(&Buffer) -> bool,
    ) -> MutexGuard<'_, Buffer> {
        let mut b = self.lock();
        loop {
            if done(&b) {
                return b;
            }
            let now = Instant::now();
            if now >= deadline {
                return b;
            }
            b = match self.changed.wait_timeout(b, deadline - now) {
                Ok((g, _)) => g,
                Err(p) => p.into_inner().0,
            };
        }
    }
}

/// How a reader thread treats what it reads.
#[derive(Debug, Clone)]
pub(crate) struct ReaderConfig {
    /// Bytes kept of one line; the rest of a longer line is discarded.
    pub max_line: usize,
    /// Each line is also written to this process's stderr after this prefix.
    pub tee: Option<String>,
}

/// Reads `pipe` to its end into `shared`, line by line (bytes that are not UTF-8 are replaced).
pub(crate) fn pump(mut pipe: impl Read, shared: &Shared, cfg: &ReaderConfig) {
    let mut chunk = vec![0u8; 16 * 1024];
    let mut partial: Vec<u8> = Vec::new();
    loop {
        let n = match pipe.read(&mut chunk) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            // A read error on a pipe means it is gone: treat it as its end.
            Err(_) => break,
        };
        let mut complete = Vec::new();
        let mut rest = &chunk[..n];
        while let Some(i) = rest.iter().position(|b| *b == b'\n') {
            append(&mut partial, &rest[..i], cfg.max_line);
            complete.push(finish(&mut partial));
            rest = &rest[i + 1..];
        }
        append(&mut partial, rest, cfg.max_line);
        tee(cfg, &complete);
        shared.push(complete, false);
    }
    let last: Vec<String> = if partial.is_empty() {
        Vec::new()
    } else {
        vec![finish(&mut partial)]
    };
    tee(cfg, &last);
    shared.push(last, true);
}

fn append(partial: &mut Vec<u8>, bytes: &[u8], max_line: usize) {
    let room = max_line.saturating_sub(partial.len());
    partial.extend_from_slice(&bytes[..bytes.len().min(room)]);
}

fn finish(partial: &mut Vec<u8>) -> String {
    let line = String::from_utf8_lossy(partial).into_owned();
    partial.clear();
    line
}

fn tee(cfg: &ReaderConfig, lines: &[String]) {
    let Some(prefix) = &cfg.tee else {
        return;
    };
    if lines.is_empty() {
        return;
    }
    let mut text = String::new();
    for l in lines {
        text.push_str(prefix);
        text.push_str(l);
        text.push('\n');
    }
    // Straight to file descriptor 2 (as an inherited stderr would be); a closed stderr is not
    // the child's problem.
    let _ = std::io::stderr().lock().write_all(text.as_bytes());
}
