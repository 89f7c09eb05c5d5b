//! The master's time law: straight segments between task waypoints, position linear and
//! orientation by slerp, each timed by a quintic with zero velocity and acceleration at both
//! ends.

use nalgebra::{Isometry3, Vector3};

/// The quintic time law on τ ∈ [0, 1]: `s = 10τ³ − 15τ⁴ + 6τ⁵` with its first and second
/// derivatives with respect to τ. τ outside [0, 1] is clamped.
#[inline]
pub fn quintic(tau: f64) -> (f64, f64, f64) {
    let t = tau.clamp(0.0, 1.0);
    let t2 = t * t;
    let t3 = t2 * t;
    let s = t3 * (10.0 - 15.0 * t + 6.0 * t2);
    let ds = 30.0 * t2 * (1.0 - 2.0 * t + t2);
    let dds = 60.0 * t * (1.0 - 3.0 * t + 2.0 * t2);
    (s, ds, dds)
}

/// One task waypoint: the TCP pose to reach (in the master's base frame) and how long the
/// segment to it takes at time scale 1, s.
#[derive(Debug, Clone, PartialEq)]
pub struct Waypoint {
    /// Target TCP pose in the master's base frame.
    pub to: Isometry3<f64>,
    /// Segment duration, s (> 0).
    pub duration: f64,
}

/// One sample of the master's path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathSample {
    /// TCP pose in the master's base frame.
    pub pose: Isometry3<f64>,
    /// TCP twist in the base frame: linear (m/s) then angular (rad/s).
    pub twist: [f64; 6],
    /// Normalised progress u ∈ [0, 1] of the whole task (the master's normalised time law).
    pub progress: f64,
}

/// The master's whole coordinated path, from its home TCP pose through the waypoints.
#[derive(Debug, Clone, PartialEq)]
pub struct MasterPath {
    start: Isometry3<f64>,
    waypoints: Vec<Waypoint>,
    starts: Vec<f64>,
    total: f64,
}

impl MasterPath {
    /// A path from `start` through `waypoints` (durations must be positive).
    pub fn new(start: Isometry3<f64>, waypoints: Vec<Waypoint>) -> MasterPath {
        let mut starts = Vec::with_capacity(waypoints.len());
        let mut total = 0.0;
        for w in &waypoints {
            starts.push(total);
            total += w.duration;
        }
        MasterPath {
            start,
            waypoints,
            starts,
            total,
        }
    }

    /// Duration at time scale 1, s.
    pub fn duration(&self) -> f64 {
        self.total
    }

    /// The start pose (the master's home TCP pose).
    pub fn start(&self) -> &Isometry3<f64> {
        &self.start
    }

    /// The pose, twist and progress at time `t` (s from the start of the coordinated phase) when
    /// the whole task is slowed by `scale` ≥ 1 (durations multiplied by `scale`). Before the start
    /// it is the start pose, after the end the last waypoint, both at rest.
    pub fn sample(&self, t: f64, scale: f64) -> PathSample {
        let scale = if scale.is_finite() && scale > 0.0 {
            scale
        } else {
            1.0
        };
        let t = t / scale;
        if self.waypoints.is_empty() || t <= 0.0 {
            return PathSample {
                pose: self.start,
                twist: [0.0; 6],
                progress: 0.0,
            };
        }
        if t >= self.total {
            let last = self.waypoints.len() - 1;
            return PathSample {
                pose: self.waypoints[last].to,
                twist: [0.0; 6],
                progress: 1.0,
            };
        }
        // The segment containing t (few waypoints: linear scan is fastest).
        let mut k = 0;
        while k + 1 < self.waypoints.len() && t >= self.starts[k + 1] {
            k += 1;
        }
        let from = if k == 0 {
            &self.start
        } else {
            &self.waypoints[k - 1].to
        };
        let seg = &self.waypoints[k];
        let tau = (t - self.starts[k]) / seg.duration;
        let (s, ds_dtau, _) = quintic(tau);
        let ds_dt = ds_dtau / seg.duration / scale;

        let p0 = from.translation.vector;
        let p1 = seg.to.translation.vector;
        let delta = seg.to.rotation * from.rotation.inverse();
        let axis_angle: Vector3<f64> = delta.scaled_axis();
        let v = (p1 - p0) * ds_dt;
        let w = axis_angle * ds_dt;
        PathSample {
            pose: from.lerp_slerp(&seg.to, s),
            twist: [v.x, v.y, v.z, w.x, w.y, w.z],
            progress: (self.starts[k] + seg.duration * s) / self.total,
        }
    }
}
