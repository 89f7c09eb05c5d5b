//! # armada-motion
//!
//! Coordinated planning for armada: only the master's path is planned; every slave's path
//! follows from the coupling law `W_s(t) = W_m(t) · X_s(t)` (the paper's eq. 2.19 with a
//! relative pose). This crate does it offline, so a cell can be checked to the last digit before
//! any process or network is involved; the agents run the same functions live.
//!
//! - [`Cell`]: a cell file (TOML, `deny_unknown_fields`) validated with errors naming the file,
//!   line and key; every arm's URDF loaded and its IK solver proven; the `[disturbance]`
//!   section ([`DisturbanceSpec`]).
//! - [`coupling`]: the law, coupled ([`coupling::Relative::Fixed`]) and superposition
//!   ([`coupling::Relative::Circle`], and paths in time: timed waypoints
//!   [`coupling::WaypointPath`], recorded samples [`coupling::RecordedPath`]);
//!   [`plan::Setup::constraint`] and
//!   [`plan::Setup::constraint_in_base`] evaluate it for a slave, for the planner, the agents
//!   and the launcher alike.
//! - [`trajectory`]: the master's time law (linear + slerp, quintic per segment).
//! - [`plan()`]: approach, sampling at the control period, IK with branch continuity,
//!   preflight (reach, position / velocity / acceleration limits, branch flips, [`clearance`]
//!   between arms' collision bodies) and group time scaling; [`output`] writes the CSVs and `summary.json` (the SVG figures are drawn by
//!   `armada-figures`, outside this crate).
//! - [`preflight()`]: the same checks streamed one period at a time in bounded memory, for
//!   agents and launchers that only need to know the path passes (and its time scale);
//!   [`plan::Setup::joints_at`] gives an arm's planned joints at any phase instead of keeping
//!   them.
//! - [`calibrate`]: a base pose from points touched by two arms.
//! - [`live`]: a master driven live (`task = "live"`, [`Cell::is_live`]): its `[arm.live]`
//!   limits and workspace ([`LiveSpec`]) and the online trajectory generator [`Otg`] that turns
//!   targets streamed at run time into a limit-keeping path, one control period at a time.
//! - [`driver`]: each arm's `driver` table (simulated servo, ABB EGM, UR RTDE), checked on
//!   load.
//!
//! ```no_run
//! # fn main() -> Result<(), armada_motion::MotionError> {
//! let cell = armada_motion::Cell::load("launch/cells/paper-circle.toml")?;
//! let plan = armada_motion::plan(&cell)?;
//! armada_motion::output::write_plan(&cell, &plan, std::path::Path::new("runs/plan"))?;
//! println!("time scale {}", plan.time_scale);
//! # Ok(()) }
//! ```

mod error;

pub mod calibrate;
pub mod cell;
pub mod clearance;
mod constraint;
pub mod coupling;
pub mod driver;
pub mod live;
pub mod output;
pub mod plan;
pub mod pose;
pub mod preflight;
pub mod trajectory;

pub use cell::{
    Arm, Cell, DisturbanceSpec, Join, LAUNCHER_IDENTITY, MAX_OPERATOR_NAME, OPERATOR_PREFIX,
    Obstacle, OnStall, Reaction, Role, Security, Track, operator_identity,
};
pub use clearance::PairClearance;
pub use driver::{DriverSpec, EgmSpec, RtdeSpec, SimSpec};
pub use error::{Contact, LimitKind, MotionError};
pub use live::{LiveSpec, LiveState, Otg, TargetRejection};
pub use plan::{ArmPlan, ArmSummary, Plan, plan, plan_with};
pub use preflight::{Preflight, preflight};
