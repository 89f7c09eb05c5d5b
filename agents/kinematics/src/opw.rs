//! Closed-form inverse kinematics of industrial 6R arms with an ortho-parallel base and a
//! spherical wrist ("OPW").
//!
//! The parameterisation is the one of M. Brandstötter, A. Angerer, M. Hofbaur, "An analytical
//! solution of the inverse kinematics problem of industrial serial manipulators with an
//! ortho-parallel basis and a spherical wrist", Austrian Robotics Workshop 2014. The solution
//! below is derived independently from the geometry described in [`OpwParameters`].
//!
//! - [`OpwParameters`]: the seven lengths plus per-joint signs and offsets, with published sets
//!   ([`OpwParameters::abb_irb2600_12_165`], [`OpwParameters::kuka_kr6_r700_sixx`], …).
//! - [`OpwModel`]: parameters plus constant base and flange transforms, so that
//!   `chain.fk(q) = base · opw_fk(q) · flange`; [`OpwModel::fk`] and [`OpwModel::solve`] (all up
//!   to 8 solutions, no allocation).
//! - [`OpwModel::detect`]: recognises OPW geometry in any [`Chain`] (whatever its zero pose, axis
//!   directions, base placement or flange frame) and proves the model against the chain's own
//!   forward kinematics before returning it.
//!
//! ```
//! use armada_kinematics::opw::{OpwModel, OpwParameters};
//!
//! let model = OpwModel::new(OpwParameters::abb_irb2600_12_165());
//! let q = [0.3, 0.2, -0.4, 0.5, 0.6, -0.7];
//! let pose = model.fk(&q);
//! let mut sols = [[0.0; 6]; 8];
//! let n = model.solve(&pose, &mut sols);
//! assert!(n > 0 && n <= 8);
//! ```

use std::f64::consts::PI;

use nalgebra::{Isometry3, Matrix3, Vector3};

use crate::Chain;
use crate::angle::wrap_to_pi;
use crate::geometry::{
    Axes, REACH_EPS, axes_at_zero, base_axis, clamp_unit, closest_points, iso_from, line_distance,
    prove, rot_y, rot_z, sign_or, unit_angle,
};

/// Why a chain was not accepted as an OPW arm (logged when the solver falls back to numeric IK).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("not an OPW arm: {reason}")]
pub struct NotOpw {
    /// What failed: the joint structure (with the offending joints and the measured deviation),
    /// or the proof (the configuration where the model and the chain disagree, and by how much).
    pub reason: String,
}

/// Geometry of an OPW arm plus the map between the chain's joint values and the model angles.
///
/// # The model
/// In the OPW base frame (z along joint 1; x toward the arm when θ1 = 0; SI units), with model
/// angles θ1…θ6:
/// - joint 1 rotates about z through the origin;
/// - joint 2 rotates about the frame-1 y axis (frame 1 is the base rotated by θ1 about z), through
///   the point (a1, ·, c1);
/// - joint 3 is parallel to joint 2, c2 from it along the upper arm (the upper arm points along
///   +z when θ2 = 0; θ2 tilts it toward +x);
/// - the wrist centre lies at (a2, b, c3) from joint 3 in the forearm frame `Ry(θ2 + θ3)` (the
///   forearm points along +z when θ2 + θ3 = 0);
/// - joints 4, 5, 6 rotate about z, y, z of the forearm frame, all through the wrist centre:
///   the flange orientation is `Rz(θ1)·Ry(θ2 + θ3)·Rz(θ4)·Ry(θ5)·Rz(θ6)`;
/// - the flange origin is c4 beyond the wrist centre along the flange z axis.
///
/// So the wrist centre is `Rz(θ1)·(a1 + c2·sin θ2 + c3·sin θ23 + a2·cos θ23, b,
/// c2·cos θ2 + c3·cos θ23 − a2·sin θ23) + (0, 0, c1)`, θ23 = θ2 + θ3.
///
/// # Joint values and model angles
/// `θi = signs[i] · qi + offsets[i]` (`signs` are ±1, `offsets` in rad), so
/// `qi = signs[i] · (θi − offsets[i])`; see [`OpwParameters::model_angles`] and
/// [`OpwParameters::joint_values`].
///
/// **Published offsets use the opposite sign.** The paper's tables, `opw_kinematics` and the
/// ROS-Industrial `opw_parameters_*.yaml` files use `θi = signs[i] · qi − offset_i`; their KUKA
/// KR 6 R700 sixx "J2 offset −90°" is `offsets[1] = +π/2` here. The constructors below already
/// hold this crate's values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OpwParameters {
    /// Offset of the joint-2 axis from the joint-1 axis along the base x axis, m.
    pub a1: f64,
    /// Offset of the forearm (wrist-centre line) from joint 3, perpendicular to the forearm, m.
    pub a2: f64,
    /// Lateral offset of the arm plane from the joint-1 axis (along joint 2's axis), m.
    pub b: f64,
    /// Height of the joint-2 axis above the base origin, m.
    pub c1: f64,
    /// Upper-arm length, joint 2 to joint 3, m.
    pub c2: f64,
    /// Forearm length, joint 3 to the wrist centre along the forearm, m.
    pub c3: f64,
    /// Wrist centre to flange along the flange z axis, m.
    pub c4: f64,
    /// Model angle at joint value zero: `θi = signs[i] · qi + offsets[i]`, rad.
    pub offsets: [f64; 6],
    /// ±1: the direction of each chain joint relative to the model's positive rotation.
    pub signs: [f64; 6],
}

impl OpwParameters {
    /// Parameters with all signs +1 and no offsets (the chain's joint values are the model
    /// angles).
    pub const fn new(a1: f64, a2: f64, b: f64, c1: f64, c2: f64, c3: f64, c4: f64) -> Self {
        OpwParameters {
            a1,
            a2,
            b,
            c1,
            c2,
            c3,
            c4,
            offsets: [0.0; 6],
            signs: [1.0; 6],
        }
    }

    /// The same geometry with the given offsets (this crate's sign convention, see the type docs).
    pub const fn with_offsets(mut self, offsets: [f64; 6]) -> Self {
        self.offsets = offsets;
        self
    }

    /// The same geometry with the given signs (each ±1).
    pub const fn with_signs(mut self, signs: [f64; 6]) -> Self {
        self.signs = signs;
        self
    }

    /// Model angles θ of chain joint values `q`: `θi = signs[i] · qi + offsets[i]`.
    #[inline]
    pub fn model_angles(&self, q: &[f64; 6]) -> [f64; 6] {
        std::array::from_fn(|i| self.signs[i] * q[i] + self.offsets[i])
    }

    /// Chain joint values of model angles θ, each wrapped to (−π, π]:
    /// `qi = signs[i] · (θi − offsets[i])`.
    #[inline]
    pub fn joint_values(&self, theta: &[f64; 6]) -> [f64; 6] {
        std::array::from_fn(|i| wrap_to_pi(self.signs[i] * (theta[i] - self.offsets[i])))
    }
}

/// An OPW arm placed in a chain's frames: `chain.fk(q) = base · opw_fk(θ(q)) · flange`.
///
/// `base` is the OPW base frame in the chain's base link; `flange` is the chain's tip frame in
/// the OPW flange frame. Both are constant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OpwModel {
    /// Lengths, signs and offsets.
    pub params: OpwParameters,
    /// Pose of the OPW base frame in the chain's base link.
    pub base: Isometry3<f64>,
    /// Pose of the chain's tip in the OPW flange frame.
    pub flange: Isometry3<f64>,
}

/// Below this |sin θ5| the wrist is treated as exactly singular by [`OpwModel::solve`].
const WRIST_EPS: f64 = 1e-12;
/// Structural tolerance of detection on unit-vector dot products (the proof decides at 1e-9).
pub(crate) const DIR_TOL: f64 = 1e-6;
/// Structural tolerance of detection on distances, m.
pub(crate) const LEN_TOL: f64 = 1e-6;
/// Number of random configurations (plus the zero vector) a detected model is proven at.
pub const PROOF_SAMPLES: usize = 64;
/// Largest translation (m) and rotation (rad) difference the proof accepts.
pub const PROOF_TOL: f64 = 1e-9;

impl OpwModel {
    /// The model with identity base and flange transforms.
    pub fn new(params: OpwParameters) -> Self {
        OpwModel {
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
    /// Solutions are in chain joint values, each wrapped to (−π, π], with no joint-limit
    /// filtering. They come in branch order (shoulder front/back × elbow × wrist flip), with
    /// unreachable branches left out. At the wrist singularity (|sin θ5| < 1e-12) only one
    /// solution per arm branch is written, with θ4 = 0 (model angle; joint 4 at
    /// `−offsets[3]·signs[3]`) and θ6 taking the whole wrist rotation; use
    /// [`OpwModel::resplit_wrist`] to move it. With the wrist centre on the joint-1 axis (only
    /// possible when b = 0) θ1 is free; the solutions then carry the θ1 the rounding of the pose
    /// gives, and its opposite. Does not allocate.
    pub fn solve(&self, pose: &Isometry3<f64>, out: &mut [[f64; 6]; 8]) -> usize {
        let t = self.base.inverse() * pose * self.flange.inverse();
        let n = solve_model(&self.params, &t, out);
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

    /// The solutions of the shoulder/elbow branch nearest `prev` (by the largest wrap-aware
    /// move of joints 1–3), in chain joint values like [`OpwModel::solve`], and a lower bound
    /// on the largest single-joint move from `prev` of every solution of the other branches.
    /// If the best of the returned solutions moves no further than the bound, it is the nearest
    /// of all; otherwise use [`OpwModel::solve`]. Computes one wrist instead of four.
    pub fn solve_near_branch(
        &self,
        pose: &Isometry3<f64>,
        prev: &[f64; 6],
        out: &mut [[f64; 6]; 2],
    ) -> (usize, f64) {
        let t = self.base.inverse() * pose * self.flange.inverse();
        let arm = arm_branches(&self.params, &t);
        let theta_prev = self.params.model_angles(prev);
        let mut best = (usize::MAX, f64::INFINITY);
        let mut second = f64::INFINITY;
        for (i, b) in arm.branches[..arm.n].iter().enumerate() {
            let step = (0..3)
                .map(|j| wrap_to_pi(b.th[j] - theta_prev[j]).abs())
                .fold(0.0, f64::max);
            if step < best.1 {
                second = best.1;
                best = (i, step);
            } else if step < second {
                second = step;
            }
        }
        if best.0 == usize::MAX {
            return (0, f64::INFINITY);
        }
        let mut raw = [[0.0; 6]; 2];
        let n = wrist(&arm, &arm.branches[best.0], &mut raw);
        let mut m = 0;
        for r in &raw[..n] {
            let q = self.params.joint_values(r);
            if q.iter().all(|v| v.is_finite()) {
                out[m] = q;
                m += 1;
            }
        }
        (m, second)
    }

    /// Whether `q` is within `tol` of the wrist singularity: |sin θ5| ≤ `tol` (axes 4 and 6
    /// aligned).
    pub fn wrist_singular(&self, q: &[f64; 6], tol: f64) -> bool {
        let t5 = self.params.signs[4] * q[4] + self.params.offsets[4];
        t5.sin().abs() <= tol
    }

    /// At the wrist singularity, moves joint 4 to `q4` and joint 6 by the amount that keeps the
    /// pose: θ4 + θ6 is invariant when θ5 ≈ 0 and θ4 − θ6 when θ5 ≈ π. Exact only at the
    /// singularity; the pose changes by about |sin θ5| × the move elsewhere. Joint 6 is not
    /// wrapped.
    pub fn resplit_wrist(&self, q: &mut [f64; 6], q4: f64) {
        let p = &self.params;
        let t5 = p.signs[4] * q[4] + p.offsets[4];
        let dir = if t5.cos() >= 0.0 { 1.0 } else { -1.0 };
        // s4·Δq4 + dir·s6·Δq6 = 0.
        let dq4 = q4 - q[3];
        q[3] = q4;
        q[5] -= dir * p.signs[3] * p.signs[5] * dq4;
    }

    /// Recognises OPW geometry in `chain` and returns the model, proven: its [`OpwModel::fk`]
    /// matches `chain.fk` to [`PROOF_TOL`] (m and rad) at the zero vector and at
    /// [`PROOF_SAMPLES`] seeded random configurations in [−π, π]⁶.
    ///
    /// Works whatever the URDF's zero configuration, joint-axis directions, base-frame placement
    /// and tip-frame orientation: they become the offsets, signs, `base` and `flange`. Requires
    /// six revolute (or continuous) joints with axis 1 ⟂ axis 2, axes 2 ∥ 3, axis 4 ⟂ axis 3,
    /// axes 4, 5, 6 meeting in one point with 4 ⟂ 5 ⟂ 6, measured at q = 0.
    ///
    /// Where the geometry leaves a choice the result follows the published sets: a1 ≥ 0,
    /// c2 > 0, c3 ≥ 0, c4 ≥ 0, a2 ≤ 0 (this fixes which way the base z axis points; with a2 = 0
    /// it points along the base link's z), and `offsets[0] = offsets[5] = 0` (the base and
    /// flange frames take joint 1's and joint 6's zero). The base origin is the base-link origin
    /// projected onto axis 1, so c1 is the height of joint 2 above it. On a vendor-convention
    /// URDF this reproduces the published parameters (see the constructors).
    ///
    /// The URDF's numbers must be exact to about 1e-10: an `rpy` written as 1.5708 instead of
    /// π/2 tilts an axis by 4e-6 rad, and detection rejects the chain (the caller then uses
    /// numeric IK). Calibrated URDFs with real joint misalignments are rejected for the same
    /// reason.
    pub fn detect(chain: &Chain) -> Result<OpwModel, NotOpw> {
        let model = extract(chain).map_err(|reason| NotOpw { reason })?;
        prove(chain, |q| model.fk(q)).map_err(|reason| NotOpw { reason })?;
        Ok(model)
    }
}

/// OPW forward kinematics in the model frame at model angles θ.
pub(crate) fn fk_model(p: &OpwParameters, t: &[f64; 6]) -> Isometry3<f64> {
    let (s1, c1) = t[0].sin_cos();
    let (s2, c2) = t[1].sin_cos();
    let (s23, c23) = (t[1] + t[2]).sin_cos();
    let (s4, c4) = t[3].sin_cos();
    let (s5, c5) = t[4].sin_cos();
    let (s6, c6) = t[5].sin_cos();
    let cx1 = p.a1 + p.c2 * s2 + p.c3 * s23 + p.a2 * c23;
    let cz1 = p.c1 + p.c2 * c2 + p.c3 * c23 - p.a2 * s23;
    let wc = Vector3::new(cx1 * c1 - p.b * s1, cx1 * s1 + p.b * c1, cz1);
    #[rustfmt::skip]
    let r0c = Matrix3::new(
        c1 * c23, -s1, c1 * s23,
        s1 * c23,  c1, s1 * s23,
        -s23,     0.0, c23,
    );
    #[rustfmt::skip]
    let rce = Matrix3::new(
        c4 * c5 * c6 - s4 * s6, -c4 * c5 * s6 - s4 * c6, c4 * s5,
        s4 * c5 * c6 + c4 * s6, -s4 * c5 * s6 + c4 * c6, s4 * s5,
        -s5 * c6,                s5 * s6,                c5,
    );
    let r = r0c * rce;
    let pos = wc + r.column(2) * p.c4;
    iso_from(pos, r)
}

/// All model-angle solutions of the model-frame flange pose `t`; returns the count.
/// One shoulder/elbow branch of the arm: θ1..θ3 and what the wrist needs of them.
#[derive(Debug, Clone, Copy, Default)]
struct ArmBranch {
    th: [f64; 3],
    s1: f64,
    c1: f64,
    s23: f64,
    c23: f64,
}

/// The tool axes and the up-to-four arm branches of a pose (in the OPW base, at the flange).
#[derive(Debug, Clone, Copy, Default)]
struct Arm {
    ex: Vector3<f64>,
    ey: Vector3<f64>,
    ez: Vector3<f64>,
    branches: [ArmBranch; 4],
    n: usize,
}

/// θ1, θ2, θ3 of every reachable shoulder/elbow branch.
fn arm_branches(p: &OpwParameters, t: &Isometry3<f64>) -> Arm {
    let rot = t.rotation.to_rotation_matrix();
    let r = rot.matrix();
    let mut arm = Arm {
        ex: Vector3::new(r[(0, 0)], r[(1, 0)], r[(2, 0)]),
        ey: Vector3::new(r[(0, 1)], r[(1, 1)], r[(2, 1)]),
        ez: Vector3::new(r[(0, 2)], r[(1, 2)], r[(2, 2)]),
        ..Arm::default()
    };
    let ez = arm.ez;
    let pos = t.translation.vector;
    // Wrist centre.
    let cx = pos.x - p.c4 * ez.x;
    let cy = pos.y - p.c4 * ez.y;
    let cz = pos.z - p.c4 * ez.z;

    let rho2 = cx * cx + cy * cy;
    let mut k2 = rho2 - p.b * p.b;
    if !k2.is_finite() {
        return arm;
    }
    if k2 < 0.0 {
        if k2 >= -REACH_EPS * (rho2 + p.b * p.b) {
            k2 = 0.0;
        } else {
            return arm;
        }
    }
    let k = k2.sqrt();
    let d = (p.a2 * p.a2 + p.c3 * p.c3).sqrt();
    let (sin_psi, cos_psi) = (p.a2 / d, p.c3 / d);
    let psi = unit_angle(sin_psi, cos_psi);
    let v = cz - p.c1;

    for x1 in [k, -k] {
        // θ1: (cx, cy) = Rz(θ1)·(x1, b).
        let (s1, c1) = if rho2 > 0.0 {
            let cs = (cx * x1 + cy * p.b, cy * x1 - cx * p.b);
            let norm = (cs.0 * cs.0 + cs.1 * cs.1).sqrt();
            if norm > 0.0 {
                (cs.1 / norm, cs.0 / norm)
            } else {
                (0.0, x1.signum())
            }
        } else {
            // Shoulder singularity: the wrist centre is on the joint-1 axis, θ1 is free.
            (0.0, if x1.is_sign_negative() { -1.0 } else { 1.0 })
        };
        let th1 = unit_angle(s1, c1);
        // Elbow: |(u, v)|² = c2² + d² + 2·c2·d·cos(θ3 + ψ).
        let u = x1 - p.a1;
        let s_sq = u * u + v * v;
        let Some(cos_g) = clamp_unit((s_sq - p.c2 * p.c2 - d * d) / (2.0 * p.c2 * d)) else {
            continue;
        };
        let g = cos_g.acos();
        let sin_g = (1.0 - cos_g * cos_g).max(0.0).sqrt();
        for sg in [1.0, -1.0] {
            let th3 = sg * g - psi;
            let s3 = sg * sin_g * cos_psi - cos_g * sin_psi;
            let c3 = cos_g * cos_psi + sg * sin_g * sin_psi;
            // (u, v) = Ry(θ2)·(wx, wz) in the arm plane.
            let wx = p.a2 * c3 + p.c3 * s3;
            let wz = p.c2 - p.a2 * s3 + p.c3 * c3;
            let sn = u * wz - v * wx;
            let cs = u * wx + v * wz;
            let norm = (sn * sn + cs * cs).sqrt();
            let (s2, c2) = (sn / norm, cs / norm);
            let th2 = unit_angle(s2, c2);
            arm.branches[arm.n] = ArmBranch {
                th: [th1, th2, th3],
                s1,
                c1,
                s23: s2 * c3 + c2 * s3,
                c23: c2 * c3 - s2 * s3,
            };
            arm.n += 1;
        }
    }
    arm
}

/// The wrist solutions (θ4, θ5, θ6; two, or one at the singularity) of one arm branch, written
/// as full model-angle vectors to `out`; returns how many.
fn wrist(arm: &Arm, b: &ArmBranch, out: &mut [[f64; 6]]) -> usize {
    let (ex, ey, ez) = (arm.ex, arm.ey, arm.ez);
    let (s1, c1, s23, c23) = (b.s1, b.c1, b.s23, b.c23);
    let [th1, th2, th3] = b.th;
    // Wrist: Rce = (Rz(θ1)·Ry(θ23))ᵀ·R = Rz(θ4)·Ry(θ5)·Rz(θ6).
    let fx = Vector3::new(c1 * c23, s1 * c23, -s23);
    let fy = Vector3::new(-s1, c1, 0.0);
    let fz = Vector3::new(c1 * s23, s1 * s23, c23);
    let r13 = fx.dot(&ez);
    let r23 = fy.dot(&ez);
    let r33 = fz.dot(&ez);
    let s5 = (r13 * r13 + r23 * r23).sqrt();
    let regular = s5 > WRIST_EPS;
    let (th4, s4, c4) = if regular {
        let (s4, c4) = (r23 / s5, r13 / s5);
        (unit_angle(s4, c4), s4, c4)
    } else {
        (0.0, 0.0, 1.0)
    };
    let th5 = unit_angle(s5, r33);
    // Row 2 of Rz(−θ4)·Rce is (sin θ6, cos θ6, 0) for any θ5: exact even near θ5 = 0.
    let (r11, r21) = (fx.dot(&ex), fy.dot(&ex));
    let (r12, r22) = (fx.dot(&ey), fy.dot(&ey));
    let th6 = unit_angle(c4 * r21 - s4 * r11, c4 * r22 - s4 * r12);
    out[0] = [th1, th2, th3, th4, th5, th6];
    if regular && out.len() > 1 {
        out[1] = [th1, th2, th3, th4 + PI, -th5, th6 + PI];
        2
    } else {
        1
    }
}

fn solve_model(p: &OpwParameters, t: &Isometry3<f64>, out: &mut [[f64; 6]; 8]) -> usize {
    let arm = arm_branches(p, t);
    let mut n = 0;
    for b in &arm.branches[..arm.n] {
        n += wrist(&arm, b, &mut out[n..]);
    }
    n
}

/// Reads the OPW parameters, base and flange off the chain at q = 0 (not yet proven).
///
/// Conventions where the geometry leaves a choice: a1 ≥ 0, c2 > 0, c3 ≥ 0, c4 ≥ 0, a2 ≤ 0 (the
/// published sets' convention; it fixes which way the base z axis points, otherwise along the
/// base link's z), θ1 = θ6 = 0 at q = 0, and the base origin is the base-link origin projected
/// onto axis 1.
fn extract(chain: &Chain) -> Result<OpwModel, String> {
    let axes = axes_at_zero(chain)?;
    let (origin, z0, s1) = base_axis(&axes[0].0, &axes[0].1);
    let model = extract_with(chain, &axes, origin, z0, s1)?;
    if model.params.a2 > LEN_TOL {
        // Seen from the other side of the arm plane the forearm offset changes sign.
        return extract_with(chain, &axes, origin, -z0, -s1);
    }
    Ok(model)
}

fn extract_with(
    chain: &Chain,
    axes: &Axes,
    origin: Vector3<f64>,
    z0: Vector3<f64>,
    s1: f64,
) -> Result<OpwModel, String> {
    // y along joint 2, x = y × z; flip both so that a1 ≥ 0.
    let a2w = axes[1].1;
    let dot12 = a2w.dot(&z0);
    if dot12.abs() > DIR_TOL {
        return Err(format!(
            "joint 2's axis is not perpendicular to joint 1's (cos = {dot12:.3e})"
        ));
    }
    let y_try = (a2w - z0 * dot12).normalize();
    let x_try = y_try.cross(&z0);
    let sigma = sign_or((axes[1].0 - origin).dot(&x_try), LEN_TOL, 1.0);
    let y0 = y_try * sigma;
    let x0 = x_try * sigma;
    let r0 = Matrix3::from_columns(&[x0, y0, z0]);
    let base = iso_from(origin, r0);
    let r0t = r0.transpose();
    let local: [(Vector3<f64>, Vector3<f64>); 6] =
        std::array::from_fn(|i| (r0t * (axes[i].0 - origin), r0t * axes[i].1));
    let (p, a): ([Vector3<f64>; 6], [Vector3<f64>; 6]) = (
        std::array::from_fn(|i| local[i].0),
        std::array::from_fn(|i| local[i].1),
    );

    let s2 = sign_or(a[1].y, 0.0, 1.0);
    if a[2].y.abs() < 1.0 - DIR_TOL {
        return Err(format!(
            "joint 3's axis is not parallel to joint 2's (|cos| = {:.9})",
            a[2].y.abs()
        ));
    }
    let s3 = sign_or(a[2].y, 0.0, 1.0);
    if a[3].y.abs() > DIR_TOL {
        return Err(format!(
            "joint 4's axis is not perpendicular to joint 3's (cos = {:.3e})",
            a[3].y
        ));
    }

    // Wrist centre: where axes 4, 5 (and 6) meet.
    let Some((w4, w5)) = closest_points(&p[3], &a[3], &p[4], &a[4]) else {
        return Err("joint 4's and joint 5's axes are parallel".into());
    };
    let gap45 = (w4 - w5).norm();
    if gap45 > LEN_TOL {
        return Err(format!(
            "joint 4's and joint 5's axes miss each other by {gap45:.3e} m"
        ));
    }
    let w = (w4 + w5) * 0.5;
    let gap6 = line_distance(&w, &p[5], &a[5]);
    if gap6 > LEN_TOL {
        return Err(format!(
            "joint 6's axis misses the wrist centre (axes 4 and 5) by {gap6:.3e} m: no spherical wrist"
        ));
    }

    let a1 = p[1].x;
    let c1 = p[1].z;
    let b = w.y;
    // Upper arm: joint 2 → joint 3 in the arm plane (x, z).
    let (ux, uz) = (p[2].x - a1, p[2].z - c1);
    let c2 = (ux * ux + uz * uz).sqrt();
    if c2 < LEN_TOL {
        return Err("joints 2 and 3 share one axis (zero upper arm)".into());
    }
    let th2 = ux.atan2(uz);
    // Forearm: joint 3 → wrist centre; its direction is axis 4 (oriented toward the wrist).
    let (vx, vz) = (w.x - p[2].x, w.z - p[2].z);
    let n4 = (a[3].x * a[3].x + a[3].z * a[3].z).sqrt();
    let (mut fx, mut fz) = (a[3].x / n4, a[3].z / n4);
    let s4 = sign_or(vx * fx + vz * fz, LEN_TOL, 1.0);
    fx *= s4;
    fz *= s4;
    let th23 = fx.atan2(fz);
    let c3 = vx * fx + vz * fz;
    let a2 = vx * fz - vz * fx;
    let th3 = th23 - th2;

    // Joint 5 in the forearm frame: Rz(θ4)·ŷ = (−sin θ4, cos θ4, 0).
    let rc = rot_y(th23);
    let a5c = rc.transpose() * a[4];
    if a5c.z.abs() > DIR_TOL {
        return Err(format!(
            "joint 5's axis is not perpendicular to joint 4's (cos = {:.3e})",
            a5c.z
        ));
    }
    let s5 = sign_or(a5c.y, 1e-9, 1.0);
    let th4 = (-s5 * a5c.x).atan2(s5 * a5c.y);
    // Joint 6 in the joint-4 frame: Ry(θ5)·ẑ = (sin θ5, 0, cos θ5).
    let r4 = rc * rot_z(th4);
    let a6c = r4.transpose() * a[5];
    if a6c.y.abs() > DIR_TOL {
        return Err(format!(
            "joint 6's axis is not perpendicular to joint 5's (cos = {:.3e})",
            a6c.y
        ));
    }
    // Orient the flange axis toward the tip (c4 ≥ 0); without a c4, toward θ5(0) near 0.
    let tip0 = chain
        .fk(&[0.0; 6])
        .map_err(|e| format!("chain FK failed: {e}"))?;
    let tip_local = base.inverse() * tip0;
    let reach6 = (tip_local.translation.vector - w).dot(&a[5]);
    let s6 = sign_or(
        reach6,
        LEN_TOL,
        sign_or(a6c.z, 1e-9, sign_or(a6c.x, 0.0, 1.0)),
    );
    let th5 = (s6 * a6c.x).atan2(s6 * a6c.z);
    let c4 = reach6 * s6;

    let theta0 = [0.0, th2, th3, th4, th5, 0.0];
    let params = OpwParameters {
        a1,
        a2,
        b,
        c1,
        c2,
        c3,
        c4,
        offsets: theta0.map(wrap_to_pi),
        signs: [s1, s2, s3, s4, s5, s6],
    };
    let flange = fk_model(&params, &params.offsets).inverse() * tip_local;
    Ok(OpwModel {
        params,
        base,
        flange,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::pose_gap;
    use nalgebra::{Rotation3, Translation3, UnitQuaternion};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::f64::consts::FRAC_PI_2;
    use std::f64::consts::TAU;

    /// The published sets plus synthetic ones with a lateral offset b (and a1 = a2 = 0).
    fn sets() -> [(&'static str, OpwParameters); 8] {
        [
            (
                "lateral",
                OpwParameters::new(0.1, -0.05, 0.08, 0.4, 0.5, 0.45, 0.07)
                    .with_offsets([0.2, -0.1, 0.3, 0.0, 1.0, -2.0])
                    .with_signs([1.0, -1.0, 1.0, -1.0, -1.0, 1.0]),
            ),
            (
                "tx40-like",
                OpwParameters::new(0.0, 0.0, 0.035, 0.32, 0.225, 0.225, 0.065),
            ),
            ("irb2600", OpwParameters::abb_irb2600_12_165()),
            ("irb4600", OpwParameters::abb_irb4600_60_205()),
            ("irb2400", OpwParameters::abb_irb2400_10()),
            ("irb1300", OpwParameters::abb_irb1300_10_115()),
            ("kr6", OpwParameters::kuka_kr6_r700_sixx()),
            ("m10ia", OpwParameters::fanuc_m10ia()),
        ]
    }

    fn wrapped_gap(a: &[f64; 6], b: &[f64; 6]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| wrap_to_pi(x - y).abs())
            .fold(0.0, f64::max)
    }

    /// A model with a non-trivial base and flange, to exercise both transforms.
    fn placed(p: OpwParameters) -> OpwModel {
        OpwModel {
            params: p,
            base: Isometry3::new(Vector3::new(0.3, -1.2, 0.05), Vector3::new(0.1, -0.2, 2.5)),
            flange: Isometry3::new(Vector3::new(0.01, 0.02, 0.15), Vector3::new(-1.0, 0.4, 0.3)),
        }
    }

    #[test]
    fn ik_reproduces_fk_and_contains_the_generating_q() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for (name, p) in sets() {
            for model in [OpwModel::new(p), placed(p)] {
                let mut tested = 0;
                while tested < 300 {
                    let q: [f64; 6] = std::array::from_fn(|_| rng.random_range(-PI..PI));
                    let th = p.model_angles(&q);
                    if th[4].sin().abs() < 1e-3 {
                        continue; // near the wrist singularity the split of θ4/θ6 is free
                    }
                    tested += 1;
                    let pose = model.fk(&q);
                    let mut sols = [[0.0; 6]; 8];
                    let n = model.solve(&pose, &mut sols);
                    assert!(n >= 1, "{name}: no solution for q = {q:?}");
                    for s in &sols[..n] {
                        assert!(s.iter().all(|v| v.abs() <= PI));
                        let (dt, dr) = pose_gap(&pose, &model.fk(s));
                        assert!(
                            dt < 1e-9 && dr < 1e-9,
                            "{name}: q = {q:?} sol {s:?}: {dt:e} m {dr:e} rad"
                        );
                    }
                    let best = sols[..n]
                        .iter()
                        .map(|s| wrapped_gap(s, &q))
                        .fold(f64::INFINITY, f64::min);
                    assert!(
                        best < 1e-7,
                        "{name}: generating q {q:?} not found (nearest {best:e})"
                    );
                }
            }
        }
    }

    #[test]
    fn generic_pose_has_eight_solutions() {
        for (name, p) in sets() {
            // Model angles with the wrist centre near the shoulder: every branch reaches it.
            let th = [0.4, 0.9, -2.2, 0.5, 0.8, -0.3];
            let q = p.joint_values(&th);
            let model = placed(p);
            let mut sols = [[0.0; 6]; 8];
            let n = model.solve(&model.fk(&q), &mut sols);
            assert_eq!(n, 8, "{name}");
            // All distinct.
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
            let model = OpwModel::new(p);
            let far = Isometry3::translation(5.0, 1.0, 1.0);
            let mut sols = [[0.0; 6]; 8];
            assert_eq!(model.solve(&far, &mut sols), 0, "{name}");
            let nan = Isometry3::translation(f64::NAN, 0.0, 1.0);
            assert_eq!(model.solve(&nan, &mut sols), 0, "{name}");
        }
    }

    #[test]
    fn wrist_singularity_gives_a_valid_solution_with_theta4_zero() {
        for (name, p) in sets() {
            let model = placed(p);
            for t5 in [0.0, PI] {
                let th = [0.3, 0.4, -0.5, 1.1, t5, -0.7];
                let q = p.joint_values(&th);
                let pose = model.fk(&q);
                let mut sols = [[0.0; 6]; 8];
                let n = model.solve(&pose, &mut sols);
                assert!(n >= 1, "{name}");
                for s in &sols[..n] {
                    let (dt, dr) = pose_gap(&pose, &model.fk(s));
                    assert!(dt < 1e-9 && dr < 1e-9, "{name} θ5 = {t5}: {dt:e} {dr:e}");
                }
                assert!(sols[..n].iter().any(|s| {
                    let t = p.model_angles(s);
                    t[3].abs() < 1e-12 && model.wrist_singular(s, 1e-9)
                }));
                // Re-splitting keeps the pose.
                let Some(mut r) = sols[..n]
                    .iter()
                    .copied()
                    .find(|s| model.wrist_singular(s, 1e-9))
                else {
                    panic!("{name}: no singular solution");
                };
                model.resplit_wrist(&mut r, 0.77);
                assert_eq!(r[3], 0.77);
                let (dt, dr) = pose_gap(&pose, &model.fk(&r));
                assert!(dt < 1e-9 && dr < 1e-9, "{name}: resplit {dt:e} {dr:e}");
            }
            // Nearly singular: still exact.
            let th = [0.3, 0.4, -0.5, 1.1, 1e-11, -0.7];
            let pose = model.fk(&p.joint_values(&th));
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
    fn shoulder_singularity_gives_valid_solutions() {
        // Wrist centre on the joint-1 axis (possible only when b = 0).
        for (name, p) in sets().into_iter().filter(|(_, p)| p.b == 0.0) {
            let model = OpwModel::new(p);
            // Place the wrist centre at (0, 0, c1 + 0.3) with the flange pointing along x.
            let r = Rotation3::from_axis_angle(&Vector3::y_axis(), FRAC_PI_2);
            let wc = Vector3::new(0.0, 0.0, p.c1 + 0.3);
            let pos = wc + r * Vector3::new(0.0, 0.0, p.c4);
            let pose = Isometry3::from_parts(
                Translation3::from(pos),
                UnitQuaternion::from_rotation_matrix(&r),
            );
            let mut sols = [[0.0; 6]; 8];
            let n = model.solve(&pose, &mut sols);
            assert!(n >= 2, "{name}: {n}");
            for s in &sols[..n] {
                let (dt, dr) = pose_gap(&pose, &model.fk(s));
                assert!(dt < 1e-9 && dr < 1e-9, "{name}: {dt:e} {dr:e}");
            }
        }
    }

    #[test]
    fn fk_matches_the_published_zero_pose() {
        // ABB IRB 2600-12/1.65 at joint zero: forearm horizontal, flange at
        // (a1 + c3 + c4, 0, c1 + c2 − a2) pointing along +x.
        let m = OpwModel::new(OpwParameters::abb_irb2600_12_165());
        let t = m.fk(&[0.0; 6]);
        let want = Vector3::new(0.150 + 0.795 + 0.085, 0.0, 0.445 + 0.700 + 0.115);
        assert!(
            (t.translation.vector - want).norm() < 1e-12,
            "{}",
            t.translation.vector
        );
        assert!((t.rotation * Vector3::z() - Vector3::x()).norm() < 1e-12);
        // KUKA KR 6 R700 sixx at its home (A2 = −90°, A3 = +90°): the same stretched shape.
        let k = OpwModel::new(OpwParameters::kuka_kr6_r700_sixx());
        let t = k.fk(&[0.0, -FRAC_PI_2, FRAC_PI_2, 0.0, 0.0, 0.0]);
        let want = Vector3::new(0.025 + 0.365 + 0.080, 0.0, 0.400 + 0.315 + 0.035);
        assert!(
            (t.translation.vector - want).norm() < 1e-12,
            "{}",
            t.translation.vector
        );
    }

    #[test]
    fn unit_angle_matches_atan2() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..100_000 {
            let t: f64 = rng.random_range(-PI..PI);
            let (s, c) = t.sin_cos();
            let got = unit_angle(s, c);
            assert!(
                (got - s.atan2(c)).abs() < 1e-15,
                "{t}: {got} vs {}",
                s.atan2(c)
            );
        }
        // Octant boundaries, where the folding switches branch.
        for k in -8..=8 {
            for d in [-1e-12, -1e-15, 0.0, 1e-15, 1e-12] {
                let t = f64::from(k) * PI / 4.0 + d;
                if t <= -PI || t > PI {
                    continue;
                }
                let (s, c) = t.sin_cos();
                assert!((unit_angle(s, c) - s.atan2(c)).abs() < 1e-15, "{t}");
            }
        }
        assert_eq!(unit_angle(0.0, -1.0), PI);
        assert_eq!(unit_angle(-0.0, -1.0), PI);
        assert_eq!(unit_angle(0.0, 1.0), 0.0);
        assert_eq!(unit_angle(1.0, 0.0), FRAC_PI_2);
        assert!(unit_angle(f64::NAN, 1.0).is_nan());
        assert!(unit_angle(1.0, f64::NAN).is_nan());
        assert!(unit_angle(0.1, f64::NAN).is_nan());
    }

    #[test]
    fn wrap_is_half_open() {
        assert_eq!(wrap_to_pi(PI), PI);
        assert_eq!(wrap_to_pi(-PI), PI);
        assert!((wrap_to_pi(3.0 * PI + 0.1) - (-PI + 0.1)).abs() < 1e-12);
        assert!((wrap_to_pi(-7.0 * TAU + 0.2) - 0.2).abs() < 1e-12);
        assert!((wrap_to_pi(1e6) - (1e6 - (1e6 / TAU).round() * TAU)).abs() < 1e-6);
    }
}
