//! How the phone is carried, and what its sensors measure.
//!
//! Torso frame: x forward, y left, z up. Gait accelerations of the torso (thesis §6.1.2,
//! fig. 6.1), with φ the gait phase in steps (integer = heel strike):
//! - vertical: A_v·(cos 2πφ + heel-strike jerk): the centre of mass is lowest and decelerates
//!   hardest at double support, right after touch-down;
//! - forward: A_f·cos(2πφ + 40°), phase-locked to the vertical one and leading it by 40°
//!   (the push-off follows touch-down; 40° is the mode measured on the public phone traces);
//! - sideways: −A_s·cos πφ, at half the step frequency (the stance foot alternates).
//!
//! Carriage: `hand` (held in front, screen up, tilted toward the face, with slow wobble and
//! occasional landscape re-grips) or `pocket` (trouser pocket: the phone swings with the thigh
//! at the stride frequency, adding lever-arm accelerations and large rotation rates).

use super::walker::TorsoState;
use crate::random::{SimRng, uniform};
use core::f64::consts::PI;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use rand::RngExt;

pub use crate::math::G;

/// How the phone is carried.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Carry {
    Hand,
    Pocket,
}

/// Phase lead of the forward acceleration over the vertical one (rad).
pub const FORWARD_LEAD_RAD: f64 = 40.0 * PI / 180.0;

/// Gait acceleration of the torso in the torso frame.
pub fn gait_accel_torso(s: &TorsoState) -> Vector3<f64> {
    let e = s.envelope;
    let v = s.target_speed;
    let a_v = (1.2 + 2.0 * (v - 0.8) / 0.8) * e;
    let a_f = 0.5 * a_v;
    let a_s = 0.5 * e;
    let ph = s.phase;
    let frac = ph - libm::floor(ph);
    // Heel-strike jerk: a short pulse just after touch-down, made zero-mean over a step.
    let (w, c) = (0.04, 0.06);
    let pulse = libm::exp(-((frac - c) * (frac - c)) / (2.0 * w * w)) - w * libm::sqrt(2.0 * PI);
    Vector3::new(
        a_f * libm::cos(2.0 * PI * ph + FORWARD_LEAD_RAD),
        -a_s * libm::cos(PI * ph),
        a_v * (libm::cos(2.0 * PI * ph) + 0.6 * pulse),
    )
}

/// State of the carriage (re-grips) for `Hand`.
#[derive(Debug, Clone)]
pub struct Carriage {
    pub carry: Carry,
    tilt_rad: f64,
    wobble: [(f64, f64, f64); 3],
    next_regrip_s: f64,
    landscape_from_s: f64,
    landscape_to_s: f64,
    landscape_sign: f64,
}

const POCKET_LEVER_M: f64 = 0.25;
const POCKET_SWING_RAD: f64 = 0.45;

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

impl Carriage {
    pub fn new(carry: Carry, rng: &mut SimRng) -> Carriage {
        let mut wobble = [(0.0, 0.0, 0.0); 3];
        for w in wobble.iter_mut() {
            // amplitude (rad), frequency (Hz), phase
            *w =
                (uniform(rng, 0.02, 0.06), uniform(rng, 0.1, 0.5), uniform(rng, 0.0, core::f64::consts::TAU));
        }
        Carriage {
            carry,
            tilt_rad: uniform(rng, 0.3, 0.7),
            wobble,
            next_regrip_s: uniform(rng, 30.0, 90.0),
            landscape_from_s: f64::INFINITY,
            landscape_to_s: f64::INFINITY,
            landscape_sign: 1.0,
        }
    }

    /// Schedules re-grips; call once per sample with the simulation time.
    pub fn update(&mut self, t_s: f64, rng: &mut SimRng) {
        if self.carry == Carry::Hand && t_s >= self.next_regrip_s {
            self.landscape_from_s = t_s;
            self.landscape_to_s = t_s + uniform(rng, 8.0, 20.0);
            self.landscape_sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
            self.next_regrip_s = self.landscape_to_s + uniform(rng, 40.0, 90.0);
        }
    }

    /// `torso_from_device` at time `t_s` for torso state `s`.
    pub fn torso_from_device(&self, t_s: f64, s: &TorsoState) -> UnitQuaternion<f64> {
        match self.carry {
            Carry::Hand => {
                let base = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -PI / 2.0);
                let tilt = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), self.tilt_rad);
                let osc = |i: usize| {
                    let (a, f, p) = self.wobble[i];
                    a * libm::sin(2.0 * PI * f * t_s + p)
                };
                // Hand bounce at the step frequency on top of the slow wobble.
                let bounce = 0.015 * s.envelope * libm::sin(2.0 * PI * s.phase);
                let wobble = UnitQuaternion::from_euler_angles(osc(0) + bounce, osc(1), osc(2));
                let into = smoothstep(t_s - self.landscape_from_s);
                let out = smoothstep(t_s - self.landscape_to_s);
                let landscape = UnitQuaternion::from_axis_angle(
                    &Vector3::z_axis(),
                    self.landscape_sign * PI / 2.0 * (into - out),
                );
                base * tilt * wobble * landscape
            }
            Carry::Pocket => {
                // The mounted phone swings with the thigh about the torso's lateral axis.
                let (th, _, _) = Self::thigh_angle(s);
                UnitQuaternion::from_axis_angle(&Vector3::y_axis(), th) * Self::pocket_mount()
            }
        }
    }

    /// The phone in the pocket: device y along the thigh pointing down, screen forward.
    fn pocket_mount() -> UnitQuaternion<f64> {
        let m = Matrix3::from_columns(&[
            Vector3::new(0.0, -1.0, 0.0),
            Vector3::new(0.0, 0.0, -1.0),
            Vector3::new(1.0, 0.0, 0.0),
        ]);
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
    }

    fn thigh_angle(s: &TorsoState) -> (f64, f64, f64) {
        // θ = Θ e sin(πφ): one swing per stride (two steps).
        let w = PI * s.step_hz;
        let th = POCKET_SWING_RAD * s.envelope;
        (
            th * libm::sin(PI * s.phase),
            th * w * libm::cos(PI * s.phase),
            -th * w * w * libm::sin(PI * s.phase),
        )
    }

    /// Extra acceleration of the phone relative to the torso (torso frame): the pocket's lever
    /// arm on the swinging thigh; zero in the hand.
    pub fn lever_accel_torso(&self, s: &TorsoState) -> Vector3<f64> {
        match self.carry {
            Carry::Hand => Vector3::zeros(),
            Carry::Pocket => {
                let (th, thd, thdd) = Self::thigh_angle(s);
                let r = POCKET_LEVER_M;
                // p = R_y(θ)·(0, 0, −r) = (−r sin θ, 0, −r cos θ)
                Vector3::new(
                    -r * (thdd * libm::cos(th) - thd * thd * libm::sin(th)),
                    0.0,
                    r * (thdd * libm::sin(th) + thd * thd * libm::cos(th)),
                )
            }
        }
    }

    /// Height of the phone above the floor (m).
    pub fn height_m(&self) -> f64 {
        match self.carry {
            Carry::Hand => 1.1,
            Carry::Pocket => 0.75,
        }
    }
}
