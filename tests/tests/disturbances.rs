//! Peer-to-peer disturbance reaction: a 20 mm push on one slave of a four-arm rigid carry. With
//! `reaction = "comply"` the whole formation moves with it and every pair keeps its relative
//! pose; with `"hold"` the group holds within two periods of the push's detection; the run
//! record lists the disturbance; a push towards a neighbour holds the group before the clearance
//! is crossed (the run-time distance monitor).

use std::collections::BTreeMap;
use std::time::Duration;

use armada_agent::{Log, from_wire_pose};
use armada_motion::Cell;
use armada_protocol::{ArmState, Command, DisturbanceState, Message, PoseSource};
use nalgebra::Isometry3;

use crate::agents::{RUN, all_in, cell, group, planned, shutdown, states};
use armada_e2e::{run_armada, serial};

/// The push: 20 mm along the pushed arm's base y, over 1.5 s.
const PUSH: [f64; 3] = [0.0, 0.02, 0.0];

/// Every arm's measured TCP in the world, by measurement time (the simulated arms of a cell
/// share the group's grid, so their stamps coincide).
fn measured_world(log: &Log, c: &Cell) -> Vec<BTreeMap<u64, (f64, Isometry3<f64>)>> {
    c.arms
        .iter()
        .map(|a| {
            log.poses(a.id.as_str(), PoseSource::Measured)
                .into_iter()
                .filter(|(_, p)| p.stamp.phase_time >= 0.0)
                .map(|(_, p)| {
                    let pose = a.base * from_wire_pose(&p.pose).unwrap();
                    (p.stamp.unix_nanos, (p.stamp.phase_time, pose))
                })
                .collect()
        })
        .collect()
}

/// The pushed arm's disturbance reports: (when the monitor received it, state, peak).
fn reports(log: &Log, arm: &str) -> Vec<(u64, DisturbanceState, f64)> {
    log.messages
        .iter()
        .filter_map(|r| match &r.message {
            Message::Disturbance(d) if d.arm.as_str() == arm => Some((r.at, d.state, d.peak)),
            _ => None,
        })
        .collect()
}

/// Starts the group of `path` and pushes `arm` by `offset` (m, in its base) once every arm has
/// run for a second.
fn run_and_push(
    path: &str,
    arm: &str,
    offset: [f64; 3],
) -> (Cell, armada_agent::Monitor, Vec<armada_e2e::Process>) {
    let c = cell(path);
    let (m, procs) = group(path, &c, None);
    m.wait_until(RUN, "running", |l| all_in(l, &c, "running"))
        .unwrap_or_else(|e| panic!("{e}: {}", states(&m, &c)));
    std::thread::sleep(Duration::from_millis(1000));
    m.send(Command::Disturb {
        arm: armada_protocol::ArmId::new(arm).unwrap(),
        offset,
        duration: 1.5,
    })
    .unwrap();
    (c, m, procs)
}

#[test]
fn with_comply_the_formation_follows_a_pushed_slave_and_every_pair_keeps_its_grasp() {
    let _serial = serial();
    let path = "tests/cells/four-arm-comply.toml";
    let (c, m, procs) = run_and_push(path, "east", PUSH);
    if let Err(e) = m.wait_until(RUN, "every arm finished", |l| all_in(l, &c, "finished")) {
        // The reports that led there, for the failure message.
        let last = m.with_log(|l| {
            let r: Vec<String> = l
                .messages
                .iter()
                .filter_map(|r| match &r.message {
                    Message::Disturbance(d) => Some(format!(
                        "{} t={:.3} {:?} {:?}",
                        d.arm, d.stamp.phase_time, d.state, d.offset.translation
                    )),
                    _ => None,
                })
                .collect();
            r[r.len().saturating_sub(40)..].join("\n")
        });
        panic!("{e}: {}\nlast disturbance reports:\n{last}", states(&m, &c));
    }
    let (worst, moved, peak, events) = m.with_log(|l| {
        let world = measured_world(l, &c);
        // Every pair's relative pose against its value at the start of the coordinated phase.
        let mut worst: (f64, String) = (0.0, String::new());
        for i in 0..c.arms.len() {
            for j in i + 1..c.arms.len() {
                let common: Vec<_> = world[i]
                    .iter()
                    .filter_map(|(w, (t, a))| world[j].get(w).map(|(_, b)| (*t, a.inverse() * b)))
                    .collect();
                assert!(common.len() > 500, "{} common samples", common.len());
                let x0 = common[0].1;
                for (t, x) in &common {
                    let d = (x.translation.vector - x0.translation.vector).norm();
                    if d > worst.0 {
                        worst = (
                            d,
                            format!("{}–{} at t = {t:.3} s", c.arms[i].id, c.arms[j].id),
                        );
                    }
                }
            }
        }
        // The master left its plan with the push: its measured TCP against its planned one.
        let plan_m = planned(l, "m");
        let mut moved: f64 = 0.0;
        for (w, (_, meas)) in &world[c.master] {
            // The plan's pose for the execution time nearest before the measurement.
            if let Some((_, p)) = plan_m.range(..=*w).next_back() {
                let planned = c.arms[c.master].base * from_wire_pose(&p.pose).unwrap();
                moved = moved.max((meas.translation.vector - planned.translation.vector).norm());
            }
        }
        let r = reports(l, "east");
        let peak = r.iter().map(|(_, _, p)| *p).fold(0.0, f64::max);
        let events: Vec<_> = r
            .iter()
            .filter(|(_, s, _)| matches!(s, DisturbanceState::Begins | DisturbanceState::Ends))
            .map(|(_, s, _)| *s)
            .collect();
        (worst, moved, peak, events)
    });
    eprintln!(
        "worst pair drift {:.3} mm ({}), formation moved {:.1} mm, east's peak {:.1} mm, \
         events {events:?}",
        worst.0 * 1e3,
        worst.1,
        moved * 1e3,
        peak * 1e3
    );
    assert!(
        worst.0 <= 1e-3,
        "a pair's relative position moved {:.3} mm ({})",
        worst.0 * 1e3,
        worst.1
    );
    assert!(
        moved > 0.015 && moved < 0.025,
        "the formation moved {:.1} mm with the 20 mm push",
        moved * 1e3
    );
    assert!(peak > 0.015, "east reported a peak of {:.1} mm", peak * 1e3);
    assert_eq!(
        events,
        [DisturbanceState::Begins, DisturbanceState::Ends],
        "one disturbance of east, begun and ended"
    );
    for (code, out) in shutdown(&m, procs) {
        assert_eq!(code, Some(0), "{out}");
    }
}

#[test]
fn with_hold_the_group_holds_within_two_periods_of_the_detection() {
    let _serial = serial();
    let path = "tests/cells/four-arm-hold.toml";
    let (c, m, procs) = run_and_push(path, "east", PUSH);
    m.wait_until(RUN, "every arm holding", |l| all_in(l, &c, "holding"))
        .unwrap_or_else(|e| panic!("{e}: {}", states(&m, &c)));
    let period_ns = (c.period * 1e9).round() as u64;
    m.with_log(|l| {
        // Detected when east's agent published the report (its arrival here, on loopback).
        let begins = reports(l, "east")
            .into_iter()
            .find(|(_, s, _)| *s == DisturbanceState::Begins)
            .map(|(at, ..)| at)
            .expect("east reported the disturbance");
        for a in &c.arms {
            // The status that first says holding, stamped when its agent published it.
            let held = l
                .messages
                .iter()
                .find_map(|r| match &r.message {
                    Message::ArmStatus(s)
                        if s.arm == a.id && matches!(s.state, ArmState::Holding { .. }) =>
                    {
                        Some((s.stamp.unix_nanos, s.state.clone()))
                    }
                    _ => None,
                })
                .unwrap();
            let after = held.0.saturating_sub(begins);
            assert!(
                after <= 2 * period_ns,
                "{} held {:.1} ms after the detection ({:?})",
                a.id,
                after as f64 * 1e-6,
                held.1
            );
            if let ArmState::Holding { reason } = &held.1 {
                assert!(reason.contains("disturbance on arm east"), "{reason}");
            }
        }
    });
    shutdown(&m, procs);
}

#[test]
fn a_launched_run_records_the_disturbance_in_its_report() {
    let _serial = serial();
    let dir = std::env::temp_dir().join(format!("armada-disturb-report-{}", std::process::id()));
    let cell_path = "tests/cells/four-arm-comply.toml";
    let (launch, endpoint) = crate::launch::launch_listening(cell_path, &dir);
    std::thread::sleep(Duration::from_millis(1500));
    let pushed = run_armada(
        &[
            "disturb",
            "--cell",
            cell_path,
            "--arm",
            "north",
            "--offset",
            "0.02,0,0",
            "--duration",
            "1.0",
            "--connect",
            &endpoint,
        ],
        Duration::from_secs(30),
    )
    .unwrap();
    assert_eq!(pushed.code(), Some(0), "{pushed:?}");
    assert!(pushed.stdout.contains("north: pushed"), "{}", pushed.stdout);
    let (code, out) = launch.finish(Duration::from_secs(120));
    assert_eq!(code, Some(0), "{out}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    let d = report["disturbances"].as_array().unwrap();
    assert_eq!(d.len(), 1, "{d:?}");
    assert_eq!(d[0]["arm"], "north");
    let peak = d[0]["peak_mm"].as_f64().unwrap();
    assert!(peak > 15.0 && peak < 25.0, "peak {peak} mm");
    assert!(d[0]["end"].as_f64().unwrap() > d[0]["start"].as_f64().unwrap());
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(md.contains("`north` disturbance"), "{md}");
    assert!(md.contains("| north |"), "{md}");
    let svg = std::fs::read_to_string(dir.join("relative-error.svg")).unwrap();
    assert!(svg.contains("push north"), "the figure marks the push");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The run-time distance monitor: a push drives east's wrist towards north's (0.25 m, in a
/// cell that otherwise ignores disturbances). The group is asked to slow down under the cell's
/// `slowdown`, and holds on `collision_risk` before the two arms, as they measured themselves,
/// come closer than the cell's `clearance`.
#[test]
fn a_push_towards_a_neighbour_holds_the_group_before_the_clearance_is_crossed() {
    let _serial = serial();
    let path = "tests/cells/four-arm-near.toml";
    // East's base is turned half a turn: this is world (−0.177, +0.177), towards north.
    let (c, m, procs) = run_and_push(path, "east", [0.177, -0.177, 0.0]);
    let risk = |l: &Log| {
        c.arms.iter().find_map(|a| {
            l.messages.iter().find_map(|r| match &r.message {
                Message::ArmStatus(s) if s.arm == a.id => match &s.state {
                    ArmState::Fault {
                        code: armada_protocol::FaultCode::CollisionRisk,
                        reason,
                    } => Some((s.stamp.unix_nanos, a.id.to_string(), reason.clone())),
                    _ => None,
                },
                _ => None,
            })
        })
    };
    m.wait_until(
        RUN,
        "a collision_risk fault, every other arm holding",
        |l| {
            risk(l).is_some()
                && c.arms.iter().all(|a| {
                    matches!(
                        l.status(a.id.as_str()),
                        Some((_, ArmState::Holding { .. } | ArmState::Fault { .. }))
                    )
                })
        },
    )
    .unwrap_or_else(|e| panic!("{e}: {}", states(&m, &c)));
    m.with_log(|l| {
        let (at, who, reason) = risk(l).unwrap();
        assert!(
            reason.contains("east") && reason.contains("north") && reason.contains("link_5"),
            "{who}: {reason}"
        );
        // Asked to slow down first.
        let slowed = l.messages.iter().any(
            |r| matches!(&r.message, Message::SpeedRequest(s) if s.factor < 1.0 && r.at <= at),
        );
        assert!(
            slowed,
            "no arm asked the group to slow down before the fault"
        );
        // Where east and north were, by their own measurements, when the fault was raised.
        let joints_at = |arm: &str| {
            l.joints(arm)
                .into_iter()
                .rfind(|(_, j)| j.stamp.unix_nanos <= at)
                .map(|(_, j)| j.positions)
                .unwrap()
        };
        let (east, north) = (joints_at("east"), joints_at("north"));
        let ie = c.index_of("east").unwrap();
        let inorth = c.index_of("north").unwrap();
        let mut p = armada_motion::clearance::Proximity::new(&c, ie);
        let near = p
            .nearest(&c, &east, f64::INFINITY, |i| {
                (i == inorth).then_some(north.as_slice())
            })
            .unwrap();
        eprintln!(
            "{who} faulted with east and north {:.1} mm apart (clearance {:.0} mm): {reason}",
            near.distance * 1e3,
            c.clearance * 1e3
        );
        assert!(
            near.distance > c.clearance,
            "held only at {} m: {reason}",
            near.distance
        );
    });
    shutdown(&m, procs);
}
