//! Seeded randomness for every stochastic component: the filters' generator ([`FilterRng`],
//! Xoshiro256++), the simulators' ([`SimRng`], ChaCha8, with independent sub-streams), and
//! the one set of samplers they draw from: uniform, and standard normal by Box–Muller
//! ([`gauss`]) where a draw is rare (starts, simulators) or by the ziggurat ([`normal`],
//! [`normal_pair`]) on the filters' hot paths.

use rand::{Rng, RngExt, SeedableRng};
pub use rand_chacha::ChaCha8Rng as SimRng;

/// A simulator's generator for `seed`; `stream` separates independent sub-streams of one
/// simulation (walker, sensors, Wi-Fi…) so adding draws to one does not shift the others.
pub fn rng(seed: u64, stream: u64) -> SimRng {
    SimRng::seed_from_u64(seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// Uniform in [lo, hi).
pub fn uniform<R: Rng + ?Sized>(r: &mut R, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * r.random::<f64>()
}

/// The generator every stochastic step of a filter draws from.
pub type FilterRng = rand::rngs::Xoshiro256PlusPlus;

/// Standard normal sample (Box–Muller).
#[inline]
pub fn gauss<R: Rng + ?Sized>(r: &mut R) -> f64 {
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
pub fn normal<R: Rng + ?Sized>(r: &mut R) -> f64 {
    ziggurat(r.next_u64() as u32, r)
}

/// Two independent standard normal samples from one 64-bit draw (see [`normal`]).
#[inline]
pub fn normal_pair<R: Rng + ?Sized>(r: &mut R) -> (f64, f64) {
    let b = r.next_u64();
    (ziggurat(b as u32, r), ziggurat((b >> 32) as u32, r))
}

#[inline(always)]
fn ziggurat<R: Rng + ?Sized>(bits: u32, r: &mut R) -> f64 {
    use ziggurat_tables::{K, W};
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
fn ziggurat_slow<R: Rng + ?Sized>(mut i: usize, mut j: i32, r: &mut R) -> f64 {
    use ziggurat_tables::{F, K, R, W};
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

mod ziggurat_tables;

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::vec::Vec;

    #[test]
    fn ziggurat_tables_match_their_definition() {
        use super::ziggurat_tables::{F, K, R, W, X};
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
        let r0 = super::ziggurat_tables::R;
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
}
