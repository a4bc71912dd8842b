//! Aggregation of scattered observations into small cells for the GP ([`GpData`]).

use super::gp::GpData;
use alloc::collections::BTreeMap;
use alloc::vec::Vec;

#[derive(Debug, Clone, Copy, Default)]
struct Acc {
    sx: f64,
    sy: f64,
    n: f64,
    sum: f64,
    sumsq: f64,
}

/// Bins `(position, value)` observations into square cells of `cell_m`: each bin sits at the
/// centroid of its observations and keeps their mean, count and scatter. Non-finite items are
/// skipped. Bins come out in a fixed order (by cell), so the result is deterministic.
pub fn bin_observations(items: impl IntoIterator<Item = ([f64; 2], f64)>, cell_m: f64) -> GpData {
    let cell = if cell_m.is_finite() && cell_m > 0.0 { cell_m } else { 1.0 };
    let mut cells: BTreeMap<(i64, i64), Acc> = BTreeMap::new();
    for (p, v) in items {
        if !(p[0].is_finite() && p[1].is_finite() && v.is_finite()) {
            continue;
        }
        let key = (libm::floor(p[0] / cell) as i64, libm::floor(p[1] / cell) as i64);
        let a = cells.entry(key).or_default();
        a.sx += p[0];
        a.sy += p[1];
        a.n += 1.0;
        a.sum += v;
        a.sumsq += v * v;
    }
    let mut data = GpData::default();
    let mut within = 0.0;
    for a in cells.values() {
        let mean = a.sum / a.n;
        data.x.push([a.sx / a.n, a.sy / a.n]);
        data.y.push(mean);
        data.counts.push(a.n);
        within += (a.sumsq - a.sum * mean).max(0.0);
    }
    data.within_ss = within;
    data
}

/// Bins with a cell size grown (×1.25 at a time) until there are at most `max_bins` bins.
pub fn bin_at_most(items: &[([f64; 2], f64)], cell_m: f64, max_bins: usize) -> (GpData, f64) {
    let mut cell = cell_m;
    loop {
        let d = bin_observations(items.iter().copied(), cell);
        if d.len() <= max_bins.max(1) || cell > 1e4 {
            return (d, cell);
        }
        cell *= 1.25;
    }
}

/// A deterministic subset of at most `max` bins, evenly spread over the bin order.
pub fn subsample(data: &GpData, max: usize) -> GpData {
    let n = data.len();
    if n <= max || max == 0 {
        return data.clone();
    }
    let idx: Vec<usize> = (0..max).map(|k| k * n / max).collect();
    // Within-bin scatter of the kept bins only (its share by observation count).
    let kept: f64 = idx.iter().map(|&i| data.counts[i]).sum();
    let share = kept / data.observations().max(1.0);
    GpData {
        x: idx.iter().map(|&i| data.x[i]).collect(),
        y: idx.iter().map(|&i| data.y[i]).collect(),
        counts: idx.iter().map(|&i| data.counts[i]).collect(),
        within_ss: data.within_ss * share,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_keep_mean_count_and_scatter() {
        let items = [([0.1, 0.1], 1.0), ([0.2, 0.3], 3.0), ([5.0, 5.0], 7.0), ([f64::NAN, 0.0], 1.0)];
        let d = bin_observations(items, 1.0);
        assert_eq!(d.len(), 2);
        assert_eq!(d.counts, [2.0, 1.0]);
        assert_eq!(d.y, [2.0, 7.0]);
        assert!((d.within_ss - 2.0).abs() < 1e-12);
        assert!((d.x[0][0] - 0.15).abs() < 1e-12);
        let (m, v) = d.moments();
        assert!((m - 11.0 / 3.0).abs() < 1e-12);
        let expect = ((1.0 - m).powi(2) + (3.0 - m).powi(2) + (7.0 - m).powi(2)) / 3.0;
        assert!((v - expect).abs() < 1e-12);
    }

    #[test]
    fn bin_at_most_grows_the_cell() {
        let items: Vec<([f64; 2], f64)> = (0..100).map(|i| ([i as f64 * 0.5, 0.0], i as f64)).collect();
        let (d, cell) = bin_at_most(&items, 0.5, 20);
        assert!(d.len() <= 20 && cell > 0.5);
        assert_eq!(d.observations(), 100.0);
        let s = subsample(&d, 5);
        assert_eq!(s.len(), 5);
    }
}
