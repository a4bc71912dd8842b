//! Online trackers for the conveyor (thesis §4.1.3) on the shared filter toolbox.
//!
//! All run on the 1 kHz data averaged into blocks (`prepare`), with process noise given as the
//! thesis's per-sample σ at 1 kHz and scaled to the block length (σ·√(1000·Δt)), so the same
//! numbers mean the same diffusion per second. The measurement σ is estimated from the data:
//! the vertical axis carries no signal while moving (gravity only), so its robust spread is the
//! noise level.

use super::sim::{Drive, G};
use super::{Track, TrackPos};
use crate::filter::kalman::{Gaussian, Matrix, UnscentedParams, Vector};
use crate::filter::particle::{ParticleConfig, ParticleFilter, normal};
use alloc::vec::Vec;
use rand::RngExt;

/// Calibrated, averaged accelerometer data for the filters.
#[derive(Debug, Clone)]
pub struct Prepared {
    pub dt: f64,
    /// (forward, lateral, vertical) after offset calibration (m/s²).
    pub z: Vec<[f64; 3]>,
    /// Block index where a jolt (vertical spike) was detected first.
    pub disturbance_idx: Option<usize>,
    /// Measurement noise σ of one block (m/s²), estimated from the vertical axis.
    pub sigma: f64,
    /// Samples averaged per block.
    pub block: usize,
}

/// The unit stands still at least this long at the start (s): the offsets come from it.
pub const CALIBRATION_S: f64 = 1.5;

/// Offsets from the stationary start, block averages, jolt detection, noise estimate.
pub fn prepare(d: &Drive, block: usize) -> Prepared {
    let block = block.max(1);
    let n_cal = ((CALIBRATION_S * d.rate_hz) as usize).clamp(1, d.samples.len().max(1));
    let mut off = [0.0f64; 3];
    for s in &d.samples[..n_cal.min(d.samples.len())] {
        for k in 0..3 {
            off[k] += s[k] as f64 / n_cal as f64;
        }
    }
    off[2] -= G;
    let z: Vec<[f64; 3]> = d
        .samples
        .chunks(block)
        .map(|c| {
            let mut m = [0.0; 3];
            for s in c {
                for k in 0..3 {
                    m[k] += (s[k] as f64 - off[k]) / c.len() as f64;
                }
            }
            m
        })
        .collect();
    // Noise: median absolute deviation of the vertical axis after the calibration period.
    let start = n_cal / block;
    let mut dev: Vec<f64> = z.iter().skip(start).map(|v| (v[2] - G).abs()).collect();
    dev.sort_by(f64::total_cmp);
    let sigma = dev.get(dev.len() / 2).map_or(0.5, |m| (m / 0.6745).max(0.02));
    let disturbance_idx = z.iter().position(|v| v[2] - G > 6.0 * sigma);
    Prepared { dt: block as f64 / d.rate_hz, z, disturbance_idx, sigma, block }
}

/// Which tracker.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// State (y, ẏ, ÿ), both horizontal accelerations measured (eqs. 4.1, 4.6).
    Pf3d,
    /// State (y, ẏ), forward acceleration as control, lateral measured (eqs. 4.7, 4.8).
    Pf2d,
    Ukf,
    /// Linearised with the Jacobian of eq. 4.9.
    Ekf,
}

/// What one tracker did on one drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// Thesis's criterion: some hypothesis ends within 1 m of the true final position (for
    /// the Kalman filters: the mean).
    pub success: bool,
    /// |estimate − truth| of the final distance travelled (m).
    pub final_error_m: f64,
    /// Share of the final weight within 1 m of the truth (Kalman: 1 or 0).
    pub weight_near_truth: f64,
    /// Disturbance position from the per-particle histories at the end, and from the belief
    /// at detection time (distance travelled, m).
    pub disturbance_mapped: Option<f64>,
    pub disturbance_at_detection: Option<f64>,
    pub updates: usize,
    /// Final weight on each segment (particle filters).
    pub segment_weights: [f64; 8],
}

#[derive(Debug, Clone, Copy)]
struct Unit {
    pos: TrackPos,
    s: f64,
    v: f64,
    a: f64,
    /// Distance travelled when the disturbance was detected (NaN: not yet).
    mark: f64,
}

/// Runs a particle filter over the drive. `sigma_1khz`: process noise (m/s²) per 1 kHz sample.
pub fn run_pf(
    track: &Track,
    p: &Prepared,
    kind: Kind,
    particles: usize,
    sigma_1khz: f64,
    seed: u64,
    truth_final: f64,
) -> Outcome {
    let n = particles.max(1);
    let start = Unit { pos: TrackPos { seg: 0, offset_m: 0.0 }, s: 0.0, v: 0.0, a: 0.0, mark: f64::NAN };
    let mut pf = ParticleFilter::new(alloc::vec![start; n], ParticleConfig::default(), seed);
    let dt = p.dt;
    let q = sigma_1khz * libm::sqrt(1000.0 * dt);
    let inv_r = 1.0 / (p.sigma * p.sigma);
    let mut at_detection = None;
    for (i, z) in p.z.iter().enumerate() {
        let u = z[0];
        pf.predict(|x, r| {
            let v0 = x.v;
            match kind {
                Kind::Pf3d => {
                    x.a += q * normal(r);
                    x.v += x.a * dt;
                }
                _ => {
                    x.a = u + q * normal(r);
                    x.v += x.a * dt;
                }
            }
            let ds = 0.5 * (v0 + x.v) * dt;
            let pick: f64 = r.random();
            x.pos = track.advance(x.pos, ds, |exits| {
                let mut acc = 0.0;
                for (k, e) in exits.iter().enumerate() {
                    acc += e.probability;
                    if pick < acc {
                        return k;
                    }
                }
                exits.len() - 1
            });
            x.s += ds;
            0.0
        });
        pf.update(|x| {
            let lat = z[1] - x.v * x.v * track.curvature(x.pos);
            match kind {
                Kind::Pf3d => {
                    let fwd = z[0] - x.a;
                    -0.5 * (fwd * fwd + lat * lat) * inv_r
                }
                _ => -0.5 * lat * lat * inv_r,
            }
        });
        if p.disturbance_idx == Some(i) {
            pf.normalise();
            let w: Vec<f64> = pf.weights().collect();
            at_detection = Some(pf.particles().iter().zip(&w).map(|(x, w)| w * x.s).sum::<f64>());
            pf.predict(|x, _| {
                x.mark = x.s;
                0.0
            });
        }
        if pf.normalise().is_none() {
            // Every hypothesis impossible: the filter has lost the unit.
            break;
        }
        pf.resample_if_needed(false);
    }
    pf.normalise();
    let w: Vec<f64> = pf.weights().collect();
    let est: f64 = pf.particles().iter().zip(&w).map(|(x, w)| w * x.s).sum();
    let near: f64 =
        pf.particles().iter().zip(&w).filter(|(x, _)| (x.s - truth_final).abs() < 1.0).map(|(_, w)| w).sum();
    let any = pf.particles().iter().any(|x| (x.s - truth_final).abs() < 1.0);
    let marked: Vec<(f64, f64)> = pf
        .particles()
        .iter()
        .zip(&w)
        .filter(|(x, _)| x.mark.is_finite())
        .map(|(x, w)| (x.mark, *w))
        .collect();
    let mw: f64 = marked.iter().map(|m| m.1).sum();
    let mut segment_weights = [0.0; 8];
    for (x, w) in pf.particles().iter().zip(&w) {
        if x.pos.seg < 8 {
            segment_weights[x.pos.seg] += w;
        }
    }
    Outcome {
        success: any,
        final_error_m: (est - truth_final).abs(),
        weight_near_truth: near,
        disturbance_mapped: (mw > 0.0).then(|| marked.iter().map(|(m, w)| m * w).sum::<f64>() / mw),
        disturbance_at_detection: at_detection,
        updates: p.z.len(),
        segment_weights,
    }
}

/// Runs the UKF or the EKF (state (s, ṡ, s̈), eqs. 4.1 and 4.6) over the drive.
pub fn run_kalman(track: &Track, p: &Prepared, kind: Kind, sigma_1khz: f64, truth_final: f64) -> Outcome {
    let start = TrackPos { seg: 0, offset_m: 0.0 };
    let dt = p.dt;
    let q = sigma_1khz * libm::sqrt(1000.0 * dt);
    let f = Matrix::<3, 3>::new(1.0, dt, 0.5 * dt * dt, 0.0, 1.0, dt, 0.0, 0.0, 1.0);
    let qm = Matrix::<3, 3>::from_diagonal(&Vector::<3>::new(1e-8, 1e-8, q * q));
    let r = Matrix::<2, 2>::identity() * (p.sigma * p.sigma);
    let mut g = Gaussian::new(
        Vector::<3>::zeros(),
        Matrix::<3, 3>::from_diagonal(&Vector::<3>::new(0.01, 0.01, 0.01)),
    );
    let curv = |s: f64| track.curvature(track.along(start, s));
    let h = |x: &Vector<3>| Vector::<2>::new(x[2], x[1] * x[1] * curv(x[0]));
    let up = UnscentedParams::default();
    let mut at_detection = None;
    for (i, z) in p.z.iter().enumerate() {
        let zv = Vector::<2>::new(z[0], z[1]);
        match kind {
            Kind::Ukf => {
                let _ = g.predict_ukf(|x| f * x, &qm, &up);
                let _ = g.update_ukf(&zv, h, &r, &up);
            }
            _ => {
                g.predict_linear(&f, &qm);
                let c = curv(g.mean[0]);
                let jac = Matrix::<2, 3>::new(0.0, 0.0, 1.0, 0.0, 2.0 * g.mean[1] * c, 0.0);
                let _ = g.update_ekf(&zv, h, &jac, &r);
            }
        }
        if p.disturbance_idx == Some(i) {
            at_detection = Some(g.mean[0]);
        }
    }
    let err = (g.mean[0] - truth_final).abs();
    Outcome {
        success: err < 1.0,
        final_error_m: err,
        weight_near_truth: if err < 1.0 { 1.0 } else { 0.0 },
        disturbance_mapped: at_detection,
        disturbance_at_detection: at_detection,
        updates: p.z.len(),
        segment_weights: [0.0; 8],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conveyor::sim::{DriveConfig, drive};
    use crate::conveyor::{Exit, Segment};

    /// A junction after 4 m: straight on (exit 0) or into a left curve (exit 1), each followed
    /// by a straight sink.
    #[allow(clippy::approx_constant)] // a 3.142 m curve segment, as in table 4.1
    fn junction() -> Track {
        let seg = |id, l, c, exits: Vec<Exit>| Segment { id, length_m: l, curvature: c, exits };
        let to = |i| alloc::vec![Exit { to: i, probability: 1.0 }];
        Track {
            segments: alloc::vec![
                seg(
                    1,
                    4.0,
                    0.0,
                    alloc::vec![Exit { to: 1, probability: 0.5 }, Exit { to: 2, probability: 0.5 }]
                ),
                seg(2, 4.0, 0.0, to(3)),
                seg(3, 3.142, 1.0, to(4)),
                seg(4, 6.0, 0.0, alloc::vec![]),
                seg(5, 6.0, 0.0, alloc::vec![]),
            ],
        }
    }

    #[test]
    fn a_unit_taking_the_second_exit_is_tracked_onto_its_branch() {
        let track = junction();
        track.validate().unwrap();
        let mut on_branch = 0;
        for seed in 0..10 {
            let cfg = DriveConfig {
                seed,
                distance_m: 9.0,
                route: [1, 0, 0, 0],
                disturbance_at_m: None,
                ..DriveConfig::default()
            };
            let d = drive(&track, &cfg);
            assert_eq!(d.truth.last().unwrap().pos.seg, 4, "the simulated unit took the curve");
            let p = prepare(&d, 10);
            let o = run_pf(&track, &p, Kind::Pf2d, 500, 0.5, seed, d.truth.last().unwrap().travelled_m);
            // Segment 4 follows the curve (segment 2); segment 3 is the straight-on sink.
            if o.segment_weights[4] + o.segment_weights[2] > 0.8 {
                on_branch += 1;
            }
        }
        assert!(on_branch >= 9, "{on_branch} of 10 drives tracked onto the curved branch");
    }

    #[test]
    fn the_ukf_tracks_and_the_ekf_does_not_on_the_same_drives() {
        let track = Track::table_4_1_loop();
        let (mut ukf, mut ekf) = (0, 0);
        for seed in 0..10 {
            let d = drive(&track, &DriveConfig { seed, ..DriveConfig::default() });
            let p = prepare(&d, 10);
            let truth = d.truth.last().unwrap().travelled_m;
            ukf += run_kalman(&track, &p, Kind::Ukf, 0.03, truth).success as u32;
            ekf += run_kalman(&track, &p, Kind::Ekf, 0.03, truth).success as u32;
        }
        assert!(ukf >= 8 && ekf <= 5, "UKF {ukf}/10, EKF {ekf}/10");
    }

    #[test]
    fn the_jolt_is_detected_and_the_noise_estimated() {
        let track = Track::table_4_1_loop();
        let d = drive(&track, &DriveConfig { seed: 3, ..DriveConfig::default() });
        let p = prepare(&d, 10);
        let (i, _) = d.disturbance.unwrap();
        let k = p.disturbance_idx.unwrap();
        assert!((k as i64 - (i / 10) as i64).abs() <= 2, "detected at block {k}, bump at sample {i}");
        // 1.5 m/s² per sample, averaged over 10: 0.47.
        assert!((p.sigma - 1.5 / 10f64.sqrt()).abs() < 0.08, "sigma {}", p.sigma);
    }
}
