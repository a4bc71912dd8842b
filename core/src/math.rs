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

/// e^x for the x ≤ 0 of normalised log-weights (x = log w − max log w), branch-free so a loop
/// over a slice of weights vectorises (`libm::exp` is a call per weight). Within a few ulp of
/// `libm::exp` on [−708, 0]; 0 below −708 (and for −∞: a dead particle), NaN for NaN. Not for
/// x > 0 beyond rounding (no overflow handling).
#[inline]
pub fn exp_nonpositive(x: f64) -> f64 {
    const LOG2E: f64 = core::f64::consts::LOG2_E;
    // ln 2 split into a part with trailing zero bits (k·LN2_HI is exact) and the rest.
    const LN2_HI: f64 = f64::from_bits(0x3FE6_2E42_FEE0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3DEA_39EF_3579_3C76);
    // 1.5·2⁵²: adding it rounds to an integer, which then sits in the low mantissa bits.
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let t = x * LOG2E + SHIFT;
    let k = t - SHIFT;
    let r = (x - k * LN2_HI) - k * LN2_LO;
    // e^r on |r| ≤ ln2/2 by its Taylor series to r¹³ (remainder below 1e-17).
    let mut p = 1.0 / 6_227_020_800.0;
    for c in [
        1.0 / 479_001_600.0,
        1.0 / 39_916_800.0,
        1.0 / 3_628_800.0,
        1.0 / 362_880.0,
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ] {
        p = p * r + c;
    }
    // 2^k from k's bits in t (k ≥ −1021 for x ≥ −708: a normal number).
    let ki = t.to_bits().wrapping_sub(SHIFT.to_bits()) as i64;
    let scale = f64::from_bits((ki.wrapping_add(1023) as u64) << 52);
    if x < -708.0 { 0.0 } else { p * scale }
}

/// Sine and cosine of `x`, for the headings the particle filter turns every particle by on
/// every step: inlined, without `libm::sincos`'s general argument reduction (a call with a
/// branchy reduction that handles any magnitude). |x| ≤ 10⁵ is reduced by π/2 in three parts
/// (Cody–Waite: k·P1 and k·P2 are exact for |k| < 2¹⁷) and evaluated by Taylor polynomials
/// on |r| ≤ π/4 (remainders below 1e-16); anything larger, and NaN/∞, goes to `libm`.
/// Within 1e-15 of `libm::sincos` (tested).
#[inline]
pub fn sincos(x: f64) -> (f64, f64) {
    // (NaN fails every comparison: it goes to libm too.)
    if libm::fabs(x) > 1e5 || x.is_nan() {
        return libm::sincos(x);
    }
    // π/2 = P1 + P2 + P3, P1 and P2 with 33 significant bits (fdlibm's split, by bits).
    const P1: f64 = f64::from_bits(0x3FF9_21FB_5440_0000);
    const P2: f64 = f64::from_bits(0x3DD0_B461_1A60_0000);
    const P3: f64 = f64::from_bits(0x3BA3_198A_2E00_0000);
    // The nearest integer (1.5·2⁵² added and taken away rounds it, no call).
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let k = (x * core::f64::consts::FRAC_2_PI + SHIFT) - SHIFT;
    let r = ((x - k * P1) - k * P2) - k * P3;
    let r2 = r * r;
    // sin r = r (1 − r²/3! + r⁴/5! − …), to r¹⁷; cos r = 1 − r²/2! + r⁴/4! − …, to r¹⁸
    // (Horner in r², highest term first).
    let mut s = 1.0 / 355_687_428_096_000.0;
    for v in [
        -1.0 / 1_307_674_368_000.0,
        1.0 / 6_227_020_800.0,
        -1.0 / 39_916_800.0,
        1.0 / 362_880.0,
        -1.0 / 5_040.0,
        1.0 / 120.0,
        -1.0 / 6.0,
    ] {
        s = s * r2 + v;
    }
    let s = r + r * r2 * s;
    let mut c = -1.0 / 6_402_373_705_728_000.0;
    for v in [
        1.0 / 20_922_789_888_000.0,
        -1.0 / 87_178_291_200.0,
        1.0 / 479_001_600.0,
        -1.0 / 3_628_800.0,
        1.0 / 40_320.0,
        -1.0 / 720.0,
        1.0 / 24.0,
    ] {
        c = c * r2 + v;
    }
    let c = (1.0 - 0.5 * r2) + r2 * r2 * c;
    match (k as i64) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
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
    fn exp_nonpositive_matches_libm() {
        let mut worst = 0.0f64;
        let mut x = 0.0;
        while x > -708.0 {
            for v in [x, libm::nextafter(x, f64::NEG_INFINITY), x * 0.999_999_7] {
                let (a, b) = (exp_nonpositive(v), libm::exp(v));
                worst = worst.max(((a - b) / b).abs());
            }
            x -= 0.000_731 + x.abs() * 1e-4;
        }
        assert!(worst < 1e-15, "relative error {worst:e}");
        assert_eq!(exp_nonpositive(0.0), 1.0);
        assert_eq!(exp_nonpositive(-0.0), 1.0);
        assert_eq!(exp_nonpositive(-709.0), 0.0);
        assert_eq!(exp_nonpositive(f64::NEG_INFINITY), 0.0);
        assert!(exp_nonpositive(f64::NAN).is_nan());
        // Rounding-level positive arguments (log-sum-exp of equal weights).
        assert!((exp_nonpositive(1e-15) - 1.0).abs() < 1e-14);
    }

    #[test]
    fn sincos_matches_libm() {
        let mut worst = 0.0f64;
        let mut x = -1e5;
        while x <= 1e5 {
            for v in [x, x * 1e-5, x * 3.1e-4, libm::nextafter(x * 1e-3, 0.0)] {
                let ((s, c), (ls, lc)) = (sincos(v), libm::sincos(v));
                worst = worst.max((s - ls).abs()).max((c - lc).abs());
            }
            x += 0.731;
        }
        assert!(worst < 1e-15, "error {worst:e}");
        // Multiples of π/2 (quadrant edges), large and odd arguments.
        for k in -8..=8 {
            let v = k as f64 * PI / 2.0;
            let ((s, c), (ls, lc)) = (sincos(v), libm::sincos(v));
            assert!((s - ls).abs() < 1e-15 && (c - lc).abs() < 1e-15, "{v}");
        }
        assert_eq!(sincos(0.0), (0.0, 1.0));
        assert_eq!(sincos(1e6), libm::sincos(1e6));
        assert!(sincos(f64::NAN).0.is_nan() && sincos(f64::INFINITY).1.is_nan());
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
