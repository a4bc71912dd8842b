//! The local ball model of thesis §8.1.3: a Kalman filter over the ball's position and velocity
//! (x, y, vx, vy) in robot coordinates; rolling friction decelerates it (eq. 8.4–8.12: the speed
//! drops by μg·Δt until it stops) and the robot's own odometry moves it (the frame moves, not
//! the ball). Percepts are (bearing, depression) of the ball centre, applied by a UKF.

use super::sim::{Frame, SIGMA_BEARING, SIGMA_DEPRESSION, SIGMA_IMAGE_PITCH};
use super::{CAMERA_HEIGHT_M, Pose};
use crate::filter::kalman::{Gaussian, Matrix, UnscentedParams, Vector};
use crate::math::wrap_angle;
use crate::random::SimRng;
use alloc::vec::Vec;
use rand::{RngExt, SeedableRng};

/// Rolling-friction deceleration (m/s²) on the carpet.
pub const FRICTION_MPS2: f64 = 0.4;
/// Height of the ball centre (m).
pub const BALL_RADIUS_M: f64 = 0.05;

/// Friction over `dt`: the speed falls by `FRICTION_MPS2·dt`, never below zero.
pub fn roll(x: &Vector<4>, dt: f64) -> Vector<4> {
    let v = libm::hypot(x[2], x[3]);
    let k = if v > 1e-9 { (1.0 - FRICTION_MPS2 * dt / v).max(0.0) } else { 0.0 };
    let (vx, vy) = (x[2] * k, x[3] * k);
    Vector::<4>::new(x[0] + 0.5 * (x[2] + vx) * dt, x[1] + 0.5 * (x[3] + vy) * dt, vx, vy)
}

/// The ball state seen from the robot after it moved by `odometry` (its own frame).
pub fn shift(x: &Vector<4>, odometry: &Pose) -> Vector<4> {
    let (s, c) = libm::sincos(odometry[2]);
    let (px, py) = (x[0] - odometry[0], x[1] - odometry[1]);
    Vector::<4>::new(c * px + s * py, -s * px + c * py, c * x[2] + s * x[3], -s * x[2] + c * x[3])
}

fn observe(x: &Vector<4>) -> Vector<2> {
    let d = libm::hypot(x[0], x[1]).max(1e-3);
    Vector::<2>::new(libm::atan2(x[1], x[0]), libm::atan2(CAMERA_HEIGHT_M - BALL_RADIUS_M, d))
}

/// The local ball model.
#[derive(Debug, Clone)]
pub struct BallModel {
    g: Option<Gaussian<4>>,
    up: UnscentedParams,
    /// Time since the ball was last seen (s); the model is dropped after `FORGET_S`.
    unseen_s: f64,
}

/// A local model lives this long without a percept (s).
pub const FORGET_S: f64 = 3.0;

impl Default for BallModel {
    fn default() -> Self {
        BallModel { g: None, up: UnscentedParams::default(), unseen_s: 0.0 }
    }
}

impl BallModel {
    /// Estimated ball position in robot coordinates, once seen.
    pub fn position(&self) -> Option<(f64, f64)> {
        self.g.map(|g| (g.mean[0], g.mean[1]))
    }

    /// One frame: time step, the robot's odometry, and the ball percept (bearing, depression)
    /// if the ball was seen.
    pub fn step(&mut self, dt: f64, odometry: &Pose, percept: Option<(f64, f64)>) {
        let q = Matrix::<4, 4>::from_diagonal(&Vector::<4>::new(1e-4, 1e-4, 0.05 * dt, 0.05 * dt));
        let up = self.up;
        if let Some(g) = &mut self.g {
            let _ = g.predict_ukf(|x| shift(&roll(x, dt), odometry), &q, &up);
        }
        self.unseen_s += dt;
        if self.unseen_s > FORGET_S {
            self.g = None;
        }
        let Some((b, d)) = percept else { return };
        self.unseen_s = 0.0;
        // A percept far outside the model's prediction (a kick it could not know of) starts a
        // new model, as §8.1.3's short-lived local models do.
        if let Some(g) = &self.g {
            let z0 = observe(&g.mean);
            let dist = libm::hypot(g.mean[0], g.mean[1]);
            let (eb, ed) = (wrap_angle(b - z0[0]), d - z0[1]);
            let pos_sd = libm::sqrt(g.cov[(0, 0)] + g.cov[(1, 1)]).max(0.05);
            if libm::fabs(eb) * dist > 3.0 * pos_sd + 0.3 || libm::fabs(ed) > 0.15 {
                self.g = None;
            }
        }
        let r = Matrix::<2, 2>::new(
            (1.5 * SIGMA_BEARING) * (1.5 * SIGMA_BEARING),
            0.0,
            0.0,
            (1.5 * SIGMA_DEPRESSION) * (1.5 * SIGMA_DEPRESSION) + SIGMA_IMAGE_PITCH * SIGMA_IMAGE_PITCH,
        );
        match &mut self.g {
            None => {
                let dist = (CAMERA_HEIGHT_M - BALL_RADIUS_M) / libm::tan(d.max(1e-3));
                self.g = Some(Gaussian::new(
                    Vector::<4>::new(dist * libm::cos(b), dist * libm::sin(b), 0.0, 0.0),
                    Matrix::<4, 4>::from_diagonal(&Vector::<4>::new(0.1, 0.1, 1.0, 1.0)),
                ));
            }
            Some(g) => {
                let z0 = observe(&g.mean);
                let z = Vector::<2>::new(z0[0] + wrap_angle(b - z0[0]), d);
                let h = |x: &Vector<4>| {
                    let o = observe(x);
                    Vector::<2>::new(z0[0] + wrap_angle(o[0] - z0[0]), o[1])
                };
                let _ = g.update_ukf(&z, h, &r, &up);
            }
        }
    }
}

/// Simulates a ball on the field for a robot run (kicked to a random velocity every few
/// seconds, rolling with friction, bouncing off the carpet's edge), tracks it with the ball
/// model and returns the position errors (m, robot frame) of frames with an estimate.
pub fn evaluate(frames: &[Frame], frame_hz: f64, seed: u64) -> Vec<f64> {
    let mut r = SimRng::seed_from_u64(seed ^ 0xBA11);
    let dt = 1.0 / frame_hz;
    let (mut bx, mut by, mut vx, mut vy) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut next_kick = 2.0;
    let mut model = BallModel::default();
    let mut errors = Vec::new();
    for f in frames {
        if f.t >= next_kick {
            let (speed, dir) = (0.8 + 1.2 * r.random::<f64>(), 7.0 * r.random::<f64>());
            (vx, vy) = (speed * libm::cos(dir), speed * libm::sin(dir));
            next_kick = f.t + 5.0 + 5.0 * r.random::<f64>();
        }
        let w = roll(&Vector::<4>::new(bx, by, vx, vy), dt);
        (bx, by, vx, vy) = (w[0], w[1], w[2], w[3]);
        if bx.abs() > 5.2 {
            vx = -vx;
        }
        if by.abs() > 3.7 {
            vy = -vy;
        }
        // The ball in the robot frame, and whether the robot sees it.
        let p = f.truth;
        let (s, c) = libm::sincos(p[2]);
        let (gx, gy) = (bx - p[0], by - p[1]);
        let (rx, ry) = (c * gx + s * gy, -s * gx + c * gy);
        let o = observe(&Vector::<4>::new(rx, ry, 0.0, 0.0));
        let dist = libm::hypot(rx, ry);
        let normal = |r: &mut SimRng| -> f64 { crate::random::normal(r) };
        let seen = o[0].abs() < 1.5 && dist < 4.0 && r.random::<f64>() < 0.6;
        let percept = seen.then(|| {
            (wrap_angle(o[0] + SIGMA_BEARING * normal(&mut r)), o[1] + SIGMA_DEPRESSION * normal(&mut r))
        });
        model.step(dt, &f.odometry, percept);
        if let Some((ex, ey)) = model.position()
            && dist < 4.0
        {
            errors.push(libm::hypot(ex - rx, ey - ry));
        }
    }
    errors
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rolling stops where the closed form says: v²/(2μg) from speed v.
    #[test]
    fn friction_stops_the_ball_at_the_closed_form_distance() {
        let mut x = Vector::<4>::new(0.0, 0.0, 1.2, 0.0);
        for _ in 0..10_000 {
            x = roll(&x, 0.001);
        }
        let want = 1.2 * 1.2 / (2.0 * FRICTION_MPS2);
        assert!((x[0] - want).abs() < 1e-3 && x[2] == 0.0, "{} vs {want}", x[0]);
    }

    /// Moving the robot forward by 1 m brings a ball 2 m ahead to 1 m ahead; turning left by
    /// 90° puts it on the right.
    #[test]
    fn odometry_moves_the_frame() {
        let x = Vector::<4>::new(2.0, 0.0, 0.0, 0.0);
        let a = shift(&x, &[1.0, 0.0, 0.0]);
        assert!((a[0] - 1.0).abs() < 1e-12 && a[1].abs() < 1e-12);
        let b = shift(&x, &[0.0, 0.0, core::f64::consts::FRAC_PI_2]);
        assert!(b[0].abs() < 1e-12 && (b[1] + 2.0).abs() < 1e-12);
    }
}
