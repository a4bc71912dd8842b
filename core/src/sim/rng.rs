//! Seeded randomness for the simulators: ChaCha8 from a `u64` seed, plus Gaussian samples.

use rand::{RngExt, SeedableRng};
pub use rand_chacha::ChaCha8Rng as SimRng;

/// A generator for `seed`; `stream` separates independent sub-streams of one simulation
/// (walker, sensors, Wi-Fi…) so adding draws to one does not shift the others.
pub fn rng(seed: u64, stream: u64) -> SimRng {
    SimRng::seed_from_u64(seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// Uniform in [lo, hi).
pub fn uniform(r: &mut SimRng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * r.random::<f64>()
}

/// Standard normal sample (Box–Muller).
pub fn gauss(r: &mut SimRng) -> f64 {
    let u1 = r.random::<f64>().max(f64::MIN_POSITIVE);
    let u2 = r.random::<f64>();
    crate::math::sqrt(-2.0 * libm::log(u1)) * crate::math::cos(2.0 * core::f64::consts::PI * u2)
}
