//! Throw-away diagnostic: how much of the odometry's heading error in the simulated office do
//! the magnetic disturbances explain, instantly or through the orientation filter's gains?
use lodestone_core::event::SensorEvent;
use lodestone_core::gait::{GaitConfig, GaitOdometry};
use lodestone_core::math::wrap_angle;
use lodestone_core::orientation::OrientationConfig;
use nalgebra::Vector3;

fn main() {
    let plan = lodestone_core::sim::office::office_plan();
    let n: u64 = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(10);
    let (mut s_raw, mut s_inst, mut s_lag, mut cnt) = (0.0, 0.0, 0.0, 0.0);
    for seed in 1..=n {
        let (_, test_cfg) = lodestone_mapping::demo::demo_walks(seed);
        let out = lodestone_core::sim::simulate(&plan, &test_cfg).expect("sim");
        let mut odo = GaitOdometry::new(GaitConfig::default(), OrientationConfig::default());
        let mut truth: Option<lodestone_core::event::TruthPose> = None;
        let mut e_lag = 0.0;
        let mut rows = Vec::new();
        for ev in &out.events {
            if let SensorEvent::TruthPose(t) = ev {
                truth = Some(*t);
            }
            if let Some(step) = odo.push(ev) {
                let keep = odo.take_mag_keep();
                let Some(t) = truth else { continue };
                let a = out.magnetic.heading_anomaly(Vector3::new(t.x_m, t.y_m, 1.2));
                e_lag += (1.0 - keep) * wrap_angle(a - e_lag);
                let err = wrap_angle(step.heading_world_rad - t.heading_world_rad);
                rows.push((err, a, e_lag));
            }
        }
        // Slow parts only: centred 15-step means (circular via sin/cos would be exact; errors are small).
        let w = 7usize;
        let rows: Vec<(f64, f64, f64)> = (w..rows.len().saturating_sub(w))
            .map(|i| {
                let sl = &rows[i - w..=i + w];
                let k = sl.len() as f64;
                (
                    sl.iter().map(|r| r.0).sum::<f64>() / k,
                    sl.iter().map(|r| r.1).sum::<f64>() / k,
                    sl.iter().map(|r| r.2).sum::<f64>() / k,
                )
            })
            .collect();
        let m = |f: &dyn Fn(&(f64, f64, f64)) -> f64| {
            let mean = rows.iter().map(f).sum::<f64>() / rows.len() as f64;
            (rows.iter().map(|r| (f(r) - mean).powi(2)).sum::<f64>() / rows.len() as f64).sqrt().to_degrees()
        };
        let (r0, r1, r2) = (m(&|r| r.0), m(&|r| wrap_angle(r.0 - r.1)), m(&|r| wrap_angle(r.0 - r.2)));
        let (r1b, r2b) = (m(&|r| wrap_angle(r.0 + r.1)), m(&|r| wrap_angle(r.0 + r.2)));
        println!(
            "seed {seed}: steps {} rms err {r0:.1}°, minus instant {r1:.1}° (+ {r1b:.1}°), minus lagged {r2:.1}° (+ {r2b:.1}°)",
            rows.len()
        );
        s_raw += r0 * r0 * rows.len() as f64;
        s_inst += r1 * r1 * rows.len() as f64;
        s_lag += r2 * r2 * rows.len() as f64;
        cnt += rows.len() as f64;
    }
    println!(
        "all: {:.1}° / instant {:.1}° / lagged {:.1}°",
        (s_raw / cnt).sqrt(),
        (s_inst / cnt).sqrt(),
        (s_lag / cnt).sqrt()
    );
}
