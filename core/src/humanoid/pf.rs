//! The particle-filter baseline of the thesis's comparison (§3.4.3, ch. 7): ~100 particles
//! moved by sampled odometry, each percept scored by its best correspondence with a
//! false-positive floor, lazy resampling (only when the effective sample size drops), sensor
//! resetting from pose candidates of the current image when the short-term average likelihood
//! falls below the long-term one (augmented MCL), and the densest cluster as output.

use super::mht::odometry_noise;
use super::sim::{SIGMA_BEARING, SIGMA_DEPRESSION, SIGMA_IMAGE_PITCH, compose};
use super::{Field, Percept, Pose, pose_candidates, predict};
use crate::filter::particle::{ParticleConfig, ParticleFilter, normal};
use crate::math::wrap_angle;
use alloc::vec::Vec;

#[inline]
fn sq(x: f64) -> f64 {
    x * x
}

/// Likelihood floor of a percept no feature explains (it may be a false positive).
const FALSE_POSITIVE_FLOOR: f64 = 0.05;

/// The baseline filter.
#[derive(Debug, Clone)]
pub struct ParticleLocalizer {
    field: Field,
    lines: Vec<super::lines::FieldLine>,
    pf: ParticleFilter<Pose>,
}

impl ParticleLocalizer {
    pub fn new(field: Field, particles: usize, start: Pose, seed: u64) -> Self {
        let mut pf =
            ParticleFilter::new(alloc::vec![start; particles.max(1)], ParticleConfig::default(), seed);
        pf.predict(|p, r| {
            p[0] += 0.2 * normal(r);
            p[1] += 0.2 * normal(r);
            p[2] = wrap_angle(p[2] + 0.1 * normal(r));
            0.0
        });
        let lines = super::lines::field_lines(&field.dims);
        ParticleLocalizer { field, lines, pf }
    }

    pub fn step(&mut self, odometry: &Pose, percepts: &[Percept]) {
        self.step_with_lines(odometry, percepts, &[]);
    }

    /// One frame with field-line segments too (each scored by its best line, with the same floor).
    pub fn step_with_lines(
        &mut self,
        odometry: &Pose,
        percepts: &[Percept],
        segments: &[super::lines::SegmentPercept],
    ) {
        let vars = (sq(1.5 * SIGMA_BEARING), sq(1.5 * SIGMA_DEPRESSION), sq(SIGMA_IMAGE_PITCH));
        let line_percepts: Vec<(super::lines::LinePercept, [f64; 2])> = segments
            .iter()
            .map(|s| {
                let r = super::lines::segment_noise(s, vars.0, vars.1, vars.2);
                (s.line(), [r[(0, 0)], r[(1, 1)]])
            })
            .collect();
        let q = odometry_noise(odometry);
        let (sx, sr) = (libm::sqrt(q[(0, 0)]), libm::sqrt(q[(2, 2)]));
        self.pf.predict(|p, r| {
            let d =
                [odometry[0] + sx * normal(r), odometry[1] + sx * normal(r), odometry[2] + sr * normal(r)];
            *p = compose(p, &d);
            0.0
        });
        if percepts.is_empty() && line_percepts.is_empty() {
            return;
        }
        let field_lines = &self.lines;
        let (vb, vd) = (sq(1.5 * SIGMA_BEARING), sq(1.5 * SIGMA_DEPRESSION) + sq(SIGMA_IMAGE_PITCH));
        let field = &self.field;
        let prior: Vec<f64> = self.pf.weights().collect();
        let mut lik = Vec::with_capacity(prior.len());
        self.pf.update(|p| {
            let mut ll = 0.0;
            for q in percepts {
                let best = field
                    .of_class(q.class)
                    .map(|f| {
                        let (b, d) = predict(p, f.x, f.y);
                        let (eb, ed) = (wrap_angle(q.bearing - b), q.depression - d);
                        libm::exp(-0.5 * (eb * eb / vb + ed * ed / vd))
                    })
                    .fold(0.0, f64::max);
                ll += libm::log(best.max(FALSE_POSITIVE_FLOOR));
            }
            for (z, r) in &line_percepts {
                let best = field_lines
                    .iter()
                    .map(|l| {
                        let m = super::lines::measure(p, l);
                        let (er, ea) = (z.rho - m.rho, wrap_angle(z.alpha - m.alpha));
                        libm::exp(-0.5 * (er * er / r[0] + ea * ea / r[1]))
                    })
                    .fold(0.0, f64::max);
                ll += libm::log(best.max(FALSE_POSITIVE_FLOOR));
            }
            lik.push(libm::exp(ll / (percepts.len() + line_percepts.len()) as f64));
            ll
        });
        let mean: f64 = prior.iter().zip(&lik).map(|(w, l)| w * l).sum();
        self.pf.observe_likelihood(mean);
        if self.pf.normalise().is_none() {
            return;
        }
        self.pf.resample_if_needed(false);
        let share = self.pf.injection_share();
        if share > 0.1 && percepts.len() >= 2 {
            let cands = pose_candidates(field, &percepts[0], &percepts[1], 0.3);
            if !cands.is_empty() {
                let mut k = 0;
                self.pf.inject(share.min(0.5), |_| {
                    k += 1;
                    cands[k % cands.len()]
                });
            }
        }
    }

    /// The densest cluster: best 3×3 neighbourhood of 0.5 m cells, weighted mean within 0.75 m.
    pub fn estimate(&self) -> Pose {
        let ps = self.pf.particles();
        let ws: Vec<f64> = self.pf.weights().collect();
        let cell = |p: &Pose| (libm::floor(p[0] / 0.5) as i64, libm::floor(p[1] / 0.5) as i64);
        let mut cells: alloc::collections::BTreeMap<(i64, i64), f64> = alloc::collections::BTreeMap::new();
        for (p, w) in ps.iter().zip(&ws) {
            *cells.entry(cell(p)).or_default() += w;
        }
        let best = cells
            .keys()
            .map(|&(i, j)| {
                let s: f64 = (-1..=1)
                    .flat_map(|a| (-1..=1).map(move |b| (i + a, j + b)))
                    .filter_map(|k| cells.get(&k))
                    .sum();
                ((i, j), s)
            })
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map_or((0, 0), |b| b.0);
        let c = ((best.0 as f64 + 0.5) * 0.5, (best.1 as f64 + 0.5) * 0.5);
        let (mut sw, mut sx, mut sy, mut ss, mut sc) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (p, w) in ps.iter().zip(&ws) {
            if libm::hypot(p[0] - c.0, p[1] - c.1) <= 0.75 {
                sw += w;
                sx += w * p[0];
                sy += w * p[1];
                ss += w * libm::sin(p[2]);
                sc += w * libm::cos(p[2]);
            }
        }
        if sw <= 0.0 {
            return ps.first().copied().unwrap_or([0.0; 3]);
        }
        [sx / sw, sy / sw, libm::atan2(ss, sc)]
    }
}
