//! Poses as people write them in cell files, and conversions between forms.

use nalgebra::{Isometry3, Matrix3, Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;

/// A pose as written in a cell file: `xyz` + `rpy`, `xyz` + `quat` (w, x, y, z), or `matrix`
/// (4 × 4 rows, translation in metres). `xyz` defaults to zero and the rotation to identity.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    /// Translation, m.
    pub xyz: Option<[f64; 3]>,
    /// Roll, pitch, yaw, rad (URDF: R = Rz(yaw)·Ry(pitch)·Rx(roll)).
    pub rpy: Option<[f64; 3]>,
    /// Unit quaternion w, x, y, z (a few typed digits are normalised).
    pub quat: Option<[f64; 4]>,
    /// Homogeneous matrix, rows; a slightly non-orthonormal rotation is re-orthonormalised.
    pub matrix: Option<[[f64; 4]; 4]>,
}

/// What converting a [`PoseSpec`] found worth telling the user.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseNotes {
    /// How far the given rotation matrix was from orthonormal (Frobenius norm of RᵀR − I).
    pub orthonormality_error: f64,
    /// The largest change of any entry of the rotation matrix by re-orthonormalising it (0
    /// when the pose was not a matrix).
    pub largest_change: f64,
}

/// Matrix rotations further than this from orthonormal are re-orthonormalised with a warning.
pub const ORTHONORMAL_WARN: f64 = 1e-3;

impl PoseSpec {
    /// Converts to an isometry, or says (in words naming the field) why it cannot.
    pub fn to_isometry(&self) -> Result<(Isometry3<f64>, PoseNotes), String> {
        let mut notes = PoseNotes {
            orthonormality_error: 0.0,
            largest_change: 0.0,
        };
        if let Some(m) = &self.matrix {
            if self.xyz.is_some() || self.rpy.is_some() || self.quat.is_some() {
                return Err("give either `matrix` or `xyz` with `rpy`/`quat`, not both".into());
            }
            if m.iter().flatten().any(|v| !v.is_finite()) {
                return Err("`matrix` has a non-finite value".into());
            }
            let last = m[3];
            if last[0].abs() > 1e-9
                || last[1].abs() > 1e-9
                || last[2].abs() > 1e-9
                || (last[3] - 1.0).abs() > 1e-9
            {
                return Err(format!(
                    "`matrix` last row must be [0, 0, 0, 1], got {last:?}"
                ));
            }
            let r = Matrix3::new(
                m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2],
            );
            let (rot, err) = orthonormalise(&r)?;
            notes.orthonormality_error = err;
            notes.largest_change = (rot.to_rotation_matrix().into_inner() - r).abs().max();
            let t = Translation3::new(m[0][3], m[1][3], m[2][3]);
            return Ok((Isometry3::from_parts(t, rot), notes));
        }
        let xyz = self.xyz.unwrap_or([0.0; 3]);
        if xyz.iter().any(|v| !v.is_finite()) {
            return Err(format!("`xyz` {xyz:?} has a non-finite value"));
        }
        let rot = match (&self.rpy, &self.quat) {
            (Some(_), Some(_)) => return Err("give `rpy` or `quat`, not both".into()),
            (Some(rpy), None) => {
                if rpy.iter().any(|v| !v.is_finite()) {
                    return Err(format!("`rpy` {rpy:?} has a non-finite value"));
                }
                UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2])
            }
            (None, Some(q)) => quat_from_wxyz(q)?,
            (None, None) => UnitQuaternion::identity(),
        };
        Ok((
            Isometry3::from_parts(Translation3::new(xyz[0], xyz[1], xyz[2]), rot),
            notes,
        ))
    }
}

/// A unit quaternion from `[w, x, y, z]`; a norm within 1e-3 of one is normalised.
pub fn quat_from_wxyz(q: &[f64; 4]) -> Result<UnitQuaternion<f64>, String> {
    if q.iter().any(|v| !v.is_finite()) {
        return Err(format!("`quat` {q:?} has a non-finite value"));
    }
    let raw = Quaternion::new(q[0], q[1], q[2], q[3]);
    let n = raw.norm();
    if (n - 1.0).abs() > 1e-3 {
        return Err(format!(
            "`quat` {q:?} has norm {n}, expected 1 (w, x, y, z)"
        ));
    }
    Ok(UnitQuaternion::from_quaternion(raw))
}

/// The nearest rotation to `r` (polar decomposition via SVD) and how far `r` was from it.
fn orthonormalise(r: &Matrix3<f64>) -> Result<(UnitQuaternion<f64>, f64), String> {
    let err = (r.transpose() * r - Matrix3::identity()).norm();
    let svd = r.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err("`matrix` rotation could not be decomposed".into());
    };
    let mut fixed = u * v_t;
    if fixed.determinant() < 0.0 {
        return Err("`matrix` rotation is a reflection (determinant < 0)".into());
    }
    if err > 0.5 {
        return Err(format!(
            "`matrix` rotation is far from orthonormal (|RᵀR − I| = {err:.3})"
        ));
    }
    // Guard against tiny drift from the product.
    fixed = Rotation3::from_matrix(&fixed).into_inner();
    Ok((
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(fixed)),
        err,
    ))
}

/// Roll, pitch, yaw (URDF convention) of a rotation.
pub fn rpy(q: &UnitQuaternion<f64>) -> [f64; 3] {
    let (r, p, y) = q.euler_angles();
    [r, p, y]
}

/// `[w, x, y, z]` of a rotation.
pub fn wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    let c = q.quaternion();
    [c.w, c.i, c.j, c.k]
}

/// (translation error m, rotation error rad) from `a` to `b`.
pub fn pose_distance(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    (
        (a.translation.vector - b.translation.vector).norm(),
        a.rotation.angle_to(&b.rotation),
    )
}

/// The error of `actual` relative to `target`, expressed in the target's frame:
/// position (m, x/y/z) and roll/pitch/yaw (rad) of `target⁻¹ · actual`.
pub fn relative_error(target: &Isometry3<f64>, actual: &Isometry3<f64>) -> ([f64; 3], [f64; 3]) {
    let d = target.inverse() * actual;
    let t: Vector3<f64> = d.translation.vector;
    ([t.x, t.y, t.z], rpy(&d.rotation))
}
