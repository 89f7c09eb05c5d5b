//! `armada certs CELL`: a development CA and one certificate per identity of the cell.

use armada_agent::{
    DevCertificates, LOOPBACK_NAMES, write_dev_certificates, write_operator_certificate,
};
use armada_motion::Cell;

use crate::cli::CertsArgs;
use crate::exit::input;

/// The longest validity `--days` accepts (ten years).
const MAX_DAYS: u32 = 3650;

/// Writes the files and lists them, one per line.
pub fn run(args: &CertsArgs) -> anyhow::Result<()> {
    let cell = Cell::load(&args.cell)?;
    if args.days == 0 || args.days > MAX_DAYS {
        return Err(input(format!(
            "--days: {} must be 1..={MAX_DAYS}",
            args.days
        )));
    }
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| cell.security.certs.clone());
    let spec = DevCertificates {
        dir: dir.clone(),
        names: args.san.clone(),
        days: args.days,
        force: args.force,
    };
    if !args.operator.is_empty() {
        // Only operators' certificates, from the CA that is there.
        for name in &args.operator {
            for f in write_operator_certificate(&cell, &spec, name)? {
                println!("{}", f.display());
            }
        }
        eprintln!(
            "armada certs: operator certificates for {} valid {} days, signed by {}",
            args.operator.join(", "),
            args.days,
            dir.join("ca.pem").display()
        );
        return Ok(());
    }
    let files = write_dev_certificates(&cell, &spec)?;
    for f in &files {
        println!("{}", f.display());
    }
    let names: Vec<&str> = LOOPBACK_NAMES
        .iter()
        .copied()
        .chain(args.san.iter().map(String::as_str))
        .collect();
    eprintln!(
        "armada certs: a development CA and certificates for {} valid {} days for {}; private keys are mode 0600",
        cell.identities().join(", "),
        args.days,
        names.join(", ")
    );
    if !cell.security.tls {
        eprintln!(
            "armada certs: note: {} has no `[security] tls = true`, so its sessions do not use them yet",
            args.cell.display()
        );
    }
    if dir != cell.security.certs {
        eprintln!(
            "armada certs: note: the cell's sessions read {}, not {}",
            cell.security.certs.display(),
            dir.display()
        );
    }
    Ok(())
}
