//! Exact Gaussian-process regression in the plane (thesis §6.2.2): constant mean, squared-
//! exponential kernel plus white noise,
//!
//! ```text
//! f ~ GP(μ, k),   k(x, x') = σf² · exp(−|x − x'|² / (2ℓ²)),   z = f(x) + ε,  ε ~ N(0, σn²)
//! ```
//!
//! Training data may be *binned* ([`GpData`]): observations that share a small cell are kept
//! as their mean, their count c and their within-cell sum of squares. With the field taken as
//! constant inside a cell this is exact — the bin mean has noise σn²/c, and the within-cell
//! scatter enters the marginal likelihood as its own term — so the noise level is still
//! learned from every observation while the kernel matrix is only as large as the number of
//! cells. With one observation per bin it is the textbook GP (Rasmussen & Williams, alg. 2.1),
//! which is what the scikit-learn golden tests check.
//!
//! Hyper-parameters (σf², ℓ, σn²) maximise the log marginal likelihood, with analytic
//! gradients, by a bounded BFGS in log space from several starts. The constant mean is either
//! fixed or estimated (its generalised-least-squares value, which maximises the likelihood for
//! the other hyper-parameters — so the gradient needs no mean term).

use super::FieldError;
use alloc::vec;
use alloc::vec::Vec;
use core::f64::consts::PI;
use nalgebra::{Cholesky, DMatrix, DVector, Dyn};

/// Kernel hyper-parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeHyper {
    /// Signal variance σf².
    pub signal_var: f64,
    /// Length scale ℓ (m).
    pub length_scale_m: f64,
    /// Noise variance σn² of one observation.
    pub noise_var: f64,
}

impl SeHyper {
    fn to_log(self) -> [f64; 3] {
        [libm::log(self.signal_var), libm::log(self.length_scale_m), libm::log(self.noise_var)]
    }
    fn from_log(t: [f64; 3]) -> SeHyper {
        SeHyper { signal_var: libm::exp(t[0]), length_scale_m: libm::exp(t[1]), noise_var: libm::exp(t[2]) }
    }
    fn is_valid(&self) -> bool {
        [self.signal_var, self.length_scale_m, self.noise_var].iter().all(|v| v.is_finite() && *v > 0.0)
    }
}

/// Box bounds of the hyper-parameters (each `(min, max)`, in natural units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpBounds {
    pub signal_var: (f64, f64),
    pub length_scale_m: (f64, f64),
    pub noise_var: (f64, f64),
}

impl GpBounds {
    /// scikit-learn's default bounds (1e-5, 1e5) on every hyper-parameter.
    pub const SKLEARN: GpBounds =
        GpBounds { signal_var: (1e-5, 1e5), length_scale_m: (1e-5, 1e5), noise_var: (1e-5, 1e5) };

    fn log(&self) -> [(f64, f64); 3] {
        let l = |b: (f64, f64)| (libm::log(b.0), libm::log(b.1));
        [l(self.signal_var), l(self.length_scale_m), l(self.noise_var)]
    }
}

/// How the constant mean μ is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MeanMode {
    Fixed(f64),
    /// The generalised-least-squares (maximum-likelihood) estimate for the kernel.
    Estimated,
}

/// Training data: one row per bin.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GpData {
    pub x: Vec<[f64; 2]>,
    /// Mean of the observations in each bin.
    pub y: Vec<f64>,
    /// Observations per bin (≥ 1).
    pub counts: Vec<f64>,
    /// Σ over bins of Σ (z − bin mean)².
    pub within_ss: f64,
}

impl GpData {
    /// Unbinned data: every observation its own bin.
    pub fn from_points(x: &[[f64; 2]], y: &[f64]) -> GpData {
        let n = x.len().min(y.len());
        GpData { x: x[..n].to_vec(), y: y[..n].to_vec(), counts: vec![1.0; n], within_ss: 0.0 }
    }

    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Number of raw observations.
    pub fn observations(&self) -> f64 {
        self.counts.iter().sum()
    }

    /// Count-weighted mean and variance of the raw observations.
    pub fn moments(&self) -> (f64, f64) {
        let n = self.observations();
        if n <= 0.0 {
            return (0.0, 0.0);
        }
        let mean = self.y.iter().zip(&self.counts).map(|(y, c)| y * c).sum::<f64>() / n;
        let between = self.y.iter().zip(&self.counts).map(|(y, c)| c * (y - mean) * (y - mean)).sum::<f64>();
        (mean, (between + self.within_ss) / n)
    }

    fn check(&self) -> Result<(), FieldError> {
        if self.x.is_empty() {
            return Err(FieldError::NoData);
        }
        if self.y.len() != self.x.len() || self.counts.len() != self.x.len() {
            return Err(FieldError::Invalid("GP data columns differ in length"));
        }
        let finite = self.x.iter().all(|p| p[0].is_finite() && p[1].is_finite())
            && self.y.iter().all(|v| v.is_finite())
            && self.counts.iter().all(|c| c.is_finite() && *c >= 1.0)
            && self.within_ss.is_finite()
            && self.within_ss >= 0.0;
        if !finite {
            return Err(FieldError::Invalid("GP data must be finite, counts ≥ 1"));
        }
        Ok(())
    }
}

/// The log marginal likelihood at some hyper-parameters, its gradient with respect to
/// (log σf², log ℓ, log σn²) and the mean used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lml {
    pub value: f64,
    pub grad_log: [f64; 3],
    pub mean: f64,
}

fn sq_dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
    dx * dx + dy * dy
}

/// Cholesky factor of `k`, adding diagonal jitter (from 1e-10 up to 1e-4 of the mean
/// diagonal) when the matrix is numerically not positive definite. Returns the jitter used.
pub fn cholesky_with_jitter(k: DMatrix<f64>) -> Result<(Cholesky<f64, Dyn>, f64), FieldError> {
    let n = k.nrows();
    if n == 0 {
        return Err(FieldError::NoData);
    }
    let scale = (0..n).map(|i| k[(i, i)]).sum::<f64>() / n as f64;
    if !scale.is_finite() || scale <= 0.0 {
        return Err(FieldError::NotPositiveDefinite);
    }
    if let Some(c) = Cholesky::new(k.clone()) {
        return Ok((c, 0.0));
    }
    let mut jitter = 1e-10 * scale;
    while jitter <= 1e-4 * scale {
        let mut kj = k.clone();
        for i in 0..n {
            kj[(i, i)] += jitter;
        }
        if let Some(c) = Cholesky::new(kj) {
            return Ok((c, jitter));
        }
        jitter *= 10.0;
    }
    Err(FieldError::NotPositiveDefinite)
}

/// K_y = σf² R + σn² C⁻¹ and the matrix of squared distances.
fn kernel_matrix(data: &GpData, h: &SeHyper) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = data.len();
    let mut d2 = DMatrix::zeros(n, n);
    let mut k = DMatrix::zeros(n, n);
    let inv2l2 = 1.0 / (2.0 * h.length_scale_m * h.length_scale_m);
    for j in 0..n {
        for i in j..n {
            let d = sq_dist(data.x[i], data.x[j]);
            let v = h.signal_var * libm::exp(-d * inv2l2);
            d2[(i, j)] = d;
            d2[(j, i)] = d;
            k[(i, j)] = v;
            k[(j, i)] = v;
        }
        k[(j, j)] += h.noise_var / data.counts[j];
    }
    (k, d2)
}

/// Solves for the mean (if estimated) and α = K⁻¹(y − μ).
fn mean_and_alpha(chol: &Cholesky<f64, Dyn>, y: &DVector<f64>, mean: MeanMode) -> (f64, DVector<f64>) {
    let mu = match mean {
        MeanMode::Fixed(m) => m,
        MeanMode::Estimated => {
            let ones = DVector::from_element(y.len(), 1.0);
            let a = chol.solve(y);
            let b = chol.solve(&ones);
            let den = b.sum();
            if den > 0.0 && den.is_finite() { a.sum() / den } else { y.mean() }
        }
    };
    let r = y.map(|v| v - mu);
    (mu, chol.solve(&r))
}

/// Log marginal likelihood of the (binned) data and its gradient.
pub fn log_marginal_likelihood(data: &GpData, hyper: SeHyper, mean: MeanMode) -> Result<Lml, FieldError> {
    data.check()?;
    if !hyper.is_valid() {
        return Err(FieldError::Invalid("hyper-parameters must be finite and positive"));
    }
    let n = data.len();
    let (k, d2) = kernel_matrix(data, &hyper);
    let (chol, _) = cholesky_with_jitter(k)?;
    let y = DVector::from_column_slice(&data.y);
    let (mu, alpha) = mean_and_alpha(&chol, &y, mean);
    let r = y.map(|v| v - mu);
    let l = chol.l_dirty();
    let log_det_half: f64 = (0..n).map(|i| libm::log(l[(i, i)])).sum();
    let total = data.observations();
    let (sn2, sf2, ell) = (hyper.noise_var, hyper.signal_var, hyper.length_scale_m);
    // Within-bin term (zero for unbinned data).
    let log_c: f64 = data.counts.iter().map(|c| libm::log(*c)).sum();
    let within =
        -0.5 * (total - n as f64) * libm::log(2.0 * PI * sn2) - 0.5 * log_c - 0.5 * data.within_ss / sn2;
    let value = -0.5 * r.dot(&alpha) - log_det_half - 0.5 * n as f64 * libm::log(2.0 * PI) + within;
    // ∂/∂θ = ½ tr((ααᵀ − K⁻¹) ∂K/∂θ).
    let kinv = chol.inverse();
    let (mut g_sf, mut g_l, mut g_sn) = (0.0, 0.0, 0.0);
    let inv2l2 = 1.0 / (2.0 * ell * ell);
    for j in 0..n {
        for i in 0..n {
            let w = alpha[i] * alpha[j] - kinv[(i, j)];
            let rij = sf2 * libm::exp(-d2[(i, j)] * inv2l2);
            g_sf += w * rij;
            g_l += w * rij * d2[(i, j)] / (ell * ell);
        }
        g_sn += (alpha[j] * alpha[j] - kinv[(j, j)]) * sn2 / data.counts[j];
    }
    g_sn += -(total - n as f64) + data.within_ss / sn2;
    Ok(Lml { value, grad_log: [0.5 * g_sf, 0.5 * g_l, 0.5 * g_sn], mean: mu })
}

/// Options of [`fit_hyper`].
#[derive(Debug, Clone, PartialEq)]
pub struct FitOptions {
    pub bounds: GpBounds,
    /// Starting points; the best optimum over all starts wins.
    pub starts: Vec<SeHyper>,
    pub max_iterations: usize,
}

/// The optimum found by [`fit_hyper`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitResult {
    pub hyper: SeHyper,
    pub lml: f64,
    pub mean: f64,
    pub iterations: usize,
}

fn project(t: &mut [f64; 3], b: &[(f64, f64); 3]) {
    for i in 0..3 {
        t[i] = t[i].clamp(b[i].0, b[i].1);
    }
}

/// Maximises the log marginal likelihood over the hyper-parameters: projected BFGS in log
/// space with a backtracking (Armijo) line search, from every start in `opts`.
pub fn fit_hyper(data: &GpData, mean: MeanMode, opts: &FitOptions) -> Result<FitResult, FieldError> {
    data.check()?;
    let bounds = opts.bounds.log();
    let mut best: Option<FitResult> = None;
    let eval = |t: &[f64; 3]| -> Option<(f64, [f64; 3], f64)> {
        let l = log_marginal_likelihood(data, SeHyper::from_log(*t), mean).ok()?;
        l.value.is_finite().then_some((-l.value, [-l.grad_log[0], -l.grad_log[1], -l.grad_log[2]], l.mean))
    };
    for start in &opts.starts {
        if !start.is_valid() {
            continue;
        }
        let mut t = start.to_log();
        project(&mut t, &bounds);
        let Some((mut f, mut g, mut mu)) = eval(&t) else { continue };
        let mut h = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let mut iterations = 0;
        for _ in 0..opts.max_iterations {
            iterations += 1;
            // Coordinates held at a bound by the gradient are frozen for this step.
            let free: [bool; 3] = core::array::from_fn(|i| {
                !((t[i] <= bounds[i].0 && g[i] > 0.0) || (t[i] >= bounds[i].1 && g[i] < 0.0))
            });
            let gn = (0..3).filter(|&i| free[i]).map(|i| g[i].abs()).fold(0.0, f64::max);
            if gn < 1e-6 {
                break;
            }
            let mut p = [0.0; 3];
            for i in 0..3 {
                if free[i] {
                    p[i] = -(0..3).filter(|&j| free[j]).map(|j| h[i][j] * g[j]).sum::<f64>();
                }
            }
            let mut slope: f64 = (0..3).map(|i| p[i] * g[i]).sum();
            if slope >= 0.0 {
                // Not a descent direction: reset to steepest descent.
                h = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
                p = core::array::from_fn(|i| if free[i] { -g[i] } else { 0.0 });
                slope = (0..3).map(|i| p[i] * g[i]).sum();
            }
            // Steps in log space of more than 3 (a factor 20) are not trusted.
            let pmax = p.iter().map(|v| v.abs()).fold(0.0, f64::max);
            let mut step = if pmax > 3.0 { 3.0 / pmax } else { 1.0 };
            let mut accepted = None;
            for _ in 0..40 {
                let mut tn = [t[0] + step * p[0], t[1] + step * p[1], t[2] + step * p[2]];
                project(&mut tn, &bounds);
                if let Some((fnew, gnew, munew)) = eval(&tn)
                    && fnew <= f + 1e-4 * step * slope
                {
                    accepted = Some((tn, fnew, gnew, munew));
                    break;
                }
                step *= 0.5;
            }
            let Some((tn, fnew, gnew, munew)) = accepted else { break };
            let s: [f64; 3] = core::array::from_fn(|i| tn[i] - t[i]);
            let yv: [f64; 3] = core::array::from_fn(|i| gnew[i] - g[i]);
            let sy: f64 = (0..3).map(|i| s[i] * yv[i]).sum();
            let done = (f - fnew).abs() <= 1e-10 * (1.0 + f.abs());
            t = tn;
            (f, g, mu) = (fnew, gnew, munew);
            if sy > 1e-12 {
                // BFGS update of the inverse Hessian.
                let hy: [f64; 3] = core::array::from_fn(|i| (0..3).map(|j| h[i][j] * yv[j]).sum());
                let yhy: f64 = (0..3).map(|i| yv[i] * hy[i]).sum();
                let rho = 1.0 / sy;
                let mut hn = h;
                for i in 0..3 {
                    for j in 0..3 {
                        hn[i][j] +=
                            (1.0 + yhy * rho) * rho * s[i] * s[j] - rho * (hy[i] * s[j] + s[i] * hy[j]);
                    }
                }
                h = hn;
            }
            if done {
                break;
            }
        }
        let candidate = FitResult { hyper: SeHyper::from_log(t), lml: -f, mean: mu, iterations };
        if best.is_none_or(|b| candidate.lml > b.lml) {
            best = Some(candidate);
        }
    }
    best.ok_or(FieldError::FitFailed)
}

/// A GP conditioned on training data: predictive mean and variance anywhere.
#[derive(Debug, Clone)]
pub struct ExactGp {
    x: Vec<[f64; 2]>,
    alpha: DVector<f64>,
    chol: Cholesky<f64, Dyn>,
    hyper: SeHyper,
    mean: f64,
}

impl ExactGp {
    pub fn new(data: &GpData, hyper: SeHyper, mean: MeanMode) -> Result<ExactGp, FieldError> {
        data.check()?;
        if !hyper.is_valid() {
            return Err(FieldError::Invalid("hyper-parameters must be finite and positive"));
        }
        let (k, _) = kernel_matrix(data, &hyper);
        let (chol, _) = cholesky_with_jitter(k)?;
        let y = DVector::from_column_slice(&data.y);
        let (mean, alpha) = mean_and_alpha(&chol, &y, mean);
        Ok(ExactGp { x: data.x.clone(), alpha, chol, hyper, mean })
    }

    pub fn hyper(&self) -> SeHyper {
        self.hyper
    }

    pub fn mean(&self) -> f64 {
        self.mean
    }

    /// Predictive mean and variance of the latent field f at `p` (add `noise_var` for the
    /// variance of a new observation).
    pub fn predict(&self, p: [f64; 2]) -> (f64, f64) {
        let out = self.predict_many(&[p]);
        out[0]
    }

    /// [`predict`](Self::predict) at many points: one triangular solve for all of them.
    pub fn predict_many(&self, ps: &[[f64; 2]]) -> Vec<(f64, f64)> {
        let n = self.x.len();
        let inv2l2 = 1.0 / (2.0 * self.hyper.length_scale_m * self.hyper.length_scale_m);
        let mut ks = DMatrix::zeros(n, ps.len());
        for (j, p) in ps.iter().enumerate() {
            for i in 0..n {
                ks[(i, j)] = self.hyper.signal_var * libm::exp(-sq_dist(self.x[i], *p) * inv2l2);
            }
        }
        let means = ks.tr_mul(&self.alpha);
        let v =
            self.chol.l_dirty().solve_lower_triangular(&ks).unwrap_or_else(|| DMatrix::zeros(n, ps.len()));
        (0..ps.len())
            .map(|j| {
                let q = v.column(j).norm_squared();
                (self.mean + means[j], (self.hyper.signal_var - q).max(0.0))
            })
            .collect()
    }

    /// The predictive mean alone on a regular grid (as [`predict_grid`](Self::predict_grid)):
    /// O(n·cells), no triangular solves.
    pub fn predict_mean_grid(&self, origin: [f64; 2], cell_m: f64, nx: usize, ny: usize) -> Vec<f64> {
        let (ex, ey) = self.axis_factors(origin, cell_m, nx, ny);
        let n = self.x.len();
        let mut out = vec![self.mean; nx * ny];
        for i in 0..n {
            let a = self.alpha[i] * self.hyper.signal_var;
            for iy in 0..ny {
                let wy = a * ey[i * ny + iy];
                let row = &mut out[iy * nx..(iy + 1) * nx];
                for (ix, o) in row.iter_mut().enumerate() {
                    *o += wy * ex[i * nx + ix];
                }
            }
        }
        out
    }

    /// Per training point, exp(−dx²/2ℓ²) for every grid column and exp(−dy²/2ℓ²) for every row.
    fn axis_factors(&self, origin: [f64; 2], cell_m: f64, nx: usize, ny: usize) -> (Vec<f64>, Vec<f64>) {
        let inv2l2 = 1.0 / (2.0 * self.hyper.length_scale_m * self.hyper.length_scale_m);
        let mut ex = Vec::with_capacity(self.x.len() * nx);
        let mut ey = Vec::with_capacity(self.x.len() * ny);
        for p in &self.x {
            for i in 0..nx {
                let d = origin[0] + (i as f64 + 0.5) * cell_m - p[0];
                ex.push(libm::exp(-d * d * inv2l2));
            }
            for j in 0..ny {
                let d = origin[1] + (j as f64 + 0.5) * cell_m - p[1];
                ey.push(libm::exp(-d * d * inv2l2));
            }
        }
        (ex, ey)
    }

    /// Mean and latent variance on a regular grid (`nx` × `ny` cell centres from `origin` with
    /// spacing `cell_m`, row-major from the south-west), using the kernel's separability:
    /// exp(−(dx² + dy²)/2ℓ²) = exp(−dx²/2ℓ²)·exp(−dy²/2ℓ²), so building the cross-covariance
    /// costs n·(nx + ny) exponentials instead of n·nx·ny.
    pub fn predict_grid(&self, origin: [f64; 2], cell_m: f64, nx: usize, ny: usize) -> Vec<(f64, f64)> {
        let n = self.x.len();
        let (ex, ey) = self.axis_factors(origin, cell_m, nx, ny);
        let cells = nx * ny;
        let mut out = Vec::with_capacity(cells);
        // Process in blocks of cells so the cross-covariance matrix stays small.
        let block = 256;
        let l = self.chol.l_dirty();
        let mut start = 0;
        while start < cells {
            let end = (start + block).min(cells);
            let mut ks = DMatrix::zeros(n, end - start);
            for (col, c) in (start..end).enumerate() {
                let (ix, iy) = (c % nx, c / nx);
                for i in 0..n {
                    ks[(i, col)] = self.hyper.signal_var * ex[i * nx + ix] * ey[i * ny + iy];
                }
            }
            let means = ks.tr_mul(&self.alpha);
            let v = l.solve_lower_triangular(&ks).unwrap_or_else(|| DMatrix::zeros(n, end - start));
            for col in 0..end - start {
                let q = v.column(col).norm_squared();
                out.push((self.mean + means[col], (self.hyper.signal_var - q).max(0.0)));
            }
            start = end;
        }
        out
    }
}
