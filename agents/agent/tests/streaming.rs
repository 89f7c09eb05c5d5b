//! A streaming monitor hands every message to its inbox once, retains none, and counts what a
//! full inbox drops.

use std::time::{Duration, Instant};

use armada_agent::Monitor;
use armada_protocol::{Command, Message};

#[test]
fn a_streaming_monitor_retains_nothing_and_counts_drops() {
    let (monitor, inbox) = Monitor::hub_streaming("stream-test", None, 4).unwrap();
    // The monitor hears its own commands (its subscriber covers the whole cell).
    for _ in 0..10 {
        monitor.send(Command::Resume).unwrap();
    }
    let start = Instant::now();
    while inbox.dropped() < 6 && start.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut got = Vec::new();
    while let Ok(r) = inbox.try_recv() {
        got.push(r);
    }
    assert_eq!(got.len(), 4, "the inbox holds its capacity");
    assert_eq!(inbox.dropped(), 6, "the rest are counted as dropped");
    assert!(
        got.iter().all(
            |r| matches!(&r.message, Message::GroupCommand(g) if g.command == Command::Resume)
        )
    );
    // Sequence numbers 1..=4: the first four, in order.
    let seqs: Vec<u64> = got
        .iter()
        .filter_map(|r| match &r.message {
            Message::GroupCommand(g) => Some(g.seq),
            _ => None,
        })
        .collect();
    assert_eq!(seqs, vec![1, 2, 3, 4]);
    assert!(
        monitor.with_log(|l| l.messages.is_empty()),
        "nothing retained"
    );
    // Drained, it takes more again.
    monitor.send(Command::Resume).unwrap();
    let next = inbox.recv_timeout(Duration::from_secs(10)).unwrap();
    assert!(matches!(next.message, Message::GroupCommand(g) if g.seq == 11));
}
