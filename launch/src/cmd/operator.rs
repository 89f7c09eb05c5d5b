//! The operator identity of `armada command` and `armada disturb` in a secured cell.

use armada_agent::SessionSecurity;
use armada_motion::{Cell, LAUNCHER_IDENTITY, operator_identity};
use clap::Args;

/// Whose certificate an operator command uses in a secured cell.
#[derive(Debug, Clone, Args)]
pub struct OperatorArgs {
    /// In a secured cell, send as operator NAME of the cell's `[security] operators` (the
    /// certificate `_operator-NAME.pem` that `armada certs --operator NAME` writes) instead of
    /// the launcher (`_launcher.pem`).
    #[arg(long, value_name = "NAME")]
    pub operator: Option<String>,
}

impl OperatorArgs {
    /// The session security of this operator, or `None` for a cell whose security is off.
    pub fn security(&self, cell: &Cell) -> anyhow::Result<Option<SessionSecurity>> {
        let identity = self
            .operator
            .as_deref()
            .map_or_else(|| LAUNCHER_IDENTITY.to_string(), operator_identity);
        Ok(SessionSecurity::of_cell(cell, &identity)?)
    }
}
