//! A generic particle filter: any state type, motion and sensor models given as closures.
//!
//! - Weights are kept as logarithms (products of many likelihoods underflow otherwise) and
//!   normalised by log-sum-exp.
//! - Effective sample size 1/Σw² decides resampling (systematic / low-variance resampling when
//!   it drops below a fraction of N).
//! - Mixture-MCL / sensor resetting: [`ParticleFilter::inject`] replaces a share of the
//!   particles by draws from a proposal (e.g. the Wi-Fi likelihood), for recovery after a
//!   wrong convergence or a kidnapping; the augmented-MCL averages ([`ParticleFilter::
//!   observe_likelihood`]) say when.
//! - Deterministic: one seeded Xoshiro256++ generator drives every random draw (a fixed,
//!   documented algorithm, so a seed gives the same stream on every platform and release;
//!   not cryptographic, which a filter does not need, and about twice as fast as ChaCha8).

use alloc::vec::Vec;
use rand::{RngExt, SeedableRng};

pub use crate::random::{FilterRng, gauss, normal, normal_pair};

/// Tuning of the generic filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParticleConfig {
    /// Resample when ESS < this × N.
    pub resample_below: f64,
    /// Smoothing rates of the short- and long-term average likelihood (augmented MCL).
    pub alpha_fast: f64,
    pub alpha_slow: f64,
}

impl Default for ParticleConfig {
    fn default() -> Self {
        ParticleConfig { resample_below: 0.5, alpha_fast: 0.3, alpha_slow: 0.02 }
    }
}

/// The filter.
#[derive(Debug, Clone)]
pub struct ParticleFilter<S> {
    particles: Vec<S>,
    log_w: Vec<f64>,
    /// exp(log_w), valid after `normalise` until the next weight change.
    w: Vec<f64>,
    rng: FilterRng,
    cfg: ParticleConfig,
    w_fast: f64,
    w_slow: f64,
    resamples: u64,
    /// Per particle, the index it was drawn from in the last resampling.
    ancestors: Vec<u32>,
    /// The indices the last injection replaced.
    replaced: Vec<u32>,
}

impl<S: Clone> ParticleFilter<S> {
    /// A filter over `particles` (equal weights), seeded.
    pub fn new(particles: Vec<S>, cfg: ParticleConfig, seed: u64) -> Self {
        let n = particles.len();
        ParticleFilter {
            particles,
            log_w: alloc::vec![0.0; n],
            w: alloc::vec![1.0 / n.max(1) as f64; n],
            rng: FilterRng::seed_from_u64(seed),
            cfg,
            w_fast: 0.0,
            w_slow: 0.0,
            resamples: 0,
            ancestors: Vec::new(),
            replaced: Vec::new(),
        }
    }

    pub fn len(&self) -> usize {
        self.particles.len()
    }

    pub fn is_empty(&self) -> bool {
        self.particles.is_empty()
    }

    pub fn particles(&self) -> &[S] {
        &self.particles
    }

    pub fn rng(&mut self) -> &mut FilterRng {
        &mut self.rng
    }

    pub fn resamples(&self) -> u64 {
        self.resamples
    }

    /// For each particle, the index it was drawn from in the last resampling (empty before
    /// the first). A caller that keeps per-particle data from earlier times (positions at
    /// a measurement's own time, say) follows the cloud's lineage with it.
    pub fn ancestors(&self) -> &[u32] {
        &self.ancestors
    }

    /// The indices of the particles the last injection replaced (empty before the first):
    /// they have no past in the cloud.
    pub fn replaced(&self) -> &[u32] {
        &self.replaced
    }

    /// Replaces every particle (equal weights) — a re-initialisation.
    pub fn reset(&mut self, particles: Vec<S>) {
        self.log_w = alloc::vec![0.0; particles.len()];
        self.w = alloc::vec![1.0 / particles.len().max(1) as f64; particles.len()];
        self.particles = particles;
        self.w_fast = 0.0;
        self.w_slow = 0.0;
        self.ancestors.clear();
        self.replaced.clear();
    }

    /// Moves every particle; the closure returns a log-weight increment (−∞ kills).
    pub fn predict(&mut self, mut motion: impl FnMut(&mut S, &mut FilterRng) -> f64) {
        self.predict_indexed(|_, p, r| motion(p, r));
    }

    /// [`predict`](Self::predict) with each particle's index.
    pub fn predict_indexed(&mut self, mut motion: impl FnMut(usize, &mut S, &mut FilterRng) -> f64) {
        for (i, (p, w)) in self.particles.iter_mut().zip(self.log_w.iter_mut()).enumerate() {
            if *w == f64::NEG_INFINITY {
                continue;
            }
            *w += motion(i, p, &mut self.rng);
        }
    }

    /// Weights every particle by a log-likelihood.
    pub fn update(&mut self, mut loglik: impl FnMut(&S) -> f64) {
        for (p, w) in self.particles.iter().zip(self.log_w.iter_mut()) {
            if *w == f64::NEG_INFINITY {
                continue;
            }
            let l = loglik(p);
            *w += if l.is_nan() { f64::NEG_INFINITY } else { l };
        }
    }

    /// Whether every particle has zero weight.
    pub fn all_dead(&self) -> bool {
        self.log_w.iter().all(|w| *w == f64::NEG_INFINITY)
    }

    /// Normalises the weights (log-sum-exp); returns the log of the total weight before,
    /// `None` when every particle is dead.
    pub fn normalise(&mut self) -> Option<f64> {
        let max = self.log_w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if max == f64::NEG_INFINITY || max.is_nan() {
            return None;
        }
        // One branch-free pass (it vectorises): this exp is most of a step's normalisation.
        self.w.resize(self.log_w.len(), 0.0);
        for (w, lw) in self.w.iter_mut().zip(&self.log_w) {
            *w = crate::math::exp_nonpositive(lw - max);
        }
        let sum: f64 = self.w.iter().sum();
        let lse = max + libm::log(sum);
        let inv = 1.0 / sum;
        for (lw, w) in self.log_w.iter_mut().zip(self.w.iter_mut()) {
            *lw -= lse;
            *w *= inv;
        }
        Some(lse)
    }

    /// Normalised weights (call after [`normalise`](Self::normalise); they are the weights of
    /// that call, a later `predict` or `update` is not reflected until the next one).
    pub fn weights(&self) -> impl Iterator<Item = f64> + '_ {
        self.w.iter().copied()
    }

    /// [`weights`](Self::weights) as a slice, in particle order.
    pub fn weight_slice(&self) -> &[f64] {
        &self.w
    }

    /// Effective sample size of the normalised weights.
    pub fn ess(&self) -> f64 {
        let s2: f64 = self.weights().map(|w| w * w).sum();
        if s2 > 0.0 { 1.0 / s2 } else { 0.0 }
    }

    /// Feeds the mean likelihood of a measurement (the exp of the log total weight change,
    /// per particle) to the augmented-MCL averages.
    pub fn observe_likelihood(&mut self, mean_likelihood: f64) {
        if !(mean_likelihood.is_finite() && mean_likelihood >= 0.0) {
            return;
        }
        if self.w_slow == 0.0 {
            self.w_slow = mean_likelihood;
            self.w_fast = mean_likelihood;
        }
        self.w_fast += self.cfg.alpha_fast * (mean_likelihood - self.w_fast);
        self.w_slow += self.cfg.alpha_slow * (mean_likelihood - self.w_slow);
    }

    /// Share of particles augmented MCL would replace by random ones: max(0, 1 − w_fast/w_slow).
    pub fn injection_share(&self) -> f64 {
        if self.w_slow > 0.0 { (1.0 - self.w_fast / self.w_slow).clamp(0.0, 1.0) } else { 0.0 }
    }

    /// Systematic (low-variance) resampling when the ESS is below the threshold (or
    /// `force`). Returns whether it resampled. Weights must be normalised.
    pub fn resample_if_needed(&mut self, force: bool) -> bool {
        let n = self.particles.len();
        if n == 0 || (!force && self.ess() >= self.cfg.resample_below * n as f64) {
            return false;
        }
        let weights: Vec<f64> = self.weights().collect();
        let step = 1.0 / n as f64;
        let mut u = self.rng.random::<f64>() * step;
        let mut c = weights[0];
        let mut i = 0;
        let mut out = Vec::with_capacity(n);
        self.ancestors.clear();
        for _ in 0..n {
            while u > c && i + 1 < n {
                i += 1;
                c += weights[i];
            }
            out.push(self.particles[i].clone());
            self.ancestors.push(i as u32);
            u += step;
        }
        self.particles = out;
        let lw = -libm::log(n as f64);
        self.log_w.iter_mut().for_each(|w| *w = lw);
        self.w.iter_mut().for_each(|w| *w = step);
        self.resamples += 1;
        true
    }

    /// Replaces `share` of the particles (the lowest-weight ones, ties by index) by draws
    /// from `proposal`, each given the mean weight. Returns how many were replaced.
    pub fn inject(&mut self, share: f64, mut proposal: impl FnMut(&mut FilterRng) -> S) -> usize {
        let n = self.particles.len();
        let k = (libm::round(share.clamp(0.0, 1.0) * n as f64) as usize).min(n);
        self.replaced.clear();
        if k == 0 {
            return 0;
        }
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| self.log_w[a].total_cmp(&self.log_w[b]).then(a.cmp(&b)));
        let mean_w = -libm::log(n as f64);
        for &i in order.iter().take(k) {
            self.particles[i] = proposal(&mut self.rng);
            self.log_w[i] = mean_w;
            self.replaced.push(i as u32);
        }
        self.normalise();
        k
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 1-D random walk observed with Gaussian noise: the filter's mean tracks the truth,
    /// resampling keeps the ESS up, and a seed makes it reproducible.
    #[test]
    fn tracks_a_random_walk_deterministically() {
        let run = |seed: u64| {
            let mut truth_rng = FilterRng::seed_from_u64(99);
            let mut pf = ParticleFilter::new(alloc::vec![0.0f64; 500], ParticleConfig::default(), seed);
            let mut x = 0.0;
            let mut errs = 0.0;
            for _ in 0..200 {
                x += 0.5 * gauss(&mut truth_rng);
                let z = x + 1.0 * gauss(&mut truth_rng);
                pf.predict(|p, r| {
                    *p += 0.5 * gauss(r);
                    0.0
                });
                pf.update(|p| -0.5 * (z - p) * (z - p));
                pf.normalise().unwrap();
                let mean: f64 = pf.particles().iter().zip(pf.weights()).map(|(p, w)| p * w).sum();
                errs += (mean - x).abs();
                pf.resample_if_needed(false);
                assert!(pf.ess() > 50.0);
            }
            (errs / 200.0, pf.particles().to_vec())
        };
        let (err, a) = run(1);
        // The Kalman filter's steady-state error here is about 0.45 (σ ≈ 0.56).
        assert!(err < 0.7, "mean error {err}");
        assert_eq!(a, run(1).1, "same seed, same particles");
        assert_ne!(a, run(2).1);
    }

    /// Each resampled particle is a copy of the one `ancestors` names; `replaced` lists the
    /// particles an injection overwrote.
    #[test]
    fn resampling_and_injection_report_the_lineage() {
        let before: Vec<f64> = (0..50).map(|i| i as f64).collect();
        let mut pf = ParticleFilter::new(before.clone(), ParticleConfig::default(), 3);
        assert!(pf.ancestors().is_empty() && pf.replaced().is_empty());
        pf.update(|p| -0.01 * (p - 30.0) * (p - 30.0));
        pf.normalise().unwrap();
        assert!(pf.resample_if_needed(true));
        let anc = pf.ancestors().to_vec();
        assert_eq!(anc.len(), 50);
        assert!(anc.iter().zip(pf.particles()).all(|(&a, p)| before[a as usize] == *p));
        assert!(anc.iter().any(|&a| anc[a as usize] != a), "an uneven cloud is not copied in place");
        pf.update(|p| -*p);
        pf.normalise().unwrap();
        assert_eq!(pf.inject(0.1, |_| -1.0), 5);
        let rep = pf.replaced().to_vec();
        assert_eq!(rep.len(), 5);
        assert!(rep.iter().all(|&i| pf.particles()[i as usize] == -1.0));
        assert_eq!(pf.inject(0.0, |_| -2.0), 0);
        assert!(pf.replaced().is_empty());
    }

    #[test]
    fn dead_particles_and_injection() {
        let mut pf = ParticleFilter::new((0..10).map(|i| i as f64).collect(), ParticleConfig::default(), 0);
        pf.update(|p| if *p < 5.0 { f64::NEG_INFINITY } else { 0.0 });
        pf.normalise().unwrap();
        assert!((pf.ess() - 5.0).abs() < 1e-9);
        pf.resample_if_needed(true);
        assert!(pf.particles().iter().all(|p| *p >= 5.0));
        pf.update(|_| f64::NEG_INFINITY);
        assert!(pf.all_dead() && pf.normalise().is_none());
        pf.reset(alloc::vec![1.0; 10]);
        pf.normalise().unwrap();
        assert_eq!(pf.inject(0.3, |_| 42.0), 3);
        assert_eq!(pf.particles().iter().filter(|p| **p == 42.0).count(), 3);
        // Augmented MCL: a sudden drop of the likelihood asks for injection.
        for _ in 0..50 {
            pf.observe_likelihood(1.0);
        }
        assert!(pf.injection_share() < 1e-9);
        for _ in 0..5 {
            pf.observe_likelihood(0.01);
        }
        assert!(pf.injection_share() > 0.5);
    }
}
