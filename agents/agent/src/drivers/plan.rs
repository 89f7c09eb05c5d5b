//! The agent's stamped joint commands, as a driver on its controller's cycle (ABB EGM, UR RTDE)
//! samples them at the robot's cycle times: linear interpolation between the two commands that
//! bracket the sample time, the newest held past its stamp (never extrapolated), the oldest held
//! before its stamp.

use std::collections::VecDeque;

use crate::clock::seconds_between;

/// Most commands kept. The agent commands a few periods ahead, so a handful are live at any
/// time; the bound only stops a caller that never lets the robot sample them from growing the
/// buffer.
pub const MAX_COMMANDS: usize = 4096;

/// Stamped joint commands, oldest first, with strictly increasing stamps.
#[derive(Debug, Clone, Default)]
pub struct Plan {
    commands: VecDeque<(u64, Vec<f64>)>,
}

impl Plan {
    /// An empty plan.
    pub fn new() -> Plan {
        Plan::default()
    }

    /// Whether no command was given yet.
    pub fn is_empty(&self) -> bool {
        self.commands.is_empty()
    }

    /// The newest command's stamp, ns since the Unix epoch.
    pub fn newest_stamp(&self) -> Option<u64> {
        self.commands.back().map(|(t, _)| *t)
    }

    /// Adds the joints to be at at `at` (ns since the Unix epoch). A command stamped at or
    /// before a newer one already given replaces the commands from its stamp on (a replan).
    pub fn push(&mut self, at: u64, positions: &[f64]) {
        while self.commands.back().is_some_and(|(t, _)| *t >= at) {
            self.commands.pop_back();
        }
        if self.commands.len() >= MAX_COMMANDS {
            self.commands.pop_front();
        }
        self.commands.push_back((at, positions.to_vec()));
    }

    /// Drops the commands no sample at or after `t` can need: all but the newest of those
    /// stamped at or before `t`.
    pub fn prune(&mut self, t: u64) {
        while self.commands.len() >= 2 && self.commands[1].0 <= t {
            self.commands.pop_front();
        }
    }

    /// The commanded joints at `t` (ns since the Unix epoch), or else the first of `fallbacks`
    /// there is (a driver stopped before any command holds the robot's first state), or
    /// none.
    pub fn positions_at_or(&self, t: u64, fallbacks: [Option<&[f64]>; 2]) -> Vec<f64> {
        let (mut q, mut v) = (Vec::new(), Vec::new());
        if self.sample_into(t, &mut q, &mut v) {
            return q;
        }
        fallbacks
            .into_iter()
            .flatten()
            .next()
            .map(<[f64]>::to_vec)
            .unwrap_or_default()
    }

    /// The commanded joints and joint velocities at `t` (ns since the Unix epoch), written into
    /// `positions` and `velocities` (resized to the command's length). Returns `false` (and
    /// writes nothing) when there is no command.
    pub fn sample_into(&self, t: u64, positions: &mut Vec<f64>, velocities: &mut Vec<f64>) -> bool {
        let Some((first_t, first)) = self.commands.front() else {
            return false;
        };
        let n = first.len();
        positions.clear();
        velocities.clear();
        velocities.resize(n, 0.0);
        if t <= *first_t {
            positions.extend_from_slice(first);
            return true;
        }
        // The first command stamped after `t`; the one before it brackets `t` from below.
        let after = self.commands.partition_point(|(s, _)| *s <= t);
        if after == self.commands.len() {
            if let Some((_, newest)) = self.commands.back() {
                positions.extend_from_slice(newest);
            }
            return true;
        }
        let (t0, q0) = &self.commands[after - 1];
        let (t1, q1) = &self.commands[after];
        let span = seconds_between(*t0, *t1);
        let s = seconds_between(*t0, t) / span;
        for i in 0..n.min(q0.len()).min(q1.len()) {
            positions.push(q0[i] + s * (q1[i] - q0[i]));
            velocities[i] = (q1[i] - q0[i]) / span;
        }
        true
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    const S: u64 = 1_000_000_000;

    fn sample(p: &Plan, t: u64) -> (Vec<f64>, Vec<f64>) {
        let (mut q, mut v) = (Vec::new(), Vec::new());
        assert!(p.sample_into(t, &mut q, &mut v));
        (q, v)
    }

    #[test]
    fn interpolates_between_bracketing_commands_and_holds_the_ends() {
        let mut p = Plan::new();
        let (mut q, mut v) = (Vec::new(), Vec::new());
        assert!(!p.sample_into(S, &mut q, &mut v));
        p.push(10 * S, &[0.0, 1.0]);
        p.push(12 * S, &[2.0, 1.0]);
        p.push(13 * S, &[2.0, 0.0]);
        assert_eq!(sample(&p, 9 * S), (vec![0.0, 1.0], vec![0.0, 0.0]));
        assert_eq!(sample(&p, 11 * S), (vec![1.0, 1.0], vec![1.0, 0.0]));
        assert_eq!(
            sample(&p, 12 * S + S / 2),
            (vec![2.0, 0.5], vec![0.0, -1.0])
        );
        // Past the newest: held, zero speed, never extrapolated.
        assert_eq!(sample(&p, 20 * S), (vec![2.0, 0.0], vec![0.0, 0.0]));
    }

    #[test]
    fn a_command_stamped_earlier_replaces_the_later_ones() {
        let mut p = Plan::new();
        p.push(10 * S, &[0.0]);
        p.push(12 * S, &[2.0]);
        p.push(11 * S, &[5.0]);
        assert_eq!(p.newest_stamp(), Some(11 * S));
        assert_eq!(sample(&p, 12 * S).0, vec![5.0]);
    }

    #[test]
    fn prune_keeps_what_later_samples_need_and_the_buffer_is_bounded() {
        let mut p = Plan::new();
        for k in 0..10 {
            p.push(k * S, &[k as f64]);
        }
        p.prune(4 * S + S / 2);
        assert_eq!(sample(&p, 4 * S + S / 2).0, vec![4.5]);
        assert_eq!(p.commands.len(), 6);
        for k in 0..(MAX_COMMANDS as u64 + 10) {
            p.push(100 * S + k, &[0.0]);
        }
        assert_eq!(p.commands.len(), MAX_COMMANDS);
    }
}
