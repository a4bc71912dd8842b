//! Orientation Kalman filter: the device attitude `world_from_device` (world = east, north, up)
//! from gyroscope, accelerometer and magnetometer (thesis §6.1.2, fig. 6.2).
//!
//! A multiplicative (error-state) extended Kalman filter. The nominal attitude q̂ is propagated
//! with the bias-corrected gyro; the 6-dimensional error state is (δθ, δb): a small rotation
//! in the world frame, q = exp(δθ)·q̂, and the gyro bias error.
//!
//! - Predict: q̂ ← q̂·exp((ω − b̂)·dt); F = [[I, −R̂·dt], [0, I]], Q = diag(σ_g²·dt, σ_b²·dt).
//!   Without a gyroscope the attitude is a random walk with large noise (the thesis's
//!   accelerometer + magnetometer mode).
//! - Gravity: z = a/|a| against ĥ = R̂ᵀ·e_z with `H = [R̂ᵀ·[e_z]×, 0]`. The noise grows with how
//!   far |a| is from g (walking accelerations), and the update is skipped when it is far off.
//! - Magnetic heading: only the yaw of the horizontal field is used, so a disturbed field can
//!   never tilt the attitude: y = wrap(α_ref − α_meas) with H = [0, 0, 1, 0, 0, 0]. It is gated
//!   by the field's consistency with the reference (magnitude within ±20 %, inclination within
//!   ±12°); while it is distrusted, the yaw covariance grows with the gyro noise.
//!
//! The reference field (magnitude and inclination) is learned from the first consistent
//! readings when not configured; its horizontal direction defines "magnetic north" (floor +y
//! unless `reference_heading_rad` says otherwise).

use crate::event::{SensorEvent, TimeNs};
use nalgebra::{Matrix3, Matrix6, SMatrix, SVector, UnitQuaternion, Vector3};

pub use crate::math::G;

type V6 = SVector<f64, 6>;

/// Prior standard deviation of the gyro bias (rad/s).
const INITIAL_BIAS_STD: f64 = 0.005;
/// Time constant of the accelerometer low-pass used for gravity without a gyro (s).
const NO_GYRO_LOWPASS_S: f64 = 0.5;

/// Largest gyro bias the filter will estimate (rad/s).
const MAX_BIAS: f64 = 0.05;

/// Tuning of [`OrientationFilter`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrientationConfig {
    /// Gyro white noise (rad/s/√Hz).
    pub gyro_noise: f64,
    /// Gyro bias random walk (rad/s/√s).
    pub gyro_bias_walk: f64,
    /// Extra random walk of the attitude about the horizontal axes (rad/√s), on top of the
    /// gyro's noise: tilt errors the gyro model leaves out (presumably hand sway and gyro
    /// scale or axis errors; not measured), which gravity then corrects sooner. 0 by default (the
    /// odometry and the map builder); the localizer sets its own
    /// (`PhoneConfig::tilt_noise`).
    pub tilt_walk: f64,
    /// Attitude random walk used when there is no gyroscope (rad/√s).
    pub no_gyro_walk: f64,
    /// Base noise of the gravity direction (rad).
    pub accel_noise: f64,
    /// Skip the gravity update when ||a| − g| exceeds this (m/s²).
    pub accel_gate_mps2: f64,
    /// Noise of one magnetic heading measurement (rad): large, so local disturbances average out.
    pub mag_heading_noise: f64,
    /// At most one magnetic heading update per this interval (s): consecutive readings share
    /// the same local disturbance, so treating each as independent would make the filter
    /// trust the compass far more than it deserves.
    pub mag_update_interval_s: f64,
    /// Reference field magnitude (µT) and inclination (rad); learned when `None`.
    pub reference_field: Option<(f64, f64)>,
    /// Heading (counter-clockwise from +x) of magnetic north in the world frame.
    pub reference_heading_rad: f64,
    /// Gaps longer than this (s) reset the propagation (no integration across the gap).
    pub max_gap_s: f64,
    /// When set, the OS rotation vector's yaw is fused as a heading measurement with this
    /// noise (rad), at the magnetic update rate. The OS has calibrated its magnetometer over a
    /// long history that a fresh filter lacks; off by default so our own filter stands alone.
    pub os_heading_noise: Option<f64>,
}

impl Default for OrientationConfig {
    fn default() -> Self {
        OrientationConfig {
            gyro_noise: 0.01,
            gyro_bias_walk: 1e-4,
            tilt_walk: 0.0,
            no_gyro_walk: 0.8,
            accel_noise: 0.03,
            accel_gate_mps2: 4.0,
            mag_heading_noise: 0.6,
            mag_update_interval_s: 0.5,
            reference_field: None,
            reference_heading_rad: core::f64::consts::FRAC_PI_2,
            max_gap_s: 0.5,
            os_heading_noise: None,
        }
    }
}

/// Why samples were not used.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct OrientationStats {
    pub accepted: u64,
    pub rejected_invalid: u64,
    pub rejected_out_of_order: u64,
    pub gravity_gated: u64,
    pub mag_gated: u64,
    pub gaps: u64,
    pub saturated: u64,
    pub frozen: u64,
}

/// Detects a sensor that repeats the exact same sample (frozen driver).
#[derive(Debug, Clone, Copy, Default)]
struct FreezeDetector {
    last: [f32; 3],
    repeats: u32,
}

impl FreezeDetector {
    /// Identical consecutive readings before a sensor counts as frozen.
    const LIMIT: u32 = 25;
    fn update(&mut self, v: [f32; 3]) -> bool {
        if v == self.last {
            self.repeats += 1;
        } else {
            self.repeats = 0;
            self.last = v;
        }
        self.repeats >= Self::LIMIT
    }
}

/// The filter.
#[derive(Debug, Clone)]
pub struct OrientationFilter {
    cfg: OrientationConfig,
    q: UnitQuaternion<f64>,
    bias: Vector3<f64>,
    p: Matrix6<f64>,
    initialised: bool,
    last_gyro: Option<(TimeNs, Vector3<f64>)>,
    last_t: Option<TimeNs>,
    last_accel_t: Option<TimeNs>,
    last_mag_t: Option<TimeNs>,
    pending_mag: Option<Vector3<f64>>,
    hold_mag: bool,
    last_mag_update_t: Option<TimeNs>,
    last_os_update_t: Option<TimeNs>,
    accel_lowpass: Option<Vector3<f64>>,
    last_lowpass_t: Option<TimeNs>,
    has_gyro: bool,
    reference: Option<(f64, f64)>,
    learn: (f64, f64, u32),
    accel_freeze: FreezeDetector,
    gyro_freeze: FreezeDetector,
    mag_freeze: FreezeDetector,
    stats: OrientationStats,
}

/// P ← F P Fᵀ for F = [[I, G], [0, I]], by 3 × 3 blocks: with P = [[A, B], [Bᵀ, C]] and
/// Y = B + G C it is [[A + G Bᵀ + Y Gᵀ, Y], [Yᵀ, C]] — 81 products instead of the two 6 × 6
/// ones (432) the gyro's every sample would cost.
fn propagate_covariance(p: &mut Matrix6<f64>, g: &Matrix3<f64>) {
    let a = p.fixed_view::<3, 3>(0, 0).into_owned();
    let b = p.fixed_view::<3, 3>(0, 3).into_owned();
    let c = p.fixed_view::<3, 3>(3, 3).into_owned();
    let y = b + g * c;
    let a = a + g * b.transpose() + y * g.transpose();
    p.fixed_view_mut::<3, 3>(0, 0).copy_from(&a);
    p.fixed_view_mut::<3, 3>(0, 3).copy_from(&y);
    p.fixed_view_mut::<3, 3>(3, 0).copy_from(&y.transpose());
}

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Yaw of `q` about the world vertical: the twist of its swing–twist decomposition (rad).
/// Defined for every attitude except half-turns about a horizontal axis; a pure tilt has
/// yaw 0.
pub fn twist_yaw(q: &UnitQuaternion<f64>) -> f64 {
    2.0 * libm::atan2(q.k, q.w)
}

fn wrap(a: f64) -> f64 {
    crate::math::wrap_angle(a)
}

impl OrientationFilter {
    pub fn new(cfg: OrientationConfig) -> Self {
        OrientationFilter {
            cfg,
            q: UnitQuaternion::identity(),
            bias: Vector3::zeros(),
            p: Matrix6::identity(),
            initialised: false,
            last_gyro: None,
            last_t: None,
            last_accel_t: None,
            last_mag_t: None,
            pending_mag: None,
            hold_mag: false,
            last_mag_update_t: None,
            last_os_update_t: None,
            accel_lowpass: None,
            last_lowpass_t: None,
            has_gyro: false,
            reference: cfg.reference_field,
            learn: (0.0, 0.0, 0),
            accel_freeze: FreezeDetector::default(),
            gyro_freeze: FreezeDetector::default(),
            mag_freeze: FreezeDetector::default(),
            stats: OrientationStats::default(),
        }
    }

    /// Holds the magnetic heading updates (true) or lets them run (false, the default). While
    /// the device stays in one place its readings share one disturbance: the caller (the gait
    /// odometry, when it sees the phone still) holds them, and the gyro carries the yaw. A
    /// filter without gyroscope samples ignores the hold.
    pub fn hold_magnetic_updates(&mut self, hold: bool) {
        self.hold_mag = hold;
    }

    /// `world_from_device`.
    pub fn attitude(&self) -> UnitQuaternion<f64> {
        self.q
    }

    /// Whether an attitude exists (after the first accelerometer sample).
    pub fn is_initialised(&self) -> bool {
        self.initialised
    }

    /// Error-state covariance: attitude error (rad, world frame), then gyro bias (rad/s).
    pub fn covariance(&self) -> Matrix6<f64> {
        self.p
    }

    /// Standard deviation of the yaw (rad).
    pub fn yaw_std(&self) -> f64 {
        libm::sqrt(self.p[(2, 2)].max(0.0))
    }

    /// Estimated gyro bias (rad/s, device frame).
    pub fn gyro_bias(&self) -> Vector3<f64> {
        self.bias
    }

    pub fn stats(&self) -> OrientationStats {
        self.stats
    }

    /// The learned or configured reference field (magnitude µT, inclination rad).
    pub fn reference_field(&self) -> Option<(f64, f64)> {
        self.reference
    }

    /// Feeds one event (accelerometer, gyroscope, magnetometer; others are ignored).
    /// Returns whether the event was used.
    pub fn push(&mut self, ev: &SensorEvent) -> bool {
        self.push_checked(ev, true)
    }

    /// [`push`](Self::push) of an event its caller has validated (`SensorEvent::validate`
    /// passed): the same but for the second check, which is a call per sample.
    pub(crate) fn push_valid(&mut self, ev: &SensorEvent) -> bool {
        self.push_checked(ev, false)
    }

    #[inline(always)]
    fn push_checked(&mut self, ev: &SensorEvent, check: bool) -> bool {
        if let SensorEvent::RotationVector(r) = ev {
            return self.on_rotation_vector(r);
        }
        let (t, v, which) = match ev {
            SensorEvent::Accel(s) => (s.t_ns, [s.x, s.y, s.z], 0),
            SensorEvent::Gyro(s) => (s.t_ns, [s.x, s.y, s.z], 1),
            SensorEvent::Mag(s) => (s.t_ns, [s.x, s.y, s.z], 2),
            _ => return false,
        };
        if check && ev.validate().is_err() {
            self.stats.rejected_invalid += 1;
            return false;
        }
        let last = match which {
            0 => self.last_accel_t,
            1 => self.last_gyro.map(|g| g.0),
            _ => self.last_mag_t,
        };
        if last.is_some_and(|l| t <= l) {
            self.stats.rejected_out_of_order += 1;
            return false;
        }
        let x = Vector3::new(v[0] as f64, v[1] as f64, v[2] as f64);
        let frozen = match which {
            0 => self.accel_freeze.update(v),
            // Exact zeros at rest are what quantising gyros report; only a repeated non-zero
            // rate is a frozen driver.
            1 => self.gyro_freeze.update(v) && x.norm() > 0.0,
            _ => self.mag_freeze.update(v),
        };
        if frozen {
            self.stats.frozen += 1;
            return false;
        }
        self.stats.accepted += 1;
        match which {
            0 => {
                self.last_accel_t = Some(t);
                self.on_accel(t, x)
            }
            1 => {
                // The gyro drives propagation: its sample is the rate over the interval that
                // ends at its time stamp.
                self.has_gyro = true;
                self.last_gyro = Some((t, x));
                self.propagate_to(t);
            }
            _ => {
                self.last_mag_t = Some(t);
                let due = self
                    .last_mag_update_t
                    .is_none_or(|l| crate::event::dt_s(t, l) >= self.cfg.mag_update_interval_s);
                // Held only with a gyroscope: without one the compass is all the yaw has.
                if self.initialised && due && !(self.hold_mag && self.has_gyro) {
                    self.last_mag_update_t = Some(t);
                    self.mag_update(x);
                } else {
                    self.pending_mag = Some(x);
                }
            }
        }
        true
    }

    /// Propagates the attitude to `t` with the latest gyro rate (or the no-gyro random walk).
    fn propagate_to(&mut self, t: TimeNs) {
        let Some(prev) = self.last_t else {
            self.last_t = Some(t);
            return;
        };
        if t <= prev {
            return;
        }
        let dt = crate::event::dt_s(t, prev);
        self.last_t = Some(t);
        if !self.initialised {
            return;
        }
        if dt > self.cfg.max_gap_s {
            // No integration across a gap: only the uncertainty grows.
            self.stats.gaps += 1;
            for i in 0..3 {
                self.p[(i, i)] += 0.1;
            }
            return;
        }
        // F = [[I, G], [0, I]] with G = −R·dt: the attitude error picks up the bias error.
        let (qa, qb) = match (self.has_gyro, self.last_gyro) {
            (true, Some((_, w))) => {
                let omega = w - self.bias;
                let g = -self.q.to_rotation_matrix().into_inner() * dt;
                self.q *= UnitQuaternion::from_scaled_axis(omega * dt);
                propagate_covariance(&mut self.p, &g);
                let gn = self.cfg.gyro_noise * self.cfg.gyro_noise * dt;
                (gn, self.cfg.gyro_bias_walk * self.cfg.gyro_bias_walk * dt)
            }
            _ => (self.cfg.no_gyro_walk * self.cfg.no_gyro_walk * dt, 0.0),
        };
        // The error state's attitude is in the world frame: axes 0 and 1 are the tilt.
        let tw = self.cfg.tilt_walk * self.cfg.tilt_walk * dt;
        for i in 0..3 {
            self.p[(i, i)] += qa + if i < 2 { tw } else { 0.0 };
            self.p[(i + 3, i + 3)] += qb;
        }
    }

    fn initialise(&mut self, a: Vector3<f64>) {
        let up = a.normalize();
        // A device axis far from vertical: horizontal once projected.
        let level = if up.y.abs() < 0.9 { Vector3::y() } else { Vector3::x() };
        // East from the magnetometer when available, else that horizontal axis; a field
        // parallel to gravity (or none) gives no east, and the level axis stands in.
        let m = self.pending_mag.take().unwrap_or(level);
        let east = m.cross(&up);
        let east = if east.norm() > 1e-6 * m.norm() && east.iter().all(|c| c.is_finite()) {
            east.normalize()
        } else {
            level.cross(&up).normalize()
        };
        let north = up.cross(&east);
        // Rows of world_from_device are the world axes in device coordinates: orthonormal by
        // construction, so the closed-form conversion applies (nalgebra's iterative fit of an
        // arbitrary matrix never ends on a NaN one).
        let r = Matrix3::from_rows(&[east.transpose(), north.transpose(), up.transpose()]);
        let q = UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(r));
        // Rotate so magnetic north lies at the reference heading (default +y).
        let yaw = self.cfg.reference_heading_rad - core::f64::consts::FRAC_PI_2;
        self.q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw) * q;
        // Phones report a calibrated gyro: its residual bias is small (≈ 0.005 rad/s).
        let b0 = INITIAL_BIAS_STD * INITIAL_BIAS_STD;
        self.p = Matrix6::from_diagonal(&V6::new(0.05, 0.05, 1.0, b0, b0, b0));
        self.initialised = true;
    }

    fn on_accel(&mut self, t: TimeNs, a: Vector3<f64>) {
        let n = a.norm();
        if !self.initialised {
            if n > 1.0 {
                self.initialise(a);
                self.last_t = Some(t);
            }
            return;
        }
        let a = if self.has_gyro {
            a
        } else {
            self.propagate_to(t);
            // Without a gyro nothing smooths the attitude: take gravity from the low-passed
            // accelerometer, where the gait's oscillations average out (thesis §6.1.3 mode).
            let dt = self.last_lowpass_t.map_or(0.0, |l| crate::event::dt_s(t, l)).clamp(0.0, 1.0);
            self.last_lowpass_t = Some(t);
            let alpha = dt / (NO_GYRO_LOWPASS_S + dt);
            let lp = match self.accel_lowpass {
                Some(lp) if dt > 0.0 => lp + (a - lp) * alpha,
                Some(lp) => lp,
                None => a,
            };
            self.accel_lowpass = Some(lp);
            lp
        };
        // A clipped axis means the magnitude is a lie.
        if a.iter().any(|c| c.abs() > 0.99 * 78.4) {
            self.stats.saturated += 1;
            return;
        }
        let dev = (n - G).abs();
        if dev > self.cfg.accel_gate_mps2 || n < 1e-3 {
            self.stats.gravity_gated += 1;
            return;
        }
        let r = self.q.to_rotation_matrix().into_inner();
        let z = a / n;
        let h = r.transpose() * Vector3::z();
        let mut hm = SMatrix::<f64, 3, 6>::zeros();
        hm.fixed_view_mut::<3, 3>(0, 0).copy_from(&(r.transpose() * skew(&Vector3::z())));
        let sigma = self.cfg.accel_noise + 0.5 * dev / G;
        let rn = Matrix3::identity() * (sigma * sigma);
        self.correct(&hm, &(z - h), &rn);
    }

    fn on_rotation_vector(&mut self, r: &crate::event::RotationVectorSample) -> bool {
        let Some(noise) = self.cfg.os_heading_noise else { return false };
        if !self.initialised || crate::event::SensorEvent::RotationVector(*r).validate().is_err() {
            return false;
        }
        if self
            .last_os_update_t
            .is_some_and(|l| crate::event::dt_s(r.t_ns, l) < self.cfg.mag_update_interval_s)
        {
            return false;
        }
        self.last_os_update_t = Some(r.t_ns);
        let [w, x, y, z] = r.quaternion_wxyz();
        let q_os = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
        // The world-frame rotation from our attitude to the OS's, reduced to its yaw (twist).
        let d = q_os * self.q.inverse();
        let yaw = wrap(twist_yaw(&d));
        let mut hm = SMatrix::<f64, 1, 6>::zeros();
        hm[(0, 2)] = 1.0;
        let rn = SMatrix::<f64, 1, 1>::new(noise * noise);
        self.correct(&hm, &SVector::<f64, 1>::new(yaw), &rn);
        true
    }

    fn mag_update(&mut self, m: Vector3<f64>) {
        let mw = self.q * m;
        let norm = mw.norm();
        if norm < 1.0 {
            self.stats.mag_gated += 1;
            return;
        }
        let incl = libm::asin((-mw.z / norm).clamp(-1.0, 1.0));
        let reference = match self.reference {
            Some(r) => r,
            None => {
                // Learn magnitude and inclination from the first few seconds of readings.
                self.learn.0 += norm;
                self.learn.1 += incl;
                self.learn.2 += 1;
                if self.learn.2 < 50 {
                    (norm, incl)
                } else {
                    let r = (self.learn.0 / self.learn.2 as f64, self.learn.1 / self.learn.2 as f64);
                    self.reference = Some(r);
                    r
                }
            }
        };
        if (norm / reference.0 - 1.0).abs() > 0.2 || (incl - reference.1).abs() > 12f64.to_radians() {
            self.stats.mag_gated += 1;
            return;
        }
        let measured = libm::atan2(mw.y, mw.x);
        let y = wrap(self.cfg.reference_heading_rad - measured);
        let mut hm = SMatrix::<f64, 1, 6>::zeros();
        hm[(0, 2)] = 1.0;
        let rn = SMatrix::<f64, 1, 1>::new(self.cfg.mag_heading_noise * self.cfg.mag_heading_noise);
        self.correct(&hm, &SVector::<f64, 1>::new(y), &rn);
    }

    fn correct<const M: usize>(
        &mut self,
        h: &SMatrix<f64, M, 6>,
        y: &SVector<f64, M>,
        r: &SMatrix<f64, M, M>,
    ) {
        let ph = self.p * h.transpose();
        let s = h * ph + r;
        let Some(s_inv) = s.try_inverse() else { return };
        let k = ph * s_inv;
        let dx = k * y;
        if dx.iter().any(|v| !v.is_finite()) {
            return;
        }
        let dtheta = Vector3::new(dx[0], dx[1], dx[2]);
        self.q = UnitQuaternion::from_scaled_axis(dtheta) * self.q;
        // A disturbed field can drag the yaw; the bias must not follow it beyond what a
        // phone gyro can have.
        self.bias = (self.bias + Vector3::new(dx[3], dx[4], dx[5])).map(|b| b.clamp(-MAX_BIAS, MAX_BIAS));
        // P − K S Kᵀ = P − K (P Hᵀ)ᵀ with the optimal gain (equal to the Joseph form
        // (I − KH) P (I − KH)ᵀ + K R Kᵀ, at a quarter of its products), kept symmetric.
        self.p -= k * ph.transpose();
        self.p = (self.p + self.p.transpose()) * 0.5;
    }
}

#[cfg(all(test, feature = "sim"))]
mod tests;
