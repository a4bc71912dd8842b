//! Odometry on simulated 10-minute walks (hand and pocket, 16 and 50 Hz, seeds 1–5) against
//! the simulator's truth: the numbers quoted in the odometry issue.
//!
//!     cargo run --release -p lodestone-core --example odometry_report

use lodestone_core::event::SensorEvent;
use lodestone_core::gait::GaitConfig;
use lodestone_core::gait::simcheck::evaluate;
use lodestone_core::orientation::OrientationConfig;
use lodestone_core::sim::office::office_plan;
use lodestone_core::sim::phone::Carry;
use lodestone_core::sim::{SimConfig, simulate};

fn main() {
    println!(
        "{:<7} {:>4} {:>4} {:>16} {:>22} {:>12} {:>9}",
        "carry", "Hz", "seed", "steps est/true", "distance est/true (m)", "heading p50", "p90"
    );
    for carry in [Carry::Hand, Carry::Pocket] {
        for hz in [16.0, 50.0] {
            for seed in 1..=5 {
                let cfg = SimConfig { seconds: 600.0, carry, imu_hz: hz, seed, ..SimConfig::default() };
                let out = match simulate(&office_plan(), &cfg) {
                    Ok(o) => o,
                    Err(e) => {
                        eprintln!("simulation failed: {e}");
                        std::process::exit(1);
                    }
                };
                let r = evaluate(&out, GaitConfig::default(), OrientationConfig::default());
                println!(
                    "{:<7} {:>4} {:>4} {:>7}/{:<5} {:+5.1}% {:>8.1}/{:<6.1} {:+5.1}% {:>11.2}° {:>8.1}°",
                    format!("{carry:?}"),
                    hz,
                    seed,
                    r.steps_est,
                    r.steps_true,
                    100.0 * (r.steps_est as f64 / r.steps_true as f64 - 1.0),
                    r.dist_est,
                    r.dist_true,
                    100.0 * (r.dist_est / r.dist_true - 1.0),
                    r.median_heading_err_deg,
                    r.p90_heading_err_deg
                );
            }
        }
    }
    // The thesis's mode: accelerometer + magnetometer only, 16 Hz.
    for carry in [Carry::Hand, Carry::Pocket] {
        let cfg = SimConfig { seconds: 600.0, carry, imu_hz: 16.0, seed: 1, ..SimConfig::default() };
        let Ok(mut out) = simulate(&office_plan(), &cfg) else { std::process::exit(1) };
        out.events.retain(|e| !matches!(e, SensorEvent::Gyro(_)));
        let r = evaluate(&out, GaitConfig::default(), OrientationConfig::default());
        println!(
            "{:<7} no gyroscope, 16 Hz, seed 1: steps {}/{} ({:+.1}%), heading p50 {:.1}°, p90 {:.1}°",
            format!("{carry:?}"),
            r.steps_est,
            r.steps_true,
            100.0 * (r.steps_est as f64 / r.steps_true as f64 - 1.0),
            r.median_heading_err_deg,
            r.p90_heading_err_deg
        );
    }
    println!("(distance uses the default stride scale; each simulated walker has its own walk ratio)");
}
