//! Odometry tests against the simulator's exact truth.

use super::simcheck::evaluate;
use super::*;
use crate::sim::office::office_plan;
use crate::sim::phone::Carry;
use crate::sim::{SimConfig, SimOutput, simulate};

fn sim(seconds: f64, carry: Carry, imu_hz: f64, seed: u64) -> SimOutput {
    simulate(&office_plan(), &SimConfig { seconds, carry, imu_hz, seed, ..SimConfig::default() }).unwrap()
}

#[test]
fn hand_walks_count_steps_and_keep_heading() {
    // 10-minute walks, phone in hand, 16 and 50 Hz, several seeds (measured with
    // `--example odometry_report`: step count −0.1…−0.6 %, median heading error 3.0–4.3°,
    // p90 13–18°; 19–23° before landscape re-grips were followed in the attitude). The bounds
    // are the odometry's goals.
    for hz in [16.0, 50.0] {
        for seed in [1, 2] {
            let r = evaluate(
                &sim(600.0, Carry::Hand, hz, seed),
                GaitConfig::default(),
                OrientationConfig::default(),
            );
            let step_err = (r.steps_est as f64 / r.steps_true as f64 - 1.0).abs();
            assert!(step_err < 0.02, "{hz} Hz seed {seed}: steps {} vs {}", r.steps_est, r.steps_true);
            assert!(r.median_heading_err_deg < 5.0, "{hz} Hz seed {seed}: {}°", r.median_heading_err_deg);
            assert!(r.p90_heading_err_deg < 30.0, "{hz} Hz seed {seed}: p90 {}°", r.p90_heading_err_deg);
        }
    }
}

#[test]
fn pocket_walks_are_tracked_too() {
    // Measured (seeds 1–5, 16 and 50 Hz): step count +0.5…+1.3 %, median heading error
    // 3.9–8.5°.
    let r =
        evaluate(&sim(600.0, Carry::Pocket, 50.0, 3), GaitConfig::default(), OrientationConfig::default());
    let step_err = (r.steps_est as f64 / r.steps_true as f64 - 1.0).abs();
    assert!(step_err < 0.02, "steps {} vs {}", r.steps_est, r.steps_true);
    assert!(r.median_heading_err_deg < 8.0, "{}°", r.median_heading_err_deg);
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
        if let SensorEvent::Accel(a) = &mut e
            && t % 1_000_000_000 == 0
        {
            a.x = f32::NAN;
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
        assert!(err < 0.03, "{carry:?} W={w}: calibrated distance error {:.1} %", 100.0 * err);
    }
}

#[test]
fn works_without_a_gyroscope_in_the_hand() {
    // The thesis's accelerometer + magnetometer mode at 16 Hz (measured: steps −0.2 %, median
    // heading error 8.3°, limited by the disturbed compass).
    let mut out = sim(600.0, Carry::Hand, 16.0, 1);
    out.events.retain(|e| !matches!(e, SensorEvent::Gyro(_)));
    let r = evaluate(&out, GaitConfig::default(), OrientationConfig::default());
    let step_err = (r.steps_est as f64 / r.steps_true as f64 - 1.0).abs();
    assert!(step_err < 0.04, "steps {} vs {}", r.steps_est, r.steps_true);
    assert!(r.median_heading_err_deg < 12.0, "{}°", r.median_heading_err_deg);
}

#[test]
fn a_walk_under_way_when_the_log_starts_moves_after_the_short_window() {
    // A log that starts mid-walk (as the public traces do: the first tap is the log's first
    // second): steps come once `min_window_s` of signal is in, not after a whole window, and
    // the onset counts the steps walked until then.
    let out = sim(120.0, Carry::Hand, 50.0, 6);
    // The first heel strike at full gait after 20 s: the log is cut there.
    let i = (0..out.steps_ns.len())
        .find(|&i| out.steps_ns[i] > crate::sim::T0_NS + 20_000_000_000 && out.step_envelopes[i] > 0.95)
        .expect("a walking stretch");
    let t0 = out.steps_ns[i];
    // The stretch stays at full gait for the next 4 s (else another seed is needed).
    let horizon = t0 + 4_000_000_000;
    assert!(
        (i..out.steps_ns.len())
            .take_while(|&j| out.steps_ns[j] <= horizon)
            .all(|j| out.step_envelopes[j] > 0.9)
    );
    let run = |cfg: GaitConfig| {
        let mut odo = GaitOdometry::new(cfg, OrientationConfig::default());
        let (mut first, mut counted) = (None, 0u32);
        for e in out.events.iter().filter(|e| e.t_ns() >= t0 && e.t_ns() <= horizon) {
            if let Some(s) = odo.push(e) {
                first.get_or_insert(s.t_ns);
                counted += s.steps;
            }
        }
        (first.map(|t| (t - t0) as f64 * 1e-9), counted)
    };
    let walked = out.steps_ns.iter().filter(|&&t| t > t0 && t <= horizon).count() as i64;
    let cfg = GaitConfig::default();
    let (first, counted) = run(cfg);
    let first = first.expect("steps within 4 s");
    assert!(first <= cfg.min_window_s + 0.3, "first step after {first} s");
    assert!((counted as i64 - walked).abs() <= 1, "{counted} steps counted, {walked} walked");
    // The whole window first (the behaviour before min_window_s): no step for 2.5 s.
    let (first_full, _) = run(GaitConfig { min_window_s: cfg.window_s, ..cfg });
    assert!(first_full.is_some_and(|f| f >= cfg.window_s), "{first_full:?}");
}

#[test]
fn landscape_regrips_turn_the_walking_direction_at_once() {
    // The simulated hand carriage turns the phone to landscape every 40–90 s (for 8–20 s) and
    // back. The re-grips are found in the truth: the walking direction relative to the
    // device's twist yaw moves by more than 45° within 1.5 s. Over the steps of the 4 s from
    // each onset, before re-grips were followed in the attitude (the gait alone had to measure
    // the new grip): mean heading error 26.2 / 29.8°, p90 101 / 94°, 22 of 93 / 21 of 86
    // steps over 45° (seeds 1 / 2). Followed: 11.3 / 16.2°, p90 34 / 31°, 2 / 7 steps.
    use crate::event::TruthPose;
    use crate::math::wrap_angle;
    use crate::orientation::twist_yaw;
    for seed in [1, 2] {
        let out = sim(600.0, Carry::Hand, 50.0, seed);
        let poses = super::simcheck::truth_poses(&out);
        let relative = |p: &TruthPose| {
            let [w, x, y, z] = p.world_from_device_wxyz.unwrap();
            let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
            wrap_angle(p.heading_world_rad - twist_yaw(&q))
        };
        let mut regrips: Vec<TimeNs> = Vec::new();
        for (i, p) in poses.iter().enumerate() {
            let Some(q) = poses[i..].iter().find(|q| q.t_ns >= p.t_ns + 1_500_000_000) else { break };
            if wrap_angle(relative(q) - relative(p)).abs() > 45f64.to_radians()
                && regrips.last().is_none_or(|&t| q.t_ns > t + 5_000_000_000)
            {
                regrips.push(p.t_ns);
            }
        }
        assert!(regrips.len() >= 6, "seed {seed}: {} re-grips in the truth", regrips.len());
        let mut odo = GaitOdometry::new(GaitConfig::default(), OrientationConfig::default());
        let mut errs = Vec::new();
        for e in &out.events {
            let Some(s) = odo.push(e) else { continue };
            if regrips.iter().any(|&t| s.t_ns >= t && s.t_ns < t + 4_000_000_000) {
                let truth = super::simcheck::truth_at(&poses, s.t_ns);
                errs.push(wrap_angle(s.heading_world_rad - truth.heading_world_rad).abs().to_degrees());
            }
        }
        errs.sort_by(f64::total_cmp);
        assert!(errs.len() > 30, "seed {seed}: {} steps after re-grips", errs.len());
        let mean = errs.iter().sum::<f64>() / errs.len() as f64;
        let p90 = errs[errs.len() * 9 / 10];
        assert!(
            mean < 20.0 && p90 < 50.0,
            "seed {seed}: heading error after re-grips mean {mean:.1}°, p90 {p90:.1}°"
        );
        assert!(
            odo.stats().regrips as usize >= regrips.len(),
            "seed {seed}: {} re-grips followed of {}",
            odo.stats().regrips,
            regrips.len()
        );
    }
}

/// The amplitude term of the step length: the same cadence with four times the vertical
/// amplitude makes steps (4)^β longer, and β = 0 leaves the length alone.
#[test]
fn step_length_follows_the_amplitude_by_its_exponent() {
    let walk = |amplitude: f64, beta: f64| {
        let cfg = GaitConfig { cadence_weight: 0.0, amplitude_exponent: beta, ..GaitConfig::default() };
        let mut odo = GaitOdometry::new(cfg, OrientationConfig::default());
        let (mut steps, mut length) = (0u32, 0.0);
        for i in 1..1500i64 {
            let s = i as f64 * 0.02;
            let a = crate::event::Vec3Sample {
                t_ns: i * 20_000_000,
                x: (0.3 * libm::sin(2.0 * PI * 0.9 * s)) as f32,
                y: (0.8 * libm::sin(2.0 * PI * 1.8 * s + 0.7)) as f32,
                z: (9.81 + amplitude * libm::sin(2.0 * PI * 1.8 * s)) as f32,
                accuracy: 3,
            };
            if let Some(step) = odo.push(&SensorEvent::Accel(a)) {
                steps += step.steps;
                length += step.length_m;
            }
        }
        (steps, length)
    };
    let (n1, l1) = walk(1.0, 0.5);
    let (n4, l4) = walk(4.0, 0.5);
    assert!(n1 > 40 && n1 == n4, "steps {n1} / {n4}");
    assert!((l4 / l1 - 2.0).abs() < 0.1, "β = ½: {l1:.2} m against {l4:.2} m");
    let (_, flat1) = walk(1.0, 0.0);
    let (_, flat4) = walk(4.0, 0.0);
    assert!((flat4 / flat1 - 1.0).abs() < 0.02, "β = 0: {flat1:.2} m against {flat4:.2} m");
}
