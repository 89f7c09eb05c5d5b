//! The coupling law's algebra, and what planning makes of it.

use armada_motion::coupling::{Relative, slave_in_base, slave_world};
use armada_motion::{Cell, plan};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;

use crate::common::*;

fn pose() -> impl Strategy<Value = Isometry3<f64>> {
    (
        prop::array::uniform3(-2.0..2.0f64),
        prop::array::uniform3(-3.0..3.0f64),
    )
        .prop_map(|(t, r)| {
            Isometry3::from_parts(
                Translation3::new(t[0], t[1], t[2]),
                UnitQuaternion::from_scaled_axis(Vector3::new(r[0], r[1], r[2])),
            )
        })
}

proptest! {
    #[test]
    fn base_frame_form_equals_world_form(
        sb in pose(), mb in pose(), tm in pose(), x in pose()
    ) {
        let world = slave_world(&(mb * tm), &x);
        let in_base = slave_in_base(&sb, &mb, &tm, &x);
        assert_close(&(sb * in_base), &world, 1e-9, "eq. 2.19");
    }

    #[test]
    fn rigid_relative_pose_is_kept_under_any_master_motion(
        t0 in pose(), s0 in pose(), t in pose()
    ) {
        let x = Relative::capture(&armada_motion::coupling::Coupling::Rigid { offset: None }, &t0, &s0).at(0.0, 0.3);
        let s = slave_world(&t, &x);
        assert_close(&(t.inverse() * s), &(t0.inverse() * s0), 1e-9, "relative pose");
    }

    #[test]
    fn eq_2_12_holds_only_for_the_papers_special_case(
        t1 in pose(), d in prop::array::uniform3(-1.0..1.0f64),
        pk in prop::array::uniform3(-1.0..1.0f64), turn in 0.2..3.0f64
    ) {
        // The paper's examples: the master only translates and the slave's attitude is the
        // master's. Then eq. 2.12 (K · T1⁻¹ · T2) and the general law (T2 · T1⁻¹ · K) agree.
        let k = Isometry3::from_parts(Translation3::new(pk[0], pk[1], pk[2]), t1.rotation);
        let t2 = Translation3::new(d[0], d[1], d[2]) * t1;
        assert_close(&(k * t1.inverse() * t2), &slave_world(&t2, &(t1.inverse() * k)), 1e-9, "special case");
        // Once the master turns, eq. 2.12 no longer keeps the grasp: the general law does.
        let t2r = t2 * UnitQuaternion::from_scaled_axis(Vector3::z() * turn);
        let law = slave_world(&t2r, &(t1.inverse() * k));
        let eq = k * t1.inverse() * t2r;
        assert_close(&(t2r.inverse() * law), &(t1.inverse() * k), 1e-9, "law keeps the grasp");
        let grasp_error = ((t2r.inverse() * eq).translation.vector - (t1.inverse() * k).translation.vector).norm();
        let lever = (t1.inverse() * k).translation.vector.norm();
        prop_assume!(lever > 0.05);
        prop_assert!(grasp_error > 1e-6, "eq. 2.12 kept the grasp under a {turn} rad turn");
    }
}

#[test]
fn planned_relative_pose_is_constant_while_the_master_turns() {
    let cell = Cell::load(cells_dir().join("four-arm-carry.toml")).unwrap();
    let p = plan(&cell).unwrap();
    let m = cell.index_of("m").unwrap();
    // The master really turns ≥ 45° about the vertical.
    let first = p.times.iter().position(|t| *t >= 0.0).unwrap();
    let turn = p.arms[m].world[first]
        .rotation
        .angle_to(&p.arms[m].world.last().unwrap().rotation);
    assert!(turn >= 45f64.to_radians() - 1e-9, "turn {turn}");
    for (i, arm) in p.arms.iter().enumerate() {
        if i == m {
            continue;
        }
        let x0 = p.arms[m].world[first].inverse() * arm.world[first];
        for k in first..p.times.len() {
            let x = p.arms[m].world[k].inverse() * arm.world[k];
            assert_close(&x, &x0, 1e-9, &format!("{} at t = {}", arm.id, p.times[k]));
        }
    }
}

#[test]
fn circle_geometry_on_the_board() {
    let cell = Cell::load(cells_dir().join("paper-circle.toml")).unwrap();
    let p = plan(&cell).unwrap();
    let (m, s) = (cell.index_of("r2").unwrap(), cell.index_of("r1").unwrap());
    let center = match &cell.arms[s].role {
        armada_motion::Role::Slave {
            coupling: armada_motion::coupling::Coupling::Circle { center, .. },
            ..
        } => *center,
        other => panic!("{other:?}"),
    };
    let first = p.times.iter().position(|t| *t >= 0.0).unwrap();
    let mut angle_travelled = 0.0;
    let mut last_angle: Option<f64> = None;
    for k in first..p.times.len() {
        // The pen in the circle's frame: on the circle, in its plane, attitude of the centre.
        let x = center.inverse() * p.arms[m].world[k].inverse() * p.arms[s].world[k];
        let v = x.translation.vector;
        assert!(v.z.abs() < 1e-9, "off the board plane by {}", v.z);
        assert!(
            ((v.x * v.x + v.y * v.y).sqrt() - 0.2).abs() < 1e-9,
            "radius {v}"
        );
        assert!(
            x.rotation.angle() < 1e-9,
            "pen tilted by {}",
            x.rotation.angle()
        );
        let a = v.y.atan2(v.x);
        if let Some(l) = last_angle {
            let mut d = a - l;
            if d < -std::f64::consts::PI {
                d += std::f64::consts::TAU;
            }
            angle_travelled += d;
        }
        last_angle = Some(a);
    }
    // Two turns, counter-clockwise in the circle frame.
    assert!(
        (angle_travelled - 2.0 * std::f64::consts::TAU).abs() < 1e-6,
        "{angle_travelled}"
    );
}

#[test]
fn slave_approaches_its_first_constrained_pose_while_the_master_waits() {
    let cell = Cell::load(cells_dir().join("paper-circle.toml")).unwrap();
    let p = plan(&cell).unwrap();
    assert!(p.approach > 0.0);
    let (m, s) = (cell.index_of("r2").unwrap(), cell.index_of("r1").unwrap());
    let first = p.times.iter().position(|t| *t >= 0.0).unwrap();
    assert!(first > 0 && p.times[0] < 0.0);
    assert!((p.times[0] + p.approach).abs() < 1e-9);
    // The master holds its home through the approach.
    for k in 0..first {
        assert_eq!(p.arms[m].joints[k], cell.arms[m].home);
    }
    // The slave starts at home and arrives exactly on its constrained pose, at rest.
    assert_eq!(p.arms[s].joints[0], cell.arms[s].home);
    let q_last = &p.arms[s].joints[first - 1];
    let q_first = &p.arms[s].joints[first];
    for (a, b) in q_last.iter().zip(q_first) {
        assert!(
            (a - b).abs() < 1e-6,
            "approach does not end on the path: {a} vs {b}"
        );
    }
    // Joint-space approach within the velocity limits.
    let joints = cell.arms[s].chain().joints();
    for k in 1..first {
        for (j, joint) in joints.iter().enumerate() {
            let v = (p.arms[s].joints[k][j] - p.arms[s].joints[k - 1][j]).abs() / cell.period;
            assert!(v <= joint.limits.velocity);
        }
    }
}
