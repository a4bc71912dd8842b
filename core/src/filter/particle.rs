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
use rand::{Rng, RngExt, SeedableRng};

/// The generator every stochastic step of a filter draws from.
pub type FilterRng = rand::rngs::Xoshiro256PlusPlus;

/// Standard normal sample (Box–Muller).
#[inline]
pub fn gauss(r: &mut FilterRng) -> f64 {
    let u1 = r.random::<f64>().max(f64::MIN_POSITIVE);
    let u2 = r.random::<f64>();
    libm::sqrt(-2.0 * libm::log(u1)) * libm::cos(2.0 * core::f64::consts::PI * u2)
}

/// A standard normal sample by the ziggurat method (128 layers, Marsaglia & Tsang 2000;
/// tables from `scripts/ziggurat_tables.py`, checked against their definition by a test).
/// Inlined, from 32 random bits: 7 pick the layer, 25 give a signed 24-bit uniform, so a
/// 64-bit draw makes two samples ([`normal_pair`]). The filters draw several per particle
/// per step; against `rand_distr::StandardNormal` (one 64-bit draw and a call per sample)
/// it takes a fifth of the instructions. The layer's 24-bit resolution (a step of 2⁻²⁴ of
/// its width) is far below any noise a filter models.
#[inline]
pub fn normal(r: &mut FilterRng) -> f64 {
    ziggurat(r.next_u64() as u32, r)
}

/// Two independent standard normal samples from one 64-bit draw (see [`normal`]).
#[inline]
pub fn normal_pair(r: &mut FilterRng) -> (f64, f64) {
    let b = r.next_u64();
    (ziggurat(b as u32, r), ziggurat((b >> 32) as u32, r))
}

#[inline(always)]
fn ziggurat(bits: u32, r: &mut FilterRng) -> f64 {
    use super::ziggurat_tables::{K, W};
    let i = (bits & 127) as usize;
    // The upper 25 bits as a signed integer: j in [−2²⁴, 2²⁴).
    let j = (bits as i32) >> 7;
    if j.unsigned_abs() < K[i] {
        return j as f64 * W[i];
    }
    ziggurat_slow(i, j, r)
}

/// The ziggurat's rare path (2.8 % of the samples; the top layer's 0.8 % always come here):
/// the base layer's tail beyond R, or a point near a layer's curved edge, accepted against the
/// density itself; a rejection starts over.
#[cold]
fn ziggurat_slow(mut i: usize, mut j: i32, r: &mut FilterRng) -> f64 {
    use super::ziggurat_tables::{F, K, R, W};
    loop {
        let x = j as f64 * W[i];
        if j.unsigned_abs() < K[i] {
            return x;
        }
        if i == 0 {
            // The tail beyond R (Marsaglia's method), on the side of j's sign.
            loop {
                let u1: f64 = r.random::<f64>();
                let u2: f64 = r.random::<f64>();
                let t = -libm::log(1.0 - u1) / R;
                let y = -libm::log(1.0 - u2);
                if y + y >= t * t {
                    return if j < 0 { -(R + t) } else { R + t };
                }
            }
        }
        let y = F[i] + r.random::<f64>() * (F[i + 1] - F[i]);
        if y < libm::exp(-0.5 * x * x) {
            return x;
        }
        let bits = r.next_u64() as u32;
        i = (bits & 127) as usize;
        j = (bits as i32) >> 7;
    }
}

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

    #[test]
    fn ziggurat_tables_match_their_definition() {
        use super::super::ziggurat_tables::{F, K, R, W, X};
        const V: f64 = 9.912_563_035_262_17e-3;
        let f = |x: f64| libm::exp(-0.5 * x * x);
        let mut x = [0.0f64; 129];
        x[0] = V / f(R);
        x[1] = R;
        for i in 1..127 {
            x[i + 1] = libm::sqrt(-2.0 * libm::log(f(x[i]) + V / x[i]));
        }
        // The layers close at the density's peak: the top one reaches f = 1.
        assert!((f(x[127]) + V / x[127] - 1.0).abs() < 1e-9);
        for i in 0..129 {
            assert!((X[i] - x[i]).abs() <= 1e-14 * x[i], "X[{i}]");
            assert!((F[i] - f(x[i])).abs() <= 1e-14, "F[{i}]");
        }
        for i in 0..128 {
            let k = libm::ceil(16_777_216.0 * x[i + 1] / x[i]) as i64;
            assert!((K[i] as i64 - k).abs() <= 1, "K[{i}]");
            assert!((W[i] - x[i] / 16_777_216.0).abs() <= 1e-14 * W[i], "W[{i}]");
        }
    }

    /// Moments, tail shares and the Kolmogorov–Smirnov distance of 400 000 samples (half
    /// from pairs) against the normal CDF; the pair's halves uncorrelated.
    #[test]
    fn ziggurat_samples_are_standard_normal() {
        let mut r = FilterRng::seed_from_u64(7);
        let n = 400_000;
        let mut v = Vec::with_capacity(n);
        let mut cross = 0.0;
        while v.len() < n {
            if v.len() % 4 == 0 {
                let (a, b) = normal_pair(&mut r);
                cross += a * b;
                v.extend([a, b]);
            } else {
                v.push(normal(&mut r));
            }
        }
        let m = v.iter().sum::<f64>() / n as f64;
        let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n as f64;
        let kurt = v.iter().map(|x| libm::pow(x - m, 4.0)).sum::<f64>() / n as f64 / (var * var);
        assert!(m.abs() < 0.008, "mean {m}");
        assert!((var - 1.0).abs() < 0.01, "variance {var}");
        assert!((kurt - 3.0).abs() < 0.05, "kurtosis {kurt}");
        assert!((cross / (n as f64 / 3.0)).abs() < 0.02, "pair correlation");
        // Tails: beyond 2, 3 and the base layer's edge R (the tail sampler).
        for (t, p) in [(2.0, 0.045_500_26), (3.0, 0.002_699_80), (3.442_619_855_899, 0.000_576_0)] {
            let share = v.iter().filter(|x| x.abs() > t).count() as f64 / n as f64;
            let sd = libm::sqrt(p * (1.0 - p) / n as f64);
            assert!((share - p).abs() < 5.0 * sd, "P(|x| > {t}) = {share}, want {p}");
        }
        v.sort_by(f64::total_cmp);
        let cdf = |x: f64| 0.5 * (1.0 + libm::erf(x / core::f64::consts::SQRT_2));
        let ks = v
            .iter()
            .enumerate()
            .map(|(i, x)| {
                (cdf(*x) - i as f64 / n as f64).abs().max((cdf(*x) - (i + 1) as f64 / n as f64).abs())
            })
            .fold(0.0, f64::max);
        // The 1 % critical value is 1.63 / √n.
        assert!(ks < 1.63 / libm::sqrt(n as f64), "KS distance {ks}");
        // The tail sampler alone (the base layer beyond R), against the normal's tail:
        // KS distance of the conditional CDF.
        let r0 = super::super::ziggurat_tables::R;
        let mut tail: Vec<f64> = (0..20_000).map(|_| -ziggurat_slow(0, -(1 << 24), &mut r)).collect();
        tail.sort_by(f64::total_cmp);
        let q0 = 1.0 - cdf(r0);
        let ks_tail = tail
            .iter()
            .enumerate()
            .map(|(i, x)| ((cdf(*x) - cdf(r0)) / q0 - (i as f64 + 0.5) / tail.len() as f64).abs())
            .fold(0.0, f64::max);
        assert!(tail[0] >= r0 && ks_tail < 1.63 / libm::sqrt(tail.len() as f64), "tail KS {ks_tail}");
        // Symmetric: as many negative as positive.
        let neg = v.iter().filter(|x| **x < 0.0).count() as f64 / n as f64;
        assert!((neg - 0.5).abs() < 0.004);
    }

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
