//! The coupling constraint, evaluated in one place: where a slave's TCP must be, given where
//! its leader's TCP is and how far the master has progressed.
//!
//! The law (design brief §2; the paper's eq. 2.19, with the relative pose `X_s` constant for
//! coupled motion and a relative path for superposition motion):
//!
//! ```text
//! W_s = W_l · X_s(u)                          (cell world)
//! T_s = (W_B_s)⁻¹ · W_B_l · T_l · X_s(u)      (slave's base frame)
//! ```
//!
//! `W_l` is the leader's TCP in the cell world, `T_l` the same pose in the leader's base frame
//! (`W_l = W_B_l · T_l`), `W_B_*` the arms' base poses and `u ∈ [0, 1]` the master's normalised
//! progress. The leader's pose is right-multiplied by `X_s`, so the relative pose is kept
//! whatever the leader does, turns included (the paper's eq. 2.12, which right-multiplies the
//! master's body increment instead, is only equal to this while the master does not rotate).
//!
//! The planner, the agents, the recorder, the bench and the launcher all call
//! [`Setup::constraint`] or [`Setup::constraint_in_base`], so they agree on the constraint to
//! the last bit.

use nalgebra::Isometry3;

use crate::cell::{Cell, Role};
use crate::coupling::slave_world;
use crate::plan::Setup;

impl Setup {
    /// The coupling constraint on arm `slave` in the cell world: `W_s = W_l · X_s(u)`, with
    /// `leader_world_tcp` the leader's TCP pose in the cell world (`W_l`) and `u` the master's
    /// progress in `[0, 1]` (clamped by the relative law).
    ///
    /// `None` if `slave` has no relative law: the master, or an index outside the cell this
    /// setup was built for.
    ///
    /// ```no_run
    /// # fn main() -> Result<(), armada_motion::MotionError> {
    /// use armada_motion::{Cell, Role, plan::Setup};
    /// let cell = Cell::load("launch/cells/paper-carry.toml")?;
    /// let setup = Setup::new(&cell)?;
    /// for (i, arm) in cell.arms.iter().enumerate() {
    ///     let Role::Slave { leader, .. } = arm.role else { continue };
    ///     let l = &cell.arms[leader];
    ///     let Ok(home_tcp) = l.tcp(&l.home) else { continue };
    ///     let leader_world = l.base * home_tcp;
    ///     let w = setup.constraint(i, &leader_world, 0.0);
    ///     println!("{}: {w:?}", arm.id);
    /// }
    /// # Ok(()) }
    /// ```
    #[inline]
    pub fn constraint(
        &self,
        slave: usize,
        leader_world_tcp: &Isometry3<f64>,
        u: f64,
    ) -> Option<Isometry3<f64>> {
        let rel = self.relative.get(slave).copied().flatten()?;
        Some(slave_world(leader_world_tcp, &rel.at(u)))
    }

    /// The coupling constraint on arm `slave` in its own base frame (eq. 2.19):
    /// `T_s = (W_B_s)⁻¹ · W_B_l · T_l · X_s(u)`, with `leader_tcp` the leader's TCP pose in the
    /// leader's base frame (`T_l`, as its pose samples carry it). This is the pose the slave's
    /// IK solves for.
    ///
    /// `None` if `slave` is not a slave of `cell` or has no relative law in this setup.
    #[inline]
    pub fn constraint_in_base(
        &self,
        cell: &Cell,
        slave: usize,
        leader_tcp: &Isometry3<f64>,
        u: f64,
    ) -> Option<Isometry3<f64>> {
        let me = cell.arms.get(slave)?;
        let Role::Slave { leader, .. } = me.role else {
            return None;
        };
        let leader_world_tcp = cell.arms.get(leader)?.base * leader_tcp;
        // Through the world form, so both frames round alike: `(W_B_s)⁻¹ · ((W_B_l · T_l) · X_s)`.
        Some(me.base.inverse() * self.constraint(slave, &leader_world_tcp, u)?)
    }
}
