//! Field lines (thesis app. B, first part): a seen line is measured in the robot frame as its
//! normal form (ρ, α) — the distance of the line from the robot and the direction of its
//! normal — and matched to the field's (infinite) lines by maximum likelihood; the Kalman
//! update uses the analytic Jacobian. A line fixes the distance to it and the heading relative
//! to it, nothing along it.

use super::{FieldDims, Pose};
use crate::filter::kalman::{Gaussian, Matrix, Vector};
use crate::math::wrap_angle;
use alloc::vec::Vec;

/// A field line n·p = c with unit normal n = (cos β, sin β).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldLine {
    pub beta: f64,
    pub c: f64,
    /// Where the painted segment runs, along the line (m): y for lines x = c, x for y = c.
    pub extent: (f64, f64),
}

/// A line percept: distance (m) and normal direction (rad, robot frame) of the line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinePercept {
    pub rho: f64,
    pub alpha: f64,
}

/// The field's long lines: touchlines, goal lines, halfway line, the penalty areas' front
/// lines (their side lines are short and left out).
pub fn field_lines(d: &FieldDims) -> Vec<FieldLine> {
    let (hx, hy) = (d.length / 2.0, d.width / 2.0);
    let pa = d.penalty_area_width / 2.0;
    let x = |c, e| FieldLine { beta: 0.0, c, extent: e };
    let y = |c, e| FieldLine { beta: core::f64::consts::FRAC_PI_2, c, extent: e };
    alloc::vec![
        y(hy, (-hx, hx)),
        y(-hy, (-hx, hx)),
        x(hx, (-hy, hy)),
        x(-hx, (-hy, hy)),
        x(0.0, (-hy, hy)),
        x(hx - d.penalty_area_length, (-pa, pa)),
        x(-(hx - d.penalty_area_length), (-pa, pa))
    ]
}

/// The line as the robot at `pose` sees it, in the representation with ρ ≥ 0.
pub fn measure(pose: &Pose, l: &FieldLine) -> LinePercept {
    let (s, c) = libm::sincos(l.beta);
    let rho = l.c - (c * pose[0] + s * pose[1]);
    let alpha = wrap_angle(l.beta - pose[2]);
    if rho >= 0.0 {
        LinePercept { rho, alpha }
    } else {
        LinePercept { rho: -rho, alpha: wrap_angle(alpha + core::f64::consts::PI) }
    }
}

/// ∂(ρ, α)/∂(x, y, θ) of [`measure`] (away from ρ = 0).
pub fn jacobian(pose: &Pose, l: &FieldLine) -> Matrix<2, 3> {
    let (s, c) = libm::sincos(l.beta);
    let sign = if l.c - (c * pose[0] + s * pose[1]) >= 0.0 { 1.0 } else { -1.0 };
    Matrix::<2, 3>::new(-sign * c, -sign * s, 0.0, 0.0, 0.0, -1.0)
}

/// Line-percept noise: σρ (m) grows with the distance; σα (rad).
pub fn noise(rho: f64) -> Matrix<2, 2> {
    let (sr, sa) = (1.5 * (0.03 + 0.05 * rho), 1.5 * 0.03);
    Matrix::<2, 2>::new(sr * sr, 0.0, 0.0, sa * sa)
}

/// Updates the belief with a line percept's maximum-likelihood line (EKF, analytic Jacobian).
/// Returns whether a line was within `gate` (Mahalanobis², 2 dof).
pub fn update(
    g: &mut Gaussian<3>,
    lines: &[FieldLine],
    z: &LinePercept,
    r: &Matrix<2, 2>,
    gate: f64,
) -> bool {
    let pose: Pose = [g.mean[0], g.mean[1], g.mean[2]];
    let mut best: Option<(f64, FieldLine)> = None;
    for l in lines {
        let p = measure(&pose, l);
        let nu = Vector::<2>::new(z.rho - p.rho, wrap_angle(z.alpha - p.alpha));
        let h = jacobian(&pose, l);
        let Some(si) = (h * g.cov * h.transpose() + r).try_inverse() else { continue };
        let d2 = (nu.transpose() * si * nu)[(0, 0)];
        if best.is_none_or(|b| d2 < b.0) {
            best = Some((d2, *l));
        }
    }
    let Some((d2, l)) = best else { return false };
    if d2 > gate {
        return false;
    }
    let p0 = measure(&pose, &l);
    let zz = Vector::<2>::new(z.rho, p0.alpha + wrap_angle(z.alpha - p0.alpha));
    let h = jacobian(&pose, &l);
    let hf = |x: &Vector<3>| {
        let p = measure(&[x[0], x[1], x[2]], &l);
        Vector::<2>::new(p.rho, p0.alpha + wrap_angle(p.alpha - p0.alpha))
    };
    if g.update_ekf(&zz, hf, &h, r).is_ok() {
        g.mean[2] = wrap_angle(g.mean[2]);
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_jacobians_match_finite_differences() {
        let lines = field_lines(&FieldDims::default());
        for pose in [[1.0, -2.0, 0.3], [-3.0, 1.5, -2.8], [0.4, 0.2, 1.9]] {
            for l in &lines {
                let h = jacobian(&pose, l);
                for k in 0..3 {
                    let e = 1e-6;
                    let (mut a, mut b) = (pose, pose);
                    a[k] += e;
                    b[k] -= e;
                    let (ma, mb) = (measure(&a, l), measure(&b, l));
                    let drho = (ma.rho - mb.rho) / (2.0 * e);
                    let dalpha = wrap_angle(ma.alpha - mb.alpha) / (2.0 * e);
                    assert!(
                        (drho - h[(0, k)]).abs() < 1e-6 && (dalpha - h[(1, k)]).abs() < 1e-6,
                        "{pose:?} {l:?} {k}"
                    );
                }
            }
        }
    }

    /// A line fixes the distance to it and the heading, not the position along it.
    #[test]
    fn a_line_update_corrects_across_the_line_only() {
        let lines = field_lines(&FieldDims::default());
        let truth: Pose = [1.0, 2.0, 0.2];
        let mut g = Gaussian::new(
            Vector::<3>::new(1.3, 2.4, 0.3),
            Matrix::<3, 3>::from_diagonal(&Vector::<3>::new(0.25, 0.25, 0.05)),
        );
        // The top touchline (y = 3) seen exactly.
        let z = measure(&truth, &lines[0]);
        let r = Matrix::<2, 2>::from_diagonal(&Vector::<2>::new(1e-4, 1e-4));
        assert!(update(&mut g, &lines, &z, &r, 11.8));
        assert!((g.mean[1] - truth[1]).abs() < 0.02 && wrap_angle(g.mean[2] - truth[2]).abs() < 0.02);
        assert!((g.mean[0] - 1.3).abs() < 1e-6, "x is not observed by a line along x");
    }
}
