//! A sensor unit driven along a track (thesis §4.1.2.2's experiment, simulated): standing
//! still, then constant-speed stretches joined by short constant accelerations, a jam/bump
//! disturbance at a known place, a stop at the end. The 1 kHz accelerometer reads
//! Ω·(ÿ, ẏ²c, g) plus noise an order of magnitude above the signal while moving (roller
//! vibration), with the mounting rotation Ω unknown to the filters (a few degrees) and offsets
//! that the filters calibrate from the stationary start only.

use super::{Track, TrackPos};
use crate::random::SimRng;
use alloc::vec::Vec;
use rand::{RngExt, SeedableRng};

pub const G: f64 = 9.81;

/// Settings of one simulated drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveConfig {
    pub seed: u64,
    pub rate_hz: f64,
    /// Distance driven (m).
    pub distance_m: f64,
    /// Standing still at the start (s): the offsets are calibrated from it.
    pub still_s: f64,
    /// Cruise speeds are drawn from this range (m/s), a new one every few seconds.
    pub speed_mps: (f64, f64),
    /// |ÿ| of speed changes (m/s²).
    pub accel_mps2: f64,
    /// Accelerometer noise σ (m/s²) standing and moving.
    pub noise_still: f64,
    pub noise_moving: f64,
    /// Largest mounting rotation per axis (rad); each drive draws its own.
    pub mounting_rad: f64,
    /// Sensor offsets drawn up to this (m/s²).
    pub offset_mps2: f64,
    /// A bump this far along the drive (m).
    pub disturbance_at_m: Option<f64>,
    /// Exit taken at each junction (index into its exits), in order; further junctions take 0.
    pub route: [usize; 4],
}

impl Default for DriveConfig {
    fn default() -> Self {
        DriveConfig {
            seed: 0,
            rate_hz: 1000.0,
            distance_m: 25.0,
            still_s: 2.0,
            speed_mps: (0.5, 0.8),
            accel_mps2: 0.5,
            noise_still: 0.05,
            noise_moving: 1.5,
            mounting_rad: 4f64.to_radians(),
            offset_mps2: 0.2,
            disturbance_at_m: Some(9.0),
            route: [0; 4],
        }
    }
}

/// What the simulator produced.
#[derive(Debug, Clone)]
pub struct Drive {
    pub rate_hz: f64,
    /// Raw accelerometer samples (m/s², sensor frame).
    pub samples: Vec<[f32; 3]>,
    /// Truth per sample: position, distance travelled, speed, acceleration.
    pub truth: Vec<TruthSample>,
    /// Sample index and distance travelled of the bump.
    pub disturbance: Option<(usize, f64)>,
    pub start: TrackPos,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthSample {
    pub pos: TrackPos,
    pub travelled_m: f64,
    pub v: f64,
    pub a: f64,
}

fn normal(r: &mut SimRng) -> f64 {
    crate::random::normal(r)
}

/// Rotation matrix (row-major) from roll, pitch, yaw.
fn rotation(roll: f64, pitch: f64, yaw: f64) -> [[f64; 3]; 3] {
    let (sr, cr) = libm::sincos(roll);
    let (sp, cp) = libm::sincos(pitch);
    let (sy, cy) = libm::sincos(yaw);
    [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
}

/// Simulates one drive from the start of segment 0.
pub fn drive(track: &Track, cfg: &DriveConfig) -> Drive {
    let mut rng = SimRng::seed_from_u64(cfg.seed ^ 0xC0_4E_E0);
    let dt = 1.0 / cfg.rate_hz;
    let m = cfg.mounting_rad;
    let omega = rotation(
        m * (2.0 * rng.random::<f64>() - 1.0),
        m * (2.0 * rng.random::<f64>() - 1.0),
        m * (2.0 * rng.random::<f64>() - 1.0),
    );
    let offsets: [f64; 3] = core::array::from_fn(|_| cfg.offset_mps2 * (2.0 * rng.random::<f64>() - 1.0));
    let start = TrackPos { seg: 0, offset_m: 0.0 };
    let (mut pos, mut travelled, mut v) = (start, 0.0f64, 0.0f64);
    let mut target = cfg.speed_mps.0 + (cfg.speed_mps.1 - cfg.speed_mps.0) * rng.random::<f64>();
    let mut next_change = cfg.still_s + 4.0 + 4.0 * rng.random::<f64>();
    let mut junctions = 0usize;
    let mut bump: Option<(usize, f64)> = None;
    let mut bump_left = 0.0f64;
    let (mut samples, mut truth) = (Vec::new(), Vec::new());
    let mut t = 0.0;
    let mut stopping = false;
    loop {
        let i = samples.len();
        // The speed controller: constant accelerations between constant speeds.
        let mut a = 0.0;
        if t >= cfg.still_s {
            let left = cfg.distance_m - travelled;
            if !stopping && left <= v * v / (2.0 * cfg.accel_mps2) + 0.02 {
                stopping = true;
            }
            if stopping {
                a = if v > 0.0 { -cfg.accel_mps2 } else { 0.0 };
            } else {
                if t >= next_change {
                    target = cfg.speed_mps.0 + (cfg.speed_mps.1 - cfg.speed_mps.0) * rng.random::<f64>();
                    next_change = t + 4.0 + 4.0 * rng.random::<f64>();
                }
                if (target - v).abs() > cfg.accel_mps2 * dt {
                    a = cfg.accel_mps2 * (target - v).signum();
                } else {
                    v = target;
                }
            }
            if let Some(d) = cfg.disturbance_at_m
                && bump.is_none()
                && travelled >= d
            {
                bump = Some((i, travelled));
                bump_left = 0.08;
            }
            if bump_left > 0.0 {
                // The jam: a hard brake for 80 ms; the controller then speeds up again.
                a = -2.5;
                bump_left -= dt;
            }
        }
        let v_new = (v + a * dt).max(0.0);
        let a_eff = (v_new - v) / dt;
        let ds = 0.5 * (v + v_new) * dt;
        let route = cfg.route;
        pos = track.advance(pos, ds, |_| {
            let k = route.get(junctions).copied().unwrap_or(0);
            junctions += 1;
            k
        });
        travelled += ds;
        v = v_new;
        let c = track.curvature(pos);
        let body = [a_eff, v * v * c, G];
        let sigma = if v > 0.01 { cfg.noise_moving } else { cfg.noise_still };
        let mut z = [0f32; 3];
        for (k, zk) in z.iter_mut().enumerate() {
            let mut s = omega[k][0] * body[0] + omega[k][1] * body[1] + omega[k][2] * body[2] + offsets[k];
            s += sigma * normal(&mut rng);
            if bump_left > 0.0 && k == 2 {
                s += 6.0; // the jolt: what a detector sees
            }
            *zk = s as f32;
        }
        samples.push(z);
        truth.push(TruthSample { pos, travelled_m: travelled, v, a: a_eff });
        t += dt;
        if stopping && v <= 0.0 {
            // A second at rest after the stop.
            for _ in 0..(cfg.rate_hz as usize) {
                let mut z = [0f32; 3];
                for (k, zk) in z.iter_mut().enumerate() {
                    let s = omega[k][2] * G + offsets[k] + cfg.noise_still * normal(&mut rng);
                    *zk = s as f32;
                }
                samples.push(z);
                truth.push(TruthSample { pos, travelled_m: travelled, v: 0.0, a: 0.0 });
            }
            break;
        }
        if t > 600.0 {
            break;
        }
    }
    Drive { rate_hz: cfg.rate_hz, samples, truth, disturbance: bump, start }
}
