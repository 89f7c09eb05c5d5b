//! [`SimServo`]: the simulated arm every agent drives unless its cell says otherwise.

use std::time::Duration;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::{ArmDriver, DriverError, JointState};
use crate::clock::seconds_between;

/// Longest interval one command integrates over, s: a stalled caller does not make the servo
/// jump (it catches up over the next commands).
const MAX_STEP: f64 = 0.1;

/// Settings of the simulated servo.
#[derive(Debug, Clone, PartialEq)]
pub struct SimServoConfig {
    /// Closed-loop bandwidth of each joint, Hz (natural frequency of the second-order response).
    pub bandwidth_hz: f64,
    /// Damping ratio (1 = critically damped).
    pub damping: f64,
    /// Pure command delay, s.
    pub delay: f64,
    /// Standard deviation of the measurement noise, rad.
    pub noise: f64,
    /// Seed of the noise generator.
    pub seed: u64,
}

impl Default for SimServoConfig {
    fn default() -> Self {
        SimServoConfig {
            bandwidth_hz: 25.0,
            damping: 1.0,
            delay: 0.001,
            noise: 1e-6,
            seed: 7,
        }
    }
}

/// A simulated arm: every joint follows its (delayed) command with a critically damped
/// second-order response with velocity feed-forward (as industrial servo drives do, so a
/// constant-speed command is tracked without lag), and its measurement carries white noise, so
/// "measured" differs from "commanded" the way a real servo's does.
#[derive(Debug)]
pub struct SimServo {
    cfg: SimServoConfig,
    q: Vec<f64>,
    qd: Vec<f64>,
    offset: Vec<f64>,
    /// The external offset's rate (a push moves the arm, and its encoders see the motion),
    /// rad/s, and when the offset was last set (ns; whether it was set since the last command).
    offset_rate: Vec<f64>,
    offset_at: Option<u64>,
    offset_set: bool,
    /// Delayed commands: (time left until applied, positions, velocities).
    pending: std::collections::VecDeque<(f64, Vec<f64>, Vec<f64>)>,
    target: Vec<f64>,
    target_velocity: Vec<f64>,
    last_command: Option<(Vec<f64>, u64)>,
    /// The time the state describes (the newest command's execution time), ns.
    now: u64,
    stopped: bool,
    rng: ChaCha8Rng,
}

impl SimServo {
    /// A servo at rest at `start`.
    pub fn new(start: &[f64], cfg: SimServoConfig) -> SimServo {
        let rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        SimServo {
            q: start.to_vec(),
            qd: vec![0.0; start.len()],
            offset: vec![0.0; start.len()],
            offset_rate: vec![0.0; start.len()],
            offset_at: None,
            offset_set: false,
            pending: std::collections::VecDeque::new(),
            target: start.to_vec(),
            target_velocity: vec![0.0; start.len()],
            last_command: None,
            now: crate::clock::unix_nanos(),
            stopped: false,
            cfg,
            rng,
        }
    }

    fn integrate(&mut self, dt: f64) {
        let w = std::f64::consts::TAU * self.cfg.bandwidth_hz;
        let z = self.cfg.damping;
        // Semi-implicit Euler in sub-steps short against the response time.
        let steps = ((dt * w * 20.0).ceil() as usize).clamp(1, 1000);
        let h = dt / steps as f64;
        for _ in 0..steps {
            // Apply delayed commands whose time has come.
            for p in self.pending.iter_mut() {
                p.0 -= h;
            }
            while self.pending.front().is_some_and(|p| p.0 <= 0.0) {
                if let Some((_, t, v)) = self.pending.pop_front() {
                    self.target = t;
                    self.target_velocity = v;
                }
            }
            for i in 0..self.q.len() {
                let a = w * w * (self.target[i] - self.q[i])
                    + 2.0 * z * w * (self.target_velocity[i] - self.qd[i]);
                self.qd[i] += a * h;
                self.q[i] += self.qd[i] * h;
            }
        }
    }

    fn gaussian(&mut self) -> f64 {
        use rand::Rng;
        // Box–Muller.
        let u1: f64 = self.rng.random_range(f64::EPSILON..1.0);
        let u2: f64 = self.rng.random_range(0.0..1.0);
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

impl ArmDriver for SimServo {
    fn dof(&self) -> usize {
        self.q.len()
    }

    fn connect(&mut self, _timeout: Duration) -> Result<JointState, DriverError> {
        Ok(self.read())
    }

    fn command(&mut self, positions: &[f64], at: u64) -> Result<(), DriverError> {
        if self.stopped {
            return Err(DriverError::Stopped);
        }
        if positions.len() != self.q.len() {
            return Err(DriverError::WrongJointCount {
                expected: self.q.len(),
                got: positions.len(),
            });
        }
        if let Some(joint) = positions.iter().position(|v| !v.is_finite()) {
            return Err(DriverError::NonFinite { joint });
        }
        // Velocity feed-forward from successive commands (the target moves linearly between
        // them, so the servo is given the target's position at the middle of the period).
        let (velocity, dt): (Vec<f64>, f64) = match &self.last_command {
            Some((last, t)) if at > *t => {
                let dt = seconds_between(*t, at);
                let v = positions
                    .iter()
                    .zip(last)
                    .map(|(p, l)| (p - l) / dt)
                    .collect();
                (v, dt.min(MAX_STEP))
            }
            _ => (vec![0.0; positions.len()], 0.0),
        };
        self.last_command = Some((positions.to_vec(), at));
        self.now = self.now.max(at);
        // An offset no longer set every period has stopped moving.
        if !self.offset_set {
            self.offset_rate.iter_mut().for_each(|v| *v = 0.0);
        }
        self.offset_set = false;
        self.pending
            .push_back((self.cfg.delay, positions.to_vec(), velocity));
        self.integrate(dt);
        Ok(())
    }

    fn read(&mut self) -> JointState {
        let noise = self.cfg.noise;
        let positions = (0..self.q.len())
            .map(|i| self.q[i] + self.offset[i] + noise * self.gaussian())
            .collect();
        JointState {
            positions,
            velocities: self
                .qd
                .iter()
                .zip(&self.offset_rate)
                .map(|(v, r)| v + r)
                .collect(),
            stamp: self.now,
        }
    }

    fn health(&self) -> Result<(), DriverError> {
        Ok(())
    }

    fn delay(&self) -> f64 {
        self.cfg.delay
    }

    fn stop(&mut self) {
        self.stopped = true;
        self.qd.iter_mut().for_each(|v| *v = 0.0);
        self.pending.clear();
        self.target = self.q.clone();
        self.target_velocity.iter_mut().for_each(|v| *v = 0.0);
    }

    fn set_external_offset(&mut self, offset: &[f64]) {
        if offset.len() == self.offset.len() && offset.iter().all(|v| v.is_finite()) {
            match self.offset_at {
                Some(at) if self.now > at => {
                    let dt = seconds_between(at, self.now);
                    for ((r, new), old) in self.offset_rate.iter_mut().zip(offset).zip(&self.offset)
                    {
                        *r = (new - old) / dt;
                    }
                }
                _ => {}
            }
            self.offset_at = Some(self.now);
            self.offset_set = true;
            self.offset.copy_from_slice(offset);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn servo_tracks_a_ramp_with_lag_and_settles() {
        let mut s = SimServo::new(
            &[0.0],
            SimServoConfig {
                noise: 0.0,
                ..Default::default()
            },
        );
        let dt = 0.005;
        let at = |k: u64| 1_000_000_000 + k * 5_000_000;
        s.command(&[0.0], at(0)).unwrap();
        for k in 1..=200 {
            s.command(&[0.5 * (k as f64 * dt)], at(k)).unwrap();
        }
        let q = s.read().positions[0];
        // With velocity feed-forward a ramp is tracked with only the command delay as lag
        // (without it a 25 Hz servo would lag by 2ζ/ω·v ≈ 6 mrad here).
        let expected = 0.5 - 0.5 * 0.001;
        assert!((q - expected).abs() < 2e-3, "{q} vs {expected}");
        for k in 201..=400 {
            s.command(&[0.5], at(k)).unwrap();
        }
        assert!((s.read().positions[0] - 0.5).abs() < 1e-6);
    }

    #[test]
    fn bad_commands_are_refused() {
        let mut s = SimServo::new(&[0.0, 0.0], SimServoConfig::default());
        assert!(matches!(
            s.command(&[0.0], 5_000_000),
            Err(DriverError::WrongJointCount { .. })
        ));
        assert!(matches!(
            s.command(&[0.0, f64::NAN], 5_000_000),
            Err(DriverError::NonFinite { joint: 1 })
        ));
        s.stop();
        assert_eq!(s.command(&[0.0, 0.0], 5_000_000), Err(DriverError::Stopped));
    }

    #[test]
    fn external_offset_shows_in_the_measurement() {
        let mut s = SimServo::new(
            &[0.1, 0.2],
            SimServoConfig {
                noise: 0.0,
                ..Default::default()
            },
        );
        s.set_external_offset(&[0.01, -0.02]);
        let m = s.read().positions;
        assert!((m[0] - 0.11).abs() < 1e-12 && (m[1] - 0.18).abs() < 1e-12);
    }

    #[test]
    fn a_moving_external_offset_shows_in_the_measured_velocity_until_it_stops() {
        let mut s = SimServo::new(
            &[0.0, 0.0],
            SimServoConfig {
                noise: 0.0,
                ..Default::default()
            },
        );
        let t0 = s.now;
        let period = 4_000_000;
        // A push moving joint 1 at 0.5 rad/s, set every period before the command.
        for k in 1..=5u64 {
            s.set_external_offset(&[0.5 * 0.004 * k as f64, 0.0]);
            s.command(&[0.0, 0.0], t0 + k * period).unwrap();
        }
        s.set_external_offset(&[0.5 * 0.004 * 6.0, 0.0]);
        let v = s.read().velocities;
        assert!((v[0] - 0.5).abs() < 1e-9 && v[1].abs() < 1e-12, "{v:?}");
        // Not set any more: the push stands, and so does the arm.
        s.command(&[0.0, 0.0], t0 + 7 * period).unwrap();
        s.command(&[0.0, 0.0], t0 + 8 * period).unwrap();
        assert!(s.read().velocities[0].abs() < 1e-9);
    }
}
