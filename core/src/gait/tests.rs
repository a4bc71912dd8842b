//! Odometry tests against the simulator's exact truth.

use super::*;
use crate::event::TruthPose;
use crate::math::wrap_angle;
use crate::sim::office::office_plan;
use crate::sim::phone::Carry;
use crate::sim::{SimConfig, SimOutput, simulate};
use alloc::vec;

pub(crate) struct OdoReport {
    pub steps_true: usize,
    pub steps_est: usize,
    pub dist_true: f64,
    pub dist_est: f64,
    pub median_heading_err_deg: f64,
    pub p90_heading_err_deg: f64,
}

fn truth_at(poses: &[TruthPose], t: TimeNs) -> &TruthPose {
    let i = poses.partition_point(|p| p.t_ns <= t).saturating_sub(1);
    &poses[i]
}

pub(crate) fn evaluate(out: &SimOutput, gait: GaitConfig, orient: OrientationConfig) -> OdoReport {
    let poses: Vec<TruthPose> = out
        .events
        .iter()
        .filter_map(|e| if let SensorEvent::TruthPose(p) = e { Some(*p) } else { None })
        .collect();
    let mut odo = GaitOdometry::new(gait, orient);
    let mut steps = vec![];
    for e in &out.events {
        if let Some(s) = odo.push(e) {
            steps.push(s);
        }
    }
    let mut errs: Vec<f64> = steps
        .iter()
        .map(|s| {
            let p = truth_at(&poses, s.t_ns);
            wrap_angle(s.heading_world_rad - p.heading_world_rad).abs().to_degrees()
        })
        .collect();
    errs.sort_by(f64::total_cmp);
    let q = |f: f64| if errs.is_empty() { f64::NAN } else { errs[((errs.len() - 1) as f64 * f) as usize] };
    OdoReport {
        steps_true: out.steps_ns.len(),
        steps_est: steps.iter().map(|s| s.steps as usize).sum(),
        dist_true: out.distance_m,
        dist_est: steps.iter().map(|s| s.length_m).sum(),
        median_heading_err_deg: q(0.5),
        p90_heading_err_deg: q(0.9),
    }
}

fn sim(seconds: f64, carry: Carry, imu_hz: f64, seed: u64) -> SimOutput {
    simulate(&office_plan(), &SimConfig { seconds, carry, imu_hz, seed, ..SimConfig::default() }).unwrap()
}

#[test]
#[ignore]
fn print_report() {
    for carry in [Carry::Hand, Carry::Pocket] {
        for hz in [16.0, 50.0] {
            for seed in 1..4 {
                let out = sim(600.0, carry, hz, seed);
                let r = evaluate(&out, GaitConfig::default(), OrientationConfig::default());
                std::println!(
                    "{carry:?} {hz} Hz seed {seed}: steps {} / {} ({:+.1}%), dist {:.1} / {:.1} ({:+.1}%), heading median {:.1}°, p90 {:.1}°",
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
}

#[test]
#[ignore]
fn print_big_errors() {
    let out = sim(300.0, Carry::Hand, 50.0, 2);
    let poses: Vec<TruthPose> = out
        .events
        .iter()
        .filter_map(|e| if let SensorEvent::TruthPose(p) = e { Some(*p) } else { None })
        .collect();
    let mut odo = GaitOdometry::new(GaitConfig::default(), OrientationConfig::default());
    for e in &out.events {
        if let Some(s) = odo.push(e) {
            let p = truth_at(&poses, s.t_ns);
            let p1 = truth_at(&poses, s.t_ns - 1_000_000_000);
            let err = wrap_angle(s.heading_world_rad - p.heading_world_rad).to_degrees();
            if err.abs() > 30.0 {
                std::println!(
                    "t {:.1} err {:.0} truth {:.0} turn-in-last-1s {:.0} stats {:?}",
                    (s.t_ns - crate::sim::T0_NS) as f64 * 1e-9,
                    err,
                    p.heading_world_rad.to_degrees(),
                    wrap_angle(p.heading_world_rad - p1.heading_world_rad).to_degrees(),
                    odo.stats()
                );
            }
        }
    }
}

#[test]
fn hand_walks_count_steps_and_keep_heading() {
    // 10-minute walks, phone in hand, 16 and 50 Hz, several seeds (measured: step count
    // −1.3…−2.1 %, median heading error 3.8–4.9°).
    for hz in [16.0, 50.0] {
        for seed in [1, 2] {
            let r = evaluate(
                &sim(600.0, Carry::Hand, hz, seed),
                GaitConfig::default(),
                OrientationConfig::default(),
            );
            let step_err = (r.steps_est as f64 / r.steps_true as f64 - 1.0).abs();
            assert!(step_err < 0.03, "{hz} Hz seed {seed}: steps {} vs {}", r.steps_est, r.steps_true);
            assert!(r.median_heading_err_deg < 5.5, "{hz} Hz seed {seed}: {}°", r.median_heading_err_deg);
            assert!(r.p90_heading_err_deg < 30.0, "{hz} Hz seed {seed}: p90 {}°", r.p90_heading_err_deg);
        }
    }
}

#[test]
fn pocket_walks_are_tracked_too() {
    // Measured: step count −2.3…−3.0 %, median heading error 5.2–9.6°.
    let r =
        evaluate(&sim(600.0, Carry::Pocket, 50.0, 3), GaitConfig::default(), OrientationConfig::default());
    let step_err = (r.steps_est as f64 / r.steps_true as f64 - 1.0).abs();
    assert!(step_err < 0.04, "steps {} vs {}", r.steps_est, r.steps_true);
    assert!(r.median_heading_err_deg < 12.0, "{}°", r.median_heading_err_deg);
}

#[test]
fn standing_still_makes_no_steps() {
    // Sensor noise only, and a phone being turned in the hand without walking.
    let mut odo = GaitOdometry::new(GaitConfig::default(), OrientationConfig::default());
    let mut steps = 0;
    for i in 1..3000i64 {
        let t = i * 20_000_000;
        let wobble = 0.3 * libm::sin(i as f64 * 0.05);
        let a = crate::event::Vec3Sample {
            t_ns: t,
            x: (0.02 * libm::sin(i as f64)) as f32,
            y: wobble as f32,
            z: 9.8,
            accuracy: 3,
        };
        let g = crate::event::Vec3Sample {
            t_ns: t,
            x: 0.0,
            y: 0.0,
            z: (0.2 * libm::cos(i as f64 * 0.05)) as f32,
            accuracy: 3,
        };
        steps += odo.push(&SensorEvent::Accel(a)).is_some() as u32;
        odo.push(&SensorEvent::Gyro(g));
    }
    assert_eq!(steps, 0);
    assert_ne!(odo.motion(), Motion::Walking);
}

#[test]
fn gaps_reset_the_windows_and_bad_samples_are_counted() {
    let out = sim(60.0, Carry::Hand, 50.0, 4);
    let mut odo = GaitOdometry::new(GaitConfig::default(), OrientationConfig::default());
    for e in &out.events {
        let mut e = e.clone();
        // A 2 s hole in the middle of the walk.
        let t = e.t_ns() - crate::sim::T0_NS;
        if (30_000_000_000..32_000_000_000).contains(&t) {
            continue;
        }
        if let SensorEvent::Accel(a) = &mut e {
            if t % 1_000_000_000 == 0 {
                a.x = f32::NAN;
            }
        }
        odo.push(&e);
    }
    assert!(odo.stats().resets >= 1);
    assert!(odo.orientation().stats().rejected_invalid >= 50);
    assert!(odo.stats().steps > 50);
}

#[test]
fn one_persons_stride_scale_transfers_between_walks() {
    // The per-user scale of L = s·f, fitted once on a survey walk, gives the distance of
    // another 10-minute walk of the same person (measured: within ~1-2 %).
    for (carry, w) in [(Carry::Hand, 0.0052), (Carry::Hand, 0.0060), (Carry::Pocket, 0.0056)] {
        let walk = |seed: u64| {
            let cfg = SimConfig { seconds: 600.0, carry, seed, walk_ratio: Some(w), ..SimConfig::default() };
            let out = simulate(&office_plan(), &cfg).unwrap();
            evaluate(&out, GaitConfig::default(), OrientationConfig::default())
        };
        let survey = walk(21);
        let scale = survey.dist_true / survey.dist_est;
        let test = walk(22);
        let err = (test.dist_est * scale / test.dist_true - 1.0).abs();
        std::println!("{carry:?} W={w}: calibrated distance error {:.2} %", 100.0 * err);
        assert!(err < 0.03, "{carry:?} W={w}: calibrated distance error {:.1} %", 100.0 * err);
    }
}
