//! Start-up of a real arm: the agent is ready only once the arm stands at its cell `home`.
//!
//! A robot found elsewhere is brought there first, in joint space, on a quintic (zero speed
//! and acceleration at both ends) at a tenth of each joint's speed limit; a robot found
//! outside its URDF joint limits is refused, since no command may start from there.

use armada_kinematics::Chain;

/// Fraction of each joint's speed limit the approach to `home` may use.
pub(crate) const HOMING_SPEED: f64 = 0.1;

/// Joints closer than this to `home` (rad or m) need no approach.
pub(crate) const AT_HOME: f64 = 1e-3;

/// How far outside a limit a measured joint may read (measurement noise) before the start is
/// refused, rad (or m).
const LIMIT_SLACK: f64 = 1e-5;

/// Shortest approach, s.
const MIN_DURATION: f64 = 0.5;

/// A joint-space approach from where the arm was found to its home.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Homing {
    from: Vec<f64>,
    to: Vec<f64>,
    /// Duration, s.
    pub duration: f64,
    /// When the approach began, ns since the epoch (set by the first command).
    started: Option<u64>,
}

/// Why an arm cannot be started from where it stands.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct OutsideLimits {
    /// 1-based joint number.
    pub joint: usize,
    /// Its value, rad (or m).
    pub value: f64,
    /// Its lower and upper limits.
    pub limits: (f64, f64),
}

impl std::fmt::Display for OutsideLimits {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the robot stands with joint {} at {:.4}, outside its limits [{:.4}, {:.4}]; move it inside by hand before starting",
            self.joint, self.value, self.limits.0, self.limits.1
        )
    }
}

impl Homing {
    /// The approach from `found` to `home` for `chain`, `None` if the arm is at home already,
    /// or the first joint found outside its limits.
    pub fn plan(
        chain: &Chain,
        found: &[f64],
        home: &[f64],
    ) -> Result<Option<Homing>, OutsideLimits> {
        let mut duration: f64 = 0.0;
        for (j, joint) in chain.joints().iter().enumerate() {
            let (Some(&q), Some(&h)) = (found.get(j), home.get(j)) else {
                continue;
            };
            let (lo, hi) = (joint.limits.lower, joint.limits.upper);
            if !q.is_finite() || q < lo - LIMIT_SLACK || q > hi + LIMIT_SLACK {
                return Err(OutsideLimits {
                    joint: j + 1,
                    value: q,
                    limits: (lo, hi),
                });
            }
            let v = joint.limits.velocity * HOMING_SPEED;
            if v > 0.0 {
                // A quintic's peak speed is 1.875 Δ / T.
                duration = duration.max(1.875 * (h - q).abs() / v);
            }
        }
        let far = found.iter().zip(home).any(|(q, h)| (q - h).abs() > AT_HOME);
        if !far {
            return Ok(None);
        }
        Ok(Some(Homing {
            from: found.to_vec(),
            to: home.to_vec(),
            duration: duration.max(MIN_DURATION),
            started: None,
        }))
    }

    /// The joints to command at `w` (ns since the epoch), and whether the approach is done.
    pub fn at(&mut self, w: u64) -> (Vec<f64>, bool) {
        let start = *self.started.get_or_insert(w);
        let s = (w.saturating_sub(start) as f64 * 1e-9 / self.duration).clamp(0.0, 1.0);
        let k = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
        let q = self
            .from
            .iter()
            .zip(&self.to)
            .map(|(a, b)| a + (b - a) * k)
            .collect();
        (q, s >= 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chain() -> Chain {
        let urdf = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../robots/abb_irb2600_12_165.urdf"
        ))
        .unwrap();
        Chain::from_urdf_str(&urdf, None, None).unwrap()
    }

    #[test]
    fn an_arm_away_from_home_approaches_it_slowly_and_ends_there() {
        let c = chain();
        let home = vec![0.0; 6];
        let mut found = home.clone();
        found[0] = 5f64.to_radians();
        let mut h = Homing::plan(&c, &found, &home).unwrap().unwrap();
        let vmax = c.joints()[0].limits.velocity;
        assert!(
            (h.duration - 1.875 * found[0] / (vmax * HOMING_SPEED)).abs() < 1e-9
                || h.duration == MIN_DURATION
        );
        let t0 = 1_000_000_000u64;
        let (q0, done0) = h.at(t0);
        assert!((q0[0] - found[0]).abs() < 1e-12 && !done0);
        let mut prev = q0[0];
        let step = 4_000_000u64;
        let mut k = 1;
        loop {
            let (q, done) = h.at(t0 + k * step);
            let v = (q[0] - prev).abs() / 0.004;
            assert!(v <= vmax * HOMING_SPEED * 1.001, "{v}");
            prev = q[0];
            if done {
                assert!(q[0].abs() < 1e-12);
                break;
            }
            k += 1;
            assert!(k < 100_000);
        }
    }

    #[test]
    fn at_home_needs_nothing_and_outside_limits_is_refused() {
        let c = chain();
        let home = vec![0.0; 6];
        assert_eq!(Homing::plan(&c, &home, &home).unwrap(), None);
        let mut bad = home.clone();
        bad[2] = c.joints()[2].limits.upper + 0.1;
        let e = Homing::plan(&c, &bad, &home).unwrap_err();
        assert_eq!(e.joint, 3);
        assert!(e.to_string().contains("outside its limits"), "{e}");
    }
}
