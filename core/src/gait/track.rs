//! Dead reckoning over a recorded walk, and the step model fitted on survey walks.
//!
//! [`StepModel`] is one floor's (or one walker's) step-length model and calibration: how the
//! step length follows the cadence or the vertical amplitude, whether steps that stray from
//! the OS heading walk along it, the stride scale and the heading offset of the floor against
//! magnetic north. It is fitted on survey walks ([`fit_step_model`]), stored in the map
//! bundle, and read by the localizer, the command line's dead reckoning and the SDK.

use super::calibration::{Calibration, DisplacementPair, fit_similarity};
use super::{GaitConfig, GaitOdometry, StepEvent};
use crate::event::{PositionEstimate, SensorEvent, Waypoint, waypoints_of};
use crate::geometry::Vec2;
use crate::orientation::OrientationConfig;
use alloc::vec::Vec;
use serde::{Deserialize, Serialize};

/// The step-length model and its calibration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepModel {
    /// How much the step length follows the cadence ([`GaitConfig::cadence_weight`]: 0 a
    /// constant stride … 1 the walk ratio).
    pub cadence_weight: f64,
    /// Factor on every step length (1: the gait model's own stride).
    pub stride_scale: f64,
    /// Added to every step heading (rad): magnetic declination plus the plan's rotation
    /// against magnetic north.
    pub heading_offset_rad: f64,
    /// Tap-to-tap displacement pairs the fit used (0: not fitted).
    #[serde(default)]
    pub pairs: usize,
    /// Root-mean-square residual of the fit (m; 0: not fitted).
    #[serde(default)]
    pub rms_residual_m: f64,
    /// [`GaitConfig::os_heading_guard_rad`]: chosen with the cadence weight on the surveys
    /// (`None`: never; `docs/experiments/os-heading-guard.md`).
    #[serde(default)]
    pub os_heading_guard_rad: Option<f64>,
    /// [`GaitConfig::amplitude_exponent`]: chosen with the cadence weight on the surveys
    /// (0: the step length does not follow the amplitude;
    /// `docs/experiments/step-length-amplitude.md`).
    #[serde(default)]
    pub amplitude_exponent: f64,
}

impl StepModel {
    /// The uncalibrated walk-ratio model.
    pub const DEFAULT: StepModel = StepModel {
        cadence_weight: 1.0,
        stride_scale: 1.0,
        heading_offset_rad: 0.0,
        pairs: 0,
        rms_residual_m: 0.0,
        os_heading_guard_rad: None,
        amplitude_exponent: 0.0,
    };

    /// The model of `candidate`'s odometry with the fitted similarity `fit`.
    pub fn from_fit(candidate: Candidate, fit: &Calibration) -> StepModel {
        StepModel {
            cadence_weight: candidate.cadence_weight,
            stride_scale: fit.scale,
            heading_offset_rad: fit.heading_offset_rad,
            pairs: fit.pairs,
            rms_residual_m: fit.rms_residual_m,
            os_heading_guard_rad: candidate.os_heading_guard_rad,
            amplitude_exponent: candidate.amplitude_exponent,
        }
    }

    /// The stride scale and heading offset as a similarity applied to displacements.
    pub fn calibration(&self) -> Calibration {
        Calibration {
            scale: self.stride_scale,
            heading_offset_rad: self.heading_offset_rad,
            pairs: self.pairs,
            rms_residual_m: self.rms_residual_m,
        }
    }

    /// The gait odometry's settings for this model (the defaults but its step-length model
    /// and guard).
    pub fn gait(&self) -> GaitConfig {
        GaitConfig {
            cadence_weight: self.cadence_weight,
            os_heading_guard_rad: self.os_heading_guard_rad,
            amplitude_exponent: self.amplitude_exponent,
            ..GaitConfig::default()
        }
    }

    /// The same odometry, uncalibrated.
    fn uncalibrated(&self) -> StepModel {
        StepModel {
            cadence_weight: self.cadence_weight,
            os_heading_guard_rad: self.os_heading_guard_rad,
            amplitude_exponent: self.amplitude_exponent,
            ..StepModel::DEFAULT
        }
    }
}

impl Default for StepModel {
    fn default() -> Self {
        StepModel::DEFAULT
    }
}

/// Step-length models tried by [`fit_step_model`] (cadence weights).
pub const CADENCE_WEIGHTS: [f64; 3] = [0.0, 0.5, 1.0];

/// The OS-heading guards tried by [`fit_step_model`] (rad): none, and 30°.
pub const OS_HEADING_GUARDS: [Option<f64>; 2] = [None, Some(30.0 * core::f64::consts::PI / 180.0)];

/// The amplitude exponents tried by [`fit_step_model`] with a constant stride.
pub const AMPLITUDE_EXPONENTS: [f64; 3] = [0.25, 0.5, 0.75];

/// One odometry [`fit_step_model`] tries: a cadence weight or an amplitude exponent, and an
/// OS-heading guard.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    pub cadence_weight: f64,
    pub os_heading_guard_rad: Option<f64>,
    pub amplitude_exponent: f64,
}

/// Every step-length model (each cadence weight, then each amplitude exponent with a constant
/// stride) with every guard, in the order of [`survey_pairs`]' lists.
pub fn candidates() -> impl Iterator<Item = Candidate> {
    OS_HEADING_GUARDS.into_iter().flat_map(|g| {
        let cadence = CADENCE_WEIGHTS.into_iter().map(move |a| Candidate {
            cadence_weight: a,
            os_heading_guard_rad: g,
            amplitude_exponent: 0.0,
        });
        let amplitude = AMPLITUDE_EXPONENTS.into_iter().map(move |b| Candidate {
            cadence_weight: 0.0,
            os_heading_guard_rad: g,
            amplitude_exponent: b,
        });
        cadence.chain(amplitude)
    })
}

/// Robust scale of the similarity fit's residuals (m, [`fit_similarity`]'s Cauchy weights).
const FIT_SCALE_M: f64 = 3.0;

/// What [`dead_reckoning`] produced.
#[derive(Debug, Clone, Default)]
pub struct OdometryTrack {
    /// One at the start, then one per step.
    pub estimates: Vec<PositionEstimate>,
    /// The steps themselves, before the calibration.
    pub steps: Vec<StepEvent>,
    /// Per step: the walking heading minus the OS rotation vector's device-y heading (rad).
    pub os_heading_diff_rad: Vec<f64>,
}

/// Dead reckoning with the gait odometry from `start` (position known), every step corrected
/// by `model`'s calibration. Steps up to the start's time only train the odometry.
pub fn dead_reckoning(events: &[SensorEvent], start: &Waypoint, model: &StepModel) -> OdometryTrack {
    let cal = model.calibration();
    let mut odo = GaitOdometry::new(model.gait(), OrientationConfig::default());
    let mut pos = Vec2::new(start.x_m, start.y_m);
    let mut track = OdometryTrack {
        estimates: alloc::vec![PositionEstimate {
            floor_probability: None,
            t_ns: start.t_ns,
            x_m: pos.x,
            y_m: pos.y,
            floor: None,
            heading_world_rad: None,
            accuracy_m: 1.0,
            confidence: 0.0,
            fixed: true,
        }],
        steps: Vec::new(),
        os_heading_diff_rad: Vec::new(),
    };
    let mut os_heading = None;
    let mut travelled = 0.0;
    for ev in events {
        if let SensorEvent::RotationVector(r) = ev {
            os_heading = crate::pdr::device_y_heading(r.quaternion_wxyz());
        }
        let Some(step) = odo.push(ev) else { continue };
        if step.t_ns <= start.t_ns {
            continue;
        }
        if let Some(h) = os_heading {
            track.os_heading_diff_rad.push(crate::math::wrap_angle(step.heading_world_rad - h));
        }
        track.steps.push(step);
        let d = cal.apply(step_vector(&step));
        pos = pos + d;
        travelled += step.length_m * cal.scale;
        track.estimates.push(PositionEstimate {
            floor_probability: None,
            t_ns: step.t_ns,
            x_m: pos.x,
            y_m: pos.y,
            floor: None,
            heading_world_rad: Some(crate::math::wrap_angle(step.heading_world_rad + cal.heading_offset_rad)),
            // Dead reckoning drifts: a few percent of the distance walked.
            accuracy_m: 1.0 + 0.05 * travelled,
            confidence: step.confidence,
            fixed: true,
        });
    }
    track
}

/// A step's displacement (m, world frame, uncalibrated).
fn step_vector(s: &StepEvent) -> Vec2 {
    Vec2::new(
        s.length_m * crate::math::cos(s.heading_world_rad),
        s.length_m * crate::math::sin(s.heading_world_rad),
    )
}

/// Odometry-versus-truth displacement pairs between consecutive waypoints of one walk, with
/// `model`'s odometry and no calibration.
pub fn displacement_pairs(events: &[SensorEvent], model: &StepModel) -> Vec<DisplacementPair> {
    let wps = waypoints_of(events);
    let Some(first) = wps.first() else { return Vec::new() };
    let track = dead_reckoning(events, first, &model.uncalibrated());
    wps.windows(2)
        .map(|w| {
            let odometry = track
                .steps
                .iter()
                .filter(|s| s.t_ns > w[0].t_ns && s.t_ns <= w[1].t_ns)
                .fold(Vec2::default(), |acc, s| acc + step_vector(s));
            DisplacementPair { odometry, truth: Vec2::new(w[1].x_m - w[0].x_m, w[1].y_m - w[0].y_m) }
        })
        .collect()
}

/// One survey's displacement pairs for each of [`candidates`]. A survey without the OS
/// rotation vector gives the guarded candidates the unguarded pairs.
pub fn survey_pairs(events: &[SensorEvent]) -> Vec<Vec<DisplacementPair>> {
    candidates()
        .map(|c| {
            displacement_pairs(
                events,
                &StepModel {
                    cadence_weight: c.cadence_weight,
                    os_heading_guard_rad: c.os_heading_guard_rad,
                    amplitude_exponent: c.amplitude_exponent,
                    ..StepModel::DEFAULT
                },
            )
        })
        .collect()
}

/// The step model with the smallest robust residual over all surveys' pairs (indexed
/// `[survey][candidate]`, as [`survey_pairs`] gives them); `None` when no candidate has a
/// usable pair. A tie keeps the earlier candidate (no guard before a guard).
pub fn select_step_model(per_survey: &[Vec<Vec<DisplacementPair>>]) -> Option<StepModel> {
    candidates()
        .enumerate()
        .filter_map(|(i, c)| {
            let pairs: Vec<DisplacementPair> =
                per_survey.iter().flat_map(|s| s.get(i).into_iter().flatten().copied()).collect();
            fit_similarity(&pairs, FIT_SCALE_M).map(|fit| StepModel::from_fit(c, &fit))
        })
        .reduce(|best, m| if m.rms_residual_m < best.rms_residual_m { m } else { best })
}

/// Fits the step model on survey walks (each with its taps): for each of [`candidates`] the
/// similarity (stride scale, heading offset) of the tap-to-tap displacements, keeping the
/// candidate with the smallest robust residual. `None` when no survey has two taps with a step
/// between them.
pub fn fit_step_model<E: crate::exec::Executor>(surveys: &[&[SensorEvent]], exec: &E) -> Option<StepModel> {
    let per_survey = exec.map(surveys, &|e| survey_pairs(e));
    select_step_model(&per_survey)
}
