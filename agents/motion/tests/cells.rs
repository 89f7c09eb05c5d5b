//! Cell-file errors name the file, the line and the key.

use armada_motion::{Cell, MotionError};

use crate::common::*;

pub(crate) fn arm(id: &str, extra: &str) -> String {
    format!(
        r#"
[[arm]]
id = "{id}"
urdf = "{urdf}"
home = [0.0, 0.069833094868, 0.146458654673, 0.0, 1.354504577253, -3.14159265359]
{extra}
"#,
        urdf = robot("abb_irb2600_12_165.urdf")
    )
}

pub(crate) const TASK: &str = r#"task = [ { to = { xyz = [1.0, 0.1, 0.9], rpy = [3.141592653589793, 0.0, 0.0] }, duration = 2.0 } ]"#;
pub(crate) const RIGID: &str = r#"coupling = { kind = "rigid" }"#;

pub(crate) fn load(name: &str, body: &str) -> Result<Cell, MotionError> {
    let text = format!("name = \"{name}\"\nperiod = 0.005\n{body}");
    Cell::load(temp_cell(name, &text))
}

pub(crate) fn invalid(name: &str, body: &str) -> (Option<usize>, String, String) {
    match load(name, body) {
        Err(MotionError::CellInvalid {
            line,
            key,
            detail,
            file,
        }) => {
            assert!(file.ends_with(format!("{name}.toml")));
            (line, key, detail)
        }
        other => panic!("{name}: expected CellInvalid, got {other:?}"),
    }
}

#[test]
fn a_valid_two_arm_cell_loads() {
    let body = format!(
        "{}{}",
        arm("a", TASK),
        arm(
            "b",
            &format!("follows = \"a\"\n{RIGID}\nbase = {{ xyz = [0.0, -1.0, 0.0] }}")
        )
    );
    let cell = load("ok", &body).unwrap();
    assert_eq!(cell.arms.len(), 2);
    assert_eq!(cell.order, vec![0, 1]);
    assert_eq!(cell.arms[1].line, 10);
}

#[test]
fn unknown_key_names_line_and_key() {
    let body = format!("{}{}", arm("a", TASK), "speeed = 3\n");
    match load("typo", &body) {
        Err(e @ MotionError::CellSyntax { .. }) => {
            let text = e.to_string();
            assert!(text.contains("typo.toml:"), "{text}");
            assert!(text.contains("speeed"), "{text}");
            let MotionError::CellSyntax { line, .. } = e else {
                unreachable!()
            };
            assert_eq!(line, 9, "{text}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn structural_errors() {
    let (_, key, detail) = invalid(
        "two-masters",
        &format!("{}{}", arm("a", TASK), arm("b", TASK)),
    );
    assert!(
        key.contains("\"b\".task") && detail.contains("two masters"),
        "{key}: {detail}"
    );

    let (_, key, detail) = invalid("no-master", &arm("a", &format!("follows = \"a\"\n{RIGID}")));
    assert!(
        key.contains("follows") && detail.contains("itself"),
        "{key}: {detail}"
    );

    let (_, key, detail) = invalid(
        "unknown-leader",
        &format!(
            "{}{}",
            arm("a", TASK),
            arm("b", &format!("follows = \"zz\"\n{RIGID}"))
        ),
    );
    assert!(
        key.contains("\"b\".follows") && detail.contains("zz") && detail.contains("a, b"),
        "{detail}"
    );

    let (_, key, _) = invalid(
        "no-coupling",
        &format!("{}{}", arm("a", TASK), arm("b", "follows = \"a\"")),
    );
    assert!(key.contains("coupling"), "{key}");

    let (line, key, detail) = invalid(
        "cycle",
        &format!(
            "{}{}{}",
            arm("a", TASK),
            arm("b", &format!("follows = \"c\"\n{RIGID}")),
            arm("c", &format!("follows = \"b\"\n{RIGID}"))
        ),
    );
    assert!(
        key.contains("follows") && detail.contains("cycle"),
        "{key}: {detail}"
    );
    assert!(line.is_some());

    let (_, key, detail) = invalid(
        "dup",
        &format!(
            "{}{}",
            arm("a", TASK),
            arm("a", &format!("follows = \"a\"\n{RIGID}"))
        ),
    );
    assert!(
        key.contains("id") && detail.contains("twice"),
        "{key}: {detail}"
    );
}

#[test]
fn value_errors() {
    let short = format!(
        "[[arm]]\nid = \"a\"\nurdf = \"{}\"\nhome = [0.0, 0.1]\n{TASK}\n",
        robot("abb_irb2600_12_165.urdf")
    );
    let (line, key, detail) = invalid("short-home", &short);
    assert_eq!(line, Some(6));
    assert!(
        key.ends_with("home") && detail.contains("6 joints"),
        "{key}: {detail}"
    );

    let nan = short.replace("[0.0, 0.1]", "[0.0, nan, 0.0, 0.0, 1.0, 0.0]");
    let (_, key, detail) = invalid("nan-home", &nan);
    assert!(
        key.ends_with("home") && detail.contains("NaN"),
        "{key}: {detail}"
    );

    let outside = short.replace("[0.0, 0.1]", "[0.0, 0.1, 0.2, 0.0, 3.0, 0.0]");
    let (_, _, detail) = invalid("outside-home", &outside);
    assert!(detail.contains("outside its limits"), "{detail}");

    let missing = short.replace(&robot("abb_irb2600_12_165.urdf"), "/nowhere/robot.urdf");
    let (_, key, detail) = invalid("missing-urdf", &missing);
    assert!(
        key.ends_with("urdf") && detail.contains("/nowhere/robot.urdf"),
        "{key}: {detail}"
    );

    let bad_quat = arm(
        "a",
        r#"task = [ { to = { xyz = [1.0, 0.1, 0.9], quat = [2.0, 0.0, 0.0, 0.0] }, duration = 2.0 } ]"#,
    );
    let (_, key, detail) = invalid("bad-quat", &bad_quat);
    assert!(
        key.contains("task[0].to") && detail.contains("norm"),
        "{key}: {detail}"
    );

    let both = format!(
        "{}{}",
        arm("a", TASK),
        arm(
            "b",
            "follows = \"a\"\ncoupling = { kind = \"circle\", center = { xyz = [0.0, 0.0, 0.1] }, radius = -0.2, turns = 2 }"
        )
    );
    let (_, key, _) = invalid("neg-radius", &both);
    assert!(key.ends_with("coupling.radius"), "{key}");

    let reflect = arm(
        "a",
        &format!("{TASK}\nbase = {{ matrix = [[-1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]] }}"),
    );
    let (_, key, detail) = invalid("reflection", &reflect);
    assert!(
        key.ends_with("base") && detail.contains("reflection"),
        "{key}: {detail}"
    );

    let bad_period = arm("a", TASK);
    match Cell::load(temp_cell(
        "period",
        &format!("name = \"period\"\nperiod = -1.0\n{bad_period}"),
    )) {
        Err(MotionError::CellInvalid { key, line, .. }) => {
            assert_eq!(key, "period");
            assert_eq!(line, Some(2));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn measured_matrix_is_reorthonormalised() {
    let body = arm(
        "a",
        &format!(
            "{TASK}\nbase = {{ matrix = [[-0.22494, -0.97432, 0.00959, 0.88661], [0.974365, -0.22488, -0.00698, -1.36532], [0.004644, -0.010914, 0.99930, 0.0103318], [0.0, 0.0, 0.0, 1.0]] }}"
        ),
    );
    let cell = load("measured", &body).unwrap();
    let r = cell.arms[0].base.rotation.to_rotation_matrix().into_inner();
    assert!((r.transpose() * r - nalgebra::Matrix3::identity()).norm() < 1e-12);
    assert!((r.determinant() - 1.0).abs() < 1e-12);
    assert!((cell.arms[0].base.translation.x - 0.88661).abs() < 1e-12);
}

#[test]
fn security_section_is_optional_and_resolves_its_directory() {
    // No section: TLS off, the default directory next to the cell file.
    let cell = load("plain", &arm("a", TASK)).unwrap();
    assert!(!cell.security.tls);
    assert_eq!(cell.security.line, None);
    let dir = cell.file.parent().unwrap().to_path_buf();
    assert_eq!(cell.security.certs, dir.join("certs").join("plain"));
    assert_eq!(cell.identities(), vec!["a".to_string(), "_launcher".into()]);

    // On, default directory; the file names follow from it.
    let body = format!("{}\n[security]\ntls = true\n", arm("a", TASK));
    let cell = load("secure", &body).unwrap();
    assert!(cell.security.tls);
    assert_eq!(cell.security.line, Some(10));
    let dir = cell.file.parent().unwrap().to_path_buf();
    let certs = dir.join("certs").join("secure");
    assert_eq!(cell.security.ca_certificate(), certs.join("ca.pem"));
    assert_eq!(cell.security.certificate("a"), certs.join("a.pem"));
    assert_eq!(cell.security.key("_launcher"), certs.join("_launcher.key"));

    // A relative directory is relative to the cell file; an absolute one is kept.
    let body = format!(
        "{}\n[security]\ntls = false\ncerts = \"pki/here\"\n",
        arm("a", TASK)
    );
    let cell = load("relative", &body).unwrap();
    let dir = cell.file.parent().unwrap().to_path_buf();
    assert!(!cell.security.tls);
    assert_eq!(cell.security.certs, dir.join("pki/here"));
    let body = format!(
        "{}\n[security]\ntls = true\ncerts = \"/etc/armada/pki\"\n",
        arm("a", TASK)
    );
    let cell = load("absolute", &body).unwrap();
    assert_eq!(
        cell.security.certs,
        std::path::PathBuf::from("/etc/armada/pki")
    );
}

#[test]
fn security_section_errors_name_line_and_key() {
    // An unknown key in the table.
    let body = format!("{}\n[security]\ntls = true\nmtls = true\n", arm("a", TASK));
    match load("sec-typo", &body) {
        Err(e @ MotionError::CellSyntax { line: 12, .. }) => {
            assert!(e.to_string().contains("mtls"), "{e}");
        }
        other => panic!("{other:?}"),
    }
    // `tls` is required and must be a boolean.
    let body = format!("{}\n[security]\ncerts = \"x\"\n", arm("a", TASK));
    match load("sec-missing", &body) {
        Err(e @ MotionError::CellSyntax { .. }) => {
            assert!(e.to_string().contains("tls"), "{e}");
        }
        other => panic!("{other:?}"),
    }
    let body = format!("{}\n[security]\ntls = \"yes\"\n", arm("a", TASK));
    match load("sec-type", &body) {
        Err(MotionError::CellSyntax { line, .. }) => assert_eq!(line, 11),
        other => panic!("{other:?}"),
    }
    // An empty directory name.
    let body = format!("{}\n[security]\ntls = true\ncerts = \"\"\n", arm("a", TASK));
    let (line, key, _) = invalid("sec-empty", &body);
    assert_eq!((line, key.as_str()), (Some(12), "security.certs"));
}

#[test]
fn names_follow_the_protocol_segment_rule_with_file_line_and_key() {
    // A bad arm id: the protocol's error, with the cell file, the line and the key.
    match load("bad-id", &arm("a/b", TASK)) {
        Err(
            ref e @ MotionError::CellName {
                line: Some(5),
                ref key,
                ref source,
                ..
            },
        ) => {
            assert!(
                matches!(
                    **source,
                    armada_protocol::ProtocolError::InvalidSegment { .. }
                ),
                "{source:?}"
            );
            assert_eq!(key, "arm[0].id");
            let text = e.to_string();
            assert!(text.contains("bad-id.toml:5"), "{text}");
            assert!(text.contains("a/b"), "{text}");
        }
        other => panic!("{other:?}"),
    }
    // A reserved (leading `_`) cell name.
    match load("_reserved", &arm("a", TASK)) {
        Err(MotionError::CellName {
            line: Some(1),
            key,
            source,
            ..
        }) => {
            assert_eq!(key, "name");
            assert!(
                matches!(
                    *source,
                    armada_protocol::ProtocolError::InvalidSegment {
                        problem: armada_protocol::SegmentProblem::Reserved,
                        ..
                    }
                ),
                "{source:?}"
            );
        }
        other => panic!("{other:?}"),
    }
    // A machine name follows the same rule.
    let (line, key, detail) = invalid(
        "bad-machine",
        &arm("a", &format!("{TASK}\nmachine = \"_m\"")),
    );
    assert_eq!(line, Some(9));
    assert!(
        key.ends_with("machine") && detail.contains("reserved"),
        "{key}: {detail}"
    );
}

#[test]
fn ids_are_protocol_names_and_the_model_hash_is_the_protocol_hash() {
    let cell = load("typed", &arm("a", TASK)).unwrap();
    let id: &armada_protocol::ArmId = &cell.arms[0].id;
    assert_eq!(id, "a");
    let name: &armada_protocol::CellName = &cell.name;
    assert_eq!(name, "typed");
    let urdf = std::fs::read(&cell.arms[0].urdf).unwrap();
    assert_eq!(cell.arms[0].model_hash, armada_protocol::fnv1a64(&urdf));
    assert_eq!(cell.index_of("a"), Some(0));
    assert!(cell.arm("b").is_none());
}

fn with_driver(name: &str, driver: &str) -> Result<Cell, MotionError> {
    // The driver table is on line 9 (see `arm`).
    load(name, &arm("a", &format!("{TASK}\ndriver = {driver}")))
}

#[test]
fn driver_tables_parse_with_their_defaults() {
    use armada_motion::{DriverSpec, EgmSpec, RtdeSpec, SimSpec};

    // No table: the simulated servo with its defaults.
    let cell = load("no-driver", &arm("a", TASK)).unwrap();
    assert_eq!(cell.arms[0].driver, DriverSpec::Sim(SimSpec::default()));
    assert_eq!(
        SimSpec::default(),
        SimSpec {
            bandwidth_hz: 25.0,
            damping: 1.0,
            delay: 0.001,
            noise: 1e-6,
            seed: 7,
            start: None,
        }
    );

    let cell = with_driver("sim-empty", r#"{ kind = "sim" }"#).unwrap();
    assert_eq!(cell.arms[0].driver, DriverSpec::Sim(SimSpec::default()));
    let cell = with_driver(
        "sim-full",
        r#"{ kind = "sim", bandwidth_hz = 40, damping = 0.7, delay = 0.0, noise = 0.0, seed = 99 }"#,
    )
    .unwrap();
    assert_eq!(
        cell.arms[0].driver,
        DriverSpec::Sim(SimSpec {
            bandwidth_hz: 40.0,
            damping: 0.7,
            delay: 0.0,
            noise: 0.0,
            seed: 99,
            start: None,
        })
    );

    let cell = with_driver("egm", r#"{ kind = "egm", listen = "0.0.0.0:6511" }"#).unwrap();
    assert_eq!(
        cell.arms[0].driver,
        DriverSpec::Egm(EgmSpec {
            listen: "0.0.0.0:6511".parse().unwrap(),
            timeout: None,
            delay: None,
            stop_hold: None,
        })
    );
    let cell = with_driver(
        "egm-timeout",
        r#"{ kind = "egm", listen = "[::1]:6512", timeout = 0.05, delay = 0.03, stop_hold = 0.5 }"#,
    )
    .unwrap();
    let DriverSpec::Egm(egm) = &cell.arms[0].driver else {
        panic!("{:?}", cell.arms[0].driver)
    };
    assert_eq!(egm.timeout, Some(0.05));
    assert_eq!(egm.delay, Some(0.03));
    assert_eq!(egm.stop_hold, Some(0.5));
    assert_eq!(egm.listen.port(), 6512);

    let cell = with_driver("rtde", r#"{ kind = "rtde", host = "192.168.0.10" }"#).unwrap();
    assert_eq!(
        cell.arms[0].driver,
        DriverSpec::Rtde(RtdeSpec {
            host: "192.168.0.10".into(),
            rtde_port: 30004,
            script_port: 30002,
            lookahead: 0.1,
            gain: 300.0,
            frequency: 500.0,
            delay: None,
            timeout: None,
        })
    );
    let cell = with_driver(
        "rtde-full",
        r#"{ kind = "rtde", host = "ur5e-left.lab", rtde_port = 40004, script_port = 40002, lookahead = 0.03, gain = 2000, frequency = 125, delay = 0.04, timeout = 0.1 }"#,
    )
    .unwrap();
    assert_eq!(
        cell.arms[0].driver,
        DriverSpec::Rtde(RtdeSpec {
            host: "ur5e-left.lab".into(),
            rtde_port: 40004,
            script_port: 40002,
            lookahead: 0.03,
            gain: 2000.0,
            frequency: 125.0,
            delay: Some(0.04),
            timeout: Some(0.1),
        })
    );
}

#[test]
fn driver_unknown_keys_and_kinds_are_syntax_errors_with_their_line() {
    for (name, driver, word) in [
        (
            "drv-key",
            r#"{ kind = "sim", bandwith_hz = 25.0 }"#,
            "bandwith_hz",
        ),
        (
            "drv-egm-key",
            r#"{ kind = "egm", listen = "0.0.0.0:6511", port = 1 }"#,
            "port",
        ),
        (
            "drv-rtde-key",
            r#"{ kind = "rtde", host = "h", speed = 1 }"#,
            "speed",
        ),
        ("drv-kind", r#"{ kind = "kuka" }"#, "kuka"),
        ("drv-no-kind", r#"{ bandwidth_hz = 25.0 }"#, "kind"),
        ("drv-no-listen", r#"{ kind = "egm" }"#, "listen"),
        ("drv-no-host", r#"{ kind = "rtde" }"#, "host"),
        ("drv-type", r#"{ kind = "sim", seed = -1 }"#, ""),
        (
            "drv-port-type",
            r#"{ kind = "rtde", host = "h", rtde_port = 70000 }"#,
            "",
        ),
    ] {
        match with_driver(name, driver) {
            Err(e @ MotionError::CellSyntax { line: 9, .. }) => {
                let text = e.to_string();
                assert!(text.contains(&format!("{name}.toml:9")), "{text}");
                assert!(text.contains(word), "{name}: {text}");
            }
            other => panic!("{name}: {other:?}"),
        }
    }
}

#[test]
fn driver_values_are_checked_with_file_line_and_key() {
    for (name, driver, field, word) in [
        (
            "bw-zero",
            r#"{ kind = "sim", bandwidth_hz = 0.0 }"#,
            "bandwidth_hz",
            "positive",
        ),
        (
            "bw-nan",
            r#"{ kind = "sim", bandwidth_hz = nan }"#,
            "bandwidth_hz",
            "NaN",
        ),
        (
            "damp-neg",
            r#"{ kind = "sim", damping = -1.0 }"#,
            "damping",
            "positive",
        ),
        (
            "delay-neg",
            r#"{ kind = "sim", delay = -0.001 }"#,
            "delay",
            "≥ 0",
        ),
        (
            "noise-inf",
            r#"{ kind = "sim", noise = inf }"#,
            "noise",
            "finite",
        ),
        (
            "listen-bad",
            r#"{ kind = "egm", listen = "robot:6511" }"#,
            "listen",
            "socket address",
        ),
        (
            "listen-noport",
            r#"{ kind = "egm", listen = "0.0.0.0" }"#,
            "listen",
            "socket address",
        ),
        (
            "listen-zero",
            r#"{ kind = "egm", listen = "0.0.0.0:0" }"#,
            "listen",
            "not 0",
        ),
        (
            "timeout-zero",
            r#"{ kind = "egm", listen = "0.0.0.0:6511", timeout = 0.0 }"#,
            "timeout",
            "positive",
        ),
        (
            "delay-negative",
            r#"{ kind = "egm", listen = "0.0.0.0:6511", delay = -0.01 }"#,
            "delay",
            "[0, 0.5]",
        ),
        (
            "delay-long",
            r#"{ kind = "rtde", host = "h", delay = 2.0 }"#,
            "delay",
            "[0, 0.5]",
        ),
        (
            "stop-hold-zero",
            r#"{ kind = "egm", listen = "0.0.0.0:6511", stop_hold = 0 }"#,
            "stop_hold",
            "positive",
        ),
        (
            "host-empty",
            r#"{ kind = "rtde", host = "" }"#,
            "host",
            "1–253",
        ),
        (
            "host-bad",
            r#"{ kind = "rtde", host = "ur 5" }"#,
            "host",
            "letters",
        ),
        (
            "host-dash",
            r#"{ kind = "rtde", host = "-ur.lab" }"#,
            "host",
            "`-`",
        ),
        (
            "look-low",
            r#"{ kind = "rtde", host = "h", lookahead = 0.01 }"#,
            "lookahead",
            "[0.03, 0.2]",
        ),
        (
            "look-high",
            r#"{ kind = "rtde", host = "h", lookahead = 0.25 }"#,
            "lookahead",
            "[0.03, 0.2]",
        ),
        (
            "gain-low",
            r#"{ kind = "rtde", host = "h", gain = 50 }"#,
            "gain",
            "[100, 2000]",
        ),
        (
            "gain-high",
            r#"{ kind = "rtde", host = "h", gain = 2500 }"#,
            "gain",
            "[100, 2000]",
        ),
        (
            "freq-high",
            r#"{ kind = "rtde", host = "h", frequency = 1000 }"#,
            "frequency",
            "500",
        ),
        (
            "freq-zero",
            r#"{ kind = "rtde", host = "h", frequency = 0 }"#,
            "frequency",
            "positive",
        ),
        (
            "rtde-port0",
            r#"{ kind = "rtde", host = "h", rtde_port = 0 }"#,
            "rtde_port",
            "port 0",
        ),
        (
            "script-port0",
            r#"{ kind = "rtde", host = "h", script_port = 0 }"#,
            "script_port",
            "port 0",
        ),
    ] {
        match with_driver(name, driver) {
            Err(e @ MotionError::CellInvalid { .. }) => {
                let text = e.to_string();
                let MotionError::CellInvalid {
                    line,
                    key,
                    detail,
                    file,
                } = e
                else {
                    unreachable!()
                };
                assert!(file.ends_with(format!("{name}.toml")), "{text}");
                assert_eq!(line, Some(9), "{name}: {text}");
                assert_eq!(key, format!("arm \"a\".driver.{field}"), "{name}");
                assert!(detail.contains(word), "{name}: {detail}");
            }
            other => panic!("{name}: {other:?}"),
        }
    }
}

#[test]
fn every_shipped_cell_still_loads_with_a_driver() {
    let root = root();
    let mut n = 0;
    for dir in ["launch/cells", "tests/cells"] {
        for entry in std::fs::read_dir(root.join(dir)).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                let cell = Cell::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                let egm = path
                    .file_stem()
                    .is_some_and(|s| s.to_string_lossy().ends_with("-egm"));
                assert!(
                    cell.arms.iter().all(|a| if egm {
                        matches!(a.driver, armada_motion::DriverSpec::Egm(_))
                    } else {
                        matches!(a.driver, armada_motion::DriverSpec::Sim(_))
                    }),
                    "{}",
                    path.display()
                );
                n += 1;
            }
        }
    }
    assert!(n >= 8, "{n}");
}

#[test]
fn on_stall_defaults_to_rebase_for_simulated_cells_and_hold_with_a_real_driver() {
    use armada_motion::OnStall;
    let cell = load("stall-sim", &arm("a", TASK)).unwrap();
    assert_eq!(cell.on_stall, OnStall::Rebase);
    let cell = load(
        "stall-ride",
        &format!("on_stall = \"ride\"\n{}", arm("a", TASK)),
    )
    .unwrap();
    assert_eq!(cell.on_stall, OnStall::Ride);
    let cell = load(
        "stall-hold",
        &format!("on_stall = \"hold\"\n{}", arm("a", TASK)),
    )
    .unwrap();
    assert_eq!(cell.on_stall, OnStall::Hold);
    let cell = with_driver("stall-egm", r#"{ kind = "egm", listen = "0.0.0.0:6511" }"#).unwrap();
    assert_eq!(cell.on_stall, OnStall::Hold);
    // Riding out a stall is refused when an arm is on a real driver, naming the line and key.
    let (line, key, detail) = invalid(
        "stall-ride-egm",
        &format!(
            "on_stall = \"ride\"\n{}",
            arm(
                "a",
                &format!("{TASK}\ndriver = {{ kind = \"egm\", listen = \"0.0.0.0:6511\" }}")
            )
        ),
    );
    assert_eq!((line, key.as_str()), (Some(3), "on_stall"), "{detail}");
    assert!(
        detail.contains("real driver") && detail.contains('a'),
        "{detail}"
    );
    let (line, key, detail) = invalid(
        "stall-rebase-egm",
        &format!(
            "on_stall = \"rebase\"\n{}",
            arm(
                "a",
                &format!("{TASK}\ndriver = {{ kind = \"egm\", listen = \"0.0.0.0:6511\" }}")
            )
        ),
    );
    assert_eq!((line, key.as_str()), (Some(3), "on_stall"), "{detail}");
    assert!(detail.contains("\"rebase\""), "{detail}");
    // An unknown choice is a syntax error naming the value.
    match load(
        "stall-rebase",
        &format!("on_stall = \"later\"\n{}", arm("a", TASK)),
    ) {
        Err(e) => assert!(e.to_string().contains("later"), "{e}"),
        Ok(_) => panic!("on_stall = \"later\" was accepted"),
    }
}

#[test]
fn security_operators_are_identities_with_their_prefix() {
    let body = format!(
        "{}\n[security]\ntls = true\noperators = [\"alice\", \"night-shift\"]\n",
        arm("a", TASK)
    );
    let cell = load("operators", &body).unwrap();
    assert_eq!(cell.security.operators, vec!["alice", "night-shift"]);
    assert_eq!(
        cell.operator_identities(),
        vec!["_launcher", "_operator-alice", "_operator-night-shift"]
    );
    assert_eq!(
        cell.identities(),
        vec!["a", "_launcher", "_operator-alice", "_operator-night-shift"]
    );
    // A name that is not a key segment, one too long for its identity, or one listed twice.
    for (tag, list) in [
        ("op-bad", "[\"a.b\"]"),
        ("op-reserved", "[\"_x\"]"),
        ("op-long", &format!("[\"{}\"]", "o".repeat(55))),
        ("op-twice", "[\"bob\", \"bob\"]"),
    ] {
        let body = format!(
            "{}\n[security]\ntls = true\noperators = {list}\n",
            arm("a", TASK)
        );
        let (line, key, _) = invalid(tag, &body);
        assert_eq!(
            (line, key.as_str()),
            (Some(12), "security.operators"),
            "{tag}"
        );
    }
}
