//! The coordination law (design brief §2, the paper's eq. 2.19 with a relative pose):
//!
//! ```text
//! W_s(t) = W_m(t) · X_s(t)
//! T_s(t) = (W_B_s)⁻¹ · W_B_m · T_m(t) · X_s(t)
//! ```
//!
//! `X_s` is the slave TCP's pose in its leader's TCP frame: constant for coupled motion
//! ([`Relative::Fixed`]), a relative path for superposition motion: a circle placed at a pose
//! whose angle follows the master's progress `u` ([`Relative::Circle`]), or a path in time `t`
//! since the coordinated phase started: programmed waypoints ([`Relative::Path`],
//! [`WaypointPath`]) or recorded samples ([`Relative::Recorded`], [`RecordedPath`]).
//!
//! `t` is time along the relative path at time scale 1: the group's phase time divided by the
//! plan's time scale ([`path_time`]), so a path slows with the group, both when the plan is
//! scaled and when the run's phase rate drops (a hold, a speed request).

use std::f64::consts::TAU;
use std::sync::Arc;

use nalgebra::{Isometry3, Translation3};

mod recorded;
mod waypoints;

pub use recorded::{RECORDED_HEADER, RecordedPath};
pub use waypoints::{PathProblem, PathSpec, WaypointPath};

/// How a slave is coupled to its leader, as configured.
#[derive(Debug, Clone, PartialEq)]
pub enum Coupling {
    /// Keep a fixed relative pose: the one the arms have at home (`offset: None`, the paper's
    /// adaptive capture) or the given one.
    Rigid {
        /// The relative pose, if given.
        offset: Option<Isometry3<f64>>,
    },
    /// Draw a circle in the leader's TCP frame: `X(u) = C · Trans(r cos φ, r sin φ, 0)` with
    /// `φ = 2π · turns · u`.
    Circle {
        /// The circle's centre pose `C` in the leader's TCP frame (its xy plane is the circle's).
        center: Isometry3<f64>,
        /// Radius, m.
        radius: f64,
        /// Number of turns over the coordinated phase.
        turns: f64,
    },
    /// Follow waypoints in the leader's TCP frame at a speed relative to it (`kind = "path"`).
    Path {
        /// The timed path.
        path: Arc<WaypointPath>,
        /// Whether the master holds its last pose until the path ends, if it is longer than
        /// the master's task (otherwise that is a preflight error).
        wait: bool,
    },
    /// Follow a recorded relative path (`kind = "csv"`).
    Recorded {
        /// The samples.
        path: Arc<RecordedPath>,
        /// As for [`Coupling::Path`].
        wait: bool,
    },
}

impl Coupling {
    /// Whether the master holds its last pose until a longer relative path ends.
    pub fn waits(&self) -> bool {
        match self {
            Coupling::Path { wait, .. } | Coupling::Recorded { wait, .. } => *wait,
            Coupling::Rigid { .. } | Coupling::Circle { .. } => false,
        }
    }
}

/// Time along a relative path at phase time `phase` of a plan slowed by `scale` (≥ 1; a
/// non-finite or non-positive scale counts as 1, as in
/// [`MasterPath::sample`](crate::trajectory::MasterPath::sample)), s; 0 before the phase starts.
#[inline]
pub fn path_time(phase: f64, scale: f64) -> f64 {
    let scale = if scale.is_finite() && scale > 0.0 {
        scale
    } else {
        1.0
    };
    (phase / scale).max(0.0)
}

/// A slave's relative pose law after capture: `X_s` as a function of time `t` along the
/// relative path and of the master's normalised progress `u ∈ [0, 1]`.
#[derive(Debug, Clone, PartialEq)]
pub enum Relative {
    /// Constant relative pose (coupled motion).
    Fixed(Isometry3<f64>),
    /// A circle (superposition motion), see [`Coupling::Circle`].
    Circle {
        /// Centre pose in the leader's TCP frame.
        center: Isometry3<f64>,
        /// Radius, m.
        radius: f64,
        /// Turns over the coordinated phase.
        turns: f64,
    },
    /// A programmed waypoint path (superposition motion), see [`Coupling::Path`].
    Path(Arc<WaypointPath>),
    /// A recorded relative path (superposition motion), see [`Coupling::Recorded`].
    Recorded(Arc<RecordedPath>),
}

impl Relative {
    /// Resolves a configured coupling. For `rigid` without offset, `X = W_leader(0)⁻¹ · W_slave(0)`
    /// from the two TCP world poses at the start of the coordinated phase.
    pub fn capture(
        coupling: &Coupling,
        leader_world_at_start: &Isometry3<f64>,
        slave_world_at_home: &Isometry3<f64>,
    ) -> Relative {
        match coupling {
            Coupling::Rigid { offset: Some(x) } => Relative::Fixed(*x),
            Coupling::Rigid { offset: None } => {
                Relative::Fixed(leader_world_at_start.inverse() * slave_world_at_home)
            }
            Coupling::Circle {
                center,
                radius,
                turns,
            } => Relative::Circle {
                center: *center,
                radius: *radius,
                turns: *turns,
            },
            Coupling::Path { path, .. } => Relative::Path(Arc::clone(path)),
            Coupling::Recorded { path, .. } => Relative::Recorded(Arc::clone(path)),
        }
    }

    /// How long a relative path in time takes, s (`None` for the laws in the master's
    /// progress, which end with the master).
    pub fn duration(&self) -> Option<f64> {
        match self {
            Relative::Path(p) => Some(p.duration()),
            Relative::Recorded(p) => Some(p.duration()),
            Relative::Fixed(_) | Relative::Circle { .. } => None,
        }
    }

    /// `X_s(t, u)`: `t` s along the relative path ([`path_time`]), `u` the master's progress.
    /// Allocation-free.
    #[inline]
    pub fn at(&self, t: f64, progress: f64) -> Isometry3<f64> {
        match self {
            Relative::Fixed(x) => *x,
            Relative::Path(p) => p.at(t),
            Relative::Recorded(p) => p.at(t),
            Relative::Circle {
                center,
                radius,
                turns,
            } => {
                let phi = TAU * turns * progress.clamp(0.0, 1.0);
                center * Translation3::new(radius * phi.cos(), radius * phi.sin(), 0.0)
            }
        }
    }
}

/// The slave TCP's world pose: `W_s = W_m · X_s`.
#[inline]
pub fn slave_world(leader_world: &Isometry3<f64>, relative: &Isometry3<f64>) -> Isometry3<f64> {
    leader_world * relative
}

/// The slave TCP's pose in its own base frame (eq. 2.19):
/// `T_s = (W_B_s)⁻¹ · W_B_m · T_m · X_s`.
#[inline]
pub fn slave_in_base(
    slave_base: &Isometry3<f64>,
    leader_base: &Isometry3<f64>,
    leader_tcp: &Isometry3<f64>,
    relative: &Isometry3<f64>,
) -> Isometry3<f64> {
    slave_base.inverse() * leader_base * leader_tcp * relative
}
