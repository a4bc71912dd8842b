//! Kalman filters over fixed-size states: linear KF steps, the extended KF (models and their
//! Jacobians as closures) and the unscented KF (scaled sigma points, van der Merwe). `N` is
//! the state dimension, `M` the measurement's.

use nalgebra::{SMatrix, SVector};

pub type Vector<const N: usize> = SVector<f64, N>;
pub type Matrix<const R: usize, const C: usize> = SMatrix<f64, R, C>;

/// Why an update was not applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KalmanError {
    /// The innovation covariance (or the state covariance, for sigma points) is not positive
    /// definite: the update is skipped, the belief kept.
    NotPositiveDefinite,
    /// A model returned NaN or infinity.
    NonFinite,
}

/// A Gaussian belief.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gaussian<const N: usize> {
    pub mean: Vector<N>,
    pub cov: Matrix<N, N>,
}

impl<const N: usize> Gaussian<N> {
    pub fn new(mean: Vector<N>, cov: Matrix<N, N>) -> Self {
        Gaussian { mean, cov }
    }

    /// Linear prediction x ← F x (+ its effect already in `f`), P ← F P Fᵀ + Q.
    pub fn predict_linear(&mut self, f: &Matrix<N, N>, q: &Matrix<N, N>) {
        self.mean = f * self.mean;
        self.cov = f * self.cov * f.transpose() + q;
        self.symmetrise();
    }

    /// EKF prediction: x ← f(x), P ← F P Fᵀ + Q with F the Jacobian of f at the old mean.
    pub fn predict_ekf(&mut self, f: impl Fn(&Vector<N>) -> Vector<N>, jac: &Matrix<N, N>, q: &Matrix<N, N>) {
        self.mean = f(&self.mean);
        self.cov = jac * self.cov * jac.transpose() + q;
        self.symmetrise();
    }

    /// EKF (or linear, with `h` linear) update with measurement `z`, predicted measurement
    /// `h(x)`, its Jacobian `jac` at the mean and noise `r`.
    pub fn update_ekf<const M: usize>(
        &mut self,
        z: &Vector<M>,
        h: impl Fn(&Vector<N>) -> Vector<M>,
        jac: &Matrix<M, N>,
        r: &Matrix<M, M>,
    ) -> Result<(), KalmanError> {
        let y = z - h(&self.mean);
        let s = jac * self.cov * jac.transpose() + r;
        let s_inv = s.try_inverse().ok_or(KalmanError::NotPositiveDefinite)?;
        let k = self.cov * jac.transpose() * s_inv;
        let mean = self.mean + k * y;
        if !mean.iter().all(|v| v.is_finite()) {
            return Err(KalmanError::NonFinite);
        }
        // Joseph form: stays symmetric positive semi-definite under rounding.
        let i_kh = Matrix::<N, N>::identity() - k * jac;
        self.cov = i_kh * self.cov * i_kh.transpose() + k * r * k.transpose();
        self.mean = mean;
        self.symmetrise();
        Ok(())
    }

    fn symmetrise(&mut self) {
        self.cov = 0.5 * (self.cov + self.cov.transpose());
    }
}

/// Scaled unscented transform parameters (α spread, β prior knowledge, κ secondary scaling).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnscentedParams {
    pub alpha: f64,
    pub beta: f64,
    pub kappa: f64,
}

impl Default for UnscentedParams {
    /// α = 1, β = 2, κ = 0: sigma points at ±√N standard deviations — wide enough to straddle
    /// a discontinuity in the model (the conveyor's segment transitions), which is the point.
    fn default() -> Self {
        UnscentedParams { alpha: 1.0, beta: 2.0, kappa: 0.0 }
    }
}

/// Sigma points with their mean and covariance weights.
pub type SigmaPoints<const N: usize> =
    (alloc::vec::Vec<Vector<N>>, alloc::vec::Vec<f64>, alloc::vec::Vec<f64>);

/// The 2N+1 sigma points of a belief and their mean and covariance weights.
pub fn sigma_points<const N: usize>(
    g: &Gaussian<N>,
    p: &UnscentedParams,
) -> Result<SigmaPoints<N>, KalmanError> {
    let n = N as f64;
    let lambda = p.alpha * p.alpha * (n + p.kappa) - n;
    let c = g.cov * (n + lambda);
    let l = c.cholesky().ok_or(KalmanError::NotPositiveDefinite)?.l();
    let mut pts = alloc::vec::Vec::with_capacity(2 * N + 1);
    pts.push(g.mean);
    for i in 0..N {
        pts.push(g.mean + l.column(i));
    }
    for i in 0..N {
        pts.push(g.mean - l.column(i));
    }
    let w0m = lambda / (n + lambda);
    let wi = 1.0 / (2.0 * (n + lambda));
    let mut wm = alloc::vec![wi; 2 * N + 1];
    let mut wc = alloc::vec![wi; 2 * N + 1];
    wm[0] = w0m;
    wc[0] = w0m + (1.0 - p.alpha * p.alpha + p.beta);
    Ok((pts, wm, wc))
}

impl<const N: usize> Gaussian<N> {
    /// UKF prediction through the (non-linear) motion `f`.
    pub fn predict_ukf(
        &mut self,
        f: impl Fn(&Vector<N>) -> Vector<N>,
        q: &Matrix<N, N>,
        p: &UnscentedParams,
    ) -> Result<(), KalmanError> {
        let (pts, wm, wc) = sigma_points(self, p)?;
        let moved: alloc::vec::Vec<Vector<N>> = pts.iter().map(&f).collect();
        let mean: Vector<N> = moved.iter().zip(&wm).map(|(x, w)| x * *w).sum();
        let mut cov = *q;
        for (x, w) in moved.iter().zip(&wc) {
            let d = x - mean;
            cov += d * d.transpose() * *w;
        }
        if !mean.iter().all(|v| v.is_finite()) {
            return Err(KalmanError::NonFinite);
        }
        self.mean = mean;
        self.cov = cov;
        self.symmetrise();
        Ok(())
    }

    /// UKF update: the measurement model `h` is sampled at the sigma points, never
    /// differentiated.
    pub fn update_ukf<const M: usize>(
        &mut self,
        z: &Vector<M>,
        h: impl Fn(&Vector<N>) -> Vector<M>,
        r: &Matrix<M, M>,
        p: &UnscentedParams,
    ) -> Result<(), KalmanError> {
        let (pts, wm, wc) = sigma_points(self, p)?;
        let zs: alloc::vec::Vec<Vector<M>> = pts.iter().map(&h).collect();
        let zm: Vector<M> = zs.iter().zip(&wm).map(|(x, w)| x * *w).sum();
        let mut s = *r;
        let mut cxz = Matrix::<N, M>::zeros();
        for ((x, zi), w) in pts.iter().zip(&zs).zip(&wc) {
            let dz = zi - zm;
            s += dz * dz.transpose() * *w;
            cxz += (x - self.mean) * dz.transpose() * *w;
        }
        let s_inv = s.try_inverse().ok_or(KalmanError::NotPositiveDefinite)?;
        let k = cxz * s_inv;
        let mean = self.mean + k * (z - zm);
        if !mean.iter().all(|v| v.is_finite()) {
            return Err(KalmanError::NonFinite);
        }
        self.mean = mean;
        self.cov -= k * s * k.transpose();
        self.symmetrise();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 1-D constant with noisy readings: the Kalman filter is the running mean, in closed
    /// form P_n = 1/(1/P0 + n/R), x_n = P_n (x0/P0 + Σz/R).
    #[test]
    fn kalman_update_matches_the_closed_form() {
        let (p0, r) = (4.0, 0.5);
        let mut g = Gaussian::<1>::new(Vector::<1>::new(1.0), Matrix::<1, 1>::new(p0));
        let zs = [2.0, 2.5, 1.5, 2.2, 1.9];
        for z in zs {
            g.update_ekf(&Vector::<1>::new(z), |x| *x, &Matrix::<1, 1>::identity(), &Matrix::<1, 1>::new(r))
                .unwrap();
        }
        let n = zs.len() as f64;
        let pn = 1.0 / (1.0 / p0 + n / r);
        let xn = pn * (1.0 / p0 + zs.iter().sum::<f64>() / r);
        assert!((g.cov[(0, 0)] - pn).abs() < 1e-12 && (g.mean[0] - xn).abs() < 1e-12);
    }

    /// For linear models the UKF is exact: it must agree with the KF to rounding.
    #[test]
    fn ukf_equals_kf_on_a_linear_model() {
        let f = Matrix::<2, 2>::new(1.0, 0.1, 0.0, 1.0);
        let q = Matrix::<2, 2>::new(0.01, 0.0, 0.0, 0.02);
        let hm = Matrix::<1, 2>::new(1.0, 0.0);
        let r = Matrix::<1, 1>::new(0.3);
        let start = Gaussian::<2>::new(Vector::<2>::new(0.0, 1.0), Matrix::<2, 2>::new(1.0, 0.2, 0.2, 0.5));
        let (mut a, mut b) = (start, start);
        let p = UnscentedParams::default();
        for k in 0..20 {
            let z = Vector::<1>::new(0.1 * k as f64 + 0.05 * ((k * 7 % 5) as f64 - 2.0));
            a.predict_linear(&f, &q);
            a.update_ekf(&z, |x| hm * x, &hm, &r).unwrap();
            b.predict_ukf(|x| f * x, &q, &p).unwrap();
            b.update_ukf(&z, |x| hm * x, &r, &p).unwrap();
        }
        assert!((a.mean - b.mean).norm() < 1e-9, "{} vs {}", a.mean, b.mean);
        assert!((a.cov - b.cov).norm() < 1e-9);
    }
}
