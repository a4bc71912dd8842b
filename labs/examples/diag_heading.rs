//! Diagnostic: how peaked are walking directions on a floor? Histograms (mod 180°, 10° bins) of
//! the survey legs' true directions (tap to tap, legs ≥ 4 m, length-weighted), the test walks'
//! legs, and the plan's wall directions.
use lodestone_core::event::waypoints_of;

fn hist(items: &[(f64, f64)]) -> Vec<f64> {
    let mut h = vec![0.0; 18];
    let tot: f64 = items.iter().map(|i| i.1).sum();
    for &(a, w) in items {
        let d = a.rem_euclid(std::f64::consts::PI).to_degrees();
        h[((d / 10.0) as usize).min(17)] += w / tot;
    }
    h
}

fn legs(walks: &[Vec<lodestone_core::event::SensorEvent>]) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    for ev in walks {
        for w in waypoints_of(ev).windows(2) {
            let (dx, dy) = (w[1].x_m - w[0].x_m, w[1].y_m - w[0].y_m);
            let l = dx.hypot(dy);
            if l >= 4.0 {
                out.push((dy.atan2(dx), l));
            }
        }
    }
    out
}

fn main() -> anyhow::Result<()> {
    let dir = std::path::PathBuf::from(std::env::args().nth(1).expect("floor dir"));
    let threads = lodestone_mapping::import::default_threads();
    let (floor, test, surveys) = lodestone_mapping::eval::load_floor_split(&dir, 5, threads)?;
    // The plan's length-weighted wall directions (the filter's own 1° histogram) in 10° bins.
    let walls: Vec<f64> =
        lodestone_core::phone::wall_directions(&floor.plan).chunks(10).map(|c| c.iter().sum()).collect();
    let p = |name: &str, h: Vec<f64>| {
        println!("{name:8} {}", h.iter().map(|v| format!("{:4.0}", 100.0 * v)).collect::<Vec<_>>().join(""));
    };
    println!("{:8} {}", "deg", (0..18).map(|i| format!("{:4}", i * 10)).collect::<String>());
    p("surveys", hist(&legs(&surveys)));
    p("tests", hist(&legs(&test)));
    p("walls", walls);
    // Odometry leg direction minus the taps' direction, per leg ≥ 4 m with ≥ 2 m of odometry,
    // over the survey and test walks (the step model calibrated on all surveys: a
    // diagnostic, not an evaluation).
    let per: Vec<_> = surveys.iter().map(|e| lodestone_core::gait::track::survey_pairs(e)).collect();
    let model = lodestone_core::gait::track::select_step_model(&per)
        .unwrap_or(lodestone_core::gait::track::StepModel::DEFAULT);
    let diffs: Vec<f64> = surveys
        .iter()
        .chain(test.iter())
        .flat_map(|ev| lodestone_labs::leg_heading_errors(ev, &model, 4.0))
        .filter(|&(_, odometry_m)| odometry_m >= 2.0)
        .map(|(d, _)| d.to_degrees())
        .collect();
    let n = diffs.len() as f64;
    for lim in [30.0, 60.0, 90.0, 135.0] {
        println!(
            "legs with |odometry − taps| > {lim}°: {:.1} %",
            100.0 * diffs.iter().filter(|d| d.abs() > lim).count() as f64 / n
        );
    }
    println!("{} legs", diffs.len());
    Ok(())
}
