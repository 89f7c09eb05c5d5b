//! A recorded relative path (`coupling = { kind = "csv", file = "…" }`): the slave TCP's pose
//! in the leader's TCP frame at given times, interpolated linearly in position and by slerp in
//! orientation.
//!
//! The file has the columns `t,x,y,z,qw,qx,qy,qz` (t in s from the start of the coordinated
//! phase, strictly increasing and not negative; position in m; a unit quaternion w, x, y, z).
//! An optional first line is that header; empty lines and lines starting with `#` are skipped.
//! A quaternion within 1e-3 of unit norm is normalised; one further off is an error.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

use crate::MotionError;

/// The header line of a recorded path (optional in the file).
pub const RECORDED_HEADER: &str = "t,x,y,z,qw,qx,qy,qz";

/// The column names, in order.
const COLUMNS: [&str; 8] = ["t", "x", "y", "z", "qw", "qx", "qy", "qz"];

/// A quaternion whose norm is this close to 1 is normalised; further off is an error.
const UNIT_TOLERANCE: f64 = 1e-3;

/// A recorded relative path, read from a CSV file.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedPath {
    file: PathBuf,
    times: Vec<f64>,
    poses: Vec<Isometry3<f64>>,
}

impl RecordedPath {
    /// Reads the file at `path`.
    pub fn load(path: &Path) -> Result<RecordedPath, MotionError> {
        let text = std::fs::read_to_string(path).map_err(|source| MotionError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        RecordedPath::parse(&text, path)
    }

    /// Parses CSV text as if read from `path` (which errors name, with the 1-based line).
    pub fn parse(text: &str, path: &Path) -> Result<RecordedPath, MotionError> {
        let bad = |line: usize, detail: String| MotionError::PathFile {
            path: path.to_path_buf(),
            line,
            detail,
        };
        let mut times: Vec<f64> = Vec::new();
        let mut poses = Vec::new();
        let mut seen_row = false;
        for (k, raw) in text.lines().enumerate() {
            let line = k + 1;
            let l = raw.trim();
            if l.is_empty() || l.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = l.split(',').map(str::trim).collect();
            if !seen_row && fields == COLUMNS {
                seen_row = true;
                continue;
            }
            seen_row = true;
            if fields.len() != COLUMNS.len() {
                return Err(bad(
                    line,
                    format!(
                        "{} columns, expected {} ({RECORDED_HEADER})",
                        fields.len(),
                        COLUMNS.len()
                    ),
                ));
            }
            let mut v = [0.0f64; 8];
            for (c, (field, name)) in fields.iter().zip(COLUMNS).enumerate() {
                v[c] = match field.parse::<f64>() {
                    Ok(x) if x.is_finite() => x,
                    _ => {
                        return Err(bad(
                            line,
                            format!("`{name}`: `{field}` is not a finite number"),
                        ));
                    }
                };
            }
            let t = v[0];
            if let Some(prev) = times.last() {
                if t <= *prev {
                    return Err(bad(
                        line,
                        format!("`t`: {t} s is not after the previous row's {prev} s"),
                    ));
                }
            } else if t < 0.0 {
                return Err(bad(line, format!("`t`: {t} s is before the phase start")));
            }
            let q = Quaternion::new(v[4], v[5], v[6], v[7]);
            let n = q.norm();
            if (n - 1.0).abs() > UNIT_TOLERANCE {
                return Err(bad(
                    line,
                    format!("`qw,qx,qy,qz`: the quaternion has norm {n}, expected 1"),
                ));
            }
            times.push(t);
            poses.push(Isometry3::from_parts(
                Translation3::new(v[1], v[2], v[3]),
                UnitQuaternion::from_quaternion(q),
            ));
        }
        if times.len() < 2 {
            return Err(bad(
                text.lines().count().max(1),
                format!("needs at least two rows, has {}", times.len()),
            ));
        }
        Ok(RecordedPath {
            file: path.to_path_buf(),
            times,
            poses,
        })
    }

    /// The file it was read from.
    pub fn file(&self) -> &Path {
        &self.file
    }

    /// The time of the last row, s.
    pub fn duration(&self) -> f64 {
        self.times.last().copied().unwrap_or(0.0)
    }

    /// The rows as (t, pose).
    pub fn rows(&self) -> impl Iterator<Item = (f64, &Isometry3<f64>)> {
        self.times.iter().copied().zip(&self.poses)
    }

    /// The pose at `t` s from the phase start: the first row's before it, the last row's after
    /// the end, interpolated between the rows around it otherwise.
    pub fn at(&self, t: f64) -> Isometry3<f64> {
        let (Some(first), Some(last)) = (self.poses.first(), self.poses.last()) else {
            return Isometry3::identity();
        };
        let Some(&t0) = self.times.first() else {
            return *first;
        };
        if t.is_nan() || t <= t0 {
            return *first;
        }
        if t >= self.duration() {
            return *last;
        }
        let i = self
            .times
            .partition_point(|x| *x <= t)
            .clamp(1, self.times.len() - 1);
        let (ta, tb) = (self.times[i - 1], self.times[i]);
        let f = (t - ta) / (tb - ta);
        interpolate(&self.poses[i - 1], &self.poses[i], f)
    }
}

/// Position linear, orientation by slerp the short way, at fraction `f` from `a` to `b`.
fn interpolate(a: &Isometry3<f64>, b: &Isometry3<f64>, f: f64) -> Isometry3<f64> {
    let p: Vector3<f64> = a.translation.vector + (b.translation.vector - a.translation.vector) * f;
    let turn = (a.rotation.inverse() * b.rotation).scaled_axis();
    Isometry3::from_parts(
        Translation3::from(p),
        a.rotation * UnitQuaternion::from_scaled_axis(turn * f),
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<RecordedPath, MotionError> {
        RecordedPath::parse(text, Path::new("seam.csv"))
    }

    fn line_of(e: MotionError) -> (usize, String) {
        match e {
            MotionError::PathFile { line, detail, .. } => (line, detail),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn rows_are_interpolated_and_held_at_the_ends() {
        let p = parse(
            "t,x,y,z,qw,qx,qy,qz\n# a comment\n0.5,0,0,0,1,0,0,0\n1.5,0.1,0,0,0.7071067811865476,0,0,0.7071067811865476\n",
        )
        .unwrap();
        assert_eq!(p.duration(), 1.5);
        let mid = p.at(1.0);
        assert!((mid.translation.x - 0.05).abs() < 1e-15);
        assert!((mid.rotation.angle() - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        assert_eq!(p.at(0.0), p.at(0.5));
        assert_eq!(p.at(9.0).translation.x, 0.1);
    }

    #[test]
    fn bad_lines_are_named() {
        let (line, d) = line_of(parse("0,0,0,0,1,0,0,0\n1,0,0,x,1,0,0,0\n").unwrap_err());
        assert_eq!(line, 2);
        assert!(d.contains("`z`"), "{d}");
        let (line, d) = line_of(parse("0,0,0,0,1,0,0,0\n\n1,0,0,0,1,0,0\n").unwrap_err());
        assert_eq!(line, 3);
        assert!(d.contains("7 columns"), "{d}");
        let (line, d) = line_of(parse("0,0,0,0,1,0,0,0\n0,0,0,0,1,0,0,0\n").unwrap_err());
        assert_eq!(line, 2);
        assert!(d.contains("not after"), "{d}");
        let (line, d) = line_of(parse("0,0,0,0,1,0,0,0\n1,0,0,0,0.5,0,0,0\n").unwrap_err());
        assert_eq!(line, 2);
        assert!(d.contains("norm 0.5"), "{d}");
        let (line, _) = line_of(parse("0,0,0,0,1,0,0,0\n1,0,0,0,0,0,0,0\n").unwrap_err());
        assert_eq!(line, 2);
        let (line, _) = line_of(parse("-1,0,0,0,1,0,0,0\n1,0,0,0,1,0,0,0\n").unwrap_err());
        assert_eq!(line, 1);
        let (_, d) = line_of(parse("t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n").unwrap_err());
        assert!(d.contains("two rows"), "{d}");
    }

    #[test]
    fn a_nearly_unit_quaternion_is_normalised() {
        let p = parse("0,0,0,0,1.0004,0,0,0\n1,0,0,0,1,0,0,0\n").unwrap();
        assert!((p.at(0.0).rotation.quaternion().norm() - 1.0).abs() < 1e-15);
    }
}
