//! The localizer on simulated walks in the office: a survey builds the maps, another walk in
//! the same building is tracked.

use super::motion::*;
use super::wifi::*;
use super::*;
use crate::eval::score_at_waypoints;
use crate::filter::particle::FilterRng;
use crate::gait::track::StepModel;
use crate::geometry::{Clearance, FloorPlan};
use crate::sim::office::office_plan;
use crate::sim::{SimConfig, simulate};
use rand::RngExt;

fn maps(seed: u64) -> Arc<PhoneMaps> {
    let plan = office_plan();
    let out = simulate(&plan, &SimConfig { seconds: 360.0, seed, ..SimConfig::default() }).unwrap();
    Arc::new(PhoneMaps::from_surveys(plan, &[out.events.as_slice()]).unwrap())
}

/// A localizer on `maps` with the default step model and no survey calibration.
fn localizer(maps: &Arc<PhoneMaps>, cfg: PhoneConfig) -> PhoneLocalizer {
    PhoneLocalizer::new(Arc::clone(maps), cfg, &StepModel::DEFAULT)
}

fn run(
    maps: &Arc<PhoneMaps>,
    walk_seed: u64,
    world: u64,
    cfg: PhoneConfig,
    start_known: bool,
) -> (f64, PhoneStats) {
    let out = simulate(
        &maps.plan,
        &SimConfig { seconds: 180.0, seed: walk_seed, world_seed: Some(world), ..SimConfig::default() },
    )
    .unwrap();
    let wps: Vec<crate::event::Waypoint> = out
        .events
        .iter()
        .filter_map(|e| if let SensorEvent::Waypoint(w) = e { Some(*w) } else { None })
        .collect();
    let mut loc = localizer(maps, cfg);
    if start_known {
        loc.set_position(wps[0].t_ns, Vec2::new(wps[0].x_m, wps[0].y_m), 0.5);
    }
    let mut est = Vec::new();
    for e in &out.events {
        if let Some(x) = loc.push(e) {
            est.push(x);
        }
    }
    let (scored, _) = score_at_waypoints(&wps[1..], &est);
    (scored.iter().map(|s| s.error_m).sum::<f64>() / scored.len().max(1) as f64, loc.stats())
}

#[test]
fn tracks_a_walk_with_wifi_and_walls() {
    let m = maps(1);
    let (err, stats) = run(&m, 1001, 1, PhoneConfig::default(), true);
    assert!(stats.scans_used > 20 && stats.steps > 100, "{stats:?}");
    assert!(err < 3.0, "mean error {err:.2} m, {stats:?}");
}

#[test]
fn same_seed_same_result() {
    let m = maps(2);
    let cfg = PhoneConfig { particles: 200, ..PhoneConfig::default() };
    assert_eq!(run(&m, 7, 2, cfg, true).0, run(&m, 7, 2, cfg, true).0);
}

#[test]
fn office_walk_errors_stay_bounded_with_and_without_wifi() {
    // Measured (`lodestone demo --seed 1/2/3`): 1.25 / 2.09 / 1.77 m with Wi-Fi, 1.20 / 5.23 /
    // 6.86 m without (ten seeds: 2.35 / 4.01 m mean, `pf_floor office 10`) — the office goal
    // (1.0 / 1.5 m) is not met; this is a regression bound on the good case.
    let m = maps(1);
    let (with, _) = run(&m, 1001, 1, PhoneConfig { seed: 1, ..PhoneConfig::default() }, true);
    let (without, _) =
        run(&m, 1001, 1, PhoneConfig { seed: 1, wifi: WifiMode::Off, ..PhoneConfig::default() }, true);
    assert!(with < 2.0 && without < 2.0, "{with:.2} / {without:.2} m");
}

#[test]
fn global_start_converges_from_wifi() {
    let m = maps(1);
    let cfg = PhoneConfig { global: true, ..PhoneConfig::default() };
    let (err, stats) = run(&m, 1001, 1, cfg, false);
    assert!(stats.scans_used > 20);
    assert!(err < 4.0, "global start: mean error {err:.2} m");
}

/// A global start declares no fix before the cloud gathers, then one that holds; a known
/// start is a fix from its first estimate.
#[test]
fn a_fix_is_declared_when_the_cloud_gathers_and_a_known_start_is_one() {
    let m = maps(1);
    let out = simulate(
        &m.plan,
        &SimConfig { seconds: 120.0, seed: 1001, world_seed: Some(1), ..SimConfig::default() },
    )
    .unwrap();
    let estimates = |cfg: PhoneConfig, start: Option<Vec2>| {
        let mut loc = localizer(&m, cfg);
        let mut est = Vec::new();
        if let Some(p) = start {
            loc.set_position(0, p, 0.5);
            est.extend(loc.estimate());
        }
        est.extend(out.events.iter().filter_map(|e| loc.push(e)));
        est
    };
    let global = estimates(PhoneConfig { global: true, ..PhoneConfig::default() }, None);
    let first = global.iter().position(|e| e.fixed).expect("a fix on a surveyed office walk");
    assert!(first > 0, "the first estimate of a global start is no fix");
    assert!(global[first..].iter().all(|e| e.fixed), "a declared fix holds");
    let e = global[first];
    assert!(e.confidence >= PhoneConfig::default().fix_confidence);
    let d = PhoneConfig::default();
    assert!(e.accuracy_m <= d.fix_accuracy_m * d.accuracy_factor());
    // A rule no cloud meets declares nothing.
    let never = PhoneConfig { global: true, fix_confidence: 1.1, ..PhoneConfig::default() };
    assert!(estimates(never, None).iter().all(|e| !e.fixed));
    let known = estimates(PhoneConfig::default(), Some(Vec2::new(20.0, 11.5)));
    assert!(!known.is_empty() && known.iter().all(|e| e.fixed));
}

/// The fix's conditions must hold without a break for the hold time.
#[test]
fn a_fix_needs_its_conditions_for_the_hold_time() {
    let m = maps(1);
    let cfg = PhoneConfig {
        global: true,
        fix_confidence: 0.8,
        fix_accuracy_m: 4.0,
        fix_hold_s: 2.0,
        // (Accuracy radii below are the cloud's spread.)
        accuracy_scale: 1.0,
        ..PhoneConfig::default()
    };
    let mut loc = localizer(&m, cfg);
    let s = 1_000_000_000;
    let mut at = |t: i64, confidence: f64, accuracy_m: f64| {
        let mut e = PositionEstimate {
            floor_probability: None,
            t_ns: t,
            x_m: 0.0,
            y_m: 0.0,
            floor: None,
            heading_world_rad: None,
            accuracy_m,
            confidence,
            fixed: false,
        };
        loc.declare_fix(&mut e);
        e.fixed
    };
    assert!(!at(0, 0.9, 3.0));
    assert!(!at(s, 0.9, 5.0), "too wide");
    assert!(!at(2 * s, 0.9, 3.0), "the hold starts again");
    assert!(!at(3 * s, 0.7, 3.0), "too little weight");
    assert!(!at(4 * s, 0.9, 3.0));
    assert!(!at(5 * s, 0.95, 2.0));
    assert!(at(6 * s, 0.9, 3.0), "held for 2 s");
    assert!(at(7 * s, 0.1, 30.0), "a fix, once declared, holds");
}

/// A scan soon after the one used before it weighs the cloud with the share Δt / τ of its
/// log-likelihood; the first scan, and every scan without a decorrelation time, in full.
#[test]
fn successive_scans_share_their_weight_over_the_decorrelation_time() {
    use crate::event::WifiEntry;
    let m = maps(3);
    let f = &m.wifi.fields()[0];
    let weights = |tau: f64, times_s: &[i64]| {
        let cfg = PhoneConfig { wifi_decorrelation_s: tau, ..PhoneConfig::default() };
        let (mut model, mut stats) = (WifiModel::default(), PhoneStats::default());
        times_s
            .iter()
            .map(|&s| {
                let t = s * 1_000_000_000;
                let entries = alloc::vec![WifiEntry {
                    bssid: f.bssid,
                    ssid: String::new(),
                    rssi_dbm: -60.0,
                    freq_mhz: 2412,
                    last_seen_ns: t,
                }];
                model.readings(&WifiScan { t_ns: t, entries }, Some(t), &m, &cfg, &mut stats).unwrap();
                model.time_weight()
            })
            .collect::<Vec<f64>>()
    };
    assert_eq!(weights(10.0, &[0, 2, 7, 30]), [1.0, 0.2, 0.5, 1.0]);
    assert_eq!(weights(0.0, &[0, 2, 7]), [1.0, 1.0, 1.0]);
}

/// The times (s) of the scans a throttled localizer uses out of one every 2 s for 300 s.
fn throttled_scan_times(m: &Arc<PhoneMaps>, gap_s: f64) -> Vec<i64> {
    use crate::event::WifiEntry;
    let cfg = PhoneConfig { wifi: WifiMode::Throttled, throttled_gap_s: gap_s, ..PhoneConfig::default() };
    let mut loc = localizer(m, cfg);
    loc.set_position(0, Vec2::new(20.0, 11.5), 0.5);
    let f = &m.wifi.fields()[0];
    let mut used = Vec::new();
    for k in 0..150i64 {
        let t = k * 2_000_000_000;
        let entries = alloc::vec![WifiEntry {
            bssid: f.bssid,
            ssid: String::new(),
            rssi_dbm: f.predict(Vec2::new(20.0, 11.5)).mean_dbm as f32,
            freq_mhz: 2412,
            last_seen_ns: t,
        }];
        let before = loc.stats().scans_used;
        loc.push(&SensorEvent::Wifi(WifiScan { t_ns: t, entries }));
        if loc.stats().scans_used > before {
            used.push(2 * k);
        }
    }
    assert_eq!(loc.stats().scans_throttled as usize + used.len(), 150);
    used
}

#[test]
fn throttled_scans_keep_the_limit_and_spread_by_the_gap() {
    let m = maps(3);
    // The first four of each two minutes, one after the other, without a gap ...
    let first = throttled_scan_times(&m, 0.0);
    assert_eq!(first, [0, 2, 4, 6, 120, 122, 124, 126, 240, 242, 244, 246]);
    // ... and 10 s apart with the default gap.
    let gap = throttled_scan_times(&m, PhoneConfig::default().throttled_gap_s);
    assert_eq!(gap, [0, 10, 20, 30, 120, 130, 140, 150, 240, 250, 260, 270]);
    // Never more than four within any two minutes.
    for times in [&first, &gap] {
        for (i, t) in times.iter().enumerate() {
            assert!(times[i..].iter().take_while(|u| **u < t + 120).count() <= 4, "{times:?}");
        }
    }
}

/// Bad input: scans of unknown BSSIDs only, empty scans, NaN samples, a map of another floor
/// (no BSSID in common), and every particle dying against walls — counted, recovered, no panic.
#[test]
fn bad_input_is_counted_and_survived() {
    use crate::event::{MacAddress, Vec3Sample, WifiEntry};
    let m = maps(3);
    let mut loc = localizer(&m, PhoneConfig::default());
    loc.set_position(0, Vec2::new(20.0, 11.5), 0.5);
    let unknown = WifiScan {
        t_ns: 1_000_000_000,
        entries: alloc::vec![WifiEntry {
            bssid: MacAddress(0xDEAD_BEEF_0001),
            ssid: "elsewhere".into(),
            rssi_dbm: -60.0,
            freq_mhz: 2412,
            last_seen_ns: 1_000_000_000,
        }],
    };
    assert_eq!(loc.push(&SensorEvent::Wifi(unknown)), None);
    assert_eq!(loc.push(&SensorEvent::Wifi(WifiScan { t_ns: 2_000_000_000, entries: alloc::vec![] })), None);
    let nan = Vec3Sample { t_ns: 2_100_000_000, x: f32::NAN, y: 0.0, z: 9.8, accuracy: 3 };
    assert_eq!(loc.push(&SensorEvent::Accel(nan)), None);
    let ok = Vec3Sample { t_ns: 2_200_000_000, x: 0.0, y: 0.0, z: 9.8, accuracy: 3 };
    assert_eq!(loc.push(&SensorEvent::Accel(ok)), None);
    // Absurd timestamps (a corrupt log) are refused without overflow.
    let absurd = WifiScan {
        t_ns: i64::MAX,
        entries: alloc::vec![WifiEntry {
            bssid: m.wifi.fields()[0].bssid,
            ssid: String::new(),
            rssi_dbm: -60.0,
            freq_mhz: 2412,
            last_seen_ns: i64::MIN,
        }],
    };
    assert_eq!(loc.push(&SensorEvent::Wifi(absurd.clone())), None);
    let mut survey = crate::field::wifi::WifiSurvey::default();
    let track = crate::field::survey::SurveyTrack::default();
    survey.add_log(&[SensorEvent::Wifi(absurd)], &track);
    assert_eq!(survey.dropped_entries, 1);
    let s = loc.stats();
    assert_eq!((s.unknown_bssids, s.scans_uninformative, s.scans_used, s.scans_bad_time), (1, 2, 0, 1));
    // A step with a NaN or infinite length or heading, or a negative length, is refused and
    // changes nothing.
    let (cloud, est) = (loc.particles().to_vec(), loc.estimate());
    for (len, h, why) in [
        (f64::NAN, 0.0, EventError::NonFinite),
        (0.7, f64::INFINITY, EventError::NonFinite),
        (-0.7, 0.0, EventError::OutOfRange),
    ] {
        assert_eq!(loc.apply_step(2_000_000_000, len, h), Err(why));
    }
    assert_eq!(loc.particles(), cloud.as_slice());
    assert_eq!(loc.estimate(), est);
    // Every particle pushed into a wall: the filter starts again around its last estimate.
    let before = loc.estimate().unwrap();
    for _ in 0..3 {
        loc.apply_step(3_000_000_000, 40.0, 0.0).unwrap();
    }
    assert!(loc.stats().recoveries >= 1, "{:?}", loc.stats());
    let after = loc.estimate().unwrap();
    assert!(Vec2::new(after.x_m, after.y_m).distance(Vec2::new(before.x_m, before.y_m)) < 5.0);
    assert_eq!(loc.particles().len(), PhoneConfig::default().particles);
}

fn square_plan(side: f64, rot: f64) -> FloorPlan {
    let (s, c) = libm::sincos(rot);
    let ring: Vec<Vec2> = [(0.0, 0.0), (side, 0.0), (side, side), (0.0, side)]
        .iter()
        .map(|&(x, y)| Vec2::new(c * x - s * y, s * x + c * y))
        .collect();
    let outline = crate::geometry::Polygon { exterior: ring, holes: alloc::vec![] };
    FloorPlan::new("square".into(), alloc::vec![outline], alloc::vec![], alloc::vec![]).unwrap()
}

/// A straight walk in open space whose odometry is 0.2 rad off the plan's walls: the
/// wall-direction prior turns the cloud's heading bias towards them; without it the bias stays
/// where it began.
#[test]
fn direction_prior_learns_a_heading_offset_on_straight_walks() {
    let plan = square_plan(200.0, 0.0);
    let maps = Arc::new(PhoneMaps::new(plan, crate::field::wifi::WifiMap::new(alloc::vec![]), None, None));
    let mean_bias = |direction_weight: f64| {
        let cfg = PhoneConfig { direction_weight, direction_temper: 0.3, ..PhoneConfig::default() };
        let mut loc = localizer(&maps, cfg);
        loc.set_position(0, Vec2::new(20.0, 100.0), 0.5);
        for k in 1..=60 {
            loc.apply_step(k * 500_000_000, 0.7, 0.2).unwrap();
        }
        loc.particles().iter().map(|q| q.heading_bias).sum::<f64>() / loc.particles().len() as f64
    };
    let (with, without) = (mean_bias(0.7), mean_bias(0.0));
    assert!(with < -0.1, "with the prior: mean bias {with:.3} rad");
    assert!(without.abs() < 0.05, "without: {without:.3} rad");
}

#[test]
fn fast_atan2_is_within_2e_5_rad() {
    for i in 0..10_000 {
        let a = -core::f64::consts::PI + 2.0 * core::f64::consts::PI * i as f64 / 10_000.0;
        for r in [1e-3, 1.0, 250.0] {
            let (y, x) = (r * libm::sin(a), r * libm::cos(a));
            let e = crate::math::wrap_angle(fast_atan2(y, x) - libm::atan2(y, x));
            assert!(e.abs() < 2e-5, "{a}: {e}");
        }
    }
    assert_eq!(fast_atan2(0.0, 0.0), 0.0);
}

#[test]
fn wall_direction_prior_peaks_along_the_walls() {
    let plan = square_plan(10.0, 20f64.to_radians());
    let w = wall_directions(&plan);
    assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    assert!((w[20] - 0.5).abs() < 1e-9 && (w[110] - 0.5).abs() < 1e-9, "{:?}", &w[18..23]);
    let cfg = PhoneConfig { direction_temper: 1.0, ..PhoneConfig::default() };
    let prior = DirectionPrior::new(&cfg, &w);
    let at = |deg: f64| prior.log_weight(deg.to_radians());
    // The bin from the angle is the bin of its direction (sine and cosine), whatever the turn,
    // away from a bin's edges (the arctangent's 2e-5 rad).
    for k in 0..10_000 {
        let h = -20.0 + 40.0 * k as f64 / 10_000.0;
        let (s, c) = libm::sincos(h);
        let edge = h.rem_euclid(core::f64::consts::PI) * (WALL_DIRECTION_BINS as f64 / core::f64::consts::PI);
        if (edge - edge.round()).abs() > 1e-3 {
            assert_eq!(prior.log_weight(h), prior.table[direction_bin(s, c)], "{h} rad");
        }
    }
    // Along either wall, in both walking directions, likelier than uniform; between them less.
    for deg in [20.5, 200.5, 110.5, -69.5] {
        assert!(at(deg) > 0.5, "{deg}°: {}", at(deg));
    }
    assert!(at(65.0) < 0.0 && at(155.0) < 0.0);
    // A density relative to the uniform one (τ = 1): the mean of exp over all directions is 1.
    let mean = prior.table.iter().map(|l| libm::exp(*l)).sum::<f64>() / prior.table.len() as f64;
    assert!((mean - 1.0).abs() < 1e-6, "{mean}");
}

/// Recovery draws while tracking stay near the estimate; a search area outside the plan
/// yields nothing (and injects nothing) rather than particles in a corner.
#[test]
fn injection_draws_stay_within_the_search_radius() {
    let m = maps(1);
    let cfg = PhoneConfig::default();
    let loc = localizer(&m, cfg);
    let rho = loc.scan_correlation();
    let mut rng = <FilterRng as rand::SeedableRng>::seed_from_u64(5);
    let mut draw = |n: usize, near: Option<(Vec2, f64)>, readings: &[wifi::Reading]| {
        super::start::sample_from_wifi(&m, &cfg, rho, &mut rng, readings, n, near)
    };
    let truth = Vec2::new(30.0, 11.5);
    let readings: Vec<(usize, f64, TimeNs)> = (0..m.wifi.fields().len().min(8))
        .map(|k| (k, m.wifi.fields()[k].predict(truth).mean_dbm, 0))
        .collect();
    let centre = Vec2::new(10.0, 11.5);
    let near = draw(300, Some((centre, 6.0)), &readings);
    assert_eq!(near.len(), 300);
    // Candidates lie within 6 m; each draw adds a 0.5 m (σ) jitter.
    let far = near.iter().map(|q| q.p.distance(centre)).fold(0.0, f64::max);
    assert!(far < 6.0 + 3.0, "{far:.2} m from the centre");
    // Without the radius the draws follow the readings to their true place, 20 m away.
    let free = draw(300, None, &readings);
    let mean = free.iter().fold(Vec2::default(), |a, q| a + q.p) * (1.0 / free.len() as f64);
    assert!(mean.distance(truth) < mean.distance(centre), "{mean:?}");
    assert!(draw(300, Some((Vec2::new(1e4, 1e4), 5.0)), &readings).is_empty());
}

/// Where recovery injects: near the estimate when tracking; in global mode over the whole
/// floor until the estimate holds the settling share of the cloud, then near it.
#[test]
fn global_injection_searches_near_a_confident_estimate_only() {
    let estimate = |confidence: f64| PositionEstimate {
        floor_probability: None,
        t_ns: 0,
        x_m: 12.0,
        y_m: 8.0,
        floor: None,
        heading_world_rad: None,
        accuracy_m: 2.0,
        confidence,
        fixed: true,
    };
    let area = |cfg: PhoneConfig, last: Option<PositionEstimate>| super::start::injection_area(&cfg, last);
    let near = Some((Vec2::new(12.0, 8.0), 5.0));
    let tracking = PhoneConfig { injection_radius_m: 5.0, ..PhoneConfig::default() };
    let global = PhoneConfig { global: true, global_settle_confidence: 0.5, ..tracking };
    assert_eq!(area(tracking, Some(estimate(0.1))), near);
    assert_eq!(area(global, Some(estimate(0.49))), None);
    assert_eq!(area(global, Some(estimate(0.5))), near);
    assert_eq!(area(global, None), None);
    assert_eq!(area(PhoneConfig { global_settle_confidence: 0.0, ..global }, Some(estimate(0.99))), None);
    assert_eq!(area(PhoneConfig { injection_radius_m: 0.0, ..tracking }, Some(estimate(0.9))), None);
}

/// The estimate's accuracy radius is the weighted RMS distance of the whole cloud from the
/// estimate (computed from moments in one pass; checked here against the direct sum).
#[test]
fn accuracy_radius_is_the_scaled_rms_distance_of_the_cloud_from_the_estimate() {
    let m = maps(1);
    let mut loc = localizer(&m, PhoneConfig::default());
    loc.set_position(0, Vec2::new(20.0, 11.5), 2.0);
    let e = loc.estimate().expect("an estimate after the start");
    let ps = loc.particles();
    let c = Vec2::new(e.x_m, e.y_m);
    let direct =
        libm::sqrt(ps.iter().map(|q| q.p.distance(c) * q.p.distance(c)).sum::<f64>() / ps.len() as f64);
    assert!(direct > 1.0, "a 2 m start spread: {direct}");
    let k = PhoneConfig::default().accuracy_scale;
    assert!((e.accuracy_m - k * direct).abs() < 1e-9, "{} vs {k} × {direct}", e.accuracy_m);
}

/// The motion pass's interleaved magnitude levels give the magnetic map's own look-up, bit
/// for bit, inside the grid and beyond its clamped border.
#[test]
fn motion_pass_magnitude_is_the_maps_bit_for_bit() {
    use rand::SeedableRng;
    let maps = maps(1);
    let (Some(m), Some(levels)) = (maps.magnetic.as_ref(), maps.magnitude.as_ref()) else {
        panic!("the office's maps have a magnetic map")
    };
    let b = maps.plan.bounds();
    let mut rng = FilterRng::seed_from_u64(9);
    // Inside the plan, on its edges and beyond them (the grid's clamped border).
    for _ in 0..20_000 {
        let p = Vec2::new(
            rng.random_range(b.min.x - 3.0..b.max.x + 3.0),
            rng.random_range(b.min.y - 3.0..b.max.y + 3.0),
        );
        let (got, want) = (levels.at(p), m.magnitude(p));
        assert_eq!((got.0.to_bits(), got.1.to_bits()), (want.0.to_bits(), want.1.to_bits()), "{p:?}");
    }
}

/// A scan's look-ups on the lattice of its cells (`WifiField::predict_lattice` over
/// `Lattice::of` the centres) give each field's `predict` at each centre bit for bit: cells
/// inside, across the edge of and off each field's grid, and points off the 2 m lattice.
#[test]
fn lattice_look_ups_are_the_fields_predictions_bit_for_bit() {
    use rand::SeedableRng;
    let maps = maps(1);
    let b = maps.plan.bounds();
    let mut rng = FilterRng::seed_from_u64(13);
    let (mut lattice, mut axes) = (Lattice::default(), crate::field::wifi::LatticeAxes::default());
    let (mut inside, mut outside) = (0, 0);
    for round in 0..40 {
        let centre = Vec2::new(
            rng.random_range(b.min.x - 5.0..b.max.x + 5.0),
            rng.random_range(b.min.y - 5.0..b.max.y + 5.0),
        );
        let pos: Vec<Vec2> = (0..300)
            .map(|_| centre + Vec2::new(rng.random_range(-9.0..9.0), rng.random_range(-9.0..9.0)))
            .collect();
        let points = if round % 4 == 3 { pos } else { Cells::of(&pos, 2.0).centres };
        lattice.of(&points);
        for f in maps.wifi.fields().iter().step_by(3) {
            let mut got = Vec::new();
            f.predict_lattice(&lattice.xs, &lattice.ys, &lattice.at, &mut axes, |p| got.push(p));
            assert_eq!(got.len(), points.len());
            for (g, p) in got.iter().zip(&points) {
                let w = f.predict(*p);
                assert_eq!(
                    [g.mean_dbm, g.var_db2, g.p_detect].map(f64::to_bits),
                    [w.mean_dbm, w.var_db2, w.p_detect].map(f64::to_bits),
                    "{p:?}"
                );
                if f.grid.spec.contains(*p) { inside += 1 } else { outside += 1 }
            }
        }
    }
    assert!(inside > 1000 && outside > 1000, "{inside} inside, {outside} outside");
}

/// The clearance is a lower bound of the distance to the nearest wall everywhere, and at a
/// cell's centre the distance itself (capped, less the millimetre of rounding room): the
/// walk over the walls' surroundings misses no wall that a nearest-wall query would find.
#[test]
fn clearance_is_the_capped_distance_to_the_nearest_wall() {
    use rand::SeedableRng;
    let maps = maps(1);
    let (c, plan) = (&maps.clearance, &maps.plan);
    let b = plan.bounds();
    let mut rng = FilterRng::seed_from_u64(11);
    let mut capped = 0;
    for _ in 0..20_000 {
        let p = Vec2::new(rng.random_range(b.min.x..b.max.x), rng.random_range(b.min.y..b.max.y));
        let d = plan.distance_to_nearest_wall(p).expect("the office has walls");
        assert!(c.at(p) <= d, "clearance {} above the distance {d} at {p:?}", c.at(p));
        let cell_m = Clearance::CELL_M;
        let (ix, iy) = (((p.x - c.origin.x) / cell_m) as usize, ((p.y - c.origin.y) / cell_m) as usize);
        let centre =
            Vec2::new(c.origin.x + (ix as f64 + 0.5) * cell_m, c.origin.y + (iy as f64 + 0.5) * cell_m);
        let want = plan.distance_to_nearest_wall(centre).expect("walls").min(Clearance::CAP_M) - 1e-3;
        assert!((c.at(centre) - want.max(0.0)).abs() < 1e-5, "{} against {want} at {centre:?}", c.at(centre));
        capped += usize::from(want >= Clearance::CAP_M - 2e-3);
    }
    assert!(capped > 0, "some of the office lies beyond the cap from every wall");
}

/// The maps' inside test (the clearance grid's row-by-row crossings away from the walls) gives
/// the plan's own answer everywhere: on the office and on a turned plan of two outline
/// polygons, one with a hole, whose edges run at every angle, at random points over the
/// bounds and beyond them, at cell centres (where a row's line meets vertices) and just beside
/// the walls.
#[test]
fn inside_test_agrees_with_the_plans() {
    use crate::geometry::Polygon;
    use rand::SeedableRng;
    let turn = |pts: &[(f64, f64)]| -> Vec<Vec2> {
        let (s, c) = libm::sincos(0.3);
        pts.iter().map(|&(x, y)| Vec2::new(c * x - s * y + 5.0, s * x + c * y + 2.0)).collect()
    };
    let ring = |c: (f64, f64), r: f64, n: usize| -> Vec<(f64, f64)> {
        (0..n)
            .map(|k| {
                let a = k as f64 * core::f64::consts::TAU / n as f64;
                (c.0 + r * libm::cos(a), c.1 + r * libm::sin(a))
            })
            .collect()
    };
    let holed = Polygon {
        exterior: turn(&ring((10.0, 10.0), 9.0, 7)),
        holes: alloc::vec![turn(&ring((10.0, 10.0), 4.0, 5))],
    };
    // A second polygon, not turned, whose bottom edge is the plan's lowest point (the grid's
    // origin, y = 1.25), so that its upper vertices (y = 5.5, 9.5) lie on rows of cell centres
    // (y = 1.5 + 0.5 k), where a row's line runs through a vertex.
    let square = Polygon {
        exterior: [(21.25, 1.25), (30.25, 1.25), (30.25, 9.5), (25.75, 5.5), (21.25, 9.5)]
            .iter()
            .map(|&(x, y)| Vec2::new(x, y))
            .collect(),
        holes: alloc::vec![],
    };
    let two = FloorPlan::new("two".into(), alloc::vec![holed, square], alloc::vec![], alloc::vec![]).unwrap();
    let office = maps(1);
    let turned = PhoneMaps::new(two, crate::field::wifi::WifiMap::new(alloc::vec![]), None, None);
    for m in [&*office, &turned] {
        assert!(!m.clearance.inside.is_empty(), "the grid is built");
        let b = m.plan.bounds();
        let mut rng = FilterRng::seed_from_u64(9);
        let (mut inside, mut fast) = (0, 0);
        let c = &m.clearance;
        let cell = Clearance::CELL_M;
        for k in 0..100_000 {
            let p = match k % 4 {
                // A cell's centre.
                0 => {
                    let (ix, iy) = (rng.random_range(0..c.nx), rng.random_range(0..c.size.1 as usize));
                    Vec2::new(c.origin.x + (ix as f64 + 0.5) * cell, c.origin.y + (iy as f64 + 0.5) * cell)
                }
                // Beside a wall, within a few centimetres.
                1 => {
                    let w = &m.plan.walls()[rng.random_range(0..m.plan.walls().len())].segment;
                    let t = rng.random::<f64>();
                    let on = w.a + (w.b - w.a) * t;
                    on + Vec2::new(rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05))
                }
                _ => Vec2::new(
                    rng.random_range(b.min.x - 1.0..b.max.x + 1.0),
                    rng.random_range(b.min.y - 1.0..b.max.y + 1.0),
                ),
            };
            let want = m.plan.is_inside(p);
            assert_eq!(m.is_inside(p), want, "{p:?}");
            inside += usize::from(want);
            fast += usize::from(c.inside(p).is_some());
        }
        // Both answers occur, and most points are answered by the grid.
        assert!(inside > 5_000 && inside < 95_000 && fast > 50_000, "inside {inside}, from the grid {fast}");
    }
}

/// The clearance shortcuts and the per-cell wall lists give the plan's own wall test's answer
/// (hard hit; soft walls touched) on random moves in the office — short and long ones,
/// starting anywhere in the bounds, many of them across walls.
#[test]
fn fast_wall_test_agrees_with_the_plans() {
    use rand::SeedableRng;
    let maps = maps(1);
    assert!(!maps.clearance.near_start.is_empty(), "the office's wall lists are built");
    assert!(maps.plan.walls().iter().any(|w| w.kind == crate::geometry::WallKind::Soft));
    let b = maps.plan.bounds();
    let mut rng = FilterRng::seed_from_u64(5);
    let (mut listed, mut hard, mut soft) = (0, 0, 0);
    for k in 0..200_000 {
        let p = Vec2::new(
            rng.random_range(b.min.x - 1.0..b.max.x + 1.0),
            rng.random_range(b.min.y - 1.0..b.max.y + 1.0),
        );
        // Mostly steps up to the lists' reach, half of them near it (where a list missing a
        // wall would show), some longer moves for the fallback.
        let len = match k % 10 {
            0 => rng.random_range(0.0..6.0),
            1..=5 => rng.random_range(0.8 * Clearance::NEAR_M..Clearance::NEAR_M),
            _ => rng.random_range(0.0..Clearance::NEAR_M),
        };
        let a = rng.random_range(0.0..core::f64::consts::TAU);
        let q = p + Vec2::new(len * libm::cos(a), len * libm::sin(a));
        let want = maps.plan.check_move(p, q);
        let got = maps.check_move(p, q);
        assert_eq!(got.0, want.0, "hard wall: {p:?} → {q:?}");
        if !want.0 {
            assert_eq!(got.1, want.1, "soft walls: {p:?} → {q:?}");
            soft += usize::from(want.1 > 0);
        }
        hard += usize::from(want.0);
        let d2 = (q.x - p.x) * (q.x - p.x) + (q.y - p.y) * (q.y - p.y);
        listed += usize::from(maps.clearance.check_move_near(&maps.plan, p, q, d2).is_some());
    }
    // Each cell's list holds every wall within the lists' reach of any of its points.
    let c = &maps.clearance;
    for _ in 0..50_000 {
        let p = Vec2::new(rng.random_range(b.min.x..b.max.x), rng.random_range(b.min.y..b.max.y));
        let cell_m = Clearance::CELL_M;
        let (ix, iy) = (((p.x - c.origin.x) / cell_m) as usize, ((p.y - c.origin.y) / cell_m) as usize);
        if ix >= c.nx || iy >= c.size.1 as usize {
            continue;
        }
        let cell = iy * c.nx + ix;
        let list = &c.near[c.near_start[cell] as usize..c.near_start[cell + 1] as usize];
        for (i, w) in maps.plan.walls().iter().enumerate() {
            if w.segment.distance_to(p) <= Clearance::NEAR_M {
                assert!(list.contains(&(i as u32)), "wall {i} is {} m from {p:?}", w.segment.distance_to(p));
            }
        }
    }
    // The sample exercises every path: hard hits, soft crossings, the lists and the fallback.
    assert!(hard > 5_000 && soft > 1_000 && listed > 100_000, "hard {hard} soft {soft} listed {listed}");
}

/// The chunked log-likelihood of a scan's readings equals the sum of the readings' own, for
/// any number of readings (chunks and a rest), with extreme predictions among them.
#[test]
fn chunked_scan_loglik_matches_the_per_reading_sum() {
    use crate::field::wifi::WifiPrediction;
    use rand::SeedableRng;
    let mut rng = FilterRng::seed_from_u64(9);
    for cfg in [
        PhoneConfig::default(),
        PhoneConfig { wifi_nu: 0.5, wifi_extra_var_db2: 0.0, ..PhoneConfig::default() },
    ] {
        for n in [0, 1, 7, 8, 9, 16, 17, 60, 200] {
            let reads: Vec<(WifiPrediction, f64)> = (0..n)
                .map(|i| {
                    let pr = WifiPrediction {
                        mean_dbm: rng.random_range(-100.0..-30.0),
                        // Now and then a nearly exact or a hopeless map value.
                        var_db2: match i % 13 {
                            0 => 1e-12,
                            1 => 1e12,
                            // Beyond the products' range without the extra variance.
                            2 => 1e-40,
                            _ => rng.random_range(1.0..150.0),
                        },
                        p_detect: rng.random_range(0.0..1.0),
                    };
                    (pr, rng.random_range(-110.0..-20.0))
                })
                .collect();
            let want: f64 = reads.iter().map(|(pr, z)| reading_loglik(*pr, *z, &cfg)).sum();
            let got = readings_loglik(reads.iter().copied(), &cfg);
            assert!((got - want).abs() <= 1e-9 * want.abs().max(1.0), "n {n}: {got} against {want}");
        }
    }
}

#[test]
fn floor_key_is_the_floor_saturating() {
    for x in [0.0, -0.0, 0.5, -0.5, 1.0, -1.0, 2.999_999, -2.000_001, 1e15 + 0.5, -1e15 - 0.5, 9e18, -9e18] {
        assert_eq!(floor_key(x), crate::math::floor(x) as i64, "{x}");
    }
    assert_eq!(floor_key(1e300), i64::MAX);
    assert_eq!(floor_key(-1e300), i64::MIN);
    assert_eq!(floor_key(f64::NAN), 0);
}

/// Absurd particle positions (corrupt input) give cells, not a panic: saturated keys take the
/// sparse index.
#[test]
fn cells_of_absurd_positions_do_not_panic() {
    for x in [1e300, -1e300, f64::NAN, 9.2e18] {
        let pos = [Vec2::new(x, x), Vec2::new(x, 3.0), Vec2::new(1.0, 1.0)];
        let c = Cells::of(&pos, 2.0);
        assert_eq!(c.node.len(), 3);
        let single = Cells::of(&pos[..1], 2.0);
        assert!((single.node[0] as usize) < single.centres.len());
    }
}

/// A scan's per-node values reach each particle as its cell centre's value; the dense index
/// and the sparse one (a cloud too wide for the dense box) give every particle the same value.
#[test]
fn cells_spread_node_values_to_particles() {
    let f = |p: Vec2| 3.0 + 0.25 * p.x - 0.5 * p.y;
    // Quasi-random points (golden-ratio sequences) over 30 m x 30 m.
    let frac = |x: f64| x - x.floor();
    let near: Vec<Vec2> = (0..500)
        .map(|i| {
            Vec2::new(20.0 + 30.0 * frac(i as f64 * 0.618_034), -10.0 + 30.0 * frac(i as f64 * 0.754_878))
        })
        .collect();
    // The same points with one far outlier: the bounding box is too big for the dense index.
    let mut wide = near.clone();
    wide.push(Vec2::new(4.0e6, 4.0e6));
    for pos in [&near, &wide] {
        let cells = Cells::of(pos, 2.0);
        let per_node: Vec<f64> = cells.centres.iter().map(|&c| f(c)).collect();
        let mut ll = alloc::vec![1.0; pos.len()];
        cells.spread(&per_node, &mut ll);
        for (p, l) in pos.iter().zip(&ll).take(near.len()) {
            let want = f(Vec2::new((p.x / 2.0).floor() * 2.0 + 1.0, (p.y / 2.0).floor() * 2.0 + 1.0));
            assert!((l - 1.0 - want).abs() < 1e-9, "{p:?} {l} vs {}", want + 1.0);
        }
    }
}

/// The usual cloud's index (`Cells::of_centres`: 32-bit keys, one pass) gives the nodes, in
/// the same order, and the centres of the general index (`Cells::of_any`), on clouds around
/// the origin, far from it, on cell boundaries, and with negative coordinates; a cloud out of
/// its range is left to the general index.
#[test]
fn cells_of_the_usual_cloud_match_the_general_index() {
    let frac = |x: f64| x - x.floor();
    for (cx, cy, spread) in [(0.0, 0.0, 30.0), (-1.0e6, 3.0e5, 80.0), (5.0, -7.0, 0.0), (-1.0e3, -2.0, 400.0)]
    {
        for cell in [2.0, 1.0, 0.7] {
            let mut pos: Vec<Vec2> = (0..700)
                .map(|i| {
                    let (u, v) = (frac(i as f64 * 0.618_034), frac(i as f64 * 0.754_878));
                    Vec2::new(cx + spread * (u - 0.5), cy + spread * (v - 0.5))
                })
                .collect();
            // Points exactly on cell boundaries.
            pos.extend([
                Vec2::new(cx.floor(), cy.floor()),
                Vec2::new(cx.floor() - cell, cy.floor() + 2.0 * cell),
            ]);
            let general = Cells::of_any(&pos, cell);
            match Cells::of_centres(&pos, cell) {
                Some(fast) => {
                    assert_eq!(fast.node, general.node, "{cx} {cy} {spread} {cell}");
                    assert_eq!(fast.centres, general.centres);
                }
                // Only a box too large for the dense index.
                None => assert!(spread / cell > 200.0, "{cx} {cy} {spread} {cell}"),
            }
        }
    }
    let far = [Vec2::new(1.0, 1.0), Vec2::new(3.0e9, 0.0)];
    assert!(Cells::of_centres(&far, 2.0).is_none());
    assert!(Cells::of_centres(&[Vec2::new(f64::NAN, 0.0)], 2.0).is_none());
    assert!(Cells::of_centres(&[], 2.0).is_none());
}

/// The scan weight's correlation: measured on the office's simulated survey (whose readings
/// share no offset, so it is small), a configured value overrides it, and maps without one
/// fall back to the constant.
#[test]
fn scan_correlation_comes_from_the_maps_unless_configured() {
    let measured = maps(1);
    let rho = measured.scan_correlation.expect("a six-minute survey has enough scans");
    assert!((0.0..0.1).contains(&rho), "office survey: rho {rho}");
    assert_eq!(localizer(&measured, PhoneConfig::default()).scan_correlation(), rho);
    let set = PhoneConfig { wifi_correlation: Some(0.3), ..PhoneConfig::default() };
    assert_eq!(localizer(&measured, set).scan_correlation(), 0.3);
    let bare = Arc::new(PhoneMaps::clone(&measured).with_scan_correlation(None));
    assert_eq!(localizer(&bare, PhoneConfig::default()).scan_correlation(), DEFAULT_WIFI_CORRELATION);
    // Out-of-range values are not taken.
    let bad = PhoneMaps::clone(&measured).with_scan_correlation(Some(f64::NAN));
    assert_eq!(bad.scan_correlation, None);
}

/// Steps gathered two at a time: the first leaves the particles where they are and carries
/// the estimate, the second moves every particle by both; over a long straight walk the
/// cloud spreads as much as with one update per step (the noises are scaled to the count:
/// measured within 2 %, against sampling errors of about 3 %).
#[test]
fn gathered_steps_move_the_cloud_once_and_the_estimate_every_step() {
    let plan = square_plan(200.0, 0.0);
    let maps = Arc::new(PhoneMaps::new(plan, crate::field::wifi::WifiMap::new(alloc::vec![]), None, None));
    let walk = |steps_per_update: usize, n: i64| {
        let cfg =
            PhoneConfig { steps_per_update, bias_init_rad: 0.0, scale_init: 0.0, ..PhoneConfig::default() };
        let mut loc = localizer(&maps, cfg);
        loc.set_position(0, Vec2::new(20.0, 100.0), 0.5);
        for k in 1..=n {
            loc.apply_step(k * 500_000_000, 0.7, 0.0).unwrap();
        }
        loc
    };
    let mean_x =
        |l: &PhoneLocalizer| l.particles().iter().map(|q| q.p.x).sum::<f64>() / l.particles().len() as f64;
    let start = walk(2, 0);
    let one = walk(2, 1);
    assert_eq!(one.particles(), start.particles(), "one gathered step moves no particle");
    let e = one.estimate().unwrap();
    assert!((e.x_m - 20.7).abs() < 0.2 && (e.y_m - 100.0).abs() < 0.2, "carried estimate {e:?}");
    let two = walk(2, 2);
    assert!((mean_x(&two) - 21.4).abs() < 0.2, "moved by both steps: {}", mean_x(&two));
    assert!((two.estimate().unwrap().x_m - 21.4).abs() < 0.2);
    // The spread across and along a 28 m walk, per step and two steps at a time.
    let spread = |l: &PhoneLocalizer| {
        let n = l.particles().len() as f64;
        let (mx, my) = (mean_x(l), l.particles().iter().map(|q| q.p.y).sum::<f64>() / n);
        let sd = |f: &dyn Fn(&Particle) -> f64, m: f64| {
            libm::sqrt(l.particles().iter().map(|q| (f(q) - m) * (f(q) - m)).sum::<f64>() / n)
        };
        (sd(&|q| q.p.x, mx), sd(&|q| q.p.y, my))
    };
    let (single, paired) = (spread(&walk(1, 40)), spread(&walk(2, 40)));
    for (a, b) in [(single.0, paired.0), (single.1, paired.1)] {
        assert!((b / a - 1.0).abs() < 0.1, "spread per step {single:?}, two at a time {paired:?}");
    }
}

/// A start beside the plan (a tap 2 m outside the office's outline): the cloud starts in the
/// free space nearest to it, not outside, where no move could enter the plan. (Before, 20
/// draws at σ = 0.5 m left every particle outside.)
#[test]
fn a_start_outside_the_plan_starts_the_cloud_inside() {
    let m = maps(3);
    let mut loc = localizer(&m, PhoneConfig::default());
    let start = Vec2::new(20.0, -2.0);
    loc.set_position(0, start, 0.5);
    let inside = loc.particles().iter().filter(|q| m.plan.is_inside(q.p)).count();
    assert_eq!(inside, loc.particles().len());
    let e = loc.estimate().unwrap();
    let d = Vec2::new(e.x_m, e.y_m).distance(start);
    assert!(d < 5.0, "estimate {d:.2} m from the start: {e:?}");
    // A start inside is drawn as before: at σ around it.
    loc.set_position(0, Vec2::new(20.0, 11.5), 0.5);
    let far = loc.particles().iter().filter(|q| q.p.distance(Vec2::new(20.0, 11.5)) > 2.5).count();
    assert_eq!(far, 0);
}

/// The path prior weighs against steps that end in a shop no survey crossed, and (by default)
/// not against the plan's open space, which the maps add to the surveys' cells when they load:
/// a cloud straddling a shop's edge, stepping along it, leaves the shop; with the prior off it
/// stays where it was; weighing the open space instead sends it into the shop.
#[test]
fn path_prior_weighs_against_unsurveyed_shops_not_the_open_space() {
    use crate::field::walkable::WalkableGrid;
    use crate::geometry::{Area, Polygon, WallKind};
    let rect = |x0: f64, y0: f64, x1: f64, y1: f64| Polygon {
        exterior: alloc::vec![Vec2::new(x0, y0), Vec2::new(x1, y0), Vec2::new(x1, y1), Vec2::new(x0, y1)],
        holes: alloc::vec![],
    };
    let shop = Area { name: "shop".into(), kind: WallKind::Soft, polygon: rect(20.0, 0.0, 40.0, 60.0) };
    let plan = FloorPlan::new(
        "hall".into(),
        alloc::vec![rect(0.0, 0.0, 40.0, 60.0)],
        alloc::vec![shop],
        alloc::vec![],
    )
    .unwrap();
    // No survey came near: every cell 0 in the bundle's grid.
    let spec = crate::field::grid::GridSpec::covering(plan.bounds().min, plan.bounds().max, 1.0);
    let grid = WalkableGrid { spec, cells: alloc::vec![0; spec.cells()] };
    let maps =
        Arc::new(PhoneMaps::new(plan, crate::field::wifi::WifiMap::new(alloc::vec![]), None, Some(grid)));
    let walk = maps.walkable.as_ref().unwrap();
    assert_eq!(walk.level(Vec2::new(10.0, 30.0)), WalkableGrid::OPEN);
    assert_eq!(walk.level(Vec2::new(30.0, 30.0)), 0);
    let in_shop = |off_path_penalty: f64, open_space_penalty: f64| {
        let cfg = PhoneConfig { off_path_penalty, open_space_penalty, ..PhoneConfig::default() };
        let mut loc = localizer(&maps, cfg);
        loc.set_position(0, Vec2::new(20.0, 20.0), 3.0);
        for k in 1..=20 {
            loc.apply_step(k * 500_000_000, 0.5, core::f64::consts::FRAC_PI_2).unwrap();
        }
        let ps = loc.particles();
        ps.iter().filter(|q| q.p.x > 20.0).count() as f64 / ps.len() as f64
    };
    let (prior, none, open) = (in_shop(0.3, 1.0), in_shop(1.0, 1.0), in_shop(1.0, 0.3));
    assert!(prior < 0.2, "with the prior, {prior:.2} of the cloud in the shop");
    assert!((0.3..0.7).contains(&none), "without it, {none:.2}");
    assert!(open > 0.8, "weighing the open space instead, {open:.2}");
}

/// A recorded walk whose clock restarts half-way (a reboot) replays like the walk itself: the
/// clock reset is absorbed and counted, the estimates come out on the log's own clock, and the
/// walk is tracked as well as without the reset. Without the clock, sorting the log would put
/// the second half before the first.
#[test]
fn a_replayed_clock_reset_is_absorbed() {
    let m = maps(1);
    let out = simulate(
        &m.plan,
        &SimConfig { seconds: 120.0, seed: 1001, world_seed: Some(1), ..SimConfig::default() },
    )
    .unwrap();
    let wps = crate::event::waypoints_of(&out.events);
    let t0 = out.events[0].t_ns();
    let cut = t0 + 60_000_000_000;
    let back = cut - t0 - 2_000_000_000; // the second half restarts 2 s after the first's start
    let reset: Vec<SensorEvent> = out
        .events
        .iter()
        .filter(|e| !matches!(e, SensorEvent::Waypoint(_) | SensorEvent::TruthPose(_)))
        .map(|e| {
            let mut e = e.clone();
            if e.t_ns() >= cut {
                e.shift_time(-back);
            }
            e
        })
        .collect();
    let cfg = PhoneConfig::default();
    let model = StepModel::DEFAULT;
    let plain = replay::replay(&out.events, wps.first(), &m, &model, cfg, &[]);
    let r = replay::replay(&reset, wps.first(), &m, &model, cfg, &[]);
    assert_eq!((plain.clock_resets, r.clock_resets, r.refused), (0, 1, 0));
    // The second half's estimates are on the restarted clock: shifted back, they are scored
    // against the taps of the walk.
    let after =
        r.estimates.windows(2).position(|w| w[1].t_ns + 1_000_000_000 < w[0].t_ns).map_or(0, |i| i + 1);
    assert!(
        after > 0 && r.estimates[after].t_ns < cut - back + 2_000_000_000,
        "estimates on the log's clock"
    );
    let on_walk_clock: Vec<PositionEstimate> = r
        .estimates
        .iter()
        .enumerate()
        .map(|(i, e)| PositionEstimate { t_ns: if i >= after { e.t_ns + back } else { e.t_ns }, ..*e })
        .collect();
    let mean = |est: &[PositionEstimate]| {
        let (s, _) = score_at_waypoints(&wps[1..], est);
        s.iter().map(|p| p.error_m).sum::<f64>() / s.len().max(1) as f64
    };
    let (a, b) = (mean(&plain.estimates), mean(&on_walk_clock));
    assert!(b < a + 1.0 && b < 2.5, "with the reset {b:.2} m, without {a:.2} m");
}
