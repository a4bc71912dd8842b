//! Scoring position estimates against ground truth (docs/design.md, "Evaluation protocol").
//!
//! An estimate is scored at each truth time with the latest estimate at or before that time,
//! so a causal filter is never credited with information from the future.

use crate::event::{PositionEstimate, TimeNs, Waypoint};
use alloc::vec::Vec;
use serde::{Deserialize, Serialize};

/// Percentile `p` in [0, 100] of an ascending slice, linearly interpolated between closest
/// ranks (NumPy's default "linear" method). `None` for an empty slice.
pub fn percentile_sorted(sorted: &[f64], p: f64) -> Option<f64> {
    if sorted.is_empty() || !p.is_finite() {
        return None;
    }
    let rank = (p.clamp(0.0, 100.0) / 100.0) * (sorted.len() - 1) as f64;
    let lo = crate::math::floor(rank) as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    let frac = rank - lo as f64;
    if frac == 0.0 {
        // Exact rank: no interpolation (which would turn an infinite neighbour into NaN).
        return Some(sorted[lo]);
    }
    Some(sorted[lo] + (sorted[hi] - sorted[lo]) * frac)
}

/// Summary statistics of a set of errors (metres).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ErrorStats {
    pub n: usize,
    pub mean_m: f64,
    pub median_m: f64,
    pub p75_m: f64,
    pub p90_m: f64,
    pub max_m: f64,
}

impl ErrorStats {
    /// Statistics of `errors` (non-finite values are ignored); `None` when nothing is left.
    pub fn from_errors(errors: &[f64]) -> Option<ErrorStats> {
        let mut v: Vec<f64> = errors.iter().copied().filter(|e| e.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let n = v.len();
        Some(ErrorStats {
            n,
            mean_m: v.iter().sum::<f64>() / n as f64,
            median_m: percentile_sorted(&v, 50.0)?,
            p75_m: percentile_sorted(&v, 75.0)?,
            p90_m: percentile_sorted(&v, 90.0)?,
            max_m: v[n - 1],
        })
    }
}

/// One truth point and the estimate it was scored against.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScoredPoint {
    pub t_ns: TimeNs,
    pub truth_x_m: f64,
    pub truth_y_m: f64,
    pub est_x_m: f64,
    pub est_y_m: f64,
    pub error_m: f64,
}

/// Scores `estimates` (ascending in time) at each waypoint: the latest estimate with
/// `t <= waypoint.t` is compared with the waypoint. Waypoints before the first estimate are
/// returned in the second value (unscored) rather than silently dropped.
pub fn score_at_waypoints(
    waypoints: &[Waypoint],
    estimates: &[PositionEstimate],
) -> (Vec<ScoredPoint>, usize) {
    let mut scored = Vec::with_capacity(waypoints.len());
    let mut unscored = 0;
    for w in waypoints {
        // Number of estimates with t <= w.t (estimates are sorted by time).
        let k = estimates.partition_point(|e| e.t_ns <= w.t_ns);
        match k.checked_sub(1).map(|i| &estimates[i]) {
            Some(e) => {
                let (dx, dy) = (e.x_m - w.x_m, e.y_m - w.y_m);
                scored.push(ScoredPoint {
                    t_ns: w.t_ns,
                    truth_x_m: w.x_m,
                    truth_y_m: w.y_m,
                    est_x_m: e.x_m,
                    est_y_m: e.y_m,
                    error_m: crate::math::sqrt(dx * dx + dy * dy),
                });
            }
            None => unscored += 1,
        }
    }
    (scored, unscored)
}

/// Whether the estimate scored at each waypoint (the latest with `t <= waypoint.t`, as
/// [`score_at_waypoints`] takes it) is on floor `ordinal`; waypoints before the first estimate
/// are left out, as there.
pub fn floor_at_waypoints(waypoints: &[Waypoint], estimates: &[PositionEstimate], ordinal: i32) -> Vec<bool> {
    waypoints
        .iter()
        .filter_map(|w| {
            let k = estimates.partition_point(|e| e.t_ns <= w.t_ns);
            k.checked_sub(1).map(|i| estimates[i].floor == Some(ordinal))
        })
        .collect()
}

/// The time from which every estimate is on floor `ordinal` (the floor is right and stays
/// right): the first estimate of the final run on that floor; `None` when the last estimate
/// is on another floor or there is none. `estimates` in time order.
pub fn floor_settled(estimates: &[PositionEstimate], ordinal: i32) -> Option<TimeNs> {
    let wrong = estimates.iter().rposition(|e| e.floor != Some(ordinal));
    match wrong {
        Some(i) => estimates.get(i + 1).map(|e| e.t_ns),
        None => estimates.first().map(|e| e.t_ns),
    }
}

/// The first estimate the localizer declared fixed ([`PositionEstimate::fixed`]): the
/// moment an app would first show the position. `estimates` in time order.
pub fn first_fix(estimates: &[PositionEstimate]) -> Option<TimeNs> {
    estimates.iter().find(|e| e.fixed).map(|e| e.t_ns)
}

/// The scored points at or after the fix at `fix_ns` (none without a fix).
pub fn after_fix(points: &[ScoredPoint], fix_ns: Option<TimeNs>) -> &[ScoredPoint] {
    let Some(t) = fix_ns else { return &[] };
    &points[points.partition_point(|p| p.t_ns < t)..]
}

/// The points from the settling on: the longest tail of `points` whose every error is below
/// `threshold_m` (a diagnostic of how a filter converges, measured against the truth, not
/// the fix the localizer declares). `None` if the last point is still above the threshold.
pub fn settled_tail(points: &[ScoredPoint], threshold_m: f64) -> Option<&[ScoredPoint]> {
    // NaN errors count as bad.
    let last_bad = points.iter().rposition(|p| p.error_m.is_nan() || p.error_m >= threshold_m);
    let tail = match last_bad {
        None => points,
        Some(i) => &points[i + 1..],
    };
    (!tail.is_empty()).then_some(tail)
}

/// Settling time: the first scored time after which every error stays below `threshold_m`
/// ([`settled_tail`]), in seconds since `t0_ns`.
pub fn settling_time_s(points: &[ScoredPoint], threshold_m: f64, t0_ns: TimeNs) -> Option<f64> {
    let first_good = settled_tail(points, threshold_m)?.first()?;
    Some((first_good.t_ns - t0_ns) as f64 * 1e-9)
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::vec;

    #[test]
    fn percentiles_match_numpy_linear() {
        // numpy.percentile([1, 2, 3, 4], [0, 25, 50, 75, 90, 100]) = 1, 1.75, 2.5, 3.25, 3.7, 4
        let v = [1.0, 2.0, 3.0, 4.0];
        let want = [(0.0, 1.0), (25.0, 1.75), (50.0, 2.5), (75.0, 3.25), (90.0, 3.7), (100.0, 4.0)];
        for (p, w) in want {
            assert!((percentile_sorted(&v, p).unwrap() - w).abs() < 1e-12, "p{p}");
        }
        assert_eq!(percentile_sorted(&[7.0], 90.0), Some(7.0));
        assert_eq!(percentile_sorted(&[], 50.0), None);
        assert_eq!(percentile_sorted(&[1.0, 3.0, f64::INFINITY], 50.0), Some(3.0));
    }

    #[test]
    fn stats_sort_and_skip_nan() {
        let s = ErrorStats::from_errors(&[5.0, f64::NAN, 1.0, 3.0]).unwrap();
        assert_eq!(s.n, 3);
        assert!((s.mean_m - 3.0).abs() < 1e-12);
        assert!((s.median_m - 3.0).abs() < 1e-12);
        assert!((s.p90_m - 4.6).abs() < 1e-12);
        assert_eq!(s.max_m, 5.0);
        assert!(ErrorStats::from_errors(&[f64::NAN]).is_none());
    }

    fn est(t: i64, x: f64) -> PositionEstimate {
        PositionEstimate {
            floor_probability: None,
            t_ns: t,
            x_m: x,
            y_m: 0.0,
            floor: None,
            heading_world_rad: None,
            accuracy_m: 1.0,
            confidence: 1.0,
            fixed: true,
        }
    }

    #[test]
    fn scoring_is_causal() {
        let wps = [
            Waypoint { t_ns: 5, x_m: 0.0, y_m: 0.0, floor: None },
            Waypoint { t_ns: 10, x_m: 0.0, y_m: 0.0, floor: None },
            Waypoint { t_ns: 15, x_m: 0.0, y_m: 0.0, floor: None },
        ];
        // The estimate at t=11 must not be used for the waypoint at t=10.
        let ests = vec![est(10, 1.0), est(11, 100.0)];
        let (scored, unscored) = score_at_waypoints(&wps, &ests);
        assert_eq!(unscored, 1);
        assert_eq!(scored.len(), 2);
        assert_eq!(scored[0].error_m, 1.0);
        assert_eq!(scored[1].error_m, 100.0);
    }

    #[test]
    fn settling_needs_errors_to_stay_low() {
        let pt = |t: i64, e: f64| ScoredPoint {
            t_ns: t,
            truth_x_m: 0.0,
            truth_y_m: 0.0,
            est_x_m: 0.0,
            est_y_m: 0.0,
            error_m: e,
        };
        let pts = [
            pt(1_000_000_000, 10.0),
            pt(2_000_000_000, 1.0),
            pt(3_000_000_000, 5.0),
            pt(4_000_000_000, 1.0),
            pt(5_000_000_000, 2.0),
        ];
        assert_eq!(settling_time_s(&pts, 3.0, 0), Some(4.0));
        assert_eq!(settling_time_s(&pts[..3], 3.0, 0), None);
        assert_eq!(settling_time_s(&pts[1..2], 3.0, 0), Some(2.0));
        assert_eq!(settling_time_s(&[], 3.0, 0), None);
        let errors = |p: Option<&[ScoredPoint]>| p.map(|p| p.iter().map(|q| q.error_m).collect::<Vec<_>>());
        assert_eq!(errors(settled_tail(&pts, 3.0)), Some(vec![1.0, 2.0]));
        assert_eq!(errors(settled_tail(&pts[1..2], 3.0)), Some(vec![1.0]));
        assert_eq!(errors(settled_tail(&pts[..3], 3.0)), None);
        let nan = [pt(1, 1.0), pt(2, f64::NAN)];
        assert_eq!(errors(settled_tail(&nan, 3.0)), None);
    }

    #[test]
    fn the_fix_is_the_first_estimate_declared_fixed() {
        let e = |t: i64, fixed: bool| PositionEstimate { fixed, ..est(t, 0.0) };
        assert_eq!(first_fix(&[e(1, false), e(2, false), e(3, true), e(4, true)]), Some(3));
        assert_eq!(first_fix(&[e(1, false)]), None);
        assert_eq!(first_fix(&[]), None);
        let pt = |t: i64| ScoredPoint {
            t_ns: t,
            truth_x_m: 0.0,
            truth_y_m: 0.0,
            est_x_m: 0.0,
            est_y_m: 0.0,
            error_m: t as f64,
        };
        let pts = [pt(1), pt(3), pt(5)];
        let ts = |p: &[ScoredPoint]| p.iter().map(|q| q.t_ns).collect::<Vec<_>>();
        assert_eq!(ts(after_fix(&pts, Some(3))), vec![3, 5]);
        assert_eq!(ts(after_fix(&pts, Some(0))), vec![1, 3, 5]);
        assert_eq!(ts(after_fix(&pts, Some(6))), Vec::<i64>::new());
        assert_eq!(ts(after_fix(&pts, None)), Vec::<i64>::new());
    }
}
