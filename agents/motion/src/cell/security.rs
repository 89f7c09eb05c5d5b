//! The cell's `[security]` section and the identity of the operator-side processes.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use super::Resolver;
use crate::MotionError;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SecurityFile {
    tls: Spanned<bool>,
    certs: Option<Spanned<String>>,
    operators: Option<Vec<Spanned<String>>>,
}

/// The identity (certificate common name) of the operator-side processes of a secured cell:
/// the launcher's hub, `armada disturb`, a test's monitor. It starts with `_`, so it can never
/// be an arm id.
pub const LAUNCHER_IDENTITY: &str = "_launcher";

/// What an operator's identity starts with: operator `NAME` of `[security] operators` has the
/// identity (certificate common name) `_operator-NAME`, which no arm id can be.
pub const OPERATOR_PREFIX: &str = "_operator-";

/// The identity of operator `name` of `[security] operators`: `_operator-<name>`.
pub fn operator_identity(name: &str) -> String {
    format!("{OPERATOR_PREFIX}{name}")
}

/// The longest operator name: its identity, `_operator-<name>`, is one key segment.
pub const MAX_OPERATOR_NAME: usize = armada_protocol::MAX_SEGMENT_LEN - OPERATOR_PREFIX.len();

/// The cell's `[security]` section: whether its sessions use mutually authenticated TLS with
/// access control, and where the certificates are.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Security {
    /// `tls`: sessions use TLS with client certificates and the cell's access-control rules.
    pub tls: bool,
    /// `certs`: the directory `armada certs` writes and the sessions read (relative paths are
    /// resolved against the cell file's directory; default `certs/<cell name>` next to it).
    pub certs: PathBuf,
    /// `operators`: the names of the people (or tools) besides the launcher who may resume,
    /// shut down and disturb the group; each has the identity [`operator_identity`]. Empty by
    /// default.
    pub operators: Vec<String>,
    /// 1-based line of the `[security]` table, when the cell has one.
    pub line: Option<usize>,
}

impl Security {
    /// The development CA's certificate, `<certs>/ca.pem` (every session's root of trust).
    pub fn ca_certificate(&self) -> PathBuf {
        self.certs.join("ca.pem")
    }

    /// The development CA's private key, `<certs>/ca.key`.
    pub fn ca_key(&self) -> PathBuf {
        self.certs.join("ca.key")
    }

    /// The certificate of `identity` (an arm id or [`LAUNCHER_IDENTITY`]), `<certs>/<id>.pem`.
    pub fn certificate(&self, identity: &str) -> PathBuf {
        self.certs.join(format!("{identity}.pem"))
    }

    /// The private key of `identity`, `<certs>/<id>.key`.
    pub fn key(&self, identity: &str) -> PathBuf {
        self.certs.join(format!("{identity}.key"))
    }
}

impl Resolver<'_> {
    /// The `[security]` section, or its defaults when the cell has none.
    pub(super) fn security(
        &self,
        section: Option<&Spanned<SecurityFile>>,
        name: &str,
        dir: &Path,
    ) -> Result<Security, MotionError> {
        let Some(section) = section else {
            return Ok(Security {
                tls: false,
                certs: dir.join("certs").join(name),
                operators: Vec::new(),
                line: None,
            });
        };
        let s = section.get_ref();
        let certs = match &s.certs {
            Some(c) if c.get_ref().trim().is_empty() => {
                return Err(self.err(
                    Some(c.span().start),
                    "security.certs",
                    "must name a directory",
                ));
            }
            Some(c) if Path::new(c.get_ref()).is_absolute() => PathBuf::from(c.get_ref()),
            Some(c) => dir.join(c.get_ref()),
            None => dir.join("certs").join(name),
        };
        let mut operators: Vec<String> = Vec::new();
        for o in s.operators.iter().flatten() {
            let name = o.get_ref();
            let problem = if let Some(p) = armada_protocol::segment_problem(name) {
                Some(p.to_string())
            } else if name.len() > MAX_OPERATOR_NAME {
                Some(format!(
                    "is {} bytes; an operator name has at most {MAX_OPERATOR_NAME}",
                    name.len()
                ))
            } else if operators.contains(name) {
                Some("is listed twice".to_string())
            } else {
                None
            };
            if let Some(p) = problem {
                return Err(self.err(
                    Some(o.span().start),
                    "security.operators",
                    format!("`{name}`: {p}"),
                ));
            }
            operators.push(name.clone());
        }
        Ok(Security {
            tls: *s.tls.get_ref(),
            certs,
            operators,
            line: Some(self.line(section.span().start)),
        })
    }
}
