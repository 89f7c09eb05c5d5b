//! Relative paths in time (issue #16): a waypoint path (`kind = "path"`) lies on its polyline
//! or its corner arcs, visits the waypoints in order, starts on the first and ends on the last,
//! and never runs faster than its speed (which it holds on straight parts) — for random
//! waypoint sets; recorded paths (`kind = "csv"`) load with line-numbered errors; both plan,
//! with the master waiting for a longer path only when told to.

use std::path::PathBuf;

use armada_motion::coupling::{PathSpec, WaypointPath, path_time};
use armada_motion::plan::Setup;
use armada_motion::{Cell, MotionError, Role, output};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;

use crate::common::*;

/// One piece of the expected geometry, built from the waypoints alone.
enum Expected {
    /// Along segment `k` (waypoint k to k + 1), between distances `s0` and `s1` from its start.
    Line { k: usize, s0: f64, s1: f64 },
    /// The arc rounding interior waypoint `k`, tangent to both segments `a` from it.
    Arc {
        k: usize,
        a: f64,
        center: Vector3<f64>,
        radius: f64,
    },
}

/// The programmed path as the issue states it: straight parts of the polyline and, with
/// `offsets[k - 1] = a > 0`, an arc tangent to both segments `a` from waypoint `k`.
struct Reference {
    points: Vec<Isometry3<f64>>,
    pieces: Vec<Expected>,
}

fn position(p: &Isometry3<f64>) -> Vector3<f64> {
    p.translation.vector
}

impl Reference {
    fn new(points: &[Isometry3<f64>], offsets: &[f64]) -> Reference {
        let n = points.len();
        let a_at = |k: usize| {
            if k == 0 || k + 1 == n {
                0.0
            } else {
                offsets[k - 1]
            }
        };
        let mut pieces = Vec::new();
        for k in 0..n - 1 {
            let len = (position(&points[k + 1]) - position(&points[k])).norm();
            pieces.push(Expected::Line {
                k,
                s0: a_at(k),
                s1: len - a_at(k + 1),
            });
            let a = a_at(k + 1);
            if a > 0.0 {
                let p = position(&points[k + 1]);
                let d1 = (p - position(&points[k])).normalize();
                let d2 = (position(&points[k + 2]) - p).normalize();
                let turn = d1.dot(&d2).clamp(-1.0, 1.0).acos();
                // The centre lies on the corner's bisector, a / sin(turn / 2) from the corner.
                let center = p + (d2 - d1).normalize() * (a / (0.5 * turn).sin());
                pieces.push(Expected::Arc {
                    k: k + 1,
                    a,
                    center,
                    radius: a / (0.5 * turn).tan(),
                });
            }
        }
        Reference {
            points: points.to_vec(),
            pieces,
        }
    }

    fn orientation(&self, k: usize, f: f64) -> UnitQuaternion<f64> {
        self.points[k]
            .rotation
            .slerp(&self.points[k + 1].rotation, f.clamp(0.0, 1.0))
    }

    fn len(&self, k: usize) -> f64 {
        (position(&self.points[k + 1]) - position(&self.points[k])).norm()
    }

    /// Distance of the pose `pose` from piece `i` (m) and the orientation the path has there
    /// (on a turn-only segment: the nearest one on its turn).
    fn distance(&self, i: usize, pose: &Isometry3<f64>) -> (f64, UnitQuaternion<f64>) {
        let x = &position(pose);
        match &self.pieces[i] {
            Expected::Line { k, s0, s1 } => {
                let p0 = position(&self.points[*k]);
                if self.len(*k) <= 1e-9 {
                    let (q0, q1) = (&self.points[*k].rotation, &self.points[k + 1].rotation);
                    let f = q0.angle_to(&pose.rotation) / q0.angle_to(q1);
                    return ((p0 - x).norm(), self.orientation(*k, f));
                }
                let d = (position(&self.points[k + 1]) - p0).normalize();
                let s = (x - p0).dot(&d).clamp(*s0, *s1);
                (
                    (p0 + d * s - x).norm(),
                    self.orientation(*k, s / self.len(*k)),
                )
            }
            Expected::Arc {
                k,
                a,
                center,
                radius,
            } => {
                let p = position(&self.points[*k]);
                let d1 = (p - position(&self.points[k - 1])).normalize();
                let d2 = (position(&self.points[k + 1]) - p).normalize();
                let normal = d1.cross(&d2).normalize();
                let (t1, t2) = (p - d1 * *a - center, p + d2 * *a - center);
                let arc = t1.angle(&t2);
                let v = x - center;
                let h = v.dot(&normal);
                let w = v - normal * h;
                let (from_t1, from_t2) = (w.angle(&t1), w.angle(&t2));
                let sigma = if from_t1 <= arc + 1e-12 && from_t2 <= arc + 1e-12 {
                    from_t1 / arc
                } else if from_t1 < from_t2 {
                    0.0
                } else {
                    1.0
                };
                let on = center
                    + (UnitQuaternion::from_axis_angle(
                        &nalgebra::Unit::new_normalize(normal),
                        sigma * arc,
                    ) * t1);
                // Orientation: from `a` before the corner to `a` after it, on the polyline's.
                let d = a * (2.0 * sigma - 1.0);
                let rot = if d < 0.0 {
                    self.orientation(k - 1, 1.0 + d / self.len(k - 1))
                } else {
                    self.orientation(*k, d / self.len(*k))
                };
                // The bisector's centre is the tangent circle's.
                assert!((t1.norm() - radius).abs() < 1e-12 && (t2.norm() - radius).abs() < 1e-12);
                ((on - x).norm(), rot)
            }
        }
    }
}

/// Checks every "must hold" of the issue on `path` sampled every `dt` s; returns the largest
/// distance from the programmed path seen.
fn check_path(path: &WaypointPath, dt: f64) -> f64 {
    let spec = path.spec();
    let points = path.points();
    let reference = Reference::new(points, &path.corner_offsets());
    // Starts on the first waypoint, ends on the last.
    assert_eq!(path.at(0.0), points[0]);
    assert_eq!(path.at(path.duration()), *points.last().unwrap());

    let n = (path.duration() / dt).ceil() as usize;
    let mut piece = 0;
    let mut worst: f64 = 0.0;
    let mut nearest = vec![f64::INFINITY; points.len()];
    let mut prev: Option<Vector3<f64>> = None;
    for i in 0..=n {
        let t = (i as f64 * dt).min(path.duration());
        let x = path.at(t);
        let p = position(&x);
        // On the programmed path, in order: the first piece from the current one on that the
        // sample lies on (position and orientation) is where the path is now.
        let found = (piece..reference.pieces.len()).find(|&j| {
            let (d, rot) = reference.distance(j, &x);
            d <= 1e-6 && rot.angle_to(&x.rotation) <= 1e-6
        });
        let Some(j) = found else {
            let (d, rot) = reference.distance(piece, &x);
            panic!(
                "t = {t}: {d} m / {} rad off piece {piece} (of {}), spec {spec:?}",
                rot.angle_to(&x.rotation),
                reference.pieces.len()
            );
        };
        piece = j;
        worst = worst.max(reference.distance(j, &x).0);
        for (k, w) in points.iter().enumerate() {
            nearest[k] = nearest[k].min((p - position(w)).norm());
        }
        if let Some(q) = prev {
            let v = (p - q).norm() / dt;
            assert!(
                v <= spec.speed * (1.0 + 1e-9),
                "t = {t}: {v} m/s > {}",
                spec.speed
            );
        }
        prev = Some(p);
    }
    assert_eq!(piece, reference.pieces.len() - 1, "ends on the last piece");
    // Passes within `blend` of each waypoint (through it when there is no arc).
    for (k, d) in nearest.iter().enumerate() {
        let a = if k == 0 || k + 1 == points.len() {
            0.0
        } else {
            path.corner_offsets()[k - 1]
        };
        let bound = if a > 0.0 { spec.blend } else { 1e-6 };
        assert!(
            *d <= bound + 1e-9,
            "waypoint {k}: nearest {d} m, bound {bound}"
        );
    }
    worst
}

/// Speed at `t` by central differences, m/s.
fn speed_at(path: &WaypointPath, t: f64) -> f64 {
    let h = 1e-6;
    (position(&path.at(t + h)) - position(&path.at(t - h))).norm() / (2.0 * h)
}

fn pose_of(x: f64, y: f64, z: f64, r: f64, p: f64, w: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, p, w),
    )
}

fn waypoints() -> impl Strategy<Value = Vec<Isometry3<f64>>> {
    prop::collection::vec(
        (
            -0.05..0.05f64,
            -0.05..0.05f64,
            -0.05..0.05f64,
            -0.5..0.5f64,
            -0.5..0.5f64,
            -0.5..0.5f64,
        ),
        3..=6,
    )
    .prop_map(|v| {
        v.into_iter()
            .map(|(x, y, z, r, p, w)| pose_of(x, y, z, r, p, w))
            .collect::<Vec<_>>()
    })
    .prop_filter("segments of at least 5 mm", |pts| {
        pts.windows(2)
            .all(|w| (position(&w[1]) - position(&w[0])).norm() >= 0.005)
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(40))]

    #[test]
    fn stopping_paths_run_the_polyline_at_their_speed(
        points in waypoints(),
        speed in 0.05..0.2f64,
        accel in 0.1..2.0f64,
    ) {
        let path = WaypointPath::new(PathSpec {
            points: points.clone(),
            speed,
            angular_speed: None,
            accel,
            blend: 0.0,
        })
        .unwrap();
        check_path(&path, 5e-4);
        // Each segment its own trapezoid, one after the other; at speed mid-segment when the
        // segment is long enough to cruise.
        let mut start = 0.0;
        for w in points.windows(2) {
            let len = (position(&w[1]) - position(&w[0])).norm();
            let cruise = len * accel >= speed * speed;
            let duration = if cruise {
                len / speed + speed / accel
            } else {
                2.0 * (len / accel).sqrt()
            };
            // At rest on the waypoint between two segments.
            prop_assert!((position(&path.at(start)) - position(&w[0])).norm() < 1e-12);
            if cruise {
                let v = speed_at(&path, start + 0.5 * duration);
                prop_assert!((v - speed).abs() <= 1e-6 * speed, "{} vs {}", v, speed);
            }
            start += duration;
        }
        prop_assert!((path.duration() - start).abs() < 1e-9);
    }

    #[test]
    fn blended_paths_round_corners_without_slowing(
        points in waypoints(),
        speed in 0.05..0.2f64,
        accel in 0.1..2.0f64,
        blend in 0.001..0.03f64,
    ) {
        let path = WaypointPath::new(PathSpec {
            points: points.clone(),
            speed,
            angular_speed: None,
            accel,
            blend,
        })
        .unwrap();
        check_path(&path, 5e-4);
        // One run over the blended length (no corner of random points is straight or a
        // reversal): the speed profile ramps once at each end only.
        let offsets = path.corner_offsets();
        prop_assume!(offsets.iter().all(|a| *a > 0.0));
        let mut length = 0.0;
        for (k, w) in points.windows(2).enumerate() {
            length += (position(&w[1]) - position(&w[0])).norm();
            if k + 2 < points.len() {
                let a = offsets[k];
                prop_assert!(a <= blend + 1e-15);
                let d1 = (position(&w[1]) - position(&w[0])).normalize();
                let d2 = (position(&points[k + 2]) - position(&w[1])).normalize();
                let turn = d1.dot(&d2).clamp(-1.0, 1.0).acos();
                length += a / (0.5 * turn).tan() * turn - 2.0 * a;
            }
        }
        prop_assume!(length * accel >= speed * speed);
        prop_assert!((path.duration() - (length / speed + speed / accel)).abs() < 1e-9);
        // At speed everywhere between the ramps, corners included.
        let ramp = speed / accel;
        let steps = 50;
        for i in 0..=steps {
            let t = ramp + 1e-5 + (path.duration() - 2.0 * ramp - 2e-5) * f64::from(i) / f64::from(steps);
            let v = speed_at(&path, t);
            prop_assert!((v - speed).abs() <= 1e-5 * speed, "t = {}: {} vs {}", t, v, speed);
        }
    }
}

#[test]
fn turn_only_segments_run_at_the_angular_speed() {
    let points = vec![
        pose_of(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        pose_of(0.05, 0.0, 0.0, 0.0, 0.0, 0.0),
        pose_of(0.05, 0.0, 0.0, 0.0, 0.0, 0.6),
        pose_of(0.05, 0.05, 0.0, 0.0, 0.0, 0.6),
    ];
    let path = WaypointPath::new(PathSpec {
        points,
        speed: 0.05,
        angular_speed: Some(0.3),
        accel: 0.5,
        blend: 0.01,
    })
    .unwrap();
    // Corners next to a turn are not rounded: the path stops, turns, and goes on.
    assert_eq!(path.corner_offsets(), vec![0.0, 0.0]);
    check_path(&path, 5e-4);
    // 1.1 s for each 50 mm; the turn: 0.6 rad at 0.3 rad/s, ramped in the same 0.1 s.
    assert!((path.duration() - (1.1 + 2.1 + 1.1)).abs() < 1e-9);
    let mut worst: f64 = 0.0;
    let dt = 1e-3;
    let mut t = 1.1;
    while t < 3.2 {
        let w = path.at(t).rotation.angle_to(&path.at(t + dt).rotation) / dt;
        worst = worst.max(w);
        t += dt;
    }
    assert!(worst <= 0.3 * (1.0 + 1e-9), "{worst}");
    assert!((worst - 0.3).abs() < 1e-6, "{worst}");
}

/// seam.toml with its coupling replaced by `coupling` (a TOML line or block), in a temp dir,
/// with `extra` files written next to it.
fn seam_with(name: &str, coupling: &str, extra: &[(&str, &str)]) -> PathBuf {
    let text = std::fs::read_to_string(cells_dir().join("seam.toml")).unwrap();
    let at = text.find("\ncoupling = ").unwrap();
    let text = format!(
        "{}\n{coupling}\n",
        text[..at].replace("../../agents", root().join("agents").to_str().unwrap())
    );
    let path = temp_cell(name, &text);
    for (file, body) in extra {
        std::fs::write(path.parent().unwrap().join(file), body).unwrap();
    }
    path
}

#[test]
fn the_seam_cell_plans_its_seam_in_the_parts_frame() {
    let cell = Cell::load(cells_dir().join("seam.toml")).unwrap();
    let plan = armada_motion::plan(&cell).unwrap();
    assert_eq!(plan.time_scale, 1.0);
    let i = cell.index_of("r1").unwrap();
    let Role::Slave { coupling, .. } = &cell.arms[i].role else {
        panic!("r1 is the slave")
    };
    let armada_motion::coupling::Coupling::Path { path, wait } = coupling else {
        panic!("{coupling:?}")
    };
    assert!(!wait);
    assert_eq!(path.points().len(), 4);
    assert!(path.duration() < 10.0);
    check_path(path, 5e-4);
    // The commanded relative poses (what `armada plan` writes) are the path at each time.
    let relative = output::relative_poses(&cell, &plan, i).unwrap();
    let mut prev: Option<(f64, Vector3<f64>)> = None;
    for (k, t) in plan.times.iter().enumerate().filter(|(_, t)| **t >= 0.0) {
        assert_close(&relative[k], &path.at(*t), 1e-9, "relative pose");
        let p = position(&relative[k]);
        if let Some((tp, q)) = prev {
            let v = (p - q).norm() / (t - tp);
            assert!(v <= 0.02 * (1.0 + 1e-6), "t = {t}: {v} m/s");
        }
        prev = Some((*t, p));
    }
    // The part turns 60° about its own axis, and the slave's TCP turns with it.
    let m = &plan.arms[cell.master].tcp;
    let turned = m[0].rotation.angle_to(&m[m.len() - 1].rotation);
    assert!(
        (turned - std::f64::consts::FRAC_PI_3).abs() < 1e-9,
        "{turned}"
    );
    assert!(
        plan.summary
            .iter()
            .all(|s| s.max_relative_position_error < 1e-9)
    );
}

#[test]
fn a_path_longer_than_the_task_fails_preflight_unless_the_master_waits() {
    let slow = "coupling = { kind = \"path\", speed = 0.01, points = [ { xyz = [-0.03, -0.03, 0.0], rpy = [3.141592653589793, 0.0, 0.0] }, { xyz = [0.03, -0.03, 0.0], rpy = [3.141592653589793, 0.0, 0.0] }, { xyz = [0.03, 0.03, 0.0], rpy = [3.141592653589793, 0.0, 0.0] }, { xyz = [-0.03, 0.03, 0.0], rpy = [3.141592653589793, 0.0, 0.0] } ]";
    let cell = Cell::load(seam_with("seam-slow", &format!("{slow} }}"), &[])).unwrap();
    match Setup::new(&cell) {
        Err(e @ MotionError::PathTooLong { .. }) => {
            let MotionError::PathTooLong {
                ref arm,
                path,
                task,
            } = e
            else {
                unreachable!()
            };
            assert_eq!(arm, "r1");
            assert_eq!(task, 10.0);
            // 180 mm at 10 mm/s, three stops with ramps of 0.2 s.
            assert!((path - 18.6).abs() < 1e-9, "{path}");
            assert!(e.to_string().contains("wait = true"), "{e}");
        }
        other => panic!("{other:?}"),
    }
    let cell = Cell::load(seam_with(
        "seam-wait",
        &format!("{slow}, wait = true }}"),
        &[],
    ))
    .unwrap();
    let plan = armada_motion::plan(&cell).unwrap();
    let end = *plan.times.last().unwrap();
    assert!((18.6..18.6 + cell.period).contains(&end), "{end}");
    // The master holds its last pose from the end of its task; the slave ends its path.
    let m = &plan.arms[cell.master].tcp;
    let at_ten = plan.times.iter().position(|t| *t >= 10.0).unwrap();
    for pose in &m[at_ten..] {
        assert_close(pose, &m[m.len() - 1], 1e-12, "master holds");
    }
    let relative = output::relative_poses(&cell, &plan, 1).unwrap();
    let setup = Setup::new(&cell).unwrap();
    let Some(armada_motion::coupling::Relative::Path(path)) = &setup.relative[1] else {
        panic!("a path")
    };
    assert_close(
        &relative[relative.len() - 1],
        path.points().last().unwrap(),
        1e-9,
        "slave ends on the last waypoint",
    );
    assert!((setup.duration() - 18.6).abs() < 1e-9);
}

#[test]
fn the_relative_path_runs_on_phase_time_at_time_scale_one() {
    assert_eq!(path_time(3.0, 2.0), 1.5);
    assert_eq!(path_time(-1.0, 1.0), 0.0);
    assert_eq!(path_time(3.0, f64::NAN), 3.0);
    let cell = Cell::load(cells_dir().join("seam.toml")).unwrap();
    let setup = Setup::new(&cell).unwrap();
    let (t, u) = setup.clock(5.0, 2.0);
    assert_eq!(t, 2.5);
    assert_eq!(u, setup.path.sample(5.0, 2.0).progress);
}

const CSV: &str = "t,x,y,z,qw,qx,qy,qz\n0.0,-0.03,-0.03,0,0,1,0,0\n4.0,0.03,-0.03,0,0,1,0,0\n8.0,0.03,0.03,0,0,1,0,0\n";

#[test]
fn a_recorded_path_beside_the_cell_plans() {
    let path = seam_with(
        "seam-csv",
        "coupling = { kind = \"csv\", file = \"seam.csv\" }",
        &[("seam.csv", CSV)],
    );
    let cell = Cell::load(&path).unwrap();
    let plan = armada_motion::plan(&cell).unwrap();
    let relative = output::relative_poses(&cell, &plan, 1).unwrap();
    let at = |t: f64| {
        plan.times
            .iter()
            .position(|x| (x - t).abs() < 1e-9)
            .unwrap()
    };
    let x = |p: f64, q: f64| {
        Isometry3::from_parts(
            Translation3::new(p, q, 0.0),
            UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
        )
    };
    assert_close(&relative[at(0.0)], &x(-0.03, -0.03), 1e-9, "row 1");
    assert_close(&relative[at(2.0)], &x(0.0, -0.03), 1e-9, "between rows");
    assert_close(&relative[at(8.0)], &x(0.03, 0.03), 1e-9, "row 3");
    // After the last row it holds.
    assert_close(&relative[relative.len() - 1], &x(0.03, 0.03), 1e-9, "held");
}

#[test]
fn a_bad_recorded_path_names_its_line() {
    let bad = CSV.replace("4.0,0.03", "4.0,0.0x3");
    let path = seam_with(
        "seam-csv-bad",
        "coupling = { kind = \"csv\", file = \"seam.csv\" }",
        &[("seam.csv", &bad)],
    );
    match Cell::load(&path) {
        Err(e @ MotionError::PathFile { line: 3, .. }) => {
            assert!(e.to_string().contains("seam.csv:3: `x`"), "{e}");
        }
        other => panic!("{other:?}"),
    }
    let path = seam_with(
        "seam-csv-missing",
        "coupling = { kind = \"csv\", file = \"nowhere.csv\" }",
        &[],
    );
    match Cell::load(&path) {
        Err(MotionError::CellInvalid { key, line, .. }) => {
            assert_eq!(key, "arm \"r1\".coupling.file");
            assert!(line.is_some());
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn path_keys_are_checked_with_file_line_and_key() {
    let same = "coupling = { kind = \"path\", speed = 0.02, points = [ { xyz = [0.0, 0.0, 0.0] }, { xyz = [0.0, 0.0, 0.0] } ] }";
    match Cell::load(seam_with("seam-same", same, &[])) {
        Err(e @ MotionError::CellInvalid { .. }) => {
            let text = e.to_string();
            assert!(text.contains("seam-same.toml:"), "{text}");
            assert!(text.contains("coupling.points[1]"), "{text}");
        }
        other => panic!("{other:?}"),
    }
    let typo = "coupling = { kind = \"path\", sped = 0.02, points = [ { xyz = [0.0, 0.0, 0.0] }, { xyz = [0.1, 0.0, 0.0] } ] }";
    match Cell::load(seam_with("seam-typo", typo, &[])) {
        Err(e @ MotionError::CellSyntax { line, .. }) => {
            assert!(line > 0);
            assert!(e.to_string().contains("sped"), "{e}");
        }
        other => panic!("{other:?}"),
    }
    let negative = "coupling = { kind = \"path\", speed = 0.02, blend = -0.001, points = [ { xyz = [0.0, 0.0, 0.0] }, { xyz = [0.1, 0.0, 0.0] } ] }";
    match Cell::load(seam_with("seam-blend", negative, &[])) {
        Err(MotionError::CellInvalid { key, .. }) => assert_eq!(key, "arm \"r1\".coupling.blend"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_time_scaled_plan_slows_the_relative_path_with_the_group() {
    // Tight corners at 0.2 m/s: the slave's joint accelerations need the group slowed.
    let fast = "coupling = { kind = \"path\", speed = 0.2, blend = 0.001, points = [ { xyz = [-0.03, -0.03, 0.0], rpy = [3.141592653589793, 0.0, 0.0] }, { xyz = [0.03, -0.03, 0.0], rpy = [3.141592653589793, 0.0, 0.0] }, { xyz = [0.03, 0.03, 0.0], rpy = [3.141592653589793, 0.0, 0.0] }, { xyz = [-0.03, 0.03, 0.0], rpy = [3.141592653589793, 0.0, 0.0] } ] }";
    let cell = Cell::load(seam_with("seam-fast", fast, &[])).unwrap();
    let plan = armada_motion::plan(&cell).unwrap();
    assert!(plan.time_scale > 1.05, "{}", plan.time_scale);
    let setup = Setup::new(&cell).unwrap();
    let Some(armada_motion::coupling::Relative::Path(path)) = &setup.relative[1] else {
        panic!("a path")
    };
    let relative = output::relative_poses(&cell, &plan, 1).unwrap();
    for (k, t) in plan.times.iter().enumerate().filter(|(_, t)| **t >= 0.0) {
        let want = path.at(t / plan.time_scale);
        assert_close(&relative[k], &want, 1e-9, "scaled relative pose");
    }
    // Its relative speed is the programmed one divided by the scale.
    let (k, _) = plan
        .times
        .iter()
        .enumerate()
        .find(|(_, t)| **t >= 0.5 * path.duration() * plan.time_scale)
        .unwrap();
    let v =
        (relative[k + 1].translation.vector - relative[k].translation.vector).norm() / cell.period;
    assert!((v - 0.2 / plan.time_scale).abs() < 1e-6, "{v}");
}
