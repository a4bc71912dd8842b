//! The sensor-model comparison of thesis §5.1.1.4: the same percepts expressed in Cartesian
//! (x, y in the robot frame), cylindrical (bearing, distance) or spherical (bearing,
//! depression) coordinates, each with a constant noise model in its own coordinates — the usual
//! practice — and applied with an EKF or a UKF. Camera pixels have homogeneous angular noise, so
//! only the spherical model's constant noise is true; the distance error of the others grows
//! with the square of the distance.
//!
//! One Gaussian over the pose, maximum-likelihood correspondence per percept (the field's
//! ambiguity is the same for all models), runs without kidnaps or false positives.

use super::mht::odometry_noise;
use super::sim::{Frame, SIGMA_BEARING, SIGMA_DEPRESSION, SIGMA_IMAGE_PITCH};
use super::{CAMERA_HEIGHT_M, Field, Percept, Pose, percept_point, predict};
use crate::filter::kalman::{Gaussian, Matrix, UnscentedParams, Vector};
use crate::math::wrap_angle;
use alloc::vec::Vec;

/// Coordinates of a point percept.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Coords {
    Cartesian,
    Cylindrical,
    Spherical,
}

/// Constant noise of the Cartesian and cylindrical distance models (m): what a 2° depression
/// error means at about 2 m, a typical viewing distance.
pub const SIGMA_DISTANCE_M: f64 = 0.3;

fn measure(c: Coords, bearing: f64, depression: f64) -> Vector<2> {
    match c {
        Coords::Spherical => Vector::<2>::new(bearing, depression),
        Coords::Cylindrical => Vector::<2>::new(bearing, CAMERA_HEIGHT_M / libm::tan(depression.max(1e-3))),
        Coords::Cartesian => {
            let (x, y) =
                percept_point(&Percept { class: super::FeatureClass::LCrossing, bearing, depression });
            Vector::<2>::new(x, y)
        }
    }
}

fn noise(c: Coords) -> Matrix<2, 2> {
    let sb = 1.5 * SIGMA_BEARING;
    let sd = libm::sqrt(
        (1.5 * SIGMA_DEPRESSION) * (1.5 * SIGMA_DEPRESSION) + SIGMA_IMAGE_PITCH * SIGMA_IMAGE_PITCH,
    );
    match c {
        Coords::Spherical => Matrix::<2, 2>::new(sb * sb, 0.0, 0.0, sd * sd),
        Coords::Cylindrical => Matrix::<2, 2>::new(sb * sb, 0.0, 0.0, SIGMA_DISTANCE_M * SIGMA_DISTANCE_M),
        Coords::Cartesian => Matrix::<2, 2>::identity() * (SIGMA_DISTANCE_M * SIGMA_DISTANCE_M),
    }
}

/// Whether the first component is an angle (residuals wrap).
fn angular(c: Coords) -> bool {
    c != Coords::Cartesian
}

/// Tracks a run with one Gaussian; returns the position error per frame.
pub fn track(field: &Field, start: Pose, frames: &[Frame], coords: Coords, ukf: bool) -> Vec<f64> {
    let mut g = Gaussian::new(
        Vector::<3>::new(start[0], start[1], start[2]),
        Matrix::<3, 3>::from_diagonal(&Vector::<3>::new(0.04, 0.04, 0.02)),
    );
    let up = UnscentedParams::default();
    let r = noise(coords);
    let mut errors = Vec::with_capacity(frames.len());
    for f in frames {
        let d = f.odometry;
        let q = odometry_noise(&d);
        let _ = g.predict_ukf(
            |x| {
                let (s, c) = libm::sincos(x[2]);
                Vector::<3>::new(x[0] + c * d[0] - s * d[1], x[1] + s * d[0] + c * d[1], x[2] + d[2])
            },
            &q,
            &up,
        );
        g.mean[2] = wrap_angle(g.mean[2]);
        for p in &f.percepts {
            update(field, &mut g, p, coords, &r, ukf, &up);
        }
        errors.push(libm::hypot(g.mean[0] - f.truth[0], g.mean[1] - f.truth[1]));
    }
    errors
}

fn update(
    field: &Field,
    g: &mut Gaussian<3>,
    p: &Percept,
    coords: Coords,
    r: &Matrix<2, 2>,
    ukf: bool,
    up: &UnscentedParams,
) {
    let z = measure(coords, p.bearing, p.depression);
    let pose: Pose = [g.mean[0], g.mean[1], g.mean[2]];
    let hz = |x: &Pose, fx: f64, fy: f64| {
        let (b, d) = predict(x, fx, fy);
        measure(coords, b, d)
    };
    let resid = |a: Vector<2>, b: Vector<2>| {
        let mut v = a - b;
        if angular(coords) {
            v[0] = wrap_angle(v[0]);
        }
        v
    };
    let jac = |fx: f64, fy: f64| {
        let mut h = Matrix::<2, 3>::zeros();
        for k in 0..3 {
            let (mut a, mut c) = (pose, pose);
            a[k] += 1e-4;
            c[k] -= 1e-4;
            let dv = resid(hz(&a, fx, fy), hz(&c, fx, fy));
            h[(0, k)] = dv[0] / 2e-4;
            h[(1, k)] = dv[1] / 2e-4;
        }
        h
    };
    let mut best: Option<(f64, f64, f64)> = None;
    for f in field.of_class(p.class) {
        let nu = resid(z, hz(&pose, f.x, f.y));
        let h = jac(f.x, f.y);
        let Some(si) = (h * g.cov * h.transpose() + r).try_inverse() else { continue };
        let d2 = (nu.transpose() * si * nu)[(0, 0)];
        if best.is_none_or(|b| d2 < b.0) {
            best = Some((d2, f.x, f.y));
        }
    }
    let Some((d2, fx, fy)) = best else { return };
    if d2 > 11.8 {
        return;
    }
    let z0 = hz(&pose, fx, fy);
    // Angles unwrapped next to the prediction at the mean.
    let zz = z0 + resid(z, z0);
    let h = |x: &Vector<3>| z0 + resid(hz(&[x[0], x[1], x[2]], fx, fy), z0);
    let ok = if ukf {
        g.update_ukf(&zz, h, r, up).is_ok()
    } else {
        let hm = jac(fx, fy);
        g.update_ekf(&zz, h, &hm, r).is_ok()
    };
    if ok {
        g.mean[2] = wrap_angle(g.mean[2]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::humanoid::FieldDims;
    use crate::humanoid::sim::{RunConfig, run};

    /// §5.1.1.4's finding on three clean runs: spherical beats cylindrical beats Cartesian, and
    /// EKF and UKF differ far less than the coordinate systems do.
    #[test]
    fn spherical_coordinates_are_best_and_matter_more_than_the_filter() {
        let field = Field::new(FieldDims::default());
        let cfg = RunConfig {
            kidnap_every_s: f64::INFINITY,
            false_positive_rate: 0.0,
            false_positive_phase_rate: 0.0,
            seconds: 90.0,
            ..RunConfig::default()
        };
        let mean = |c: Coords, ukf: bool| {
            let mut s = 0.0;
            let mut n = 0;
            for seed in 0..3 {
                let (start, fr) = run(&field, &RunConfig { seed, ..cfg });
                for e in track(&field, start, &fr, c, ukf).into_iter().skip(75) {
                    s += e;
                    n += 1;
                }
            }
            s / n as f64
        };
        let (sph, cyl, car) =
            (mean(Coords::Spherical, true), mean(Coords::Cylindrical, true), mean(Coords::Cartesian, true));
        assert!(sph < cyl && cyl < car, "spherical {sph:.3}, cylindrical {cyl:.3}, cartesian {car:.3}");
        let ekf = mean(Coords::Spherical, false);
        assert!((ekf - sph).abs() < 0.5 * (car - sph), "EKF {ekf:.3} vs UKF {sph:.3}");
    }
}
