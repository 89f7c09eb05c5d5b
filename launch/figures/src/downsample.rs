//! Bounding the size of a polyline while keeping what is visible at screen resolution.

/// Upper bound on the number of points written into one `<polyline>`.
pub(crate) const MAX_POLYLINE_POINTS: usize = 2000;

/// Pixel columns used for min/max downsampling (at most; fewer on narrow charts).
pub(crate) const MAX_COLUMNS: f64 = 900.0;

/// Keeps, in order, the points at `indices` (sorted, deduplicated).
fn pick(points: &[(f64, f64)], mut indices: Vec<usize>) -> Vec<(f64, f64)> {
    indices.sort_unstable();
    indices.dedup();
    indices
        .iter()
        .filter_map(|&i| points.get(i).copied())
        .collect()
}

/// Indices of the smallest and largest y in `chunk`, offset by `base`.
fn extreme_indices(chunk: &[(f64, f64)], base: usize) -> [usize; 2] {
    let mut lo = 0;
    let mut hi = 0;
    for (i, p) in chunk.iter().enumerate() {
        if chunk.get(lo).is_some_and(|q| p.1 < q.1) {
            lo = i;
        }
        if chunk.get(hi).is_some_and(|q| p.1 > q.1) {
            hi = i;
        }
    }
    [base + lo, base + hi]
}

/// Reduces a pixel-space polyline to at most `max` points (`max` ≥ 4).
///
/// First, each run of consecutive points in the same pixel column (`col_w` px wide) keeps only
/// its min and max, which is exact at screen resolution for time series. If a wandering path
/// still has too many points, equal index chunks keep their min and max.
pub(crate) fn downsample(points: Vec<(f64, f64)>, col_w: f64, max: usize) -> Vec<(f64, f64)> {
    let max = max.max(4);
    if points.len() <= max {
        return points;
    }
    let col = |x: f64| (x / col_w).floor() as i64;
    let mut keep = vec![0, points.len() - 1];
    let mut start = 0;
    while start < points.len() {
        let key = points.get(start).map_or(0, |p| col(p.0));
        let len = points
            .get(start..)
            .unwrap_or_default()
            .iter()
            .take_while(|p| col(p.0) == key)
            .count()
            .max(1);
        let run = points.get(start..start + len).unwrap_or_default();
        keep.extend(extreme_indices(run, start));
        start += len;
    }
    let points = pick(&points, keep);
    if points.len() <= max {
        return points;
    }
    let chunks = (max - 2) / 2;
    let size = points.len().div_ceil(chunks);
    let mut keep = vec![0, points.len() - 1];
    for (k, chunk) in points.chunks(size).enumerate() {
        keep.extend(extreme_indices(chunk, k * size));
    }
    pick(&points, keep)
}
