//! What the URDFs do not know about the cell's geometry: shapes on an arm's tool (what it
//! carries), obstacles in the world, and contacts that are intended.
//!
//! ```toml
//! clearance = 0.02                                # m, least distance between bodies
//! allow = [["r1:tool", "r2:tool"]]                # intended contacts: "<arm>:<link>" or "<obstacle>"
//!
//! [[arm]]
//! # …
//! tool_geometry = [                               # in the arm's tip (flange) frame
//!   { cylinder = { radius = 0.03, length = 0.2 }, origin = { xyz = [0.0, 0.0, 0.1] } },
//! ]
//!
//! [[obstacle]]
//! id = "table"
//! box = [1.2, 0.8, 0.05]                          # or cylinder / capsule = { radius, length }, sphere = r
//! pose = { xyz = [0.6, 0.0, -0.03] }              # in the world
//!
//! [[obstacle]]
//! id = "fixture"
//! mesh = { file = "meshes/fixture.stl", scale = [0.001, 0.001, 0.001] }  # STL or OBJ, its hull
//! ```
//!
//! Every shape has exactly one of `box`, `cylinder`, `capsule`, `sphere`, `mesh`; cylinders and
//! capsules run along their frame's z axis, as in URDF. A mesh's `file` is relative to the cell
//! file (or `file://`, `package://` as in a URDF: `armada_kinematics::mesh`) and counts as its
//! convex hull. A tool's bodies are named `tool` (in errors and in `allow`).

use armada_kinematics::{Body, Shape};
use nalgebra::Isometry3;
use serde::Deserialize;
use toml::Spanned;

use super::Resolver;
use crate::MotionError;
use crate::pose::PoseSpec;

/// The name of the bodies on an arm's tool.
pub const TOOL_LINK: &str = "tool";

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RadiusLength {
    radius: f64,
    length: f64,
}

/// A mesh the cell file names: its file and scale.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct MeshFile {
    file: String,
    scale: Option<[f64; 3]>,
}

/// One shape of a tool: its kind and its pose in the tip frame.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ToolShapeFile {
    #[serde(rename = "box")]
    cuboid: Option<[f64; 3]>,
    cylinder: Option<RadiusLength>,
    capsule: Option<RadiusLength>,
    sphere: Option<f64>,
    mesh: Option<MeshFile>,
    origin: Option<PoseSpec>,
}

/// One `[[obstacle]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ObstacleFile {
    id: Spanned<String>,
    #[serde(rename = "box")]
    cuboid: Option<[f64; 3]>,
    cylinder: Option<RadiusLength>,
    capsule: Option<RadiusLength>,
    sphere: Option<f64>,
    mesh: Option<MeshFile>,
    pose: Option<PoseSpec>,
}

/// An obstacle of the cell: a body fixed in the world.
#[derive(Debug, Clone)]
pub struct Obstacle {
    /// Its id (unique among the cell's arms and obstacles).
    pub id: String,
    /// Its body, posed in the world (`frame` 0).
    pub body: Body,
}

/// The one shape of `cuboid`/`cylinder`/`capsule`/`sphere`/`mesh` (already read), or what is
/// wrong.
fn one_shape(
    cuboid: &Option<[f64; 3]>,
    cylinder: &Option<RadiusLength>,
    capsule: &Option<RadiusLength>,
    sphere: &Option<f64>,
    mesh: Option<Shape>,
) -> Result<Shape, String> {
    let mut found: Vec<Shape> = mesh.into_iter().collect();
    if let Some(size) = cuboid {
        found.push(Shape::Box { size: *size });
    }
    if let Some(c) = cylinder {
        found.push(Shape::Cylinder {
            radius: c.radius,
            length: c.length,
        });
    }
    if let Some(c) = capsule {
        found.push(Shape::Capsule {
            radius: c.radius,
            length: c.length,
        });
    }
    if let Some(r) = sphere {
        found.push(Shape::Sphere { radius: *r });
    }
    match found.as_slice() {
        [one] => Ok(one.clone()),
        [] => Err("needs one of `box`, `cylinder`, `capsule`, `sphere`, `mesh`".into()),
        _ => Err("has more than one of `box`, `cylinder`, `capsule`, `sphere`, `mesh`".into()),
    }
}

impl Resolver<'_> {
    /// The hull of the mesh `m` the cell names at `key` (its file relative to the cell file),
    /// read through the resolver and kept in its list of files.
    fn mesh(
        &self,
        m: &Option<MeshFile>,
        at: Option<usize>,
        key: &str,
    ) -> Result<Option<Shape>, MotionError> {
        let Some(m) = m else {
            return Ok(None);
        };
        let key = format!("{key}.mesh");
        let (hull, path) =
            armada_kinematics::mesh::load(&key, &m.file, self.path, m.scale, self.read)
                .map_err(|e| self.err(at, key.as_str(), e.to_string()))?;
        if let Ok(mut files) = self.meshes.lock()
            && !files.contains(&path)
        {
            files.push(path);
        }
        Ok(Some(hull))
    }

    /// An arm's `tool_geometry`: each shape and its pose in the tip frame.
    pub(super) fn tool_geometry(
        &self,
        list: &Spanned<Vec<ToolShapeFile>>,
        key: &str,
    ) -> Result<Vec<(Isometry3<f64>, Shape)>, MotionError> {
        let at = Some(list.span().start);
        list.get_ref()
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let key = format!("{key}[{k}]");
                let mesh = self.mesh(&s.mesh, at, &key)?;
                let shape = one_shape(&s.cuboid, &s.cylinder, &s.capsule, &s.sphere, mesh)
                    .map_err(|d| self.err(at, key.as_str(), d))?;
                let origin = match &s.origin {
                    Some(p) => self.pose(p, list.span().start, &format!("{key}.origin"))?,
                    None => Isometry3::identity(),
                };
                Ok((origin, shape))
            })
            .collect()
    }

    /// The `[[obstacle]]` entries; `taken` are the arms' ids (an obstacle may not share one).
    pub(super) fn obstacles(
        &self,
        list: &[Spanned<ObstacleFile>],
        taken: &[&str],
    ) -> Result<Vec<Obstacle>, MotionError> {
        let mut out: Vec<Obstacle> = Vec::new();
        for o in list {
            let at = Some(o.span().start);
            let f = o.get_ref();
            let id = f.id.get_ref().clone();
            let key = format!("obstacle \"{id}\"");
            if id.is_empty() || id.contains(':') {
                return Err(self.err(
                    Some(f.id.span().start),
                    "obstacle.id",
                    format!("`{id}` must be a non-empty name without ':'"),
                ));
            }
            if taken.contains(&id.as_str()) || out.iter().any(|x| x.id == id) {
                return Err(self.err(
                    Some(f.id.span().start),
                    "obstacle.id",
                    format!("`{id}` is already the id of an arm or another obstacle"),
                ));
            }
            let mesh = self.mesh(&f.mesh, at, &key)?;
            let shape = one_shape(&f.cuboid, &f.cylinder, &f.capsule, &f.sphere, mesh)
                .map_err(|d| self.err(at, key.as_str(), d))?;
            let pose = match &f.pose {
                Some(p) => self.pose(p, o.span().start, &format!("{key}.pose"))?,
                None => Isometry3::identity(),
            };
            let body = Body::new(id.clone(), 0, pose, shape)
                .map_err(|e| self.err(at, key.as_str(), e.to_string()))?;
            out.push(Obstacle { id, body });
        }
        Ok(out)
    }

    /// The `allow` list: each name an obstacle, or `<arm>:<link>` of a link with collision
    /// geometry (or `<arm>:tool`).
    pub(super) fn allow(
        &self,
        list: Option<&Spanned<Vec<[String; 2]>>>,
        known: &dyn Fn(&str) -> bool,
    ) -> Result<Vec<[String; 2]>, MotionError> {
        let Some(list) = list else {
            return Ok(Vec::new());
        };
        for pair in list.get_ref() {
            for name in pair {
                if !known(name) {
                    return Err(self.err(
                        Some(list.span().start),
                        "allow",
                        format!(
                            "`{name}` is neither an obstacle nor `<arm>:<link>` of a link with \
                             collision geometry (or `<arm>:tool`)"
                        ),
                    ));
                }
            }
        }
        Ok(list.get_ref().clone())
    }
}
