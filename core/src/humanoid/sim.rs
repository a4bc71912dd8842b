//! A humanoid on the SPL field: walks to random targets while turning, pans its head, sees
//! features in a limited field of view, and gets kidnapped. Biped odometry is biased per run
//! and noisy, rotation worst (§4.2.2). Percept angles carry independent noise plus a per-image
//! common offset of the vertical angle (the camera's pitch error: correlated within an image).
//! The audience beyond the touchlines produces systematic false positives at fixed places,
//! heavily during one phase of the run (thesis fig. 7.7).

use super::{CAMERA_HEIGHT_M, FeatureClass, Field, Percept, Pose, predict};
use crate::math::wrap_angle;
use crate::sim::rng::SimRng;
use alloc::vec::Vec;
use rand::{RngExt, SeedableRng};

/// Settings of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunConfig {
    pub seed: u64,
    pub seconds: f64,
    pub frame_hz: f64,
    /// Kidnappings every this many seconds (the first after one period).
    pub kidnap_every_s: f64,
    /// Per-frame probability of each audience false positive in view, normally and during
    /// the false-positive phase.
    pub false_positive_rate: f64,
    pub false_positive_phase_rate: f64,
    /// The phase (s).
    pub false_positive_phase: (f64, f64),
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            seed: 0,
            seconds: 180.0,
            frame_hz: 15.0,
            kidnap_every_s: 60.0,
            false_positive_rate: 0.05,
            false_positive_phase_rate: 0.6,
            false_positive_phase: (20.0, 50.0),
        }
    }
}

/// Angular noise of a percept (rad): horizontal, vertical, and the per-image common vertical.
pub const SIGMA_BEARING: f64 = 0.035;
pub const SIGMA_DEPRESSION: f64 = 0.02;
pub const SIGMA_IMAGE_PITCH: f64 = 0.015;
/// Half the camera's horizontal field of view (rad) and its range (m).
pub const HALF_FOV: f64 = 0.54;
pub const RANGE_M: f64 = 5.0;

/// One camera frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub t: f64,
    /// Odometry since the previous frame, in the previous frame's robot coordinates.
    pub odometry: Pose,
    pub percepts: Vec<Percept>,
    /// Field lines seen in this image.
    pub lines: Vec<super::lines::LinePercept>,
    pub truth: Pose,
    pub kidnapped: bool,
}

fn normal(r: &mut SimRng) -> f64 {
    r.sample(rand_distr::StandardNormal)
}

/// Fixed audience places beyond the touchlines that look like goal posts or crossings.
pub fn audience(field: &Field) -> Vec<(FeatureClass, f64, f64)> {
    let hy = field.dims.width / 2.0 + 0.9;
    alloc::vec![
        (FeatureClass::YellowGoalPost, -2.0, hy),
        (FeatureClass::BlueGoalPost, 1.5, hy),
        (FeatureClass::TCrossing, 3.5, -hy),
        (FeatureClass::LCrossing, -3.0, -hy),
        (FeatureClass::YellowGoalPost, 0.5, -hy),
    ]
}

fn random_pose(field: &Field, r: &mut SimRng) -> Pose {
    let (hx, hy) = (field.dims.length / 2.0 - 0.3, field.dims.width / 2.0 - 0.3);
    [
        hx * (2.0 * r.random::<f64>() - 1.0),
        hy * (2.0 * r.random::<f64>() - 1.0),
        wrap_angle(7.0 * r.random::<f64>()),
    ]
}

/// Composes a pose with an increment in its own frame.
pub fn compose(p: &Pose, d: &Pose) -> Pose {
    let (s, c) = libm::sincos(p[2]);
    [p[0] + c * d[0] - s * d[1], p[1] + s * d[0] + c * d[1], wrap_angle(p[2] + d[2])]
}

/// Simulates a run; the robot starts at a known pose on its own half's sideline.
pub fn run(field: &Field, cfg: &RunConfig) -> (Pose, Vec<Frame>) {
    let mut r = SimRng::seed_from_u64(cfg.seed ^ 0x0050_CCE7);
    let dt = 1.0 / cfg.frame_hz;
    let start: Pose = [-2.0, -field.dims.width / 2.0, core::f64::consts::FRAC_PI_2];
    let mut pose = start;
    let mut target = random_pose(field, &mut r);
    // Per-run odometry bias: translation scale ±10 %, rotation scale ±25 %.
    let (scale_t, scale_r) =
        (1.0 + 0.1 * (2.0 * r.random::<f64>() - 1.0), 1.0 + 0.25 * (2.0 * r.random::<f64>() - 1.0));
    let audience = audience(field);
    let field_lines = super::lines::field_lines(&field.dims);
    let mut frames = Vec::new();
    let mut next_kidnap = cfg.kidnap_every_s;
    let steps = (cfg.seconds * cfg.frame_hz) as usize;
    for k in 0..steps {
        let t = k as f64 * dt;
        // Walking: turn towards the target, walk when roughly facing it.
        let (gx, gy) = (target[0] - pose[0], target[1] - pose[1]);
        if libm::hypot(gx, gy) < 0.3 {
            target = random_pose(field, &mut r);
        }
        let err = wrap_angle(libm::atan2(gy, gx) - pose[2]);
        let turn = err.clamp(-0.5 * dt, 0.5 * dt);
        let fwd = if err.abs() < 0.6 { 0.2 * dt } else { 0.03 * dt };
        let step: Pose = [
            fwd * (1.0 + 0.1 * normal(&mut r)),
            0.01 * dt * normal(&mut r),
            turn + 0.02 * dt * normal(&mut r),
        ];
        pose = compose(&pose, &step);
        pose[0] = pose[0].clamp(-field.dims.length / 2.0 - 0.6, field.dims.length / 2.0 + 0.6);
        pose[1] = pose[1].clamp(-field.dims.width / 2.0 - 0.6, field.dims.width / 2.0 + 0.6);
        // What the robot believes it did.
        let odometry: Pose = [
            step[0] * scale_t + 0.1 * step[0].abs() * normal(&mut r),
            step[1] * scale_t + 0.1 * step[0].abs() * normal(&mut r),
            step[2] * scale_r + 0.25 * step[2].abs() * normal(&mut r) + 0.003 * normal(&mut r),
        ];
        let mut kidnapped = false;
        if t >= next_kidnap {
            pose = random_pose(field, &mut r);
            next_kidnap += cfg.kidnap_every_s;
            kidnapped = true;
        }
        // The head pans ±1.5 rad with a 4 s period.
        let head = 1.5 * libm::sin(2.0 * core::f64::consts::PI * t / 4.0);
        let pitch_error = SIGMA_IMAGE_PITCH * normal(&mut r);
        let mut percepts = Vec::new();
        let see = |class, fx: f64, fy: f64, p_detect: f64, r: &mut SimRng, out: &mut Vec<Percept>| {
            let (b, d) = predict(&pose, fx, fy);
            let dist = CAMERA_HEIGHT_M / libm::tan(d);
            if wrap_angle(b - head).abs() > HALF_FOV || !(0.3..=RANGE_M).contains(&dist) {
                return;
            }
            if r.random::<f64>() > p_detect {
                return;
            }
            let depression = d + SIGMA_DEPRESSION * normal(r) + pitch_error;
            if depression <= 0.01 {
                return;
            }
            out.push(Percept { class, bearing: wrap_angle(b + SIGMA_BEARING * normal(r)), depression });
        };
        for f in &field.features {
            see(f.class, f.x, f.y, 0.7, &mut r, &mut percepts);
        }
        let fp = if t >= cfg.false_positive_phase.0 && t < cfg.false_positive_phase.1 {
            cfg.false_positive_phase_rate
        } else {
            cfg.false_positive_rate
        };
        for &(class, x, y) in &audience {
            see(class, x, y, fp, &mut r, &mut percepts);
        }
        // Lines: seen when the foot of the perpendicular is painted, in view and within 3 m.
        let mut lines = Vec::new();
        for l in &field_lines {
            let m = super::lines::measure(&pose, l);
            let (fx, fy) = (m.rho * libm::cos(m.alpha), m.rho * libm::sin(m.alpha));
            let (s, c) = libm::sincos(pose[2]);
            let (wx, wy) = (pose[0] + c * fx - s * fy, pose[1] + s * fx + c * fy);
            let along = if l.beta == 0.0 { wy } else { wx };
            let bearing = libm::atan2(fy, fx);
            if m.rho < 3.0
                && m.rho > 0.2
                && along >= l.extent.0
                && along <= l.extent.1
                && wrap_angle(bearing - head).abs() < HALF_FOV
                && r.random::<f64>() < 0.6
            {
                lines.push(super::lines::LinePercept {
                    rho: m.rho + (0.03 + 0.05 * m.rho) * normal(&mut r),
                    alpha: wrap_angle(m.alpha + 0.03 * normal(&mut r)),
                });
            }
        }
        frames.push(Frame { t, odometry, percepts, lines, truth: pose, kidnapped });
    }
    (start, frames)
}
