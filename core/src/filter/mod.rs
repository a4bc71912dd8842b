//! The shared filter toolbox. Frontends (phone, humanoid, conveyor) provide their motion and
//! sensor models; the filters know them only through closures.
//!
//! - [`kalman`]: Gaussian beliefs with linear-KF, EKF and UKF predictions and updates.
//! - [`particle`]: particle filter with log weights, ESS-triggered systematic resampling,
//!   Mixture-MCL injection, seeded.

pub mod kalman;
pub mod particle;
