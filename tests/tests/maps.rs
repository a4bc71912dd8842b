//! Signal maps end to end: a simulated office survey → GP maps → compared with the simulator's
//! true RSSI field (no access-point positions are given to the mapper); bundles through the
//! command-line functions.

use lodestone_core::bundle::MapBundle;
use lodestone_core::bundle::build::build_maps;
use lodestone_core::event::SensorEvent;
use lodestone_core::exec::{Silent, Threads};
use lodestone_core::geometry::Vec2;
use lodestone_core::sim::office::office_plan;
use lodestone_core::sim::{SimConfig, simulate};

/// RMSE of the learned mean against the true (noise-free) RSSI, over positions within 2 m of
/// the survey path where the AP is audible; and the same for a constant (the field's mean).
#[test]
fn simulated_survey_maps_recover_the_true_rssi_field() {
    let plan = office_plan();
    let cfg = SimConfig { seconds: 360.0, seed: 11, ..SimConfig::default() };
    let out = simulate(&plan, &cfg).unwrap();
    let built =
        build_maps(&[out.events.as_slice()], &plan, &Default::default(), &Threads(2), &Silent).unwrap();
    let (wifi, magnetic, report) = (built.wifi, built.magnetic, built.report);
    assert!(report.legs_odometry > report.legs_linear, "{report:?}");
    assert!(
        wifi.fields().len() >= out.wifi.aps.len() / 2,
        "{} of {} APs mapped",
        wifi.fields().len(),
        out.wifi.aps.len()
    );
    let path: Vec<Vec2> = out
        .events
        .iter()
        .filter_map(|e| if let SensorEvent::TruthPose(p) = e { Some(Vec2::new(p.x_m, p.y_m)) } else { None })
        .step_by(10)
        .collect();
    let b = plan.bounds();
    let (mut sq, mut const_sq) = (0.0, 0.0);
    let mut n = 0usize;
    for (k, ap) in out.wifi.aps.iter().enumerate() {
        let Some(f) = wifi.field(ap.bssid) else { continue };
        let mut x = b.min.x + 0.5;
        while x < b.max.x {
            let mut y = b.min.y + 0.5;
            while y < b.max.y {
                let p = Vec2::new(x, y);
                let truth = out.wifi.mean_rssi_dbm(&plan, k, p);
                let near = path.iter().any(|q| q.distance(p) < 2.0);
                if near && truth > out.wifi.cfg.detection_threshold_dbm + 5.0 {
                    let e = f.predict(p).mean_dbm - truth;
                    sq += e * e;
                    const_sq += (f.mean_dbm - truth).powi(2);
                    n += 1;
                }
                y += 1.0;
            }
            x += 1.0;
        }
    }
    let rmse = (sq / n as f64).sqrt();
    let const_rmse = (const_sq / n as f64).sqrt();
    println!(
        "{} APs mapped, {n} points: RMSE vs true field {rmse:.2} dB (constant {const_rmse:.2} dB)",
        wifi.fields().len()
    );
    // Measured 5.44 dB (constant 11.0 dB). The limit is the survey, not the positions: with
    // the true positions it is 5.42 dB. A 6-minute walk with a scan every 3 s samples each
    // AP every ~3 m, while the simulated shadowing has wavelengths of 3–10 m and walls add
    // steps of 2–5 dB; a 1 s scan interval gives 4.9 dB.
    assert!(rmse < 6.5, "RMSE vs truth {rmse:.2} dB");
    assert!(rmse < 0.6 * const_rmse);
    let m = magnetic.expect("magnetic map");
    assert!(m.samples > 10_000);
    // The magnitude map against the simulator's true field at the phone's height, along the
    // walked path (every 10th truth pose), and against the constant field.
    let (mut sq, mut const_sq) = (0.0, 0.0);
    for q in &path {
        let truth = out.magnetic.at(nalgebra::Vector3::new(q.x, q.y, 1.1)).norm();
        sq += (m.predict(*q).magnitude_ut - truth).powi(2);
        const_sq += (m.components[3].mean_ut - truth).powi(2);
    }
    let (mag_rmse, mag_const) = ((sq / path.len() as f64).sqrt(), (const_sq / path.len() as f64).sqrt());
    println!("magnitude RMSE vs true field {mag_rmse:.2} µT (constant {mag_const:.2} µT)");
    assert!(mag_rmse < 0.7 * mag_const, "{mag_rmse:.2} vs {mag_const:.2}");
    // A bundle of it decodes to the same maps.
    let bundle = MapBundle { plan, wifi, magnetic: Some(m), walkable: None, provenance: Default::default() };
    let back = MapBundle::decode(&bundle.encode()).unwrap();
    assert_eq!(back.wifi, bundle.wifi);
    assert_eq!(back.magnetic, bundle.magnetic);
}
