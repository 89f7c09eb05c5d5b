//! The coupling law against reference values computed independently from the paper's numbers
//! (`tests/data/coupling-vectors.json`).

use armada_motion::coupling::{Relative, slave_in_base, slave_world};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::common::*;

fn vectors() -> serde_json::Value {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/coupling-vectors.json"),
    )
    .unwrap();
    serde_json::from_str(&text).unwrap()
}

#[test]
fn carry_keeps_the_captured_grasp() {
    let v = vectors();
    let c = &v["carry"];
    let t1 = iso(&c["master"][0]);
    let k = iso(&c["slave_start"]);
    let rel = Relative::capture(
        &armada_motion::coupling::Coupling::Rigid { offset: None },
        &t1,
        &k,
    );
    for (i, m) in c["master"].as_array().unwrap().iter().enumerate() {
        let got = slave_world(&iso(m), &rel.at(0.0, 0.0));
        assert_close(&got, &iso(&c["slave"][i]), 1e-12, "carry sample");
    }
}

#[test]
fn rotating_master_needs_the_general_law_not_eq_2_12() {
    let v = vectors();
    let c = &v["carry_rotating_master"];
    let t1 = iso(&c["master"][0]);
    let t2r = iso(&c["master"][1]);
    let k = iso(&c["slave_start"]);
    let x = t1.inverse() * k;
    // The general law reproduces the reference and keeps the relative pose exactly.
    let ours = slave_world(&t2r, &x);
    assert_close(&ours, &iso(&c["slave_correct"]), 1e-12, "general law");
    assert_close(&(t2r.inverse() * ours), &x, 1e-12, "relative pose kept");
    // Eq. 2.12 right-multiplies the master's increment: it matches its own reference values
    // but moves the slave off the grasp by the reported 0.207 m.
    let eq_2_12 = k * t1.inverse() * t2r;
    assert_close(
        &eq_2_12,
        &iso(&c["slave_eq_2_12"]),
        1e-12,
        "eq. 2.12 values",
    );
    let off = (eq_2_12.translation.vector - ours.translation.vector).norm();
    let reported = c["eq_2_12_grasp_error_m"].as_f64().unwrap();
    assert!((off - reported).abs() < 1e-9, "{off} vs {reported}");
    assert!(off > 0.2);
}

#[test]
fn superposition_circle_matches_eq_2_19() {
    let v = vectors();
    let c = &v["superposition_circle"];
    let slave_base = iso(&c["M_slave_base_in_master_base"]);
    let master_base = Isometry3::identity();
    for s in c["samples"].as_array().unwrap() {
        let got = slave_in_base(
            &slave_base,
            &master_base,
            &iso(&s["master"]),
            &iso(&s["relative"]),
        );
        assert_close(
            &got,
            &iso(&s["slave_in_slave_base"]),
            1e-12,
            "circle sample",
        );
    }
}

#[test]
fn circle_law_places_the_paper_relative_path() {
    // The paper's relative path y = 0.2 cos a, z = 0.2 sin a, a = 0 .. 6π (three circles) is our
    // circle law with a centre frame whose x, y axes are the leader's y, z axes.
    let v = vectors();
    let c = &v["superposition_circle"];
    let center = Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_basis_unchecked(&[Vector3::y(), Vector3::z(), Vector3::x()]),
    );
    let rel = Relative::Circle {
        center,
        radius: 0.2,
        turns: 3.0,
    };
    for s in c["samples"].as_array().unwrap() {
        let k = s["k"].as_f64().unwrap();
        let x = rel.at(0.0, k / 200.0);
        let reference = iso(&s["relative"]);
        let d = (x.translation.vector - reference.translation.vector).norm();
        assert!(d < 1e-12, "sample {k}: {d}");
    }
}
