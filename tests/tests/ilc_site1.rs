//! The evaluation protocol on all five floors of the public data's site1 (B1, F1–F4), pooled as
//! `eval-floor B1 F1 F2 F3 F4` pools them and as one venue (`eval-floor --venue site1`), against the peers' errors on the same waypoints
//! (`peers/site1-per-waypoint.csv`). Skipped, with a message, when the data is absent; with
//! `LODESTONE_REQUIRE_ILC=1` a missing floor fails.

use lodestone_core::phone::PhoneConfig;
use lodestone_mapping::eval::{
    FLOOR_EVAL_CONTRACT_FIELDS, FloorEvalOptions, FloorMode, Method, MultiFloorEval, Start, eval_floor,
    eval_venue, pool_floors,
};
use lodestone_tests::ilc_site1_floors_or_skip;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Every floor under the protocol (every 5th trace a test walk, seed 0, all Wi-Fi, two
/// threads), pooled.
fn five_floors(floors: &[PathBuf], method: Method, start: Start) -> MultiFloorEval {
    let per_floor = floors
        .iter()
        .map(|floor_dir| {
            let opts = FloorEvalOptions {
                floor_dir: floor_dir.clone(),
                test_every: 5,
                method,
                start,
                threads: 2,
                config: PhoneConfig::default(),
            };
            eval_floor(&opts).unwrap().0
        })
        .collect();
    pool_floors(per_floor).unwrap()
}

/// A peer's mean error per floor and pooled ("site1"), from the peers' file beside the data.
fn peer_means(floors: &[PathBuf], peer: &str) -> BTreeMap<String, f64> {
    let file = floors[0].parent().and_then(|s| s.parent()).unwrap().join("peers/site1-per-waypoint.csv");
    let text = std::fs::read_to_string(&file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == peer).unwrap();
    let mut sums: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        let e: f64 = cells[col].parse().unwrap();
        for key in [cells[0].to_string(), "site1".to_string()] {
            let s = sums.entry(key).or_default();
            *s = (s.0 + e, s.1 + 1);
        }
    }
    sums.into_iter().map(|(k, (s, n))| (k, s / n as f64)).collect()
}

fn check_contract(r: &MultiFloorEval) {
    let json = serde_json::to_value(r).unwrap();
    for key in FLOOR_EVAL_CONTRACT_FIELDS {
        assert!(json.get(key).is_some(), "missing {key} in the pooled result");
        for f in json["per_floor"].as_array().unwrap() {
            assert!(f.get(key).is_some(), "missing {key} in {}", f["floor"]);
        }
    }
    let floors: Vec<&str> = r.per_floor.iter().map(|f| f.floor.as_str()).collect();
    assert_eq!(floors, ["site1/B1", "site1/F1", "site1/F2", "site1/F3", "site1/F4"]);
    assert_eq!(r.pooled.traces, 117, "571 traces, every 5th of each floor a test walk");
    assert!(r.pooled.skipped_traces.is_empty(), "{:?}", r.pooled.skipped_traces);
}

/// Dead reckoning and the particle filter from the first waypoint, held to the bounds the
/// project set itself: pdr at or below the dataset's P_cal on every floor and 4.0 m pooled;
/// the filter below R_wifi on every floor, 2.7 m pooled, p90 5.5 m, its accuracy radius
/// holding the truth about 68 % of the time; with each walk's floor unknown, the floor right
/// at ≥ 99 % of the scored waypoints, settled right within a median of 5 s, the position
/// within 0.2 m of the run told the floor. Measured at seed 0: pdr pooled 3.76 m (B1 3.17,
/// F1 3.91, F2 3.29, F3 4.18, F4 4.11); pf pooled 2.38 m, p90 4.69 (B1 2.63, F1 2.57, F2 2.26,
/// F3 2.49, F4 2.04), 67.7 % within the radius; the floor unknown 99.72 % right, 117 of 117
/// walks settled, median 1.9 s, 2.384 m (docs/experiments/floor-evidence.md,
/// docs/experiments/accuracy-radius.md). The peers on these waypoints: P_cal 4.53 m pooled
/// (B1 3.72, F1 5.49, F2 4.26, F3 4.37, F4 4.76), R_wifi 3.17 m (3.24, 3.61, 2.55, 3.21, 3.12).
#[test]
fn five_floors_beat_the_peers() {
    let Some(floors) = ilc_site1_floors_or_skip("five_floors_beat_the_peers") else { return };
    let (p_cal, r_wifi) = (peer_means(&floors, "P_cal"), peer_means(&floors, "R_wifi"));
    let pdr = five_floors(&floors, Method::Pdr, Start::Waypoint);
    check_contract(&pdr);
    let pdr_mean = pdr.pooled.summary.mean_m.unwrap();
    assert!(pdr_mean <= 4.0, "pdr pooled {pdr_mean:.2} m");
    for f in &pdr.per_floor {
        let m = f.summary.mean_m.unwrap();
        assert!(m <= p_cal[&f.floor], "pdr on {}: {m:.2} m against P_cal {:.2} m", f.floor, p_cal[&f.floor]);
    }
    // The filter runs site1 as one venue: told each walk's floor (the one-floor evaluation's
    // figures to the digit), then with the floor unknown.
    let site = floors[0].parent().unwrap().to_path_buf();
    let pf = venue(&site, FloorMode::Given);
    check_contract(&pf);
    let (mean, p90) = (pf.pooled.summary.mean_m.unwrap(), pf.pooled.summary.p90_m.unwrap());
    assert!(mean <= 2.7 && p90 <= 5.5, "pf pooled {mean:.2} m, p90 {p90:.2} m");
    for f in &pf.per_floor {
        let m = f.summary.mean_m.unwrap();
        assert!(m < r_wifi[&f.floor], "pf on {}: {m:.2} m against R_wifi {:.2} m", f.floor, r_wifi[&f.floor]);
        // A known start is a fix from the start.
        assert_eq!(f.walks_fixed, 1.0, "{}", f.floor);
    }
    let g = pf.pooled.floors.expect("a venue evaluation reports the floors");
    assert_eq!((g.floor_accuracy, g.walks_floor_settled), (1.0, 1.0), "a given floor is the floor");
    let inside = within_accuracy(&pf);
    assert!((0.60..=0.76).contains(&inside), "{:.1} % within the accuracy radius", 100.0 * inside);

    let unknown = venue(&site, FloorMode::Unknown);
    check_contract(&unknown);
    let json = serde_json::to_value(&unknown).unwrap();
    for key in ["floor_accuracy", "time_to_floor_s"] {
        assert!(json.get(key).is_some(), "missing {key} in the venue result");
    }
    let f = unknown.pooled.floors.expect("a venue evaluation reports the floors");
    assert!(f.floor_accuracy >= 0.99, "{:.2} % on the right floor", 100.0 * f.floor_accuracy);
    let ttf = f.time_to_floor_s.unwrap();
    assert!(ttf <= 5.0, "median time to the right floor {ttf:.1} s");
    assert!(
        f.walks_floor_settled >= 0.98,
        "{:.1} % of the walks settled right",
        100.0 * f.walks_floor_settled
    );
    let mu = unknown.pooled.summary.mean_m.unwrap();
    assert!((mu - mean).abs() <= 0.2, "floor unknown {mu:.3} m, given {mean:.3} m");
}

/// site1 as one venue under the protocol (seed 0, every scan, known start, two threads),
/// pooled over its floors.
fn venue(site: &std::path::Path, mode: FloorMode) -> MultiFloorEval {
    let opts = FloorEvalOptions {
        floor_dir: site.to_path_buf(),
        test_every: 5,
        method: Method::Pf,
        start: Start::Waypoint,
        threads: 2,
        config: PhoneConfig::default(),
    };
    let pb = indicatif::ProgressBar::hidden();
    let per_floor = eval_venue(site, mode, &opts, &pb).unwrap().into_iter().map(|(r, _)| r).collect();
    pool_floors(per_floor).unwrap()
}

/// The global start: no position at the start, a fix declared by the localizer. Measured at
/// seed 0: pooled 5.17 m over every scored waypoint; 90 % of the walks fixed, median 7.9 s
/// after the start, 4.02 m mean and 8.36 m p90 from the fix on (the project's goals, 4.0 m
/// pooled and 6 m p90 after the fix, are not met: docs/experiments/declared-fix.md).
#[test]
fn five_floors_from_an_unknown_start_declare_their_fixes() {
    let Some(floors) = ilc_site1_floors_or_skip("five_floors_from_an_unknown_start_declare_their_fixes")
    else {
        return;
    };
    let r = five_floors(&floors, Method::Pf, Start::Unknown);
    check_contract(&r);
    let p = &r.pooled;
    let mean = p.summary.mean_m.unwrap();
    assert!(mean < 5.8, "unknown start pooled {mean:.2} m");
    assert!(p.walks_fixed >= 0.85, "{:.0} % of the walks fixed", 100.0 * p.walks_fixed);
    let ttf = p.time_to_fix_s.unwrap();
    assert!(ttf < 15.0, "median time to fix {ttf:.1} s");
    // The fix means something: the errors after it are below those of the whole walks.
    let (after_mean, after_p90) = (p.mean_after_fix_m.unwrap(), p.p90_after_fix_m.unwrap());
    assert!(
        after_mean < mean - 0.4 && after_p90 < p.summary.p90_m.unwrap(),
        "{after_mean:.2} / {after_p90:.2} m"
    );
    for t in &p.per_trace {
        // The errors after the fix are the walk's last ones; a walk without a fix has none.
        assert!(t.errors_m.ends_with(&t.errors_after_fix_m), "{}", t.trace);
        assert!(t.time_to_fix_s.is_some() || t.errors_after_fix_m.is_empty(), "{}", t.trace);
    }
}

/// Share of the scored waypoints whose estimate's accuracy radius holds them.
fn within_accuracy(r: &MultiFloorEval) -> f64 {
    let (mut n, mut inside) = (0usize, 0usize);
    for t in &r.pooled.per_trace {
        for w in &t.waypoints[1..] {
            let k = t.estimates.partition_point(|e| e.t_ns <= w.t_ns);
            let Some(e) = k.checked_sub(1).map(|i| &t.estimates[i]) else { continue };
            n += 1;
            inside += ((e.x_m - w.x_m).hypot(e.y_m - w.y_m) <= e.accuracy_m) as usize;
        }
    }
    inside as f64 / n as f64
}
