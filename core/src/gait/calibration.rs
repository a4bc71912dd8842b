//! Per-user calibration of the odometry from a walk with known positions (survey taps): the
//! stride scale and a heading offset (magnetic declination plus the floor plan's rotation
//! against magnetic north), as one 2-D similarity fitted to displacement pairs.

use crate::geometry::Vec2;

/// A displacement measured by odometry and the true one over the same interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisplacementPair {
    pub odometry: Vec2,
    pub truth: Vec2,
}

/// Fitted correction: multiply step lengths by `scale`, add `heading_offset_rad` to headings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    pub scale: f64,
    pub heading_offset_rad: f64,
    /// Pairs that carried weight in the fit.
    pub pairs: usize,
    /// Root-mean-square residual of the weighted fit (m).
    pub rms_residual_m: f64,
}

impl Calibration {
    pub const IDENTITY: Calibration =
        Calibration { scale: 1.0, heading_offset_rad: 0.0, pairs: 0, rms_residual_m: 0.0 };

    /// Applies the correction to one odometry displacement.
    pub fn apply(&self, d: Vec2) -> Vec2 {
        let (s, c) = (libm::sin(self.heading_offset_rad), libm::cos(self.heading_offset_rad));
        Vec2::new(self.scale * (c * d.x - s * d.y), self.scale * (s * d.x + c * d.y))
    }
}

/// Least-squares similarity z = scale·e^{jδ} minimising Σ w·|truth − z·odometry|² (complex
/// numbers), with Cauchy weights 1/(1 + (r/k)²), k = `scale_m`, over a few reweighting rounds
/// (iteratively reweighted least squares) so that a few bad intervals (a wrong tap, a magnetic
/// anomaly) do not decide the result. `None` when the
/// pairs carry no displacement.
pub fn fit_similarity(pairs: &[DisplacementPair], scale_m: f64) -> Option<Calibration> {
    let mut w: alloc::vec::Vec<f64> = alloc::vec![1.0; pairs.len()];
    let mut z = (1.0, 0.0);
    for _ in 0..6 {
        let (mut num_re, mut num_im, mut den) = (0.0, 0.0, 0.0);
        for (p, wi) in pairs.iter().zip(&w) {
            let (d, t) = (p.odometry, p.truth);
            // t · conj(d)
            num_re += wi * (t.x * d.x + t.y * d.y);
            num_im += wi * (t.y * d.x - t.x * d.y);
            den += wi * (d.x * d.x + d.y * d.y);
        }
        if den <= 1e-9 {
            return None;
        }
        z = (num_re / den, num_im / den);
        for (p, wi) in pairs.iter().zip(w.iter_mut()) {
            let r = residual(p, z);
            let u = r / scale_m;
            *wi = 1.0 / (1.0 + u * u);
        }
    }
    let (mut ss, mut sw) = (0.0, 0.0);
    for (p, wi) in pairs.iter().zip(&w) {
        let r = residual(p, z);
        ss += wi * r * r;
        sw += wi;
    }
    Some(Calibration {
        scale: libm::sqrt(z.0 * z.0 + z.1 * z.1),
        heading_offset_rad: libm::atan2(z.1, z.0),
        pairs: pairs.len(),
        rms_residual_m: if sw > 0.0 { libm::sqrt(ss / sw) } else { 0.0 },
    })
}

fn residual(p: &DisplacementPair, z: (f64, f64)) -> f64 {
    let (d, t) = (p.odometry, p.truth);
    let (px, py) = (z.0 * d.x - z.1 * d.y, z.0 * d.y + z.1 * d.x);
    libm::sqrt((t.x - px) * (t.x - px) + (t.y - py) * (t.y - py))
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::vec::Vec;

    #[test]
    fn recovers_a_known_similarity_despite_outliers() {
        let (scale, rot) = (0.85, 0.2f64);
        let mut pairs: Vec<DisplacementPair> = (0..40)
            .map(|i| {
                let a = i as f64 * 0.7;
                let d = Vec2::new(5.0 * libm::cos(a), 5.0 * libm::sin(a));
                let t =
                    Calibration { scale, heading_offset_rad: rot, pairs: 0, rms_residual_m: 0.0 }.apply(d);
                DisplacementPair {
                    odometry: d,
                    truth: t + Vec2::new(0.1 * libm::sin(i as f64), 0.1 * libm::cos(i as f64)),
                }
            })
            .collect();
        // Three wild intervals.
        for p in pairs.iter_mut().take(3) {
            p.truth = p.truth + Vec2::new(15.0, -10.0);
        }
        let c = fit_similarity(&pairs, 1.5).unwrap();
        assert!((c.scale - scale).abs() < 0.02, "{c:?}");
        assert!((c.heading_offset_rad - rot).abs() < 0.02, "{c:?}");
        assert!(fit_similarity(&[], 1.5).is_none());
    }
}
