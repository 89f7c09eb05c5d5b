//! What an agent reports when its run ends.

use crate::stats::Summary;

/// How a run ended.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum Outcome {
    /// The coordinated phase completed and the group was shut down (or lingered out).
    Finished,
    /// A shutdown command (or Ctrl-C) ended the run early.
    Shutdown,
    /// The run ended while the group held (an operator's hold never resumed, or a peer's
    /// fault that this arm braked for): who asked and why.
    Held {
        /// The arm, or the hold command's issuer, that asked for the hold.
        by: String,
        /// Why.
        reason: String,
    },
    /// This arm left the running group on an operator's `leave` (an open cell): it braked to a
    /// stop and exited while the others went on.
    Left,
    /// This arm faulted (its own fault, with its class).
    Faulted {
        /// Fault class.
        code: String,
        /// Details.
        reason: String,
    },
}

/// What an agent reports at exit.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunReport {
    /// The arm.
    pub arm: String,
    /// How the run ended.
    #[serde(flatten)]
    pub outcome: Outcome,
    /// Control periods executed.
    pub ticks: u64,
    /// Periods whose tick started more than one period late.
    pub missed_periods: u64,
    /// Age of the leader samples when used, µs: the tick's time minus the time each was
    /// received for planned samples (how early it arrived, positive = ahead), or receive time
    /// minus its stamp for measured samples.
    pub leader_sample_lead_us: Option<Summary>,
    /// Apparent clock offset to peers, µs: receive time minus send stamp of measured samples
    /// (transport latency plus clock offset; on one host, latency alone).
    pub measured_sample_age_us: Option<Summary>,
    /// Time per control period spent on everything but waiting (coupling law, IK, checks,
    /// driver, publishing), µs.
    pub compute_us: Option<Summary>,
    /// Time per control period spent deriving the pose (coupling law) and solving and checking
    /// its IK, µs.
    pub solve_us: Option<Summary>,
    /// Packets that failed to decode or validate (counted and dropped).
    pub bad_packets: u64,
    /// Packets the driver refused on its link to the controller (garbage, a second sender):
    /// counted, never commanded.
    #[serde(default)]
    pub driver_bad_packets: u64,
    /// When this agent began its first hold (its own fault or the group's), ns since the
    /// Unix epoch.
    #[serde(default)]
    pub first_hold_unix_nanos: Option<u64>,
    /// Host stalls seen while the group moved: control periods that ran `deadline` periods
    /// late or more (the host did not run this process).
    #[serde(default)]
    pub host_stalls: u64,
    /// The longest of them, ms.
    #[serde(default)]
    pub longest_host_stall_ms: f64,
    /// Highest phase time reached, s (not finite, written as `null`, for an arm that never
    /// started).
    #[serde(deserialize_with = "null_as_nan")]
    pub phase: f64,
}

/// JSON has no infinities or NaN (serde_json writes them as `null`): `null` reads back as NaN.
fn null_as_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let v: Option<f64> = serde::Deserialize::deserialize(d)?;
    Ok(v.unwrap_or(f64::NAN))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn a_report_of_an_arm_that_never_started_reads_back() {
        let r = RunReport {
            arm: "east".into(),
            outcome: Outcome::Faulted {
                code: "stale_leader".into(),
                reason: "no pose".into(),
            },
            ticks: 1,
            missed_periods: 0,
            leader_sample_lead_us: None,
            measured_sample_age_us: None,
            compute_us: None,
            solve_us: None,
            bad_packets: 0,
            driver_bad_packets: 0,
            first_hold_unix_nanos: None,
            host_stalls: 0,
            longest_host_stall_ms: 0.0,
            phase: f64::NEG_INFINITY,
        };
        let text = serde_json::to_string(&r).unwrap();
        assert!(text.contains("\"phase\":null"), "{text}");
        let back: RunReport = serde_json::from_str(&text).unwrap();
        assert!(back.phase.is_nan());
        assert_eq!(back.arm, "east");
    }
}
