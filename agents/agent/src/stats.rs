//! Small running statistics for what an agent reports: sample ages, clock offsets, compute time.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Collects values in bounded memory and reports percentiles.
///
/// Count, min and max are exact. Percentiles are exact up to the capacity; beyond it the kept
/// values are a uniform random sample of all of them (reservoir sampling, seeded), so a
/// 10-minute 1 kHz run keeps 64 Ki values per series instead of 600 000 and an agent's memory
/// stops growing once its reservoirs are full (their storage is touched up front).
#[derive(Debug, Clone)]
pub struct Samples {
    values: Vec<f64>,
    seen: u64,
    min: f64,
    max: f64,
    capacity: usize,
    rng: ChaCha8Rng,
}

/// Percentiles of a [`Samples`] set.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Summary {
    /// Number of values.
    pub count: usize,
    /// Smallest value.
    pub min: f64,
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest value.
    pub max: f64,
}

/// Values an agent's series keeps ([`Samples::default`]).
pub const RESERVOIR: usize = 1 << 16;

/// Values [`Samples::exact`] keeps before it too samples (benchmark aggregation).
pub const MAX_SAMPLES: usize = 4_000_000;

impl Default for Samples {
    fn default() -> Self {
        Samples::with_capacity(RESERVOIR)
    }
}

impl Samples {
    /// A set keeping up to `capacity` values exactly (storage reserved on the first push).
    pub fn with_capacity(capacity: usize) -> Samples {
        Samples {
            values: Vec::new(),
            seen: 0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            capacity: capacity.max(1),
            rng: ChaCha8Rng::seed_from_u64(0x9E37_79B9_7F4A_7C15),
        }
    }

    /// A set that keeps up to [`MAX_SAMPLES`] values (exact percentiles for benchmarks).
    pub fn exact() -> Samples {
        Samples::with_capacity(MAX_SAMPLES)
    }

    /// Adds a value (ignored if not finite).
    pub fn push(&mut self, v: f64) {
        if !v.is_finite() {
            return;
        }
        self.seen += 1;
        self.min = self.min.min(v);
        self.max = self.max.max(v);
        if self.values.len() < self.capacity {
            if self.values.capacity() == 0 && self.capacity <= RESERVOIR {
                // Touch the whole reservoir now: no growth (or page faults) later.
                self.values.resize(self.capacity, 0.0);
                self.values.clear();
            }
            self.values.push(v);
            return;
        }
        // Algorithm R: keep the new value with probability capacity / seen.
        let j = self.rng.random_range(0..self.seen);
        if let Ok(j) = usize::try_from(j)
            && j < self.capacity
        {
            self.values[j] = v;
        }
    }

    /// Number of values pushed.
    pub fn len(&self) -> usize {
        usize::try_from(self.seen).unwrap_or(usize::MAX)
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.seen == 0
    }

    /// Percentiles, or `None` without values.
    pub fn summary(&self) -> Option<Summary> {
        if self.values.is_empty() {
            return None;
        }
        let mut v = self.values.clone();
        v.sort_by(f64::total_cmp);
        let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
        Some(Summary {
            count: self.len(),
            min: self.min,
            p50: at(0.5),
            p99: at(0.99),
            max: self.max,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles() {
        let mut s = Samples::default();
        assert!(s.summary().is_none());
        for i in 0..=100 {
            s.push(i as f64);
        }
        s.push(f64::NAN);
        let m = s.summary().unwrap();
        assert_eq!(
            (m.count, m.min, m.p50, m.p99, m.max),
            (101, 0.0, 50.0, 99.0, 100.0)
        );
    }

    #[test]
    fn beyond_the_capacity_the_reservoir_is_a_fair_sample() {
        let mut s = Samples::with_capacity(1000);
        for i in 0..100_000 {
            s.push(f64::from(i));
        }
        let m = s.summary().unwrap();
        assert_eq!((m.count, m.min, m.max), (100_000, 0.0, 99_999.0));
        // 1000 uniform draws: the median within a few percent of the true one.
        assert!((m.p50 - 50_000.0).abs() < 5_000.0, "{m:?}");
        assert!(m.p99 > 95_000.0, "{m:?}");
        assert_eq!(s.values.len(), 1000);
    }
}
