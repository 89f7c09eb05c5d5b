#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use armada_motion::Cell;

use super::numbers::Decimated;
use super::synthetic::Synthetic;
use super::{META_TOPIC, Meta, Recorder, regenerate};

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("armada-record-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn paper_circle() -> (PathBuf, Cell) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("cells/paper-circle.toml");
    let cell = Cell::load(&path).unwrap();
    (path, cell)
}

/// Records `seconds` of a synthetic two-arm run into `dir`.
fn record(dir: &Path, seconds: f64) -> (super::Report, Meta) {
    let (path, cell) = paper_circle();
    let mut rec = Recorder::create(&cell, dir).unwrap();
    let mut run = Synthetic::new(&cell, 250.0, seconds).unwrap();
    let mut batch = Vec::new();
    loop {
        run.next_period(&mut batch);
        if batch.is_empty() {
            break;
        }
        for r in &batch {
            rec.record(r).unwrap();
        }
    }
    let meta = Meta {
        cell_path: path,
        agent_reports: BTreeMap::from([(
            cell.arms[0].id.to_string(),
            serde_json::json!({"outcome": "finished", "missed_periods": 0}),
        )]),
        dropped_messages: 0,
    };
    (rec.finish(&meta).unwrap(), meta)
}

/// Every recorded message, by channel: (topic, schema encoding, schema JSON, message JSON).
fn channels(path: &Path) -> Vec<(String, String, serde_json::Value, serde_json::Value)> {
    let bytes = std::fs::read(path).unwrap();
    ::mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            let schema = m
                .channel
                .schema
                .as_ref()
                .expect("every channel has a schema");
            (
                m.channel.topic.clone(),
                schema.encoding.clone(),
                serde_json::from_slice(&schema.data).unwrap(),
                serde_json::from_slice(&m.data).unwrap(),
            )
        })
        .collect()
}

#[test]
fn every_recorded_message_validates_against_its_channels_schema() {
    let dir = temp_dir("schema");
    record(&dir, 0.5);
    let all = channels(&dir.join("run.mcap"));
    let kinds: BTreeSet<String> = all
        .iter()
        .filter_map(|(_, _, _, m)| m.as_object()?.keys().next().cloned())
        .collect();
    // Every message kind of the protocol is on some channel (and the metadata).
    for kind in armada_protocol::MessageKind::ALL {
        assert!(kinds.contains(kind.as_str()), "no {kind} recorded");
    }
    assert!(all.iter().any(|(t, ..)| t == META_TOPIC));
    let mut checked = 0;
    for (topic, encoding, schema, message) in &all {
        assert_eq!(encoding, "jsonschema", "{topic}");
        assert_ne!(schema, &serde_json::json!({"type": "object"}), "{topic}");
        let validator = jsonschema::validator_for(schema).unwrap();
        if let Err(e) = validator.validate(message) {
            panic!("{topic}: {message} does not match its schema: {e}");
        }
        checked += 1;
    }
    assert!(checked > 500, "{checked}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_schemas_reject_corrupted_messages() {
    let dir = temp_dir("corrupt");
    record(&dir, 0.1);
    let all = channels(&dir.join("run.mcap"));
    let find = |topic_end: &str| {
        all.iter()
            .find(|(t, ..)| t.ends_with(topic_end))
            .cloned()
            .unwrap()
    };
    let (_, _, schema, good) = find("/pose-measured");
    let v = jsonschema::validator_for(&schema).unwrap();
    assert!(v.is_valid(&good));
    let mut cases = Vec::new();
    // A required field missing.
    let mut m = good.clone();
    m["PoseSample"].as_object_mut().unwrap().remove("seq");
    cases.push(("no seq", m));
    // A field of the wrong type.
    let mut m = good.clone();
    m["PoseSample"]["stamp"]["unix_nanos"] = "soon".into();
    cases.push(("string stamp", m));
    // A translation of two components.
    let mut m = good.clone();
    m["PoseSample"]["pose"]["translation"] = serde_json::json!([0.0, 1.0]);
    cases.push(("short translation", m));
    // An unknown source.
    let mut m = good.clone();
    m["PoseSample"]["source"] = "Guessed".into();
    cases.push(("bad source", m));
    // An invalid arm id (a reserved name).
    let mut m = good.clone();
    m["PoseSample"]["arm"] = "_group".into();
    cases.push(("reserved arm id", m));
    // Another kind on this channel.
    let (_, _, _, joints) = find("/joints");
    cases.push(("a joint sample", joints));
    for (what, m) in &cases {
        assert!(!v.is_valid(m), "{what} was accepted: {m}");
    }
    // A status with a fault code the protocol does not have.
    let (_, _, schema, good) = find("/status");
    let v = jsonschema::validator_for(&schema).unwrap();
    assert!(v.is_valid(&good));
    let bad = serde_json::json!({"ArmStatus": {
        "arm": "a", "seq": 1, "stamp": {"unix_nanos": 1, "phase_time": 0.0},
        "state": {"Fault": {"code": "Gremlins", "reason": "?"}}}});
    assert!(!v.is_valid(&bad));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_report_regenerated_from_the_recording_is_the_same() {
    let dir = temp_dir("regen");
    let (report, _) = record(&dir, 2.0);
    assert_eq!(report.slaves.len(), 1);
    // 2 s at 250 Hz, less the last sample (its phase is the rest at the end only if repeated).
    assert!(report.slaves[0].samples >= 499, "{:?}", report.slaves[0]);
    let again = regenerate(&dir).unwrap();
    assert_eq!(
        serde_json::to_value(&again.slaves).unwrap(),
        serde_json::to_value(&report.slaves).unwrap()
    );
    assert_eq!(again.agents, report.agents);
    for f in [
        "report.md",
        "report.json",
        "joint-angles.svg",
        "tcp-paths.svg",
        "relative-error.svg",
    ] {
        assert!(dir.join(f).exists(), "{f}");
    }
    // One commanded and one measured row per period and arm.
    let (_, cell) = paper_circle();
    for arm in &cell.arms {
        for suffix in [".csv", ".measured.csv"] {
            let path = dir.join(format!("{}{suffix}", arm.id));
            let text = std::fs::read_to_string(&path).unwrap();
            assert_eq!(text.lines().count(), 501, "{}", path.display());
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_decimated_series_stays_bounded_and_even() {
    let mut d = Decimated::default();
    for i in 0..1_000_000u64 {
        d.push(i);
    }
    let p = d.points();
    assert!(p.len() < 16_384 && p.len() > 8_000, "{}", p.len());
    let step = p[1] - p[0];
    assert!(p.windows(2).all(|w| w[1] - w[0] == step));
    assert_eq!(p[0], 0);
}
