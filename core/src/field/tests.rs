//! GP tests: scikit-learn golden numbers (fixtures/gp/sklearn-golden.json, made by
//! scripts/gp_golden.py), gradients against finite differences, binning against the unbinned GP.

use super::binning::bin_observations;
use super::gp::*;
use alloc::vec::Vec;

const GOLDEN: &str = include_str!("../../../fixtures/gp/sklearn-golden.json");

/// The golden data set, built by the same formula as scripts/gp_golden.py.
fn dataset(n: usize) -> (Vec<[f64; 2]>, Vec<f64>) {
    (0..n)
        .map(|i| {
            let x = ((i * 37) % 101) as f64 / 101.0 * 20.0;
            let y = ((i * 61) % 103) as f64 / 103.0 * 15.0;
            let noise = (((i * 7919) % 1000) as f64 / 1000.0 - 0.5) * 3.0;
            ([x, y], -60.0 + 8.0 * libm::sin(x / 4.0) + 5.0 * libm::cos(y / 3.0) + noise)
        })
        .unzip()
}

fn hyper(v: &serde_json::Value) -> SeHyper {
    SeHyper {
        signal_var: v["signal_var"].as_f64().unwrap(),
        length_scale_m: v["length_scale_m"].as_f64().unwrap(),
        noise_var: v["noise_var"].as_f64().unwrap(),
    }
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-12)
}

fn cases() -> Vec<serde_json::Value> {
    let golden: serde_json::Value = serde_json::from_str(GOLDEN).unwrap();
    golden["cases"].as_array().unwrap().clone()
}

#[test]
fn golden_data_matches_the_generator() {
    for case in cases() {
        let n = case["n"].as_u64().unwrap() as usize;
        let (x, y) = dataset(n);
        let gx: Vec<Vec<f64>> = case["x"].as_array().unwrap().iter().map(floats).collect();
        for (a, b) in x.iter().zip(&gx) {
            assert!((a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12);
        }
        for (a, b) in y.iter().zip(floats(&case["y"])) {
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
    }
}

#[test]
fn lml_gradient_and_predictions_match_sklearn_at_fixed_hyper_parameters() {
    for case in cases() {
        let (x, y) = dataset(case["n"].as_u64().unwrap() as usize);
        let data = GpData::from_points(&x, &y);
        let h = hyper(&case["fixed"]);
        let mean = MeanMode::Fixed(case["mean"].as_f64().unwrap());
        let l = log_marginal_likelihood(&data, h, mean).unwrap();
        let name = case["name"].as_str().unwrap();
        assert!(rel(l.value, case["fixed_lml"].as_f64().unwrap()) < 1e-9, "{name}: lml {}", l.value);
        for (g, e) in l.grad_log.iter().zip(floats(&case["fixed_lml_grad_log"])) {
            assert!((g - e).abs() < 1e-7 * (1.0 + e.abs()), "{name}: grad {g} vs {e}");
        }
        let gp = ExactGp::new(&data, h, mean).unwrap();
        let q: Vec<[f64; 2]> =
            case["queries"].as_array().unwrap().iter().map(|p| floats(p).try_into().unwrap()).collect();
        let pred = gp.predict_many(&q);
        for ((m, v), (em, es)) in
            pred.iter().zip(floats(&case["fixed_pred_mean"]).into_iter().zip(floats(&case["fixed_pred_std"])))
        {
            assert!(rel(*m, em) < 1e-6, "{name}: mean {m} vs {em}");
            let s = libm::sqrt(v + h.noise_var);
            assert!(rel(s, es) < 1e-6, "{name}: std {s} vs {es}");
        }
    }
}

/// Optimised hyper-parameters: scikit-learn (L-BFGS-B, 9 starts) and our BFGS find the same
/// optimum. Tolerance: LML within 1e-6 relative, hyper-parameters within 1e-3 relative,
/// predictions within 1e-4 relative (both optimisers stop at a gradient tolerance, not at the
/// exact optimum).
#[test]
fn optimised_hyper_parameters_match_sklearn() {
    for case in cases() {
        let (x, y) = dataset(case["n"].as_u64().unwrap() as usize);
        let data = GpData::from_points(&x, &y);
        let mean = MeanMode::Fixed(case["mean"].as_f64().unwrap());
        let opts = FitOptions {
            bounds: GpBounds::SKLEARN,
            starts: alloc::vec![
                hyper(&case["fixed"]),
                SeHyper { signal_var: 1.0, length_scale_m: 1.0, noise_var: 1.0 }
            ],
            max_iterations: 200,
        };
        let fit = fit_hyper(&data, mean, &opts).unwrap();
        let name = case["name"].as_str().unwrap();
        let e = hyper(&case["opt"]);
        assert!(rel(fit.lml, case["opt_lml"].as_f64().unwrap()) < 1e-6, "{name}: {fit:?}");
        assert!(rel(fit.hyper.signal_var, e.signal_var) < 1e-3, "{name}: {fit:?} vs {e:?}");
        assert!(rel(fit.hyper.length_scale_m, e.length_scale_m) < 1e-3, "{name}: {fit:?} vs {e:?}");
        assert!(rel(fit.hyper.noise_var, e.noise_var) < 1e-3, "{name}: {fit:?} vs {e:?}");
        let gp = ExactGp::new(&data, fit.hyper, mean).unwrap();
        let q: Vec<[f64; 2]> =
            case["queries"].as_array().unwrap().iter().map(|p| floats(p).try_into().unwrap()).collect();
        for ((m, v), (em, es)) in gp
            .predict_many(&q)
            .iter()
            .zip(floats(&case["opt_pred_mean"]).into_iter().zip(floats(&case["opt_pred_std"])))
        {
            assert!(rel(*m, em) < 1e-4, "{name}: mean {m} vs {em}");
            assert!(rel(libm::sqrt(v + fit.hyper.noise_var), es) < 1e-4, "{name}: std");
        }
    }
}

#[test]
fn binned_gradient_matches_finite_differences() {
    let (x, y) = dataset(120);
    let items: Vec<([f64; 2], f64)> = x.iter().copied().zip(y.iter().copied()).collect();
    let data = bin_observations(items, 2.0);
    assert!(data.len() < 120 && data.within_ss > 0.0);
    let h = SeHyper { signal_var: 20.0, length_scale_m: 3.0, noise_var: 1.5 };
    for mean in [MeanMode::Fixed(-60.0), MeanMode::Estimated] {
        let l = log_marginal_likelihood(&data, h, mean).unwrap();
        let t = [libm::log(h.signal_var), libm::log(h.length_scale_m), libm::log(h.noise_var)];
        for k in 0..3 {
            let eps = 1e-5;
            let at = |d: f64| {
                let mut u = t;
                u[k] += d;
                let hh = SeHyper {
                    signal_var: libm::exp(u[0]),
                    length_scale_m: libm::exp(u[1]),
                    noise_var: libm::exp(u[2]),
                };
                log_marginal_likelihood(&data, hh, mean).unwrap().value
            };
            let fd = (at(eps) - at(-eps)) / (2.0 * eps);
            assert!(
                (fd - l.grad_log[k]).abs() < 1e-5 * (1.0 + fd.abs()),
                "{mean:?} θ{k}: {fd} vs {}",
                l.grad_log[k]
            );
        }
    }
}

#[test]
fn estimated_mean_maximises_the_likelihood() {
    let (x, y) = dataset(40);
    let data = GpData::from_points(&x, &y);
    let h = SeHyper { signal_var: 30.0, length_scale_m: 4.0, noise_var: 2.0 };
    let est = log_marginal_likelihood(&data, h, MeanMode::Estimated).unwrap();
    for d in [-0.5, 0.5] {
        let other = log_marginal_likelihood(&data, h, MeanMode::Fixed(est.mean + d)).unwrap();
        assert!(other.value < est.value);
    }
}

/// Binning is exact when the points of a bin share one position: the binned and the unbinned
/// data give the same likelihood and the same predictions.
#[test]
fn binning_coincident_points_is_exact() {
    let (x, y) = dataset(30);
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for (i, (p, v)) in x.iter().zip(&y).enumerate() {
        for k in 0..3 {
            xs.push(*p);
            ys.push(v + (k as f64 - 1.0) * (0.3 + 0.01 * i as f64));
        }
    }
    let raw = GpData::from_points(&xs, &ys);
    let binned = bin_observations(xs.iter().copied().zip(ys.iter().copied()), 0.01);
    assert_eq!(binned.len(), 30);
    let h = SeHyper { signal_var: 30.0, length_scale_m: 4.0, noise_var: 0.5 };
    let a = log_marginal_likelihood(&raw, h, MeanMode::Estimated);
    let b = log_marginal_likelihood(&binned, h, MeanMode::Estimated).unwrap();
    // The raw matrix has identical rows up to noise: fine for the GP, jitter not needed.
    let a = a.unwrap();
    assert!(rel(a.value, b.value) < 1e-9, "{} vs {}", a.value, b.value);
    for k in 0..3 {
        assert!((a.grad_log[k] - b.grad_log[k]).abs() < 1e-6 * (1.0 + a.grad_log[k].abs()));
    }
    let ga = ExactGp::new(&raw, h, MeanMode::Estimated).unwrap();
    let gb = ExactGp::new(&binned, h, MeanMode::Estimated).unwrap();
    for q in [[1.0, 2.0], [10.0, 10.0], [30.0, 0.0]] {
        let (pa, pb) = (ga.predict(q), gb.predict(q));
        assert!((pa.0 - pb.0).abs() < 1e-8 && (pa.1 - pb.1).abs() < 1e-8, "{pa:?} {pb:?}");
    }
}

#[test]
fn grid_prediction_equals_pointwise_prediction() {
    let (x, y) = dataset(50);
    let gp = ExactGp::new(
        &GpData::from_points(&x, &y),
        SeHyper { signal_var: 30.0, length_scale_m: 4.0, noise_var: 2.0 },
        MeanMode::Estimated,
    )
    .unwrap();
    let (nx, ny) = (23, 17);
    let grid = gp.predict_grid([-1.0, -2.0], 1.1, nx, ny);
    assert_eq!(grid.len(), nx * ny);
    for c in [0, 5, nx + 3, nx * ny - 1, 200] {
        let p = [-1.0 + (c % nx) as f64 * 1.1 + 0.55, -2.0 + (c / nx) as f64 * 1.1 + 0.55];
        let (m, v) = gp.predict(p);
        assert!((m - grid[c].0).abs() < 1e-9 && (v - grid[c].1).abs() < 1e-9);
    }
}

#[test]
fn bad_inputs_are_errors() {
    assert_eq!(
        log_marginal_likelihood(
            &GpData::default(),
            SeHyper { signal_var: 1.0, length_scale_m: 1.0, noise_var: 1.0 },
            MeanMode::Estimated
        ),
        Err(super::FieldError::NoData)
    );
    let d = GpData::from_points(&[[0.0, f64::NAN]], &[1.0]);
    assert!(
        ExactGp::new(
            &d,
            SeHyper { signal_var: 1.0, length_scale_m: 1.0, noise_var: 1.0 },
            MeanMode::Estimated
        )
        .is_err()
    );
    let d = GpData::from_points(&[[0.0, 0.0]], &[1.0]);
    assert!(
        ExactGp::new(
            &d,
            SeHyper { signal_var: -1.0, length_scale_m: 1.0, noise_var: 1.0 },
            MeanMode::Estimated
        )
        .is_err()
    );
    // A singular kernel (duplicate points, no noise) is rescued by jitter.
    let d = GpData::from_points(&[[0.0, 0.0], [0.0, 0.0]], &[1.0, 1.0]);
    assert!(
        ExactGp::new(
            &d,
            SeHyper { signal_var: 1.0, length_scale_m: 1.0, noise_var: 1e-300 },
            MeanMode::Estimated
        )
        .is_ok()
    );
}

#[test]
fn mean_grid_equals_full_grid_means() {
    let (x, y) = dataset(40);
    let gp = ExactGp::new(
        &GpData::from_points(&x, &y),
        SeHyper { signal_var: 30.0, length_scale_m: 4.0, noise_var: 2.0 },
        MeanMode::Estimated,
    )
    .unwrap();
    let full = gp.predict_grid([0.0, 0.0], 1.5, 9, 7);
    let means = gp.predict_mean_grid([0.0, 0.0], 1.5, 9, 7);
    for (a, b) in full.iter().zip(&means) {
        assert!((a.0 - b).abs() < 1e-9);
    }
}

/// The detection-probability map against a known answer: a BSSID heard in every scan west
/// of x = 20 m and in none east of it, scans uniform. With a Gaussian kernel of width h (4 m)
/// the smoothed rate at distance d past the edge is Φ(−d/h): ≈ 1 % at 9 m, ≈ 99 % 14 m before
/// it (the Beta prior's pull is one pseudo-scan against dozens); in between it falls.
#[test]
fn detection_probability_recovers_a_known_edge() {
    use super::wifi::{ScanRecord, WifiMapConfig, WifiSurvey, build_field};
    use crate::event::MacAddress;
    use crate::geometry::{Aabb, Vec2};
    let b = MacAddress(0x0200_0000_0001);
    let mut survey = WifiSurvey::default();
    for i in 0..80 {
        for j in 0..4 {
            let p = [0.5 * i as f64, 2.0 + 2.0 * j as f64];
            let heard = p[0] < 20.0;
            survey.scans.push(ScanRecord {
                p,
                detected: if heard { alloc::vec![b] } else { alloc::vec![] },
                readings: alloc::vec![],
            });
            if heard {
                survey.observations.entry(b).or_default().push((p, -60.0 - 0.5 * p[0]));
            }
        }
    }
    let floor = Aabb { min: Vec2::new(0.0, 0.0), max: Vec2::new(40.0, 10.0) };
    let f = build_field(&survey, b, &floor, &WifiMapConfig::default()).unwrap();
    let at = |x: f64| f.predict(Vec2::new(x, 5.0)).p_detect;
    assert!(at(6.0) > 0.95, "west {}", at(6.0));
    assert!(at(29.0) < 0.05, "east {}", at(29.0));
    assert!(at(14.0) > at(20.0) && at(20.0) > at(26.0));
    // The RSSI mean follows the linear trend where the BSSID is heard.
    assert!((f.predict(Vec2::new(10.0, 5.0)).mean_dbm - (-65.0)).abs() < 1.5);
}

/// A field's grids start on a multiple of the mean's 2 m cell, whatever the floor's corner and
/// the observations, so the 2 m Wi-Fi lattice's points ((k + ½)·2 m) are cell centres; there the
/// one-cell look-up gives the four-cell interpolation's prediction bit for bit.
#[test]
fn wifi_grids_are_aligned_with_the_lattice() {
    use super::wifi::{ScanRecord, WifiMapConfig, WifiSurvey, build_field};
    use crate::event::MacAddress;
    use crate::geometry::{Aabb, Vec2};
    let b = MacAddress(0x0200_0000_0002);
    let mut survey = WifiSurvey::default();
    for i in 0..60 {
        let p = [3.37 + 0.45 * i as f64, -4.91 + 0.2 * i as f64];
        survey.scans.push(ScanRecord { p, detected: alloc::vec![b], readings: alloc::vec![] });
        survey.observations.entry(b).or_default().push((p, -55.0 - 0.4 * p[0] + 0.3 * p[1]));
    }
    let floor = Aabb { min: Vec2::new(-7.3, -11.9), max: Vec2::new(41.0, 17.0) };
    let f = build_field(&survey, b, &floor, &WifiMapConfig::default()).unwrap();
    let spec = f.grid.spec;
    for o in spec.origin {
        assert_eq!(o.rem_euclid(2.0), 0.0, "origin {:?}", spec.origin);
    }
    let mut centres = 0;
    for kx in -5..25 {
        for ky in -8..12 {
            let p = Vec2::new((kx as f64 + 0.5) * 2.0, (ky as f64 + 0.5) * 2.0);
            let (Some(a), Some(c)) = (spec.axis_inside(p.x, 0), spec.axis_inside(p.y, 1)) else { continue };
            assert_eq!((a.2, c.2), (0.0, 0.0), "{p:?} is no cell centre");
            let (idx, w) = spec.weights_of(a, c);
            let (got, want) = (f.predict(p), f.predict_with(idx, w));
            assert_eq!(
                [got.mean_dbm, got.var_db2, got.p_detect].map(f64::to_bits),
                [want.mean_dbm, want.var_db2, want.p_detect].map(f64::to_bits),
                "{p:?}"
            );
            centres += 1;
        }
    }
    assert!(centres > 100, "{centres} centres on the grid");
}

/// The path-loss mean carries the signal's fall-off into the space between survey paths: an
/// access point midway between two corridors 20 m apart, readings only on the corridors. 3 m
/// from it the true level is 12 dB above anything the corridors heard; the field with the
/// path-loss mean finds it within 3 dB, the constant-mean field stays near the corridors' level.
#[test]
fn the_path_loss_mean_predicts_between_the_paths() {
    use super::pathloss::PathLoss;
    use super::wifi::{ScanRecord, WifiMapConfig, WifiSurvey, build_field};
    use crate::event::MacAddress;
    use crate::geometry::{Aabb, Vec2};
    let b = MacAddress(0x0200_0000_0002);
    let truth = PathLoss { ap: [20.0, 10.0], p1m_dbm: -35.0, exponent: 2.6 };
    let mut survey = WifiSurvey::default();
    for i in 0..81 {
        for (j, y) in [0.0, 20.0].into_iter().enumerate() {
            let p = [0.5 * i as f64, y];
            survey.scans.push(ScanRecord { p, detected: alloc::vec![b], readings: alloc::vec![] });
            let ripple = if (i + j) % 3 == 0 { 1.0 } else { -0.5 };
            survey.observations.entry(b).or_default().push((p, truth.at(p) + ripple));
        }
    }
    let floor = Aabb { min: Vec2::new(0.0, 0.0), max: Vec2::new(40.0, 20.0) };
    let without = WifiMapConfig::default();
    assert!(without.path_loss_exponent.is_none(), "the default builds with a constant mean");
    let with = WifiMapConfig { path_loss_exponent: Some((2.0, 3.5)), ..without.clone() };
    let q = Vec2::new(20.0, 13.0);
    let want = truth.at([q.x, q.y]);
    let err = |cfg: &WifiMapConfig| {
        (build_field(&survey, b, &floor, cfg).unwrap().predict(q).mean_dbm - want).abs()
    };
    let (e_with, e_without) = (err(&with), err(&without));
    assert!(e_with < 3.0, "with the path-loss mean: {e_with} dB off");
    assert!(e_without > 8.0, "constant mean: {e_without} dB off");
}

/// Survey positions against the simulator's truth: odometry anchored at both taps, and the
/// linear fallback, which must be worse where the walk turns between taps (measured 0.76 m
/// vs 2.30 m on this walk).
#[test]
fn survey_positions_follow_the_true_path() {
    use super::survey::{Positioning, position_survey};
    use crate::event::SensorEvent;
    use crate::sim::office::office_plan;
    use crate::sim::{SimConfig, simulate};
    let out =
        simulate(&office_plan(), &SimConfig { seconds: 240.0, seed: 4, ..SimConfig::default() }).unwrap();
    let err = |mode| {
        let track = position_survey(&out.events, mode).unwrap();
        let e: Vec<f64> = out
            .events
            .iter()
            .filter_map(|e| if let SensorEvent::TruthPose(p) = e { Some(*p) } else { None })
            .step_by(25)
            .filter_map(|p| {
                track.position_at(p.t_ns).map(|q| q.distance(crate::geometry::Vec2::new(p.x_m, p.y_m)))
            })
            .collect();
        (e.iter().sum::<f64>() / e.len() as f64, track.legs_odometry, track.legs_linear)
    };
    let (odo, used, fell_back) = err(Positioning::Odometry);
    let (lin, _, _) = err(Positioning::Linear);
    println!("odometry-anchored {odo:.2} m ({used} legs, {fell_back} linear), linear {lin:.2} m");
    assert!(used > fell_back);
    assert!(odo < 1.2 && odo < lin, "odometry {odo:.2} m vs linear {lin:.2} m");
}

/// A plan turned against the compass's north (taps turned by 0.5, 1.2 and 2.8 rad about the
/// origin, the phone's sensors unchanged): each leg's odometry is bent onto the turned taps by
/// the same similarity turned with them, so the track and its world-frame magnetometer readings
/// are the unturned ones turned, and as many legs use the odometry; with linear legs only, the
/// readings turn too. (Before the legs' directions were checked against the walk's own median
/// rotation, the test against 0 made 14 of the 17 legs linear at 1.2 rad.)
#[test]
fn survey_positions_turn_with_a_turned_plan() {
    use super::survey::{Positioning, position_survey};
    use crate::event::SensorEvent;
    use crate::geometry::Vec2;
    use crate::sim::office::office_plan;
    use crate::sim::{SimConfig, simulate};
    let out =
        simulate(&office_plan(), &SimConfig { seconds: 240.0, seed: 4, ..SimConfig::default() }).unwrap();
    let flat = position_survey(&out.events, Positioning::Odometry).unwrap();
    assert!(flat.legs_odometry > flat.legs_linear);
    for angle in [0.5f64, 1.2, 2.8] {
        let (sn, cs) = (libm::sin(angle), libm::cos(angle));
        let turn = |x: f64, y: f64| (cs * x - sn * y, sn * x + cs * y);
        let events: alloc::vec::Vec<SensorEvent> = out
            .events
            .iter()
            .map(|e| match e {
                SensorEvent::Waypoint(w) => {
                    let (x_m, y_m) = turn(w.x_m, w.y_m);
                    SensorEvent::Waypoint(crate::event::Waypoint { x_m, y_m, ..*w })
                }
                e => e.clone(),
            })
            .collect();
        // With linear legs only, the readings are turned by the walk's offset (they were
        // left unturned: referred to the compass's north, not the plan's).
        let (a, b) = (
            position_survey(&out.events, Positioning::Linear).unwrap(),
            position_survey(&events, Positioning::Linear).unwrap(),
        );
        assert_eq!((b.legs_odometry, a.mag.len()), (0, b.mag.len()));
        for (a, b) in a.mag.iter().zip(&b.mag) {
            let (x, y) = turn(a.field_ut[0], a.field_ut[1]);
            assert!(
                (b.field_ut[0] - x).abs() < 1e-6 && (b.field_ut[1] - y).abs() < 1e-6,
                "{angle}: {a:?} {b:?}"
            );
        }
        let turned = position_survey(&events, Positioning::Odometry).unwrap();
        assert_eq!(
            (turned.legs_odometry, turned.legs_linear),
            (flat.legs_odometry, flat.legs_linear),
            "{angle}"
        );
        assert_eq!(turned.points.len(), flat.points.len());
        for (a, b) in flat.points.iter().zip(&turned.points) {
            let (x, y) = turn(a.p.x, a.p.y);
            assert!(a.t_ns == b.t_ns && b.p.distance(Vec2::new(x, y)) < 1e-6, "{angle}: {a:?} {b:?}");
        }
        assert_eq!(turned.mag.len(), flat.mag.len());
        for (a, b) in flat.mag.iter().zip(&turned.mag) {
            let (x, y) = turn(a.field_ut[0], a.field_ut[1]);
            let d = [b.field_ut[0] - x, b.field_ut[1] - y, b.field_ut[2] - a.field_ut[2]];
            assert!(d.iter().all(|v| v.abs() < 1e-6), "{angle}: {a:?} {b:?}");
        }
    }
}

/// A walk too short for its own heading offset (two legs) on a turned plan is checked against
/// the floor's, the median of the other walks' offsets, by `position_surveys`: it positions as
/// it does unturned, where alone (against 0) it falls back to linear legs.
#[test]
fn short_survey_walks_take_the_floors_heading_offset() {
    use super::survey::{Positioning, position_survey, position_survey_with, position_surveys};
    use crate::event::SensorEvent;
    use crate::sim::office::office_plan;
    use crate::sim::{SimConfig, simulate};
    let out =
        simulate(&office_plan(), &SimConfig { seconds: 240.0, seed: 4, ..SimConfig::default() }).unwrap();
    let (sn, cs) = (libm::sin(1.2f64), libm::cos(1.2f64));
    let turned: alloc::vec::Vec<SensorEvent> = out
        .events
        .iter()
        .map(|e| match e {
            SensorEvent::Waypoint(w) => SensorEvent::Waypoint(crate::event::Waypoint {
                x_m: cs * w.x_m - sn * w.y_m,
                y_m: sn * w.x_m + cs * w.y_m,
                ..*w
            }),
            e => e.clone(),
        })
        .collect();
    // The short walk: its first three taps only.
    let short = |events: &[SensorEvent]| -> alloc::vec::Vec<SensorEvent> {
        let third = events
            .iter()
            .filter_map(|e| if let SensorEvent::Waypoint(w) = e { Some(w.t_ns) } else { None })
            .nth(2)
            .unwrap();
        events.iter().filter(|e| !matches!(e, SensorEvent::Waypoint(w) if w.t_ns > third)).cloned().collect()
    };
    let (flat_short, turned_short) = (short(&out.events), short(&turned));
    let flat = position_survey(&flat_short, Positioning::Odometry).unwrap();
    assert_eq!((flat.legs_odometry, flat.legs_linear, flat.heading_reference_rad), (2, 0, None));
    let alone = position_survey(&turned_short, Positioning::Odometry).unwrap();
    assert_eq!(alone.legs_odometry, 0, "against 0, a plan turned by 1.2 rad");
    let walks = [turned.as_slice(), turned_short.as_slice()];
    let tracks = position_surveys(walks.len(), |idx, fallback| {
        idx.iter().map(|&i| position_survey_with(walks[i], Positioning::Odometry, fallback)).collect()
    });
    let own = tracks[0].as_ref().unwrap().heading_reference_rad.unwrap();
    assert!((own - 1.2).abs() < 0.3, "the long walk's offset {own}");
    let t = tracks[1].as_ref().unwrap();
    assert_eq!((t.legs_odometry, t.legs_linear, t.heading_reference_rad), (2, 0, None));
}

/// The scan correlation against known answers: scans whose readings share a per-scan offset of
/// variance σc² on top of independent noise of variance σe² have residuals correlated by
/// σc²/(σc² + σe²) (here 0 and 0.5), measured in sample against the map fitted to them.
#[test]
fn scan_correlation_recovers_a_shared_offset() {
    use super::wifi::{ScanRecord, WifiMapConfig, WifiSurvey, build_map, scan_correlation};
    use crate::event::MacAddress;
    use crate::filter::particle::{FilterRng, normal};
    use crate::geometry::{Aabb, Vec2};
    use rand::SeedableRng;
    let aps: Vec<(MacAddress, [f64; 2])> = (0..8)
        .map(|k| (MacAddress(0x0200_0000_0100 + k), [5.0 * k as f64, if k % 2 == 0 { 0.0 } else { 20.0 }]))
        .collect();
    let measure = |shared_db: f64, own_db: f64, seed: u64| {
        let mut rng = FilterRng::seed_from_u64(seed);
        let mut survey = WifiSurvey::default();
        for i in 0..300 {
            let p = [(i as f64 * 0.37) % 40.0, (i as f64 * 0.61) % 20.0];
            let offset = shared_db * normal(&mut rng);
            let mut scan = ScanRecord { p, detected: alloc::vec![], readings: alloc::vec![] };
            for &(b, a) in &aps {
                let d = libm::sqrt((p[0] - a[0]).powi(2) + (p[1] - a[1]).powi(2)).max(1.0);
                let z = -40.0 - 20.0 * libm::log10(d) + offset + own_db * normal(&mut rng);
                scan.detected.push(b);
                scan.readings.push((b, p, z));
                survey.observations.entry(b).or_default().push((p, z));
            }
            scan.detected.sort();
            survey.scans.push(scan);
        }
        let floor = Aabb { min: Vec2::new(0.0, 0.0), max: Vec2::new(40.0, 20.0) };
        let (map, failed) = build_map(&survey, &floor, &WifiMapConfig::default());
        assert_eq!((map.fields().len(), failed), (aps.len(), 0));
        scan_correlation(&map, &survey, 4.0).expect("300 scans of 8 readings")
    };
    for seed in [1, 2] {
        let independent = measure(0.0, 4.0, seed);
        assert!(independent < 0.08, "independent readings: rho {independent}");
        let shared = measure(2.83, 2.83, seed);
        assert!((0.35..0.65).contains(&shared), "half the variance shared: rho {shared}");
    }
    // Too few scans: no estimate.
    let mut few = WifiSurvey::default();
    few.scans.push(ScanRecord { p: [1.0, 1.0], detected: alloc::vec![], readings: alloc::vec![] });
    assert_eq!(scan_correlation(&super::wifi::WifiMap::new(alloc::vec![]), &few, 4.0), None);
}

#[test]
fn bssid_index_finds_each_field_and_nothing_else() {
    use super::wifi::{ScanRecord, WifiMap, WifiMapConfig, WifiSurvey, build_field};
    use crate::event::MacAddress;
    use crate::geometry::{Aabb, Vec2};
    let b = MacAddress(0x0200_0000_0001);
    let mut survey = WifiSurvey::default();
    for i in 0..20 {
        let p = [1.0 * i as f64, 5.0];
        survey.scans.push(ScanRecord { p, detected: alloc::vec![b], readings: alloc::vec![] });
        survey.observations.entry(b).or_default().push((p, -60.0 - 0.5 * p[0]));
    }
    let floor = Aabb { min: Vec2::new(0.0, 0.0), max: Vec2::new(20.0, 10.0) };
    let one = build_field(&survey, b, &floor, &WifiMapConfig::default()).unwrap();
    let with = |id: u64| {
        let mut f = one.clone();
        f.bssid = MacAddress(id);
        f
    };
    // Given out of order and with a duplicate: `new` sorts and keeps one of each.
    let map = WifiMap::new([70u64, 10, 50, 30, 10].iter().map(|&id| with(id)).collect());
    assert_eq!(map.fields().len(), 4);
    for (k, id) in [10u64, 30, 50, 70].iter().enumerate() {
        assert_eq!(map.index_of(MacAddress(*id)), Some(k));
        assert_eq!(map.field(MacAddress(*id)).map(|f| f.bssid), Some(MacAddress(*id)));
    }
    for id in [0u64, 20, 71] {
        assert_eq!(map.index_of(MacAddress(id)), None);
    }
}
