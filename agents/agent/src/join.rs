//! Joining a running group (open cells, `join = "any-time"`): the **catch**.
//!
//! An admitted arm stands somewhere (at its home, say) while its constraint moves with the
//! group. It catches it along a joint-space blend parameterised by the group's *phase*, so
//! that the catch slows, holds and resumes with the group's time law like any derived path:
//!
//! ```text
//! q(t) = q_path(t) + Δq(x),   x = (t − t0) / T,
//! Δq(x) = H0(x) Δq0 + H1(x) T v0,
//! H0 = 1 − 10x³ + 15x⁴ − 6x⁵,   H1 = x − 6x³ + 8x⁴ − 3x⁵
//! ```
//!
//! with `Δq0 = q_now − q_path(t0)` and `v0 = −q̇_path(t0)`: the arm starts where it stands and
//! at rest, and ends on its derived path at `t0 + T` with the path's own velocity and
//! acceleration (the offset and its first two derivatives are zero there: quintic Hermite
//! bases), so coupling is not a step in acceleration for the servo. `T` is the shortest of a growing series whose every period,
//! sampled at full speed, stays within the arm's position, speed and acceleration limits
//! (no margin: the run-time checks have theirs on top), and the catch must end before the
//! path does. An arm that cannot catch refuses before it moves.

/// The share of each joint's speed and acceleration the first catch tried may use for the
/// offset alone (longer ones are tried until one passes the limits with the path's motion).
const FIRST_BUDGET: f64 = 0.5;

/// The shortest catch, s of phase.
const SHORTEST: f64 = 0.5;

/// Each catch tried is this much longer than the one before.
const GROWTH: f64 = 1.3;

/// How many catches are tried before refusing.
const TRIES: usize = 12;

/// The derived path's joints at a phase (`Err` with why where it has none).
pub(crate) type Path<'a> = dyn FnMut(f64) -> Result<Vec<f64>, String> + 'a;

/// A check of a sample's joints at a phase (the cell's clearance; `Err` with why).
pub(crate) type Clear<'a> = dyn FnMut(f64, &[f64]) -> Result<(), String> + 'a;

/// A joint-space catch of a moving constraint, in phase.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Catch {
    /// The phase it begins at, s.
    t0: f64,
    /// Its length, s of phase.
    duration: f64,
    /// The joint offset at `t0` (where the arm stands − where its path is), rad.
    d0: Vec<f64>,
    /// The offset's rate at `t0`, rad per second of phase (minus the path's joint rate).
    v0: Vec<f64>,
}

/// The limits a catch is planned within.
pub(crate) struct Limits<'a> {
    /// Each joint's position range, rad.
    pub position: &'a [(f64, f64)],
    /// Each joint's speed limit, rad/s.
    pub velocity: &'a [f64],
    /// Each joint's acceleration limit, rad/s².
    pub acceleration: &'a [f64],
}

impl Catch {
    /// The phase at which the arm is on its derived path, s.
    pub fn end(&self) -> f64 {
        self.t0 + self.duration
    }

    /// How long it takes, s of phase.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// The phase it begins at, s.
    pub fn start(&self) -> f64 {
        self.t0
    }

    /// Adds the offset at phase `t` to `q` (joints on the derived path); `false` once `t` is at
    /// or past the end (then `q` is left as it is).
    pub fn apply(&self, t: f64, q: &mut [f64]) -> bool {
        if t >= self.end() {
            return false;
        }
        let x = ((t - self.t0) / self.duration).clamp(0.0, 1.0);
        let (x3, x4, x5) = (x.powi(3), x.powi(4), x.powi(5));
        let h0 = 1.0 - 10.0 * x3 + 15.0 * x4 - 6.0 * x5;
        let h1 = x - 6.0 * x3 + 8.0 * x4 - 3.0 * x5;
        for ((q, d), v) in q.iter_mut().zip(&self.d0).zip(&self.v0) {
            *q += h0 * d + h1 * self.duration * v;
        }
        true
    }

    /// Plans the catch from joints `now` (at rest) onto the derived path `path` (joints at a
    /// phase, `Err` with why where it has none) from phase `t0`, ending before phase `end`,
    /// checked every `period` s at full speed within `limits`, and each sample's joints by
    /// `clear` (the cell's clearance against the other arms there; `Err` with why). `Err` says
    /// why no catch fits.
    pub fn plan(
        now: &[f64],
        t0: f64,
        end: f64,
        period: f64,
        limits: &Limits<'_>,
        path: &mut Path<'_>,
        clear: &mut Clear<'_>,
    ) -> Result<Catch, String> {
        let p0 = path(t0)?;
        let p1 = path(t0 + period)?;
        let d0: Vec<f64> = now.iter().zip(&p0).map(|(a, b)| a - b).collect();
        let v0: Vec<f64> = p0.iter().zip(&p1).map(|(a, b)| (a - b) / period).collect();
        let mut t = SHORTEST;
        for (j, (d, v)) in d0.iter().zip(&v0).enumerate() {
            let (d, v) = (d.abs(), v.abs());
            if let Some(a) = limits.acceleration.get(j).map(|a| a * FIRST_BUDGET) {
                // a T² − 3.9|v0| T − 5.8|Δq0| ≥ 0 (the blend's peak acceleration, about).
                t = t.max((3.9 * v + (15.2 * v * v + 23.2 * a * d).sqrt()) / (2.0 * a));
            }
            if let Some(s) = limits.velocity.get(j).map(|s| s * FIRST_BUDGET) {
                t = t.max(1.875 * d / s + v / s);
            }
        }
        let left = end - t0 - period;
        let mut problem: Option<String> = None;
        for _ in 0..TRIES {
            if t > left {
                let why = problem
                    .map(|p| format!(" (a shorter one: {p})"))
                    .unwrap_or_default();
                return Err(format!(
                    "a catch from where it stands needs at least {t:.2} s, and the path has \
                     {:.2} s left{why}",
                    (end - t0).max(0.0)
                ));
            }
            let catch = Catch {
                t0,
                duration: (t / period).ceil() * period,
                d0: d0.clone(),
                v0: v0.clone(),
            };
            match catch.check(now, period, limits, path, clear) {
                Ok(()) => return Ok(catch),
                Err(p) => problem = Some(p),
            }
            t *= GROWTH;
        }
        Err(format!(
            "no catch of up to {:.2} s stays within its limits: {}",
            t / GROWTH,
            problem.unwrap_or_default()
        ))
    }

    /// Every period of the catch (and two after it, on the path) at full speed, from `now` at
    /// rest: within the position, speed and acceleration limits, and passed by `clear`.
    fn check(
        &self,
        now: &[f64],
        period: f64,
        limits: &Limits<'_>,
        path: &mut Path<'_>,
        clear: &mut Clear<'_>,
    ) -> Result<(), String> {
        let n = (self.duration / period).round() as usize + 2;
        let (mut prev, mut prev_prev) = (now.to_vec(), now.to_vec());
        for k in 1..=n {
            let t = self.t0 + k as f64 * period;
            let mut q = path(t)?;
            self.apply(t, &mut q);
            for (j, v) in q.iter().enumerate() {
                let at = || format!("{:.2} s into a {:.2} s catch", t - self.t0, self.duration);
                if let Some((lo, hi)) = limits.position.get(j)
                    && !(*lo..=*hi).contains(v)
                {
                    return Err(format!(
                        "joint {} would reach {v:.3} rad, outside [{lo:.3}, {hi:.3}], {}",
                        j + 1,
                        at()
                    ));
                }
                let speed = (v - prev[j]).abs() / period;
                if let Some(s) = limits.velocity.get(j)
                    && speed > *s
                {
                    return Err(format!(
                        "joint {} would move at {speed:.3} rad/s (limit {s:.3}), {}",
                        j + 1,
                        at()
                    ));
                }
                let acc = (v - 2.0 * prev[j] + prev_prev[j]).abs() / (period * period);
                if let Some(a) = limits.acceleration.get(j)
                    && acc > *a
                {
                    return Err(format!(
                        "joint {} would accelerate at {acc:.2} rad/s² (limit {a:.2}), {}",
                        j + 1,
                        at()
                    ));
                }
            }
            clear(t, &q)?;
            prev_prev = std::mem::replace(&mut prev, q);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const POSITION: [(f64, f64); 2] = [(-3.0, 3.0), (-3.0, 3.0)];
    const VELOCITY: [f64; 2] = [2.0, 2.0];
    const ACCELERATION: [f64; 2] = [10.0, 10.0];

    fn limits() -> Limits<'static> {
        Limits {
            position: &POSITION,
            velocity: &VELOCITY,
            acceleration: &ACCELERATION,
        }
    }

    /// Nothing in the way.
    fn free(_t: f64, _q: &[f64]) -> Result<(), String> {
        Ok(())
    }

    /// A path moving joint 1 at 0.04 rad/s, joint 2 standing at 1.
    fn path(t: f64) -> Result<Vec<f64>, String> {
        Ok(vec![0.04 * t, 1.0])
    }

    #[test]
    fn a_catch_starts_at_rest_where_the_arm_stands_and_ends_on_the_path() {
        let dt = 0.004;
        let now = [-0.8, 0.2];
        let c = Catch::plan(&now, 2.0, 20.0, dt, &limits(), &mut path, &mut free).unwrap();
        // At t0 the arm is where it stands; a period later it has barely moved (from rest).
        let mut q = path(2.0).unwrap();
        assert!(c.apply(2.0, &mut q));
        assert!((q[0] - now[0]).abs() < 1e-12 && (q[1] - now[1]).abs() < 1e-12);
        let mut q1 = path(2.0 + dt).unwrap();
        c.apply(2.0 + dt, &mut q1);
        assert!((q1[0] - q[0]).abs() / dt < 0.05, "{q1:?}");
        // At its end it is on the path, and stays.
        let mut e = path(c.end()).unwrap();
        assert!(!c.apply(c.end(), &mut e));
        assert_eq!(e, path(c.end()).unwrap());
        // Just before the end it is within a hair of the path, moving with it.
        let t = c.end() - dt;
        let mut q = path(t).unwrap();
        c.apply(t, &mut q);
        assert!(
            (q[0] - 0.04 * t).abs() < 1e-5 && (q[1] - 1.0).abs() < 1e-5,
            "{q:?}"
        );
        assert!(c.duration() >= SHORTEST && c.start() == 2.0);
    }

    #[test]
    fn a_catch_that_does_not_fit_the_path_left_or_the_limits_is_refused() {
        let dt = 0.004;
        // 2.9 rad away with 1 s of path left.
        let e =
            Catch::plan(&[-2.9, 1.0], 9.0, 10.0, dt, &limits(), &mut path, &mut free).unwrap_err();
        assert!(e.contains("the path has 1.00 s left"), "{e}");
        // Its path leaves the joint range before it could get there.
        let mut away = |t: f64| Ok(vec![0.0, 2.5 + 0.1 * t]);
        let e =
            Catch::plan(&[0.0, 0.0], 1.0, 60.0, dt, &limits(), &mut away, &mut free).unwrap_err();
        assert!(e.contains("joint 2 would reach"), "{e}");
        // The path's own failure is said as it is.
        let mut none = |_t: f64| Err::<Vec<f64>, _>("out of reach".to_string());
        let e =
            Catch::plan(&[0.0, 0.0], 1.0, 60.0, dt, &limits(), &mut none, &mut free).unwrap_err();
        assert_eq!(e, "out of reach");
        // Something in the way at every catch tried: its reason is given.
        let mut wall = |t: f64, q: &[f64]| {
            if q[0] > -0.5 && t > 1.2 {
                Err(format!("too close to a neighbour at joint 1 = {:.2}", q[0]))
            } else {
                Ok(())
            }
        };
        let e =
            Catch::plan(&[-1.0, 1.0], 1.0, 60.0, dt, &limits(), &mut path, &mut wall).unwrap_err();
        assert!(e.contains("too close to a neighbour"), "{e}");
    }

    #[test]
    fn a_planned_catch_stays_within_the_limits_at_every_period() {
        let dt = 0.004;
        let lim = limits();
        for now in [[-2.5, -2.5], [2.0, 0.0], [0.0, 1.0]] {
            let c = Catch::plan(&now, 0.5, 60.0, dt, &lim, &mut path, &mut free).unwrap();
            assert!(c.check(&now, dt, &lim, &mut path, &mut free).is_ok());
        }
    }
}
