//! Secured sessions: what a cell with `[security] tls = true` adds to every armada process's
//! Zenoh configuration — the QUIC transport (TLS 1.3) with client certificates from the cell's
//! development CA, and an access-control list that lets each identity publish only on its own
//! keys.
//!
//! The rules (every process of the cell applies them to what it receives; see
//! `docs/SECURITY.md`):
//!
//! | from (certificate common name) | it may | on |
//! |---|---|---|
//! | every member (arms and operators) | declare subscribers, send queries, declare liveliness subscribers, query liveliness | `armada/<cell>/**` |
//! | arm `<arm>` only | `put`, `reply`, declare queryables and liveliness tokens | `armada/<cell>/<arm>/**` |
//! | every member, each on its own key | `put` a hold | `armada/<cell>/_group/hold/<identity>` |
//! | the master only | `put` the start | `armada/<cell>/_group/start` |
//! | operators only (`_launcher`, `_operator-<name>`) | `put` resume, shutdown, disturb, leave, a live master's targets | `armada/<cell>/_group/{resume,shutdown,disturb,leave}`, `armada/<cell>/<master>/target` |
//!
//! and every process sends anything on `armada/<cell>/**` to any of them (the egress rule).
//! Everything else is denied, including any traffic from a session that matches no subject (a
//! certificate of the CA whose name is not in the cell) and every key outside the cell.

use std::path::{Path, PathBuf};

use armada_motion::{Cell, LAUNCHER_IDENTITY, Security};
use armada_protocol::{CellName, GroupTopic, key};
use rcgen::{
    BasicConstraints, CertificateParams, DistinguishedName, DnType, ExtendedKeyUsagePurpose, IsCa,
    Issuer, KeyPair, KeyUsagePurpose,
};
use serde_json::json;

use crate::error::AgentError;

/// TLS files and access-control rules of one identity of a secured cell.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SessionSecurity {
    /// The cell's name (the second key segment).
    pub cell: String,
    /// The cell's arm ids, in file order.
    pub arms: Vec<String>,
    /// The master's arm id (the only identity that may start the group).
    pub master: String,
    /// The identities with operator rights (resume, shut down, disturb):
    /// [`LAUNCHER_IDENTITY`] and each `[security] operators` entry as `_operator-<name>`
    /// ([`Cell::operator_identities`]).
    pub operators: Vec<String>,
    /// This session's identity: an arm id or an operator identity (its certificate's common
    /// name).
    pub identity: String,
    /// The cell CA's certificate (the only root of trust for client certificates).
    pub ca: PathBuf,
    /// This identity's certificate (presented when listening and when connecting).
    pub certificate: PathBuf,
    /// This identity's private key.
    pub key: PathBuf,
}

impl SessionSecurity {
    /// The security of `identity` in `cell`, or `None` when the cell's security is off.
    ///
    /// `identity` must be one of [`Cell::identities`]: an arm id, [`LAUNCHER_IDENTITY`] or an
    /// operator's identity.
    pub fn of_cell(cell: &Cell, identity: &str) -> Result<Option<SessionSecurity>, AgentError> {
        if !cell.security.tls {
            return Ok(None);
        }
        let identities = cell.identities();
        if !identities.iter().any(|i| i == identity) {
            return Err(AgentError::UnknownIdentity {
                identity: identity.to_string(),
                cell: cell.file.display().to_string(),
                identities,
            });
        }
        Ok(Some(SessionSecurity {
            cell: cell.name.to_string(),
            arms: cell.arms.iter().map(|a| a.id.to_string()).collect(),
            master: cell.arms[cell.master].id.to_string(),
            operators: cell.operator_identities(),
            identity: identity.to_string(),
            ca: cell.security.ca_certificate(),
            certificate: cell.security.certificate(identity),
            key: cell.security.key(identity),
        }))
    }

    /// Whether this is the launcher's identity rather than an arm's or another operator's.
    pub fn is_launcher(&self) -> bool {
        self.identity == LAUNCHER_IDENTITY
    }

    /// Whether this identity has operator rights (the launcher's, or an operator's).
    pub fn is_operator(&self) -> bool {
        self.operators.contains(&self.identity)
    }

    /// Checks that the CA certificate and this identity's certificate and key are readable.
    pub fn check_files(&self) -> Result<(), AgentError> {
        for path in [&self.ca, &self.certificate, &self.key] {
            if let Err(e) = std::fs::metadata(path) {
                return Err(AgentError::Certificate {
                    path: path.clone(),
                    detail: e.to_string(),
                });
            }
        }
        Ok(())
    }

    /// The `transport/link/tls` section (read by Zenoh's QUIC transport too): mutual TLS with
    /// the cell CA and this identity's certificate on both the listening and the connecting
    /// side, server names checked against the certificates' alternative names.
    pub fn tls_json(&self) -> Result<serde_json::Value, AgentError> {
        let ca = utf8(&self.ca)?;
        let cert = utf8(&self.certificate)?;
        let key = utf8(&self.key)?;
        Ok(json!({
            "root_ca_certificate": ca,
            "listen_certificate": cert,
            "listen_private_key": key,
            "connect_certificate": cert,
            "connect_private_key": key,
            "enable_mtls": true,
            "verify_name_on_connect": true,
        }))
    }

    /// The `access_control` section (the same for every identity of the cell).
    ///
    /// One subject per identity (matched by the certificate's common name); the policies give
    /// every member the declarations, each arm its own keys, each member its own hold key, the
    /// master the start key, and the operators the resume, shutdown and disturb keys.
    pub fn access_control_json(&self) -> serde_json::Value {
        let cell = &self.cell;
        let group = |topic: &GroupTopic| match CellName::new(cell) {
            Ok(c) => key::group(&c, topic),
            // `cell` comes from a loaded cell, whose name is a valid segment.
            Err(_) => format!("armada/{cell}/_group/invalid"),
        };
        let hold = |identity: &str| {
            group(&GroupTopic::Hold {
                identity: identity.to_string(),
            })
        };
        let put_rule = |id: String, key_exprs: Vec<String>| {
            json!({
                "id": id,
                "messages": ["put"],
                "flows": ["ingress"],
                "permission": "allow",
                "key_exprs": key_exprs,
            })
        };
        let mut subjects = Vec::new();
        let mut rules = vec![
            json!({
                "id": "cell-declarations",
                "messages": [
                    "declare_subscriber",
                    "query",
                    "declare_liveliness_subscriber",
                    "liveliness_query",
                ],
                "flows": ["ingress"],
                "permission": "allow",
                "key_exprs": [format!("armada/{cell}/**")],
            }),
            json!({
                "id": "to-members",
                "messages": [
                    "put",
                    "delete",
                    "declare_subscriber",
                    "query",
                    "declare_queryable",
                    "reply",
                    "liveliness_token",
                    "liveliness_query",
                    "declare_liveliness_subscriber",
                ],
                "flows": ["egress"],
                "permission": "allow",
                "key_exprs": [format!("armada/{cell}/**")],
            }),
            put_rule("start".into(), vec![group(&GroupTopic::Start)]),
            put_rule(
                "operator-commands".into(),
                vec![
                    group(&GroupTopic::Resume),
                    group(&GroupTopic::Shutdown),
                    group(&GroupTopic::Disturb),
                    group(&GroupTopic::Leave),
                    // A live master's targets (`armada target`, an operator's client).
                    format!("armada/{cell}/{}/target", self.master),
                ],
            ),
        ];
        let mut policies = Vec::new();
        let mut everyone = Vec::new();
        for arm in &self.arms {
            let subject = subject_id(arm);
            let own = format!("own-keys-{arm}");
            let own_hold = format!("hold-{arm}");
            subjects.push(json!({ "id": subject, "cert_common_names": [arm] }));
            rules.push(json!({
                "id": own,
                "messages": ["put", "reply", "declare_queryable", "liveliness_token"],
                "flows": ["ingress"],
                "permission": "allow",
                "key_exprs": [format!("armada/{cell}/{arm}/**")],
            }));
            rules.push(put_rule(own_hold.clone(), vec![hold(arm)]));
            let mut granted = vec![own, own_hold];
            if *arm == self.master {
                granted.push("start".into());
            }
            policies.push(json!({
                "id": format!("own-{arm}"),
                "rules": granted,
                "subjects": [subject.clone()],
            }));
            everyone.push(subject);
        }
        for operator in &self.operators {
            let subject = operator_subject_id(operator);
            let own_hold = format!("hold-{operator}");
            subjects.push(json!({ "id": subject, "cert_common_names": [operator] }));
            rules.push(put_rule(own_hold.clone(), vec![hold(operator)]));
            policies.push(json!({
                "id": format!("own-{operator}"),
                "rules": [own_hold, "operator-commands"],
                "subjects": [subject.clone()],
            }));
            everyone.push(subject);
        }
        policies.insert(
            0,
            json!({
                "id": "members",
                "rules": ["cell-declarations", "to-members"],
                "subjects": everyone,
            }),
        );
        json!({
            "enabled": true,
            "default_permission": "deny",
            "rules": rules,
            "subjects": subjects,
            "policies": policies,
        })
    }
}

fn subject_id(arm: &str) -> String {
    format!("arm-{arm}")
}

/// `launcher` for [`LAUNCHER_IDENTITY`], `operator-<name>` for `_operator-<name>`.
fn operator_subject_id(identity: &str) -> String {
    if identity == LAUNCHER_IDENTITY {
        "launcher".to_string()
    } else {
        identity.trim_start_matches('_').to_string()
    }
}

fn utf8(path: &Path) -> Result<&str, AgentError> {
    path.to_str().ok_or_else(|| AgentError::Certificate {
        path: path.to_path_buf(),
        detail: "the path is not UTF-8, which Zenoh's configuration needs".into(),
    })
}

/// Names every certificate of [`write_dev_certificates`] is valid for (as TLS server names),
/// besides those the caller adds: the loopback addresses and `localhost`.
pub const LOOPBACK_NAMES: [&str; 3] = ["127.0.0.1", "::1", "localhost"];

/// What to put in the development certificates.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DevCertificates {
    /// The directory to write (created if missing, mode 0700 on Unix).
    pub dir: PathBuf,
    /// Extra subject alternative names for every identity (IP addresses or DNS names the
    /// agents listen on besides loopback, e.g. each machine's address).
    pub names: Vec<String>,
    /// Validity from now, in days (at least 1).
    pub days: u32,
    /// Replace existing files instead of refusing.
    pub force: bool,
}

/// Writes a development CA (`ca.pem`, `ca.key`) and one certificate and key per identity of
/// the cell (`<arm>.pem`, `<arm>.key`, `_launcher.pem`, `_launcher.key`, and
/// `_operator-<name>.pem`, `.key` for each `[security] operators` entry) into `spec.dir`, the
/// private keys with mode 0600. Each identity's certificate has its identity as common name,
/// is valid for [`LOOPBACK_NAMES`] and `spec.names`, and is usable as both TLS server and
/// client. Refuses to replace any existing file unless `spec.force`. Returns the files written.
pub fn write_dev_certificates(
    cell: &Cell,
    spec: &DevCertificates,
) -> Result<Vec<PathBuf>, AgentError> {
    for name in &spec.names {
        check_name(name)?;
    }
    let layout = layout(cell, spec);
    let identities = cell.identities();
    let mut files = vec![(layout.ca_certificate(), false), (layout.ca_key(), true)];
    for id in &identities {
        files.push((layout.certificate(id), false));
        files.push((layout.key(id), true));
    }
    refuse_existing(&files, spec.force)?;

    let validity = Validity::from_now(spec.days);
    let ca = ca_params(cell, &validity);
    let ca_key = KeyPair::generate().map_err(generation("CA"))?;
    let ca_cert = ca.self_signed(&ca_key).map_err(generation("CA"))?;
    let issuer = Issuer::from_params(&ca, &ca_key);

    let mut contents = vec![ca_cert.pem(), ca_key.serialize_pem()];
    for id in &identities {
        let (cert, key) = identity_certificate(id, &spec.names, &validity, &issuer)?;
        contents.push(cert);
        contents.push(key);
    }

    create_private_dir(&spec.dir)?;
    for ((path, private), text) in files.iter().zip(&contents) {
        write_file(path, text, *private)?;
    }
    Ok(files.into_iter().map(|(p, _)| p).collect())
}

/// Writes the certificate and key of operator `name` (one of the cell's `[security]
/// operators`; identity `_operator-<name>`) into `spec.dir`, signed by the development CA that
/// [`write_dev_certificates`] wrote there (`ca.pem`, `ca.key`), which is kept. Refuses to
/// replace the operator's existing files unless `spec.force`. Returns the files written.
///
/// The CA's subject is rebuilt from the cell's name, so this works for the development CA of
/// `armada certs`, not for another CA (sign operators with that PKI instead).
pub fn write_operator_certificate(
    cell: &Cell,
    spec: &DevCertificates,
    name: &str,
) -> Result<Vec<PathBuf>, AgentError> {
    if !cell.security.operators.iter().any(|o| o == name) {
        return Err(AgentError::UnknownOperator {
            name: name.to_string(),
            cell: cell.file.display().to_string(),
            operators: cell.security.operators.clone(),
        });
    }
    for n in &spec.names {
        check_name(n)?;
    }
    let layout = layout(cell, spec);
    let identity = armada_motion::operator_identity(name);
    let files = vec![
        (layout.certificate(&identity), false),
        (layout.key(&identity), true),
    ];
    refuse_existing(&files, spec.force)?;
    let ca_key_path = layout.ca_key();
    let ca_key_pem =
        std::fs::read_to_string(&ca_key_path).map_err(|e| AgentError::Certificate {
            path: ca_key_path.clone(),
            detail: format!("the development CA's key is needed to sign an operator: {e}"),
        })?;
    let ca_key = KeyPair::from_pem(&ca_key_pem).map_err(|e| AgentError::Certificate {
        path: ca_key_path.clone(),
        detail: format!("not a private key: {e}"),
    })?;
    let validity = Validity::from_now(spec.days);
    let ca = ca_params(cell, &validity);
    let issuer = Issuer::from_params(&ca, &ca_key);
    let (cert, key) = identity_certificate(&identity, &spec.names, &validity, &issuer)?;
    for ((path, private), text) in files.iter().zip([cert, key]) {
        write_file(path, &text, *private)?;
    }
    Ok(files.into_iter().map(|(p, _)| p).collect())
}

/// The file layout of `spec.dir` for `cell`.
fn layout(cell: &Cell, spec: &DevCertificates) -> Security {
    Security {
        certs: spec.dir.clone(),
        line: None,
        ..cell.security.clone()
    }
}

fn refuse_existing(files: &[(PathBuf, bool)], force: bool) -> Result<(), AgentError> {
    if force {
        return Ok(());
    }
    let existing: Vec<PathBuf> = files
        .iter()
        .filter(|(p, _)| p.exists())
        .map(|(p, _)| p.clone())
        .collect();
    if existing.is_empty() {
        Ok(())
    } else {
        Err(AgentError::CertificatesExist { paths: existing })
    }
}

/// When the certificates written now are valid.
struct Validity {
    not_before: time::OffsetDateTime,
    not_after: time::OffsetDateTime,
}

impl Validity {
    fn from_now(days: u32) -> Validity {
        let now = time::OffsetDateTime::now_utc();
        Validity {
            // An hour of slack for clocks that disagree a little between machines.
            not_before: now - time::Duration::hours(1),
            not_after: now + time::Duration::days(i64::from(days.max(1))),
        }
    }
}

fn generation(identity: &str) -> impl FnOnce(rcgen::Error) -> AgentError {
    let identity = identity.to_string();
    move |e: rcgen::Error| AgentError::CertificateGeneration {
        identity,
        detail: e.to_string(),
    }
}

/// The development CA of `cell`: its subject names the cell, so the same parameters rebuilt
/// later (with its key) sign certificates that chain to the written `ca.pem`.
fn ca_params(cell: &Cell, validity: &Validity) -> CertificateParams {
    let mut ca = CertificateParams::default();
    ca.distinguished_name = DistinguishedName::new();
    ca.distinguished_name
        .push(DnType::OrganizationName, "armada");
    ca.distinguished_name.push(
        DnType::CommonName,
        format!("armada development CA of cell {}", cell.name),
    );
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca.key_usages = vec![
        KeyUsagePurpose::KeyCertSign,
        KeyUsagePurpose::CrlSign,
        KeyUsagePurpose::DigitalSignature,
    ];
    ca.not_before = validity.not_before;
    ca.not_after = validity.not_after;
    ca
}

/// The certificate and private key (PEM) of `id`, valid for [`LOOPBACK_NAMES`] and `extra`,
/// signed by `issuer`.
fn identity_certificate(
    id: &str,
    extra: &[String],
    validity: &Validity,
    issuer: &Issuer<'_, &KeyPair>,
) -> Result<(String, String), AgentError> {
    let names: Vec<String> = LOOPBACK_NAMES
        .iter()
        .map(|n| n.to_string())
        .chain(extra.iter().cloned())
        .collect();
    let mut p = CertificateParams::new(names).map_err(generation(id))?;
    p.distinguished_name = DistinguishedName::new();
    p.distinguished_name
        .push(DnType::OrganizationName, "armada");
    p.distinguished_name.push(DnType::CommonName, id);
    p.is_ca = IsCa::ExplicitNoCa;
    p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
    p.extended_key_usages = vec![
        ExtendedKeyUsagePurpose::ServerAuth,
        ExtendedKeyUsagePurpose::ClientAuth,
    ];
    p.use_authority_key_identifier_extension = true;
    p.not_before = validity.not_before;
    p.not_after = validity.not_after;
    let key = KeyPair::generate().map_err(generation(id))?;
    let cert = p.signed_by(&key, issuer).map_err(generation(id))?;
    Ok((cert.pem(), key.serialize_pem()))
}

/// An IP address, or a DNS name: dot-separated labels of 1–63 letters, digits and `-`, not
/// starting or ending with `-`, 253 bytes at most.
fn check_name(name: &str) -> Result<(), AgentError> {
    let bad = |detail| {
        Err(AgentError::CertificateName {
            name: name.to_string(),
            detail,
        })
    };
    if name.parse::<std::net::IpAddr>().is_ok() {
        return Ok(());
    }
    if name.is_empty() || name.len() > 253 {
        return bad("a DNS name has 1 to 253 characters");
    }
    for label in name.split('.') {
        if label.is_empty() || label.len() > 63 {
            return bad("each dot-separated label has 1 to 63 characters");
        }
        if !label
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-')
        {
            return bad("not an IP address, and a DNS name has only letters, digits, `-` and `.`");
        }
        if label.starts_with('-') || label.ends_with('-') {
            return bad("a DNS label does not start or end with `-`");
        }
    }
    Ok(())
}

fn create_private_dir(dir: &Path) -> Result<(), AgentError> {
    let err = |source| AgentError::Write {
        path: dir.to_path_buf(),
        source,
    };
    if dir.is_dir() {
        return Ok(());
    }
    let mut builder = std::fs::DirBuilder::new();
    builder.recursive(true);
    #[cfg(unix)]
    std::os::unix::fs::DirBuilderExt::mode(&mut builder, 0o700);
    builder.create(dir).map_err(err)
}

fn write_file(path: &Path, text: &str, private: bool) -> Result<(), AgentError> {
    use std::io::Write as _;
    let err = |source| AgentError::Write {
        path: path.to_path_buf(),
        source,
    };
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create(true).truncate(true);
    #[cfg(unix)]
    std::os::unix::fs::OpenOptionsExt::mode(&mut options, if private { 0o600 } else { 0o644 });
    let mut file = options.open(path).map_err(err)?;
    // A replaced file keeps its old mode on open: set it explicitly.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        let mode = if private { 0o600 } else { 0o644 };
        file.set_permissions(std::fs::Permissions::from_mode(mode))
            .map_err(err)?;
    }
    #[cfg(not(unix))]
    let _ = private;
    file.write_all(text.as_bytes()).map_err(err)?;
    file.sync_all().map_err(err)
}

#[cfg(test)]
mod tests {
    use serde_json::Value;

    use super::SessionSecurity;

    /// The paper-circle shape: master `m`, slaves `r1` and `r2`, the launcher and one operator.
    fn security() -> SessionSecurity {
        SessionSecurity {
            cell: "circle".into(),
            arms: vec!["m".into(), "r1".into(), "r2".into()],
            master: "m".into(),
            operators: vec!["_launcher".into(), "_operator-alice".into()],
            identity: "r1".into(),
            ca: "ca.pem".into(),
            certificate: "r1.pem".into(),
            key: "r1.key".into(),
        }
    }

    fn list(v: &Value) -> Vec<&str> {
        v.as_array()
            .map(|a| a.iter().filter_map(Value::as_str).collect())
            .unwrap_or_default()
    }

    /// Whether the generated ACL lets a session with certificate common name `cn` send
    /// `message` on `key` into this process (zenoh's semantics: `deny` by default, allowed when
    /// a policy of a subject matching `cn` has an ingress rule for the message whose key
    /// expressions include the key).
    fn allows(acl: &Value, cn: &str, message: &str, key: &str) -> bool {
        let key = zenoh::key_expr::keyexpr::new(key).unwrap();
        let subjects: Vec<&str> = acl["subjects"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|s| list(&s["cert_common_names"]).contains(&cn))
            .filter_map(|s| s["id"].as_str())
            .collect();
        let rule = |id: &str| {
            acl["rules"]
                .as_array()
                .unwrap()
                .iter()
                .find(|r| r["id"] == id)
                .unwrap_or_else(|| panic!("no rule {id}"))
        };
        acl["policies"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|p| list(&p["subjects"]).iter().any(|s| subjects.contains(s)))
            .flat_map(|p| list(&p["rules"]))
            .map(rule)
            .any(|r| {
                r["permission"] == "allow"
                    && list(&r["flows"]).contains(&"ingress")
                    && list(&r["messages"]).contains(&message)
                    && list(&r["key_exprs"])
                        .iter()
                        .any(|k| zenoh::key_expr::keyexpr::new(k).unwrap().includes(key))
            })
    }

    #[test]
    fn the_acl_grants_each_group_command_key_to_its_senders_only() {
        let acl = security().access_control_json();
        assert_eq!(acl["default_permission"], "deny");
        // Every subject and rule id is unique, and every policy names existing ones.
        for field in ["subjects", "rules", "policies"] {
            let ids: Vec<&str> = acl[field]
                .as_array()
                .unwrap()
                .iter()
                .filter_map(|x| x["id"].as_str())
                .collect();
            let mut unique = ids.clone();
            unique.sort();
            unique.dedup();
            assert_eq!(unique.len(), ids.len(), "{field}: {ids:?}");
        }
        let g = |t: &str| format!("armada/circle/_group/{t}");
        let members = ["m", "r1", "r2", "_launcher", "_operator-alice"];
        let operators = ["_launcher", "_operator-alice"];
        for who in members {
            // Everyone subscribes to the whole cell, group keys included.
            assert!(
                allows(&acl, who, "declare_subscriber", "armada/circle/**"),
                "{who}"
            );
            assert!(
                allows(&acl, who, "declare_subscriber", "armada/circle/_group/**"),
                "{who}"
            );
            for target in members {
                let hold = g(&format!("hold/{target}"));
                assert_eq!(
                    allows(&acl, who, "put", &hold),
                    who == target,
                    "{who} on {hold}"
                );
            }
            assert_eq!(
                allows(&acl, who, "put", &g("start")),
                who == "m",
                "{who}: start"
            );
            for t in ["resume", "shutdown", "disturb"] {
                assert_eq!(
                    allows(&acl, who, "put", &g(t)),
                    operators.contains(&who),
                    "{who}: {t}"
                );
            }
            // A live master's targets: operators (and the master, under its own keys).
            assert_eq!(
                allows(&acl, who, "put", "armada/circle/m/target"),
                operators.contains(&who) || who == "m",
                "{who}: target"
            );
            // The key of the former single group command is nobody's.
            assert!(!allows(&acl, who, "put", &g("command")), "{who}");
            // Own streams only.
            for arm in ["m", "r1", "r2"] {
                let pose = format!("armada/circle/{arm}/pose-planned");
                assert_eq!(
                    allows(&acl, who, "put", &pose),
                    who == arm,
                    "{who} on {pose}"
                );
            }
        }
        // A certificate of the CA with a name that is not in the cell gets nothing.
        assert!(!allows(&acl, "_operator-bob", "put", &g("resume")));
        assert!(!allows(
            &acl,
            "_operator-bob",
            "declare_subscriber",
            "armada/circle/**"
        ));
    }
}
