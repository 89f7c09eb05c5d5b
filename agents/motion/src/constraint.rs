//! The coupling constraint, evaluated in one place: where a slave's TCP must be, given where
//! its leader's TCP is and how far the master has progressed.
//!
//! The law (design brief §2; the paper's eq. 2.19, with the relative pose `X_s` constant for
//! coupled motion and a relative path for superposition motion):
//!
//! ```text
//! W_s = W_l · X_s(t, u)                          (cell world)
//! T_s = (W_B_s)⁻¹ · W_B_l · T_l · X_s(t, u)      (slave's base frame)
//! ```
//!
//! `W_l` is the leader's TCP in the cell world, `T_l` the same pose in the leader's base frame
//! (`W_l = W_B_l · T_l`), `W_B_*` the arms' base poses, `t` the time along a relative path
//! (the phase time at time scale 1, [`path_time`](crate::coupling::path_time)) and
//! `u ∈ [0, 1]` the master's normalised progress ([`Setup::clock`] gives both for a phase).
//! The leader's pose is right-multiplied by `X_s`, so the relative pose is kept whatever the
//! leader does, turns included (the paper's eq. 2.12, which right-multiplies the
//! master's body increment instead, is only equal to this while the master does not rotate).
//!
//! The planner, the agents, the recorder, the bench and the launcher all call
//! [`Setup::constraint`] or [`Setup::constraint_in_base`], so they agree on the constraint to
//! the last bit.

use nalgebra::Isometry3;

use crate::cell::{Cell, Role};
use crate::coupling::{Relative, slave_world};
use crate::plan::Setup;

impl Setup {
    /// The clock of the relative laws at phase time `phase` (s, as in [`Plan::times`] and the
    /// stamps) of a plan slowed by `scale`: `(t, u)`, the time along a relative path at time
    /// scale 1 ([`path_time`](crate::coupling::path_time)) and the master's progress.
    ///
    /// [`Plan::times`]: crate::Plan::times
    #[inline]
    pub fn clock(&self, phase: f64, scale: f64) -> (f64, f64) {
        (
            crate::coupling::path_time(phase, scale),
            self.path.sample(phase, scale).progress,
        )
    }

    /// How long the coordinated phase lasts at time scale 1, s: the master's task, or the
    /// longest relative path in time if that is longer (the slaves whose couplings `wait`;
    /// any other is refused by [`Setup::new`]).
    pub fn duration(&self) -> f64 {
        self.relative
            .iter()
            .flatten()
            .filter_map(Relative::duration)
            .fold(self.path.duration(), f64::max)
    }

    /// The coupling constraint on arm `slave` in the cell world: `W_s = W_l · X_s(t, u)`, with
    /// `leader_world_tcp` the leader's TCP pose in the cell world (`W_l`), `t` the time along
    /// a relative path (s at time scale 1) and `u` the master's progress in `[0, 1]` (both
    /// clamped by the relative law; see [`Setup::clock`]).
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
    ///     let w = setup.constraint(i, &leader_world, 0.0, 0.0);
    ///     println!("{}: {w:?}", arm.id);
    /// }
    /// # Ok(()) }
    /// ```
    #[inline]
    pub fn constraint(
        &self,
        slave: usize,
        leader_world_tcp: &Isometry3<f64>,
        t: f64,
        u: f64,
    ) -> Option<Isometry3<f64>> {
        let rel = self.relative.get(slave)?.as_ref()?;
        Some(slave_world(leader_world_tcp, &rel.at(t, u)))
    }

    /// The coupling constraint on arm `slave` in its own base frame (eq. 2.19):
    /// `T_s = (W_B_s)⁻¹ · W_B_l · T_l · X_s(t, u)`, with `leader_tcp` the leader's TCP pose in the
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
        t: f64,
        u: f64,
    ) -> Option<Isometry3<f64>> {
        let me = cell.arms.get(slave)?;
        let Role::Slave { leader, .. } = me.role else {
            return None;
        };
        let leader_world_tcp = cell.arms.get(leader)?.base * leader_tcp;
        // Through the world form, so both frames round alike: `(W_B_s)⁻¹ · ((W_B_l · T_l) · X_s)`.
        Some(me.base.inverse() * self.constraint(slave, &leader_world_tcp, t, u)?)
    }
}
