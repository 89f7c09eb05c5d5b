//! Base calibration: where arm B's base sits in arm A's base frame.
//!
//! Both arms touch the same physical points, and each reports the point in its own base frame
//! (`a_i` in A's, `b_i` in B's, metres). [`fit_base`] finds the rigid motion `M` with
//! `a_i ≈ M·b_i`, which is the pose of B's base in A's frame. It is the rotation-only least-squares
//! solution (Kabsch / Umeyama without scale, with the determinant fix, so the answer is never a
//! reflection), made robust against blunders (a mistyped or mis-touched point).
//!
//! ```no_run
//! use std::path::Path;
//! use armada_motion::calibrate::{fit_base, read_points_csv};
//!
//! # fn main() -> Result<(), armada_motion::MotionError> {
//! let points = read_points_csv(Path::new("cell/points.csv"))?; // header, then ax,ay,az,bx,by,bz
//! let cal = fit_base(&points)?;
//! println!("{}", cal.to_json()); // {"matrix":[[..],..],"xyz":[..],"rpy":[..],"rms":..,..}
//! if !cal.outliers.is_empty() {
//!     eprintln!("points {:?} look like blunders and were left out of the fit", cal.outliers);
//! }
//! # Ok(())
//! # }
//! ```
//!
//! # Outlier rule
//!
//! A point is an outlier when its residual `|a_i − M·b_i|` exceeds
//! `max(OUTLIER_FACTOR × median, RESIDUAL_FLOOR)`: 3× the median residual of all points, and
//! never within 1 nm (the numerical noise of perfect data). Outliers are left out of the fit,
//! and the answer is a fixed point of the rule:
//!
//! 1. Fit least squares on the points not flagged (at first: all of them), compute the residuals
//!    of *all* points against that fit, and flag afresh (a point flagged before can come back).
//!    Stop when the flagged set no longer changes (at most [`MAX_ITERATIONS`] rounds; should it
//!    still change then, the last fit is kept and a warning logged).
//! 2. A large blunder can drag the first fit so far that it hides behind the inflated median
//!    (masking). So the rule is also iterated from a robust start: the fit, over point
//!    triples, whose median residual is least (every triple when there are at most
//!    [`MAX_TRIPLES`], otherwise that many drawn with a fixed seed; thin triples are skipped, as
//!    they fit any near-collinear subset of noisy points and would call the rest outliers). Its
//!    fixed point replaces the first only when its inliers fit [`RESCUE_FACTOR`] times better
//!    (RMS), so that noise alone does not make it win.
//!
//! So `outliers` is exactly the set of points whose listed residual exceeds the threshold, and
//! `pose` is the least-squares fit of the other points. Points are never dropped so that fewer
//! than three non-collinear ones remain: then fitting fails with [`MotionError::TooFewPoints`] or
//! [`MotionError::DegeneratePoints`] instead of returning a fit that no redundant point checks.
//! The rule assumes fewer than half of the points are blunders. With Gaussian noise alone it
//! flags a sound point now and then (about one 12-point set in a hundred).

use std::path::Path;

use nalgebra::{
    Isometry3, Matrix3, Point3, Rotation3, SymmetricEigen, Translation3, UnitQuaternion, Vector3,
};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::MotionError;

/// Fewest points that fix a rigid motion (and they must not be collinear).
pub const MIN_POINTS: usize = 3;
/// A point is an outlier when its residual exceeds this many times the median residual.
pub const OUTLIER_FACTOR: f64 = 3.0;
/// Residuals up to this (m) are numerical noise and never make a point an outlier.
pub const RESIDUAL_FLOOR: f64 = 1e-9;
/// Most fit-and-reflag rounds of the outlier rule.
pub const MAX_ITERATIONS: usize = 32;
/// Most point triples tried for the robust start.
pub const MAX_TRIPLES: usize = 2000;
/// The fixed point from the robust start replaces the one from the least-squares start only when
/// the RMS residual of its inliers is this many times smaller.
pub const RESCUE_FACTOR: f64 = 3.0;
/// A start triple's least height must be at least this fraction of the RMS distance of all
/// points from their best-fit line (in B's frame).
const TRIPLE_SPREAD: f64 = 0.5;
/// Points are collinear when their RMS distance from their best-fit line is at most this
/// fraction of their RMS spread along it ...
const COLLINEAR_RATIO: f64 = 1e-6;
/// ... or at most this many metres.
const COLLINEAR_FLOOR: f64 = 1e-9;

/// One point measured in both bases.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointPair {
    /// The point in arm A's base frame (m).
    pub a: Point3<f64>,
    /// The same point in arm B's base frame (m).
    pub b: Point3<f64>,
}

impl PointPair {
    /// A pair from the point in A's frame and the same point in B's frame.
    pub fn new(a: Point3<f64>, b: Point3<f64>) -> Self {
        PointPair { a, b }
    }
}

/// Result of a base calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct BaseCalibration {
    /// The pose of B's base in A's frame: `a ≈ pose · b`.
    pub pose: Isometry3<f64>,
    /// Per point, in input order: `|a_i − pose·b_i|` (m), outliers included.
    pub residuals: Vec<f64>,
    /// Root mean square of all `residuals` (m), outliers included.
    pub rms: f64,
    /// Indices (0-based, input order, ascending) of the points left out of the fit as blunders.
    pub outliers: Vec<usize>,
}

impl BaseCalibration {
    /// The JSON of `armada calibrate`:
    /// `{"matrix":[[4 numbers] × 4],"xyz":[x,y,z],"rpy":[roll,pitch,yaw],"rms":r,
    /// "residuals":[...],"outliers":[...]}`, with `matrix` the homogeneous transform (last row
    /// `[0,0,0,1]`), `xyz` in m and `rpy` in rad as in URDF: `R = Rz(yaw)·Ry(pitch)·Rx(roll)`.
    pub fn to_json(&self) -> serde_json::Value {
        let m = self.pose.to_homogeneous();
        let matrix: Vec<[f64; 4]> = (0..4)
            .map(|r| [m[(r, 0)], m[(r, 1)], m[(r, 2)], m[(r, 3)]])
            .collect();
        let t = self.pose.translation.vector;
        let (roll, pitch, yaw) = self.pose.rotation.euler_angles();
        serde_json::json!({
            "matrix": matrix,
            "xyz": [t.x, t.y, t.z],
            "rpy": [roll, pitch, yaw],
            "rms": self.rms,
            "residuals": self.residuals,
            "outliers": self.outliers,
        })
    }
}

/// Fits the pose of B's base in A's frame to points measured in both (see the
/// [module docs](self) for the method and the outlier rule).
///
/// # Errors
/// [`MotionError::TooFewPoints`] for fewer than [`MIN_POINTS`] points, or when leaving out the
/// outliers would leave fewer; [`MotionError::DegeneratePoints`] when the points (or those left
/// after leaving out the outliers) are collinear in either frame, or a coordinate is not finite.
pub fn fit_base(points: &[PointPair]) -> Result<BaseCalibration, MotionError> {
    if let Some(i) = points.iter().position(|p| {
        !p.a.coords
            .iter()
            .chain(p.b.coords.iter())
            .all(|v| v.is_finite())
    }) {
        return Err(MotionError::NonFinitePoint { index: i });
    }
    let all: Vec<usize> = (0..points.len()).collect();
    check_usable(points, &all, "")?;

    let mut chosen = settle(points, Vec::new())?;
    let primary_rms = chosen.inlier_rms();
    if primary_rms > RESIDUAL_FLOOR {
        let start = robust_start(points);
        if !start.is_empty()
            && check_usable(points, &complement(points.len(), &start), "").is_ok()
            && let Ok(rescue) = settle(points, start)
            && RESCUE_FACTOR * rescue.inlier_rms() < primary_rms
        {
            tracing::debug!(
                primary = ?chosen.flagged,
                rescue = ?rescue.flagged,
                "calibration: least-squares start masked a blunder; taking the robust start"
            );
            chosen = rescue;
        }
    }
    let Settled {
        flagged,
        pose,
        residuals,
    } = chosen;
    let rms = (residuals.iter().map(|r| r * r).sum::<f64>() / residuals.len() as f64).sqrt();
    Ok(BaseCalibration {
        pose,
        residuals,
        rms,
        outliers: flagged,
    })
}

/// A fit where the outlier rule has (normally) settled.
struct Settled {
    flagged: Vec<usize>,
    pose: Isometry3<f64>,
    residuals: Vec<f64>,
}

impl Settled {
    /// RMS residual of the points used in the fit.
    fn inlier_rms(&self) -> f64 {
        let (mut sum, mut n) = (0.0, 0usize);
        for (i, r) in self.residuals.iter().enumerate() {
            if self.flagged.binary_search(&i).is_err() {
                sum += r * r;
                n += 1;
            }
        }
        (sum / n.max(1) as f64).sqrt()
    }
}

/// Iterates the outlier rule from the flagged set `flagged` (ascending) to a fixed point.
fn settle(points: &[PointPair], mut flagged: Vec<usize>) -> Result<Settled, MotionError> {
    let mut pose = kabsch(points, &complement(points.len(), &flagged))?;
    let mut residuals = residuals_of(points, &pose);
    for round in 0..MAX_ITERATIONS {
        let (next, threshold) = outliers_of(&residuals);
        if next == flagged {
            tracing::debug!(round, outliers = ?flagged, threshold, "calibration outlier rule settled");
            return Ok(Settled {
                flagged,
                pose,
                residuals,
            });
        }
        let inliers = complement(points.len(), &next);
        check_usable(
            points,
            &inliers,
            &format!("after leaving out the outliers {next:?} (residual > {threshold:.3e} m), "),
        )?;
        flagged = next;
        pose = kabsch(points, &inliers)?;
        residuals = residuals_of(points, &pose);
    }
    tracing::warn!(
        outliers = ?flagged,
        "calibration outlier rule did not settle in {MAX_ITERATIONS} rounds; keeping the last fit"
    );
    Ok(Settled {
        flagged,
        pose,
        residuals,
    })
}

/// Reads a points CSV: a header line (six names, e.g. `ax,ay,az,bx,by,bz`), then one row
/// `ax,ay,az,bx,by,bz` (m) per point. Blank lines are skipped; whitespace around values is
/// allowed.
///
/// # Errors
/// [`MotionError::Io`] when the file cannot be read; [`MotionError::PointsFile`] naming the
/// 1-based line for a missing header, a row without exactly six values, or a value that is not
/// a finite number.
pub fn read_points_csv(path: &Path) -> Result<Vec<PointPair>, MotionError> {
    let text = std::fs::read_to_string(path).map_err(|source| MotionError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_points_csv(&text, path)
}

const COLUMNS: [&str; 6] = ["ax", "ay", "az", "bx", "by", "bz"];

fn parse_points_csv(text: &str, path: &Path) -> Result<Vec<PointPair>, MotionError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let bad = |line: usize, detail: String| MotionError::PointsFile {
        path: path.to_path_buf(),
        line,
        detail,
    };
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty());
    let Some((header_line, header)) = lines.next() else {
        return Err(bad(
            1,
            format!("empty file: expected the header {}", COLUMNS.join(",")),
        ));
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    if names.len() != COLUMNS.len() {
        return Err(bad(
            header_line,
            format!(
                "the header has {} columns, expected {} ({})",
                names.len(),
                COLUMNS.len(),
                COLUMNS.join(",")
            ),
        ));
    }
    if names.iter().all(|n| n.parse::<f64>().is_ok()) {
        return Err(bad(
            header_line,
            format!(
                "expected the header {}, found a row of numbers",
                COLUMNS.join(",")
            ),
        ));
    }
    let mut points = Vec::new();
    for (line, row) in lines {
        let fields: Vec<&str> = row.split(',').map(str::trim).collect();
        if fields.len() != COLUMNS.len() {
            return Err(bad(
                line,
                format!(
                    "expected {} comma-separated values {}, found {}",
                    COLUMNS.len(),
                    COLUMNS.join(","),
                    fields.len()
                ),
            ));
        }
        let mut v = [0.0; 6];
        for (k, (field, slot)) in fields.iter().zip(&mut v).enumerate() {
            let x: f64 = field.parse().map_err(|_| {
                bad(
                    line,
                    format!(
                        "column {} ({}): `{field}` is not a number",
                        k + 1,
                        COLUMNS[k]
                    ),
                )
            })?;
            if !x.is_finite() {
                return Err(bad(
                    line,
                    format!(
                        "column {} ({}): `{field}` is not a finite number",
                        k + 1,
                        COLUMNS[k]
                    ),
                ));
            }
            *slot = x;
        }
        points.push(PointPair::new(
            Point3::new(v[0], v[1], v[2]),
            Point3::new(v[3], v[4], v[5]),
        ));
    }
    Ok(points)
}

/// Indices `0..n` not in the ascending list `flagged`.
fn complement(n: usize, flagged: &[usize]) -> Vec<usize> {
    (0..n)
        .filter(|i| flagged.binary_search(i).is_err())
        .collect()
}

/// Errors unless the points `idx` are at least three and not collinear in either frame.
/// `context` prefixes the detail of a degeneracy.
fn check_usable(points: &[PointPair], idx: &[usize], context: &str) -> Result<(), MotionError> {
    if idx.len() < MIN_POINTS {
        return Err(MotionError::TooFewPoints {
            got: idx.len(),
            needed: MIN_POINTS,
        });
    }
    for (frame, side) in [("A", Side::A), ("B", Side::B)] {
        let (along, across) = line_spread(points, idx, side);
        if across <= (COLLINEAR_RATIO * along).max(COLLINEAR_FLOOR) {
            return Err(MotionError::DegeneratePoints {
                detail: format!(
                    "{context}in arm {frame}'s frame the points are {across:.3e} m (RMS) from \
                     their best-fit line and spread {along:.3e} m (RMS) along it; at least one \
                     point must lie well off the line of the others"
                ),
            });
        }
    }
    Ok(())
}

#[derive(Clone, Copy)]
enum Side {
    A,
    B,
}

fn coords(p: &PointPair, side: Side) -> Vector3<f64> {
    match side {
        Side::A => p.a.coords,
        Side::B => p.b.coords,
    }
}

/// RMS spread of the points `idx` along their principal axis, and their RMS distance from that
/// axis (the best-fit line), in one frame.
fn line_spread(points: &[PointPair], idx: &[usize], side: Side) -> (f64, f64) {
    let n = idx.len() as f64;
    let c = idx
        .iter()
        .map(|&i| coords(&points[i], side))
        .sum::<Vector3<f64>>()
        / n;
    let mut scatter = Matrix3::zeros();
    for &i in idx {
        let d = coords(&points[i], side) - c;
        scatter += d * d.transpose();
    }
    let eig = SymmetricEigen::new(scatter);
    let axis = eig.eigenvalues.imax();
    let e = eig.eigenvectors.column(axis).into_owned();
    let (mut along2, mut across2) = (0.0, 0.0);
    for &i in idx {
        let d = coords(&points[i], side) - c;
        let s = d.dot(&e);
        along2 += s * s;
        across2 += (d - e * s).norm_squared();
    }
    ((along2 / n).sqrt(), (across2 / n).sqrt())
}

/// Least-squares rigid motion `a ≈ M·b` over the points `idx` (Kabsch with the determinant fix).
fn kabsch(points: &[PointPair], idx: &[usize]) -> Result<Isometry3<f64>, MotionError> {
    let n = idx.len() as f64;
    let ca = idx
        .iter()
        .map(|&i| points[i].a.coords)
        .sum::<Vector3<f64>>()
        / n;
    let cb = idx
        .iter()
        .map(|&i| points[i].b.coords)
        .sum::<Vector3<f64>>()
        / n;
    let mut s = Matrix3::zeros();
    for &i in idx {
        s += (points[i].a.coords - ca) * (points[i].b.coords - cb).transpose();
    }
    // Singular values come sorted in descending order, so the last column belongs to the least.
    let svd = s.svd(true, true);
    let (Some(mut u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(MotionError::DegeneratePoints {
            detail: "the rotation fit found no singular value decomposition".into(),
        });
    };
    if (u * v_t).determinant() < 0.0 {
        // The best orthogonal matrix is a reflection: the best rotation flips the least axis.
        u.column_mut(2).neg_mut();
    }
    let mut rotation =
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(u * v_t));
    // The iterative SVD stops around 1e-12 relative; polish with Newton steps on the objective
    // tr(Rᵀ·S) over R·exp([ω]×): its gradient is -g and its Hessian -(tr K·I - sym K), K = Rᵀ·S.
    for _ in 0..2 {
        let k = rotation.to_rotation_matrix().into_inner().transpose() * s;
        let g = Vector3::new(
            k[(1, 2)] - k[(2, 1)],
            k[(2, 0)] - k[(0, 2)],
            k[(0, 1)] - k[(1, 0)],
        );
        let h = Matrix3::identity() * k.trace() - (k + k.transpose()) * 0.5;
        match h.try_inverse().map(|h_inv| -(h_inv * g)) {
            Some(omega) if omega.iter().all(|w| w.is_finite()) && omega.norm() < 1e-3 => {
                rotation *= UnitQuaternion::new(omega);
            }
            _ => break,
        }
    }
    let translation = ca - rotation * cb;
    Ok(Isometry3::from_parts(
        Translation3::from(translation),
        rotation,
    ))
}

fn residuals_of(points: &[PointPair], pose: &Isometry3<f64>) -> Vec<f64> {
    points.iter().map(|p| (p.a - pose * p.b).norm()).collect()
}

fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => 0.0,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// The outlier rule: ascending indices of the residuals above the threshold, and the threshold.
fn outliers_of(residuals: &[f64]) -> (Vec<usize>, f64) {
    let threshold = (OUTLIER_FACTOR * median(residuals)).max(RESIDUAL_FLOOR);
    let flagged = residuals
        .iter()
        .enumerate()
        .filter(|(_, r)| **r > threshold)
        .map(|(i, _)| i)
        .collect();
    (flagged, threshold)
}

/// The outliers of the triple fit with the least median residual, or none if no triple fits.
///
/// Only well-spread triples count: thin ones fit any near-collinear subset of noisy points
/// closely (the rotation about that line is free) and would call the rest outliers.
fn robust_start(points: &[PointPair]) -> Vec<usize> {
    let all: Vec<usize> = (0..points.len()).collect();
    let (_, full_across) = line_spread(points, &all, Side::B);
    let mut candidates: Vec<(f64, [usize; 3])> = triples(points.len())
        .into_iter()
        .filter_map(|t| {
            let [i, j, k] = t;
            let (ha, la) = triangle_height(&points[i].a, &points[j].a, &points[k].a);
            let (hb, lb) = triangle_height(&points[i].b, &points[j].b, &points[k].b);
            let thin = |h: f64, l: f64| h <= (COLLINEAR_RATIO * l).max(COLLINEAR_FLOOR);
            (!thin(ha, la) && !thin(hb, lb)).then_some((hb, t))
        })
        .collect();
    let tallest = candidates.iter().map(|(h, _)| *h).fold(0.0, f64::max);
    let min_height = TRIPLE_SPREAD * full_across.min(tallest);
    candidates.retain(|(h, _)| *h >= min_height);
    let mut best: Option<(f64, Vec<f64>)> = None;
    for (_, triple) in candidates {
        let Ok(pose) = kabsch(points, &triple) else {
            continue;
        };
        let res = residuals_of(points, &pose);
        let m = median(&res);
        if best.as_ref().is_none_or(|(bm, _)| m < *bm) {
            best = Some((m, res));
        }
    }
    best.map(|(_, res)| outliers_of(&res).0).unwrap_or_default()
}

/// The least height of a triangle and its longest side.
fn triangle_height(p: &Point3<f64>, q: &Point3<f64>, r: &Point3<f64>) -> (f64, f64) {
    let longest = (q - p).norm().max((r - q).norm()).max((p - r).norm());
    let twice_area = (q - p).cross(&(r - p)).norm();
    if longest > 0.0 {
        (twice_area / longest, longest)
    } else {
        (0.0, 0.0)
    }
}

/// Every triple of `0..n` when there are at most [`MAX_TRIPLES`], else that many drawn with a
/// fixed seed.
fn triples(n: usize) -> Vec<[usize; 3]> {
    let count = n
        .checked_mul(n.saturating_sub(1))
        .and_then(|x| x.checked_mul(n.saturating_sub(2)))
        .map(|x| x / 6);
    if count.is_some_and(|c| c <= MAX_TRIPLES) {
        let mut all = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                for k in j + 1..n {
                    all.push([i, j, k]);
                }
            }
        }
        return all;
    }
    // A seeded generator: the same points always give the same triples.
    let mut rng = ChaCha8Rng::seed_from_u64(0x9e37_79b9_7f4a_7c15_u64 ^ n as u64);
    let mut next = move || rng.random_range(0..n);
    let mut out = Vec::with_capacity(MAX_TRIPLES);
    while out.len() < MAX_TRIPLES {
        let (i, j, k) = (next(), next(), next());
        if i != j && j != k && i != k {
            out.push([i, j, k]);
        }
    }
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod tests {
    use super::*;

    fn normal(rng: &mut ChaCha8Rng) -> f64 {
        // Box–Muller.
        let u1: f64 = 1.0 - rng.random::<f64>();
        let u2: f64 = rng.random::<f64>();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    fn gauss3(rng: &mut ChaCha8Rng, sigma: f64) -> Vector3<f64> {
        Vector3::new(normal(rng), normal(rng), normal(rng)) * sigma
    }

    fn random_pose(rng: &mut ChaCha8Rng) -> Isometry3<f64> {
        let q = nalgebra::Quaternion::new(normal(rng), normal(rng), normal(rng), normal(rng));
        let t = Vector3::new(
            rng.random_range(-2.0..2.0),
            rng.random_range(-2.0..2.0),
            rng.random_range(-0.5..0.5),
        );
        Isometry3::from_parts(Translation3::from(t), UnitQuaternion::from_quaternion(q))
    }

    /// `n` points in a 1 m cube in front of B (in B's frame), mapped to A's frame by `pose`.
    fn synthetic(
        rng: &mut ChaCha8Rng,
        pose: &Isometry3<f64>,
        n: usize,
        sigma: f64,
    ) -> Vec<PointPair> {
        (0..n)
            .map(|_| {
                let b = Point3::new(
                    rng.random_range(0.3..1.3),
                    rng.random_range(-0.5..0.5),
                    rng.random_range(0.0..1.0),
                );
                let a = pose * b + gauss3(rng, sigma);
                PointPair::new(a, b)
            })
            .collect()
    }

    fn errors(fit: &Isometry3<f64>, truth: &Isometry3<f64>) -> (f64, f64) {
        let dt = (fit.translation.vector - truth.translation.vector).norm();
        let dr = fit.rotation.angle_to(&truth.rotation);
        (dt, dr)
    }

    fn det(p: &Isometry3<f64>) -> f64 {
        p.rotation.to_rotation_matrix().matrix().determinant()
    }

    #[test]
    fn exact_recovery_on_noise_free_points() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for trial in 0..200 {
            let truth = random_pose(&mut rng);
            let n = 3 + trial % 20;
            let points = synthetic(&mut rng, &truth, n, 0.0);
            let cal = fit_base(&points).unwrap();
            let (dt, dr) = errors(&cal.pose, &truth);
            assert!(
                dt < 1e-12 && dr < 1e-12,
                "trial {trial}, n = {n}: {dt:e} m, {dr:e} rad"
            );
            assert!(cal.outliers.is_empty(), "trial {trial}: {:?}", cal.outliers);
            assert!(cal.residuals.iter().all(|r| *r < 1e-12));
            assert!(cal.rms < 1e-12);
            assert!((det(&cal.pose) - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn noisy_points_recover_pose_to_a_millimetre_and_a_tenth_of_a_degree() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let trials = 100;
        let (mut sum_t, mut sum_r, mut flagged) = (0.0, 0.0, 0);
        for trial in 0..trials {
            let truth = random_pose(&mut rng);
            let points = synthetic(&mut rng, &truth, 12, 0.5e-3);
            let cal = fit_base(&points).unwrap();
            let (dt, dr) = errors(&cal.pose, &truth);
            // B's base is ~1 m from the points, so rotation noise moves it most.
            assert!(dt < 1.5e-3, "trial {trial}: translation off by {dt:e} m");
            assert!(
                dr < 0.1_f64.to_radians(),
                "trial {trial}: rotation off by {dr:e} rad"
            );
            assert!(
                cal.rms > 0.3e-3 && cal.rms < 1.5e-3,
                "trial {trial}: rms {}",
                cal.rms
            );
            sum_t += dt;
            sum_r += dr;
            flagged += usize::from(!cal.outliers.is_empty());
        }
        let (mean_t, mean_r) = (sum_t / trials as f64, sum_r / trials as f64);
        assert!(
            mean_t < 0.7e-3 && mean_r < 0.05_f64.to_radians(),
            "{mean_t:e} m, {mean_r:e} rad"
        );
        // Gaussian noise alone rarely puts a point past 3× the median.
        assert!(
            flagged <= 3,
            "{flagged} of {trials} noise-only sets had an outlier"
        );
    }

    #[test]
    fn blunders_are_flagged_and_left_out() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for trial in 0..100 {
            let truth = random_pose(&mut rng);
            let sigma = if trial % 4 == 0 { 0.0 } else { 0.5e-3 };
            let clean = synthetic(&mut rng, &truth, 12, sigma);
            let mut points = clean.clone();
            let mut blunders: Vec<usize> = vec![rng.random_range(0..12)];
            if trial % 2 == 1 {
                let second = (blunders[0] + rng.random_range(1..12)) % 12;
                blunders.push(second);
            }
            blunders.sort_unstable();
            for &k in &blunders {
                points[k].a += gauss3(&mut rng, 1.0).normalize() * 0.05;
            }
            let cal = fit_base(&points).unwrap();
            assert_eq!(
                cal.outliers, blunders,
                "trial {trial}: residuals {:?}",
                cal.residuals
            );
            // The answer is the least-squares fit of the other points ...
            let reference = kabsch(&clean, &complement(12, &blunders)).unwrap();
            let (dt, dr) = errors(&cal.pose, &reference);
            assert!(
                dt < 1e-12 && dr < 1e-12,
                "trial {trial}: {dt:e} m, {dr:e} rad from the clean fit"
            );
            // ... so it is as close to the truth as noise allows.
            let (dt, dr) = errors(&cal.pose, &truth);
            let (tol_t, tol_r) = if sigma == 0.0 {
                (1e-12, 1e-12)
            } else {
                // Ten or eleven points left: a little looser than with twelve.
                (2.5e-3, 0.15_f64.to_radians())
            };
            assert!(
                dt < tol_t && dr < tol_r,
                "trial {trial}: {dt:e} m, {dr:e} rad from the truth"
            );
            for &k in &blunders {
                assert!(
                    cal.residuals[k] > 0.04,
                    "trial {trial}: {:?}",
                    cal.residuals
                );
            }
        }
    }

    #[test]
    fn a_large_blunder_among_few_points_is_still_found() {
        // A plain least-squares start spreads a 1 m blunder over all five points.
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for trial in 0..50 {
            let truth = random_pose(&mut rng);
            let mut points = synthetic(&mut rng, &truth, 5, 0.0);
            let k = trial % 5;
            points[k].a += gauss3(&mut rng, 1.0).normalize();
            let cal = fit_base(&points).unwrap();
            assert_eq!(cal.outliers, vec![k], "trial {trial}: {:?}", cal.residuals);
            let (dt, dr) = errors(&cal.pose, &truth);
            assert!(
                dt < 1e-12 && dr < 1e-12,
                "trial {trial}: {dt:e} m, {dr:e} rad"
            );
        }
    }

    #[test]
    fn outliers_are_exactly_the_points_over_the_threshold() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for trial in 0..50 {
            let truth = random_pose(&mut rng);
            let mut points = synthetic(&mut rng, &truth, 4 + trial % 15, 1e-3);
            points[0].a.x += 0.03;
            let cal = fit_base(&points).unwrap();
            let (expected, _) = outliers_of(&cal.residuals);
            assert_eq!(cal.outliers, expected, "trial {trial}");
            assert_eq!(cal.residuals, residuals_of(&points, &cal.pose));
            let rms =
                (cal.residuals.iter().map(|r| r * r).sum::<f64>() / points.len() as f64).sqrt();
            assert!((cal.rms - rms).abs() < 1e-15);
        }
    }

    #[test]
    fn three_points_are_never_flagged() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        for _ in 0..50 {
            let truth = random_pose(&mut rng);
            let mut points = synthetic(&mut rng, &truth, 3, 1e-3);
            points[1].a.y += 0.05;
            assert!(fit_base(&points).unwrap().outliers.is_empty());
        }
    }

    #[test]
    fn never_a_reflection() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mirror = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        for trial in 0..100 {
            let truth = random_pose(&mut rng);
            // Mirrored data: the best orthogonal fit is exactly a reflection.
            let mirrored: Vec<PointPair> = synthetic(&mut rng, &truth, 8, 0.0)
                .into_iter()
                .map(|p| PointPair::new(Point3::from(truth.rotation * (mirror * p.b.coords)), p.b))
                .collect();
            let cal = fit_base(&mirrored).unwrap();
            assert!((det(&cal.pose) - 1.0).abs() < 1e-12, "trial {trial}");
            // Coplanar noisy points: a reflection fits them as well as a rotation.
            let mut planar = synthetic(&mut rng, &truth, 10, 0.0);
            for p in &mut planar {
                p.b.z = 0.2;
                p.a = truth * p.b + gauss3(&mut rng, 1e-3);
            }
            let cal = fit_base(&planar).unwrap();
            assert!((det(&cal.pose) - 1.0).abs() < 1e-12, "trial {trial}");
            let (dt, dr) = errors(&cal.pose, &truth);
            assert!(
                dt < 5e-3 && dr < 0.5_f64.to_radians(),
                "trial {trial}: {dt:e} m, {dr:e} rad"
            );
            // Exact coplanar points are recovered exactly.
            for p in &mut planar {
                p.a = truth * p.b;
            }
            let (dt, dr) = errors(&fit_base(&planar).unwrap().pose, &truth);
            assert!(
                dt < 1e-12 && dr < 1e-12,
                "trial {trial}: {dt:e} m, {dr:e} rad"
            );
        }
    }

    #[test]
    fn too_few_points() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let truth = random_pose(&mut rng);
        for n in 0..3 {
            let points = synthetic(&mut rng, &truth, n, 0.0);
            match fit_base(&points) {
                Err(MotionError::TooFewPoints { got, needed: 3 }) => assert_eq!(got, n),
                other => panic!("{n} points: {other:?}"),
            }
        }
    }

    fn on_a_line(pose: &Isometry3<f64>, n: usize) -> Vec<PointPair> {
        (0..n)
            .map(|i| {
                let b = Point3::new(0.3, -0.2, 0.1) + Vector3::new(0.2, 0.1, -0.05) * i as f64;
                PointPair::new(pose * b, b)
            })
            .collect()
    }

    #[test]
    fn collinear_points_are_degenerate() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let truth = random_pose(&mut rng);
        let err = fit_base(&on_a_line(&truth, 6)).unwrap_err();
        assert!(
            matches!(err, MotionError::DegeneratePoints { .. }),
            "{err:?}"
        );
        assert!(err.to_string().contains("collinear"), "{err}");
        // One point touched three times.
        let p = PointPair::new(
            truth * Point3::new(1.0, 0.0, 0.5),
            Point3::new(1.0, 0.0, 0.5),
        );
        let err = fit_base(&[p, p, p]).unwrap_err();
        assert!(
            matches!(err, MotionError::DegeneratePoints { .. }),
            "{err:?}"
        );
        // Collinear in A's frame only (garbage data).
        let mut points = synthetic(&mut rng, &truth, 5, 0.0);
        for (i, p) in points.iter_mut().enumerate() {
            p.a = Point3::new(i as f64 * 0.1, 0.0, 0.0);
        }
        let err = fit_base(&points).unwrap_err();
        assert!(err.to_string().contains("arm A"), "{err}");
        // Not finite.
        let mut points = synthetic(&mut rng, &truth, 5, 0.0);
        points[2].b.y = f64::NAN;
        let err = fit_base(&points).unwrap_err();
        assert!(err.to_string().contains("point 2"), "{err}");
    }

    #[test]
    fn dropping_a_blunder_that_leaves_a_line_is_an_error() {
        let mut rng = ChaCha8Rng::seed_from_u64(10);
        let truth = random_pose(&mut rng);
        let mut points = on_a_line(&truth, 6);
        let b = Point3::new(0.5, 0.4, 0.6);
        // The only point off the line, and it is 5 cm off where it should be.
        points.push(PointPair::new(truth * b + Vector3::new(0.0, 0.0, 0.05), b));
        let err = fit_base(&points).unwrap_err();
        match &err {
            MotionError::DegeneratePoints { detail } => {
                assert!(
                    detail.contains("after leaving out the outliers [6]"),
                    "{detail}"
                )
            }
            other => panic!("{other:?}"),
        }
        // Without the blunder the same points fit exactly.
        points[6].a = truth * b;
        let (dt, dr) = errors(&fit_base(&points).unwrap().pose, &truth);
        assert!(dt < 1e-12 && dr < 1e-12);
    }

    #[test]
    fn many_points_use_sampled_triples() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let truth = random_pose(&mut rng);
        let mut points = synthetic(&mut rng, &truth, 60, 0.2e-3);
        for k in [3, 17, 40] {
            points[k].a.z -= 0.05;
        }
        let cal = fit_base(&points).unwrap();
        assert_eq!(cal.outliers, vec![3, 17, 40]);
        let (dt, dr) = errors(&cal.pose, &truth);
        assert!(
            dt < 1e-3 && dr < 0.1_f64.to_radians(),
            "{dt:e} m, {dr:e} rad"
        );
    }

    #[test]
    fn json_has_the_contract_keys_and_urdf_rpy() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let truth = random_pose(&mut rng);
        let mut points = synthetic(&mut rng, &truth, 8, 0.0);
        points[5].a.x += 0.05;
        let cal = fit_base(&points).unwrap();
        let json = cal.to_json();
        let obj = json.as_object().unwrap();
        let mut keys: Vec<&str> = obj.keys().map(String::as_str).collect();
        keys.sort_unstable();
        assert_eq!(
            keys,
            ["matrix", "outliers", "residuals", "rms", "rpy", "xyz"]
        );
        let m: Vec<Vec<f64>> = serde_json::from_value(json["matrix"].clone()).unwrap();
        assert_eq!(m[3], [0.0, 0.0, 0.0, 1.0]);
        let xyz: Vec<f64> = serde_json::from_value(json["xyz"].clone()).unwrap();
        for i in 0..3 {
            assert_eq!(m[i][3], xyz[i]);
        }
        let rpy: Vec<f64> = serde_json::from_value(json["rpy"].clone()).unwrap();
        let rz = Rotation3::from_axis_angle(&Vector3::z_axis(), rpy[2]);
        let ry = Rotation3::from_axis_angle(&Vector3::y_axis(), rpy[1]);
        let rx = Rotation3::from_axis_angle(&Vector3::x_axis(), rpy[0]);
        let r = (rz * ry * rx).into_inner();
        for i in 0..3 {
            for j in 0..3 {
                assert!((r[(i, j)] - m[i][j]).abs() < 1e-12, "{r} vs {m:?}");
            }
        }
        assert_eq!(json["outliers"], serde_json::json!([5]));
        assert_eq!(json["residuals"].as_array().unwrap().len(), 8);
        assert_eq!(json["rms"].as_f64(), Some(cal.rms));
        // One line when printed.
        assert!(!json.to_string().contains('\n'));
    }

    fn temp_csv(name: &str, text: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("armada-calibrate-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn csv_round_trip() {
        let path = temp_csv(
            "good.csv",
            "\u{feff}ax,ay,az,bx,by,bz\r\n1,2,3,4,5,6\r\n\r\n -0.5 , 1e-3,0,0.25,-7,8.5\r\n",
        );
        let points = read_points_csv(&path).unwrap();
        assert_eq!(
            points,
            [
                PointPair::new(Point3::new(1.0, 2.0, 3.0), Point3::new(4.0, 5.0, 6.0)),
                PointPair::new(Point3::new(-0.5, 1e-3, 0.0), Point3::new(0.25, -7.0, 8.5)),
            ]
        );
        assert!(
            read_points_csv(&temp_csv("header.csv", "ax,ay,az,bx,by,bz\n"))
                .unwrap()
                .is_empty()
        );
    }

    #[test]
    fn csv_errors_name_the_file_and_line() {
        let cases = [
            (
                "count.csv",
                "ax,ay,az,bx,by,bz\n1,2,3,4,5,6\n\n1,2,3,4,5\n",
                4,
                "found 5",
            ),
            (
                "word.csv",
                "ax,ay,az,bx,by,bz\n1,2,3,4,5,6\n1,2,x,4,5,6\n",
                3,
                "column 3 (az): `x`",
            ),
            (
                "inf.csv",
                "ax,ay,az,bx,by,bz\n1,2,3,4,5,inf\n",
                2,
                "not a finite",
            ),
            (
                "nan.csv",
                "ax,ay,az,bx,by,bz\nNaN,2,3,4,5,6\n",
                2,
                "not a finite",
            ),
            ("noheader.csv", "1,2,3,4,5,6\n1,2,3,4,5,6\n", 1, "header"),
            ("narrow.csv", "x,y,z\n1,2,3\n", 1, "header has 3 columns"),
            ("empty.csv", "", 1, "empty"),
        ];
        for (name, text, line, needle) in cases {
            let path = temp_csv(name, text);
            let err = read_points_csv(&path).unwrap_err();
            match &err {
                MotionError::PointsFile {
                    path: p,
                    line: l,
                    detail,
                } => {
                    assert_eq!((p, *l), (&path, line), "{name}: {err}");
                    assert!(detail.contains(needle), "{name}: {detail}");
                }
                other => panic!("{name}: {other:?}"),
            }
            assert!(
                err.to_string()
                    .starts_with(&format!("{}:{line}: ", path.display())),
                "{err}"
            );
        }
        let missing = std::env::temp_dir().join("armada-calibrate-no-such-file.csv");
        assert!(matches!(
            read_points_csv(&missing),
            Err(MotionError::Io { .. })
        ));
    }
}
