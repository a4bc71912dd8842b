//! End-to-end tests on the public ILC data (site1/F1; all five floors in `ilc_site1.rs`).
//! Skipped, with a message, when absent.

use lodestone_core::geometry::Vec2;
use lodestone_core::ilc;
use lodestone_core::phone::WifiMode;
use lodestone_mapping::eval::{FloorEvalOptions, Method, Start, eval_floor};
use lodestone_mapping::import::import_ilc_floor;
use lodestone_tests::{ilc_floor_or_skip, python_topic_counts, rust_topic_counts};

/// The evaluation protocol's options (every 5th trace a test walk, start at the first
/// waypoint, all Wi-Fi, seed 0, two threads, 1000 particles).
fn protocol(floor_dir: std::path::PathBuf, method: Method) -> FloorEvalOptions {
    FloorEvalOptions {
        floor_dir,
        test_every: 5,
        method,
        start: Start::Waypoint,
        threads: 2,
        config: lodestone_core::phone::PhoneConfig::default(),
    }
}

#[test]
fn imports_every_trace_and_python_reader_agrees() {
    let Some(floor) = ilc_floor_or_skip("imports_every_trace_and_python_reader_agrees") else { return };
    let out = tempfile::tempdir().unwrap();
    let report = import_ilc_floor(&floor, out.path()).unwrap();
    assert_eq!(
        report.traces_imported,
        106,
        "failed: {:?}",
        report.traces.iter().filter(|t| t.error.is_some()).collect::<Vec<_>>()
    );
    assert_eq!(report.traces_failed, 0);
    // The data's undocumented record types are skipped and counted, not lost silently.
    assert_eq!(report.undocumented["TYPE_DIST1"], 106);
    assert!(report.undocumented["TYPE_BLUE"] > 0);
    assert_eq!(report.topic_counts["/truth/waypoint"], 742);
    assert!(out.path().join("floorplan.geojson").is_file());

    let mut logs: Vec<_> =
        std::fs::read_dir(out.path().join("logs")).unwrap().map(|e| e.unwrap().path()).collect();
    logs.sort();
    assert_eq!(logs.len(), 106);
    let Some(py) = python_topic_counts(&logs) else { return };
    for log in &logs {
        let ours = rust_topic_counts(log);
        let theirs = &py[&log.display().to_string()];
        assert_eq!(&ours, theirs, "{}", log.display());
    }
}

#[test]
fn every_waypoint_falls_inside_the_imported_outline() {
    let Some(floor_dir) = ilc_floor_or_skip("every_waypoint_falls_inside_the_imported_outline") else {
        return;
    };
    let floor = ilc::read_floor(&floor_dir).unwrap();
    let b = floor.plan.bounds();
    // The outline's bounding box is the floor rectangle [0, width] x [0, height].
    assert!(b.min.x.abs() < 1e-6 && b.min.y.abs() < 1e-6, "{b:?}");
    assert!(
        (b.max.x - floor.transform.width_m).abs() < 1e-6 && (b.max.y - floor.transform.height_m).abs() < 1e-6
    );
    assert!(floor.plan.areas.len() > 100, "shops import as soft areas");
    let mut n = 0;
    for p in ilc::list_traces(&floor_dir).unwrap() {
        for w in ilc::read_trace(&p).unwrap().waypoints() {
            assert!(floor.plan.is_inside(Vec2::new(w.x_m, w.y_m)), "{}: {w:?} outside", p.display());
            n += 1;
        }
    }
    assert_eq!(n, 742);
}

#[test]
fn eval_floor_pdr_runs_end_to_end_with_the_contract_fields() {
    let Some(floor_dir) = ilc_floor_or_skip("eval_floor_pdr_runs_end_to_end_with_the_contract_fields") else {
        return;
    };
    let opts = protocol(floor_dir, Method::Pdr);
    let (r, _) = eval_floor(&opts).unwrap();
    let json = serde_json::to_value(&r).unwrap();
    for key in lodestone_mapping::eval::FLOOR_EVAL_CONTRACT_FIELDS {
        assert!(json.get(key).is_some(), "missing {key}");
    }
    assert_eq!(json["method"], "pdr");
    assert_eq!(r.traces, 22, "106 traces, every 5th from index 0");
    assert_eq!(r.surveys, 84);
    assert!(r.skipped_traces.is_empty());
    // Each test walk is scored at its waypoints after the first.
    assert_eq!(r.summary.waypoints, r.per_trace.iter().map(|t| t.summary.waypoints).sum::<usize>());
    assert!(r.summary.waypoints > 100);
    // Regression margin (measured 3.91 m mean, 7.87 m p90 with the gait odometry; the
    // surveys select a constant stride scaled by the square root of the vertical amplitude).
    let mean = r.summary.mean_m.unwrap();
    assert!(mean < 4.5, "pdr mean error regressed: {mean:.2} m");
    assert!(r.summary.p90_m.unwrap() < 9.5);
    let cal = r.calibration.as_ref().unwrap();
    assert!(cal.pairs > 400 && (0.5..1.4).contains(&cal.stride_scale), "{cal:?}");
    assert_eq!((cal.cadence_weight, cal.amplitude_exponent), (0.0, 0.5), "{cal:?}");
    assert!(cal.rms_residual_m < 3.0, "{cal:?}");
    // The surveys choose the OS-heading guard (docs/experiments/os-heading-guard.md).
    assert!(cal.os_heading_guard_rad.is_some(), "{cal:?}");
    // Our walking heading stays close to the OS rotation vector's (measured median 4.8°).
    assert!(r.os_heading_diff_median_deg.unwrap() < 12.0);
}

#[test]
fn eval_floor_baseline_keeps_its_numbers() {
    let Some(floor_dir) = ilc_floor_or_skip("eval_floor_baseline_keeps_its_numbers") else { return };
    let opts = protocol(floor_dir, Method::Baseline);
    let (r, _) = eval_floor(&opts).unwrap();
    // The placeholder baseline: measured 4.68 m mean, 7.65 m p90.
    assert!(
        r.summary.mean_m.unwrap() < 5.5 && r.summary.p90_m.unwrap() < 9.5,
        "{:?} {:?}",
        r.summary.mean_m,
        r.summary.p90_m
    );
}

/// Maps on the real floor, through the command-line functions: import,
/// `map build` from the survey traces (the protocol's split), `map eval` on the test traces.
#[test]
fn maps_from_survey_traces_beat_the_baselines_on_test_traces() {
    let Some(floor_dir) = ilc_floor_or_skip("maps_from_survey_traces_beat_the_baselines_on_test_traces")
    else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let report = lodestone_mapping::import::import_ilc_floor(&floor_dir, tmp.path()).unwrap();
    assert_eq!(report.traces_failed, 0);
    let mut logs: Vec<std::path::PathBuf> =
        std::fs::read_dir(tmp.path().join("logs")).unwrap().map(|e| e.unwrap().path()).collect();
    logs.sort();
    let (tests, surveys): (Vec<_>, Vec<_>) = logs.iter().cloned().enumerate().partition(|(i, _)| i % 5 == 0);
    let tests: Vec<_> = tests.into_iter().map(|(_, p)| p).collect();
    let surveys: Vec<_> = surveys.into_iter().map(|(_, p)| p).collect();
    let bundle = tmp.path().join("f1.lsmap");
    let opts = lodestone_core::bundle::build::MapBuildOptions::default();
    let (build, bytes) =
        lodestone_mapping::map::map_build(&tmp.path().join("floorplan.geojson"), &bundle, &surveys, &opts, 2)
            .unwrap();
    // Measured: 1,548 BSSIDs kept of 2,380, 2.7 MB.
    assert!(build.bssids_kept > 1000 && build.bssids_failed == 0, "{build:?}");
    assert!(bytes <= 5_000_000, "bundle of {bytes} bytes");
    let r = lodestone_mapping::map::map_eval(&bundle, &tests, &[], 2).unwrap();
    let json = serde_json::to_value(&r).unwrap();
    for key in [
        "observations",
        "rssi_rmse_db",
        "rssi_within_2sigma",
        "nn_rssi_rmse_db",
        "mag_rmse_ut",
        "const_mag_rmse_ut",
    ] {
        assert!(json[key].is_number(), "{key}: {}", json[key]);
    }
    // Measured: RMSE 5.62 dB vs nearest neighbour 6.90 dB; 91.4 % within ±2σ; magnitude
    // 5.85 µT vs constant 6.60 µT.
    let (rmse, nn) = (r.rssi_rmse_db.unwrap(), r.nn_rssi_rmse_db.unwrap());
    assert!(r.observations > 50_000, "{r:?}");
    assert!(rmse < nn - 0.5 && rmse < 6.2, "GP {rmse:.2} dB vs nearest neighbour {nn:.2} dB");
    let cover = r.rssi_within_2sigma.unwrap();
    assert!((0.90..=0.98).contains(&cover), "±2σ coverage {cover:.3}");
    let (mag, cmag) = (r.mag_rmse_ut.unwrap(), r.const_mag_rmse_ut.unwrap());
    assert!(mag < 0.95 * cmag, "magnitude {mag:.2} µT vs constant {cmag:.2} µT");
    // The vertical component needs no heading either and beats the constant too.
    let (c, k) = (r.mag_component_rmse_ut.unwrap(), r.const_mag_component_rmse_ut.unwrap());
    assert!(c[2] < k[2], "{c:?} vs {k:?}");
}

/// A thinly surveyed floor: maps from a quarter of the surveys of one cross-validation fold
/// (17 walks), scored on that fold's held-out survey walks. Wi-Fi must not make the filter
/// worse than walls, odometry and the magnetic map alone. Measured on fold 0, seed 0: 2.84 m
/// with Wi-Fi against 2.73 m without (ratio 1.04); with the recovery injections drawn within
/// 15 m instead of 5 m, as an earlier build did, ratios of 1.44–1.53 were measured. The test
/// walks are never read.
#[test]
fn wifi_helps_or_holds_on_a_thinly_surveyed_floor() {
    use lodestone_core::event::waypoints_of;
    use lodestone_core::exec::{Silent, Threads};
    use lodestone_core::gait::track::{StepModel, fit_step_model};
    use lodestone_core::phone::PhoneConfig;
    use lodestone_core::phone::replay::replay;
    let Some(floor_dir) = ilc_floor_or_skip("wifi_helps_or_holds_on_a_thinly_surveyed_floor") else { return };
    let (floor, _tests, surveys) = lodestone_mapping::eval::load_floor_split(&floor_dir, 5, 2).unwrap();
    let (held_out, rest): (Vec<_>, Vec<_>) = surveys.iter().enumerate().partition(|(i, _)| i % 5 == 0);
    let maps_from: Vec<&[lodestone_core::event::SensorEvent]> =
        rest.iter().step_by(4).map(|(_, e)| e.as_slice()).collect();
    assert_eq!((held_out.len(), maps_from.len()), (17, 17));
    let built = lodestone_core::bundle::build::build_maps(
        &maps_from,
        &floor.plan,
        &Default::default(),
        &Threads(2),
        &Silent,
    )
    .unwrap();
    let maps = std::sync::Arc::new(built.into_phone_maps(floor.plan.clone()));
    let model = fit_step_model(&maps_from, &Threads(2)).unwrap_or(StepModel::DEFAULT);
    // The mean error over the held-out walks' taps after the first (the start).
    // Each held-out walk with its taps (walks with fewer than two taps score nothing).
    let walks: Vec<_> =
        held_out.iter().map(|(_, ev)| (ev, waypoints_of(ev))).filter(|(_, wps)| wps.len() >= 2).collect();
    let mean_error = |wifi: WifiMode| {
        let errors: Vec<f64> = walks
            .iter()
            .flat_map(|(ev, wps)| {
                let est = replay(
                    ev,
                    wps.first(),
                    &maps,
                    &model,
                    PhoneConfig { wifi, ..PhoneConfig::default() },
                    &[],
                )
                .estimates;
                lodestone_core::eval::score_at_waypoints(&wps[1..], &est).0.into_iter().map(|p| p.error_m)
            })
            .collect();
        errors.iter().sum::<f64>() / errors.len() as f64
    };
    let (with, without) = (mean_error(WifiMode::All), mean_error(WifiMode::Off));
    println!("thin maps: {with:.2} m with Wi-Fi, {without:.2} m without");
    assert!(with < 1.2 * without, "thin maps: {with:.2} m with Wi-Fi against {without:.2} m without");
}

/// A floor whose plan is not north-up, as other buildings' plans need not be: site1/F1 turned
/// by 50° in its own frame (plan and taps; the phones' sensors unchanged), written to a
/// temporary folder. The surveys' heading calibration must find the turn (the offset between
/// the compass's north and the plan's +y) and the filter must track as on the floor itself.
/// Measured at seed 0: offset 52.2° against 2.2° unturned; 2.68 m mean, 5.02 m p90 (unturned
/// 2.57 / 4.96 m). With the surveys' heading offset left out of the localizer's steps (by
/// hand), an earlier build gave 8.61 m mean and 17.7 m p90 on the turned floor, and this test
/// fails.
#[test]
fn a_floor_plan_turned_against_north_is_calibrated_and_tracked() {
    use lodestone_core::gait::track::{select_step_model, survey_pairs};
    let Some(floor_dir) = ilc_floor_or_skip("a_floor_plan_turned_against_north_is_calibrated_and_tracked")
    else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let turned = tmp.path().join("site1/F1");
    lodestone_tests::write_turned_ilc_floor(&floor_dir, &turned, 50.0).unwrap();
    // The unturned floor's calibration, from the same surveys.
    let (_, _, surveys) = lodestone_mapping::eval::load_floor_split(&floor_dir, 5, 2).unwrap();
    let pairs: Vec<_> = surveys.iter().map(|e| survey_pairs(e)).collect();
    let flat = select_step_model(&pairs).unwrap().heading_offset_rad.to_degrees();
    let (r, _) = eval_floor(&protocol(turned, Method::Pf)).unwrap();
    assert_eq!(r.traces, 22);
    let offset = r.calibration.as_ref().unwrap().heading_offset_rad.to_degrees();
    assert!(
        (offset - flat - 50.0).abs() < 1.0,
        "heading offset {offset:.1}° on the turned floor, {flat:.1}° unturned"
    );
    let (mean, p90) = (r.summary.mean_m.unwrap(), r.summary.p90_m.unwrap());
    println!(
        "turned by 50°: heading offset {offset:.1}° ({flat:.1}° unturned), mean {mean:.2} m, p90 {p90:.2} m"
    );
    assert!(mean < 3.3 && p90 < 6.8, "turned floor: mean {mean:.2} m, p90 {p90:.2} m");
}
