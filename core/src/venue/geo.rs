//! Georeference: a floor frame (x east-ish, y north-ish, metres) to WGS84 longitude and
//! latitude (degrees). An affine map, exact to round-off in both directions: a floor spans at
//! most a few hundred metres, where the ellipsoid's curvature changes the metres per degree by
//! less than a millimetre.

use crate::geometry::Vec2;
use serde::{Deserialize, Serialize};

/// WGS84 semi-major axis (m).
pub const WGS84_A_M: f64 = 6_378_137.0;
/// WGS84 flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;

/// A WGS84 position (degrees).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LonLat {
    pub lon_deg: f64,
    pub lat_deg: f64,
}

/// `[lon, lat] = origin + m · [x, y]`: degrees per metre of the floor frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Georeference {
    /// Where the floor frame's origin lies.
    pub origin: LonLat,
    /// Row 0: degrees of longitude per metre of x and of y; row 1: degrees of latitude.
    pub m: [[f64; 2]; 2],
}

/// Metres per degree of latitude and of longitude at latitude `lat_deg` on the WGS84 ellipsoid
/// (the meridian and prime-vertical radii of curvature).
pub fn metres_per_degree(lat_deg: f64) -> (f64, f64) {
    let e2 = WGS84_F * (2.0 - WGS84_F);
    let (s, c) = crate::math::sincos(lat_deg.to_radians());
    let w = libm::sqrt(1.0 - e2 * s * s);
    let meridian = WGS84_A_M * (1.0 - e2) / (w * w * w);
    let normal = WGS84_A_M / w;
    let per_rad = core::f64::consts::PI / 180.0;
    (meridian * per_rad, normal * c * per_rad)
}

impl Georeference {
    /// A floor frame anchored at `origin`, its +y axis `bearing_rad` clockwise from north
    /// (0: north-up), metres true to scale.
    pub fn from_anchor(origin: LonLat, bearing_rad: f64) -> Georeference {
        let (m_lat, m_lon) = metres_per_degree(origin.lat_deg);
        let (s, c) = crate::math::sincos(bearing_rad);
        // East and north components (m) of the frame's unit x and y.
        let (xe, xn) = (c, -s);
        let (ye, yn) = (s, c);
        Georeference { origin, m: [[xe / m_lon, ye / m_lon], [xn / m_lat, yn / m_lat]] }
    }

    fn det(&self) -> f64 {
        self.m[0][0] * self.m[1][1] - self.m[0][1] * self.m[1][0]
    }

    /// Finite, invertible, and placed on the globe.
    pub fn is_valid(&self) -> bool {
        let finite = self.m.iter().flatten().all(|v| v.is_finite());
        finite
            && self.det().is_normal()
            && (-180.0..=180.0).contains(&self.origin.lon_deg)
            && (-90.0..=90.0).contains(&self.origin.lat_deg)
    }

    pub fn to_wgs84(&self, p: Vec2) -> LonLat {
        LonLat {
            lon_deg: self.origin.lon_deg + self.m[0][0] * p.x + self.m[0][1] * p.y,
            lat_deg: self.origin.lat_deg + self.m[1][0] * p.x + self.m[1][1] * p.y,
        }
    }

    /// The floor-frame point at `ll` (`None` for an invalid georeference).
    pub fn to_floor(&self, ll: LonLat) -> Option<Vec2> {
        let d = self.det();
        if !d.is_normal() {
            return None;
        }
        let (a, b) = (ll.lon_deg - self.origin.lon_deg, ll.lat_deg - self.origin.lat_deg);
        Some(Vec2::new((self.m[1][1] * a - self.m[0][1] * b) / d, (self.m[0][0] * b - self.m[1][0] * a) / d))
    }

    /// The map from this floor's frame to `other`'s: both through WGS84.
    pub fn to_other(&self, other: &Georeference, p: Vec2) -> Option<Vec2> {
        other.to_floor(self.to_wgs84(p))
    }

    /// The frame's +y axis, clockwise from north (rad), and its scale in metres per frame metre
    /// along x and y — what an app needs to turn a heading or a radius into map terms.
    pub fn bearing_and_scale(&self) -> (f64, f64, f64) {
        let (m_lat, m_lon) = metres_per_degree(self.origin.lat_deg);
        let (xe, xn) = (self.m[0][0] * m_lon, self.m[1][0] * m_lat);
        let (ye, yn) = (self.m[0][1] * m_lon, self.m[1][1] * m_lat);
        (libm::atan2(ye, yn), libm::hypot(xe, xn), libm::hypot(ye, yn))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metres_per_degree_matches_the_ellipsoid() {
        // Reference values of the WGS84 ellipsoid at the equator and 45°.
        let (lat0, lon0) = metres_per_degree(0.0);
        assert!((lat0 - 110_574.3).abs() < 0.5, "{lat0}");
        assert!((lon0 - 111_319.5).abs() < 0.5, "{lon0}");
        let (lat45, lon45) = metres_per_degree(45.0);
        assert!((lat45 - 111_132.0).abs() < 1.0, "{lat45}");
        assert!((lon45 - 78_846.8).abs() < 1.0, "{lon45}");
    }

    #[test]
    fn anchor_round_trips_within_a_millimetre() {
        let g = Georeference::from_anchor(LonLat { lon_deg: 120.0755, lat_deg: 30.2925 }, 0.3);
        assert!(g.is_valid());
        for (x, y) in [(0.0, 0.0), (250.0, -40.0), (-3.5, 180.0), (1000.0, 1000.0)] {
            let p = Vec2::new(x, y);
            let q = g.to_floor(g.to_wgs84(p)).unwrap();
            assert!(p.distance(q) < 1e-3, "{p:?} {q:?}");
        }
        let (bearing, sx, sy) = g.bearing_and_scale();
        assert!((bearing - 0.3).abs() < 1e-9 && (sx - 1.0).abs() < 1e-9 && (sy - 1.0).abs() < 1e-9);
        // 100 m north of the origin on a north-up frame is 100 m of meridian arc.
        let n = Georeference::from_anchor(g.origin, 0.0).to_wgs84(Vec2::new(0.0, 100.0));
        let (m_lat, _) = metres_per_degree(g.origin.lat_deg);
        assert!(((n.lat_deg - g.origin.lat_deg) * m_lat - 100.0).abs() < 1e-6);
    }

    #[test]
    fn a_singular_georeference_is_invalid() {
        let g =
            Georeference { origin: LonLat { lon_deg: 0.0, lat_deg: 0.0 }, m: [[1e-5, 2e-5], [2e-5, 4e-5]] };
        assert!(!g.is_valid());
        assert!(g.to_floor(LonLat { lon_deg: 0.0, lat_deg: 0.0 }).is_none());
        let nan = Georeference { m: [[f64::NAN, 0.0], [0.0, 1e-5]], ..g };
        assert!(!nan.is_valid());
    }
}
