//! Axis ranges and ticks: padding of degenerate ranges, equal scales for paths, and 1/2/5 × 10^k
//! tick steps with their labels.

use crate::text::{format_sig, format_ticks};

/// One axis: its data range (mapped to the plot area's edges) and its ticks.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Axis {
    pub(crate) lo: f64,
    pub(crate) hi: f64,
    pub(crate) ticks: Vec<f64>,
    pub(crate) labels: Vec<String>,
}

pub(crate) fn make_axes(
    equal: bool,
    xr: (f64, f64),
    yr: (f64, f64),
    pw: f64,
    ph: f64,
) -> (Axis, Axis) {
    if equal {
        let (xr, yr) = equal_ranges(xr, yr, pw, ph);
        (nice_axis(xr.0, xr.1, false), nice_axis(yr.0, yr.1, false))
    } else {
        let xr = pad_constant(xr.0, xr.1);
        let yr = pad_constant(yr.0, yr.1);
        (nice_axis(xr.0, xr.1, true), nice_axis(yr.0, yr.1, true))
    }
}

/// True when `lo..hi` is empty for plotting purposes (zero or below rounding noise).
fn is_degenerate(lo: f64, hi: f64) -> bool {
    let span = hi - lo;
    let wide = span > 0.0 && span > lo.abs().max(hi.abs()) * 1e-12;
    !wide
}

/// Widens a zero-width range around its centre: ±10 % of the value, or ±1 around zero.
fn pad_constant(lo: f64, hi: f64) -> (f64, f64) {
    if !is_degenerate(lo, hi) {
        return (lo, hi);
    }
    let mid = lo * 0.5 + hi * 0.5;
    let pad = mid.abs() * 0.1;
    let pad = if pad.is_normal() && pad > 1e-300 {
        pad
    } else {
        1.0
    };
    let (a, b) = (mid - pad, mid + pad);
    if a.is_finite() && b.is_finite() && a < b {
        (a, b)
    } else if mid > 0.0 {
        // Near +f64::MAX: pad downwards only.
        (mid - 2.0 * pad, mid)
    } else {
        (mid, mid + 2.0 * pad)
    }
}

/// A range as (min, max); `None` unless it is finite and non-empty.
fn ordered((a, b): (f64, f64)) -> Option<(f64, f64)> {
    let (lo, hi) = (a.min(b), a.max(b));
    (lo.is_finite() && hi.is_finite() && lo < hi).then_some((lo, hi))
}

/// Ranges with the same data units per pixel on both axes: a 5 % margin, then the smaller
/// range is expanded about its centre.
pub(crate) fn equal_ranges(
    xr: (f64, f64),
    yr: (f64, f64),
    pw: f64,
    ph: f64,
) -> ((f64, f64), (f64, f64)) {
    let span = (xr.1 - xr.0).max(yr.1 - yr.0);
    let (xr, yr) = if is_degenerate(xr.0, xr.1) && is_degenerate(yr.0, yr.1) {
        // A single point: pad both axes alike so the scale is the same.
        let (x0, x1) = pad_constant(xr.0, xr.1);
        let (y0, y1) = pad_constant(yr.0, yr.1);
        let half = ((x1 - x0).max(y1 - y0)) * 0.5;
        let cx = x0 * 0.5 + x1 * 0.5;
        let cy = y0 * 0.5 + y1 * 0.5;
        ((cx - half, cx + half), (cy - half, cy + half))
    } else {
        let m = span * 0.05;
        ((xr.0 - m, xr.1 + m), (yr.0 - m, yr.1 + m))
    };
    let fallback = (pad_constant(xr.0, xr.1), pad_constant(yr.0, yr.1));
    let (Some(xr), Some(yr)) = (ordered(xr), ordered(yr)) else {
        return fallback;
    };
    let u = ((xr.1 - xr.0) / pw).max((yr.1 - yr.0) / ph);
    let widen = |(lo, hi): (f64, f64), px: f64| {
        let c = lo * 0.5 + hi * 0.5;
        let half = u * px * 0.5;
        (c - half, c + half)
    };
    match (ordered(widen(xr, pw)), ordered(widen(yr, ph))) {
        (Some(x), Some(y)) => (x, y),
        _ => fallback,
    }
}

impl Axis {
    pub(crate) fn unit() -> Axis {
        nice_axis(0.0, 1.0, true)
    }
}

/// The first tick (as a multiple of `step`) and the number of ticks inside `lo..hi`, or
/// covering it when `extend`.
fn tick_span(lo: f64, hi: f64, step: f64, extend: bool) -> (f64, f64) {
    let (a, b) = if extend {
        ((lo / step + 1e-9).floor(), (hi / step - 1e-9).ceil())
    } else {
        ((lo / step - 1e-9).ceil(), (hi / step + 1e-9).floor())
    };
    (a, b - a + 1.0)
}

/// The 1/2/5 × 10^k step giving closest to 5–8 ticks over `lo..hi`.
fn nice_step(lo: f64, hi: f64, extend: bool) -> Option<f64> {
    let span = hi - lo;
    if !(span.is_finite() && span > 0.0) {
        return None;
    }
    let e = (span / 6.0).log10().floor();
    if !e.is_finite() {
        return None;
    }
    let e = e as i32;
    let mut best: Option<(f64, f64)> = None; // (score, step)
    for d in -1..=1 {
        let p = 10f64.powi(e.saturating_add(d));
        for m in [1.0, 2.0, 5.0] {
            let step = m * p;
            if !(step.is_finite() && step > 0.0) {
                continue;
            }
            let (first, count) = tick_span(lo, hi, step, extend);
            if !(first * step).is_finite() || !((first + count - 1.0) * step).is_finite() {
                continue;
            }
            let miss = if count < 5.0 {
                5.0 - count
            } else if count > 8.0 {
                count - 8.0
            } else {
                0.0
            };
            // Inside 5..=8, prefer about 6 ticks; ties go to the larger step (visited later).
            let score = miss * 100.0 + (count - 6.0).abs();
            if best.is_none_or(|(s, _)| score <= s) {
                best = Some((score, step));
            }
        }
    }
    best.map(|(_, step)| step)
}

/// An axis over `lo..hi` with nice ticks; with `extend` the range grows to the outer ticks.
pub(crate) fn nice_axis(lo: f64, hi: f64, extend: bool) -> Axis {
    let Some(step) = nice_step(lo, hi, extend) else {
        let ticks = vec![lo, hi];
        let labels = ticks.iter().map(|&v| format_sig(v)).collect();
        return Axis {
            lo,
            hi,
            ticks,
            labels,
        };
    };
    let (first, count) = tick_span(lo, hi, step, extend);
    let count = count.clamp(0.0, 50.0) as usize;
    let ticks: Vec<f64> = (0..count)
        .map(|i| {
            let v = (first + i as f64) * step;
            if v.abs() < step * 1e-9 { 0.0 } else { v }
        })
        .collect();
    let (lo, hi) = match (extend, ticks.first(), ticks.last()) {
        (true, Some(&a), Some(&b)) if a < b => (a.min(lo), b.max(hi)),
        _ => (lo, hi),
    };
    let labels = format_ticks(&ticks, step);
    Axis {
        lo,
        hi,
        ticks,
        labels,
    }
}
