//! Secured sessions: the generated configuration, the development certificates, and the access
//! control between real TLS sessions of this process.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use armada_agent::{
    AgentError, DevCertificates, SessionSecurity, ZenohOptions, free_loopback_secure_endpoint,
    write_dev_certificates, write_operator_certificate,
};
use armada_motion::{Cell, LAUNCHER_IDENTITY};
use zenoh::Wait;

/// The turn-pair test cell copied into a fresh directory, with `security` appended.
fn cell_with(tag: &str, security: &str) -> Cell {
    let robots = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../robots");
    let text = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/cells/turn-pair.toml"),
    )
    .unwrap()
    .replace("../../agents/robots", robots.to_str().unwrap());
    let dir = std::env::temp_dir().join(format!("armada-agent-sec-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("turn-pair.toml");
    std::fs::write(&path, format!("{text}\n{security}")).unwrap();
    Cell::load(&path).unwrap()
}

fn certify(cell: &Cell) -> Vec<PathBuf> {
    write_dev_certificates(
        cell,
        &DevCertificates {
            dir: cell.security.certs.clone(),
            names: Vec::new(),
            days: 2,
            force: false,
        },
    )
    .unwrap()
}

fn json(config: &zenoh::Config, key: &str) -> serde_json::Value {
    serde_json::from_str(&config.get_json(key).unwrap()).unwrap()
}

#[test]
fn plain_cells_keep_plain_tcp() {
    let cell = cell_with("plain", "");
    assert_eq!(SessionSecurity::of_cell(&cell, "m").unwrap(), None);
    let config = ZenohOptions::default().to_config().unwrap();
    assert_eq!(
        json(&config, "listen/endpoints"),
        serde_json::json!(["tcp/127.0.0.1:0"])
    );
    assert_eq!(json(&config, "access_control/enabled"), false);
    // `tls = false` is the same as no section.
    let cell = cell_with("off", "[security]\ntls = false\n");
    assert_eq!(SessionSecurity::of_cell(&cell, "m").unwrap(), None);
}

#[test]
fn a_secured_session_gets_mutual_tls_and_the_cells_access_control() {
    let cell = cell_with("config", "[security]\ntls = true\n");
    // Nothing to read yet: the error names the file and the command that writes it.
    let sec = SessionSecurity::of_cell(&cell, "east").unwrap().unwrap();
    let options = ZenohOptions {
        security: Some(sec.clone()),
        ..Default::default()
    };
    match options.to_config() {
        Err(e @ AgentError::Certificate { .. }) => {
            let text = e.to_string();
            assert!(
                text.contains("ca.pem") && text.contains("armada certs"),
                "{text}"
            );
        }
        other => panic!("{other:?}"),
    }
    certify(&cell);
    let config = options.to_config().unwrap();
    assert_eq!(
        json(&config, "listen/endpoints"),
        serde_json::json!(["quic/127.0.0.1:0"])
    );
    let certs = &cell.security.certs;
    let path = |p: &Path| serde_json::Value::from(p.to_str().unwrap());
    assert_eq!(
        json(&config, "transport/link/tls/root_ca_certificate"),
        path(&certs.join("ca.pem"))
    );
    for side in ["listen", "connect"] {
        assert_eq!(
            json(&config, &format!("transport/link/tls/{side}_certificate")),
            path(&certs.join("east.pem"))
        );
        assert_eq!(
            json(&config, &format!("transport/link/tls/{side}_private_key")),
            path(&certs.join("east.key"))
        );
    }
    assert_eq!(json(&config, "transport/link/tls/enable_mtls"), true);
    assert_eq!(
        json(&config, "transport/link/tls/verify_name_on_connect"),
        true
    );

    let acl = json(&config, "access_control");
    assert_eq!(acl["enabled"], true);
    assert_eq!(acl["default_permission"], "deny");
    let rule = |id: &str| {
        acl["rules"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["id"] == id)
            .cloned()
            .unwrap_or_else(|| panic!("no rule {id}: {acl}"))
    };
    // Each arm may put only under its own prefix and its own hold key; the master starts.
    assert_eq!(
        rule("own-keys-m")["key_exprs"],
        serde_json::json!(["armada/turn-pair/m/**"])
    );
    assert_eq!(
        rule("own-keys-east")["key_exprs"],
        serde_json::json!(["armada/turn-pair/east/**"])
    );
    assert_eq!(
        rule("hold-east")["key_exprs"],
        serde_json::json!(["armada/turn-pair/_group/hold/east"])
    );
    assert_eq!(
        rule("hold-_launcher")["key_exprs"],
        serde_json::json!(["armada/turn-pair/_group/hold/_launcher"])
    );
    assert_eq!(
        rule("start")["key_exprs"],
        serde_json::json!(["armada/turn-pair/_group/start"])
    );
    assert_eq!(
        rule("operator-commands")["key_exprs"],
        serde_json::json!([
            "armada/turn-pair/_group/resume",
            "armada/turn-pair/_group/shutdown",
            "armada/turn-pair/_group/disturb",
            "armada/turn-pair/_group/leave",
            "armada/turn-pair/m/target"
        ])
    );
    for r in ["hold-east", "start", "operator-commands"] {
        assert_eq!(rule(r)["messages"], serde_json::json!(["put"]), "{r}");
    }
    let declarations = rule("cell-declarations");
    assert!(
        !declarations["messages"]
            .as_array()
            .unwrap()
            .iter()
            .any(|m| m == "put" || m == "reply" || m == "liveliness_token"),
        "{declarations}"
    );
    let subject = |id: &str| {
        acl["subjects"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["id"] == id)
            .cloned()
            .unwrap()
    };
    assert_eq!(
        subject("arm-m")["cert_common_names"],
        serde_json::json!(["m"])
    );
    assert_eq!(
        subject("launcher")["cert_common_names"],
        serde_json::json!([LAUNCHER_IDENTITY])
    );

    // Plain endpoints are refused, naming the option.
    let tcp = ZenohOptions {
        connect: vec!["tcp/127.0.0.1:7447".into()],
        ..options.clone()
    };
    match tcp.to_config() {
        Err(
            e @ AgentError::InsecureEndpoint {
                option: "--connect",
                ..
            },
        ) => {
            assert!(e.to_string().contains("tcp/127.0.0.1:7447"), "{e}");
        }
        other => panic!("{other:?}"),
    }
    // Only the cell's identities exist.
    match SessionSecurity::of_cell(&cell, "intruder") {
        Err(AgentError::UnknownIdentity { identities, .. }) => {
            assert_eq!(identities, vec!["m", "east", "_launcher"]);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn development_certificates_are_written_once_with_private_keys() {
    let cell = cell_with("files", "[security]\ntls = true\ncerts = \"pki\"\n");
    let files = certify(&cell);
    let dir = cell.file.parent().unwrap().join("pki");
    let names: Vec<String> = files
        .iter()
        .map(|p| {
            assert_eq!(p.parent().unwrap(), dir);
            p.file_name().unwrap().to_str().unwrap().to_string()
        })
        .collect();
    assert_eq!(
        names,
        [
            "ca.pem",
            "ca.key",
            "m.pem",
            "m.key",
            "east.pem",
            "east.key",
            "_launcher.pem",
            "_launcher.key"
        ]
    );
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        if f.extension().unwrap() == "key" {
            assert!(
                text.starts_with("-----BEGIN PRIVATE KEY-----"),
                "{}",
                f.display()
            );
        } else {
            assert!(
                text.starts_with("-----BEGIN CERTIFICATE-----"),
                "{}",
                f.display()
            );
        }
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt as _;
            let mode = std::fs::metadata(f).unwrap().permissions().mode() & 0o777;
            let want = if f.extension().unwrap() == "key" {
                0o600
            } else {
                0o644
            };
            assert_eq!(mode, want, "{}", f.display());
        }
    }
    // A second run refuses and names what is there; nothing changes.
    let before = std::fs::read(dir.join("ca.key")).unwrap();
    let again = DevCertificates {
        dir: dir.clone(),
        names: vec!["192.168.10.1".into(), "left.example".into()],
        days: 2,
        force: false,
    };
    match write_dev_certificates(&cell, &again) {
        Err(AgentError::CertificatesExist { paths }) => assert_eq!(paths.len(), 8),
        other => panic!("{other:?}"),
    }
    assert_eq!(std::fs::read(dir.join("ca.key")).unwrap(), before);
    // With force: a new CA.
    write_dev_certificates(
        &cell,
        &DevCertificates {
            force: true,
            ..again
        },
    )
    .unwrap();
    assert_ne!(std::fs::read(dir.join("ca.key")).unwrap(), before);
    // A name that is neither an IP address nor a DNS name is refused.
    let bad = DevCertificates {
        dir,
        names: vec!["not a name".into()],
        days: 2,
        force: true,
    };
    match write_dev_certificates(&cell, &bad) {
        Err(AgentError::CertificateName { name, .. }) => assert_eq!(name, "not a name"),
        other => panic!("{other:?}"),
    }
}

/// A configuration file's scouting section: no multicast, so nothing from other processes of
/// this machine (other tests, other worktrees) comes in.
const NO_SCOUTING: &str = "scouting: { multicast: { enabled: false } },";

/// Keys and payloads a session received, as they came.
type Seen = Arc<Mutex<Vec<(String, Vec<u8>)>>>;

fn watch(session: &zenoh::Session, key: &str) -> (zenoh::pubsub::Subscriber<()>, Seen) {
    let seen: Seen = Arc::default();
    let sink = seen.clone();
    let sub = session
        .declare_subscriber(key.to_string())
        .callback(move |s| {
            sink.lock().unwrap().push((
                s.key_expr().as_str().to_string(),
                s.payload().to_bytes().to_vec(),
            ));
        })
        .wait()
        .unwrap();
    (sub, seen)
}

fn wait_for(what: &str, timeout: Duration, done: impl Fn() -> bool) {
    let start = Instant::now();
    while !done() {
        assert!(start.elapsed() < timeout, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn secured(cell: &Cell, identity: &str, listen: Option<&str>, connect: &[&str]) -> ZenohOptions {
    ZenohOptions {
        listen: listen.map(|l| vec![l.to_string()]).unwrap_or_default(),
        connect: connect.iter().map(|c| c.to_string()).collect(),
        config: None,
        security: SessionSecurity::of_cell(cell, identity).unwrap(),
        mode: Default::default(),
        links_only: false,
        connect_timeout: None,
    }
}

#[test]
fn members_put_only_on_their_own_keys_and_strangers_do_not_get_in() {
    let cell = cell_with("acl", "[security]\ntls = true\n");
    certify(&cell);
    let ep = free_loopback_secure_endpoint().unwrap();
    let master = secured(&cell, "m", Some(&ep), &[]).open().unwrap();
    let (_sub, seen) = watch(&master, "armada/turn-pair/**");

    // The slave's identity: its own keys and its own hold key get through; the master's keys,
    // another's hold key, the start and the operators' keys do not.
    let slave = secured(&cell, "east", None, &[&ep]).open().unwrap();
    let forged = b"forged master sample".to_vec();
    let own = b"the slave's own status".to_vec();
    let command = b"the slave's own hold".to_vec();
    let put = |key: &str, payload: &[u8]| {
        slave
            .put(key.to_string(), payload.to_vec())
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .wait()
            .unwrap();
    };
    // Keep putting until the allowed ones arrive, so the forged ones had every chance.
    wait_for("the slave's allowed puts", Duration::from_secs(20), || {
        put("armada/turn-pair/m/pose-planned", &forged);
        put("armada/turn-pair/m/status", &forged);
        put("armada/other-cell/east/status", &forged);
        put("armada/turn-pair/_group/start", &forged);
        put("armada/turn-pair/_group/resume", &forged);
        put("armada/turn-pair/_group/shutdown", &forged);
        put("armada/turn-pair/_group/disturb", &forged);
        put("armada/turn-pair/_group/hold/m", &forged);
        put("armada/turn-pair/_group/hold/_launcher", &forged);
        put("armada/turn-pair/east/status", &own);
        put("armada/turn-pair/_group/hold/east", &command);
        std::thread::sleep(Duration::from_millis(20));
        let s = seen.lock().unwrap();
        s.iter().any(|(_, p)| *p == own) && s.iter().any(|(_, p)| *p == command)
    });
    for _ in 0..20 {
        put("armada/turn-pair/m/pose-planned", &forged);
    }
    std::thread::sleep(Duration::from_millis(300));
    let keys: Vec<String> = seen
        .lock()
        .unwrap()
        .iter()
        .map(|(k, _)| k.clone())
        .collect();
    assert!(
        !seen.lock().unwrap().iter().any(|(_, p)| *p == forged),
        "the master received a forged sample: {keys:?}"
    );
    assert!(keys.iter().all(|k| {
        k == "armada/turn-pair/east/status" || k == "armada/turn-pair/_group/hold/east"
    }));

    // The master's own identity may put on its keys (the slave receives them).
    let (_slave_sub, slave_seen) = watch(&slave, "armada/turn-pair/m/**");
    wait_for(
        "the master's samples at the slave",
        Duration::from_secs(20),
        || {
            master
                .put("armada/turn-pair/m/pose-planned", b"genuine".to_vec())
                .wait()
                .unwrap();
            std::thread::sleep(Duration::from_millis(20));
            !slave_seen.lock().unwrap().is_empty()
        },
    );

    // Strangers: plain TCP to the secured port number, QUIC without a client certificate, and
    // a client certificate of another CA with the launcher's name. None of them gets anything.
    let other = cell_with("acl-other", "[security]\ntls = true\n");
    certify(&other);
    let ca = cell.security.ca_certificate();
    let stranger_configs = [
        format!(
            "{{ {NO_SCOUTING} connect: {{ endpoints: [\"{}\"] }} }}",
            ep.replacen("quic/", "tcp/", 1)
        ),
        format!(
            "{{ {NO_SCOUTING} connect: {{ endpoints: [\"{ep}\"] }}, transport: {{ link: {{ tls: {{ root_ca_certificate: {:?} }} }} }} }}",
            ca.to_str().unwrap()
        ),
        format!(
            "{{ {NO_SCOUTING} connect: {{ endpoints: [\"{ep}\"] }}, transport: {{ link: {{ tls: {{ root_ca_certificate: {:?}, enable_mtls: true, connect_certificate: {:?}, connect_private_key: {:?} }} }} }} }}",
            ca.to_str().unwrap(),
            other
                .security
                .certificate(LAUNCHER_IDENTITY)
                .to_str()
                .unwrap(),
            other.security.key(LAUNCHER_IDENTITY).to_str().unwrap(),
        ),
    ];
    for (i, text) in stranger_configs.iter().enumerate() {
        let file = cell.file.with_file_name(format!("stranger-{i}.json5"));
        std::fs::write(&file, text).unwrap();
        let options = ZenohOptions {
            config: Some(file),
            listen: vec!["tcp/127.0.0.1:0".into()],
            ..Default::default()
        };
        let stranger = options.open().unwrap();
        let (_sub, got) = watch(&stranger, "armada/**");
        for _ in 0..20 {
            let _ = stranger
                .put("armada/turn-pair/_group/resume", b"stranger".to_vec())
                .wait();
            master
                .put("armada/turn-pair/m/status", b"for members".to_vec())
                .wait()
                .unwrap();
            std::thread::sleep(Duration::from_millis(50));
        }
        // (A session hears its own puts: those do not count.)
        let got: Vec<String> = got
            .lock()
            .unwrap()
            .iter()
            .filter(|(_, p)| p != b"stranger")
            .map(|(k, _)| k.clone())
            .collect();
        assert!(got.is_empty(), "stranger {i} received {got:?}");
        assert!(
            !seen.lock().unwrap().iter().any(|(_, p)| p == b"stranger"),
            "stranger {i} got a command in"
        );
        let _ = stranger.close().wait();
    }
    let _ = slave.close().wait();
    let _ = master.close().wait();
}

#[test]
fn an_operator_certified_later_by_the_cells_ca_may_resume_and_a_member_may_not() {
    let cell = cell_with(
        "operators",
        "[security]\ntls = true\noperators = [\"alice\", \"bob\"]\n",
    );
    let written = certify(&cell);
    assert!(written.contains(&cell.security.certificate("_operator-alice")));
    // Bob's certificate made again later, signed by the CA already there.
    let spec = DevCertificates {
        dir: cell.security.certs.clone(),
        names: Vec::new(),
        days: 2,
        force: false,
    };
    match write_operator_certificate(&cell, &spec, "bob") {
        Err(AgentError::CertificatesExist { paths }) => assert_eq!(paths.len(), 2),
        other => panic!("{other:?}"),
    }
    for f in ["_operator-bob.pem", "_operator-bob.key"] {
        std::fs::remove_file(cell.security.certs.join(f)).unwrap();
    }
    let ca_before = std::fs::read(cell.security.ca_certificate()).unwrap();
    let files = write_operator_certificate(&cell, &spec, "bob").unwrap();
    assert_eq!(
        files,
        vec![
            cell.security.certificate("_operator-bob"),
            cell.security.key("_operator-bob")
        ]
    );
    assert_eq!(
        std::fs::read(cell.security.ca_certificate()).unwrap(),
        ca_before
    );
    match write_operator_certificate(&cell, &spec, "mallory") {
        Err(e @ AgentError::UnknownOperator { .. }) => {
            assert!(e.to_string().contains("alice, bob"), "{e}");
        }
        other => panic!("{other:?}"),
    }

    let ep = free_loopback_secure_endpoint().unwrap();
    let master = secured(&cell, "m", Some(&ep), &[]).open().unwrap();
    let (_sub, seen) = watch(&master, "armada/turn-pair/_group/**");
    let slave = secured(&cell, "east", None, &[&ep]).open().unwrap();
    let bob = secured(&cell, "_operator-bob", None, &[&ep])
        .open()
        .unwrap();
    let put = |s: &zenoh::Session, key: &str, payload: &[u8]| {
        s.put(key.to_string(), payload.to_vec())
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .wait()
            .unwrap();
    };
    wait_for("bob's resume and hold", Duration::from_secs(20), || {
        put(&slave, "armada/turn-pair/_group/resume", b"member");
        put(&slave, "armada/turn-pair/_group/shutdown", b"member");
        put(&bob, "armada/turn-pair/_group/resume", b"bob");
        put(&bob, "armada/turn-pair/_group/hold/_operator-bob", b"bob");
        put(&bob, "armada/turn-pair/_group/start", b"bob-start");
        std::thread::sleep(Duration::from_millis(20));
        let s = seen.lock().unwrap();
        [
            "armada/turn-pair/_group/resume",
            "armada/turn-pair/_group/hold/_operator-bob",
        ]
        .iter()
        .all(|k| s.iter().any(|(key, p)| key == k && p == b"bob"))
    });
    std::thread::sleep(Duration::from_millis(300));
    let s = seen.lock().unwrap();
    assert!(
        !s.iter().any(|(_, p)| p == b"member" || p == b"bob-start"),
        "{:?}",
        s.iter().map(|(k, _)| k).collect::<Vec<_>>()
    );
    drop(s);
    for session in [bob, slave, master] {
        let _ = session.close().wait();
    }
}
