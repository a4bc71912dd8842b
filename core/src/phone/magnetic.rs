//! The magnetic model: the field magnitude over a step, scored against the magnetic map at
//! the particle's point after the step (an orientation-free fingerprint, thesis §6.3).

use crate::field::grid::Quant;
use crate::field::magnetic::MagneticMap;
use crate::geometry::Vec2;
use alloc::vec::Vec;

/// The magnetic magnitude's mean and deviation levels side by side, one pair per node (as
/// f32, exact for the u16 and u8 levels): the motion pass's look-up at every step of every
/// particle reads one array and converts nothing, and gives
/// [`MagneticMap::magnitude`]'s values bit for bit.
#[derive(Debug, Clone)]
pub(crate) struct MagnitudeLevels {
    spec: crate::field::grid::GridSpec,
    levels: Vec<[f32; 2]>,
    /// Value = offset + step · level, of the mean and of the deviation.
    mean: (f32, f32),
    std: (f32, f32),
    noise_var: f64,
}

impl MagnitudeLevels {
    /// `None` when the mean and deviation grids do not share one spec (then the map's own
    /// look-up serves).
    pub(crate) fn of(m: &MagneticMap) -> Option<MagnitudeLevels> {
        let c = &m.components[3];
        let ok = c.mean.spec == c.std.spec && c.mean.is_consistent() && c.std.is_consistent();
        ok.then(|| MagnitudeLevels {
            spec: c.mean.spec,
            levels: c.mean.data.iter().zip(&c.std.data).map(|(a, b)| [a.level(), b.level()]).collect(),
            mean: (c.mean.offset, c.mean.step),
            std: (c.std.offset, c.std.step),
            noise_var: c.hyper.noise_var,
        })
    }

    /// The field magnitude (µT) and the variance of one reading of it (µT²) at `p`.
    #[inline]
    pub(crate) fn at(&self, p: Vec2) -> (f64, f64) {
        let (idx, w) = self.spec.bilinear(p);
        let v = &self.levels;
        let (a, b, c, d) = (v[idx[0]], v[idx[1]], v[idx[2]], v[idx[3]]);
        let lm = w[0] * a[0] + w[1] * b[0] + w[2] * c[0] + w[3] * d[0];
        let ls = w[0] * a[1] + w[1] * b[1] + w[2] * c[1] + w[3] * d[1];
        let s = (self.std.0 + self.std.1 * ls) as f64;
        ((self.mean.0 + self.mean.1 * lm) as f64, s * s + self.noise_var)
    }
}

/// The log-weight of a step whose magnetometer magnitude averaged `z_ut` (µT), for a particle
/// at `at`: a Gaussian of the map's magnitude and variance (at least 1 µT²) raised to
/// `temper`; −∞ where the map gives no number.
#[inline]
pub(crate) fn magnitude_loglik(
    map: &MagneticMap,
    levels: Option<&MagnitudeLevels>,
    at: Vec2,
    z_ut: f64,
    temper: f64,
) -> f64 {
    let (mean, var) = match levels {
        Some(l) => l.at(at),
        None => map.magnitude(at),
    };
    let l = -0.5 * temper * (z_ut - mean) * (z_ut - mean) / var.max(1.0);
    if l.is_nan() { f64::NEG_INFINITY } else { l }
}
