//! Placeholder dead-reckoning baseline: steps from peaks of the low-passed acceleration
//! magnitude, a fixed stride, and the walking direction taken from the OS rotation vector
//! (the direction of the device's +y axis, i.e. the phone held pointing forward).
//!
//! This is the reference point the real odometry (orientation Kalman filter + sliding-DFT
//! gait analysis) is measured against; it knows nothing of walls or maps.

use crate::event::{PositionEstimate, SensorEvent, TimeNs};
use crate::geometry::Vec2;
use crate::math;

/// Parameters of [`BaselinePdr`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaselinePdrConfig {
    /// Fixed step length (m).
    pub step_length_m: f64,
    /// Time constant of the magnitude low-pass (s).
    pub lowpass_tau_s: f64,
    /// A step is counted when the filtered magnitude rises this far above g (m/s²)…
    pub peak_threshold_mps2: f64,
    /// …after having fallen back below g + this (m/s²).
    pub rearm_threshold_mps2: f64,
    /// Shortest time between two steps (s).
    pub min_step_interval_s: f64,
}

impl Default for BaselinePdrConfig {
    fn default() -> Self {
        BaselinePdrConfig {
            step_length_m: 0.7,
            lowpass_tau_s: 0.08,
            peak_threshold_mps2: 0.8,
            rearm_threshold_mps2: 0.2,
            min_step_interval_s: 0.3,
        }
    }
}

use crate::math::G;

/// Counters of what the baseline accepted and rejected.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BaselinePdrStats {
    pub steps: u64,
    pub rejected_invalid: u64,
    pub rejected_out_of_order: u64,
}

/// Streaming step-and-heading dead reckoning from a known start.
#[derive(Debug, Clone)]
pub struct BaselinePdr {
    cfg: BaselinePdrConfig,
    position: Vec2,
    heading_world_rad: Option<f64>,
    filtered: Option<f64>,
    armed: bool,
    last_accel_t: Option<TimeNs>,
    last_step_t: Option<TimeNs>,
    stats: BaselinePdrStats,
}

/// Walking direction of a phone held pointing forward: the heading of the device +y axis in
/// the east-north-up world frame, from the quaternion `world_from_device` (w, x, y, z).
/// `None` when the device's y axis points (almost) straight up or down.
pub fn device_y_heading(q: [f64; 4]) -> Option<f64> {
    let [w, x, y, z] = q;
    let east = 2.0 * (x * y - w * z);
    let north = 1.0 - 2.0 * (x * x + z * z);
    (east * east + north * north > 1e-6).then(|| math::atan2(north, east))
}

impl BaselinePdr {
    /// Dead reckoning over a recorded walk from `start`: one estimate at the start, then one
    /// per step. Samples before the start only set the heading.
    pub fn replay(
        events: &[SensorEvent],
        start: &crate::event::Waypoint,
    ) -> alloc::vec::Vec<PositionEstimate> {
        let mut pdr = BaselinePdr::new(Vec2::new(start.x_m, start.y_m), BaselinePdrConfig::default());
        let mut out = alloc::vec![pdr.estimate(start.t_ns)];
        for ev in events {
            if ev.t_ns() < start.t_ns && !matches!(ev, SensorEvent::RotationVector(_)) {
                continue;
            }
            if let Some(e) = pdr.push(ev) {
                out.push(e);
            }
        }
        out
    }

    pub fn new(start: Vec2, cfg: BaselinePdrConfig) -> Self {
        BaselinePdr {
            cfg,
            position: start,
            heading_world_rad: None,
            filtered: None,
            armed: false,
            last_accel_t: None,
            last_step_t: None,
            stats: BaselinePdrStats::default(),
        }
    }

    pub fn position(&self) -> Vec2 {
        self.position
    }

    pub fn stats(&self) -> BaselinePdrStats {
        self.stats
    }

    /// The current estimate at time `t_ns`.
    pub fn estimate(&self, t_ns: TimeNs) -> PositionEstimate {
        PositionEstimate {
            floor_probability: None,
            t_ns,
            x_m: self.position.x,
            y_m: self.position.y,
            floor: None,
            heading_world_rad: self.heading_world_rad,
            // Dead reckoning has no real uncertainty model; report a nominal 10 m.
            accuracy_m: 10.0,
            confidence: 0.0,
            fixed: true,
        }
    }

    /// Feeds one event; returns an estimate when a step moved the position.
    pub fn push(&mut self, ev: &SensorEvent) -> Option<PositionEstimate> {
        if ev.validate().is_err() {
            self.stats.rejected_invalid += 1;
            return None;
        }
        match ev {
            SensorEvent::RotationVector(r) => {
                if let Some(h) = device_y_heading(r.quaternion_wxyz()) {
                    self.heading_world_rad = Some(h);
                }
                None
            }
            SensorEvent::Accel(a) => {
                if self.last_accel_t.is_some_and(|t| a.t_ns <= t) {
                    self.stats.rejected_out_of_order += 1;
                    return None;
                }
                let dt = self.last_accel_t.map_or(0.0, |t| crate::event::dt_s(a.t_ns, t));
                self.last_accel_t = Some(a.t_ns);
                let (x, y, z) = (a.x as f64, a.y as f64, a.z as f64);
                let m = math::sqrt(x * x + y * y + z * z);
                let f = match self.filtered {
                    // A gap longer than a second restarts the filter.
                    Some(f) if dt <= 1.0 => {
                        let alpha = dt / (self.cfg.lowpass_tau_s + dt);
                        f + alpha * (m - f)
                    }
                    _ => m,
                };
                self.filtered = Some(f);
                if f < G + self.cfg.rearm_threshold_mps2 {
                    self.armed = true;
                }
                let spaced = self
                    .last_step_t
                    .is_none_or(|t| crate::event::dt_s(a.t_ns, t) >= self.cfg.min_step_interval_s);
                if self.armed && spaced && f > G + self.cfg.peak_threshold_mps2 {
                    self.armed = false;
                    self.last_step_t = Some(a.t_ns);
                    let h = self.heading_world_rad?;
                    self.stats.steps += 1;
                    self.position =
                        self.position + Vec2::new(math::cos(h), math::sin(h)) * self.cfg.step_length_m;
                    return Some(self.estimate(a.t_ns));
                }
                None
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::event::{RotationVectorSample, Vec3Sample};
    use core::f64::consts::PI;

    #[test]
    fn heading_of_identity_is_north() {
        let h = device_y_heading([1.0, 0.0, 0.0, 0.0]).unwrap();
        assert!((h - PI / 2.0).abs() < 1e-12);
        // rotated 90° counter-clockwise about z: y axis points west
        let (s, c) = (math::sin(PI / 4.0), math::cos(PI / 4.0));
        let h = device_y_heading([c, 0.0, 0.0, s]).unwrap();
        assert!((math::wrap_angle(h - PI)).abs() < 1e-12);
    }

    #[test]
    fn counts_synthetic_steps_and_moves_north() {
        let mut pdr = BaselinePdr::new(Vec2::new(0.0, 0.0), BaselinePdrConfig::default());
        pdr.push(&SensorEvent::RotationVector(RotationVectorSample {
            t_ns: 0,
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: Some(1.0),
            accuracy: 3,
        }));
        // 10 s at 50 Hz, steps at 2 Hz with 3 m/s² amplitude
        for i in 0..500 {
            let t = i as f64 * 0.02;
            let z = G + 3.0 * math::sin(2.0 * PI * 2.0 * t);
            pdr.push(&SensorEvent::Accel(Vec3Sample {
                t_ns: (t * 1e9) as i64,
                x: 0.0,
                y: 0.0,
                z: z as f32,
                accuracy: 3,
            }));
        }
        let steps = pdr.stats().steps;
        assert!((19..=21).contains(&steps), "{steps}");
        let p = pdr.position();
        assert!(p.x.abs() < 1e-9 && (p.y - steps as f64 * 0.7).abs() < 1e-9);
    }

    #[test]
    fn rejects_nan_and_out_of_order_without_moving() {
        let mut pdr = BaselinePdr::new(Vec2::new(1.0, 2.0), BaselinePdrConfig::default());
        let a = |t: i64, z: f32| SensorEvent::Accel(Vec3Sample { t_ns: t, x: 0.0, y: 0.0, z, accuracy: 3 });
        pdr.push(&a(10, 9.8));
        pdr.push(&a(5, 9.8));
        pdr.push(&a(20, f32::NAN));
        assert_eq!(pdr.stats().rejected_out_of_order, 1);
        assert_eq!(pdr.stats().rejected_invalid, 1);
        assert_eq!(pdr.position(), Vec2::new(1.0, 2.0));
    }
}
