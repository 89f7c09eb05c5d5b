//! How slaves hang off their leaders: the `coupling` table and the `follows` order.

use armada_protocol::ArmId;
use serde::Deserialize;
use toml::Spanned;

use super::{Arm, Resolver, Role};
use crate::MotionError;
use crate::coupling::Coupling;
use crate::pose::PoseSpec;

#[derive(Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub(super) enum CouplingFile {
    Rigid {
        offset: Option<PoseSpec>,
    },
    Circle {
        center: PoseSpec,
        radius: f64,
        turns: f64,
    },
}

impl Resolver<'_> {
    /// A slave's `coupling` table as a [`Coupling`], its values checked.
    pub(super) fn coupling(
        &self,
        c: &Spanned<CouplingFile>,
        key: &str,
    ) -> Result<Coupling, MotionError> {
        let at = c.span().start;
        Ok(match c.get_ref() {
            CouplingFile::Rigid { offset } => Coupling::Rigid {
                offset: match offset {
                    Some(o) => Some(self.pose(o, at, &format!("{key}.offset"))?),
                    None => None,
                },
            },
            CouplingFile::Circle {
                center,
                radius,
                turns,
            } => {
                if !(radius.is_finite() && *radius > 0.0) {
                    return Err(self.err(
                        Some(at),
                        format!("{key}.radius"),
                        format!("{radius} m must be positive"),
                    ));
                }
                if !(turns.is_finite() && *turns > 0.0) {
                    return Err(self.err(
                        Some(at),
                        format!("{key}.turns"),
                        format!("{turns} must be positive"),
                    ));
                }
                Coupling::Circle {
                    center: self.pose(center, at, &format!("{key}.center"))?,
                    radius: *radius,
                    turns: *turns,
                }
            }
        })
    }

    /// Leaders before followers; a `follows` cycle (which cannot reach the master) is an error.
    pub(super) fn topological_order(
        &self,
        arms: &[Arm],
        master: usize,
    ) -> Result<Vec<usize>, MotionError> {
        let mut order = vec![master];
        let mut placed = vec![false; arms.len()];
        placed[master] = true;
        while order.len() < arms.len() {
            let before = order.len();
            for (i, a) in arms.iter().enumerate() {
                if let Role::Slave { leader, .. } = a.role
                    && !placed[i]
                    && placed[leader]
                {
                    placed[i] = true;
                    order.push(i);
                }
            }
            if order.len() == before {
                let stuck: Vec<&str> = arms
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| !placed[*i])
                    .map(|(_, a)| a.id.as_str())
                    .collect();
                let first = arms.iter().find(|a| !placed[self.index(arms, &a.id)]);
                return Err(MotionError::CellInvalid {
                    file: self.path.to_path_buf(),
                    line: first.map(|a| a.line),
                    key: "follows".into(),
                    detail: format!(
                        "arms {} follow each other in a cycle that never reaches the master",
                        stuck.join(", ")
                    ),
                });
            }
        }
        Ok(order)
    }

    fn index(&self, arms: &[Arm], id: &ArmId) -> usize {
        arms.iter().position(|a| a.id == *id).unwrap_or(0)
    }
}
