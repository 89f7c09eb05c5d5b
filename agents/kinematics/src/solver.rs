//! [`IkSolver`]: choosing, proving and running the right IK for a chain, with branch continuity.

use std::f64::consts::TAU;

use nalgebra::Isometry3;

use crate::angle::wrap_to_pi;
use crate::chain::{Chain, JointKind};
use crate::numeric::{self, NumericConfig};
use crate::opw::OpwModel;
use crate::ur::UrModel;
use crate::{KinematicsError, MAX_DOF, Result};

/// Which algorithm an [`IkSolver`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolverKind {
    /// Closed form for ortho-parallel arms with a spherical wrist (up to 8 solutions).
    Opw,
    /// Closed form for the Universal Robots family (up to 8 solutions).
    Ur,
    /// Levenberg–Marquardt with joint limits, seeded from the previous solution.
    Numeric,
}

impl SolverKind {
    /// A short lower-case name ("opw", "ur", "numeric").
    pub fn as_str(self) -> &'static str {
        match self {
            SolverKind::Opw => "opw",
            SolverKind::Ur => "ur",
            SolverKind::Numeric => "numeric",
        }
    }
}

#[derive(Debug, Clone)]
enum Backend {
    Opw(OpwModel),
    Ur(UrModel),
    Numeric,
}

/// Inverse kinematics for one chain.
///
/// [`IkSolver::new`] tries the closed-form models ([`OpwModel::detect`], [`UrModel::detect`]),
/// each of which is only accepted after its forward kinematics matched the chain's at random
/// configurations to 1e-9; otherwise it falls back to numeric IK.
#[derive(Debug, Clone)]
pub struct IkSolver {
    chain: Chain,
    backend: Backend,
    numeric: NumericConfig,
    /// Per-joint range data of 6-joint chains, laid out for the closed-form hot path.
    ranges: [JointRange; 6],
}

/// One joint's range as the 2π-equivalent expansion needs it.
#[derive(Debug, Clone, Copy, Default)]
struct JointRange {
    /// Limits with the acceptance tolerance.
    lo: f64,
    hi: f64,
    /// The limits themselves (values are clamped into them).
    lower: f64,
    upper: f64,
    /// Unlimited rotation: only the wrapped angle is listed.
    continuous: bool,
    /// A range of a few turns: find the lowest equivalent by stepping, not dividing.
    walk: bool,
    /// The range (with its tolerance) spans a turn or more: a value may have several
    /// 2π-equivalents in it.
    multi_turn: bool,
}

/// The largest single-joint move between two joint vectors and the joint that makes it.
///
/// Plain differences: [`IkSolver`] brings every candidate to its in-limit 2π-equivalent nearest
/// the previous vector before comparing, which is what makes the comparison wrap-aware.
#[inline]
pub fn max_joint_step(from: &[f64], to: &[f64]) -> (f64, usize) {
    let mut best = (0.0, 0);
    for (i, (a, b)) in from.iter().zip(to).enumerate() {
        let d = (a - b).abs();
        if d > best.0 {
            best = (d, i);
        }
    }
    best
}

/// The value equivalent to `value` modulo 2π that lies inside `[lower, upper]` and is nearest
/// to `prev`, if any.
#[inline]
fn nearest_equivalent(value: f64, prev: f64, lower: f64, upper: f64) -> Option<f64> {
    let base = prev + wrap_to_pi(value - prev);
    // `base` is within π of `prev`, so when it is in range no other equivalent is nearer.
    if base >= lower && base <= upper {
        return Some(base);
    }
    let mut best: Option<f64> = None;
    for k in [-1.0, 1.0, -2.0, 2.0] {
        let c = base + k * TAU;
        if c >= lower && c <= upper && best.is_none_or(|b| (c - prev).abs() < (b - prev).abs()) {
            best = Some(c);
        }
    }
    best
}

/// Most 2π-equivalent angles listed per joint (a range of up to five turns).
const MAX_EQUIVALENTS: usize = 5;

/// Tolerance for accepting a joint value at a limit (rad or m).
const LIMIT_TOL: f64 = 1e-9;

impl IkSolver {
    /// Builds the solver for `chain`, proving any closed-form model before using it.
    pub fn new(chain: Chain) -> Result<Self> {
        Self::with_config(chain, NumericConfig::default())
    }

    /// Like [`IkSolver::new`] with explicit numeric-solver settings.
    pub fn with_config(chain: Chain, numeric: NumericConfig) -> Result<Self> {
        let all_revolute = chain
            .joints()
            .iter()
            .all(|j| j.kind != JointKind::Prismatic);
        let mut backend = Backend::Numeric;
        if chain.dof() == 6 && all_revolute {
            match OpwModel::detect(&chain) {
                Ok(m) => backend = Backend::Opw(m),
                Err(why) => {
                    tracing::debug!(robot = chain.name(), reason = ?why, "not an OPW arm");
                    match UrModel::detect(&chain) {
                        Ok(m) => backend = Backend::Ur(m),
                        Err(why) => {
                            tracing::debug!(robot = chain.name(), reason = ?why, "not a UR arm");
                        }
                    }
                }
            }
        }
        tracing::debug!(
            robot = chain.name(),
            solver = Self::kind_of(&backend).as_str(),
            "IK solver chosen"
        );
        let mut ranges = [JointRange::default(); 6];
        for (r, j) in ranges.iter_mut().zip(chain.joints()) {
            let (lo, hi) = (j.limits.lower - LIMIT_TOL, j.limits.upper + LIMIT_TOL);
            *r = JointRange {
                lo,
                hi,
                lower: j.limits.lower,
                upper: j.limits.upper,
                continuous: j.kind == JointKind::Continuous,
                walk: lo > -4.0 * TAU && hi < 4.0 * TAU,
                multi_turn: hi - lo >= TAU,
            };
        }
        Ok(IkSolver {
            chain,
            backend,
            numeric,
            ranges,
        })
    }

    fn kind_of(b: &Backend) -> SolverKind {
        match b {
            Backend::Opw(_) => SolverKind::Opw,
            Backend::Ur(_) => SolverKind::Ur,
            Backend::Numeric => SolverKind::Numeric,
        }
    }

    /// Which algorithm this solver runs.
    pub fn kind(&self) -> SolverKind {
        Self::kind_of(&self.backend)
    }

    /// The chain it solves for.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The numeric solver's settings (used for numeric chains only).
    pub fn numeric_config(&self) -> &NumericConfig {
        &self.numeric
    }

    fn check_pose(pose: &Isometry3<f64>) -> Result<()> {
        let ok = pose.translation.vector.iter().all(|v| v.is_finite())
            && pose.rotation.coords.iter().all(|v| v.is_finite());
        if ok {
            Ok(())
        } else {
            Err(KinematicsError::NonFinitePose)
        }
    }

    /// Raw analytic solutions (wrapped, unfiltered). Returns the count, or `None` for numeric.
    /// `prev` (if any) chooses the free joint at a UR wrist singularity.
    #[inline]
    fn raw(
        &self,
        pose: &Isometry3<f64>,
        prev: Option<&[f64]>,
        out: &mut [[f64; 6]; 8],
    ) -> Option<usize> {
        match &self.backend {
            Backend::Opw(m) => Some(m.solve(pose, out)),
            Backend::Ur(m) => Some(m.solve_with_q6(pose, prev.map_or(0.0, |p| p[5]), out)),
            Backend::Numeric => None,
        }
    }

    /// Every solution inside the joint limits, including every 2π-equivalent angle of joints
    /// whose range allows it; the first is the one whose largest single-joint move from `near`
    /// (the zero vector if `None`) is smallest (closed forms: the rest in branch order;
    /// numeric: the rest sorted by that move).
    ///
    /// For numeric chains these are the distinct solutions found from `near` and from seeded
    /// random starts; the first is always the one found from `near`.
    pub fn solve_all(&self, pose: &Isometry3<f64>, near: Option<&[f64]>) -> Result<Vec<Vec<f64>>> {
        Self::check_pose(pose)?;
        let n = self.chain.dof();
        let zero = [0.0; MAX_DOF];
        let near = match near {
            Some(q) => {
                self.chain.check_joints(q)?;
                q
            }
            None => &zero[..n],
        };
        if !matches!(self.backend, Backend::Numeric) {
            let mut all = Vec::new();
            self.solve_all_into(pose, near, &mut all)?;
            return Ok(all.iter().map(|q| q.to_vec()).collect());
        }
        let mut sols = numeric::solve_many(&self.chain, pose, near, &self.numeric, 32, 16);
        if sols.is_empty() {
            return Err(KinematicsError::Unreachable {
                reason: "numeric IK did not converge inside the joint limits".into(),
            });
        }
        sols.sort_by(|a, b| {
            let da = max_joint_step(near, a).0;
            let db = max_joint_step(near, b).0;
            da.total_cmp(&db)
        });
        sols.dedup_by(|a, b| max_joint_step(a, b).0 < 1e-9);
        Ok(sols)
    }

    /// [`IkSolver::solve_all`] for the closed-form solvers, into `out` (cleared first): no
    /// allocation once `out` has room. Numeric chains are refused
    /// ([`KinematicsError::NotClosedForm`]).
    pub fn solve_all_into(
        &self,
        pose: &Isometry3<f64>,
        near: &[f64],
        out: &mut Vec<[f64; 6]>,
    ) -> Result<()> {
        Self::check_pose(pose)?;
        self.chain.check_joints(near)?;
        out.clear();
        let mut raw = [[0.0; 6]; 8];
        let Some(count) = self.raw(pose, Some(near), &mut raw) else {
            return Err(KinematicsError::NotClosedForm);
        };
        if count == 0 {
            return Err(KinematicsError::Unreachable {
                reason: "the pose is outside the arm's workspace".into(),
            });
        }
        // Distinct raw solutions (they coincide at singularities) expand to distinct sets, as
        // each is wrapped to (−π, π] before its 2π equivalents are added.
        let mut distinct = 0;
        for k in 0..count {
            // Raw angles are all wrapped to (−π, π]: compare them directly (a first differing
            // joint ends the comparison).
            let dup = (0..distinct).any(|d| (0..6).all(|i| (raw[k][i] - raw[d][i]).abs() < 1e-9));
            if !dup {
                raw[distinct] = raw[k];
                distinct += 1;
            }
        }
        let mut best = (0, f64::INFINITY);
        for r in &raw[..distinct] {
            if let Some((at, step)) = self.expand_equivalents(r, near, out)
                && step < best.1
            {
                best = (at, step);
            }
        }
        if out.is_empty() {
            return Err(KinematicsError::Unreachable {
                reason: format!("all {count} geometric solutions violate the joint limits"),
            });
        }
        // The nearest first; the rest stay in branch order.
        out.swap(0, best.0);
        Ok(())
    }

    /// Appends every in-limit 2π-equivalent of one raw solution; returns the index (in `out`)
    /// and the largest single-joint move from `near` of the one nearest `near`, if any.
    ///
    /// Most joints of an industrial arm span less than a turn and have one option; the
    /// combinations are built by copying the block of earlier joints' combinations once per
    /// further option of each multi-turn joint (joint 1 varies fastest).
    #[inline]
    fn expand_equivalents(
        &self,
        raw: &[f64; 6],
        near: &[f64],
        out: &mut Vec<[f64; 6]>,
    ) -> Option<(usize, f64)> {
        let mut first = [0.0f64; 6];
        let mut options = [[0.0f64; MAX_EQUIVALENTS]; 6];
        let mut counts = [1usize; 6];
        // Joints are independent, so the nearest combination takes each joint's nearest option.
        let mut nearest_at = out.len();
        let mut stride = 1;
        let mut nearest_step: f64 = 0.0;
        for (i, j) in self.ranges.iter().enumerate() {
            // The closed forms return angles wrapped to (−π, π] already.
            let r = raw[i];
            if j.continuous {
                first[i] = r;
                nearest_step = nearest_step.max((r - near[i]).abs());
                continue;
            }
            // The lowest equivalent in range: by stepping for ranges of a few turns (no
            // division on the hot path), by division for anything wider.
            let mut v = if j.walk {
                let mut v = r;
                while v - TAU >= j.lo {
                    v -= TAU;
                }
                while v < j.lo {
                    v += TAU;
                }
                v
            } else {
                r + ((j.lo - r) / TAU).ceil() * TAU
            };
            if v > j.hi {
                return None;
            }
            let v0 = v.clamp(j.lower, j.upper);
            first[i] = v0;
            if !j.multi_turn {
                nearest_step = nearest_step.max((v0 - near[i]).abs());
                continue;
            }
            let o = &mut options[i];
            let mut n = 0;
            let mut best = (0, f64::INFINITY);
            while v <= j.hi && n < MAX_EQUIVALENTS {
                let c = v.clamp(j.lower, j.upper);
                o[n] = c;
                let d = (c - near[i]).abs();
                if d < best.1 {
                    best = (n, d);
                }
                n += 1;
                v += TAU;
            }
            counts[i] = n;
            nearest_at += best.0 * stride;
            stride *= n;
            nearest_step = nearest_step.max(best.1);
        }
        let base = out.len();
        out.reserve(stride);
        out.push(first);
        for i in 0..6 {
            let block = out.len() - base;
            for &value in &options[i][1..counts[i]] {
                let start = out.len();
                out.extend_from_within(base..base + block);
                for q in &mut out[start..] {
                    q[i] = value;
                }
            }
        }
        Some((nearest_at, nearest_step))
    }

    /// The solution continuous with `prev`: the one whose largest single-joint move from `prev`
    /// is smallest (2π-equivalents considered within each joint's limits). At the wrist
    /// singularity joints 4 and 6 stay near `prev`. With `max_step`, an error if even the
    /// nearest solution moves some joint further.
    pub fn solve_near(
        &self,
        pose: &Isometry3<f64>,
        prev: &[f64],
        max_step: Option<f64>,
    ) -> Result<Vec<f64>> {
        let mut out = vec![0.0; self.chain.dof()];
        self.solve_near_into(pose, prev, max_step, &mut out)?;
        Ok(out)
    }

    /// [`IkSolver::solve_near`] without allocating (for the closed-form solvers): the answer is
    /// written to `out`, which must have [`Chain::dof`] entries.
    pub fn solve_near_into(
        &self,
        pose: &Isometry3<f64>,
        prev: &[f64],
        max_step: Option<f64>,
        out: &mut [f64],
    ) -> Result<()> {
        Self::check_pose(pose)?;
        self.chain.check_joints(prev)?;
        let n = self.chain.dof();
        if out.len() != n {
            return Err(KinematicsError::WrongJointCount {
                expected: n,
                got: out.len(),
            });
        }
        // Fast path (OPW): only the nearest shoulder/elbow branch's wrist, accepted when no
        // other branch can be nearer; otherwise all eight solutions below.
        if let Backend::Opw(m) = &self.backend {
            let p6 = [prev[0], prev[1], prev[2], prev[3], prev[4], prev[5]];
            let mut near = [[0.0; 6]; 2];
            let (count, bound) = m.solve_near_branch(pose, &p6, &mut near);
            if let Some((c, s, j)) = self.best_candidate(pose, prev, &near[..count])
                && s <= bound
            {
                return self.finish_near(out, &c, s, j, max_step);
            }
        }
        let mut raw = [[0.0; 6]; 8];
        let (step, joint) = match self.raw(pose, Some(prev), &mut raw) {
            Some(0) => {
                return Err(KinematicsError::Unreachable {
                    reason: "the pose is outside the arm's workspace".into(),
                });
            }
            Some(count) => {
                let Some((c, s, j)) = self.best_candidate(pose, prev, &raw[..count]) else {
                    return Err(self.limit_violation(&raw[..count], prev));
                };
                out.copy_from_slice(&c);
                (s, j)
            }
            None => {
                if !numeric::solve(&self.chain, pose, prev, &self.numeric, out) {
                    return Err(KinematicsError::Unreachable {
                        reason: "numeric IK did not converge inside the joint limits".into(),
                    });
                }
                max_joint_step(prev, out)
            }
        };
        if let Some(max) = max_step
            && step > max
        {
            return Err(KinematicsError::StepTooLarge {
                max_step: max,
                step,
                joint,
            });
        }
        Ok(())
    }

    /// Of raw solutions, the in-limit one (2π equivalents considered) whose largest move from
    /// `prev` is smallest, with that move and its joint.
    #[inline]
    fn best_candidate(
        &self,
        pose: &Isometry3<f64>,
        prev: &[f64],
        raw: &[[f64; 6]],
    ) -> Option<([f64; 6], f64, usize)> {
        let mut best: Option<([f64; 6], f64, usize)> = None;
        let joints = self.chain.joints();
        'cand: for r in raw {
            let mut c = [0.0; 6];
            for i in 0..6 {
                let l = &joints[i].limits;
                match nearest_equivalent(r[i], prev[i], l.lower - LIMIT_TOL, l.upper + LIMIT_TOL) {
                    Some(v) => c[i] = v.clamp(l.lower, l.upper),
                    None => continue 'cand,
                }
            }
            self.keep_wrist_near(pose, prev, &mut c);
            let (s, j) = max_joint_step(prev, &c);
            if best.as_ref().is_none_or(|b| s < b.1) {
                best = Some((c, s, j));
            }
        }
        best
    }

    /// Writes an accepted near solution, checking the step limit.
    #[inline]
    fn finish_near(
        &self,
        out: &mut [f64],
        c: &[f64; 6],
        step: f64,
        joint: usize,
        max_step: Option<f64>,
    ) -> Result<()> {
        out.copy_from_slice(c);
        match max_step {
            Some(max) if step > max => Err(KinematicsError::StepTooLarge {
                max_step: max,
                step,
                joint,
            }),
            _ => Ok(()),
        }
    }

    /// The error for "every geometric solution is outside the limits": the joint that is out
    /// of range in the solution nearest `prev` (limits ignored), with its value and range.
    fn limit_violation(&self, raw: &[[f64; 6]], prev: &[f64]) -> KinematicsError {
        let joints = self.chain.joints();
        let mut nearest: Option<([f64; 6], f64)> = None;
        for r in raw {
            let mut c = [0.0; 6];
            for i in 0..6 {
                c[i] = prev[i] + wrap_to_pi(r[i] - prev[i]);
            }
            let s = max_joint_step(prev, &c).0;
            if nearest.as_ref().is_none_or(|n| s < n.1) {
                nearest = Some((c, s));
            }
        }
        if let Some((c, _)) = nearest {
            // The joint furthest outside its range.
            let mut worst: Option<(usize, f64)> = None;
            for (i, j) in joints.iter().enumerate() {
                let out = (j.limits.lower - c[i]).max(c[i] - j.limits.upper);
                if out > 0.0 && worst.is_none_or(|w| out > w.1) {
                    worst = Some((i, out));
                }
            }
            if let Some((i, _)) = worst {
                let j = &joints[i];
                return KinematicsError::JointLimit {
                    joint: i,
                    name: j.name.clone(),
                    value: c[i],
                    lower: j.limits.lower,
                    upper: j.limits.upper,
                };
            }
        }
        KinematicsError::Unreachable {
            reason: format!(
                "all {} geometric solutions violate the joint limits",
                raw.len()
            ),
        }
    }

    /// At the wrist singularity of an OPW arm (axes 4 and 6 aligned) only θ4 ± θ6 is fixed:
    /// keep joint 4 at its previous value and give joint 6 the rest, if that stays inside the
    /// limits and reproduces the pose. (UR arms get their free joint from `prev` in `raw`.)
    fn keep_wrist_near(&self, pose: &Isometry3<f64>, prev: &[f64], c: &mut [f64; 6]) {
        let Backend::Opw(m) = &self.backend else {
            return;
        };
        if !m.wrist_singular(c, 1e-9) || (c[3] - prev[3]).abs() < 1e-12 {
            return;
        }
        let joints = self.chain.joints();
        if !joints[3].limits.contains(prev[3], 0.0) {
            return;
        }
        let mut trial = *c;
        m.resplit_wrist(&mut trial, prev[3]);
        let l6 = &joints[5].limits;
        let Some(q6) = nearest_equivalent(trial[5], prev[5], l6.lower, l6.upper) else {
            return;
        };
        trial[5] = q6;
        let got = self.chain.fk_unchecked(&trial);
        if numeric::pose_error(pose, &got).norm() < 1e-9 {
            *c = trial;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn wrap_is_half_open_and_exact_for_small_angles() {
        assert_eq!(wrap_to_pi(0.3), 0.3);
        assert_eq!(wrap_to_pi(PI), PI);
        assert_eq!(wrap_to_pi(-PI), PI);
        assert!((wrap_to_pi(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_to_pi(-0.5 - 4.0 * PI) + 0.5).abs() < 1e-12);
        for k in -50..50 {
            let w = wrap_to_pi(k as f64 * 0.37);
            assert!(w > -PI && w <= PI);
        }
    }

    #[test]
    fn nearest_equivalent_respects_the_range() {
        // In range: the nearest equivalent.
        assert_eq!(nearest_equivalent(0.1, 0.0, -PI, PI), Some(0.1));
        assert!((nearest_equivalent(0.1 + TAU, 0.0, -PI, PI).unwrap() - 0.1).abs() < 1e-12);
        // A wide joint near its end takes the equivalent on the far side of 2π.
        let q = nearest_equivalent(-3.0, 3.0, -7.0, 7.0).unwrap();
        assert!((q - (TAU - 3.0)).abs() < 1e-12);
        // Out of range everywhere.
        assert_eq!(nearest_equivalent(2.0, 0.0, -1.0, 1.0), None);
        // The nearest in-range one when the nearest is out of range.
        let q = nearest_equivalent(3.0, 2.9, -4.0, 2.95).unwrap();
        assert!((q - (3.0 - TAU)).abs() < 1e-12);
    }
}
