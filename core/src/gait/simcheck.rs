//! Scoring the odometry against a simulator's exact truth (used by the tests and by
//! `cargo run --release -p lodestone-core --example odometry_report`).

use super::{GaitConfig, GaitOdometry};
use crate::event::{SensorEvent, TimeNs, TruthPose};
use crate::math::wrap_angle;
use crate::orientation::OrientationConfig;
use crate::sim::SimOutput;
use alloc::vec;
use alloc::vec::Vec;

/// How well the odometry did on one simulated walk.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdoReport {
    pub steps_true: usize,
    pub steps_est: usize,
    pub dist_true: f64,
    pub dist_est: f64,
    pub median_heading_err_deg: f64,
    pub p90_heading_err_deg: f64,
}

/// The truth pose in force at `t` (the last one at or before it, else the first).
pub(crate) fn truth_at(poses: &[TruthPose], t: TimeNs) -> &TruthPose {
    let i = poses.partition_point(|p| p.t_ns <= t).saturating_sub(1);
    &poses[i]
}

/// The simulator's truth poses, in time order.
pub(crate) fn truth_poses(out: &SimOutput) -> Vec<TruthPose> {
    out.events
        .iter()
        .filter_map(|e| if let SensorEvent::TruthPose(p) = e { Some(*p) } else { None })
        .collect()
}

/// Runs the odometry over a simulated log and compares it with the simulator's truth: step
/// count, walked distance, and the per-step heading error against the true torso heading.
pub fn evaluate(out: &SimOutput, gait: GaitConfig, orient: OrientationConfig) -> OdoReport {
    let poses = truth_poses(out);
    let mut odo = GaitOdometry::new(gait, orient);
    let mut steps = vec![];
    for e in &out.events {
        if let Some(s) = odo.push(e) {
            steps.push(s);
        }
    }
    let mut errs: Vec<f64> = steps
        .iter()
        .map(|s| {
            let p = truth_at(&poses, s.t_ns);
            wrap_angle(s.heading_world_rad - p.heading_world_rad).abs().to_degrees()
        })
        .collect();
    errs.sort_by(f64::total_cmp);
    let q = |f: f64| if errs.is_empty() { f64::NAN } else { errs[((errs.len() - 1) as f64 * f) as usize] };
    OdoReport {
        steps_true: out.steps_ns.len(),
        steps_est: steps.iter().map(|s| s.steps as usize).sum(),
        dist_true: out.distance_m,
        dist_est: steps.iter().map(|s| s.length_m).sum(),
        median_heading_err_deg: q(0.5),
        p90_heading_err_deg: q(0.9),
    }
}
