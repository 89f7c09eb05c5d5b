//! Cell files: the TOML description of a group of arms, read with `deny_unknown_fields` and
//! validated into a [`Cell`] whose errors name the file, the line and the key.

use std::path::{Path, PathBuf};

use armada_kinematics::{Chain, CollisionModel, IkSolver};
use armada_protocol::{ArmId, CellName, ProtocolError, fnv1a64, segment_problem};
use nalgebra::Isometry3;
use serde::Deserialize;
use toml::Spanned;

mod disturbance;
mod follows;
mod geometry;
mod live;
mod security;

use disturbance::DisturbanceFile;
pub use disturbance::{
    DEFAULT_DISTURBANCE_ANGLE, DEFAULT_DISTURBANCE_DISTANCE, DisturbanceSpec, Reaction,
};
use follows::CouplingFile;
pub use geometry::{Obstacle, TOOL_LINK};
use geometry::{ObstacleFile, ToolShapeFile};
pub use live::LIVE_TASK;
use live::{LiveFile, TaskFile};
use security::SecurityFile;
pub use security::{
    LAUNCHER_IDENTITY, MAX_OPERATOR_NAME, OPERATOR_PREFIX, Security, operator_identity,
};

use crate::MotionError;
use crate::coupling::Coupling;
use crate::driver::{DriverFile, DriverSpec};
use crate::live::LiveSpec;
use crate::pose::{ORTHONORMAL_WARN, PoseSpec};
use crate::trajectory::Waypoint;

/// Default joint acceleration limit when the cell gives none: this many times the joint's
/// velocity limit, per second (full speed reached in 0.2 s).
pub const DEFAULT_ACCELERATION_PER_VELOCITY: f64 = 5.0;

/// Default preview: how many control periods ahead of its time stamp a sample is published.
pub const DEFAULT_PREVIEW_PERIODS: u32 = 4;

/// Default least distance between two arms' collision bodies, m.
pub const DEFAULT_CLEARANCE: f64 = 0.02;

/// Default distance under which an agent asks the group to slow down at run time, m.
pub const DEFAULT_SLOWDOWN: f64 = 0.05;

/// Default stale-data deadline: how many control periods a follower may go without a leader
/// sample for its execution time (after the preview is used up) before it faults.
pub const DEFAULT_DEADLINE_PERIODS: u32 = 5;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CellFile {
    name: Spanned<String>,
    period: Spanned<f64>,
    #[serde(default)]
    time_scaling: bool,
    preview: Option<Spanned<u32>>,
    deadline: Option<Spanned<u32>>,
    clearance: Option<Spanned<f64>>,
    slowdown: Option<Spanned<f64>>,
    allow: Option<Spanned<Vec<[String; 2]>>>,
    #[serde(default)]
    obstacle: Vec<Spanned<ObstacleFile>>,
    on_stall: Option<Spanned<OnStall>>,
    #[serde(default)]
    arm: Vec<Spanned<ArmFile>>,
    security: Option<Spanned<SecurityFile>>,
    disturbance: Option<Spanned<DisturbanceFile>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ArmFile {
    id: Spanned<String>,
    urdf: Spanned<String>,
    base_link: Option<String>,
    tip: Option<String>,
    base: Option<Spanned<PoseSpec>>,
    tool: Option<Spanned<PoseSpec>>,
    tool_geometry: Option<Spanned<Vec<ToolShapeFile>>>,
    home: Spanned<Vec<f64>>,
    acceleration: Option<Spanned<Vec<f64>>>,
    task: Option<Spanned<TaskFile>>,
    live: Option<Spanned<LiveFile>>,
    follows: Option<Spanned<String>>,
    coupling: Option<Spanned<CouplingFile>>,
    track: Option<Track>,
    machine: Option<Spanned<String>>,
    driver: Option<Spanned<DriverFile>>,
    join: Option<Spanned<Join>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct WaypointFile {
    to: PoseSpec,
    duration: f64,
}

/// Which of its leader's pose streams a slave follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Track {
    /// The leader's planned pose (default): exactly what `armada plan` computes.
    #[default]
    Planned,
    /// The leader's measured pose: follows disturbances of the leader.
    Measured,
}

/// When an arm joins its group (cell key `join`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
pub enum Join {
    /// At the start (default): the master starts once it is ready.
    #[default]
    #[serde(rename = "start")]
    Start,
    /// At any time (an open cell): the master starts without it; when its agent starts later
    /// the master admits it (its calibration must match the master's copy), it catches its
    /// moving constraint and couples. It may leave again (`armada command leave`).
    #[serde(rename = "any-time")]
    AnyTime,
}

/// What an arm does in the group.
#[derive(Debug, Clone, PartialEq)]
pub enum Role {
    /// The one arm whose path is planned, or driven live.
    Master {
        /// TCP waypoints in its own base frame (empty for a live master, whose planned path is
        /// standing at its home TCP).
        task: Vec<Waypoint>,
        /// For a live master (`task = "live"`), its `[arm.live]` table; `None` for a planned
        /// task.
        live: Option<LiveSpec>,
    },
    /// An arm that derives its path from its leader's.
    Slave {
        /// Index (in [`Cell::arms`]) of the arm it follows.
        leader: usize,
        /// How it is coupled to the leader.
        coupling: Coupling,
        /// Which leader stream it follows.
        track: Track,
    },
}

/// One arm of a cell, with its robot loaded and its IK solver proven.
#[derive(Debug, Clone)]
pub struct Arm {
    /// The arm's id (also its key-expression segment).
    pub id: ArmId,
    /// The URDF it was loaded from.
    pub urdf: PathBuf,
    /// The URDF text's FNV-1a 64 hash (so peers can tell they run the same model).
    pub model_hash: u64,
    /// IK solver (and through it the chain).
    pub solver: IkSolver,
    /// The collision bodies of the links its chain moves (its URDF's `<collision>` elements;
    /// empty when it has none).
    pub collision: CollisionModel,
    /// Pose of the arm's base in the cell world, `W_B`.
    pub base: Isometry3<f64>,
    /// TCP in the chain's tip frame.
    pub tool: Isometry3<f64>,
    /// Joints at the start, rad (or m).
    pub home: Vec<f64>,
    /// Joint acceleration limits, rad/s² (or m/s²).
    pub acceleration: Vec<f64>,
    /// Master or slave.
    pub role: Role,
    /// The machine this arm's agent runs on, if the cell says.
    pub machine: Option<String>,
    /// What moves the arm (its `driver` table; the simulated servo when absent).
    pub driver: DriverSpec,
    /// When it joins the group (key `join`).
    pub join: Join,
    /// 1-based line of the arm's table in the cell file.
    pub line: usize,
}

impl Arm {
    /// The kinematic chain.
    pub fn chain(&self) -> &Chain {
        self.solver.chain()
    }

    /// The TCP pose in the arm's base frame at joints `q`.
    pub fn tcp(&self, q: &[f64]) -> Result<Isometry3<f64>, armada_kinematics::KinematicsError> {
        Ok(self.chain().fk(q)? * self.tool)
    }

    /// Whether this arm is the master.
    pub fn is_master(&self) -> bool {
        matches!(self.role, Role::Master { .. })
    }
}

/// What an agent does when its own host stalled it: its control loop ran `deadline` periods
/// late or more while the group moved (cell key `on_stall`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OnStall {
    /// Fault `host_stall` (naming the stall's length): the group holds. The default, and the
    /// only choice, when any arm is on a real driver (the robot moved on, or stood, without
    /// its commands).
    Hold,
    /// Ride it out: the agent computes the periods it missed at the time law they had and
    /// goes on, counting the stall in its report. Only for a cell whose arms are all
    /// simulated. A master stalled past its preview leaves followers without samples for the
    /// periods it missed, and they jump: prefer `rebase`.
    Ride,
    /// Rebase: as `ride`, and a stalled master shifts the group's time law by the part of the
    /// stall its published preview did not cover, so every arm goes on from where the
    /// published path stopped, together, instead of jumping over the stall. Only for a cell
    /// whose arms are all simulated (the default there).
    Rebase,
}

/// A validated cell.
#[derive(Debug, Clone)]
pub struct Cell {
    /// The cell's name (also its key-expression segment).
    pub name: CellName,
    /// The cell file.
    pub file: PathBuf,
    /// Control period, s.
    pub period: f64,
    /// Whether a path that is too fast is slowed for all arms instead of rejected.
    pub time_scaling: bool,
    /// Preview, in control periods.
    pub preview: u32,
    /// Stale-data deadline, in control periods.
    pub deadline: u32,
    /// What an agent does when its host stalls it.
    pub on_stall: OnStall,
    /// The arms, in file order.
    pub arms: Vec<Arm>,
    /// Index of the master in `arms`.
    pub master: usize,
    /// Arm indices with every leader before its followers (the master first).
    pub order: Vec<usize>,
    /// The `[security]` section (TLS off, default certificate directory, when absent).
    pub security: Security,
    /// The `[disturbance]` section (its defaults when absent).
    pub disturbance: DisturbanceSpec,
    /// The least distance between two arms' collision bodies (or an arm's and an obstacle's)
    /// a plan may come to, m (key `clearance`, default [`DEFAULT_CLEARANCE`]; 0 turns the
    /// check off).
    pub clearance: f64,
    /// At run time, an arm that comes (or is about to come) this close to another arm or an
    /// obstacle asks the group to slow down, m (key `slowdown`, default [`DEFAULT_SLOWDOWN`],
    /// at least `clearance`); under `clearance` it faults `collision_risk`.
    pub slowdown: f64,
    /// The `[[obstacle]]` entries: bodies fixed in the world.
    pub obstacles: Vec<Obstacle>,
    /// Intended contacts (key `allow`): pairs of `<arm>:<link>` or obstacle ids whose distance
    /// is not checked.
    pub allow: Vec<[String; 2]>,
    /// The mesh files the cell file names itself (tools' and obstacles' `mesh`), as resolved.
    pub meshes: Vec<PathBuf>,
}

impl Cell {
    /// Reads and validates a cell file, loading every arm's URDF (paths relative to the file).
    pub fn load(path: impl AsRef<Path>) -> Result<Cell, MotionError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| MotionError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Cell::parse(&text, path)
    }

    /// Validates cell text as if read from `path` (URDF paths are relative to its directory).
    pub fn parse(text: &str, path: &Path) -> Result<Cell, MotionError> {
        Cell::parse_with(text, path, &|p| std::fs::read(p))
    }

    /// Validates cell text as if read from `path`, reading the files it names (URDFs, their
    /// collision meshes, recorded paths; their paths resolved as [`Cell::parse`] does) through
    /// `read` — e.g. the copies a recorded run carries.
    pub fn parse_with(
        text: &str,
        path: &Path,
        read: &dyn Fn(&Path) -> std::io::Result<Vec<u8>>,
    ) -> Result<Cell, MotionError> {
        let file: CellFile = toml::from_str(text).map_err(|e| {
            let (line, column) = e.span().map(|s| line_col(text, s.start)).unwrap_or((0, 0));
            MotionError::CellSyntax {
                file: path.to_path_buf(),
                line,
                column,
                detail: e.message().to_string(),
            }
        })?;
        Resolver {
            text,
            path,
            read,
            meshes: std::sync::Mutex::new(Vec::new()),
        }
        .resolve(file)
    }

    /// Every file the cell file names and its loading read: each arm's URDF, its collision
    /// meshes, and each recorded
    /// relative path, in cell order, each once (paths as resolved against the cell file's
    /// directory). With [`Cell::file`], what a copy of the cell needs.
    pub fn files(&self) -> Vec<PathBuf> {
        let mut files: Vec<PathBuf> = Vec::new();
        for a in &self.arms {
            let recorded = match &a.role {
                Role::Slave {
                    coupling: crate::coupling::Coupling::Recorded { path, .. },
                    ..
                } => Some(path.file().to_path_buf()),
                _ => None,
            };
            let meshes = a.collision.files().iter().cloned();
            for f in std::iter::once(a.urdf.clone())
                .chain(meshes)
                .chain(recorded)
            {
                if !files.contains(&f) {
                    files.push(f);
                }
            }
        }
        for m in &self.meshes {
            if !files.contains(m) {
                files.push(m.clone());
            }
        }
        files
    }

    /// The master's `[arm.live]` table, if the master is driven live (`task = "live"`).
    pub fn live(&self) -> Option<&LiveSpec> {
        match self.arms.get(self.master).map(|a| &a.role) {
            Some(Role::Master { live, .. }) => live.as_ref(),
            _ => None,
        }
    }

    /// Whether the master is driven live (`task = "live"`): its planned path is standing at
    /// its home TCP, duration 0, and its motion comes from targets at run time
    /// ([`crate::live::Otg`]).
    pub fn is_live(&self) -> bool {
        self.live().is_some()
    }

    /// The arm with id `id`.
    pub fn arm(&self, id: &str) -> Option<&Arm> {
        self.arms.iter().find(|a| a.id == id)
    }

    /// Index of the arm with id `id`.
    pub fn index_of(&self, id: &str) -> Option<usize> {
        self.arms.iter().position(|a| a.id == id)
    }

    /// Every identity that may join the cell when its security is on: each arm id, then the
    /// operators ([`Cell::operator_identities`]).
    pub fn identities(&self) -> Vec<String> {
        self.arms
            .iter()
            .map(|a| a.id.to_string())
            .chain(self.operator_identities())
            .collect()
    }

    /// The identities with operator rights (resume, shut down, disturb): [`LAUNCHER_IDENTITY`],
    /// then each of `[security] operators` as [`operator_identity`].
    pub fn operator_identities(&self) -> Vec<String> {
        std::iter::once(LAUNCHER_IDENTITY.to_string())
            .chain(self.security.operators.iter().map(|o| operator_identity(o)))
            .collect()
    }
}

/// 1-based (line, column) of a byte offset.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    // Spans fall on character boundaries; if one ever did not, count to the nearest one below.
    let mut end = offset.min(text.len());
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let before = &text[..end];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

struct Resolver<'a> {
    text: &'a str,
    path: &'a Path,
    /// Reads a file the cell names (the file system, or a recording's copies).
    read: &'a dyn Fn(&Path) -> std::io::Result<Vec<u8>>,
    /// The mesh files the cell file itself names (tools, obstacles), as read.
    meshes: std::sync::Mutex<Vec<PathBuf>>,
}

impl Resolver<'_> {
    /// A text file the cell names, read through [`Resolver::read`].
    fn read_text(&self, path: &Path) -> std::io::Result<String> {
        String::from_utf8((self.read)(path)?)
            .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e))
    }

    /// Whether this is the process's first warning about `key` of this file: a process that
    /// loads a cell more than once (the launcher does) says the same thing once.
    fn first_warning(&self, key: &str) -> bool {
        static WARNED: std::sync::Mutex<Vec<(PathBuf, String)>> = std::sync::Mutex::new(Vec::new());
        let mut warned = match WARNED.lock() {
            Ok(w) => w,
            Err(p) => p.into_inner(),
        };
        let this = (self.path.to_path_buf(), key.to_string());
        if warned.contains(&this) {
            return false;
        }
        warned.push(this);
        true
    }

    fn line(&self, offset: usize) -> usize {
        line_col(self.text, offset).0
    }

    /// `join = "any-time"`: not the master (the group starts with it), and no arm that joins
    /// at the start follows one (its leader would not be there).
    fn check_joins(&self, arms: &[Arm]) -> Result<(), MotionError> {
        let invalid = |a: &Arm, detail: String| MotionError::CellInvalid {
            file: self.path.to_path_buf(),
            line: Some(a.line),
            key: format!("arm \"{}\".join", a.id),
            detail,
        };
        for a in arms {
            match (&a.role, a.join) {
                (Role::Master { .. }, Join::AnyTime) => {
                    return Err(invalid(
                        a,
                        "the master cannot join at any time: the group starts with it".into(),
                    ));
                }
                (Role::Slave { leader, .. }, Join::Start)
                    if arms[*leader].join == Join::AnyTime =>
                {
                    return Err(invalid(
                        a,
                        format!(
                            "it joins at the start but follows `{}`, which joins at any time; \
                             give it `join = \"any-time\"` too",
                            arms[*leader].id
                        ),
                    ));
                }
                _ => {}
            }
        }
        Ok(())
    }

    fn err(
        &self,
        offset: Option<usize>,
        key: impl Into<String>,
        detail: impl Into<String>,
    ) -> MotionError {
        MotionError::CellInvalid {
            file: self.path.to_path_buf(),
            line: offset.map(|o| self.line(o)),
            key: key.into(),
            detail: detail.into(),
        }
    }

    /// A name that fails the protocol's segment rule, as an error at `offset` naming `key`.
    fn name_err(
        &self,
        offset: usize,
        key: impl Into<String>,
        source: ProtocolError,
    ) -> MotionError {
        MotionError::CellName {
            file: self.path.to_path_buf(),
            line: Some(self.line(offset)),
            key: key.into(),
            source: Box::new(source),
        }
    }

    fn pose(
        &self,
        spec: &PoseSpec,
        offset: usize,
        key: &str,
    ) -> Result<Isometry3<f64>, MotionError> {
        let (iso, notes) = spec
            .to_isometry()
            .map_err(|d| self.err(Some(offset), key, d))?;
        if notes.orthonormality_error > ORTHONORMAL_WARN && self.first_warning(key) {
            tracing::warn!(
                "{}:{}: {key}: the rotation matrix is {:.4} off orthonormal (|RᵀR − I|); \
                 using the nearest rotation, which changes its entries by at most {:.4}",
                self.path.display(),
                self.line(offset),
                notes.orthonormality_error,
                notes.largest_change
            );
        }
        Ok(iso)
    }

    /// A master's list of waypoints, each checked; `at` is the list's offset and `key` its key
    /// path (`arm "<id>".task`).
    fn waypoints(
        &self,
        list: &[WaypointFile],
        at: usize,
        key: &str,
    ) -> Result<Vec<Waypoint>, MotionError> {
        if list.is_empty() {
            return Err(self.err(Some(at), key, "needs at least one waypoint"));
        }
        let mut wps = Vec::with_capacity(list.len());
        for (k, w) in list.iter().enumerate() {
            let wkey = format!("{key}[{k}]");
            if !(w.duration.is_finite() && w.duration > 0.0) {
                return Err(self.err(
                    Some(at),
                    format!("{wkey}.duration"),
                    format!("{} s must be positive", w.duration),
                ));
            }
            let to = self.pose(&w.to, at, &format!("{wkey}.to"))?;
            wps.push(Waypoint {
                to,
                duration: w.duration,
            });
        }
        Ok(wps)
    }

    fn resolve(&self, file: CellFile) -> Result<Cell, MotionError> {
        let name = CellName::new(file.name.get_ref().as_str())
            .map_err(|e| self.name_err(file.name.span().start, "name", e))?;
        let period = *file.period.get_ref();
        if !(period.is_finite() && period > 0.0 && period <= 0.1) {
            return Err(self.err(
                Some(file.period.span().start),
                "period",
                format!("{period} s must be in (0, 0.1]"),
            ));
        }
        let preview = match &file.preview {
            Some(p) if *p.get_ref() == 0 || *p.get_ref() > 1000 => {
                return Err(self.err(
                    Some(p.span().start),
                    "preview",
                    "must be 1..=1000 control periods",
                ));
            }
            Some(p) => *p.get_ref(),
            None => DEFAULT_PREVIEW_PERIODS,
        };
        let deadline = match &file.deadline {
            Some(d) if *d.get_ref() == 0 || *d.get_ref() > 1000 => {
                return Err(self.err(
                    Some(d.span().start),
                    "deadline",
                    "must be 1..=1000 control periods",
                ));
            }
            Some(d) => *d.get_ref(),
            None => DEFAULT_DEADLINE_PERIODS,
        };
        let clearance = match &file.clearance {
            Some(c) if !(c.get_ref().is_finite() && *c.get_ref() >= 0.0) => {
                return Err(self.err(
                    Some(c.span().start),
                    "clearance",
                    format!("{} must be a distance ≥ 0 m", c.get_ref()),
                ));
            }
            Some(c) => *c.get_ref(),
            None => DEFAULT_CLEARANCE,
        };
        let slowdown = match &file.slowdown {
            Some(s) if !(s.get_ref().is_finite() && *s.get_ref() >= clearance) => {
                return Err(self.err(
                    Some(s.span().start),
                    "slowdown",
                    format!(
                        "{} must be a distance of at least the clearance, {clearance} m",
                        s.get_ref()
                    ),
                ));
            }
            Some(s) => *s.get_ref(),
            None => DEFAULT_SLOWDOWN.max(clearance),
        };
        if file.arm.is_empty() {
            return Err(self.err(None, "arm", "a cell needs at least one [[arm]]"));
        }
        let dir = self.path.parent().unwrap_or(Path::new("."));

        // First pass: ids, so that `follows` can refer forward.
        let mut ids: Vec<ArmId> = Vec::with_capacity(file.arm.len());
        for (i, a) in file.arm.iter().enumerate() {
            let span = a.get_ref().id.span().start;
            let id = ArmId::new(a.get_ref().id.get_ref().as_str())
                .map_err(|e| self.name_err(span, format!("arm[{i}].id"), e))?;
            if ids.contains(&id) {
                return Err(self.err(
                    Some(span),
                    format!("arm[{i}].id"),
                    format!("`{id}` is used twice"),
                ));
            }
            ids.push(id);
        }

        let mut arms = Vec::with_capacity(file.arm.len());
        let mut master: Option<usize> = None;
        for (i, spanned) in file.arm.iter().enumerate() {
            let line_offset = spanned.span().start;
            let a = spanned.get_ref();
            let id = ids[i].clone();
            let key = |k: &str| format!("arm \"{id}\".{k}");

            let urdf_rel = a.urdf.get_ref();
            let urdf = if Path::new(urdf_rel).is_absolute() {
                PathBuf::from(urdf_rel)
            } else {
                dir.join(urdf_rel)
            };
            let urdf_text = self.read_text(&urdf).map_err(|e| {
                self.err(
                    Some(a.urdf.span().start),
                    key("urdf"),
                    format!("cannot read {}: {e}", urdf.display()),
                )
            })?;
            let chain =
                Chain::from_urdf_text(&urdf_text, &urdf, a.base_link.as_deref(), a.tip.as_deref())
                    .map_err(|source| MotionError::Robot {
                        file: self.path.to_path_buf(),
                        arm: id.to_string(),
                        source,
                    })?;
            let mut collision =
                CollisionModel::from_urdf(&urdf_text, &chain, Some(&urdf), self.read).map_err(
                    |source| MotionError::Robot {
                        file: self.path.to_path_buf(),
                        arm: id.to_string(),
                        source,
                    },
                )?;
            if let Some(tg) = &a.tool_geometry {
                for (origin, shape) in self.tool_geometry(tg, &key("tool_geometry"))? {
                    collision
                        .add_on_tip(&chain, TOOL_LINK, origin, shape)
                        .map_err(|e| {
                            self.err(Some(tg.span().start), key("tool_geometry"), e.to_string())
                        })?;
                }
            }
            let dof = chain.dof();
            let solver = IkSolver::new(chain).map_err(|source| MotionError::Robot {
                file: self.path.to_path_buf(),
                arm: id.to_string(),
                source,
            })?;

            let base = match &a.base {
                Some(b) => self.pose(b.get_ref(), b.span().start, &key("base"))?,
                None => Isometry3::identity(),
            };
            let tool = match &a.tool {
                Some(t) => self.pose(t.get_ref(), t.span().start, &key("tool"))?,
                None => Isometry3::identity(),
            };

            let home = a.home.get_ref().clone();
            let home_at = Some(a.home.span().start);
            if home.len() != dof {
                return Err(self.err(
                    home_at,
                    key("home"),
                    format!(
                        "{} has {dof} joints, `home` has {} values",
                        urdf.display(),
                        home.len()
                    ),
                ));
            }
            if let Some((j, v)) = home.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(self.err(home_at, key("home"), format!("joint {} is {v}", j + 1)));
            }
            if let Err(e) = solver.chain().check_limits(&home, 1e-9) {
                return Err(self.err(home_at, key("home"), e.to_string()));
            }

            let acceleration = match &a.acceleration {
                Some(acc) => {
                    let v = acc.get_ref().clone();
                    if v.len() != dof || v.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
                        return Err(self.err(
                            Some(acc.span().start),
                            key("acceleration"),
                            format!("needs {dof} positive finite values (rad/s²), got {v:?}"),
                        ));
                    }
                    v
                }
                None => solver
                    .chain()
                    .joints()
                    .iter()
                    .map(|j| j.limits.velocity * DEFAULT_ACCELERATION_PER_VELOCITY)
                    .collect(),
            };

            // A machine name follows the same segment rule as arm ids (it names a host entry).
            if let Some(m) = &a.machine
                && let Some(problem) = segment_problem(m.get_ref())
            {
                return Err(self.err(
                    Some(m.span().start),
                    key("machine"),
                    format!(
                        "`{}` must be 1–64 letters, digits, `-` or `_`: {problem}",
                        m.get_ref()
                    ),
                ));
            }
            let machine = a.machine.as_ref().map(|m| m.get_ref().clone());
            let driver = match &a.driver {
                Some(d) => d.get_ref().resolve().map_err(|(field, detail)| {
                    self.err(
                        Some(d.span().start),
                        key(&format!("driver.{field}")),
                        detail,
                    )
                })?,
                None => DriverSpec::default(),
            };
            if let (DriverSpec::Sim(sim), Some(d)) = (&driver, &a.driver)
                && let Some(start) = &sim.start
            {
                let at = Some(d.span().start);
                if start.len() != dof {
                    return Err(self.err(
                        at,
                        key("driver.start"),
                        format!(
                            "{} has {dof} joints, `start` has {}",
                            urdf.display(),
                            start.len()
                        ),
                    ));
                }
                if let Err(e) = solver.chain().check_limits(start, 1e-9) {
                    return Err(self.err(at, key("driver.start"), e.to_string()));
                }
            }

            if let Some(l) = &a.live
                && !matches!(
                    a.task.as_ref().map(Spanned::get_ref),
                    Some(TaskFile::Word(_))
                )
            {
                return Err(self.err(
                    Some(l.span().start),
                    key("live"),
                    "only a live master (`task = \"live\"`) has an [arm.live] table",
                ));
            }
            let role = match (&a.task, &a.follows, &a.coupling) {
                (Some(task), None, None) => {
                    if let Some(m) = master {
                        return Err(self.err(
                            Some(task.span().start),
                            key("task"),
                            format!("two masters: `{}` already has a task; every other arm needs `follows` and `coupling`", ids[m]),
                        ));
                    }
                    if a.track.is_some() {
                        return Err(self.err(
                            Some(line_offset),
                            key("track"),
                            "only a slave tracks a leader",
                        ));
                    }
                    master = Some(i);
                    match task.get_ref() {
                        TaskFile::Waypoints(list) => Role::Master {
                            task: self.waypoints(list, task.span().start, &key("task"))?,
                            live: None,
                        },
                        TaskFile::Word(word) => {
                            let home_tcp =
                                solver
                                    .chain()
                                    .fk(&home)
                                    .map_err(|source| MotionError::Robot {
                                        file: self.path.to_path_buf(),
                                        arm: id.to_string(),
                                        source,
                                    })?
                                    * tool;
                            let live = self.live_task(
                                word,
                                task.span().start,
                                a.live.as_ref(),
                                &key("task"),
                                &key("live"),
                                &home_tcp,
                            )?;
                            Role::Master {
                                task: Vec::new(),
                                live: Some(live),
                            }
                        }
                    }
                }
                (Some(task), _, _) => {
                    return Err(self.err(
                        Some(task.span().start),
                        key("task"),
                        "an arm with a task is the master and cannot also have `follows`/`coupling`",
                    ));
                }
                (None, Some(f), Some(c)) => {
                    let leader_id = f.get_ref();
                    let Some(leader) = ids.iter().position(|x| x == leader_id.as_str()) else {
                        let known: Vec<&str> = ids.iter().map(ArmId::as_str).collect();
                        return Err(self.err(
                            Some(f.span().start),
                            key("follows"),
                            format!("unknown arm `{leader_id}`; arms are: {}", known.join(", ")),
                        ));
                    };
                    if leader == i {
                        return Err(self.err(
                            Some(f.span().start),
                            key("follows"),
                            "an arm cannot follow itself",
                        ));
                    }
                    let coupling = self.coupling(c, &key("coupling"))?;
                    Role::Slave {
                        leader,
                        coupling,
                        track: a.track.unwrap_or_default(),
                    }
                }
                (None, None, _) => {
                    return Err(self.err(
                        Some(line_offset),
                        key("follows"),
                        "every arm but the master needs `follows` (and `coupling`); the master needs `task`",
                    ));
                }
                (None, Some(f), None) => {
                    return Err(self.err(
                        Some(f.span().start),
                        key("coupling"),
                        "a slave needs a `coupling`",
                    ));
                }
            };

            arms.push(Arm {
                id,
                urdf,
                model_hash: fnv1a64(urdf_text.as_bytes()),
                solver,
                collision,
                base,
                tool,
                home,
                acceleration,
                role,
                machine,
                driver,
                join: a.join.as_ref().map_or(Join::Start, |j| *j.get_ref()),
                line: self.line(line_offset),
            });
        }

        let Some(master) = master else {
            return Err(self.err(
                None,
                "arm.task",
                "no arm has a `task`: exactly one arm must be the master",
            ));
        };
        let order = self.topological_order(&arms, master)?;
        self.check_joins(&arms)?;
        let security = self.security(file.security.as_ref(), name.as_str(), dir)?;
        let disturbance = self.disturbance(file.disturbance.as_ref())?;
        let real = arms
            .iter()
            .find(|a| !matches!(a.driver, crate::driver::DriverSpec::Sim(_)));
        let on_stall = match (&file.on_stall, real) {
            (Some(o), Some(a)) if *o.get_ref() != OnStall::Hold => {
                let name = if *o.get_ref() == OnStall::Ride {
                    "ride"
                } else {
                    "rebase"
                };
                return Err(self.err(
                    Some(o.span().start),
                    "on_stall",
                    format!(
                        "\"{name}\" is only for cells whose arms are all simulated; arm {} is on a real driver",
                        a.id
                    ),
                ));
            }
            (Some(o), _) => *o.get_ref(),
            (None, Some(_)) => OnStall::Hold,
            (None, None) => OnStall::Rebase,
        };
        let ids: Vec<&str> = arms.iter().map(|a: &Arm| a.id.as_str()).collect();
        let obstacles = self.obstacles(&file.obstacle, &ids)?;
        let known = |name: &str| {
            obstacles.iter().any(|o| o.id == name)
                || name.split_once(':').is_some_and(|(arm, link)| {
                    arms.iter().any(|a| {
                        a.id.as_str() == arm && a.collision.bodies().iter().any(|b| b.link == link)
                    })
                })
        };
        let allow = self.allow(file.allow.as_ref(), &known)?;
        Ok(Cell {
            name,
            file: self.path.to_path_buf(),
            period,
            time_scaling: file.time_scaling,
            preview,
            deadline,
            on_stall,
            arms,
            master,
            order,
            security,
            disturbance,
            clearance,
            slowdown,
            obstacles,
            allow,
            meshes: self.meshes.lock().map(|m| m.clone()).unwrap_or_default(),
        })
    }
}
