//! The command-line contract, exercised through the real binary.

use lodestone_core::event::SensorEvent;
use lodestone_core::log::{LogMeta, TimeBase, read_log, write_log};
use std::path::{Path, PathBuf};
use std::process::Command;

fn lodestone() -> Command {
    Command::new(env!("CARGO_BIN_EXE_lodestone"))
}

fn mini_floor() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/ilc-mini/site0/F0")
}

fn run_ok(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(out.status.success(), "{cmd:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn import_then_eval_a_log() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("imported");
    let stdout = run_ok(lodestone().args(["import", "ilc"]).arg(mini_floor()).arg("--out").arg(&out));
    assert!(stdout.contains("2 traces imported, 0 failed"), "{stdout}");
    assert!(stdout.contains("TYPE_BLUE"), "undocumented types are reported: {stdout}");
    assert!(out.join("floorplan.geojson").is_file() && out.join("import.json").is_file());
    let plan = lodestone_core::geojson::read_floorplan(&out.join("floorplan.geojson")).unwrap();
    assert_eq!(plan.areas.len(), 2);

    // An estimate log: dead reckoning on the imported log, shifted 1 m north so the score
    // is known exactly.
    let log_path = out.join("logs/mini_a.mcap");
    let log = read_log(&log_path).unwrap();
    let wps: Vec<_> = log
        .events
        .iter()
        .filter_map(|e| if let SensorEvent::Waypoint(w) = e { Some(*w) } else { None })
        .collect();
    let ests: Vec<SensorEvent> = lodestone_mapping::eval::run_pdr(&log.events, &wps[0])
        .into_iter()
        .map(|mut e| {
            e.y_m += 1.0;
            SensorEvent::Estimate(e)
        })
        .collect();
    let est_path = dir.path().join("est.mcap");
    write_log(&est_path, &LogMeta::new("test", "test", TimeBase::Unix), &ests).unwrap();
    let json = dir.path().join("eval.json");
    let stdout = run_ok(
        lodestone()
            .arg("eval")
            .arg("--log")
            .arg(&log_path)
            .arg("--estimates")
            .arg(&est_path)
            .arg("--json")
            .arg(&json),
    );
    assert!(stdout.contains("5 waypoints scored"), "{stdout}");
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(json).unwrap()).unwrap();
    let mean = v["mean_m"].as_f64().unwrap();
    assert!((1.0..1.2).contains(&mean), "1 m offset plus the fixture's sub-centimetre PDR error: {mean}");
}

#[test]
fn eval_floor_writes_contract_json_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("out.json");
    let plots = dir.path().join("plots");
    run_ok(
        lodestone()
            .arg("eval-floor")
            .arg(mini_floor())
            .args(["--test-every", "2", "--method", "pdr"])
            .arg("--json")
            .arg(&json)
            .arg("--plots")
            .arg(&plots),
    );
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    for key in [
        "floor",
        "method",
        "start",
        "wifi",
        "traces",
        "waypoints",
        "mean_m",
        "median_m",
        "p75_m",
        "p90_m",
        "max_m",
        "time_to_fix_s",
        "cpu_s",
        "per_trace",
    ] {
        assert!(v.get(key).is_some(), "missing {key} in {v}");
    }
    assert_eq!(v["floor"], "site0/F0");
    assert_eq!(v["traces"], 1);
    assert_eq!(v["surveys"], 1);
    let svg = std::fs::read_to_string(plots.join("mini_a.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("polyline"));
}

#[test]
fn bad_arguments_fail_with_a_message() {
    let out =
        lodestone().args(["eval-floor"]).arg(mini_floor()).args(["--start", "unknown"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("needs --start waypoint"));
    let out = lodestone().args(["import", "ilc", "/nonexistent/floor", "--out", "/tmp/x"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/floor"));
    let out =
        lodestone().args(["eval-floor"]).arg(mini_floor()).args(["--test-every", "0"]).output().unwrap();
    assert!(!out.status.success());
}
