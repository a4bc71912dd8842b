//! The estimate drawn from the cloud: the densest cluster (1.5 m grid, the best 3×3
//! neighbourhood, the weighted mean of the particles within `cluster_radius_m` of it), not
//! the mean of a multi-modal cloud; its spread is the whole cloud's RMS distance from that
//! mean (at least 0.5 m; the localizer scales it into the 68 % accuracy radius) and its
//! confidence the cluster's share of the weight.

use super::Particle;
use crate::geometry::Vec2;
use alloc::collections::BTreeMap;

/// The densest cluster of a weighted cloud.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Cluster {
    /// The cluster's weighted mean position (m).
    pub mean: Vec2,
    /// The cloud's RMS distance from `mean` (m), at least 0.5.
    pub accuracy_m: f64,
    /// The cluster's share of the weight (0..1).
    pub confidence: f64,
    /// The cloud's weighted mean heading bias (rad) and stride scale.
    pub heading_bias: f64,
    pub scale: f64,
}

/// The densest cluster of `particles` with weights `weights`: the weighted mean of the
/// particles within `radius_m` of the centre of the 1.5 m cell whose 3×3 neighbourhood holds
/// the most weight. `None` for a cloud without weight.
pub(crate) fn densest_cluster(particles: &[Particle], weights: &[f64], radius_m: f64) -> Option<Cluster> {
    let cell = 1.5;
    let ws = weights;
    // One pass for the cloud's bounds and moments: total weight, Σw·d, Σw·|d|² with d
    // the offset from the first particle (small numbers even in a plan with large
    // coordinates; the spread about the cluster's mean follows from them) and Σw·bias.
    let o = particles.first().map_or(Vec2::default(), |q| q.p);
    let (mut lo, mut hi) =
        (Vec2::new(f64::INFINITY, f64::INFINITY), Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY));
    let (mut total, mut sum_d, mut sum_d2, mut sum_bias, mut sum_scale) =
        (0.0, Vec2::default(), 0.0, 0.0, 0.0);
    // Comparisons rather than f64::min/max (which carry NaN rules the bounds do not
    // need: a NaN coordinate leaves them unchanged either way).
    let (mn, mx) = (|a: f64, b: f64| if b < a { b } else { a }, |a: f64, b: f64| if b > a { b } else { a });
    for (q, &w) in particles.iter().zip(ws) {
        lo = Vec2::new(mn(lo.x, q.p.x), mn(lo.y, q.p.y));
        hi = Vec2::new(mx(hi.x, q.p.x), mx(hi.y, q.p.y));
        let d = q.p - o;
        total += w;
        sum_d = sum_d + d * w;
        sum_d2 += w * (d.x * d.x + d.y * d.y);
        sum_bias += w * q.heading_bias;
        sum_scale += w * q.scale;
    }
    if total.is_nan() || total <= 0.0 {
        return None;
    }
    // Weight per 1.5 m cell on a dense grid over the cloud (a sorted map when it is spread
    // over a large area, e.g. right after a global start).
    let inv = 1.0 / cell;
    // Offsets from the cloud's lower corner are never negative: truncation is the floor.
    let key = |p: Vec2| (((p.x - lo.x) * inv) as i64, ((p.y - lo.y) * inv) as i64);
    let (kx, ky) = key(hi);
    // Saturating: a cloud set kilometres wide (a bad start) takes the sorted-map path.
    let (nx, ny) = (kx.saturating_add(1).max(1) as usize, ky.saturating_add(1).max(1) as usize);
    let best: (i64, i64) = if nx.saturating_mul(ny) <= 65_536 {
        // A margin of one empty cell all round: neighbourhoods need no bounds tests.
        let w = nx + 2;
        let mut grid = alloc::vec![0.0f64; w * (ny + 2)];
        for (q, wt) in particles.iter().zip(ws) {
            let (i, j) = key(q.p);
            grid[(j as usize + 1) * w + i as usize + 1] += wt;
        }
        // The 3×3 sums, separably (column triples, then rows of them); the sums of the
        // best candidates are then taken again in one fixed order, so that the chosen
        // cell does not depend on the rounding of the separable sums.
        let mut col = alloc::vec![0.0f64; w * ny];
        for j in 0..ny {
            for i in 0..w {
                col[j * w + i] = grid[j * w + i] + grid[(j + 1) * w + i] + grid[(j + 2) * w + i];
            }
        }
        let box_sum = |i: usize, j: usize| col[j * w + i] + col[j * w + i + 1] + col[j * w + i + 2];
        let occupied = |i: usize, j: usize| grid[(j + 1) * w + i + 1] > 0.0;
        let mut top = f64::NEG_INFINITY;
        for j in 0..ny {
            for i in 0..nx {
                if occupied(i, j) {
                    top = top.max(box_sum(i, j));
                }
            }
        }
        let exact = |i: usize, j: usize| {
            let mut s = 0.0;
            for di in 0..3 {
                for dj in 0..3 {
                    s += grid[(j + dj) * w + i + di];
                }
            }
            s
        };
        // Rounding moves a sum of nine weights (total 1) by far less than this.
        let tol = 1e-9 * total.max(top);
        let mut best = ((0, 0), f64::NEG_INFINITY);
        for j in 0..ny {
            for i in 0..nx {
                if occupied(i, j) && box_sum(i, j) >= top - tol {
                    let s = exact(i, j);
                    if s > best.1 {
                        best = ((i as i64, j as i64), s);
                    }
                }
            }
        }
        best.0
    } else {
        let mut cells: BTreeMap<(i64, i64), f64> = BTreeMap::new();
        for (q, w) in particles.iter().zip(ws) {
            *cells.entry(key(q.p)).or_default() += w;
        }
        let mut best = ((0, 0), f64::NEG_INFINITY);
        for &(i, j) in cells.keys() {
            let s: f64 = (-1..=1)
                .flat_map(|di| (-1..=1).map(move |dj| (i + di, j + dj)))
                .filter_map(|k| cells.get(&k))
                .sum();
            if s > best.1 {
                best = ((i, j), s);
            }
        }
        best.0
    };
    let center = Vec2::new(lo.x + (best.0 as f64 + 0.5) * cell, lo.y + (best.1 as f64 + 0.5) * cell);
    let r2 = radius_m * radius_m;
    let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for (q, &w) in particles.iter().zip(ws) {
        let d = q.p - center;
        if d.x * d.x + d.y * d.y <= r2 {
            sw += w;
            sx += w * q.p.x;
            sy += w * q.p.y;
        }
    }
    if sw <= 0.0 {
        return None;
    }
    let mean = Vec2::new(sx / sw, sy / sw);
    // Σw·|p − mean|² = Σw·|d|² − 2 m·Σw·d + |m|²·Σw with m = mean − o (never below 0 in
    // exact arithmetic).
    let m = mean - o;
    let var = (sum_d2 - 2.0 * (m.x * sum_d.x + m.y * sum_d.y) + (m.x * m.x + m.y * m.y) * total).max(0.0);
    Some(Cluster {
        mean,
        accuracy_m: libm::sqrt(var / total).max(0.5),
        confidence: (sw / total).clamp(0.0, 1.0),
        heading_bias: sum_bias / total,
        scale: sum_scale / total,
    })
}
