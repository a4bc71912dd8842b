//! The offline batch solution of thesis §4.1.2: low-pass the forward and lateral readings,
//! differentiate, keep the maxima of the change above a threshold (non-maximum suppression):
//! between them the acceleration is taken as constant. The hypothesis H = (ÿ per interval,
//! mounting yaw ψ) — start known, at rest — is fitted by Levenberg–Marquardt to minimise
//! Σ |z − h(x(H))|² (eq. 4.5), with h = R(ψ)·(ÿ, ẏ²c). Dead reckoning (integrating the forward
//! reading twice) is the baseline.

use super::filters::Prepared;
use super::{Track, TrackPos};
use alloc::vec::Vec;
use nalgebra::{DMatrix, DVector};

/// Result of the batch fit.
#[derive(Debug, Clone, PartialEq)]
pub struct OfflineFit {
    /// Interval borders (block indices).
    pub borders: Vec<usize>,
    pub accelerations: Vec<f64>,
    pub yaw_rad: f64,
    /// Distance travelled at the end (m).
    pub final_travelled_m: f64,
    /// Dead reckoning's distance at the end (m).
    pub dead_reckoning_m: f64,
    pub iterations: usize,
}

/// Change points: on each axis the difference between the means of the `w` blocks after and
/// before each instant (a low-pass and a derivative in one: a step detector), summed over the
/// forward and lateral axes; maxima above 2.5× its median (noise alone rarely passes; an extra
/// border only splits an interval, thesis §4.1.2.1), at least `w` blocks apart.
fn segment(p: &Prepared) -> Vec<usize> {
    let w = ((0.4 / p.dt) as usize).max(2);
    let n = p.z.len();
    let mut change = alloc::vec![0.0f64; n];
    for axis in 0..2 {
        let mut prefix = alloc::vec![0.0; n + 1];
        for i in 0..n {
            prefix[i + 1] = prefix[i] + p.z[i][axis];
        }
        for i in w..n.saturating_sub(w) {
            let after = (prefix[i + w] - prefix[i]) / w as f64;
            let before = (prefix[i] - prefix[i - w]) / w as f64;
            change[i] += (after - before).abs();
        }
    }
    let mut sorted = change.clone();
    sorted.sort_by(f64::total_cmp);
    let threshold = 2.5 * sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    let mut borders = Vec::new();
    for i in 0..n {
        let (a, b) = (i.saturating_sub(w), (i + w + 1).min(n));
        if change[i] > threshold
            && change[a..b].iter().all(|&c| c <= change[i])
            && borders.last().is_none_or(|&l| i > l + w)
        {
            borders.push(i);
        }
    }
    borders
}

/// Predicted readings and final distance of hypothesis (`acc` per interval, `yaw`).
#[allow(clippy::too_many_arguments)]
fn simulate(
    track: &Track,
    p: &Prepared,
    borders: &[usize],
    acc: &[f64],
    yaw: f64,
    stride: usize,
    upto: usize,
    out: &mut Vec<f64>,
) -> f64 {
    out.clear();
    let (sy, cy) = libm::sincos(yaw);
    let (mut pos, mut s, mut v) = (TrackPos { seg: 0, offset_m: 0.0 }, 0.0, 0.0f64);
    let mut j = 0;
    for i in 0..upto.min(p.z.len()) {
        while j < borders.len() && i >= borders[j] {
            j += 1;
        }
        let a = acc[j];
        // Conveyors do not run backwards: a hypothesis that brakes past zero stands still.
        let v1 = (v + a * p.dt).max(0.0);
        let ds = 0.5 * (v + v1) * p.dt;
        v = v1;
        pos = track.advance(pos, ds, |_| 0);
        s += ds;
        if i % stride == 0 {
            let lat = v * v * track.curvature(pos);
            out.push(p.z[i][0] - (cy * a - sy * lat));
            out.push(p.z[i][1] - (sy * a + cy * lat));
        }
    }
    s
}

/// Fits the hypothesis; `stride` thins the residuals (every `stride`-th block).
pub fn fit(track: &Track, p: &Prepared, stride: usize) -> OfflineFit {
    let stride = stride.max(1);
    let borders = segment(p);
    // Initial hypothesis: the mean forward reading per interval (what dead reckoning sees).
    let mut acc: Vec<f64> = Vec::with_capacity(borders.len() + 1);
    let mut a0 = 0;
    for b in borders.iter().copied().chain(core::iter::once(p.z.len())) {
        let seg = &p.z[a0..b.max(a0)];
        acc.push(if seg.is_empty() { 0.0 } else { seg.iter().map(|v| v[0]).sum::<f64>() / seg.len() as f64 });
        a0 = b;
    }
    let mut dr_v = 0.0;
    let mut dead_reckoning_m = 0.0;
    for z in &p.z {
        let v1 = dr_v + z[0] * p.dt;
        dead_reckoning_m += 0.5 * (dr_v + v1) * p.dt;
        dr_v = v1;
    }
    let np = acc.len() + 1;
    let mut theta: Vec<f64> = acc.iter().copied().chain(core::iter::once(0.0)).collect();
    let mut iterations = 0;
    // Thesis §4.1.2.1: when dead reckoning starts too far off, build the solution interval by
    // interval — fit the first k intervals on the data up to their end, then add the next.
    for k in 1..=np - 1 {
        let upto = if k <= borders.len() { borders[k - 1] + 1 } else { p.z.len() };
        let free: Vec<usize> = (0..k).chain(core::iter::once(np - 1)).collect();
        iterations +=
            lm(track, p, &borders, &mut theta, &free, stride, upto, if k == np - 1 { 40 } else { 10 });
    }
    let mut r1 = Vec::new();
    let final_travelled_m =
        simulate(track, p, &borders, &theta[..np - 1], theta[np - 1], stride, p.z.len(), &mut r1);
    OfflineFit {
        borders,
        accelerations: theta[..np - 1].to_vec(),
        yaw_rad: theta[np - 1],
        final_travelled_m,
        dead_reckoning_m,
        iterations,
    }
}

/// Levenberg–Marquardt over the parameters `free` of `theta` (accelerations…, yaw), on the
/// residuals of the first `upto` blocks; returns the iterations done.
#[allow(clippy::too_many_arguments)]
fn lm(
    track: &Track,
    p: &Prepared,
    borders: &[usize],
    theta: &mut [f64],
    free: &[usize],
    stride: usize,
    upto: usize,
    max_iter: usize,
) -> usize {
    let np = theta.len();
    let (mut r0, mut r1) = (Vec::new(), Vec::new());
    let cost = |th: &[f64], buf: &mut Vec<f64>| -> f64 {
        simulate(track, p, borders, &th[..np - 1], th[np - 1], stride, upto, buf);
        buf.iter().map(|x| x * x).sum()
    };
    let mut c = cost(theta, &mut r0);
    let mut lambda = 1e-2;
    let nf = free.len();
    let mut it = 0;
    while it < max_iter {
        it += 1;
        let m = r0.len();
        let mut jac = DMatrix::<f64>::zeros(m, nf);
        for (col, &k) in free.iter().enumerate() {
            let mut t = theta.to_vec();
            let h = 1e-5;
            t[k] += h;
            simulate(track, p, borders, &t[..np - 1], t[np - 1], stride, upto, &mut r1);
            for i in 0..m.min(r1.len()) {
                jac[(i, col)] = (r1[i] - r0[i]) / h;
            }
        }
        let jt = jac.transpose();
        let jtj = &jt * &jac;
        let g = &jt * DVector::from_column_slice(&r0);
        let mut improved = false;
        for _ in 0..8 {
            let mut a = jtj.clone();
            for k in 0..nf {
                a[(k, k)] += lambda * (1.0 + jtj[(k, k)]);
            }
            let Some(step) = a.lu().solve(&(-&g)) else { break };
            let mut cand = theta.to_vec();
            for (col, &k) in free.iter().enumerate() {
                cand[k] += step[col];
            }
            let cc = cost(&cand, &mut r1);
            if cc < c {
                theta.copy_from_slice(&cand);
                c = cc;
                core::mem::swap(&mut r0, &mut r1);
                lambda = (lambda * 0.3).max(1e-9);
                improved = true;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    it
}
