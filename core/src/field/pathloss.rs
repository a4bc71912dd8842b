//! A log-distance path-loss mean for a Wi-Fi field: `p₁ − 10·n·log₁₀(max(d, 1 m))`, d the
//! distance to the access point. A GP with a constant mean falls back to that constant within
//! a length scale or two of the survey paths; between and beside the paths (where a third or
//! more of a walk goes) the path-loss mean keeps the fall-off of the signal with distance, and
//! the GP models what is left (walls, shelves, bodies).
//!
//! The fit: the access point's place by a grid search (coarse, then fine around the best
//! node) over the observations' box grown by [`PathLoss::SEARCH_MARGIN_M`]; at each place,
//! `p₁` and `n` by count-weighted least squares, `n` clamped to the given range.

use super::gp::GpData;

/// The fitted mean of one access point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathLoss {
    pub ap: [f64; 2],
    /// RSSI at 1 m (dBm).
    pub p1m_dbm: f64,
    pub exponent: f64,
}

impl PathLoss {
    /// How far outside the observations' box the access point may be (m).
    pub const SEARCH_MARGIN_M: f64 = 5.0;
    /// Nodes of the coarse search (at most).
    const COARSE_NODES: f64 = 400.0;

    /// The mean (dBm) at `p`.
    #[inline]
    pub fn at(&self, p: [f64; 2]) -> f64 {
        self.p1m_dbm - 10.0 * self.exponent * Self::log10_distance(p, self.ap)
    }

    /// log₁₀ of the distance from `p` to `ap`, at least 1 m (from the squared distance: no
    /// square root).
    #[inline]
    fn log10_distance(p: [f64; 2], ap: [f64; 2]) -> f64 {
        let (dx, dy) = (p[0] - ap[0], p[1] - ap[1]);
        0.5 * libm::log10((dx * dx + dy * dy).max(1.0))
    }

    /// The best fit to `data` with the exponent in `exponent` (low, high), and the share of
    /// the data's count-weighted sum of squares about its mean that it leaves; `None` with
    /// fewer than three bins or non-finite data.
    pub fn fit(data: &GpData, exponent: (f64, f64)) -> Option<(PathLoss, f64)> {
        let n = data.len();
        if n < 3 || !data.y.iter().chain(data.x.iter().flatten()).all(|v| v.is_finite()) {
            return None;
        }
        let (sw, sy, syy) = data
            .y
            .iter()
            .zip(&data.counts)
            .fold((0.0, 0.0, 0.0), |(a, b, c), (y, w)| (a + w, b + w * y, c + w * y * y));
        let ss_const = (syy - sy * sy / sw).max(1e-9);
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in &data.x {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k] - Self::SEARCH_MARGIN_M);
                hi[k] = hi[k].max(p[k] + Self::SEARCH_MARGIN_M);
            }
        }
        let area = (hi[0] - lo[0]) * (hi[1] - lo[1]);
        let coarse = libm::sqrt(area / Self::COARSE_NODES).max(1.0);
        let mut best = (f64::INFINITY, PathLoss { ap: lo, p1m_dbm: 0.0, exponent: exponent.0 });
        let search = |x0: f64, x1: f64, y0: f64, y1: f64, step: f64, best: &mut (f64, PathLoss)| {
            let (nx, ny) = (((x1 - x0) / step) as usize + 1, ((y1 - y0) / step) as usize + 1);
            for iy in 0..ny {
                for ix in 0..nx {
                    let ap = [x0 + ix as f64 * step, y0 + iy as f64 * step];
                    if let Some((sse, m)) = Self::fit_at(data, ap, exponent, (sw, sy, syy))
                        && sse < best.0
                    {
                        *best = (sse, m);
                    }
                }
            }
        };
        search(lo[0], hi[0], lo[1], hi[1], coarse, &mut best);
        let c = best.1.ap;
        search(c[0] - coarse, c[0] + coarse, c[1] - coarse, c[1] + coarse, coarse / 4.0, &mut best);
        best.0.is_finite().then(|| (best.1, (best.0 / ss_const).clamp(0.0, 1.0)))
    }

    /// Least squares of `p₁` and `n` with the access point at `ap`: the sum of squares left.
    fn fit_at(
        data: &GpData,
        ap: [f64; 2],
        (n_lo, n_hi): (f64, f64),
        (sw, sy, syy): (f64, f64, f64),
    ) -> Option<(f64, PathLoss)> {
        let (mut sl, mut sll, mut syl) = (0.0, 0.0, 0.0);
        for ((p, y), w) in data.x.iter().zip(&data.y).zip(&data.counts) {
            let l = Self::log10_distance(*p, ap);
            sl += w * l;
            sll += w * l * l;
            syl += w * y * l;
        }
        let det = sw * sll - sl * sl;
        // y = a + b·l with b = −10·n.
        let b = if det > 1e-12 { (sw * syl - sl * sy) / det } else { -10.0 * n_lo };
        let b = b.clamp(-10.0 * n_hi, -10.0 * n_lo);
        let a = (sy - b * sl) / sw;
        let sse = syy - 2.0 * a * sy - 2.0 * b * syl + a * a * sw + 2.0 * a * b * sl + b * b * sll;
        sse.is_finite().then_some((sse.max(0.0), PathLoss { ap, p1m_dbm: a, exponent: -b / 10.0 }))
    }

    /// `data` less this mean at each bin.
    pub fn residuals(&self, data: &GpData) -> GpData {
        GpData {
            x: data.x.clone(),
            y: data.x.iter().zip(&data.y).map(|(p, y)| y - self.at(*p)).collect(),
            counts: data.counts.clone(),
            within_ss: data.within_ss,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::vec::Vec;

    #[test]
    fn the_fit_finds_a_simulated_access_point() {
        let truth = PathLoss { ap: [12.0, 7.0], p1m_dbm: -38.0, exponent: 2.6 };
        // A survey along two corridors, the access point between them, ±1 dB of ripple.
        let x: Vec<[f64; 2]> =
            (0..60).flat_map(|i| [[i as f64 * 0.7, 0.0], [i as f64 * 0.7, 15.0]]).collect();
        let y: Vec<f64> =
            x.iter().enumerate().map(|(i, p)| truth.at(*p) + if i % 3 == 0 { 1.0 } else { -0.5 }).collect();
        let (m, left) = PathLoss::fit(&GpData::from_points(&x, &y), (1.5, 5.0)).expect("a fit");
        assert!(libm::hypot(m.ap[0] - 12.0, m.ap[1] - 7.0) < 2.0, "{m:?}");
        assert!((m.exponent - 2.6).abs() < 0.4, "{m:?}");
        assert!(left < 0.05, "{left}");
        // Between the corridors, where no reading was taken, the mean is the signal's.
        assert!((m.at([20.0, 7.5]) - truth.at([20.0, 7.5])).abs() < 2.0);
        let r = PathLoss::residuals(&m, &GpData::from_points(&x, &y));
        assert!(r.y.iter().all(|v| v.abs() < 3.0));
    }

    #[test]
    fn the_exponent_stays_in_its_range_and_bad_data_gets_no_fit() {
        // A flat field: no fall-off to fit, the exponent sits at its lower bound.
        let x: Vec<[f64; 2]> = (0..30).map(|i| [i as f64, (i % 5) as f64]).collect();
        let flat = GpData::from_points(&x, &alloc::vec![-70.0; 30]);
        let (m, _) = PathLoss::fit(&flat, (1.5, 5.0)).expect("a fit");
        assert_eq!(m.exponent, 1.5, "{m:?}");
        let mut bad = flat.clone();
        bad.y[3] = f64::NAN;
        assert!(PathLoss::fit(&bad, (1.5, 5.0)).is_none());
        assert!(PathLoss::fit(&GpData::from_points(&x[..2], &[-60.0, -61.0]), (1.5, 5.0)).is_none());
    }
}
