//! armada-supervisor's tests: `/bin/sh` children, every wait bounded.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use armada_agent::{Outcome, RunReport, Summary};
use armada_supervisor::{AgentProcess, Options, Supervisor, SupervisorError};

/// `sh -c SCRIPT ARGS...` (the arguments are `$1`, `$2`, ...).
fn sh(script: &str, args: &[&str]) -> Command {
    let mut c = Command::new("/bin/sh");
    c.arg("-c").arg(script).arg("sh").args(args);
    c
}

fn gone(pid: u32) -> bool {
    // A zombie still has its /proc entry; a reaped process has none.
    !Path::new(&format!("/proc/{pid}")).exists()
}

fn report() -> RunReport {
    RunReport {
        arm: "r2".into(),
        outcome: Outcome::Faulted {
            code: "stale_leader".into(),
            reason: "no sample from r1 for 0.05 s".into(),
        },
        ticks: 1234,
        missed_periods: 2,
        leader_sample_lead_us: None,
        measured_sample_age_us: Some(Summary {
            count: 10,
            min: 1.5,
            p50: 2.25,
            p99: 9.0,
            max: 11.0,
        }),
        compute_us: None,
        solve_us: Some(Summary {
            count: 3,
            min: 10.0,
            p50: 20.0,
            p99: 30.0,
            max: 30.0,
        }),
        bad_packets: 0,
        driver_bad_packets: 3,
        first_hold_unix_nanos: Some(1_700_000_000_123_456_789),
        host_stalls: 1,
        longest_host_stall_ms: 42.5,
        phase: 2.5,
    }
}

#[test]
fn a_child_printing_more_than_a_pipe_holds_does_not_block() {
    // 65 536 lines of 17 bytes (1.1 MiB) on stdout and 100 000 on stderr, before exiting:
    // with output read only after the exit, the child would block on the first full pipe.
    let mut p = AgentProcess::spawn(
        "loud",
        sh(
            "yes 0123456789abcdef | head -n 65536; yes err | head -n 100000 >&2; echo last >&2",
            &[],
        ),
    )
    .unwrap();
    let status = p.wait_deadline(Duration::from_secs(30)).unwrap();
    assert!(status.success(), "{status}");
    assert!(p.output_complete());
    let lines = p.stdout_lines();
    assert_eq!(lines.len(), 65_536);
    assert!(lines.iter().all(|l| l == "0123456789abcdef"));
    assert_eq!(p.stdout_line_count(), 65_536);
    // stderr keeps its newest 64 KiB.
    let err = p.stderr();
    assert!(err.len() <= 64 << 10, "{} bytes of stderr kept", err.len());
    assert!(err.ends_with("err\nlast\n"), "{}", &err[err.len() - 20..]);
}

#[test]
fn the_caps_keep_the_newest_lines_and_cut_long_ones() {
    let mut p = AgentProcess::spawn_with(
        "capped",
        sh(
            "i=0; while [ $i -lt 1000 ]; do echo line$i; i=$((i+1)); done",
            &[],
        ),
        &Options::default().stdout_cap(1000),
    )
    .unwrap();
    p.wait_deadline(Duration::from_secs(30)).unwrap();
    let lines = p.stdout_lines();
    assert_eq!(p.stdout_line_count(), 1000);
    // With a newline after each line, as `stdout()` gives them.
    let bytes = p.stdout().len();
    assert!(bytes <= 1000 && bytes > 990, "{bytes} bytes kept");
    assert_eq!(lines.last().map(String::as_str), Some("line999"));
    assert_ne!(lines.first().map(String::as_str), Some("line0"));

    let mut q = AgentProcess::spawn_with(
        "long",
        sh(
            "echo abcdefgh; echo ab; printf 'no newline at the end'",
            &[],
        ),
        &Options::default().max_line(4),
    )
    .unwrap();
    q.wait_deadline(Duration::from_secs(10)).unwrap();
    assert_eq!(q.stdout_lines(), ["abcd", "ab", "no n"]);
}

#[test]
fn a_child_that_never_exits_is_killed_at_its_deadline_and_reaped() {
    let mut p = AgentProcess::spawn("sleeper", sh("exec sleep 1000", &[])).unwrap();
    let pid = p.pid();
    assert!(!gone(pid));
    let start = Instant::now();
    let err = p.wait_deadline(Duration::from_millis(300)).unwrap_err();
    let took = start.elapsed();
    match &err {
        SupervisorError::Timeout {
            name,
            pid: p2,
            after,
        } => {
            assert_eq!(name, "sleeper");
            assert_eq!(*p2, pid);
            assert_eq!(*after, Duration::from_millis(300));
        }
        other => panic!("{other}"),
    }
    assert!(err.to_string().contains("sleeper"), "{err}");
    assert!(
        took >= Duration::from_millis(300) && took < Duration::from_secs(5),
        "{took:?}"
    );
    let status = p.status().expect("killed and reaped");
    assert!(!status.success());
    assert!(gone(pid), "pid {pid} is still there");
    // Killing again is harmless and says the same.
    assert_eq!(p.kill().unwrap(), status);
}

#[test]
fn dropping_a_running_child_kills_and_reaps_it() {
    let p = AgentProcess::spawn("dropped", sh("exec sleep 1000", &[])).unwrap();
    let pid = p.pid();
    assert!(!gone(pid));
    drop(p);
    assert!(gone(pid), "pid {pid} is still there");
}

#[test]
fn lines_arrive_while_the_child_runs() {
    let mut p =
        AgentProcess::spawn("talker", sh("echo one; echo ready; exec sleep 1000", &[])).unwrap();
    let line = p.wait_for_line(Duration::from_secs(10), |l| l == "ready");
    assert_eq!(line.as_deref(), Some("ready"));
    assert!(p.is_running().unwrap(), "it should still run");
    assert_eq!(p.stdout_lines(), ["one", "ready"]);
    // A line that never comes: bounded, and `None`.
    let start = Instant::now();
    assert_eq!(
        p.wait_for_line(Duration::from_millis(200), |l| l == "never"),
        None
    );
    assert!(start.elapsed() < Duration::from_secs(5));
    assert!(!p.kill().unwrap().success());
}

#[test]
fn a_grandchild_holding_the_pipe_does_not_hold_the_wait() {
    // `sleep` inherits stdout and keeps it open after `sh` exits.
    let mut p = AgentProcess::spawn("parent", sh("sleep 3 & echo hi", &[])).unwrap();
    let start = Instant::now();
    let status = p.wait_deadline(Duration::from_secs(20)).unwrap();
    assert!(status.success());
    assert!(
        start.elapsed() < Duration::from_millis(2500),
        "{:?}",
        start.elapsed()
    );
    assert_eq!(p.stdout_lines(), ["hi"]);
}

#[test]
fn report_parses_the_last_json_line_as_a_typed_run_report() {
    let want = report();
    let json = serde_json::to_string(&want).unwrap();
    let mut p = AgentProcess::spawn(
        "r2",
        sh(
            r#"printf '%s\n' 'starting' '{"not": "the last"}' "$1" 'bye'"#,
            &[&json],
        ),
    )
    .unwrap();
    p.wait_deadline(Duration::from_secs(10)).unwrap();
    assert_eq!(p.report().unwrap(), want);
}

#[test]
fn a_garbled_report_names_the_process_and_the_line() {
    let mut p = AgentProcess::spawn(
        "r3",
        sh(r#"printf '%s\n' 'starting' '{"arm": 3, oops'"#, &[]),
    )
    .unwrap();
    p.wait_deadline(Duration::from_secs(10)).unwrap();
    let err = p.report().unwrap_err();
    match &err {
        SupervisorError::BadReport {
            name, line, text, ..
        } => {
            assert_eq!(name, "r3");
            assert_eq!(*line, 2);
            assert_eq!(text, r#"{"arm": 3, oops"#);
        }
        other => panic!("{other}"),
    }
    let msg = err.to_string();
    assert!(
        msg.contains("r3") && msg.contains("line 2") && msg.contains("oops"),
        "{msg}"
    );

    // No JSON line at all.
    let mut q = AgentProcess::spawn("quiet", sh("echo nothing here", &[])).unwrap();
    q.wait_deadline(Duration::from_secs(10)).unwrap();
    match q.report().unwrap_err() {
        SupervisorError::NoReport { name, lines } => {
            assert_eq!((name.as_str(), lines), ("quiet", 1));
        }
        other => panic!("{other}"),
    }
}

#[test]
fn a_program_that_cannot_start_is_named() {
    let err = AgentProcess::spawn("ghost", Command::new("/no/such/armada")).unwrap_err();
    match &err {
        SupervisorError::Spawn { name, program, .. } => {
            assert_eq!(
                (name.as_str(), program.as_str()),
                ("ghost", "/no/such/armada")
            );
        }
        other => panic!("{other}"),
    }
}

#[test]
fn a_group_finds_its_failure_and_kills_its_stragglers_at_one_deadline() {
    let mut group = Supervisor::new();
    let opts = Options::default();
    group.spawn("ok", sh("exit 0", &[]), &opts).unwrap();
    group.spawn("bad", sh("exit 3", &[]), &opts).unwrap();
    let sleeper = group
        .spawn("hang", sh("exec sleep 1000", &[]), &opts)
        .unwrap()
        .pid();
    assert_eq!(group.len(), 3);
    // The two short ones exit by themselves.
    let start = Instant::now();
    let failure = loop {
        if let Some((name, status)) = group.first_failure().unwrap() {
            break (name.to_string(), status.code());
        }
        assert!(start.elapsed() < Duration::from_secs(10), "no failure seen");
        std::thread::sleep(Duration::from_millis(10));
    };
    assert_eq!(failure, ("bad".to_string(), Some(3)));
    let killed = group.wait_all(Duration::from_millis(300)).unwrap();
    assert_eq!(killed, ["hang"]);
    assert_eq!(group.running().unwrap(), 0);
    assert!(gone(sleeper));
    assert_eq!(
        group
            .get("ok")
            .and_then(|p| p.status())
            .map(|s| s.success()),
        Some(true)
    );
}
