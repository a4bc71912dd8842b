//! Simulators that make logs with exact ground truth: a walker carrying a phone through a
//! floor plan, with IMU, magnetometer, OS rotation vector, Wi-Fi scans, surveyor taps and dense
//! truth. Deterministic: the same plan, configuration and seed give the same events.

pub mod magnetic;
pub mod office;
pub mod phone;
pub mod route;
pub mod walker;
pub mod wifi;

#[cfg(test)]
mod tests;

use crate::event::*;
use crate::geometry::FloorPlan;
use crate::random::{gauss, rng, uniform};
use alloc::string::String;
use alloc::vec::Vec;
use core::fmt;
use magnetic::{MagneticConfig, MagneticField};
use nalgebra::{UnitQuaternion, Vector3};
use phone::{Carriage, Carry, G};
use route::FreeSpace;
use walker::{LegInfo, Walker};
use wifi::{Scanner, WifiConfig, WifiWorld};

/// Sensor imperfections.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorNoise {
    pub accel_noise_mps2: f64,
    pub accel_bias_mps2: f64,
    pub gyro_noise_rad_s: f64,
    pub gyro_bias_rad_s: f64,
    /// Gyro bias random walk (rad/s per √s).
    pub gyro_bias_walk: f64,
    pub mag_noise_ut: f64,
    /// Hard-iron offset of the uncalibrated magnetometer (µT, per axis σ).
    pub mag_hard_iron_ut: f64,
    /// Error of the OS's hard-iron estimate (µT, per axis σ): the calibrated stream keeps it.
    pub mag_calibration_error_ut: f64,
    /// Noise of the OS rotation vector's heading (rad).
    pub rotation_vector_noise_rad: f64,
}

impl SensorNoise {
    /// A mid-range phone.
    pub const PHONE: SensorNoise = SensorNoise {
        accel_noise_mps2: 0.06,
        accel_bias_mps2: 0.05,
        gyro_noise_rad_s: 0.004,
        gyro_bias_rad_s: 0.005,
        gyro_bias_walk: 2e-4,
        mag_noise_ut: 0.5,
        mag_hard_iron_ut: 15.0,
        mag_calibration_error_ut: 1.0,
        rotation_vector_noise_rad: 0.005,
    };
    /// Perfect sensors (for tests of the physics).
    pub const NONE: SensorNoise = SensorNoise {
        accel_noise_mps2: 0.0,
        accel_bias_mps2: 0.0,
        gyro_noise_rad_s: 0.0,
        gyro_bias_rad_s: 0.0,
        gyro_bias_walk: 0.0,
        mag_noise_ut: 0.0,
        mag_hard_iron_ut: 0.0,
        mag_calibration_error_ut: 0.0,
        rotation_vector_noise_rad: 0.0,
    };
}

/// What to simulate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig {
    pub seconds: f64,
    pub imu_hz: f64,
    pub carry: Carry,
    pub wifi_interval_s: f64,
    pub seed: u64,
    /// Seed of the building's radio and magnetic world (access points, dipoles); `None`: the
    /// walk's `seed`. Walks that share a world seed walk through the same building — a survey
    /// and a later test walk.
    pub world_seed: Option<u64>,
    /// Surveyor taps every U(lo, hi) seconds.
    pub tap_interval_s: (f64, f64),
    /// Radial RMS error of a tap (m).
    pub tap_error_m: f64,
    pub truth_hz: f64,
    /// The walker's walk ratio (step length / cadence, m per step/min); drawn from
    /// 0.0050–0.0062 when `None`. Fix it to simulate several walks of one person.
    pub walk_ratio: Option<f64>,
    pub noise: SensorNoise,
    pub magnetic: MagneticConfig,
    pub wifi: WifiConfig,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            seconds: 60.0,
            imu_hz: 50.0,
            carry: Carry::Hand,
            wifi_interval_s: 3.0,
            seed: 0,
            world_seed: None,
            tap_interval_s: (10.0, 20.0),
            tap_error_m: 0.3,
            truth_hz: 100.0,
            walk_ratio: None,
            noise: SensorNoise::PHONE,
            magnetic: MagneticConfig::default(),
            wifi: WifiConfig::default(),
        }
    }
}

/// Why a simulation cannot run.
#[derive(Debug, Clone, PartialEq)]
pub enum SimError {
    /// A parameter is out of range; the message says which and why.
    BadParameter(String),
    /// The plan has no walkable space.
    NoFreeSpace,
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimError::BadParameter(m) => f.write_str(m),
            SimError::NoFreeSpace => {
                f.write_str("the plan has no free space to walk in (check the outline and walls)")
            }
        }
    }
}

impl core::error::Error for SimError {}

/// The simulated log and what only a simulator knows.
#[derive(Debug, Clone)]
pub struct SimOutput {
    /// All events in time order (ties keep stream order).
    pub events: Vec<SensorEvent>,
    pub legs: Vec<LegInfo>,
    /// Heel-strike times (ns).
    pub steps_ns: Vec<TimeNs>,
    /// Gait intensity (0 standing … 1 full speed) at each heel strike.
    pub step_envelopes: Vec<f64>,
    pub distance_m: f64,
    pub magnetic: MagneticField,
    pub wifi: WifiWorld,
}

/// The accelerometer is sub-sampled every this many 1 ms ticks and averaged per output sample.
const ACCEL_SUBSAMPLE_TICKS: u64 = 5;

/// First timestamp of a simulated log.
pub const T0_NS: TimeNs = 1_000_000_000;

fn check(cfg: &SimConfig) -> Result<(), SimError> {
    let bad = |m: &str| Err(SimError::BadParameter(m.into()));
    if !(cfg.seconds.is_finite() && cfg.seconds > 0.0 && cfg.seconds <= 7.0 * 86400.0) {
        return bad("duration must be positive (and at most a week)");
    }
    if !(cfg.imu_hz.is_finite() && (16.0..=200.0).contains(&cfg.imu_hz)) {
        return bad("IMU rate must be between 16 and 200 Hz");
    }
    if !(cfg.wifi_interval_s.is_finite() && cfg.wifi_interval_s >= 0.5) {
        return bad("Wi-Fi scan interval must be at least 0.5 s");
    }
    if !(cfg.tap_interval_s.0 > 0.0 && cfg.tap_interval_s.1 >= cfg.tap_interval_s.0) {
        return bad("tap interval must be positive");
    }
    if cfg.walk_ratio.is_some_and(|w| !(0.003..=0.009).contains(&w)) {
        return bad("walk ratio must be within 0.003–0.009 m per step/min");
    }
    if !(cfg.truth_hz > 0.0 && cfg.truth_hz <= 1000.0) {
        return bad("truth rate must be in (0, 1000] Hz");
    }
    Ok(())
}

fn wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

fn vec3(t_ns: TimeNs, v: Vector3<f64>) -> Vec3Sample {
    Vec3Sample { t_ns, x: v.x as f32, y: v.y as f32, z: v.z as f32, accuracy: 3 }
}

fn noise3(r: &mut crate::random::SimRng, sigma: f64) -> Vector3<f64> {
    Vector3::new(gauss(r), gauss(r), gauss(r)) * sigma
}

/// Runs a simulation on `plan`.
pub fn simulate(plan: &FloorPlan, cfg: &SimConfig) -> Result<SimOutput, SimError> {
    check(cfg)?;
    let free = FreeSpace::new(plan, 0.25, 0.3);
    if free.free_count() < 16 {
        return Err(SimError::NoFreeSpace);
    }
    let mut r_walk = rng(cfg.seed, 1);
    let mut r_sense = rng(cfg.seed, 2);
    let mut r_wifi = rng(cfg.seed, 3);
    let mut r_world = rng(cfg.world_seed.unwrap_or(cfg.seed), 4);
    let mut r_tap = rng(cfg.seed, 5);
    let field = MagneticField::indoor(plan.bounds(), &cfg.magnetic, &mut r_world);
    let world = WifiWorld::place(plan, &free, cfg.wifi, &mut r_world);
    let mut scanner = Scanner::new(&world);
    let mut walker = Walker::new(&free, &mut r_walk);
    if let Some(w) = cfg.walk_ratio {
        walker.set_walk_ratio(w);
    }
    let mut carriage = Carriage::new(cfg.carry, &mut r_walk);
    let n = &cfg.noise;
    let accel_bias = noise3(&mut r_sense, n.accel_bias_mps2);
    let mut gyro_bias = noise3(&mut r_sense, n.gyro_bias_rad_s);
    let hard_iron = noise3(&mut r_sense, n.mag_hard_iron_ut);
    let hard_iron_estimate = hard_iron + noise3(&mut r_sense, n.mag_calibration_error_ut);

    let mut events = Vec::new();
    let dt_tick = 0.001;
    let ticks = (cfg.seconds / dt_tick) as u64;
    let imu_period = 1.0 / cfg.imu_hz;
    let truth_period = 1.0 / cfg.truth_hz;
    let (mut next_imu, mut next_truth) = (0.0f64, 0.0f64);
    let mut next_scan = uniform(&mut r_wifi, 0.2, cfg.wifi_interval_s);
    let mut next_tap = 0.5;
    let mut prev_q: Option<(UnitQuaternion<f64>, f64)> = None;
    let mut os_heading_err = 0.0f64;
    let mut accel_sum = Vector3::zeros();
    let mut accel_n = 0u32;
    let mut world_from_device = UnitQuaternion::identity();
    let t_ns = |t: f64| T0_NS + libm::round(t * 1e9) as TimeNs;

    for k in 1..=ticks {
        let t = k as f64 * dt_tick;
        walker.advance(dt_tick, plan, &free, &mut r_walk);
        let s = walker.state;
        let world_from_torso = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), s.heading);
        if t + 1e-9 >= next_truth {
            next_truth += truth_period;
            carriage.update(t, &mut r_walk);
            let q = world_from_torso * carriage.torso_from_device(t, &s);
            events.push(SensorEvent::TruthPose(TruthPose {
                t_ns: t_ns(t),
                x_m: s.position.x,
                y_m: s.position.y,
                floor: None,
                heading_world_rad: s.heading,
                world_from_device_wxyz: Some(wxyz(&q)),
            }));
        }
        let imu_due = t + 1e-9 >= next_imu;
        if imu_due || k % ACCEL_SUBSAMPLE_TICKS == 0 {
            // Accelerometer: specific force in the device frame, averaged over the sample
            // interval (sub-sampled at 200 Hz) like an IMU's decimation filter, so a low output
            // rate does not alias the heel-strike jerk into a bias.
            world_from_device = world_from_torso * carriage.torso_from_device(t, &s);
            let a_torso = walker::gait_or_zero(&s) + carriage.lever_accel_torso(&s);
            let a_path = Vector3::new(s.accel_long, s.speed * s.turn_rate, 0.0);
            let a_world = world_from_torso * (a_torso + a_path);
            accel_sum += world_from_device.inverse_transform_vector(&(a_world + Vector3::new(0.0, 0.0, G)));
            accel_n += 1;
        }
        if imu_due {
            next_imu += imu_period;
            let tn = t_ns(t);
            // `world_from_device` was set for this tick by the accelerometer block above.
            let f_dev = accel_sum / accel_n.max(1) as f64;
            accel_sum = Vector3::zeros();
            accel_n = 0;
            let f_meas =
                (f_dev + accel_bias + noise3(&mut r_sense, n.accel_noise_mps2)).map(|v| v.clamp(-78.4, 78.4));
            events.push(SensorEvent::Accel(vec3(tn, f_meas)));
            // Gyroscope: the mean body rate over the sample interval.
            let omega = match prev_q {
                Some((q0, t0)) if t > t0 => (q0.inverse() * world_from_device).scaled_axis() / (t - t0),
                _ => Vector3::zeros(),
            };
            gyro_bias += noise3(&mut r_sense, n.gyro_bias_walk * libm::sqrt(imu_period));
            let w_meas = omega + gyro_bias + noise3(&mut r_sense, n.gyro_noise_rad_s);
            events.push(SensorEvent::Gyro(vec3(tn, w_meas)));
            prev_q = Some((world_from_device, t));
            // Magnetometer: the local field in the device frame.
            let p3 = Vector3::new(s.position.x, s.position.y, carriage.height_m());
            let b_dev = world_from_device.inverse_transform_vector(&field.at(p3));
            let b_noise = noise3(&mut r_sense, n.mag_noise_ut);
            let raw = b_dev + hard_iron + b_noise;
            events.push(SensorEvent::Mag(vec3(tn, raw - hard_iron_estimate)));
            events.push(SensorEvent::MagUncalibrated(UncalibratedSample {
                t_ns: tn,
                x: raw.x as f32,
                y: raw.y as f32,
                z: raw.z as f32,
                bias_x: hard_iron_estimate.x as f32,
                bias_y: hard_iron_estimate.y as f32,
                bias_z: hard_iron_estimate.z as f32,
                accuracy: 3,
            }));
            // OS rotation vector: true orientation, with the heading pulled toward the local
            // compass error (the OS fuses the magnetometer), low-passed over ~2 s.
            let target = -field.heading_anomaly(p3);
            os_heading_err += crate::math::wrap_angle(target - os_heading_err) * (imu_period / 2.0).min(1.0);
            let yaw_err = os_heading_err + n.rotation_vector_noise_rad * gauss(&mut r_sense);
            let q_os = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_err) * world_from_device;
            events.push(SensorEvent::RotationVector(RotationVectorSample::from_wxyz(tn, wxyz(&q_os), 3)));
        }
        if t >= next_scan {
            next_scan += cfg.wifi_interval_s * uniform(&mut r_wifi, 0.95, 1.05);
            let scan = scanner.scan(&world, plan, t_ns(t), s.position, &mut r_wifi);
            events.push(SensorEvent::Wifi(scan));
        }
        if t >= next_tap || k == ticks {
            next_tap += uniform(&mut r_tap, cfg.tap_interval_s.0, cfg.tap_interval_s.1);
            let sigma = cfg.tap_error_m / core::f64::consts::SQRT_2;
            events.push(SensorEvent::Waypoint(Waypoint {
                t_ns: t_ns(t),
                x_m: s.position.x + sigma * gauss(&mut r_tap),
                y_m: s.position.y + sigma * gauss(&mut r_tap),
                floor: None,
            }));
        }
    }
    events.sort_by_key(SensorEvent::t_ns);
    let steps_ns = walker.steps_s.iter().map(|&t| t_ns(t)).collect();
    Ok(SimOutput {
        events,
        legs: walker.legs,
        steps_ns,
        step_envelopes: walker.step_envelopes,
        distance_m: walker.distance_m,
        magnetic: field,
        wifi: world,
    })
}
