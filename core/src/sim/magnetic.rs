//! Indoor magnetic field: the Earth's field plus the distortion of many magnetic dipoles
//! (steel in floors and furniture) and a few strong local sources (cabinets, machines), so that
//! a raw compass is off by tens of degrees in places (thesis fig. 6.5, 6.7).

use crate::geometry::Aabb;
use crate::random::{SimRng, gauss, uniform};
use alloc::vec::Vec;
use nalgebra::Vector3;

/// Parameters of [`MagneticField::indoor`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagneticConfig {
    /// Earth field magnitude (µT).
    pub earth_ut: f64,
    /// Inclination (dip) below horizontal (rad); positive in the northern hemisphere.
    pub inclination_rad: f64,
    /// Declination: angle of magnetic north east of the floor's +y axis (rad).
    pub declination_rad: f64,
    /// Weak dipoles per 100 m² (below the floor).
    pub weak_per_100m2: f64,
    /// Strong local sources per 100 m² (at body height).
    pub strong_per_100m2: f64,
}

impl Default for MagneticConfig {
    fn default() -> Self {
        MagneticConfig {
            earth_ut: 50.0,
            inclination_rad: 60f64.to_radians(),
            declination_rad: 0.0,
            weak_per_100m2: 8.0,
            strong_per_100m2: 1.0,
        }
    }
}

/// One magnetic dipole: position (m, world frame, z up from the floor) and moment (A·m²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dipole {
    pub position: Vector3<f64>,
    pub moment: Vector3<f64>,
}

/// A static field: Earth plus dipoles.
#[derive(Debug, Clone, PartialEq)]
pub struct MagneticField {
    /// Undisturbed Earth field in the world frame (µT).
    pub earth: Vector3<f64>,
    pub dipoles: Vec<Dipole>,
}

/// Height range (m) and moment range (A·m²) of the weak dipoles (steel in the floor slab).
const WEAK_Z_M: (f64, f64) = (-1.0, -0.3);
const WEAK_MOMENT: (f64, f64) = (200.0, 700.0);
/// Strong local sources at body height (cabinets, machines).
const STRONG_Z_M: (f64, f64) = (0.3, 1.5);
const STRONG_MOMENT: (f64, f64) = (150.0, 500.0);

/// Dipoles closer than this are softened (the sources are extended objects, not points).
const CORE_M: f64 = 0.6;

impl MagneticField {
    /// The undisturbed Earth field for the given inclination and declination.
    pub fn earth(cfg: &MagneticConfig) -> Vector3<f64> {
        let (si, ci) = (libm::sin(cfg.inclination_rad), libm::cos(cfg.inclination_rad));
        let (sd, cd) = (libm::sin(cfg.declination_rad), libm::cos(cfg.declination_rad));
        Vector3::new(cfg.earth_ut * ci * sd, cfg.earth_ut * ci * cd, -cfg.earth_ut * si)
    }

    /// A random indoor field over `bounds`.
    pub fn indoor(bounds: Aabb, cfg: &MagneticConfig, rng: &mut SimRng) -> MagneticField {
        let area = bounds.width() * bounds.height();
        let mut dipoles = Vec::new();
        let mut add = |rng: &mut SimRng, z: (f64, f64), m: (f64, f64)| {
            let position = Vector3::new(
                uniform(rng, bounds.min.x, bounds.max.x),
                uniform(rng, bounds.min.y, bounds.max.y),
                uniform(rng, z.0, z.1),
            );
            let dir = Vector3::new(gauss(rng), gauss(rng), gauss(rng));
            let moment = dir.normalize() * uniform(rng, m.0, m.1);
            dipoles.push(Dipole { position, moment });
        };
        for _ in 0..(area / 100.0 * cfg.weak_per_100m2) as usize {
            add(rng, WEAK_Z_M, WEAK_MOMENT);
        }
        for _ in 0..((area / 100.0 * cfg.strong_per_100m2) as usize).max(1) {
            add(rng, STRONG_Z_M, STRONG_MOMENT);
        }
        MagneticField { earth: Self::earth(cfg), dipoles }
    }

    /// Field (µT) at `p` (world frame).
    pub fn at(&self, p: Vector3<f64>) -> Vector3<f64> {
        let mut b = self.earth;
        for d in &self.dipoles {
            let r = p - d.position;
            let r2 = r.norm_squared() + CORE_M * CORE_M;
            let rn = libm::sqrt(r2);
            let rhat = r / rn;
            // µ0/4π = 1e-7 T·m/A = 0.1 µT·m/A.
            b += (rhat * (3.0 * d.moment.dot(&rhat)) - d.moment) * (0.1 / (r2 * rn));
        }
        b
    }

    /// Heading error (rad) of a perfect compass at `p`: angle from the undisturbed horizontal
    /// field to the local one, counter-clockwise positive.
    pub fn heading_anomaly(&self, p: Vector3<f64>) -> f64 {
        let b = self.at(p);
        crate::math::wrap_angle(libm::atan2(b.y, b.x) - libm::atan2(self.earth.y, self.earth.x))
    }
}
