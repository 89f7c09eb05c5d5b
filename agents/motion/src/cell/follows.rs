//! How slaves hang off their leaders: the `coupling` table and the `follows` order.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use armada_protocol::ArmId;
use serde::Deserialize;
use toml::Spanned;

use super::{Arm, Resolver, Role};
use crate::MotionError;
use crate::coupling::{Coupling, PathSpec, RecordedPath, WaypointPath};
use crate::pose::PoseSpec;

/// Default ramp acceleration of a waypoint path: this many times its speed, per second (full
/// speed reached in 0.2 s).
pub const DEFAULT_PATH_ACCEL_PER_SPEED: f64 = 5.0;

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
    Path {
        points: Vec<PoseSpec>,
        speed: f64,
        angular_speed: Option<f64>,
        accel: Option<f64>,
        #[serde(default)]
        blend: f64,
        #[serde(default)]
        wait: bool,
    },
    Csv {
        file: String,
        #[serde(default)]
        wait: bool,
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
            CouplingFile::Path {
                points,
                speed,
                angular_speed,
                accel,
                blend,
                wait,
            } => {
                let points = points
                    .iter()
                    .enumerate()
                    .map(|(k, p)| self.pose(p, at, &format!("{key}.points[{k}]")))
                    .collect::<Result<Vec<_>, _>>()?;
                let spec = PathSpec {
                    points,
                    speed: *speed,
                    angular_speed: *angular_speed,
                    accel: accel.unwrap_or(speed * DEFAULT_PATH_ACCEL_PER_SPEED),
                    blend: *blend,
                };
                let path = WaypointPath::new(spec)
                    .map_err(|p| self.err(Some(at), format!("{key}.{}", p.field), p.detail))?;
                Coupling::Path {
                    path: Arc::new(path),
                    wait: *wait,
                }
            }
            CouplingFile::Csv { file, wait } => {
                let dir = self.path.parent().unwrap_or(Path::new("."));
                let csv = if Path::new(file).is_absolute() {
                    PathBuf::from(file)
                } else {
                    dir.join(file)
                };
                let text = self.read_text(&csv).map_err(|source| {
                    self.err(
                        Some(at),
                        format!("{key}.file"),
                        format!("cannot read {}: {source}", csv.display()),
                    )
                })?;
                let path = RecordedPath::parse(&text, &csv)?;
                Coupling::Recorded {
                    path: Arc::new(path),
                    wait: *wait,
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
