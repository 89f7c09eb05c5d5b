//! Geometry the closed-form solvers share: unit-circle angles without libm, clamped cosines,
//! axis extraction from a chain at q = 0, closest points of lines, and the proof that a
//! closed-form model reproduces the chain's own FK.

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{
    Isometry3, Matrix3, Point3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::opw::{PROOF_SAMPLES, PROOF_TOL};
use crate::{Chain, JointKind};

/// Slack on `cos` arguments and squared distances before a pose counts as out of reach
/// (relative; the resulting pose error is of the same order in m or rad).
pub(crate) const REACH_EPS: f64 = 1e-12;

/// `x` clamped to [−1, 1] when it exceeds that range by at most [`REACH_EPS`]; `None` beyond
/// (or for NaN).
#[inline]
pub(crate) fn clamp_unit(x: f64) -> Option<f64> {
    if x.abs() <= 1.0 {
        Some(x)
    } else if x.abs() <= 1.0 + REACH_EPS {
        Some(x.signum())
    } else {
        None
    }
}

/// The angle of a unit vector (sin, cos), in (−π, π]: `atan2(s, c)` for `s² + c² = 1` (to
/// rounding), without a libm call. The vector is folded into the first octant, the half angle's
/// tangent `t = min / (1 + max)` (≤ tan(π/8), well conditioned) goes through a degree-21 odd
/// polynomial for `atan`, and the octant is unfolded. Absolute error ≤ 4e-16 rad for unit
/// inputs (tested against `atan2`); NaN in, NaN out.
#[inline]
pub(crate) fn unit_angle(s: f64, c: f64) -> f64 {
    let (x, y) = (c.abs(), s.abs());
    let swapped = y > x;
    let (small, large) = if swapped { (x, y) } else { (y, x) };
    let t = small / (1.0 + large);
    // Estrin's scheme: a short dependency chain, so the calls of one solve overlap.
    let k = &ATAN_POLY;
    let u = t * t;
    let u2 = u * u;
    let u4 = u2 * u2;
    let low = (k[0] + k[1] * u) + (k[2] + k[3] * u) * u2;
    let mid = (k[4] + k[5] * u) + (k[6] + k[7] * u) * u2;
    let high = (k[8] + k[9] * u) + k[10] * u2;
    let p = low + mid * u4 + high * (u4 * u4);
    let mut a = 2.0 * t * p;
    if swapped {
        a = FRAC_PI_2 - a;
    }
    if c < 0.0 {
        a = PI - a;
    }
    if s < 0.0 { -a } else { a }
}

/// `atan(t) / t` as a polynomial in `t²` on `0 ≤ t ≤ tan(π/8)`: a least-squares fit at 200
/// Chebyshev nodes in 50-digit arithmetic (mpmath), max error 6e-17 in double evaluation.
const ATAN_POLY: [f64; 11] = [
    1.0,
    -0.333_333_333_333_285_8,
    0.199_999_999_988_820_76,
    -0.142_857_141_829_785_65,
    0.111_111_062_559_958_19,
    -0.090_907_747_127_958_27,
    0.076_899_751_285_696_65,
    -0.066_404_108_115_352_68,
    0.056_892_235_017_660_546,
    -0.043_504_452_574_300_106,
    0.021_163_217_481_242_648,
];

/// An isometry from a translation and a rotation matrix that is orthonormal to rounding.
#[inline]
pub(crate) fn iso_from(pos: Vector3<f64>, r: Matrix3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(pos),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
    )
}

/// (translation m, rotation rad) difference of two poses; accurate near zero.
pub(crate) fn pose_gap(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    let dt = (a.translation.vector - b.translation.vector).norm();
    let dq = a.rotation.inverse() * b.rotation;
    let dr = 2.0 * dq.imag().norm().atan2(dq.scalar().abs());
    (dt, dr)
}

/// Checks `model_fk` against `chain.fk` at q = 0 and [`PROOF_SAMPLES`] seeded random
/// configurations; `Err` says where and by how much they differ.
pub(crate) fn prove(
    chain: &Chain,
    model_fk: impl Fn(&[f64; 6]) -> Isometry3<f64>,
) -> Result<(), String> {
    let mut rng = ChaCha8Rng::seed_from_u64(0x0a4d_a0f0_5eed_0001);
    for i in 0..=PROOF_SAMPLES {
        let q: [f64; 6] = if i == 0 {
            [0.0; 6]
        } else {
            std::array::from_fn(|_| rng.random_range(-PI..=PI))
        };
        let want = chain
            .fk(&q)
            .map_err(|e| format!("chain FK failed during the proof: {e}"))?;
        let got = model_fk(&q);
        let (dt, dr) = pose_gap(&want, &got);
        if !(dt <= PROOF_TOL && dr <= PROOF_TOL) {
            return Err(format!(
                "proof failed: at q = {q:?} the model differs from the chain by {dt:.3e} m and \
                 {dr:.3e} rad (tolerance {PROOF_TOL:e})"
            ));
        }
    }
    Ok(())
}

/// A point on and the unit direction of each joint axis.
pub(crate) type Axes = [(Vector3<f64>, Vector3<f64>); 6];

/// Joint positions and unit axes (base-link frame) at q = 0, for a 6-joint all-revolute chain.
pub(crate) fn axes_at_zero(chain: &Chain) -> Result<Axes, String> {
    if chain.dof() != 6 {
        return Err(format!(
            "the chain has {} movable joints, not 6",
            chain.dof()
        ));
    }
    for (i, j) in chain.joints().iter().enumerate() {
        if !matches!(j.kind, JointKind::Revolute | JointKind::Continuous) {
            return Err(format!("joint {} (`{}`) is not revolute", i + 1, j.name));
        }
    }
    let mut raw = [(Point3::origin(), Unit::new_unchecked(Vector3::z())); 6];
    chain
        .joint_axes(&[0.0; 6], &mut raw)
        .map_err(|e| format!("cannot read the joint axes: {e}"))?;
    let mut out = [(Vector3::zeros(), Vector3::zeros()); 6];
    for (slot, (p, a)) in out.iter_mut().zip(raw.iter()) {
        // Renormalise: the axis went through a chain of rotations.
        let dir = a.into_inner();
        let norm = dir.norm();
        if !(norm.is_finite() && norm > 0.5) {
            return Err("a joint axis is degenerate".into());
        }
        *slot = (p.coords, dir / norm);
    }
    Ok(out)
}

/// Closest points of the lines `p1 + t·d1` and `p2 + s·d2` (unit directions); `None` when they
/// are parallel.
pub(crate) fn closest_points(
    p1: &Vector3<f64>,
    d1: &Vector3<f64>,
    p2: &Vector3<f64>,
    d2: &Vector3<f64>,
) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let w = p1 - p2;
    let b = d1.dot(d2);
    let denom = 1.0 - b * b;
    if denom < 1e-12 {
        return None;
    }
    let d = d1.dot(&w);
    let e = d2.dot(&w);
    let t = (b * e - d) / denom;
    let s = (e - b * d) / denom;
    Some((p1 + d1 * t, p2 + d2 * s))
}

/// Distance from point `x` to the line through `p` along unit `d`.
pub(crate) fn line_distance(x: &Vector3<f64>, p: &Vector3<f64>, d: &Vector3<f64>) -> f64 {
    let w = x - p;
    (w - d * w.dot(d)).norm()
}

/// ±1 by the sign of `x`, with `tie` when |x| is below `eps`.
#[inline]
pub(crate) fn sign_or(x: f64, eps: f64, tie: f64) -> f64 {
    if x > eps {
        1.0
    } else if x < -eps {
        -1.0
    } else {
        tie
    }
}

/// The base frame's z axis (joint 1, oriented to agree with the base link's z where it can) and
/// origin (the base-link origin projected on the joint-1 axis).
pub(crate) fn base_axis(p1: &Vector3<f64>, a1: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>, f64) {
    let eps1 = sign_or(a1.z, 1e-9, 1.0);
    let z0 = a1 * eps1;
    let origin = p1 + z0 * (-p1).dot(&z0);
    (origin, z0, eps1)
}

/// Rotation about y by `t` (as a matrix).
#[inline]
pub(crate) fn rot_y(t: f64) -> Matrix3<f64> {
    let (s, c) = t.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// Rotation about z by `t` (as a matrix).
#[inline]
pub(crate) fn rot_z(t: f64) -> Matrix3<f64> {
    let (s, c) = t.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}
