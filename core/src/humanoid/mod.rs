//! The robot-soccer frontend (thesis §2.1, §5.1, ch. 7): a humanoid localizes on an SPL field
//! from camera percepts of mostly ambiguous point features, with poor biped odometry, audience
//! false positives and kidnappings.
//!
//! - [`Field`]: the field's point features by class (L, T, X crossings, penalty marks, goal
//!   posts by goal colour) from serde dimensions (9 × 6 m defaults).
//! - The sensor model: a percept is (horizontal angle, vertical angle) of a feature seen by a
//!   camera at a known height — spherical coordinates, where pixel noise is homogeneous
//!   (§5.1.1.4); distance follows from the vertical angle.
//! - [`sim`]: the robot, its odometry, head panning, percepts, false positives, kidnappings.
//! - [`mht`]: the selective multi-hypothesis UKF of ch. 7; [`pf`]: the particle-filter
//!   baseline.
//! - [`models`]: the Cartesian / cylindrical / spherical sensor-model comparison (§5.1.1.4).
//! - [`ball`]: the local ball model with friction (§8.1.3).
//! - [`lines`]: field-line segments — app. A's consistent correspondences of an image's
//!   segments (main-direction accumulator, skipping enumeration) and app. B's line update.

pub mod ball;
pub mod lines;
pub mod mht;
pub mod models;
pub mod pf;
pub mod sim;

use crate::math::wrap_angle;
use alloc::vec::Vec;

use serde::{Deserialize, Serialize};

/// Classes of point features (each has several places on the field: ambiguous).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FeatureClass {
    LCrossing,
    TCrossing,
    XCrossing,
    PenaltyMark,
    /// Goal posts by goal colour (the thesis's era: a blue and a yellow goal), so that the
    /// field's 180° symmetry is broken; each colour has two posts.
    BlueGoalPost,
    YellowGoalPost,
}

/// SPL field dimensions (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FieldDims {
    pub length: f64,
    pub width: f64,
    pub line_width: f64,
    pub circle_radius: f64,
    pub penalty_area_length: f64,
    pub penalty_area_width: f64,
    pub penalty_mark_distance: f64,
    pub goal_width: f64,
}

impl Default for FieldDims {
    fn default() -> Self {
        FieldDims {
            length: 9.0,
            width: 6.0,
            line_width: 0.05,
            circle_radius: 0.75,
            penalty_area_length: 0.6,
            penalty_area_width: 2.2,
            penalty_mark_distance: 1.3,
            goal_width: 1.5,
        }
    }
}

/// A feature on the field.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Feature {
    pub class: FeatureClass,
    pub x: f64,
    pub y: f64,
}

/// The field: its features, centred at the origin, x along the length.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Field {
    pub dims: FieldDims,
    pub features: Vec<Feature>,
}

impl Field {
    pub fn new(d: FieldDims) -> Field {
        let (hx, hy) = (d.length / 2.0, d.width / 2.0);
        let mut f = Vec::new();
        let mut add = |class, x, y| f.push(Feature { class, x, y });
        for sx in [-1.0, 1.0] {
            for sy in [-1.0, 1.0] {
                add(FeatureClass::LCrossing, sx * hx, sy * hy); // field corners
                add(
                    FeatureClass::LCrossing,
                    sx * (hx - d.penalty_area_length),
                    sy * d.penalty_area_width / 2.0,
                );
                add(FeatureClass::TCrossing, sx * hx, sy * d.penalty_area_width / 2.0);
                let post = if sx < 0.0 { FeatureClass::BlueGoalPost } else { FeatureClass::YellowGoalPost };
                add(post, sx * hx, sy * d.goal_width / 2.0);
            }
            add(FeatureClass::PenaltyMark, sx * (hx - d.penalty_mark_distance), 0.0);
        }
        for sy in [-1.0, 1.0] {
            add(FeatureClass::TCrossing, 0.0, sy * hy); // halfway line meets the touchlines
            add(FeatureClass::XCrossing, 0.0, sy * d.circle_radius); // ... and the centre circle
        }
        Field { dims: d, features: f }
    }

    pub fn of_class(&self, c: FeatureClass) -> impl Iterator<Item = &Feature> + '_ {
        self.features.iter().filter(move |f| f.class == c)
    }

    /// Inside the carpet (the field plus a 0.7 m border).
    pub fn contains(&self, x: f64, y: f64) -> bool {
        x.abs() <= self.dims.length / 2.0 + 0.7 && y.abs() <= self.dims.width / 2.0 + 0.7
    }
}

/// A robot pose on the field: x, y (m), heading (rad).
pub type Pose = [f64; 3];

/// Height of the camera above the ground (m), Nao-like.
pub const CAMERA_HEIGHT_M: f64 = 0.5;

/// One percept: a feature's class and its (horizontal, vertical) angles from the robot's body
/// frame (rad; vertical = angle below the horizon).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Percept {
    pub class: FeatureClass,
    pub bearing: f64,
    pub depression: f64,
}

/// Expected (bearing, depression) of a feature at (fx, fy) from `pose`.
#[inline]
pub fn predict(pose: &Pose, fx: f64, fy: f64) -> (f64, f64) {
    let (s, c) = libm::sincos(pose[2]);
    let (gx, gy) = (fx - pose[0], fy - pose[1]);
    let (dx, dy) = (c * gx + s * gy, -s * gx + c * gy);
    let d = libm::sqrt(dx * dx + dy * dy).max(1e-3);
    (libm::atan2(dy, dx), libm::atan2(CAMERA_HEIGHT_M, d))
}

/// The feature's position in the robot frame implied by a percept.
pub fn percept_point(p: &Percept) -> (f64, f64) {
    let d = CAMERA_HEIGHT_M / libm::tan(p.depression.max(1e-3));
    (d * libm::cos(p.bearing), d * libm::sin(p.bearing))
}

/// Poses consistent with two percepts of one image under every assignment of features of their
/// classes (the robot-frame distance between the two points must match the field distance).
pub fn pose_candidates(field: &Field, a: &Percept, b: &Percept, tolerance_m: f64) -> Vec<Pose> {
    let (pa, pb) = (percept_point(a), percept_point(b));
    let dr = libm::hypot(pb.0 - pa.0, pb.1 - pa.1);
    let mut out = Vec::new();
    for fa in field.of_class(a.class) {
        for fb in field.of_class(b.class) {
            if core::ptr::eq(fa, fb) {
                continue;
            }
            let df = libm::hypot(fb.x - fa.x, fb.y - fa.y);
            if (df - dr).abs() > tolerance_m.max(0.15 * dr) {
                continue;
            }
            let th =
                wrap_angle(libm::atan2(fb.y - fa.y, fb.x - fa.x) - libm::atan2(pb.1 - pa.1, pb.0 - pa.0));
            let (s, c) = libm::sincos(th);
            let x = fa.x - (c * pa.0 - s * pa.1);
            let y = fa.y - (s * pa.0 + c * pa.1);
            if field.contains(x, y) {
                out.push([x, y, th]);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_field_has_the_spl_feature_counts() {
        let f = Field::new(FieldDims::default());
        let n = |c| f.of_class(c).count();
        assert_eq!(
            (n(FeatureClass::LCrossing), n(FeatureClass::TCrossing), n(FeatureClass::XCrossing)),
            (8, 6, 2)
        );
        assert_eq!(
            (n(FeatureClass::BlueGoalPost), n(FeatureClass::YellowGoalPost), n(FeatureClass::PenaltyMark)),
            (2, 2, 2)
        );
    }

    /// Correspondence enumeration: the true pose is among the candidates of two exact
    /// percepts, and every candidate explains both percepts.
    #[test]
    fn pose_candidates_contain_the_truth_and_explain_the_percepts() {
        let f = Field::new(FieldDims::default());
        let truth: Pose = [2.0, -1.0, 0.4];
        let see = |class, x, y| {
            let (b, d) = predict(&truth, x, y);
            Percept { class, bearing: b, depression: d }
        };
        let a = see(FeatureClass::LCrossing, 3.9, -1.1);
        let b = see(FeatureClass::PenaltyMark, 3.2, 0.0);
        let c = pose_candidates(&f, &a, &b, 0.05);
        assert!(c.iter().any(|p| (p[0] - truth[0]).abs() < 1e-6
            && (p[1] - truth[1]).abs() < 1e-6
            && wrap_angle(p[2] - truth[2]).abs() < 1e-6));
        for p in &c {
            let explained = |q: &Percept| {
                f.of_class(q.class).any(|g| {
                    let (bb, dd) = predict(p, g.x, g.y);
                    wrap_angle(bb - q.bearing).abs() < 0.05 && (dd - q.depression).abs() < 0.05
                })
            };
            assert!(explained(&a) && explained(&b), "{p:?}");
        }
    }
}

#[cfg(test)]
mod filter_tests {
    use super::mht::{MhtConfig, MhtUkf};
    use super::pf::ParticleLocalizer;
    use super::sim::{RunConfig, run};
    use super::*;

    fn errors(frames: &[sim::Frame], mut step: impl FnMut(&sim::Frame) -> Pose) -> Vec<f64> {
        frames
            .iter()
            .map(|f| {
                let e = step(f);
                libm::hypot(e[0] - f.truth[0], e[1] - f.truth[1])
            })
            .collect()
    }

    /// Both filters track and recover from kidnappings; the multi-hypothesis UKF is the more
    /// accurate (frames more than 10 s after the start or a kidnap).
    #[test]
    fn the_mht_ukf_tracks_through_kidnaps_and_beats_the_particle_filter() {
        let field = Field::new(FieldDims::default());
        let (mut m_sum, mut p_sum, mut n) = (0.0, 0.0, 0usize);
        for seed in 0..3 {
            let (start, frames) = run(&field, &RunConfig { seed, ..RunConfig::default() });
            let mut m = MhtUkf::new(field.clone(), MhtConfig::default(), start);
            let mut p = ParticleLocalizer::new(field.clone(), 100, start, seed);
            let em = errors(&frames, |f| {
                m.step_with_lines(&f.odometry, &f.percepts, &f.lines);
                m.estimate()
            });
            let ep = errors(&frames, |f| {
                p.step_with_lines(&f.odometry, &f.percepts, &f.lines);
                p.estimate()
            });
            let mut since = 0.0;
            for (i, f) in frames.iter().enumerate() {
                since = if f.kidnapped { 0.0 } else { since + 1.0 / 15.0 };
                if since > 10.0 && f.t > 10.0 {
                    m_sum += em[i];
                    p_sum += ep[i];
                    n += 1;
                }
            }
        }
        let (m, p) = (m_sum / n as f64, p_sum / n as f64);
        assert!(m < 0.3 && p < 0.8, "mean error: MHT-UKF {m:.2} m, PF {p:.2} m");
        assert!(m < p, "MHT-UKF {m:.2} m vs PF {p:.2} m");
    }
}
