//! Open cells (`join = "any-time"`): arms join a running group and leave it while the others
//! go on; a joiner whose calibration differs from the master's copy, or that cannot catch its
//! constraint in the path left, is refused before it moves, and the group never holds.

use std::path::Path;
use std::time::{Duration, Instant};

use armada_e2e::{Process, cell_copy, run_armada, serial};

const CELL: &str = "launch/cells/open-carry.toml";

/// Sleeps until `at` after `t0`.
fn at(t0: Instant, seconds: f64) {
    let when = t0 + Duration::from_secs_f64(seconds);
    if let Some(d) = when.checked_duration_since(Instant::now()) {
        std::thread::sleep(d);
    }
}

/// `armada command leave --arm ARM` to the cell at `endpoint`.
fn leave(arm: &str, endpoint: &str) -> armada_e2e::Output {
    run_armada(
        &[
            "command",
            "leave",
            "--cell",
            CELL,
            "--arm",
            arm,
            "--connect",
            endpoint,
        ],
        Duration::from_secs(30),
    )
    .unwrap()
}

/// The run's report.
fn report(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap()
}

/// The events of a report whose kind (`joining`, `left`, `holding`…) is `what`, as (phase,
/// arm, detail).
fn events<'a>(report: &'a serde_json::Value, what: &str) -> Vec<(f64, &'a str, &'a str)> {
    report["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e[2] == what)
        .map(|e| {
            (
                e[0].as_f64().unwrap(),
                e[1].as_str().unwrap(),
                e[3].as_str().unwrap(),
            )
        })
        .collect()
}

/// No arm held in the run of `report`, and the only faults were refused joins.
fn never_held(report: &serde_json::Value) {
    let held = events(report, "holding");
    assert!(held.is_empty(), "the group held: {held:?}\n{report}");
    let faults: Vec<_> = events(report, "fault")
        .into_iter()
        .filter(|e| !e.2.starts_with("join_refused"))
        .collect();
    assert!(faults.is_empty(), "faults: {faults:?}\n{report}");
}

#[test]
fn two_slaves_join_a_running_carry_and_one_leaves_while_the_group_goes_on() {
    let _serial = serial();
    let dir = std::env::temp_dir().join(format!("armada-open-{}", std::process::id()));
    let (launch, endpoint) = crate::launch::launch_listening(CELL, &dir);
    let t0 = Instant::now();
    at(t0, 2.0);
    let north = Process::agent(CELL, "north", &endpoint, &[]).unwrap();
    at(t0, 4.0);
    let south = Process::agent(CELL, "south", &endpoint, &[]).unwrap();
    at(t0, 6.0);
    let left = leave("east", &endpoint);
    assert_eq!(left.code(), Some(0), "{left:?}");
    assert!(left.stdout.contains("east: leaving"), "{}", left.stdout);

    let (code, out) = launch.finish(Duration::from_secs(90));
    assert_eq!(code, Some(0), "{out}");
    for line in [
        "arm north joined: coupled",
        "arm south joined: coupled",
        "arm east left the group",
    ] {
        assert!(
            out.contains(line),
            "the launcher did not say `{line}`:\n{out}"
        );
    }
    for joiner in [north, south] {
        let name = joiner.name().to_string();
        let (code, out) = joiner.finish(Duration::from_secs(30));
        assert_eq!(code, Some(0), "{name}: {out}");
        assert!(out.contains("\"outcome\":\"finished\""), "{name}: {out}");
    }

    let r = report(&dir);
    never_held(&r);
    // Joins at about 2 s and 4 s, each coupled after its catch; east leaves at about 6 s.
    let joined = events(&r, "joined");
    let joining = events(&r, "joining");
    for (arm, t) in [("north", 2.0), ("south", 4.0)] {
        let (ts, _, _) = *joining.iter().find(|e| e.1 == arm).unwrap_or_else(|| {
            panic!("no join of {arm}: {r}");
        });
        let (tc, _, _) = *joined.iter().find(|e| e.1 == arm).unwrap();
        assert!(ts > t - 0.5 && ts < t + 3.0, "{arm} admitted at {ts} s");
        assert!(
            tc > ts && tc < ts + 3.0,
            "{arm} coupled at {tc} s after {ts} s"
        );
    }
    let left = events(&r, "left");
    assert!(left.iter().any(|e| e.1 == "east"), "{r}");
    assert_eq!(r["agents"]["east"]["outcome"], "left", "{r}");
    assert_eq!(r["agents"]["m"]["outcome"], "finished", "{r}");
    // Every slave held its constraint while coupled, as in the other carries.
    for arm in ["east", "north", "south"] {
        let s = r["slaves"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["arm"] == arm)
            .unwrap();
        let mm = s["max_distance_mm"].as_f64().unwrap();
        let deg = s["max_angle_deg"].as_f64().unwrap();
        assert!(s["samples"].as_u64().unwrap() > 500, "{s}");
        assert!(
            mm < 1.0 && deg < 0.1,
            "{arm} while coupled: {mm} mm, {deg}°"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn joiners_with_another_base_or_no_time_to_catch_are_refused_and_the_group_goes_on() {
    let _serial = serial();
    let dir = std::env::temp_dir().join(format!("armada-open-refused-{}", std::process::id()));
    // North's copy of the cell puts its base 5 mm off the master's copy.
    let moved = cell_copy(CELL, "open-moved", "open-carry.toml", |t| {
        t.replace(
            "base = { xyz = [0.0, 1.1, 0.0]",
            "base = { xyz = [0.005, 1.1, 0.0]",
        )
    })
    .unwrap();
    // South stands with its first joint turned 2.9 rad away from its grasp: its catch needs
    // more than 3 s.
    let away = cell_copy(CELL, "open-away", "open-carry.toml", |t| {
        t.replace(
            "home = [0.0, -0.201238718593, 0.527508524512, 0.0, 1.244526520876, -1.570796326795]",
            "home = [0.0, -0.201238718593, 0.527508524512, 0.0, 1.244526520876, -1.570796326795]\n\
             driver = { kind = \"sim\", start = [-2.9, -0.201238718593, 0.527508524512, 0.0, \
             1.244526520876, -1.570796326795] }",
        )
    })
    .unwrap();
    let (launch, endpoint) = crate::launch::launch_listening(CELL, &dir);
    let t0 = Instant::now();

    // The master cannot leave.
    let refused = leave("m", &endpoint);
    assert_eq!(refused.code(), Some(2), "{refused:?}");
    assert!(
        refused.stderr.contains("is the master"),
        "{}",
        refused.stderr
    );

    at(t0, 2.0);
    let north = Process::agent(moved.to_str().unwrap(), "north", &endpoint, &[]).unwrap();
    let (code, out) = north.finish(Duration::from_secs(60));
    assert_eq!(code, Some(5), "north: {out}");
    assert!(
        out.contains("join_refused")
            && out.contains("arm north publishes calibration hash")
            && out.contains("its base is 5.0 mm and 0.00° from the master's copy"),
        "north: {out}"
    );

    // With 3 s of the path left.
    at(t0, 9.0);
    let south = Process::agent(away.to_str().unwrap(), "south", &endpoint, &[]).unwrap();
    let (code, out) = south.finish(Duration::from_secs(60));
    assert_eq!(code, Some(5), "south: {out}");
    assert!(
        out.contains("join_refused")
            && (out.contains("cannot catch its constraint") || out.contains("path is over")),
        "south: {out}"
    );

    let (code, out) = launch.finish(Duration::from_secs(90));
    assert_eq!(code, Some(0), "{out}");
    let r = report(&dir);
    never_held(&r);
    let refused = events(&r, "join-refused");
    for arm in ["north", "south"] {
        assert!(refused.iter().any(|e| e.1 == arm), "{arm} not refused: {r}");
    }
    assert!(events(&r, "joined").is_empty(), "{r}");
    // Refused before moving: neither joiner was ever pushed off (or moved from) where it stood.
    let pushed = events(&r, "disturbance");
    assert!(pushed.is_empty(), "a refused joiner moved: {pushed:?}");
    assert_eq!(r["agents"]["east"]["outcome"], "finished", "{r}");
    let _ = std::fs::remove_dir_all(&dir);
    for f in [moved, away] {
        if let Some(d) = f.parent() {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}
