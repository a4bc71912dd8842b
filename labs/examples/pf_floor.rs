//! Runs the particle filter on a public-dataset floor's test walks (eval-floor's split) under
//! several settings at once, building the maps a single time: a tool for studying the
//! filter, not an evaluation (use `lodestone eval-floor --method pf` for that).
//!
//!     cargo run --release -p lodestone-mapping --example pf_floor -- ../shared/data/ilc/site1/F1 [validate] [NAME=VALUE… [-- NAME=VALUE…]…]
//!
//! `validate` never touches the test walks: the survey walks are split again (every 5th a
//! validation walk, maps from the others; `FOLD=k` picks the k-th fifth). Settings are chosen
//! on that split. Diagnostics: `PER_WALK=1` prints each walk's errors, `PDR=1` scores the
//! odometry alone, `ORACLE=1` gives each walk its true heading offset (from its own taps — an
//! upper bound on what learning the heading could gain, never a result), `SHIFT_S=x` scores
//! x seconds after each tap (a timing diagnostic), `REPEAT=k` reports the least CPU of k runs,
//! `ALONG=1` prints each tap's error along and across the leg that ends there (of the odometry
//! with `PDR=1`), `CLOUD=1` prints at each tap the estimate's error, the (unweighted) cloud
//! mean's, the distance within which the cloud's nearest tenth lies and the cloud's share within
//! 3 m of the truth (does a large error lie in the cloud or in the estimate drawn from it?),
//! `SPLIT=1` prints each tap's error with whether the truth and the estimate lie on the
//! surveys' own cells, `ORACLE_MAPS=w|m|wm` builds the Wi-Fi (w) and/or magnetic (m) maps with
//! the scored walks among their surveys (what the maps' errors at those walks cost; an oracle,
//! never a result).
//! With `validate` only: `BLE=1` appends the BLE beacon readings since the
//! previous Wi-Fi scan to each scan, keyed by the beacon's MAC (maps and walks; `BLE_MIN=x`
//! keeps readings of at least x dBm), `WIFI_MIN=x` leaves Wi-Fi readings under x dBm out of
//! the validation walks, `WALK_R=r` rebuilds the walkable grid with radius r m (2 by
//! default), `MAGBIAS=1` prints each validation walk's magnetometer magnitude against the
//! map along its tapped track (a per-phone offset shows as the walk's mean) and stops,
//! `SURVEY_KEEP=m` builds the maps from every m-th of the fold's surveys only (a thinly
//! surveyed floor), `COVER=1` prints the share of each scored walk's tapped track (every 0.5 m) outside the
//! walkable grid (the surveys' cells and the plan's open space), and outside the surveys' own
//! cells, and stops. `PATHLOSS=lo,hi` builds the Wi-Fi maps with
//! a path-loss mean, its exponent in [lo, hi] (`WifiMapConfig::path_loss_exponent`);
//! `MEAN_CELL=m` and `BIN_M=m` build them with an m-metre mean grid and survey bin, `MIN_OBS=n`
//! maps every BSSID with at least n observations (20 by default), `LS_MAX=m`
//! with the GPs' length scale at most m metres (60 by default), `NOISE_MIN=v` / `LS_MIN=m`
//! with their noise variance at least v dB² / length scale at least m metres. `TTF=1`
//! prints each walk's time to the fix the localizer declares (`none`: never).
//!
//!     cargo run --release -p lodestone-mapping --example pf_floor -- office N [NAME=VALUE… [-- …]]
//!
//! runs the demo's simulated office walks of seeds 1..=N instead (`SURVEY_S=x` simulates
//! x-second surveys instead of the demo's; `COVER=1` prints how much of each test walk lies
//! more than 2 m from its survey's path; `ORACLE_MAPS=1` builds each walk's maps with its test
//! walk beside its survey, an oracle; `PDR=1` scores the odometry alone; `FSEEDS=k` gives each
//! walk's mean over k filter seeds, the walk's seed + 0, 1000, …, unless a `seed=` setting
//! fixes one; `scripts/office-paired.sh` pairs two settings walk by walk).
use lodestone_core::event::SensorEvent;
use lodestone_core::event::waypoints_of;
use lodestone_core::exec::{Executor, Threads};
use lodestone_core::gait::track::{StepModel, select_step_model, survey_pairs};
use lodestone_core::phone::{PhoneConfig, PhoneMaps, PhoneStats, WifiMode};
use lodestone_labs::run_pf;
use std::sync::Arc;

/// Sets one `NAME=VALUE` of the localizer's settings: NAME a field of `PhoneConfig` (as in a
/// `--config` file), VALUE JSON (a bare word is taken as a string). Unknown names and values
/// of the wrong type stop the study with the reason.
fn apply(cfg: &mut PhoneConfig, kv: &str) {
    let (k, v) = kv.split_once('=').expect("NAME=VALUE");
    let mut json = serde_json::to_value(*cfg).expect("settings as JSON");
    let value = serde_json::from_str(v).unwrap_or_else(|_| serde_json::Value::String(v.to_string()));
    json[k] = value;
    *cfg = serde_json::from_value(json).unwrap_or_else(|e| panic!("setting {kv}: {e}"));
}

/// `pf_floor office N [NAME=VALUE… [-- …]]`: the demo's office walks of seeds 1..=N (survey
/// and test walk simulated as `lodestone demo --seed S` does), mean error at the taps per
/// setting, with and without Wi-Fi.
fn office(args: &[String]) -> anyhow::Result<()> {
    use lodestone_core::sim::simulate;
    let n: u64 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(5);
    let plan = lodestone_core::sim::office::office_plan();
    let walks: Vec<_> = (1..=n)
        .map(|seed| {
            let (mut survey_cfg, test_cfg) = lodestone_mapping::demo::demo_walks(seed);
            if let Some(s) = env_value("SURVEY_S") {
                survey_cfg.seconds = s;
            }
            let survey = simulate(&plan, &survey_cfg).expect("survey");
            let test = simulate(&plan, &test_cfg).expect("test walk");
            if std::env::var("COVER").is_ok() {
                // The share of the test walk (truth every 0.5 s) farther than 2 m from the
                // survey's path (truth every 0.1 s): where the maps had no data.
                let sv = lodestone_core::event::truth_poses_of(&survey.events);
                let tv: Vec<_> =
                    lodestone_core::event::truth_poses_of(&test.events).into_iter().step_by(50).collect();
                let far = tv
                    .iter()
                    .filter(|p| sv.iter().step_by(10).all(|q| (p.x_m - q.x_m).hypot(p.y_m - q.y_m) > 2.0))
                    .count();
                println!(
                    "seed {seed}: {:.0} % of the test walk farther than 2 m from the survey path",
                    100.0 * far as f64 / tv.len().max(1) as f64
                );
            }
            let model = lodestone_core::gait::track::fit_step_model(
                &[survey.events.as_slice()],
                &lodestone_core::exec::Sequential,
            )
            .unwrap_or_default();
            let build = lodestone_core::bundle::build::MapBuildOptions::default();
            // `ORACLE_MAPS=1` (oracle diagnostic, never a result): the maps built with the
            // test walk beside the survey (the step model stays the survey's).
            let sources: Vec<&[SensorEvent]> = if std::env::var("ORACLE_MAPS").is_ok() {
                vec![survey.events.as_slice(), test.events.as_slice()]
            } else {
                vec![survey.events.as_slice()]
            };
            let (maps, report) = lodestone_labs::phone_maps(&sources, &plan, &build, 2).expect("maps");
            println!("seed {seed}: scan correlation {:?}", report.wifi_scan_correlation);
            let maps = Arc::new(maps);
            (seed, test.events, model, maps)
        })
        .collect();
    let groups: Vec<Vec<String>> =
        args[3.min(args.len())..].split(|a| a == "--").map(|g| g.to_vec()).collect();
    let fseeds: u64 = env_value("FSEEDS").unwrap_or(1u64).max(1);
    for g in groups {
        let mut line = String::new();
        for wifi in [WifiMode::All, WifiMode::Off] {
            let mut errs = Vec::new();
            for (seed, ev, model, maps) in &walks {
                let wps = waypoints_of(ev);
                let walk_mean = |est: &[lodestone_core::event::PositionEstimate]| {
                    let (pts, _) = lodestone_core::eval::score_at_waypoints(&wps[1..], est);
                    pts.iter().map(|p| p.error_m).sum::<f64>() / pts.len().max(1) as f64
                };
                // `PDR=1`: the odometry alone from the first tap (no maps, no walls, no seed).
                if std::env::var("PDR").is_ok() {
                    let est = wps.first().map_or_else(Vec::new, |w| {
                        lodestone_core::gait::track::dead_reckoning(ev, w, model).estimates
                    });
                    errs.push(walk_mean(&est));
                    continue;
                }
                // Each walk's mean over the filter seeds seed, seed + 1000, … (`FSEEDS=k`).
                let mut sum = 0.0;
                for f in 0..fseeds {
                    let mut cfg = PhoneConfig {
                        seed: seed.wrapping_add(1000u64.wrapping_mul(f)),
                        wifi,
                        ..PhoneConfig::default()
                    };
                    for kv in &g {
                        apply(&mut cfg, kv);
                    }
                    sum += walk_mean(&run_pf(ev, wps.first(), maps, model, cfg).0);
                }
                errs.push(sum / fseeds as f64);
            }
            let mean = errs.iter().sum::<f64>() / errs.len() as f64;
            let each: Vec<String> = errs.iter().map(|e| format!("{e:.3}")).collect();
            line += &format!("  {:?}: {mean:.2} [{}]", wifi, each.join(" "));
        }
        println!("{:<30}{line}", if g.is_empty() { "default".to_string() } else { g.join(" ") });
    }
    Ok(())
}

/// `BLE=1` (diagnostic): the BLE beacon readings since the previous Wi-Fi scan appended to each
/// scan as entries keyed by the beacon's MAC, seen at the reading's time.
fn ble_merged(ev: Vec<SensorEvent>) -> Vec<SensorEvent> {
    if std::env::var("BLE").is_err() {
        return ev;
    }
    // `BLE_MIN=x`: only readings of at least x dBm.
    let min: f32 = std::env::var("BLE_MIN").map_or(-200.0, |v| v.parse().unwrap_or(-200.0));
    let mut pending: Vec<lodestone_core::event::WifiEntry> = Vec::new();
    let mut out = Vec::with_capacity(ev.len());
    for e in ev {
        match e {
            SensorEvent::Ble(b) if b.rssi_dbm < min => {}
            SensorEvent::Ble(b) => pending.push(lodestone_core::event::WifiEntry {
                bssid: b.mac,
                ssid: String::new(),
                rssi_dbm: b.rssi_dbm,
                freq_mhz: 2402,
                last_seen_ns: b.t_ns,
            }),
            SensorEvent::Wifi(mut s) => {
                let (now, later): (Vec<_>, Vec<_>) =
                    pending.drain(..).partition(|x| x.last_seen_ns <= s.t_ns);
                s.entries.extend(now);
                pending = later;
                out.push(SensorEvent::Wifi(s));
            }
            other => out.push(other),
        }
    }
    out
}

/// `WIFI_MIN=x` (diagnostic, walks only): Wi-Fi readings weaker than x dBm left out.
fn weak_dropped(mut ev: Vec<SensorEvent>) -> Vec<SensorEvent> {
    let Some(min) = env_value::<f32>("WIFI_MIN") else { return ev };
    for e in ev.iter_mut() {
        if let SensorEvent::Wifi(s) = e {
            s.entries.retain(|x| x.rssi_dbm >= min);
        }
    }
    ev
}

/// `MAGBIAS=1` (diagnostic): per walk, the magnetometer magnitude against the map's along the
/// tapped track (linear between taps): the walk's mean residual (a device offset) and the
/// spread around it.
fn mag_bias_report(maps: &PhoneMaps, walks: &[Vec<SensorEvent>]) {
    use lodestone_core::field::survey::{Positioning, position_survey};
    let m = maps.magnetic.as_ref().expect("magnetic map");
    let mut means = Vec::new();
    for ev in walks {
        let Some(track) = position_survey(ev, Positioning::Linear) else { continue };
        let r: Vec<f64> = ev
            .iter()
            .filter_map(|e| if let SensorEvent::Mag(g) = e { Some(g) } else { None })
            .filter_map(|g| {
                let p = track.position_at(g.t_ns)?;
                Some(((g.x * g.x + g.y * g.y + g.z * g.z) as f64).sqrt() - m.magnitude(p).0)
            })
            .collect();
        if r.len() > 10 {
            let (mu, sd) = mean_sd(&r);
            println!("MAGBIAS mean {mu:.2} sd {sd:.2} n {}", r.len());
            means.push(mu);
        }
    }
    let (mu, sd) = mean_sd(&means);
    println!("MAGBIAS walks {} mean of means {mu:.2} sd of means {sd:.2}", means.len());
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let mu = v.iter().sum::<f64>() / n;
    (mu, (v.iter().map(|x| (x - mu) * (x - mu)).sum::<f64>() / n).sqrt())
}

/// The value of environment variable `name` (a diagnostic knob), if set and it parses.
fn env_value<T: std::str::FromStr>(name: &str) -> Option<T> {
    std::env::var(name).ok().and_then(|v| v.parse().ok())
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).is_some_and(|a| a == "office") {
        return office(&args);
    }
    let dir = std::path::PathBuf::from(&args[1]);
    let validate = args.get(2).is_some_and(|a| a == "validate");
    let threads = lodestone_mapping::import::default_threads();
    let (floor, tv, sv) = if validate {
        // The surveys split again: every 5th a validation walk, maps from the others.
        let (floor, _, surveys) = lodestone_mapping::eval::load_floor_split(&dir, 5, threads)?;
        let (mut v, mut s) = (Vec::new(), Vec::new());
        let fold: usize = std::env::var("FOLD").map_or(0, |f| f.parse().expect("FOLD=0..4"));
        for (i, e) in surveys.into_iter().enumerate() {
            let e = ble_merged(e);
            if i % 5 == fold { v.push(weak_dropped(e)) } else { s.push(e) }
        }
        // `SURVEY_KEEP=m` (diagnostic): maps from every m-th of those surveys only, for a
        // floor surveyed more thinly.
        if let Some(m) = env_value::<usize>("SURVEY_KEEP") {
            s = s.into_iter().step_by(m.max(1)).collect();
        }
        (floor, v, s)
    } else {
        lodestone_mapping::eval::load_floor_split(&dir, 5, threads)?
    };
    println!(
        "{} walks scored, maps from {} ({})",
        tv.len(),
        sv.len(),
        if validate { "validation split of the surveys" } else { "test walks" }
    );
    let per: Vec<_> = Threads(threads).map(&sv, &|e| survey_pairs(e));
    let model = select_step_model(&per).unwrap_or(StepModel::DEFAULT);
    let refs: Vec<&[SensorEvent]> = sv.iter().map(|v| v.as_slice()).collect();
    // `PATHLOSS=lo,hi` (diagnostic): Wi-Fi maps with a path-loss mean, exponent in [lo, hi].
    let mut map_cfg = lodestone_core::bundle::build::MapBuildOptions::default();
    if let Ok(v) = std::env::var("PATHLOSS") {
        let n: Vec<f64> = v.split(',').filter_map(|x| x.parse().ok()).collect();
        anyhow::ensure!(n.len() == 2 && n[0] <= n[1], "PATHLOSS=lo,hi, got {v:?}");
        map_cfg.wifi.path_loss_exponent = Some((n[0], n[1]));
    }
    // `LS_MAX=m` (diagnostic): the Wi-Fi GPs' length scale at most m metres.
    if let Some(v) = env_value::<f64>("LS_MAX") {
        map_cfg.wifi.bounds.length_scale_m.1 = v;
    }
    // `NOISE_MIN=v` / `LS_MIN=m` (diagnostics): the Wi-Fi GPs' noise variance at least v dB²,
    // their length scale at least m metres.
    if let Some(v) = env_value::<f64>("NOISE_MIN") {
        map_cfg.wifi.bounds.noise_var.0 = v;
    }
    if let Some(v) = env_value::<f64>("LS_MIN") {
        map_cfg.wifi.bounds.length_scale_m.0 = v;
    }
    // `MIN_OBS=n` (diagnostic): the Wi-Fi maps take every BSSID with at least n observations
    // (20 by default).
    if let Some(v) = env_value("MIN_OBS") {
        map_cfg.wifi.min_observations = v;
    }
    // `MEAN_CELL=m` / `BIN_M=m` (diagnostics): the Wi-Fi maps' mean grid cell / survey bin.
    if let Some(v) = env_value("MEAN_CELL") {
        map_cfg.wifi.mean_cell_m = v;
    }
    if let Some(v) = env_value("BIN_M") {
        map_cfg.wifi.bin_m = v;
    }
    let (mut wifi, mut magnetic, walkable, report) =
        lodestone_labs::build_all(&refs, &floor.plan, &map_cfg, threads)?;
    // `ORACLE_MAPS=w|m|wm` (oracle diagnostic, never a result): the Wi-Fi (w) and/or magnetic
    // (m) maps built with the scored walks among their surveys — how much the maps' errors at
    // the scored walks' places cost (the step model, path prior and ρ stay the surveys').
    if let Ok(which) = std::env::var("ORACLE_MAPS") {
        let all: Vec<&[SensorEvent]> = sv.iter().chain(tv.iter()).map(|v| v.as_slice()).collect();
        let (w, m, _, _) = lodestone_labs::build_all(&all, &floor.plan, &map_cfg, threads)?;
        if which.contains('w') {
            wifi = w;
        }
        if which.contains('m') {
            magnetic = m;
        }
    }
    println!("scan correlation measured on the surveys: {:?}", report.wifi_scan_correlation);
    // `WALK_R=r` (diagnostic): the walkable grid rebuilt with radius r (m) instead of 2.
    let walkable = match env_value::<f64>("WALK_R") {
        Some(r) => {
            use lodestone_core::field::survey::{Positioning, position_survey};
            let tracks: Vec<_> =
                refs.iter().filter_map(|e| position_survey(e, Positioning::Odometry)).collect();
            let t: Vec<_> = tracks.iter().collect();
            lodestone_core::field::walkable::WalkableGrid::from_tracks(&t, &floor.plan.bounds(), 1.0, r)
        }
        None => walkable,
    };
    // The surveys' own cells, before the maps add the plan's open space (`COVER=1`).
    let surveyed = walkable.clone();
    let maps = Arc::new(
        PhoneMaps::new(floor.plan.clone(), wifi, magnetic, Some(walkable))
            .with_scan_correlation(report.wifi_scan_correlation),
    );
    if std::env::var("MAGBIAS").is_ok() {
        mag_bias_report(&maps, &tv);
        return Ok(());
    }
    if std::env::var("COVER").is_ok() {
        // The share of each scored walk (points every 0.5 m on the straight legs between its
        // taps) outside the walkable grid: how often the path prior penalises the truth.
        let walk = maps.walkable.as_ref().expect("walkable grid");
        let (mut all_off, mut all_n, mut off_surveys) = (0usize, 0usize, 0usize);
        for ev in &tv {
            let wps = waypoints_of(ev);
            let (mut off, mut n) = (0usize, 0usize);
            for w in wps.windows(2) {
                let (a, b) = (
                    lodestone_core::geometry::Vec2::new(w[0].x_m, w[0].y_m),
                    lodestone_core::geometry::Vec2::new(w[1].x_m, w[1].y_m),
                );
                let k = (a.distance(b) / 0.5).ceil().max(1.0) as usize;
                for i in 0..k {
                    let p = a + (b - a) * (i as f64 / k as f64);
                    n += 1;
                    off += usize::from(!walk.walked(p));
                    off_surveys += usize::from(!surveyed.walked(p));
                }
            }
            println!(
                "{:.0} % of a walk's {n} points off the walkable cells",
                100.0 * off as f64 / n.max(1) as f64
            );
            (all_off, all_n) = (all_off + off, all_n + n);
        }
        println!(
            "all walks: {:.1} % of {all_n} points off the walkable cells, {:.1} % off the surveys' own",
            100.0 * all_off as f64 / all_n.max(1) as f64,
            100.0 * off_surveys as f64 / all_n.max(1) as f64
        );
        return Ok(());
    }
    // Each remaining argument group separated by "--" is one setting; "base" alone is the default.
    let first = if validate { 3 } else { 2 };
    let groups: Vec<Vec<String>> =
        args[first.min(args.len())..].split(|a| a == "--").map(|g| g.to_vec()).collect();
    let groups = if groups.is_empty() || groups.iter().all(|g| g.is_empty()) { vec![vec![]] } else { groups };
    for g in groups {
        let mut cfg = PhoneConfig::default();
        for kv in &g {
            apply(&mut cfg, kv);
        }
        // `REPEAT=k` runs the setting k times and reports the least CPU time (timing only).
        let repeat: usize = std::env::var("REPEAT").map_or(1, |r| r.parse().unwrap_or(1)).max(1);
        let mut best_cpu = f64::INFINITY;
        let mut results: Vec<(Vec<f64>, PhoneStats, f64, Option<f64>)> = Vec::new();
        for _ in 0..repeat {
            let t0 = cpu_time::ProcessTime::now();
            results = Threads(threads).map(&tv, &|ev| {
                let wps = waypoints_of(ev);
                let start = if cfg.global { None } else { wps.first() };
                let mut model = model;
                if std::env::var("ORACLE").is_ok() {
                    // Diagnostic only: the walk's true heading offset from its own taps.
                    let (mut ss, mut cc) = (0.0, 0.0);
                    for (d, _) in lodestone_labs::leg_heading_errors(ev, &model, 4.0) {
                        ss += d.sin();
                        cc += d.cos();
                    }
                    if ss != 0.0 || cc != 0.0 {
                        model.heading_offset_rad -= ss.atan2(cc);
                    }
                }
                // With `CLOUD=1`, the same run also keeps the cloud at each tap.
                let snaps: Vec<i64> = if std::env::var("CLOUD").is_ok() {
                    wps[1..].iter().map(|w| w.t_ns).collect()
                } else {
                    Vec::new()
                };
                let (est, stats, clouds) =
                    lodestone_labs::run_pf_with_clouds(ev, start, &maps, &model, cfg, &snaps);
                // `SHIFT_S=x` scores the estimate x seconds after each tap (diagnostic of the
                // odometry's timing; never causal, never a result).
                let shift_ns =
                    std::env::var("SHIFT_S").map_or(0, |v| (v.parse::<f64>().unwrap_or(0.0) * 1e9) as i64);
                let shifted: Vec<_> = wps[1..]
                    .iter()
                    .map(|w| lodestone_core::event::Waypoint { t_ns: w.t_ns + shift_ns, ..*w })
                    .collect();
                let (pts, _) = lodestone_core::eval::score_at_waypoints(&shifted, &est);
                if std::env::var("CLOUD").is_ok() {
                    // Diagnostic: at each tap, the estimate's error, the unweighted cloud
                    // mean's, the distance from the truth within which the nearest tenth of
                    // the cloud lies, and the share of the cloud within 3 m of the truth.
                    for (w, c) in wps[1..].iter().zip(&clouds) {
                        let Some(p) = pts.iter().find(|p| p.t_ns == w.t_ns) else { continue };
                        let mut d: Vec<f64> = c.iter().map(|q| (q.x - w.x_m).hypot(q.y - w.y_m)).collect();
                        if d.is_empty() {
                            continue;
                        }
                        d.sort_by(f64::total_cmp);
                        let n = c.len() as f64;
                        let (mx, my) =
                            (c.iter().map(|q| q.x).sum::<f64>() / n, c.iter().map(|q| q.y).sum::<f64>() / n);
                        println!(
                            "CLOUD est {:.3} mean {:.3} near10 {:.3} within3 {:.3}",
                            p.error_m,
                            (mx - w.x_m).hypot(my - w.y_m),
                            d[d.len() / 10],
                            d.iter().filter(|x| **x <= 3.0).count() as f64 / n
                        );
                    }
                }
                if std::env::var("SPLIT").is_ok() {
                    // Diagnostic: each tap's error, with whether the truth and the estimate lie
                    // on the surveys' own cells.
                    for p in &pts {
                        let on = |x: f64, y: f64| surveyed.walked(lodestone_core::geometry::Vec2::new(x, y));
                        println!(
                            "SPLIT truth_on {} est_on {} err {:.3}",
                            u8::from(on(p.truth_x_m, p.truth_y_m)),
                            u8::from(on(p.est_x_m, p.est_y_m)),
                            p.error_m
                        );
                    }
                }
                if std::env::var("ALONG").is_ok() {
                    // Diagnostic: each tap's error along and across the leg that ends there
                    // (of the odometry alone with `PDR=1`).
                    let pts = if std::env::var("PDR").is_ok() {
                        let od = lodestone_core::gait::track::dead_reckoning(ev, &wps[0], &model).estimates;
                        lodestone_core::eval::score_at_waypoints(&shifted, &od).0
                    } else {
                        pts.clone()
                    };
                    for p in &pts {
                        // The tap this point scored (waypoints before the first estimate are
                        // left out of `pts`): the leg ends at wps[k + 1].
                        let Some(k) = shifted.iter().position(|w| w.t_ns == p.t_ns) else { continue };
                        let (a, b) = (&wps[k], &wps[k + 1]);
                        let (dx, dy) = (b.x_m - a.x_m, b.y_m - a.y_m);
                        let len = (dx * dx + dy * dy).sqrt().max(1e-9);
                        let (ex, ey) = (p.est_x_m - p.truth_x_m, p.est_y_m - p.truth_y_m);
                        println!(
                            "ALONG k {} len {:.2} along {:.3} across {:.3} err {:.3} dt {:.2}",
                            k + 1,
                            len,
                            (ex * dx + ey * dy) / len,
                            (ey * dx - ex * dy) / len,
                            p.error_m,
                            (b.t_ns - a.t_ns) as f64 * 1e-9
                        );
                    }
                }
                let dur =
                    (ev.last().map_or(0, |e| e.t_ns()) - ev.first().map_or(0, |e| e.t_ns())) as f64 * 1e-9;
                if std::env::var("PDR").is_ok() {
                    let od = lodestone_core::gait::track::dead_reckoning(ev, &wps[0], &model).estimates;
                    let (pp, _) = lodestone_core::eval::score_at_waypoints(&shifted, &od);
                    return (pp.iter().map(|p| p.error_m).collect(), stats, dur, None);
                }
                // (The walk's first event, as eval-floor counts it; not the CPU timer `t0`.)
                let walk_t0 = ev.first().map_or(0, |e| e.t_ns());
                let ttf = lodestone_core::eval::first_fix(&est).map(|t| (t - walk_t0) as f64 * 1e-9);
                (pts.iter().map(|p| p.error_m).collect(), stats, dur, ttf)
            });
            best_cpu = best_cpu.min(t0.elapsed().as_secs_f64());
        }
        let cpu = best_cpu;
        if std::env::var("PER_WALK").is_ok() {
            for (i, (r, ev)) in results.iter().zip(&tv).enumerate() {
                let wps = waypoints_of(ev);
                let pdr = lodestone_core::gait::track::dead_reckoning(ev, &wps[0], &model).estimates;
                let (pp, _) = lodestone_core::eval::score_at_waypoints(&wps[1..], &pdr);
                let f = |v: &[f64]| v.iter().map(|e| format!("{e:.1}")).collect::<Vec<_>>().join(" ");
                println!(
                    "walk {i:2}: pf [{}]  pdr [{}]",
                    f(&r.0),
                    f(&pp.iter().map(|p| p.error_m).collect::<Vec<_>>())
                );
            }
        }
        if std::env::var("TTF").is_ok() {
            // `TTF=1`: each walk's time to its declared fix (s; `none`: never).
            for r in &results {
                println!("TTF {}", r.3.map_or("none".to_string(), |t| format!("{t:.1}")));
            }
        }
        let mut all: Vec<f64> = results.iter().flat_map(|r| r.0.iter().copied()).collect();
        all.sort_by(f64::total_cmp);
        let n = all.len();
        let mean = all.iter().sum::<f64>() / n as f64;
        let secs: f64 = results.iter().map(|r| r.2).sum();
        let sum = |f: fn(&PhoneStats) -> u64| results.iter().map(|r| f(&r.1)).sum::<u64>();
        println!(
            "{:<40} mean {:.2} median {:.2} p90 {:.2} max {:.1} | cpu {:.3} ms/s | inj {} rec {} scans {} unk {}",
            if g.is_empty() { "default".to_string() } else { g.join(" ") },
            mean,
            all[n / 2],
            all[(n * 9) / 10],
            all[n - 1],
            1000.0 * cpu / secs,
            sum(|s| s.injections),
            sum(|s| s.recoveries),
            sum(|s| s.scans_used),
            sum(|s| s.unknown_bssids)
        );
    }
    Ok(())
}
