//! Where the cloud starts and where recovery looks: a known start drawn around its position,
//! a global start drawn over the floor in proportion to the first informative scan's Wi-Fi
//! likelihood, and the area augmented-MCL injection draws from.

use super::config::PhoneConfig;
use super::wifi::{Lattice, Reading, ReadingsLoglik, lattice_cell, lattice_key, lattice_point, scan_temper};
use super::{Particle, PhoneMaps};
use crate::event::PositionEstimate;
use crate::field::wifi::LatticeAxes;
use crate::filter::particle::{FilterRng, gauss};
use crate::geometry::Vec2;
use alloc::vec::Vec;
use rand::RngExt;

/// A cloud of `cfg.particles` around `p` (m) with spread `sigma_m` (m; a non-positive or
/// non-finite one takes `cfg.start_sigma_m`), every particle inside the plan where one can
/// be found, with the initial heading-bias and stride-scale spreads.
pub(crate) fn draw_start(
    maps: &PhoneMaps,
    cfg: &PhoneConfig,
    rng: &mut FilterRng,
    p: Vec2,
    sigma_m: f64,
) -> Vec<Particle> {
    let n = cfg.particles.max(1);
    let sigma = if sigma_m.is_finite() && sigma_m > 0.0 { sigma_m } else { cfg.start_sigma_m };
    let b = maps.plan.bounds();
    let near = Vec2::new(p.x.clamp(b.min.x, b.max.x), p.y.clamp(b.min.y, b.max.y));
    let reach = (0.25 * (b.max - b.min).norm()).max(sigma);
    (0..n)
        .map(|_| {
            // Twenty draws at σ. A start outside the plan or in a wall (a tap beside the
            // outline, an estimate carried out of it) then draws around its nearest point
            // of the plan's box, widening by a quarter per try up to a quarter of the box's
            // diagonal, so that the cloud starts in the nearest free space instead of
            // where no move can enter the plan.
            let mut q = p;
            let (mut s, mut c) = (sigma, p);
            for k in 0..120 {
                if k >= 20 {
                    (s, c) = ((s * 1.25).min(reach), near);
                }
                q = c + Vec2::new(s * gauss(rng), s * gauss(rng));
                if maps.is_inside(q) {
                    break;
                }
            }
            Particle {
                p: q,
                heading_bias: cfg.bias_init_rad * gauss(rng),
                scale: 1.0 + cfg.scale_init * gauss(rng),
            }
        })
        .collect()
}

/// Draws `n` particles over the floor (or within `near`'s radius of its centre) in
/// proportion to the Wi-Fi likelihood of `readings` (scan correlation `rho`): candidates uniform inside the
/// outline, resampled by likelihood. Empty when no candidate lies inside the plan.
pub(crate) fn sample_from_wifi(
    maps: &PhoneMaps,
    cfg: &PhoneConfig,
    rho: f64,
    rng: &mut FilterRng,
    readings: &[Reading],
    n: usize,
    near: Option<(Vec2, f64)>,
) -> Vec<Particle> {
    let mut b = maps.plan.bounds();
    if let Some((c, r)) = near {
        b = crate::geometry::Aabb {
            min: Vec2::new(b.min.x.max(c.x - r), b.min.y.max(c.y - r)),
            max: Vec2::new(b.max.x.min(c.x + r), b.max.y.min(c.y + r)),
        };
    }
    // Candidates: ten per particle over the floor; within a search disc (at most 15 m or
    // so) two per particle are already dense against the metres over which the Wi-Fi
    // likelihood changes.
    let m = if near.is_some() { (n * 2).clamp(300, 2000) } else { (n * 10).clamp(2000, 50_000) };
    let temper = scan_temper(readings.len(), rho);
    // The likelihood on the lattice of the Wi-Fi update (the centres of its cells):
    // candidates in one cell share its value, so a draw costs one evaluation per occupied
    // cell, not one per candidate (in a 15 m search disc most candidates share a cell; in
    // a draw over a whole mall floor about a quarter do).
    let cell = lattice_cell(cfg.wifi_cell_m);
    let ((kx0, ky0), (kx1, ky1)) = (lattice_key(b.min, cell), lattice_key(b.max, cell));
    let span = |hi: i64, lo: i64| hi.saturating_sub(lo).saturating_add(1).max(0) as usize;
    let (nx, ny) = (span(kx1, kx0), span(ky1, ky0));
    // Each candidate's cell among the distinct cells drawn (`centres`), found through an
    // index per lattice cell of the box (`u32::MAX`: not drawn yet) unless the box is vast
    // (then each candidate has a cell of its own).
    let mut slots =
        if nx.saturating_mul(ny) <= 1 << 20 { alloc::vec![u32::MAX; nx * ny] } else { Vec::new() };
    let mut cands: Vec<(Vec2, f64)> = Vec::with_capacity(m);
    let mut cand_cell: Vec<u32> = Vec::with_capacity(m);
    let mut centres: Vec<Vec2> = Vec::new();
    let mut tries = 0;
    while cands.len() < m && tries < 50 * m {
        tries += 1;
        let p = Vec2::new(
            rng.random_range(b.min.x..b.max.x.max(b.min.x + 1e-9)),
            rng.random_range(b.min.y..b.max.y.max(b.min.y + 1e-9)),
        );
        if !maps.is_inside(p) || near.is_some_and(|(c, r)| p.distance(c) > r) {
            continue;
        }
        let (kx, ky) = lattice_key(p, cell);
        let slot = (!slots.is_empty()).then(|| {
            kx.saturating_sub(kx0).clamp(0, nx as i64 - 1) as usize
                + ky.saturating_sub(ky0).clamp(0, ny as i64 - 1) as usize * nx
        });
        let at = match slot.and_then(|i| slots.get(i)) {
            Some(&c) if c != u32::MAX => c,
            _ => {
                // (At most `m` ≤ 50 000 cells: the index fits.)
                let c = centres.len() as u32;
                centres.push(lattice_point((kx, ky), cell, 0.5));
                if let Some(v) = slot.and_then(|i| slots.get_mut(i)) {
                    *v = c;
                }
                c
            }
        };
        cands.push((p, 0.0));
        cand_cell.push(at);
    }
    // The scan's likelihood at the drawn cells' centres, reading by reading over all of
    // them (one field's grid at a time, as the Wi-Fi update scores a scan), summed per
    // cell in the readings' order: the bits of `readings_loglik` at each centre.
    let mut lattice = Lattice::default();
    lattice.of(&centres);
    let mut axes = LatticeAxes::default();
    let mut sums = alloc::vec![ReadingsLoglik::default(); centres.len()];
    for (k, z, _) in readings {
        let mut acc = sums.iter_mut();
        maps.wifi.fields()[*k].predict_lattice(&lattice.xs, &lattice.ys, &lattice.at, &mut axes, |pr| {
            if let Some(a) = acc.next() {
                a.add(pr, *z, cfg);
            }
        });
    }
    let per_cell: Vec<f64> = sums.iter().map(|a| a.total(cfg)).collect();
    for (c, &at) in cands.iter_mut().zip(&cand_cell) {
        c.1 = temper * per_cell.get(at as usize).copied().unwrap_or(0.0);
    }
    if cands.is_empty() {
        // No candidate inside the plan (a degenerate plan or search area): nothing to draw.
        return Vec::new();
    }
    let max = cands.iter().map(|c| c.1).fold(f64::NEG_INFINITY, f64::max);
    let w: Vec<f64> = cands.iter().map(|c| libm::exp(c.1 - max)).collect();
    let total: f64 = w.iter().sum();
    let step = total / n as f64;
    let mut u = rng.random::<f64>() * step;
    let (mut c, mut i) = (w[0], 0);
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        while u > c && i + 1 < w.len() {
            i += 1;
            c += w[i];
        }
        let jitter = Vec2::new(0.5 * gauss(rng), 0.5 * gauss(rng));
        out.push(Particle {
            p: cands[i].0 + jitter,
            heading_bias: cfg.bias_init_rad * gauss(rng),
            scale: 1.0 + cfg.scale_init * gauss(rng),
        });
        u += step;
    }
    out
}

/// Where recovery injects (centre, radius), `None` for the whole floor. Tracking from a
/// known start, it looks for the walker near the estimate: a far-away place with similar
/// access points is no better explanation than the odometry's error since the start. In
/// global mode it searches the floor until an estimate holds
/// [`PhoneConfig::global_settle_confidence`] of the cloud, and near that estimate while one
/// does.
pub(crate) fn injection_area(cfg: &PhoneConfig, last: Option<PositionEstimate>) -> Option<(Vec2, f64)> {
    let e = last?;
    let settled = cfg.global_settle_confidence > 0.0 && e.confidence >= cfg.global_settle_confidence;
    (cfg.injection_radius_m > 0.0 && (!cfg.global || settled))
        .then(|| (Vec2::new(e.x_m, e.y_m), cfg.injection_radius_m))
}
