//! The group's time law at run time: how phase time (seconds along the planned path) advances
//! with wall-clock time. The master owns it; a hold brakes it to rate 0 along the path, a
//! resume ramps it back, a speed request caps it — always with a linear rate ramp, so joint
//! accelerations stay bounded.

/// Time a full stop from rate 1 (or a restart to it) takes, s.
pub const BRAKE_TIME: f64 = 0.3;

/// Rate changes remembered: a change that takes effect in the future (after the commands
/// already given to the arms) leaves the law before it as it was, for a few changes.
const SEGMENTS: usize = 8;

/// One piece of the law: from its anchor on, a linear ramp from `r0` to `r1`, then constant.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Segment {
    /// Wall time of the anchor, s (any epoch, e.g. seconds since the start command).
    anchor_wall: f64,
    /// Phase at the anchor, s.
    anchor_phase: f64,
    /// Rate at the anchor.
    r0: f64,
    /// Rate after the ramp.
    r1: f64,
    /// Ramp duration, s.
    ramp: f64,
}

impl Segment {
    fn rate(&self, w: f64) -> f64 {
        let s = (w - self.anchor_wall).max(0.0);
        if s >= self.ramp || self.ramp <= 0.0 {
            self.r1
        } else {
            self.r0 + (self.r1 - self.r0) * s / self.ramp
        }
    }

    fn phase(&self, w: f64) -> f64 {
        let s = (w - self.anchor_wall).max(0.0);
        if s >= self.ramp || self.ramp <= 0.0 {
            let ramp_part = if self.ramp > 0.0 {
                0.5 * (self.r0 + self.r1) * self.ramp
            } else {
                0.0
            };
            let flat = (s - self.ramp.max(0.0)) * self.r1;
            self.anchor_phase + ramp_part + flat
        } else {
            let r = self.r0 + (self.r1 - self.r0) * s / self.ramp;
            self.anchor_phase + 0.5 * (self.r0 + r) * s
        }
    }
}

/// Phase rate as a function of wall time: piecewise, each rate change a linear ramp from the
/// rate at its time to the new one, then constant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Schedule {
    /// The newest pieces, oldest first; `len` of them are used.
    segments: [Segment; SEGMENTS],
    len: usize,
    /// Time a full 0 ↔ 1 rate change takes, s.
    full_ramp: f64,
}

impl Schedule {
    /// Phase `phase0` at wall time `wall0`, running at rate 1; rate changes of 1 take
    /// `full_ramp` seconds (changes scale in proportion).
    pub fn new(wall0: f64, phase0: f64, full_ramp: f64) -> Schedule {
        Schedule::with_rate(wall0, phase0, 1.0, full_ramp)
    }

    /// Phase `phase0` at wall time `wall0`, running at `rate` (clamped to [0, 1]).
    pub fn with_rate(wall0: f64, phase0: f64, rate: f64, full_ramp: f64) -> Schedule {
        let r = rate.clamp(0.0, 1.0);
        let first = Segment {
            anchor_wall: wall0,
            anchor_phase: phase0,
            r0: r,
            r1: r,
            ramp: 0.0,
        };
        Schedule {
            segments: [first; SEGMENTS],
            len: 1,
            full_ramp: full_ramp.max(1e-6),
        }
    }

    /// The piece in force at wall time `w` (the oldest one before it).
    fn at(&self, w: f64) -> &Segment {
        self.segments[..self.len]
            .iter()
            .rev()
            .find(|s| s.anchor_wall <= w)
            .unwrap_or(&self.segments[0])
    }

    /// The rate at wall time `w`.
    pub fn rate(&self, w: f64) -> f64 {
        self.at(w).rate(w)
    }

    /// The phase at wall time `w` (≥ the first anchor).
    pub fn phase(&self, w: f64) -> f64 {
        self.at(w).phase(w)
    }

    /// The rate being ramped to (by the newest change).
    pub fn target_rate(&self) -> f64 {
        self.segments[self.len - 1].r1
    }

    /// From wall time `w` on, ramp the rate to `rate` (clamped to [0, 1]). Times before `w`
    /// keep the law they had (`w` may be in the future), unless `w` is before an earlier
    /// change, which it then replaces.
    pub fn set_rate(&mut self, w: f64, rate: f64) {
        let rate = rate.clamp(0.0, 1.0);
        let now_phase = self.phase(w);
        let now_rate = self.rate(w);
        let next = Segment {
            anchor_wall: w,
            anchor_phase: now_phase,
            r0: now_rate,
            r1: rate,
            ramp: (rate - now_rate).abs() * self.full_ramp,
        };
        // Changes anchored at or after `w` are superseded.
        while self.len > 1 && self.segments[self.len - 1].anchor_wall >= w {
            self.len -= 1;
        }
        if self.segments[self.len - 1].anchor_wall >= w {
            self.segments[0] = next;
            return;
        }
        if self.len == SEGMENTS {
            self.segments.copy_within(1.., 0);
            self.len -= 1;
        }
        self.segments[self.len] = next;
        self.len += 1;
    }

    /// A pause of the whole law (`on_stall = "rebase"`): from wall time `from` the phase stands
    /// at its value there until `until`, then the law goes on as it was, shifted by
    /// `until − from` (a ramp in progress continues where it was; changes anchored after
    /// `from` move with it). Times before `from` keep the law they had.
    pub fn pause(&mut self, from: f64, until: f64) {
        let by = until - from;
        if by.is_nan() || by <= 0.0 {
            return;
        }
        let seg = *self.at(from);
        let p = seg.phase(from);
        let r = seg.rate(from);
        let elapsed = (from - seg.anchor_wall).max(0.0);
        let stand = Segment {
            anchor_wall: from,
            anchor_phase: p,
            r0: 0.0,
            r1: 0.0,
            ramp: 0.0,
        };
        let cont = Segment {
            anchor_wall: until,
            anchor_phase: p,
            r0: r,
            r1: seg.r1,
            ramp: (seg.ramp - elapsed).max(0.0),
        };
        let mut all: Vec<Segment> = Vec::with_capacity(self.len + 2);
        all.extend(
            self.segments[..self.len]
                .iter()
                .filter(|s| s.anchor_wall < from),
        );
        all.push(stand);
        all.push(cont);
        all.extend(
            self.segments[..self.len]
                .iter()
                .filter(|s| s.anchor_wall >= from)
                .map(|s| Segment {
                    anchor_wall: s.anchor_wall + by,
                    // A change anchored exactly at `from` takes effect after the pause.
                    ..*s
                })
                .filter(|s| s.anchor_wall > until),
        );
        let keep = all.len().min(SEGMENTS);
        let first = all.len() - keep;
        self.segments[..keep].copy_from_slice(&all[first..]);
        self.len = keep;
    }

    /// Whether the rate is (and stays) zero from `w` on.
    pub fn stopped(&self, w: f64) -> bool {
        self.target_rate() == 0.0 && self.rate(w) == 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pause_stands_still_then_goes_on_shifted() {
        let mut s = Schedule::new(0.0, 0.0, 0.4);
        let before = s;
        s.pause(1.0, 1.5);
        assert_eq!(s.phase(0.7), before.phase(0.7));
        assert!((s.phase(1.2) - 1.0).abs() < 1e-12);
        assert_eq!(s.rate(1.2), 0.0);
        assert!((s.phase(2.5) - before.phase(2.0)).abs() < 1e-12);
        assert!((s.rate(2.5) - 1.0).abs() < 1e-12);
        // During a ramp: the ramp goes on after the pause where it was.
        let mut s = Schedule::new(0.0, 0.0, 0.4);
        s.set_rate(1.0, 0.0);
        let braking = s;
        s.pause(1.1, 1.6);
        for k in 0..100 {
            let w = 1.1 + 0.5 + k as f64 * 0.01;
            assert!((s.phase(w) - braking.phase(w - 0.5)).abs() < 1e-12, "{w}");
            assert!((s.rate(w) - braking.rate(w - 0.5)).abs() < 1e-12, "{w}");
        }
        // A change in the future moves with the pause.
        let mut s = Schedule::new(0.0, 0.0, 0.4);
        s.set_rate(3.0, 0.0);
        let later = s;
        s.pause(2.0, 2.25);
        assert!((s.phase(3.3) - later.phase(3.05)).abs() < 1e-12);
        assert!((s.phase(9.0) - later.phase(9.0)).abs() < 1e-12);
        // No pause for an empty or backwards interval.
        let mut s = Schedule::new(0.0, 0.0, 0.4);
        s.pause(2.0, 2.0);
        s.pause(2.0, 1.0);
        assert_eq!(s, Schedule::new(0.0, 0.0, 0.4));
    }

    #[test]
    fn runs_at_rate_one() {
        let s = Schedule::new(10.0, -0.5, 0.4);
        assert!((s.phase(10.0) + 0.5).abs() < 1e-15);
        assert!((s.phase(12.0) - 1.5).abs() < 1e-12);
    }

    #[test]
    fn hold_brakes_along_the_path_and_resume_continues() {
        let mut s = Schedule::new(0.0, 0.0, 0.4);
        s.set_rate(1.0, 0.0);
        // Linear ramp 1 → 0 over 0.4 s covers 0.2 s of phase.
        assert!((s.phase(1.2) - (1.0 + 0.5 * 1.5 * 0.2)).abs() < 1e-12);
        assert!((s.phase(1.4) - 1.2).abs() < 1e-12);
        assert!((s.phase(5.0) - 1.2).abs() < 1e-12);
        assert!(s.stopped(5.0));
        s.set_rate(5.0, 1.0);
        assert!((s.phase(5.4) - 1.4).abs() < 1e-12);
        assert!((s.phase(6.4) - 2.4).abs() < 1e-12);
        // Phase never runs backwards and is continuous around every change.
        let mut last = f64::NEG_INFINITY;
        for k in 0..700 {
            let w = k as f64 * 0.01;
            let p = s.phase(w);
            assert!(p >= last - 1e-12);
            last = p;
        }
    }

    #[test]
    fn a_change_in_the_future_leaves_the_law_before_it_alone() {
        let mut s = Schedule::new(0.0, 0.0, 0.4);
        s.set_rate(2.0, 0.0);
        // Before the change: still rate 1.
        assert!((s.phase(1.5) - 1.5).abs() < 1e-12);
        assert!((s.phase(2.0) - 2.0).abs() < 1e-12);
        assert!((s.phase(2.4) - 2.2).abs() < 1e-12);
        s.set_rate(2.2, 1.0);
        assert!((s.phase(1.0) - 1.0).abs() < 1e-12);
        assert!((s.phase(2.1) - s.at(2.1).phase(2.1)).abs() < 1e-15);
        assert!(s.rate(2.1) < 1.0 && s.rate(2.1) > 0.5);
        // A change before an earlier one replaces it.
        s.set_rate(1.0, 0.0);
        assert!((s.phase(0.5) - 0.5).abs() < 1e-12);
        assert!((s.phase(3.0) - 1.2).abs() < 1e-12);
        // More changes than remembered: the oldest pieces go, the newest stay exact.
        for k in 0..10 {
            s.set_rate(4.0 + k as f64, if k % 2 == 0 { 1.0 } else { 0.0 });
        }
        assert_eq!(s.len, SEGMENTS);
        let mut last = f64::NEG_INFINITY;
        for k in 0..400 {
            let p = s.phase(10.0 + k as f64 * 0.01);
            assert!(p >= last - 1e-12);
            last = p;
        }
    }

    #[test]
    fn partial_rate_changes_take_proportional_time() {
        let mut s = Schedule::new(0.0, 0.0, 1.0);
        s.set_rate(0.0, 0.5);
        assert!((s.rate(0.25) - 0.75).abs() < 1e-12);
        assert!((s.rate(0.5) - 0.5).abs() < 1e-12);
        s.set_rate(0.6, 2.0); // clamped to 1
        assert_eq!(s.target_rate(), 1.0);
    }
}
