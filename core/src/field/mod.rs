//! Signal maps learned from survey walks (thesis §6.2.2): Gaussian-process regression of every
//! Wi-Fi access point's RSSI and of the magnetic field over the floor, giving the expected
//! measurement *and* its variance anywhere — the particle filter's sensor model p(z | x), with
//! no access-point positions and no hand-tuned variances.
//!
//! - [`gp`]: exact GP (constant mean, squared-exponential + noise), log marginal likelihood
//!   with analytic gradients, bounded BFGS, predictions; checked against scikit-learn.
//! - [`binning`]: observations aggregated into small cells (exact for a field constant inside a
//!   cell), which is what makes the exact GP affordable at survey sizes.

pub mod binning;
pub mod gp;
pub mod grid;
pub mod magnetic;
pub mod pathloss;
pub mod scoring;
pub mod survey;
pub mod walkable;
pub mod wifi;

/// Errors of the field layer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FieldError {
    #[error("no training data")]
    NoData,
    #[error("invalid input: {0}")]
    Invalid(&'static str),
    #[error("kernel matrix is not positive definite, even with jitter")]
    NotPositiveDefinite,
    #[error("hyper-parameter optimisation found no finite likelihood")]
    FitFailed,
}

#[cfg(all(test, feature = "sim"))]
mod tests;
