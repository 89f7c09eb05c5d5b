//! Angles: the one wrap every solver uses.

use std::f64::consts::{PI, TAU};

/// Wraps an angle to (−π, π]. Values already in range come back unchanged (bit for bit), and
/// non-finite values pass through.
#[inline]
pub fn wrap_to_pi(a: f64) -> f64 {
    if a > -PI && a <= PI {
        return a;
    }
    if !a.is_finite() {
        return a;
    }
    // `round` instead of `rem_euclid`: no fmod on the hot path.
    let w = a - TAU * (a / TAU).round();
    if w <= -PI {
        w + TAU
    } else if w > PI {
        w - TAU
    } else {
        w
    }
}
