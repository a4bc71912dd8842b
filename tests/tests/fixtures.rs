//! End-to-end tests on the project's own fixtures (always run).

use lodestone_core::event::SensorEvent;
use lodestone_core::ilc;
use lodestone_core::log::read_log;
use lodestone_core::phone::WifiMode;
use lodestone_mapping::eval::{FloorEvalOptions, Method, Start, eval_floor};
use lodestone_mapping::import::import_ilc_floor;
use lodestone_tests::{assert_same_events, fixture, python_topic_counts, rust_topic_counts};
use std::io::Write;
use std::path::Path;

fn mini_floor() -> std::path::PathBuf {
    fixture("ilc-mini/site0/F0")
}

#[test]
fn imported_logs_read_back_identical_and_python_agrees() {
    let out = tempfile::tempdir().unwrap();
    let report = import_ilc_floor(&mini_floor(), out.path()).unwrap();
    assert_eq!((report.traces_imported, report.traces_failed), (2, 0));
    let mut logs = Vec::new();
    for p in ilc::list_traces(&mini_floor()).unwrap() {
        let trace = ilc::read_trace(&p).unwrap();
        let log_path = out.path().join("logs").join(format!("{}.mcap", trace.id));
        let log = read_log(&log_path).unwrap();
        assert_same_events(&log.events, &trace.events, &format!("write -> read of {}", trace.id));
        let meta = log.meta.unwrap();
        assert_eq!(meta.source, format!("ilc:{}", trace.id));
        assert_eq!(meta.floor_id.as_deref(), Some("site0/F0"));
        logs.push(log_path);
    }
    let Some(py) = python_topic_counts(&logs) else { return };
    for log in &logs {
        assert_eq!(&rust_topic_counts(log), &py[&log.display().to_string()]);
    }
}

#[test]
fn eval_floor_on_the_exact_fixture_walks_is_accurate() {
    // The fixture walks have an exact 0.7 m stride at 2 Hz and a perfect rotation vector, so
    // the baseline (which assumes exactly that) must track them to within a step. (They have
    // no horizontal gait accelerations, so they say nothing about the gait odometry.)
    let opts = FloorEvalOptions {
        floor_dir: mini_floor(),
        test_every: 1,
        method: Method::Baseline,
        start: Start::Waypoint,
        threads: 1,
        config: lodestone_core::phone::PhoneConfig { wifi: WifiMode::Off, seed: 1, ..Default::default() },
    };
    let (r, _) = eval_floor(&opts).unwrap();
    assert_eq!((r.traces, r.surveys), (2, 0));
    assert_eq!(r.summary.waypoints, 10);
    assert!(r.summary.max_m.unwrap() < 0.7, "{r:?}");
}

fn write(dir: &Path, name: &str, text: &str) {
    std::fs::write(dir.join("path_data_files").join(name), text).unwrap();
}

const GOOD: &str = "1000\tTYPE_WAYPOINT\t5\t10\n1020\tTYPE_ACCELEROMETER\t0\t0\t9.8\t3\n1040\tTYPE_ACCELEROMETER\t0\t0\t9.8\t3\n";

#[test]
fn bad_traces_give_clear_errors_or_counted_skips() {
    let dir = tempfile::tempdir().unwrap();
    let floor = dir.path().join("site9/F9");
    std::fs::create_dir_all(floor.join("path_data_files")).unwrap();
    for f in ["floor_info.json", "geojson_map.json"] {
        std::fs::copy(mini_floor().join(f), floor.join(f)).unwrap();
    }
    write(&floor, "a_nan.txt", &format!("{GOOD}1060\tTYPE_ACCELEROMETER\tNaN\t0\t9.8\t3\n"));
    write(&floor, "b_text.txt", &format!("{GOOD}1060\tTYPE_GYROSCOPE\tzero\t0\t0\t3\n"));
    write(&floor, "c_order.txt", &format!("{GOOD}1030\tTYPE_ACCELEROMETER\t0\t0\t9.8\t3\n"));
    write(&floor, "d_empty.txt", "");
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    for i in 0..4000 {
        writeln!(gz, "{}\tTYPE_ACCELEROMETER\t0.{}\t0\t9.8\t3", 1000 + i * 20, i % 10).unwrap();
    }
    let bytes = gz.finish().unwrap();
    std::fs::write(floor.join("path_data_files/e_cut.txt.gz"), &bytes[..bytes.len() * 2 / 3]).unwrap();

    let out = tempfile::tempdir().unwrap();
    let r = import_ilc_floor(&floor, out.path()).unwrap();
    let by_id = |id: &str| r.traces.iter().find(|t| t.id == id).unwrap();
    assert_eq!(by_id("a_nan").skipped["malformed"], 1);
    assert!(by_id("a_nan").issues[0].contains("line 4") && by_id("a_nan").issues[0].contains("not finite"));
    assert_eq!(by_id("b_text").skipped["malformed"], 1);
    assert!(by_id("b_text").issues[0].contains("not a number"));
    assert_eq!(by_id("c_order").skipped["out_of_order"], 1);
    for ok in ["a_nan", "b_text", "c_order"] {
        assert!(by_id(ok).error.is_none());
        assert_eq!(by_id(ok).events, 3, "{ok}: the good lines are all kept");
    }
    assert!(by_id("d_empty").error.as_deref().unwrap().contains("no usable records"));
    let cut = by_id("e_cut").error.as_deref().unwrap();
    assert!(cut.contains("e_cut.txt.gz") && cut.contains("corrupt or truncated"), "{cut}");
    assert_eq!((r.traces_imported, r.traces_failed), (3, 2));
    // Failed traces leave no half-written log behind that could be mistaken for a good one.
    assert!(!out.path().join("logs/d_empty.mcap").exists());
    let logs: Vec<_> = std::fs::read_dir(out.path().join("logs")).unwrap().collect();
    assert_eq!(logs.len(), 3);
    let kept = read_log(&out.path().join("logs/a_nan.mcap")).unwrap();
    assert!(kept.events.iter().all(|e| e.validate().is_ok()));
    assert!(matches!(kept.events[0], SensorEvent::Waypoint(_)));
}

#[test]
fn the_ilc_fixture_regenerates_byte_identical() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("F0");
    let status = std::process::Command::new("python3")
        .arg(fixture("ilc-mini/make.py"))
        .arg(&out)
        .status()
        .expect("python3 is needed to regenerate fixtures");
    assert!(status.success());
    for rel in
        ["floor_info.json", "geojson_map.json", "path_data_files/mini_a.txt", "path_data_files/mini_b.txt.gz"]
    {
        let committed = std::fs::read(mini_floor().join(rel)).unwrap();
        let fresh = std::fs::read(out.join(rel)).unwrap();
        assert!(committed == fresh, "{rel} differs from a fresh `python3 fixtures/ilc-mini/make.py`");
    }
}

#[test]
fn both_readers_agree_on_the_simulated_fixtures() {
    let logs: Vec<_> = ["office-hand-20s.mcap", "office-pocket-20s.mcap", "office-hand-16hz-20s.mcap"]
        .iter()
        .map(|f| fixture("sim").join(f))
        .collect();
    for log in &logs {
        let counts = rust_topic_counts(log);
        for topic in ["/imu/accel", "/imu/gyro", "/imu/mag", "/wifi/scan", "/truth/pose", "/truth/waypoint"] {
            assert!(counts.get(topic).is_some_and(|n| *n > 0), "{}: no {topic}", log.display());
        }
    }
    let Some(py) = python_topic_counts(&logs) else { return };
    for log in &logs {
        assert_eq!(&rust_topic_counts(log), &py[&log.display().to_string()]);
    }
}
