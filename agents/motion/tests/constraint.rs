//! `Setup::constraint` and `Setup::constraint_in_base`, the one evaluation of the coupling
//! constraint, against the reference values (`tests/data/coupling-vectors.json`), under a
//! rotating master, and against what the planner commands.

use armada_motion::coupling::{Coupling, Relative};
use armada_motion::plan::Setup;
use armada_motion::trajectory::MasterPath;
use armada_motion::{Cell, Role};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::common::*;

fn vectors() -> serde_json::Value {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/coupling-vectors.json"),
    )
    .unwrap();
    serde_json::from_str(&text).unwrap()
}

/// A setup of two arms (0 the master, 1 its slave with `rel`) and nothing else.
fn setup_with(rel: Relative) -> Setup {
    Setup {
        path: MasterPath::new(Isometry3::identity(), Vec::new()),
        relative: vec![None, Some(rel)],
        start_joints: Vec::new(),
        approach: 0.0,
        approaching: vec![false, false],
    }
}

/// A loaded two-arm cell ("m" the master, "s" following it); bases set by the caller.
fn pair() -> Cell {
    let arm = |id: &str, extra: &str| {
        format!(
            "[[arm]]\nid = \"{id}\"\nurdf = \"{}\"\nhome = [0.0, 0.069833094868, 0.146458654673, 0.0, 1.354504577253, -3.14159265359]\n{extra}\n",
            robot("abb_irb2600_12_165.urdf")
        )
    };
    let text = format!(
        "name = \"pair\"\nperiod = 0.005\n{}{}",
        arm(
            "m",
            "task = [ { to = { xyz = [1.0, 0.1, 0.9], rpy = [3.141592653589793, 0.0, 0.0] }, duration = 2.0 } ]"
        ),
        arm("s", "follows = \"m\"\ncoupling = { kind = \"rigid\" }")
    );
    Cell::load(temp_cell("constraint-pair", &text)).unwrap()
}

#[test]
fn world_constraint_reproduces_the_reference_carry() {
    let v = vectors();
    let c = &v["carry"];
    let rel = Relative::capture(
        &Coupling::Rigid { offset: None },
        &iso(&c["master"][0]),
        &iso(&c["slave_start"]),
    );
    let setup = setup_with(rel);
    let masters = c["master"].as_array().unwrap();
    for (i, m) in masters.iter().enumerate() {
        let u = i as f64 / (masters.len() - 1) as f64;
        let got = setup.constraint(1, &iso(m), 0.0, u).unwrap();
        assert_close(&got, &iso(&c["slave"][i]), 1e-12, "carry sample");
    }
    // The master has no constraint, nor has an arm the setup does not know.
    assert!(setup.constraint(0, &iso(&masters[0]), 0.0, 0.0).is_none());
    assert!(setup.constraint(2, &iso(&masters[0]), 0.0, 0.0).is_none());
}

#[test]
fn world_constraint_keeps_the_grasp_while_the_master_rotates() {
    let v = vectors();
    let c = &v["carry_rotating_master"];
    let t1 = iso(&c["master"][0]);
    let k = iso(&c["slave_start"]);
    let setup = setup_with(Relative::capture(
        &Coupling::Rigid { offset: None },
        &t1,
        &k,
    ));
    let t2r = iso(&c["master"][1]);
    let got = setup.constraint(1, &t2r, 0.0, 1.0).unwrap();
    assert_close(&got, &iso(&c["slave_correct"]), 1e-12, "rotating master");
    // Not what the paper's eq. 2.12 gives (0.207 m off the grasp).
    let eq_2_12 = iso(&c["slave_eq_2_12"]);
    assert!((got.translation.vector - eq_2_12.translation.vector).norm() > 0.2);

    // A master turning through 180° about an oblique axis while it moves: the relative pose
    // read back from the constraint is the captured one at every step.
    let x = t1.inverse() * k;
    let axis = nalgebra::Unit::new_normalize(Vector3::new(0.3, -0.5, 1.0));
    for step in 0..=36 {
        let angle = f64::from(step) * std::f64::consts::PI / 36.0;
        let master = Isometry3::from_parts(
            Translation3::new(1.7 - 0.01 * f64::from(step), 0.45, 0.03),
            UnitQuaternion::from_axis_angle(&axis, angle),
        ) * t1.rotation;
        let w = setup
            .constraint(1, &master, 0.0, f64::from(step) / 36.0)
            .unwrap();
        assert_close(&(master.inverse() * w), &x, 1e-12, "relative pose kept");
    }
}

#[test]
fn base_frame_constraint_reproduces_the_reference_circle() {
    let v = vectors();
    let c = &v["superposition_circle"];
    let mut cell = pair();
    cell.arms[0].base = Isometry3::identity();
    cell.arms[1].base = iso(&c["M_slave_base_in_master_base"]);
    // The paper's three circles of radius 0.2 m in the leader's y–z plane (see vectors.rs): the
    // circle law places the TCP where the reference's relative path does.
    let center = Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_basis_unchecked(&[Vector3::y(), Vector3::z(), Vector3::x()]),
    );
    let circle = setup_with(Relative::Circle {
        center,
        radius: 0.2,
        turns: 3.0,
    });
    for s in c["samples"].as_array().unwrap() {
        let u = s["k"].as_f64().unwrap() / 200.0;
        let master = iso(&s["master"]);
        let reference = iso(&s["slave_in_slave_base"]);
        // The reference's own relative pose at this sample: the full pose, in the slave's base.
        let fixed = setup_with(Relative::Fixed(iso(&s["relative"])));
        let got = fixed.constraint_in_base(&cell, 1, &master, 0.0, u).unwrap();
        assert_close(&got, &reference, 1e-12, "circle sample");
        // The base-frame form is the world form seen from the slave's base.
        let world = fixed
            .constraint(1, &(cell.arms[0].base * master), 0.0, u)
            .unwrap();
        assert_close(&(cell.arms[1].base * got), &world, 1e-12, "frames agree");
        // The circle law's TCP position.
        let on_circle = circle
            .constraint_in_base(&cell, 1, &master, 0.0, u)
            .unwrap();
        let d = (on_circle.translation.vector - reference.translation.vector).norm();
        assert!(d < 1e-12, "circle law at u = {u}: {d} m");
    }
    assert!(
        circle
            .constraint_in_base(&cell, 0, &Isometry3::identity(), 0.0, 0.0)
            .is_none()
    );
    assert!(
        circle
            .constraint_in_base(&cell, 7, &Isometry3::identity(), 0.0, 0.0)
            .is_none()
    );
}

#[test]
fn the_planner_commands_exactly_the_constraint_under_a_turning_master() {
    // turn-pair: the master turns 45° about the vertical while it moves.
    let cell = Cell::load(root().join("tests/cells/turn-pair.toml")).unwrap();
    let plan = armada_motion::plan(&cell).unwrap();
    let setup = Setup::new(&cell).unwrap();
    let mut checked = 0;
    for (i, arm) in cell.arms.iter().enumerate() {
        let Role::Slave { leader, .. } = arm.role else {
            continue;
        };
        for (k, t) in plan.times.iter().enumerate() {
            if *t < 0.0 {
                continue;
            }
            let want = setup
                .constraint_in_base(&cell, i, &plan.arms[leader].tcp[k], *t, plan.progress[k])
                .unwrap();
            assert_close(&plan.arms[i].tcp[k], &want, 1e-12, "planned slave pose");
            checked += 1;
        }
    }
    assert!(checked > 100, "{checked}");
    // The master does turn (else this would not test rotation).
    let m = &plan.arms[cell.master].tcp;
    let turned = m[0].rotation.angle_to(&m[m.len() - 1].rotation);
    assert!(turned > 0.7, "{turned}");
}
