//! A humanoid on the SPL field: walks to random targets while turning, pans its head, sees
//! features in a limited field of view, and gets kidnapped. Biped odometry is biased per run
//! and noisy, rotation worst (§4.2.2). Percept angles carry independent noise plus a per-image
//! common offset of the vertical angle (the camera's pitch error: correlated within an image).
//! The audience beyond the touchlines produces systematic false positives at fixed places,
//! heavily during one phase of the run (thesis fig. 7.7).

use super::lines::{FieldLine, SegmentPercept};
use super::{CAMERA_HEIGHT_M, FeatureClass, Field, Percept, Pose, predict};
use crate::math::wrap_angle;
use crate::random::SimRng;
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
/// How far field lines are seen (m).
pub const LINE_RANGE_M: f64 = 3.0;

/// One camera frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub t: f64,
    /// Odometry since the previous frame, in the previous frame's robot coordinates.
    pub odometry: Pose,
    pub percepts: Vec<Percept>,
    /// Field-line segments seen in this image (robot frame, ends as the camera saw them).
    pub lines: Vec<SegmentPercept>,
    pub truth: Pose,
    pub kidnapped: bool,
}

fn normal(r: &mut SimRng) -> f64 {
    crate::random::normal(r)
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

/// The edges of the audience's boards, 0.9 m beyond the touchlines, as lines.
pub fn audience_boards(field: &Field) -> Vec<FieldLine> {
    let hy = field.dims.width / 2.0 + 0.9;
    [hy, -hy]
        .iter()
        .map(|&c| FieldLine { beta: core::f64::consts::FRAC_PI_2, c, extent: (-3.0, 3.0) })
        .collect()
}

/// The part of the painted line `l` that a robot at `pose` sees, its head turned to `head`
/// (robot frame): within `half_fov` (< π/2) of the view direction and `range` m. Exact ends,
/// robot frame.
pub fn seen_part(pose: &Pose, l: &FieldLine, head: f64, half_fov: f64, range: f64) -> Option<SegmentPercept> {
    let (n, a) = (l.normal_axis(), 1 - l.normal_axis());
    let mut p0 = [0.0; 2];
    p0[n] = l.c;
    p0[a] = l.extent.0;
    let mut u = [0.0; 2];
    u[a] = 1.0;
    let (s, c) = libm::sincos(pose[2]);
    let (dx, dy) = (p0[0] - pose[0], p0[1] - pose[1]);
    let q0 = [c * dx + s * dy, -s * dx + c * dy];
    let v = [c * u[0] + s * u[1], -s * u[0] + c * u[1]];
    let (mut lo, mut hi) = (0.0f64, l.extent.1 - l.extent.0);
    // Within the range: |q0 + t v|² ≤ range².
    let b = q0[0] * v[0] + q0[1] * v[1];
    let disc = b * b - (q0[0] * q0[0] + q0[1] * q0[1] - range * range);
    if disc < 0.0 {
        return None;
    }
    lo = lo.max(-b - libm::sqrt(disc));
    hi = hi.min(-b + libm::sqrt(disc));
    // Within the view: counter-clockwise of its right edge, clockwise of its left edge.
    let cross = |e: [f64; 2], q: [f64; 2]| e[0] * q[1] - e[1] * q[0];
    for (ang, sign) in [(head - half_fov, 1.0), (head + half_fov, -1.0)] {
        let e = [libm::cos(ang), libm::sin(ang)];
        let (a0, a1) = (sign * cross(e, q0), sign * cross(e, v));
        if a1.abs() < 1e-12 {
            if a0 < 0.0 {
                return None;
            }
        } else if a1 > 0.0 {
            lo = lo.max(-a0 / a1);
        } else {
            hi = hi.min(-a0 / a1);
        }
    }
    (hi - lo > 1e-9).then(|| SegmentPercept {
        a: [q0[0] + lo * v[0], q0[1] + lo * v[1]],
        b: [q0[0] + hi * v[0], q0[1] + hi * v[1]],
    })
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
    let boards = audience_boards(field);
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
        // Lines: the part of each painted line inside the view and the line range; its two
        // ends carry the percepts' angular noise and the image's pitch error.
        let mut lines = Vec::new();
        let noisy = |s: SegmentPercept, r: &mut SimRng| -> Option<SegmentPercept> {
            let mut end = |p: [f64; 2]| {
                let b = libm::atan2(p[1], p[0]) + SIGMA_BEARING * normal(r);
                let dep = libm::atan2(CAMERA_HEIGHT_M, libm::hypot(p[0], p[1]))
                    + SIGMA_DEPRESSION * normal(r)
                    + pitch_error;
                (dep > 0.01).then(|| {
                    let d = CAMERA_HEIGHT_M / libm::tan(dep);
                    [d * libm::cos(b), d * libm::sin(b)]
                })
            };
            Some(SegmentPercept { a: end(s.a)?, b: end(s.b)? })
        };
        for l in &field_lines {
            if let Some(s) = seen_part(&pose, l, head, HALF_FOV, LINE_RANGE_M)
                && s.length() >= 0.3
                && s.line().rho > 0.2
                && r.random::<f64>() < 0.6
                && let Some(z) = noisy(s, &mut r)
            {
                lines.push(z);
            }
        }
        // The audience's boards beyond the touchlines look like lines too.
        for l in &boards {
            if let Some(s) = seen_part(&pose, l, head, HALF_FOV, LINE_RANGE_M)
                && s.length() >= 0.3
                && r.random::<f64>() < 0.5 * fp
                && let Some(z) = noisy(s, &mut r)
            {
                lines.push(z);
            }
        }
        frames.push(Frame { t, odometry, percepts, lines, truth: pose, kidnapped });
    }
    (start, frames)
}
