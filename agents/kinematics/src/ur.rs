//! Closed-form inverse kinematics of the Universal Robots family: three parallel axes (2, 3, 4)
//! and a non-spherical wrist, up to 8 solutions.
//!
//! The model is UR's published standard Denavit–Hartenberg table (see [`UrParameters`]); the
//! solution is the geometric one described by K. P. Hawkins, "Analytic inverse kinematics for
//! the Universal Robots UR-5/UR-10 arms" (2013), derived here independently.
//!
//! - [`UrParameters`]: d1, a2, a3, d4, d5, d6 plus per-joint signs and offsets, with the published
//!   sets [`UrParameters::ur5`], [`UrParameters::ur5e`], [`UrParameters::ur10e`].
//! - [`UrModel`]: parameters plus constant base and flange transforms, so that
//!   `chain.fk(q) = base · ur_fk(q) · flange`; [`UrModel::fk`], [`UrModel::solve`] (no
//!   allocation).
//! - [`UrModel::detect`]: recognises UR geometry in any [`Chain`] — e.g. the ROS descriptions,
//!   whose `base_link` is turned by π about z from the DH base and whose joint frames are not DH
//!   frames — and proves the model against the chain's forward kinematics.
//!
//! ```
//! use armada_kinematics::ur::{UrModel, UrParameters};
//!
//! let model = UrModel::new(UrParameters::ur5e());
//! let q = [0.3, -1.2, 1.4, -0.5, 1.1, 0.2];
//! let pose = model.fk(&q);
//! let mut sols = [[0.0; 6]; 8];
//! let n = model.solve(&pose, &mut sols);
//! assert!(n > 0);
//! ```

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Isometry3, Matrix3, Vector3};

use crate::Chain;
use crate::angle::wrap_to_pi;
use crate::geometry::{
    axes_at_zero, base_axis, clamp_unit, closest_points, iso_from, prove, rot_z, sign_or,
    unit_angle,
};
use crate::opw::{DIR_TOL, LEN_TOL};

/// Why a chain was not accepted as a UR-type arm (logged when the solver falls back).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("not a UR-type arm: {reason}")]
pub struct NotUr {
    /// What failed: the joint structure (with the offending joints and the measured deviation),
    /// or the proof (the configuration where the model and the chain disagree, and by how much).
    pub reason: String,
}

/// UR geometry as a standard DH table plus the map between chain joint values and DH angles.
///
/// # The model
/// Standard DH, joint i contributing `Rz(θi)·Tz(di)·Tx(ai)·Rx(αi)`, with
///
/// | i | d  | a  | α    |
/// |---|----|----|------|
/// | 1 | d1 | 0  | π/2  |
/// | 2 | 0  | a2 | 0    |
/// | 3 | 0  | a3 | 0    |
/// | 4 | d4 | 0  | π/2  |
/// | 5 | d5 | 0  | −π/2 |
/// | 6 | d6 | 0  | 0    |
///
/// (UR publishes a2, a3 negative: at θ = 0 the arm is stretched along the DH base's −x.)
///
/// # Joint values and DH angles
/// `θi = signs[i] · qi + offsets[i]`, so `qi = signs[i] · (θi − offsets[i])`, as for
/// [`crate::opw::OpwParameters`]. For UR's own controllers and ROS descriptions all signs are +1
/// and all offsets 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UrParameters {
    /// Height of the shoulder (joint 2 axis) above the base, m.
    pub d1: f64,
    /// Upper-arm length (joint 2 to joint 3), m; negative for UR arms.
    pub a2: f64,
    /// Forearm length (joint 3 to joint 4), m; negative for UR arms.
    pub a3: f64,
    /// Offset of the wrist (joint 5 axis) along the parallel axes, m.
    pub d4: f64,
    /// Joint 4 axis to the joint 6 axis, along joint 5, m.
    pub d5: f64,
    /// Joint 5 axis to the flange, along joint 6, m.
    pub d6: f64,
    /// DH angle at joint value zero, rad.
    pub offsets: [f64; 6],
    /// ±1: the direction of each chain joint relative to the DH rotation.
    pub signs: [f64; 6],
}

impl UrParameters {
    /// Parameters with all signs +1 and no offsets.
    pub const fn new(d1: f64, a2: f64, a3: f64, d4: f64, d5: f64, d6: f64) -> Self {
        UrParameters {
            d1,
            a2,
            a3,
            d4,
            d5,
            d6,
            offsets: [0.0; 6],
            signs: [1.0; 6],
        }
    }

    /// UR5 (CB3): d1 0.089159, a2 −0.425, a3 −0.39225, d4 0.10915, d5 0.09465, d6 0.0823 (UR's
    /// published DH parameters).
    pub const fn ur5() -> Self {
        Self::new(0.089159, -0.425, -0.39225, 0.10915, 0.09465, 0.0823)
    }

    /// UR5e: d1 0.1625, a2 −0.425, a3 −0.3922, d4 0.1333, d5 0.0997, d6 0.0996 (UR's published DH
    /// parameters).
    pub const fn ur5e() -> Self {
        Self::new(0.1625, -0.425, -0.3922, 0.1333, 0.0997, 0.0996)
    }

    /// UR10e: d1 0.1807, a2 −0.6127, a3 −0.57155, d4 0.17415, d5 0.11985, d6 0.11655 (UR's
    /// published DH parameters).
    pub const fn ur10e() -> Self {
        Self::new(0.1807, -0.6127, -0.57155, 0.17415, 0.11985, 0.11655)
    }

    /// DH angles θ of chain joint values `q`: `θi = signs[i] · qi + offsets[i]`.
    #[inline]
    pub fn model_angles(&self, q: &[f64; 6]) -> [f64; 6] {
        std::array::from_fn(|i| self.signs[i] * q[i] + self.offsets[i])
    }

    /// Chain joint values of DH angles θ, each wrapped to (−π, π].
    #[inline]
    pub fn joint_values(&self, theta: &[f64; 6]) -> [f64; 6] {
        std::array::from_fn(|i| wrap_to_pi(self.signs[i] * (theta[i] - self.offsets[i])))
    }

    fn dh(&self) -> [(f64, f64, f64, f64); 6] {
        // (d, a, sin α, cos α)
        [
            (self.d1, 0.0, 1.0, 0.0),
            (0.0, self.a2, 0.0, 1.0),
            (0.0, self.a3, 0.0, 1.0),
            (self.d4, 0.0, 1.0, 0.0),
            (self.d5, 0.0, -1.0, 0.0),
            (self.d6, 0.0, 0.0, 1.0),
        ]
    }
}

/// A UR-type arm placed in a chain's frames: `chain.fk(q) = base · ur_fk(θ(q)) · flange`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UrModel {
    /// DH lengths, signs and offsets.
    pub params: UrParameters,
    /// Pose of the DH base frame in the chain's base link.
    pub base: Isometry3<f64>,
    /// Pose of the chain's tip in the DH flange (frame 6).
    pub flange: Isometry3<f64>,
}

/// Below this |sin θ5| the wrist is treated as exactly singular by [`UrModel::solve`].
const WRIST_EPS: f64 = 1e-12;
/// Relative slack before a squared distance counts as out of reach.
const REACH_EPS: f64 = 1e-12;

impl UrModel {
    /// The model with identity base and flange transforms.
    pub fn new(params: UrParameters) -> Self {
        UrModel {
            params,
            base: Isometry3::identity(),
            flange: Isometry3::identity(),
        }
    }

    /// Forward kinematics: the chain tip pose in the chain's base link at joint values `q`.
    pub fn fk(&self, q: &[f64; 6]) -> Isometry3<f64> {
        self.base * fk_model(&self.params, &self.params.model_angles(q)) * self.flange
    }

    /// Every inverse-kinematics solution of `pose` (the chain tip in the chain's base link),
    /// written to the first entries of `out`; returns how many (0 when out of reach).
    ///
    /// Chain joint values, each wrapped to (−π, π], no joint-limit filtering, in branch order
    /// (shoulder × wrist flip × elbow), unreachable branches left out. At the wrist singularity
    /// (|sin θ5| < 1e-12: axis 6 parallel to axes 2, 3, 4) joints 2, 3, 4 and 6 have a
    /// one-parameter self-motion; this writes one solution per shoulder/elbow branch with joint 6
    /// at 0 (see [`UrModel::solve_with_q6`] to choose it). Does not allocate.
    pub fn solve(&self, pose: &Isometry3<f64>, out: &mut [[f64; 6]; 8]) -> usize {
        self.solve_with_q6(pose, 0.0, out)
    }

    /// [`UrModel::solve`] with the value joint 6 takes at the wrist singularity (e.g. its
    /// previous value, to stay continuous). Away from the singularity `q6_singular` is unused.
    pub fn solve_with_q6(
        &self,
        pose: &Isometry3<f64>,
        q6_singular: f64,
        out: &mut [[f64; 6]; 8],
    ) -> usize {
        let t = self.base.inverse() * pose * self.flange.inverse();
        let th6_hint = self.params.signs[5] * q6_singular + self.params.offsets[5];
        let n = solve_model(&self.params, &t, th6_hint, out);
        let mut m = 0;
        for i in 0..n {
            let q = self.params.joint_values(&out[i]);
            if q.iter().all(|v| v.is_finite()) {
                out[m] = q;
                m += 1;
            }
        }
        m
    }

    /// Whether `q` is within `tol` of the wrist singularity: |sin θ5| ≤ `tol`.
    pub fn wrist_singular(&self, q: &[f64; 6], tol: f64) -> bool {
        let t5 = self.params.signs[4] * q[4] + self.params.offsets[4];
        t5.sin().abs() <= tol
    }

    /// Recognises UR geometry in `chain` and returns the model, proven: its [`UrModel::fk`]
    /// matches `chain.fk` to [`crate::opw::PROOF_TOL`] at the zero vector and at
    /// [`crate::opw::PROOF_SAMPLES`] seeded random configurations.
    ///
    /// Works whatever the URDF's zero configuration, axis directions, base placement and tip
    /// frame. Requires six revolute (or continuous) joints with axis 2 ⟂ axis 1 and meeting it,
    /// axes 2 ∥ 3 ∥ 4, axis 5 ⟂ axis 4 and meeting it, axis 6 ⟂ axis 5 and meeting it, measured
    /// at q = 0. URDF numbers must be exact to about 1e-10 (see [`crate::opw::OpwModel::detect`]);
    /// UR's own default calibration files (π/2 rounded to 1.570796327, with compensating
    /// offsets) pass with the model within about 8e-10 rad of the chain, per-robot calibrations
    /// do not.
    ///
    /// Conventions where the geometry leaves a choice: a2, a3 < 0, d5, d6 ≥ 0 (UR's),
    /// `offsets[0] = offsets[5] = 0` (base and flange take joint 1's and joint 6's zero), and
    /// the DH base's y axis is minus joint 2's axis at q = 0. On UR's ROS description this
    /// gives UR's DH table, all offsets 0, all signs +1, and the base turned by π about z.
    pub fn detect(chain: &Chain) -> Result<UrModel, NotUr> {
        let model = extract(chain).map_err(|reason| NotUr { reason })?;
        prove(chain, |q| model.fk(q)).map_err(|reason| NotUr { reason })?;
        Ok(model)
    }
}

/// DH forward kinematics at DH angles θ.
fn fk_model(p: &UrParameters, t: &[f64; 6]) -> Isometry3<f64> {
    let mut r = Matrix3::identity();
    let mut pos = Vector3::zeros();
    for (&th, (d, a, sa, ca)) in t.iter().zip(p.dh()) {
        let (st, ct) = th.sin_cos();
        #[rustfmt::skip]
        let ri = Matrix3::new(
            ct, -st * ca,  st * sa,
            st,  ct * ca, -ct * sa,
            0.0, sa,       ca,
        );
        pos += r * Vector3::new(a * ct, a * st, d);
        r *= ri;
    }
    iso_from(pos, r)
}

/// All DH-angle solutions of the flange pose `t` in the DH base; returns the count.
fn solve_model(
    p: &UrParameters,
    t: &Isometry3<f64>,
    th6_hint: f64,
    out: &mut [[f64; 6]; 8],
) -> usize {
    let rot = t.rotation.to_rotation_matrix();
    let r = rot.matrix();
    let x6 = Vector3::new(r[(0, 0)], r[(1, 0)], r[(2, 0)]);
    let y6 = Vector3::new(r[(0, 1)], r[(1, 1)], r[(2, 1)]);
    let z6 = Vector3::new(r[(0, 2)], r[(1, 2)], r[(2, 2)]);
    let pos = t.translation.vector;

    // θ1: the joint-5 origin p5 lies d4 along z1 = (sin θ1, −cos θ1, 0).
    let p5 = pos - z6 * p.d6;
    let r2 = p5.x * p5.x + p5.y * p5.y;
    let d4sq = p.d4 * p.d4;
    if !r2.is_finite() || r2 < d4sq * (1.0 - REACH_EPS) {
        return 0;
    }
    let rr = r2.max(d4sq).sqrt();
    let Some(cos_psi) = clamp_unit(p.d4 / rr) else {
        return 0;
    };
    let sin_psi = (1.0 - cos_psi * cos_psi).max(0.0).sqrt();
    let psi = unit_angle(sin_psi, cos_psi);
    let rxy = r2.sqrt();
    let (sphi, cphi) = (p5.y / rxy, p5.x / rxy);
    let phi = unit_angle(sphi, cphi);
    let a2a3 = 2.0 * p.a2 * p.a3;
    let aa = p.a2 * p.a2 + p.a3 * p.a3;

    let mut n = 0;
    for sg1 in [1.0, -1.0] {
        let th1 = phi + FRAC_PI_2 + sg1 * psi;
        // sin θ1 = cos(φ ± ψ), cos θ1 = −sin(φ ± ψ).
        let s1 = cphi * cos_psi - sg1 * sphi * sin_psi;
        let c1 = -(sphi * cos_psi + sg1 * cphi * sin_psi);
        // z1 in frame 6 is (s5·c6, −s5·s6, c5).
        let c5 = z6.x * s1 - z6.y * c1;
        let m = z6.x * c1 + z6.y * s1;
        let s5abs = (z6.z * z6.z + m * m).sqrt();
        let xz = x6.x * s1 - x6.y * c1;
        let yz = y6.x * s1 - y6.y * c1;
        let regular = s5abs > WRIST_EPS;
        let th5a = unit_angle(s5abs, c5);
        let (th6a, s6a, c6a) = if regular {
            let nn = (xz * xz + yz * yz).sqrt();
            let (s, c) = (-yz / nn, xz / nn);
            (unit_angle(s, c), s, c)
        } else {
            let (s, c) = th6_hint.sin_cos();
            (th6_hint, s, c)
        };
        for sg5 in [1.0, -1.0] {
            if sg5 < 0.0 && !regular {
                break;
            }
            let th5 = sg5 * th5a;
            let (th6, s6, c6) = if sg5 > 0.0 {
                (th6a, s6a, c6a)
            } else {
                (th6a + PI, -s6a, -c6a)
            };
            // Joint 5 axis (z4) from the flange axes; then joint 4's origin p4.
            let z4 = -(x6 * s6) - y6 * c6;
            let p4 = pos - z6 * p.d6 - z4 * p.d5;
            let x = p4.x * c1 + p4.y * s1;
            let y = p4.z - p.d1;
            // x4 = z1 × z4 = (cos θ234, sin θ234) in the (x1, y1) plane.
            let (s234, c234) = (s1 * z4.y + c1 * z4.x, -z4.z);
            let n234 = (s234 * s234 + c234 * c234).sqrt();
            let th234 = unit_angle(s234 / n234, c234 / n234);
            let Some(cos3) = clamp_unit((x * x + y * y - aa) / a2a3) else {
                continue;
            };
            let g = cos3.acos();
            let sin_g = (1.0 - cos3 * cos3).max(0.0).sqrt();
            let nxy = (x * x + y * y).sqrt();
            let (sl, cl) = (y / nxy, x / nxy);
            for sg3 in [1.0, -1.0] {
                let th3 = sg3 * g;
                // θ2 = atan2(y, x) − atan2(a3·sin θ3, a2 + a3·cos θ3).
                let (bs, bc) = (p.a3 * sg3 * sin_g, p.a2 + p.a3 * cos3);
                let nb = (bs * bs + bc * bc).sqrt();
                let (sb, cb) = (bs / nb, bc / nb);
                let th2 = unit_angle(sl * cb - cl * sb, cl * cb + sl * sb);
                let th4 = th234 - th2 - th3;
                out[n] = [th1, th2, th3, th4, th5, th6];
                n += 1;
            }
        }
    }
    n
}

/// Reads the DH parameters, base and flange off the chain at q = 0 (not yet proven).
fn extract(chain: &Chain) -> Result<UrModel, String> {
    let axes = axes_at_zero(chain)?;
    let (origin, z0, s1) = base_axis(&axes[0].0, &axes[0].1);

    // DH z1 (joint 2's axis) is −y of the DH base at θ1 = 0.
    let a2w = axes[1].1;
    let dot12 = a2w.dot(&z0);
    if dot12.abs() > DIR_TOL {
        return Err(format!(
            "joint 2's axis is not perpendicular to joint 1's (cos = {dot12:.3e})"
        ));
    }
    let z1 = (a2w - z0 * dot12).normalize();
    let y0 = -z1;
    let x0 = y0.cross(&z0);
    let r0 = Matrix3::from_columns(&[x0, y0, z0]);
    let base = iso_from(origin, r0);
    let r0t = r0.transpose();
    let p: [Vector3<f64>; 6] = std::array::from_fn(|i| r0t * (axes[i].0 - origin));
    let a: [Vector3<f64>; 6] = std::array::from_fn(|i| r0t * axes[i].1);

    // z1 = −ŷ locally.
    let s2 = sign_or(-a[1].y, 0.0, 1.0);
    if p[1].x.abs() > LEN_TOL {
        return Err(format!(
            "joint 2's axis misses joint 1's by {:.3e} m (DH a1 ≠ 0)",
            p[1].x.abs()
        ));
    }
    let d1 = p[1].z;
    let mut signs = [s1, s2, 1.0, 1.0, 1.0, 1.0];
    for i in [2, 3] {
        if a[i].y.abs() < 1.0 - DIR_TOL {
            return Err(format!(
                "joint {}'s axis is not parallel to joint 2's (|cos| = {:.9})",
                i + 1,
                a[i].y.abs()
            ));
        }
        signs[i] = sign_or(-a[i].y, 0.0, 1.0);
    }
    // Planar coordinates in frame 1 (x1 = x0, y1 = z0): (x, z − d1).
    let (x3, y3) = (p[2].x, p[2].z - d1);
    let (x4, y4) = (p[3].x, p[3].z - d1);
    let l2 = (x3 * x3 + y3 * y3).sqrt();
    let (dx, dy) = (x4 - x3, y4 - y3);
    let l3 = (dx * dx + dy * dy).sqrt();
    if l2 < LEN_TOL || l3 < LEN_TOL {
        return Err("two of the parallel axes 2, 3, 4 coincide".into());
    }
    // UR convention: a2, a3 < 0.
    let (a2, a3) = (-l2, -l3);
    let th2 = (y3 / a2).atan2(x3 / a2);
    let th23 = (dy / a3).atan2(dx / a3);
    let th3 = th23 - th2;

    // Frame 3 = Rx(π/2)·Rz(θ23) locally (x1 = x0, y1 = z0, z1 = −y0).
    let r1 = Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0);
    let r3 = r1 * rot_z(th23);
    // Joint 5 (DH z4) in frame 3: Rz(θ4)·Rx(π/2)·ẑ = (sin θ4, −cos θ4, 0).
    let a5 = r3.transpose() * a[4];
    if a5.z.abs() > DIR_TOL {
        return Err(format!(
            "joint 5's axis is not perpendicular to joint 4's (cos = {:.3e})",
            a5.z
        ));
    }
    let Some((i45, on5)) = closest_points(&p[3], &a[3], &p[4], &a[4]) else {
        return Err("joint 4's and joint 5's axes are parallel".into());
    };
    let gap45 = (i45 - on5).norm();
    if gap45 > LEN_TOL {
        return Err(format!(
            "joint 4's and joint 5's axes miss each other by {gap45:.3e} m"
        ));
    }
    let Some((i56, on6)) = closest_points(&p[4], &a[4], &p[5], &a[5]) else {
        return Err("joint 5's and joint 6's axes are parallel".into());
    };
    let gap56 = (i56 - on6).norm();
    if gap56 > LEN_TOL {
        return Err(format!(
            "joint 5's and joint 6's axes miss each other by {gap56:.3e} m"
        ));
    }
    // d4: along z1 (= −ŷ) from the frame-1 origin (0, 0, d1).
    let d4 = -i45.y;
    // Orient DH z4 from axis 4 toward axis 6 (d5 ≥ 0); without a d5, toward θ4(0) near 0.
    let reach5 = (i56 - i45).dot(&a[4]);
    let s5 = sign_or(reach5, LEN_TOL, sign_or(-a5.y, 1e-9, 1.0));
    let th4 = (s5 * a5.x).atan2(-s5 * a5.y);
    let d5 = reach5 * s5;
    // Joint 6 (DH z5) in frame 4: Rz(θ5)·Rx(−π/2)·ẑ = (−sin θ5, cos θ5, 0).
    let r4 = r3 * rot_z(th4) * r1;
    let a6 = r4.transpose() * a[5];
    if a6.z.abs() > DIR_TOL {
        return Err(format!(
            "joint 6's axis is not perpendicular to joint 5's (cos = {:.3e})",
            a6.z
        ));
    }
    // Orient DH z5 toward the tip (d6 ≥ 0); without a d6, toward θ5(0) near 0.
    let tip0 = chain
        .fk(&[0.0; 6])
        .map_err(|e| format!("chain FK failed: {e}"))?;
    let tip_local = base.inverse() * tip0;
    let reach6 = (tip_local.translation.vector - i56).dot(&a[5]);
    let s6 = sign_or(
        reach6,
        LEN_TOL,
        sign_or(a6.y, 1e-9, sign_or(-a6.x, 0.0, 1.0)),
    );
    let th5 = (-s6 * a6.x).atan2(s6 * a6.y);
    let d6 = reach6 * s6;
    signs[4] = s5;
    signs[5] = s6;

    let theta0 = [0.0, th2, th3, th4, th5, 0.0];
    let params = UrParameters {
        d1,
        a2,
        a3,
        d4,
        d5,
        d6,
        offsets: theta0.map(wrap_to_pi),
        signs,
    };
    let flange = fk_model(&params, &params.offsets).inverse() * tip_local;
    Ok(UrModel {
        params,
        base,
        flange,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::pose_gap;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn sets() -> [(&'static str, UrParameters); 3] {
        [
            ("ur5", UrParameters::ur5()),
            ("ur5e", UrParameters::ur5e()),
            ("ur10e", UrParameters::ur10e()),
        ]
    }

    fn wrapped_gap(a: &[f64; 6], b: &[f64; 6]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| wrap_to_pi(x - y).abs())
            .fold(0.0, f64::max)
    }

    fn placed(p: UrParameters) -> UrModel {
        UrModel {
            params: UrParameters {
                offsets: [0.1, -0.3, 0.2, 3.0, -1.0, 0.5],
                signs: [-1.0, 1.0, -1.0, 1.0, -1.0, -1.0],
                ..p
            },
            base: Isometry3::new(Vector3::new(-0.4, 0.9, 0.7), Vector3::new(PI, 0.0, 0.0)),
            flange: Isometry3::new(Vector3::new(0.0, 0.03, 0.12), Vector3::new(0.2, -1.3, 0.6)),
        }
    }

    #[test]
    fn ik_reproduces_fk_and_contains_the_generating_q() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for (name, p) in sets() {
            for model in [UrModel::new(p), placed(p)] {
                let mut tested = 0;
                while tested < 300 {
                    let q: [f64; 6] = std::array::from_fn(|_| rng.random_range(-PI..PI));
                    let th = model.params.model_angles(&q);
                    if th[4].sin().abs() < 1e-3 || th[2].sin().abs() < 1e-3 {
                        continue; // wrist singularity or stretched elbow
                    }
                    tested += 1;
                    let pose = model.fk(&q);
                    let mut sols = [[0.0; 6]; 8];
                    let n = model.solve(&pose, &mut sols);
                    assert!(n >= 1, "{name}: no solution for {q:?}");
                    for s in &sols[..n] {
                        assert!(s.iter().all(|v| v.abs() <= PI));
                        let (dt, dr) = pose_gap(&pose, &model.fk(s));
                        assert!(
                            dt < 1e-9 && dr < 1e-9,
                            "{name}: q {q:?} sol {s:?}: {dt:e} {dr:e}"
                        );
                    }
                    let best = sols[..n]
                        .iter()
                        .map(|s| wrapped_gap(s, &q))
                        .fold(f64::INFINITY, f64::min);
                    assert!(
                        best < 1e-7,
                        "{name}: {q:?} not among the solutions ({best:e})"
                    );
                }
            }
        }
    }

    #[test]
    fn generic_pose_has_eight_solutions() {
        for (name, p) in sets() {
            let model = placed(p);
            let q = model.params.joint_values(&[0.4, -1.1, 1.2, -0.6, 0.9, 0.3]);
            let pose = model.fk(&q);
            let mut sols = [[0.0; 6]; 8];
            let n = model.solve(&pose, &mut sols);
            assert_eq!(n, 8, "{name}");
            for i in 0..n {
                for j in 0..i {
                    assert!(wrapped_gap(&sols[i], &sols[j]) > 1e-6, "{name}: {i} = {j}");
                }
            }
        }
    }

    #[test]
    fn out_of_reach_has_no_solution() {
        for (name, p) in sets() {
            let model = UrModel::new(p);
            let mut sols = [[0.0; 6]; 8];
            let far = Isometry3::translation(3.0, 0.5, 0.2);
            assert_eq!(model.solve(&far, &mut sols), 0, "{name}");
            // Inside the d4 cylinder around the base axis: unreachable as well.
            let inside = Isometry3::translation(0.0, 0.0, 0.3);
            let flange_z_up = inside; // z6 = +z so p5 = p − d6·z stays on the axis
            assert_eq!(model.solve(&flange_z_up, &mut sols), 0, "{name}");
        }
    }

    #[test]
    fn wrist_singularity_gives_valid_solutions_with_the_chosen_q6() {
        for (name, p) in sets() {
            let model = placed(p);
            for t5 in [0.0, PI] {
                let q = model.params.joint_values(&[0.4, -1.1, 1.2, -0.6, t5, 0.3]);
                let pose = model.fk(&q);
                let mut sols = [[0.0; 6]; 8];
                for hint in [0.0, 1.3, q[5]] {
                    let n = model.solve_with_q6(&pose, hint, &mut sols);
                    assert!(n >= 1, "{name}");
                    let mut singular = 0;
                    for s in &sols[..n] {
                        let (dt, dr) = pose_gap(&pose, &model.fk(s));
                        assert!(dt < 1e-9 && dr < 1e-9, "{name} θ5 = {t5}: {dt:e} {dr:e}");
                        // Only the generating shoulder branch is singular.
                        if model.wrist_singular(s, 1e-9) {
                            singular += 1;
                            assert!(wrap_to_pi(s[5] - hint).abs() < 1e-12);
                        }
                    }
                    assert!(singular >= 1, "{name}: no singular solution");
                }
            }
            // Nearly singular: the regular formulas stay exact.
            let q = model
                .params
                .joint_values(&[0.4, -1.1, 1.2, -0.6, 1e-10, 0.3]);
            let pose = model.fk(&q);
            let mut sols = [[0.0; 6]; 8];
            let n = model.solve(&pose, &mut sols);
            assert!(n >= 1);
            for s in &sols[..n] {
                let (dt, dr) = pose_gap(&pose, &model.fk(s));
                assert!(
                    dt < 1e-9 && dr < 1e-9,
                    "{name} near-singular: {dt:e} {dr:e}"
                );
            }
        }
    }

    #[test]
    fn fk_matches_the_published_zero_pose() {
        // At θ = 0 the flange is at (a2 + a3, −(d4 + d6), d1 − d5), pointing along −y.
        for (name, p) in sets() {
            let t = UrModel::new(p).fk(&[0.0; 6]);
            let want = Vector3::new(p.a2 + p.a3, -(p.d4 + p.d6), p.d1 - p.d5);
            assert!((t.translation.vector - want).norm() < 1e-12, "{name}");
            assert!(
                (t.rotation * Vector3::z() + Vector3::y()).norm() < 1e-12,
                "{name}"
            );
        }
    }
}
