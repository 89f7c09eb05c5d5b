//! Preflight clearance between arms: a plan that drives one arm into another is refused with
//! both arms, both links, the time and the distance; a clear one reports each pair's least
//! distance in `summary.json`.

use armada_motion::{Cell, Contact, MotionError, plan, preflight};

use crate::common::*;

const HOME: &str = "[0.0, 0.069833094868, 0.146458654673, 0.0, 1.354504577253, -3.14159265359]";

/// Two IRB 2600, "m" at the origin and "s" at `s_base` (a TOML pose), `s` carrying with `m`;
/// `m` moves its TCP to `to` (xyz, in its base) over 2 s.
fn pair(name: &str, s_base: &str, to: &str, extra: &str) -> Cell {
    let urdf = robot("abb_irb2600_12_165.urdf");
    let text = format!(
        "name = \"{name}\"\nperiod = 0.005\n{extra}\n\
         [[arm]]\nid = \"m\"\nurdf = \"{urdf}\"\nhome = {HOME}\n\
         task = [ {{ to = {{ xyz = {to}, rpy = [3.141592653589793, 0.0, 0.0] }}, duration = 2.0 }} ]\n\
         [[arm]]\nid = \"s\"\nurdf = \"{urdf}\"\nbase = {s_base}\nhome = {HOME}\n\
         follows = \"m\"\ncoupling = {{ kind = \"rigid\" }}\n"
    );
    Cell::load(temp_cell(name, &text)).unwrap()
}

#[test]
fn arms_standing_in_each_other_are_refused_naming_both_links_the_time_and_the_distance() {
    // The bases' drums (r 0.30 m) overlap at 0.5 m apart.
    let cell = pair(
        "clearance-overlap",
        "{ xyz = [0.0, 0.5, 0.0] }",
        "[1.0, 0.1, 0.9]",
        "",
    );
    let e = preflight(&cell, None).unwrap_err();
    match &e {
        MotionError::Clearance(c) => {
            let Contact {
                a,
                link_a,
                b,
                link_b,
                obstacle,
                time,
                distance,
                clearance,
            } = c.as_ref();
            assert!(!obstacle);
            assert_eq!((a.as_str(), b.as_str()), ("m", "s"));
            assert_eq!(
                (link_a.as_str(), link_b.as_str()),
                ("base_link", "base_link")
            );
            assert_eq!(*distance, 0.0);
            assert_eq!(*clearance, armada_motion::cell::DEFAULT_CLEARANCE);
            assert!(*time <= 0.0, "{time}");
        }
        other => panic!("expected a clearance refusal, got {other}"),
    }
    let text = e.to_string();
    for part in ["`m`", "`s`", "base_link", "clearance 0.02"] {
        assert!(text.contains(part), "{text}");
    }
}

#[test]
fn a_clearance_of_zero_turns_the_check_off() {
    let cell = pair(
        "clearance-off",
        "{ xyz = [0.0, 0.5, 0.0] }",
        "[1.0, 0.1, 0.9]",
        "clearance = 0.0",
    );
    let p = preflight(&cell, None).unwrap();
    assert!(p.clearance.is_empty(), "{:?}", p.clearance);
}

#[test]
fn a_pair_closer_than_the_cells_clearance_is_refused_at_the_first_sample_under_it() {
    // Side by side 1.2 m apart: clear of the default clearance.
    let open = pair(
        "clearance-open",
        "{ xyz = [0.0, 1.2, 0.0] }",
        "[1.0, 0.1, 0.9]",
        "",
    );
    let clear = preflight(&open, None).unwrap();
    // The least distance of any pair (the arms', or an arm's own bodies').
    let start = clear
        .clearance
        .iter()
        .map(|c| c.min_distance)
        .fold(f64::INFINITY, f64::min);
    assert!(start > 0.02, "{start}");
    // The same cell with a clearance wider than that least distance: refused, at the first
    // sample that comes under it.
    let strict = pair(
        "clearance-strict",
        "{ xyz = [0.0, 1.2, 0.0] }",
        "[1.0, 0.1, 0.9]",
        &format!("clearance = {}", start + 0.01),
    );
    match preflight(&strict, None).unwrap_err() {
        MotionError::Clearance(c) => {
            let d = c.distance;
            assert!(d < start + 0.01 && d >= start - 1e-12, "{d}")
        }
        other => panic!("expected a clearance refusal, got {other}"),
    }
}

#[test]
fn summary_json_lists_each_pairs_least_distance() {
    let cell = pair(
        "clearance-summary",
        "{ xyz = [0.0, 1.2, 0.0] }",
        "[1.0, 0.1, 0.9]",
        "",
    );
    let p = plan(&cell).unwrap();
    let dir = std::env::temp_dir().join(format!("armada-clearance-{}", std::process::id()));
    armada_motion::output::write_plan(&cell, &p, &dir).unwrap();
    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let c = v["clearance"].as_array().unwrap();
    // m with itself, m with s, s with itself.
    let pairs: Vec<(&str, &str)> = c
        .iter()
        .map(|e| (e["a"].as_str().unwrap(), e["b"].as_str().unwrap()))
        .collect();
    assert_eq!(pairs, [("m", "m"), ("m", "s"), ("s", "s")]);
    for e in c {
        let d = e["min_distance"].as_f64().unwrap();
        assert!(d > 0.02 && d < 1.2, "{d}");
        assert!(e["t"].as_f64().unwrap().is_finite());
        assert_eq!(e["links"].as_array().unwrap().len(), 2);
    }
}

#[test]
fn a_negative_clearance_is_refused_naming_the_key() {
    let urdf = robot("abb_irb2600_12_165.urdf");
    let text = format!(
        "name = \"c\"\nperiod = 0.005\nclearance = -0.1\n[[arm]]\nid = \"m\"\nurdf = \"{urdf}\"\nhome = {HOME}\n\
         task = [ {{ to = {{ xyz = [1.0, 0.1, 0.9], rpy = [3.141592653589793, 0.0, 0.0] }}, duration = 2.0 }} ]\n"
    );
    let e = Cell::load(temp_cell("clearance-negative", &text)).unwrap_err();
    assert!(e.to_string().contains("clearance"), "{e}");
}

/// The clear pair of the tests above with `extra` before the arms (top-level keys, obstacle
/// tables) and `m_extra` in m's table.
fn pair_with(name: &str, extra: &str, m_extra: &str) -> Result<Cell, MotionError> {
    let urdf = robot("abb_irb2600_12_165.urdf");
    let text = format!(
        "name = \"{name}\"\nperiod = 0.005\n{extra}\n\
         [[arm]]\nid = \"m\"\nurdf = \"{urdf}\"\nhome = {HOME}\n{m_extra}\n\
         task = [ {{ to = {{ xyz = [1.0, 0.1, 0.9], rpy = [3.141592653589793, 0.0, 0.0] }}, duration = 2.0 }} ]\n\
         [[arm]]\nid = \"s\"\nurdf = \"{urdf}\"\nbase = {{ xyz = [0.0, 1.2, 0.0] }}\nhome = {HOME}\n\
         follows = \"m\"\ncoupling = {{ kind = \"rigid\" }}\n"
    );
    Cell::load(temp_cell(name, &text))
}

/// A ball 0.1 m in radius whose top is 0.18 m under the master's flange at the end of its move.
const POST: &str = "[[obstacle]]\nid = \"post\"\nsphere = 0.1\npose = { xyz = [1.0, 0.1, 0.62] }";
/// A 0.2 m rod out of the master's flange (along its tool0 z): it reaches 0.02 m into the ball.
const ROD: &str = "tool_geometry = [ { cylinder = { radius = 0.02, length = 0.2 }, origin = { xyz = [0.0, 0.0, 0.1] } } ]";

#[test]
fn an_obstacle_under_the_flange_is_cleared_and_listed_with_its_pair() {
    let cell = pair_with("clearance-post", POST, "").unwrap();
    let p = preflight(&cell, None).unwrap();
    let post: Vec<_> = p.clearance.iter().filter(|c| c.b == "post").collect();
    assert_eq!(post.len(), 2, "{:?}", p.clearance);
    let m = post.iter().find(|c| c.a == "m").unwrap();
    assert_eq!(m.links[1], "post");
    // The wrist's sphere (r 0.10 about joint 5, 0.085 m above the flange) comes lowest: its
    // bottom at z 0.885 is 0.165 m above the ball's top at the end of the move.
    assert_eq!(m.links[0], "link_5", "{m:?}");
    assert!((m.min_distance - 0.165).abs() < 2e-3, "{m:?}");
    assert!((m.t - 2.0).abs() < 0.05, "{m:?}");
}

#[test]
fn a_tool_that_reaches_into_an_obstacle_is_refused_naming_the_tool_and_the_obstacle() {
    let cell = pair_with("clearance-rod", POST, ROD).unwrap();
    let e = preflight(&cell, None).unwrap_err();
    let MotionError::Clearance(c) = &e else {
        panic!("expected a clearance refusal, got {e}");
    };
    assert_eq!((c.a.as_str(), c.link_a.as_str()), ("m", "tool"));
    assert!(c.obstacle && c.b == "post", "{c:?}");
    // Refused on the way down, at the first sample under the clearance.
    assert!(c.time > 0.0 && c.time < 2.0, "{}", c.time);
    assert!(c.distance < 0.02, "{}", c.distance);
    let text = e.to_string();
    eprintln!("{text}");
    assert!(
        text.contains("arm `m` (link `tool`) and obstacle `post`"),
        "{text}"
    );
}

#[test]
fn an_allowed_contact_is_not_measured() {
    let allow = format!("allow = [[\"post\", \"m:tool\"]]\n{POST}");
    let cell = pair_with("clearance-allow", &allow, ROD).unwrap();
    let p = preflight(&cell, None).unwrap();
    let m = p
        .clearance
        .iter()
        .find(|c| c.a == "m" && c.b == "post")
        .unwrap();
    // What is left is the flange's distance; the rod's contact is not measured.
    assert_ne!(m.links[0], "tool", "{m:?}");
    assert!(m.min_distance > 0.1, "{m:?}");
}

#[test]
fn bad_geometry_in_the_cell_is_refused_naming_the_key() {
    let cases = [
        (
            "[[obstacle]]\nid = \"x\"\npose = { xyz = [1.0, 0.0, 0.0] }",
            "",
            "needs one of",
        ),
        (
            "[[obstacle]]\nid = \"x\"\nsphere = 0.1\nbox = [0.1, 0.1, 0.1]",
            "",
            "more than one",
        ),
        (
            "[[obstacle]]\nid = \"s\"\nsphere = 0.1",
            "",
            "already the id",
        ),
        (
            "[[obstacle]]\nid = \"x\"\nsphere = -0.1",
            "",
            "sphere radius",
        ),
        ("allow = [[\"m:tool\", \"nowhere\"]]", ROD, "`nowhere`"),
        (
            "",
            "tool_geometry = [ { capsule = { radius = 0.0, length = 0.1 } } ]",
            "tool_geometry",
        ),
    ];
    for (k, (extra, m_extra, needle)) in cases.iter().enumerate() {
        let e = pair_with(&format!("clearance-bad-{k}"), extra, m_extra).unwrap_err();
        assert!(e.to_string().contains(needle), "case {k}: {e}");
    }
}

#[test]
fn a_flange_the_wrist_turns_towards_its_own_forearm_is_refused_as_a_self_collision() {
    // The master tilts its tool 0.8 rad about y as it moves: joint 5 bends the flange towards
    // the forearm, 0.075 m apart at home and 0.037 m at the end. A clearance of 0.05 m lies
    // between.
    let urdf = robot("abb_irb2600_12_165.urdf");
    let text = |clearance: f64| {
        format!(
            "name = \"self\"\nperiod = 0.005\nclearance = {clearance}\n\
             [[arm]]\nid = \"m\"\nurdf = \"{urdf}\"\nhome = {HOME}\n\
             task = [ {{ to = {{ xyz = [1.0, 0.0, 0.9], rpy = [3.141592653589793, 0.8, 0.0] }}, duration = 3.0 }} ]\n"
        )
    };
    let cell = Cell::load(temp_cell("clearance-self", &text(0.05))).unwrap();
    let e = preflight(&cell, None).unwrap_err();
    let MotionError::Clearance(c) = &e else {
        panic!("expected a clearance refusal, got {e}");
    };
    assert_eq!((c.a.as_str(), c.b.as_str()), ("m", "m"), "{e}");
    assert_eq!(
        (c.link_a.as_str(), c.link_b.as_str()),
        ("link_4", "link_6"),
        "{e}"
    );
    assert!(!c.obstacle && c.time > 0.0 && c.time < 3.0, "{e}");
    // At the default clearance the same move passes, its least own distance in the summary.
    let cell = Cell::load(temp_cell("clearance-self-default", &text(0.02))).unwrap();
    let p = preflight(&cell, None).unwrap();
    let own = p
        .clearance
        .iter()
        .find(|c| c.a == "m" && c.b == "m")
        .unwrap();
    assert!(
        own.min_distance > 0.03 && own.min_distance < 0.05,
        "{own:?}"
    );
    assert_eq!(own.links, ["link_4".to_string(), "link_6".to_string()]);
}

#[test]
fn a_slowdown_under_the_clearance_is_refused_naming_the_key_and_defaults_to_5_cm() {
    let e = pair_with("slowdown-low", "clearance = 0.05\nslowdown = 0.03", "").unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("slowdown") && text.contains("at least the clearance, 0.05 m"),
        "{text}"
    );
    let cell = pair_with("slowdown-default", "", "").unwrap();
    assert_eq!(cell.slowdown, armada_motion::cell::DEFAULT_SLOWDOWN);
    assert_eq!(cell.slowdown, 0.05);
    // A clearance above the default slow-down distance raises it.
    let cell = pair_with("slowdown-raised", "clearance = 0.08", "").unwrap();
    assert_eq!(cell.slowdown, 0.08);
}

#[test]
fn the_run_time_proximity_finds_the_nearest_pair_within_a_distance_and_skips_what_it_does_not_know()
{
    use armada_motion::clearance::Proximity;
    // The bases 1.2 m apart; the ball under m's flange; s's home is its plan's first pose.
    let cell = pair_with("proximity", POST, "").unwrap();
    let (m, s) = (cell.index_of("m").unwrap(), cell.index_of("s").unwrap());
    let home = |i: usize| cell.arms[i].home.clone();
    let mut p = Proximity::new(&cell, m);
    assert!(!p.is_empty());
    // Everything: the nearest of s's bodies and the ball.
    let near = p
        .nearest(&cell, &home(m), f64::INFINITY, |i| {
            (i == s).then(|| cell.arms[s].home.as_slice())
        })
        .unwrap();
    assert!(near.distance > 0.0 && near.distance < 1.2, "{near:?}");
    // Not within 1 mm: nothing.
    let far = p.nearest(&cell, &home(m), 0.001, |i| {
        (i == s).then(|| cell.arms[s].home.as_slice())
    });
    assert_eq!(far, None);
    // With s's joints unknown only the ball is left; it is named as an obstacle.
    let ball = p.nearest(&cell, &home(m), f64::INFINITY, |_| None).unwrap();
    assert!(ball.obstacle && ball.other == "post", "{ball:?}");
    assert!(ball.distance >= near.distance);
    // Nothing to check when the clearance is off.
    let off = pair_with("proximity-off", "clearance = 0.0", "").unwrap();
    assert!(Proximity::new(&off, 0).is_empty());
}

#[test]
fn the_clearance_series_samples_each_pairs_distance_no_closer_than_its_least() {
    let cell = pair_with("series", POST, "").unwrap();
    let p = plan(&cell).unwrap();
    let series = armada_motion::clearance::series(&cell, &p, 50);
    // m with s, m with itself, m with the post, s with itself, s with the post.
    assert!(!series.is_empty());
    for s in &series {
        assert!(
            s.points.len() <= 51 && s.points.len() >= 2,
            "{}: {}",
            s.a,
            s.points.len()
        );
        let least = p
            .clearance
            .iter()
            .find(|c| c.a == s.a && c.b == s.b)
            .unwrap_or_else(|| panic!("{}–{} not in the summary", s.a, s.b));
        let sampled = s
            .points
            .iter()
            .map(|(_, d)| *d)
            .fold(f64::INFINITY, f64::min);
        assert!(
            sampled >= least.min_distance - 1e-12,
            "{}–{}: {sampled} < {}",
            s.a,
            s.b,
            least.min_distance
        );
        // The first and the last sample are in.
        assert_eq!(s.points.first().unwrap().0, p.times[0]);
        assert_eq!(s.points.last().unwrap().0, *p.times.last().unwrap());
    }
    // Off: nothing to draw.
    let off = pair_with("series-off", "clearance = 0.0", "").unwrap();
    assert!(armada_motion::clearance::series(&off, &plan(&off).unwrap(), 50).is_empty());
}

#[test]
fn arms_out_of_each_others_reach_are_not_watched_at_run_time() {
    use armada_motion::clearance::Proximity;
    use rand::{Rng, SeedableRng};
    let near = pair(
        "reach-near",
        "{ xyz = [0.0, 1.2, 0.0] }",
        "[1.0, 0.1, 0.9]",
        "",
    );
    assert_eq!(
        Proximity::new(&near, 0).arms(&near).collect::<Vec<_>>(),
        [1]
    );
    // The IRB 2600's bound is 2.24 m (its offsets added up, the tool and the bodies' radii):
    // 5 m apart, two can never come within the slowdown distance of each other.
    let far = pair(
        "reach-far",
        "{ xyz = [0.0, 5.0, 0.0] }",
        "[1.0, 0.1, 0.9]",
        "",
    );
    assert!(Proximity::new(&far, 0).is_empty());
    assert!(Proximity::new(&far, 1).is_empty());
    // The reach is an upper bound of every body's extent at any joint values.
    let arm = &far.arms[0];
    let reach = arm.collision.reach(arm.chain());
    assert!(reach > 1.0 && reach < 3.0, "{reach}");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut poses = Vec::new();
    for _ in 0..2000 {
        let q: Vec<f64> = arm
            .chain()
            .joints()
            .iter()
            .map(|j| rng.random_range(j.limits.lower..=j.limits.upper))
            .collect();
        arm.collision.poses(arm.chain(), &q, &mut poses);
        for (b, p) in arm.collision.bodies().iter().zip(&poses) {
            let extent = p.translation.vector.norm() + b.shape.bounding_radius();
            assert!(
                extent <= reach + 1e-9,
                "{} at {q:?}: {extent} > {reach}",
                b.link
            );
        }
    }
}

/// An OBJ of the eight corners of a cube of half-edge `half` about the origin.
fn cube_obj(half: f64) -> String {
    (0..8)
        .map(|i| {
            let c = |bit: usize| if i & bit == 0 { -half } else { half };
            format!("v {} {} {}\n", c(1), c(2), c(4))
        })
        .collect()
}

#[test]
fn a_urdf_with_a_collision_mesh_loads_lists_the_mesh_and_names_a_missing_one() {
    // The IRB 2600 with its last link's disc replaced by an OBJ mesh (a 0.1 m cube) beside it.
    let dir = std::env::temp_dir().join(format!("armada-motion-{}-mesh", std::process::id()));
    std::fs::create_dir_all(dir.join("meshes")).unwrap();
    std::fs::write(dir.join("meshes/wrist.obj"), cube_obj(0.05)).unwrap();
    let urdf = std::fs::read_to_string(robot("abb_irb2600_12_165.urdf"))
        .unwrap()
        .replace(
            r#"<geometry><cylinder radius="0.05" length="0.04"/></geometry>"#,
            r#"<geometry><mesh filename="meshes/wrist.obj"/></geometry>"#,
        );
    assert!(urdf.contains("wrist.obj"));
    std::fs::write(dir.join("arm.urdf"), &urdf).unwrap();
    let text = format!(
        "name = \"mesh\"\nperiod = 0.005\n[[arm]]\nid = \"m\"\nurdf = \"arm.urdf\"\nhome = {HOME}\n\
         task = [ {{ to = {{ xyz = [1.0, 0.1, 0.9], rpy = [3.141592653589793, 0.0, 0.0] }}, duration = 1.0 }} ]\n"
    );
    let cell_path = dir.join("mesh.toml");
    std::fs::write(&cell_path, &text).unwrap();
    let cell = Cell::load(&cell_path).unwrap();
    assert!(cell.files().contains(&dir.join("arm.urdf")));
    assert!(
        cell.files().contains(&dir.join("meshes/wrist.obj")),
        "{:?}",
        cell.files()
    );
    let wrist = cell.arms[0]
        .collision
        .bodies()
        .iter()
        .find(|b| b.link == "link_6")
        .unwrap();
    assert!((wrist.shape.bounding_radius() - 0.05 * 3f64.sqrt()).abs() < 1e-9);
    preflight(&cell, None).unwrap();
    // Gone: the error names the arm, the link and the file.
    std::fs::remove_file(dir.join("meshes/wrist.obj")).unwrap();
    let e = Cell::load(&cell_path).unwrap_err().to_string();
    assert!(
        e.contains("link_6") && e.contains("meshes/wrist.obj"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_obstacle_and_a_tool_may_be_meshes_the_cell_names() {
    // A unit cube (OBJ) beside the cell file: scaled to 0.2 m it stands where POST's ball does
    // (its top 0.18 m under the flange at the end); as a 0.04 × 0.04 × 0.2 m tool it is ROD's
    // bounding box, which reaches into it.
    let dir = std::env::temp_dir().join(format!("armada-motion-{}-cellmesh", std::process::id()));
    std::fs::create_dir_all(dir.join("meshes")).unwrap();
    std::fs::write(dir.join("meshes/cube.obj"), cube_obj(0.5)).unwrap();
    let urdf = robot("abb_irb2600_12_165.urdf");
    let cell_text = |tool: &str| {
        format!(
            "name = \"cellmesh\"\nperiod = 0.005\n\
             [[obstacle]]\nid = \"block\"\nmesh = {{ file = \"meshes/cube.obj\", scale = [0.2, 0.2, 0.2] }}\npose = {{ xyz = [1.0, 0.1, 0.62] }}\n\
             [[arm]]\nid = \"m\"\nurdf = \"{urdf}\"\nhome = {HOME}\n{tool}\n\
             task = [ {{ to = {{ xyz = [1.0, 0.1, 0.9], rpy = [3.141592653589793, 0.0, 0.0] }}, duration = 2.0 }} ]\n"
        )
    };
    let path = dir.join("cellmesh.toml");
    std::fs::write(&path, cell_text("")).unwrap();
    let cell = Cell::load(&path).unwrap();
    assert_eq!(cell.meshes, [dir.join("meshes/cube.obj")]);
    assert!(cell.files().contains(&dir.join("meshes/cube.obj")));
    let p = preflight(&cell, None).unwrap();
    let block = p.clearance.iter().find(|c| c.b == "block").unwrap();
    // The wrist's sphere bottom at z 0.885 above the cube's top at 0.72.
    assert!((block.min_distance - 0.165).abs() < 2e-3, "{block:?}");
    let tool = "tool_geometry = [ { mesh = { file = \"meshes/cube.obj\", scale = [0.04, 0.04, 0.2] }, origin = { xyz = [0.0, 0.0, 0.1] } } ]";
    std::fs::write(&path, cell_text(tool)).unwrap();
    let e = preflight(&Cell::load(&path).unwrap(), None).unwrap_err();
    assert!(
        e.to_string().contains("(link `tool`) and obstacle `block`"),
        "{e}"
    );
    // A mesh that is not there names the key and the file.
    std::fs::write(&path, cell_text("").replace("cube.obj", "gone.obj")).unwrap();
    let e = Cell::load(&path).unwrap_err().to_string();
    assert!(
        e.contains("obstacle \"block\".mesh") && e.contains("gone.obj"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
