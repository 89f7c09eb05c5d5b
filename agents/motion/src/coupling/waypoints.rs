//! A programmed relative path: straight segments between waypoints in the leader's TCP frame,
//! timed at a speed relative to the leader's TCP (`coupling = { kind = "path" }`).
//!
//! Geometry. Position is linear along each segment and orientation follows it by slerp, at the
//! same fraction of the segment. A segment that only turns the tool (no translation) is swept
//! by angle. With `blend > 0` the corner between two translating segments is rounded by a
//! circular arc tangent to both, starting `a = min(blend, L₁/2, L₂/2)` before the corner and
//! ending `a` after it, so the whole arc lies within `blend` of the waypoint; along the arc the
//! orientation runs over the polyline's own orientation path from `a` before the corner to `a`
//! after it (through the waypoint's orientation at the arc's middle). Straight-through corners
//! need no arc; a reversal (or `blend = 0`) stops at the corner.
//!
//! Time. The path splits into *runs*: stretches traversed without stopping (translating
//! segments joined by rounded or straight-through corners), and each turn-only segment. Every
//! run is timed by one trapezoidal speed profile over its length: the acceleration `accel` up to
//! `speed` (or less, if the run is too short to reach it), constant, then back to rest. Turn-only
//! runs use `angular_speed`, ramped in the same time as the linear speed (`accel · angular_speed
//! / speed`).
//!
//! Evaluating the path at a time does no allocation (binary searches over precomputed pieces).

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// Below this a segment does not translate, m.
const SAME_POSITION: f64 = 1e-9;
/// Below this a segment does not rotate (and a corner does not turn), rad.
const SAME_ANGLE: f64 = 1e-9;
/// A corner turning by more than π minus this reverses: it is not rounded, the path stops there.
const REVERSAL: f64 = 1e-6;

/// The configuration of a waypoint path, as the cell gives it.
#[derive(Debug, Clone, PartialEq)]
pub struct PathSpec {
    /// Waypoints: the slave TCP's poses in the leader's TCP frame, in order.
    pub points: Vec<Isometry3<f64>>,
    /// Speed relative to the leader's TCP, m/s.
    pub speed: f64,
    /// Speed of turn-only segments, rad/s (required when there is one).
    pub angular_speed: Option<f64>,
    /// Tangential acceleration of the start and stop ramps, m/s².
    pub accel: f64,
    /// Corner rounding: the arc stays within this distance of the waypoint, m (0: stop there).
    pub blend: f64,
}

/// Why a [`PathSpec`] cannot be timed: the field (relative to the coupling table, e.g.
/// `points[2]` or `angular_speed`) and what is wrong with it.
#[derive(Debug, Clone, PartialEq)]
pub struct PathProblem {
    /// The key inside the coupling table.
    pub field: String,
    /// What is wrong.
    pub detail: String,
}

/// One segment between two consecutive waypoints.
#[derive(Debug, Clone, PartialEq)]
struct Segment {
    /// Start pose.
    from: Isometry3<f64>,
    /// End position.
    to: Vector3<f64>,
    /// Translation length, m.
    length: f64,
    /// The turn from the start orientation to the end one, in the start frame (axis × angle).
    turn: Vector3<f64>,
}

impl Segment {
    /// The orientation at fraction `f ∈ [0, 1]` of the segment.
    fn rotation(&self, f: f64) -> UnitQuaternion<f64> {
        self.from.rotation * UnitQuaternion::from_scaled_axis(self.turn * f)
    }

    /// The direction of travel (unit; zero for a turn-only segment).
    fn direction(&self) -> Vector3<f64> {
        if self.length > SAME_POSITION {
            (self.to - self.from.translation.vector) / self.length
        } else {
            Vector3::zeros()
        }
    }
}

/// The position part of one piece, as a function of the length travelled on it.
#[derive(Debug, Clone, PartialEq)]
enum Shape {
    /// From `from` to `to` (straight).
    Line {
        /// Start position.
        from: Vector3<f64>,
        /// End position.
        to: Vector3<f64>,
    },
    /// `center + radius · (cos φ · e1 + sin φ · e2)` with `φ = s / radius`.
    Arc {
        /// Centre of the arc.
        center: Vector3<f64>,
        /// Unit vector from the centre to the arc's start.
        e1: Vector3<f64>,
        /// Unit vector along the motion at the arc's start.
        e2: Vector3<f64>,
        /// Radius, m.
        radius: f64,
    },
    /// The position stays here (a turn-only segment).
    Still(Vector3<f64>),
}

/// The orientation part of one piece.
#[derive(Debug, Clone, PartialEq)]
enum Turning {
    /// Along segment `segment` from fraction `f0` to `f1` of it.
    Along {
        /// Index of the segment.
        segment: usize,
        /// Fraction at the piece's start.
        f0: f64,
        /// Fraction at the piece's end.
        f1: f64,
    },
    /// Around the corner at the end of `segment`: from `a` before it to `a` after it, on the
    /// polyline's orientation path.
    Corner {
        /// Index of the segment before the corner.
        segment: usize,
        /// Distance of the arc's ends from the corner, m.
        a: f64,
    },
}

/// One geometric piece of the path.
#[derive(Debug, Clone, PartialEq)]
struct Piece {
    /// Where the position goes.
    shape: Shape,
    /// How the orientation turns.
    turning: Turning,
    /// Its length (m; rad for a turn-only piece).
    length: f64,
    /// Length travelled in its run before it.
    start: f64,
}

/// A trapezoidal speed profile over a length: accelerate, cruise, decelerate.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Profile {
    /// Length covered, m (or rad).
    length: f64,
    /// Peak speed.
    peak: f64,
    /// Acceleration.
    accel: f64,
    /// Duration of each ramp, s.
    ramp: f64,
    /// Whole duration, s.
    duration: f64,
}

impl Profile {
    fn new(length: f64, speed: f64, accel: f64) -> Profile {
        if length <= 0.0 {
            return Profile {
                length: 0.0,
                peak: 0.0,
                accel,
                ramp: 0.0,
                duration: 0.0,
            };
        }
        if length * accel >= speed * speed {
            let ramp = speed / accel;
            Profile {
                length,
                peak: speed,
                accel,
                ramp,
                duration: length / speed + ramp,
            }
        } else {
            // Too short to reach the speed: a triangle.
            let peak = (length * accel).sqrt();
            let ramp = peak / accel;
            Profile {
                length,
                peak,
                accel,
                ramp,
                duration: 2.0 * ramp,
            }
        }
    }

    /// Length travelled after `tau` s.
    fn at(&self, tau: f64) -> f64 {
        if tau <= 0.0 {
            0.0
        } else if tau >= self.duration {
            self.length
        } else if tau < self.ramp {
            0.5 * self.accel * tau * tau
        } else if tau <= self.duration - self.ramp {
            0.5 * self.accel * self.ramp * self.ramp + self.peak * (tau - self.ramp)
        } else {
            let left = self.duration - tau;
            self.length - 0.5 * self.accel * left * left
        }
    }
}

/// A stretch traversed without stopping.
#[derive(Debug, Clone, PartialEq)]
struct Run {
    /// Its pieces: `pieces[first..end]` of the path.
    first: usize,
    /// One past its last piece.
    end: usize,
    /// Its time law.
    profile: Profile,
    /// Its start, s from the start of the path.
    start: f64,
}

/// A timed waypoint path in the leader's TCP frame (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct WaypointPath {
    spec: PathSpec,
    segments: Vec<Segment>,
    pieces: Vec<Piece>,
    runs: Vec<Run>,
    duration: f64,
}

/// How two consecutive segments are joined.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Join {
    /// The path stops at the waypoint.
    Stop,
    /// Straight through, without stopping.
    Straight,
    /// Rounded by an arc starting and ending this far from the waypoint, m.
    Arc(f64),
}

impl WaypointPath {
    /// Builds and times the path, or says which field makes that impossible.
    pub fn new(spec: PathSpec) -> Result<WaypointPath, PathProblem> {
        let problem = |field: &str, detail: String| PathProblem {
            field: field.to_string(),
            detail,
        };
        if spec.points.len() < 2 {
            return Err(problem(
                "points",
                format!("needs at least two waypoints, got {}", spec.points.len()),
            ));
        }
        if !(spec.speed.is_finite() && spec.speed > 0.0) {
            return Err(problem(
                "speed",
                format!("{} m/s must be positive", spec.speed),
            ));
        }
        if !(spec.accel.is_finite() && spec.accel > 0.0) {
            return Err(problem(
                "accel",
                format!("{} m/s² must be positive", spec.accel),
            ));
        }
        if !(spec.blend.is_finite() && spec.blend >= 0.0) {
            return Err(problem(
                "blend",
                format!("{} m must be zero or positive", spec.blend),
            ));
        }
        if let Some(w) = spec.angular_speed
            && !(w.is_finite() && w > 0.0)
        {
            return Err(problem(
                "angular_speed",
                format!("{w} rad/s must be positive"),
            ));
        }
        let mut segments = Vec::with_capacity(spec.points.len() - 1);
        for (k, pair) in spec.points.windows(2).enumerate() {
            let (a, b) = (&pair[0], &pair[1]);
            let length = (b.translation.vector - a.translation.vector).norm();
            let turn = (a.rotation.inverse() * b.rotation).scaled_axis();
            if length <= SAME_POSITION && turn.norm() <= SAME_ANGLE {
                return Err(problem(
                    &format!("points[{}]", k + 1),
                    format!("is the same pose as points[{k}]"),
                ));
            }
            if length <= SAME_POSITION && spec.angular_speed.is_none() {
                return Err(problem(
                    "angular_speed",
                    format!(
                        "points[{k}] → points[{}] only turns the tool ({:.4} rad): give `angular_speed` (rad/s)",
                        k + 1,
                        turn.norm()
                    ),
                ));
            }
            segments.push(Segment {
                from: *a,
                to: b.translation.vector,
                length,
                turn,
            });
        }
        let joins: Vec<Join> = segments
            .windows(2)
            .map(|pair| join(&pair[0], &pair[1], spec.blend))
            .collect();

        let mut pieces = Vec::new();
        let mut runs = Vec::new();
        let mut t = 0.0;
        let mut k = 0;
        while k < segments.len() {
            let first = pieces.len();
            let mut travelled = 0.0;
            let rate;
            if segments[k].length <= SAME_POSITION {
                let seg = &segments[k];
                let angle = seg.turn.norm();
                pieces.push(Piece {
                    shape: Shape::Still(seg.from.translation.vector),
                    turning: Turning::Along {
                        segment: k,
                        f0: 0.0,
                        f1: 1.0,
                    },
                    length: angle,
                    start: 0.0,
                });
                travelled = angle;
                // Validated above: a turn-only segment has an angular speed.
                let w = spec.angular_speed.unwrap_or(spec.speed);
                rate = (w, spec.accel * w / spec.speed);
                k += 1;
            } else {
                // Translating segments until a stop (or a turn-only segment).
                loop {
                    let seg = &segments[k];
                    let a_in = match k.checked_sub(1).map(|j| joins[j]) {
                        Some(Join::Arc(a)) => a,
                        _ => 0.0,
                    };
                    let after = joins.get(k).copied().unwrap_or(Join::Stop);
                    let a_out = match after {
                        Join::Arc(a) => a,
                        _ => 0.0,
                    };
                    let dir = seg.direction();
                    let p0 = seg.from.translation.vector;
                    let line = seg.length - a_in - a_out;
                    if line > 0.0 {
                        pieces.push(Piece {
                            shape: Shape::Line {
                                from: p0 + dir * a_in,
                                to: p0 + dir * (seg.length - a_out),
                            },
                            turning: Turning::Along {
                                segment: k,
                                f0: a_in / seg.length,
                                f1: (seg.length - a_out) / seg.length,
                            },
                            length: line,
                            start: travelled,
                        });
                        travelled += line;
                    }
                    if let Join::Arc(a) = after {
                        let next = &segments[k + 1];
                        let (shape, length) = corner_arc(&seg.to, &dir, &next.direction(), a);
                        pieces.push(Piece {
                            shape,
                            turning: Turning::Corner { segment: k, a },
                            length,
                            start: travelled,
                        });
                        travelled += length;
                    }
                    k += 1;
                    if after == Join::Stop {
                        break;
                    }
                }
                rate = (spec.speed, spec.accel);
            }
            let profile = Profile::new(travelled, rate.0, rate.1);
            runs.push(Run {
                first,
                end: pieces.len(),
                profile,
                start: t,
            });
            t += profile.duration;
        }
        Ok(WaypointPath {
            spec,
            segments,
            pieces,
            runs,
            duration: t,
        })
    }

    /// The configuration the path was built from.
    pub fn spec(&self) -> &PathSpec {
        &self.spec
    }

    /// How long the path takes, s.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// The waypoints.
    pub fn points(&self) -> &[Isometry3<f64>] {
        &self.spec.points
    }

    /// The distance from each waypoint (but the first and last) at which its rounding arc
    /// begins and ends, m (0 where the path stops at it or goes straight through).
    pub fn corner_offsets(&self) -> Vec<f64> {
        self.segments
            .windows(2)
            .map(|p| match join(&p[0], &p[1], self.spec.blend) {
                Join::Arc(a) => a,
                Join::Stop | Join::Straight => 0.0,
            })
            .collect()
    }

    /// The slave TCP's pose in the leader's TCP frame `t` s after the path started: the first
    /// waypoint before it starts, the last after it ends.
    pub fn at(&self, t: f64) -> Isometry3<f64> {
        let first = &self.spec.points[0];
        let Some(last) = self.spec.points.last() else {
            return *first;
        };
        if t.is_nan() || t <= 0.0 {
            return *first;
        }
        if t >= self.duration {
            return *last;
        }
        let r = self.runs.partition_point(|run| run.start <= t).max(1) - 1;
        let run = &self.runs[r];
        let s = run.profile.at(t - run.start);
        let pieces = &self.pieces[run.first..run.end];
        let Some(p) = pieces
            .get(pieces.partition_point(|p| p.start <= s).max(1) - 1)
            .or(pieces.last())
        else {
            return *last;
        };
        let local = (s - p.start).clamp(0.0, p.length);
        let f = if p.length > 0.0 {
            local / p.length
        } else {
            0.0
        };
        let position = match &p.shape {
            Shape::Line { from, to } => from + (to - from) * f,
            Shape::Arc {
                center,
                e1,
                e2,
                radius,
            } => {
                let phi = local / radius;
                center + (e1 * phi.cos() + e2 * phi.sin()) * *radius
            }
            Shape::Still(at) => *at,
        };
        let rotation = match p.turning {
            Turning::Along { segment, f0, f1 } => {
                self.segments[segment].rotation(f0 + (f1 - f0) * f)
            }
            Turning::Corner { segment, a } => {
                let d = a * (2.0 * f - 1.0);
                if d < 0.0 {
                    let seg = &self.segments[segment];
                    seg.rotation(1.0 + d / seg.length)
                } else {
                    let seg = &self.segments[segment + 1];
                    seg.rotation(d / seg.length)
                }
            }
        };
        Isometry3::from_parts(Translation3::from(position), rotation)
    }
}

/// How segments `a` and `b` are joined at their common waypoint.
fn join(a: &Segment, b: &Segment, blend: f64) -> Join {
    if blend <= 0.0 || a.length <= SAME_POSITION || b.length <= SAME_POSITION {
        return Join::Stop;
    }
    let cos = a.direction().dot(&b.direction()).clamp(-1.0, 1.0);
    let angle = cos.acos();
    if angle <= SAME_ANGLE {
        Join::Straight
    } else if angle >= std::f64::consts::PI - REVERSAL {
        Join::Stop
    } else {
        Join::Arc(blend.min(0.5 * a.length).min(0.5 * b.length))
    }
}

/// The arc rounding the corner at `corner` from direction `d1` to `d2` (units), tangent to
/// both `a` away from the corner, and its length.
fn corner_arc(corner: &Vector3<f64>, d1: &Vector3<f64>, d2: &Vector3<f64>, a: f64) -> (Shape, f64) {
    let cos = d1.dot(d2).clamp(-1.0, 1.0);
    let angle = cos.acos();
    let radius = a / (0.5 * angle).tan();
    // The normal to d1 in the corner's plane, towards d2.
    let normal = (d2 - d1 * cos).normalize();
    let start = corner - d1 * a;
    let center = start + normal * radius;
    (
        Shape::Arc {
            center,
            e1: -normal,
            e2: *d1,
            radius,
        },
        radius * angle,
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod tests {
    use super::*;

    fn pose(x: f64, y: f64, z: f64, yaw: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
        )
    }

    fn spec(points: Vec<Isometry3<f64>>, blend: f64) -> PathSpec {
        PathSpec {
            points,
            speed: 0.05,
            angular_speed: Some(0.5),
            accel: 0.25,
            blend,
        }
    }

    #[test]
    fn a_single_segment_is_a_trapezoid() {
        let p = WaypointPath::new(spec(
            vec![pose(0.0, 0.0, 0.0, 0.0), pose(0.1, 0.0, 0.0, 0.0)],
            0.0,
        ))
        .unwrap();
        // 0.1 m at 0.05 m/s plus one ramp of 0.2 s.
        assert!((p.duration() - 2.2).abs() < 1e-12);
        assert!((p.at(1.1).translation.x - 0.05).abs() < 1e-12);
        assert_eq!(p.at(-1.0), pose(0.0, 0.0, 0.0, 0.0));
        assert_eq!(p.at(5.0), pose(0.1, 0.0, 0.0, 0.0));
    }

    #[test]
    fn a_short_run_never_reaches_the_speed() {
        let p = WaypointPath::new(spec(
            vec![pose(0.0, 0.0, 0.0, 0.0), pose(0.004, 0.0, 0.0, 0.0)],
            0.0,
        ))
        .unwrap();
        // Triangle: peak sqrt(0.004 · 0.25) ≈ 0.0316 m/s.
        assert!((p.duration() - 2.0 * (0.004f64 / 0.25).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn turn_only_segments_need_an_angular_speed() {
        let mut s = spec(
            vec![pose(0.0, 0.0, 0.0, 0.0), pose(0.0, 0.0, 0.0, 0.5)],
            0.0,
        );
        s.angular_speed = None;
        let e = WaypointPath::new(s).unwrap_err();
        assert_eq!(e.field, "angular_speed");
        let p = WaypointPath::new(spec(
            vec![pose(0.0, 0.0, 0.0, 0.0), pose(0.0, 0.0, 0.0, 0.5)],
            0.0,
        ))
        .unwrap();
        // 0.5 rad at 0.5 rad/s, ramps of 0.2 s.
        assert!((p.duration() - 1.2).abs() < 1e-12);
    }

    #[test]
    fn repeated_and_missing_points_are_refused() {
        let a = pose(0.1, 0.0, 0.0, 0.0);
        assert_eq!(
            WaypointPath::new(spec(vec![a, a], 0.0)).unwrap_err().field,
            "points[1]"
        );
        assert_eq!(
            WaypointPath::new(spec(vec![a], 0.0)).unwrap_err().field,
            "points"
        );
        let mut s = spec(vec![a, pose(0.2, 0.0, 0.0, 0.0)], 0.0);
        s.speed = 0.0;
        assert_eq!(WaypointPath::new(s).unwrap_err().field, "speed");
    }

    #[test]
    fn a_right_angle_blend_is_a_quarter_circle() {
        let p = WaypointPath::new(spec(
            vec![
                pose(0.0, 0.0, 0.0, 0.0),
                pose(0.1, 0.0, 0.0, 0.0),
                pose(0.1, 0.1, 0.0, 0.0),
            ],
            0.01,
        ))
        .unwrap();
        assert_eq!(p.corner_offsets(), vec![0.01]);
        // One run: 0.09 + 0.09 m of lines and a quarter circle of radius 0.01.
        let length = 0.18 + 0.01 * std::f64::consts::FRAC_PI_2;
        assert!((p.duration() - (length / 0.05 + 0.2)).abs() < 1e-12);
        let arc = &p.pieces[1];
        let Shape::Arc { center, radius, .. } = &arc.shape else {
            panic!("{arc:?}")
        };
        assert!((center - Vector3::new(0.09, 0.01, 0.0)).norm() < 1e-15);
        assert!((radius - 0.01).abs() < 1e-15);
    }
}
