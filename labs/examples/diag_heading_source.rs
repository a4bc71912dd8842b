//! Diagnostic: which heading should dead reckoning walk along? The test walks of each floor
//! (the eval-floor split, step model from the surveys) dead-reckoned with the odometry's steps
//! along three headings: the odometry's own (device yaw plus the gait's walking direction),
//! the OS rotation vector's (the device's top), and the own one except where it strays more
//! than `LIMIT` degrees from the OS one. Mean error at the waypoints per floor.
//!
//!     cargo run --release -p lodestone-labs --example diag_heading_source -- FLOOR_DIR...
use lodestone_core::eval::score_at_waypoints;
use lodestone_core::event::{PositionEstimate, SensorEvent, waypoints_of};
use lodestone_core::gait::track::{dead_reckoning, select_step_model, survey_pairs};
use lodestone_core::math::wrap_angle;

const LIMITS_DEG: [f64; 3] = [30.0, 45.0, 60.0];

fn main() -> anyhow::Result<()> {
    let threads = lodestone_mapping::import::default_threads();
    let names = ["own", "OS", "own ≤30° of OS", "own ≤45° of OS", "own ≤60° of OS"];
    let mut pooled: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    println!("| floor | {} |", names.join(" | "));
    println!("|---|{}", "---|".repeat(names.len()));
    for dir in std::env::args().skip(1) {
        let dir = std::path::PathBuf::from(dir);
        let (floor, tests, surveys) = lodestone_mapping::eval::load_floor_split(&dir, 5, threads)?;
        let per_survey: Vec<_> = surveys.iter().map(|s| survey_pairs(s)).collect();
        let model = select_step_model(&per_survey).unwrap_or(lodestone_core::gait::track::StepModel::DEFAULT);
        let cal = model.calibration();
        let mut errs: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
        for events in &tests {
            let wps = waypoints_of(events);
            let Some(first) = wps.first() else { continue };
            let track = dead_reckoning(events, first, &model);
            // The OS heading at each step.
            let mut os = Vec::with_capacity(track.steps.len());
            let (mut h, mut k) = (None, 0);
            for ev in events {
                if let SensorEvent::RotationVector(r) = ev {
                    h = lodestone_core::pdr::device_y_heading(r.quaternion_wxyz());
                }
                while k < track.steps.len() && track.steps[k].t_ns <= ev.t_ns() {
                    os.push(h);
                    k += 1;
                }
            }
            os.resize(track.steps.len(), h);
            for (v, out) in errs.iter_mut().enumerate() {
                let (mut x, mut y) = (first.x_m, first.y_m);
                let mut est = vec![PositionEstimate {
                    floor_probability: None,
                    t_ns: first.t_ns,
                    x_m: x,
                    y_m: y,
                    floor: None,
                    heading_world_rad: None,
                    accuracy_m: 1.0,
                    confidence: 0.0,
                    fixed: true,
                }];
                for (s, o) in track.steps.iter().zip(&os) {
                    let own = s.heading_world_rad;
                    let heading = match (v, o) {
                        (0, _) | (_, None) => own,
                        (1, Some(o)) => *o,
                        (_, Some(o)) => {
                            if wrap_angle(own - o).abs() <= LIMITS_DEG[v - 2].to_radians() {
                                own
                            } else {
                                *o
                            }
                        }
                    } + cal.heading_offset_rad;
                    x += cal.scale * s.length_m * heading.cos();
                    y += cal.scale * s.length_m * heading.sin();
                    est.push(PositionEstimate { t_ns: s.t_ns, x_m: x, y_m: y, ..est[0] });
                }
                let (points, _) = score_at_waypoints(&wps[1..], &est);
                out.extend(points.iter().map(|p| p.error_m));
            }
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        println!(
            "| {} | {} |",
            floor.plan.floor_id,
            errs.iter().map(|e| format!("{:.2}", mean(e))).collect::<Vec<_>>().join(" | ")
        );
        for (p, e) in pooled.iter_mut().zip(errs) {
            p.extend(e);
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    println!(
        "| pooled | {} |",
        pooled.iter().map(|e| format!("{:.2}", mean(e))).collect::<Vec<_>>().join(" | ")
    );
    Ok(())
}
