//! Float helpers that work without `std` (through `libm`).

/// Standard gravity (m/s²).
pub const G: f64 = 9.80665;

/// Square root.
#[inline]
pub fn sqrt(x: f64) -> f64 {
    libm::sqrt(x)
}

/// Two-argument arc tangent.
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    libm::atan2(y, x)
}

/// Sine.
#[inline]
pub fn sin(x: f64) -> f64 {
    libm::sin(x)
}

/// Cosine.
#[inline]
pub fn cos(x: f64) -> f64 {
    libm::cos(x)
}

/// Absolute value.
#[inline]
pub fn abs(x: f64) -> f64 {
    libm::fabs(x)
}

/// Floor. Exact: through an integer conversion for |x| < 2⁵² (where a float has no
/// fraction bits left beyond that anyway), `libm` otherwise and for NaN/∞. Without SSE4.1
/// (the x86-64 baseline) `libm::floor` is a bit-twiddling function call, and the particle
/// filter floors twice per particle per step.
#[inline]
pub fn floor(x: f64) -> f64 {
    if libm::fabs(x) < 4_503_599_627_370_496.0 {
        let t = x as i64 as f64;
        // (x · 0 keeps the sign of a zero: floor(−0) is −0.)
        if t > x {
            t - 1.0
        } else if t == 0.0 {
            x * 0.0
        } else {
            t
        }
    } else {
        libm::floor(x)
    }
}

/// Wraps an angle to (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = 2.0 * core::f64::consts::PI;
    let mut w = a - two_pi * floor(a / two_pi);
    if w > core::f64::consts::PI {
        w -= two_pi;
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::PI;

    #[test]
    fn floor_matches_libm() {
        let cases =
            [0.0, -0.0, 0.5, -0.5, 1.0, -1.0, 4.5e15, -4.6e15, 1e300, f64::INFINITY, f64::NEG_INFINITY];
        for c in cases {
            assert_eq!(floor(c).to_bits(), libm::floor(c).to_bits(), "{c}");
        }
        assert!(floor(f64::NAN).is_nan());
        // Integers and their float neighbours, fractions, at every scale up to 1e17.
        let mut m = 1e-3;
        while m < 1e17 {
            for k in [1.0, 1.5, 2.0, 3.7, 7.0] {
                let x = m * k;
                for v in [x, -x, libm::round(x), -libm::round(x)] {
                    for w in [libm::nextafter(v, f64::NEG_INFINITY), v, libm::nextafter(v, f64::INFINITY)] {
                        if w != 0.0 {
                            assert_eq!(floor(w), libm::floor(w), "{w}");
                        }
                    }
                }
            }
            m *= 3.1;
        }
    }

    #[test]
    fn wrap_angle_stays_in_range() {
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((wrap_angle(2.0 * PI + 0.1) - 0.1).abs() < 1e-12);
        for i in -100..100 {
            let w = wrap_angle(i as f64 * 0.77);
            assert!(w > -PI && w <= PI);
        }
    }
}
