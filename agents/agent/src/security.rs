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
//! | every arm and the launcher | declare subscribers, send queries, declare liveliness subscribers, query liveliness | `armada/<cell>/**` |
//! | every arm and the launcher | `put` group commands | `armada/<cell>/_group/command` |
//! | arm `<arm>` only | `put`, `reply`, declare queryables and liveliness tokens | `armada/<cell>/<arm>/**` |
//!
//! and every process sends anything on `armada/<cell>/**` to any of them (the egress rule).
//! Everything else is denied, including any traffic from a session that matches no subject (a
//! certificate of the CA whose name is not in the cell) and every key outside the cell.

use std::path::{Path, PathBuf};

use armada_motion::{Cell, LAUNCHER_IDENTITY, Security};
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
    /// This session's identity: an arm id or [`LAUNCHER_IDENTITY`] (its certificate's common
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
    /// `identity` must be one of [`Cell::identities`]: an arm id or [`LAUNCHER_IDENTITY`].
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
            identity: identity.to_string(),
            ca: cell.security.ca_certificate(),
            certificate: cell.security.certificate(identity),
            key: cell.security.key(identity),
        }))
    }

    /// Whether this is the launcher's (operator's) identity rather than an arm's.
    pub fn is_launcher(&self) -> bool {
        self.identity == LAUNCHER_IDENTITY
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
    pub fn access_control_json(&self) -> serde_json::Value {
        let cell = &self.cell;
        let everyone: Vec<String> = self
            .arms
            .iter()
            .map(|a| subject_id(a))
            .chain(std::iter::once("launcher".to_string()))
            .collect();
        let mut subjects = vec![json!({
            "id": "launcher",
            "cert_common_names": [LAUNCHER_IDENTITY],
        })];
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
                "id": "group-command",
                "messages": ["put"],
                "flows": ["ingress"],
                "permission": "allow",
                "key_exprs": [format!("armada/{cell}/_group/command")],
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
        ];
        let mut policies = vec![json!({
            "id": "members",
            "rules": ["cell-declarations", "group-command", "to-members"],
            "subjects": everyone,
        })];
        for arm in &self.arms {
            let subject = subject_id(arm);
            let rule = format!("own-keys-{arm}");
            subjects.push(json!({ "id": subject, "cert_common_names": [arm] }));
            rules.push(json!({
                "id": rule,
                "messages": ["put", "reply", "declare_queryable", "liveliness_token"],
                "flows": ["ingress"],
                "permission": "allow",
                "key_exprs": [format!("armada/{cell}/{arm}/**")],
            }));
            policies.push(json!({
                "id": format!("own-{arm}"),
                "rules": [rule],
                "subjects": [subject],
            }));
        }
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
/// the cell (`<arm>.pem`, `<arm>.key`, `_launcher.pem`, `_launcher.key`) into `spec.dir`, the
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
    let layout = Security {
        tls: cell.security.tls,
        certs: spec.dir.clone(),
        line: None,
    };
    let identities = cell.identities();
    let mut files = vec![(layout.ca_certificate(), false), (layout.ca_key(), true)];
    for id in &identities {
        files.push((layout.certificate(id), false));
        files.push((layout.key(id), true));
    }
    if !spec.force {
        let existing: Vec<PathBuf> = files
            .iter()
            .filter(|(p, _)| p.exists())
            .map(|(p, _)| p.clone())
            .collect();
        if !existing.is_empty() {
            return Err(AgentError::CertificatesExist { paths: existing });
        }
    }

    let now = time::OffsetDateTime::now_utc();
    // An hour of slack for clocks that disagree a little between machines.
    let not_before = now - time::Duration::hours(1);
    let not_after = now + time::Duration::days(i64::from(spec.days.max(1)));
    let generation = |identity: &str| {
        let identity = identity.to_string();
        move |e: rcgen::Error| AgentError::CertificateGeneration {
            identity,
            detail: e.to_string(),
        }
    };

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
    ca.not_before = not_before;
    ca.not_after = not_after;
    let ca_key = KeyPair::generate().map_err(generation("CA"))?;
    let ca_cert = ca.self_signed(&ca_key).map_err(generation("CA"))?;
    let issuer = Issuer::from_params(&ca, &ca_key);

    let names: Vec<String> = LOOPBACK_NAMES
        .iter()
        .map(|n| n.to_string())
        .chain(spec.names.iter().cloned())
        .collect();
    let mut contents = vec![ca_cert.pem(), ca_key.serialize_pem()];
    for id in &identities {
        let mut p = CertificateParams::new(names.clone()).map_err(generation(id))?;
        p.distinguished_name = DistinguishedName::new();
        p.distinguished_name
            .push(DnType::OrganizationName, "armada");
        p.distinguished_name.push(DnType::CommonName, id.as_str());
        p.is_ca = IsCa::ExplicitNoCa;
        p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        p.extended_key_usages = vec![
            ExtendedKeyUsagePurpose::ServerAuth,
            ExtendedKeyUsagePurpose::ClientAuth,
        ];
        p.use_authority_key_identifier_extension = true;
        p.not_before = not_before;
        p.not_after = not_after;
        let key = KeyPair::generate().map_err(generation(id))?;
        let cert = p.signed_by(&key, &issuer).map_err(generation(id))?;
        contents.push(cert.pem());
        contents.push(key.serialize_pem());
    }

    create_private_dir(&spec.dir)?;
    for ((path, private), text) in files.iter().zip(&contents) {
        write_file(path, text, *private)?;
    }
    Ok(files.into_iter().map(|(p, _)| p).collect())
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
