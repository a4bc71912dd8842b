//! Tests of the simulator's physics and determinism.

use super::magnetic::MagneticField;
use super::office::office_plan;
use super::phone::{Carry, G};
use super::route::FreeSpace;
use super::*;
use crate::geometry::{FloorPlan, Vec2, WallKind};
use alloc::vec;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rustfft::FftPlanner;
use rustfft::num_complex::Complex;

fn run(seconds: f64, carry: Carry, imu_hz: f64, seed: u64, noise: SensorNoise) -> SimOutput {
    let cfg = SimConfig { seconds, carry, imu_hz, seed, noise, ..SimConfig::default() };
    simulate(&office_plan(), &cfg).unwrap()
}

fn truth(out: &SimOutput) -> Vec<TruthPose> {
    out.events
        .iter()
        .filter_map(|e| if let SensorEvent::TruthPose(p) = e { Some(*p) } else { None })
        .collect()
}

fn quat(p: &TruthPose) -> UnitQuaternion<f64> {
    let [w, x, y, z] = p.world_from_device_wxyz.unwrap();
    UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z))
}

#[test]
fn truth_path_never_crosses_a_hard_wall() {
    let plan = office_plan();
    for (seed, carry) in [(1, Carry::Hand), (2, Carry::Pocket), (3, Carry::Hand)] {
        let out = run(240.0, carry, 50.0, seed, SensorNoise::PHONE);
        let poses = truth(&out);
        assert!(out.distance_m > 150.0, "the walker walks: {}", out.distance_m);
        for w in poses.windows(2) {
            let (a, b) = (Vec2::new(w[0].x_m, w[0].y_m), Vec2::new(w[1].x_m, w[1].y_m));
            assert!(!plan.crosses_hard_wall(a, b), "seed {seed}: {a:?} -> {b:?}");
            assert!(plan.is_inside(b));
        }
        // Legs respect the published speed and cadence ranges.
        for l in &out.legs {
            assert!((0.8..=1.6).contains(&l.speed_mps) && (1.5..=2.3).contains(&l.step_hz), "{l:?}");
        }
    }
}

#[test]
fn vertical_acceleration_peaks_at_the_step_frequency() {
    for carry in [Carry::Hand, Carry::Pocket] {
        let out = run(300.0, carry, 100.0, 11, SensorNoise::PHONE);
        let poses = truth(&out);
        // The longest leg, minus a second at each end (acceleration, braking).
        let leg = out
            .legs
            .iter()
            .filter(|l| l.t_end_s.is_finite())
            .max_by(|a, b| (a.t_end_s - a.t_start_s).total_cmp(&(b.t_end_s - b.t_start_s)))
            .unwrap();
        let (t0, t1) = (leg.t_start_s + 1.5, leg.t_end_s - 1.5);
        assert!(t1 - t0 > 8.0, "{leg:?}");
        let mut vertical = vec![];
        for e in &out.events {
            if let SensorEvent::Accel(a) = e {
                let t = (a.t_ns - T0_NS) as f64 * 1e-9;
                if t >= t0 && t < t1 {
                    // Truth poses are at 100 Hz, like the IMU here: same tick.
                    let p = poses.iter().find(|p| p.t_ns == a.t_ns).unwrap();
                    let f = quat(p) * Vector3::new(a.x as f64, a.y as f64, a.z as f64);
                    vertical.push(Complex::new(f.z - G, 0.0));
                }
            }
        }
        let n = vertical.len();
        FftPlanner::new().plan_fft_forward(n).process(&mut vertical);
        let df = 100.0 / n as f64;
        let (k, _) = (1..n / 2)
            .filter(|&k| (1.0..3.5).contains(&(k as f64 * df)))
            .map(|k| (k, vertical[k].norm()))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        let peak = k as f64 * df;
        assert!(
            (peak - leg.step_hz).abs() <= 1.5 * df,
            "{carry:?}: peak {peak:.3} Hz vs step {:.3} Hz",
            leg.step_hz
        );
    }
}

#[test]
fn integrated_gyro_matches_the_true_rotation() {
    for carry in [Carry::Hand, Carry::Pocket] {
        let out = run(60.0, carry, 100.0, 5, SensorNoise::NONE);
        let poses = truth(&out);
        let gyro: Vec<Vec3Sample> = out
            .events
            .iter()
            .filter_map(|e| if let SensorEvent::Gyro(g) = e { Some(*g) } else { None })
            .collect();
        let mut q = quat(poses.iter().find(|p| p.t_ns == gyro[0].t_ns).unwrap());
        let mut worst = 0.0f64;
        for w in gyro.windows(2) {
            let dt = (w[1].t_ns - w[0].t_ns) as f64 * 1e-9;
            let omega = Vector3::new(w[1].x as f64, w[1].y as f64, w[1].z as f64);
            q *= UnitQuaternion::from_scaled_axis(omega * dt);
            let truth_q = quat(poses.iter().find(|p| p.t_ns == w[1].t_ns).unwrap());
            worst = worst.max(q.angle_to(&truth_q));
        }
        assert!(worst < 5e-3, "{carry:?}: integrated gyro drifts {worst} rad from truth in 60 s");
        // And it really rotates (the test is not vacuous).
        let turned = quat(&poses[0]).angle_to(&quat(poses.last().unwrap()));
        assert!(turned > 0.1);
    }
}

fn anomaly_stats(field: &MagneticField, free: &FreeSpace) -> (f64, f64, f64) {
    let mut errs: Vec<f64> = (0..free.free_count())
        .step_by(7)
        .map(|k| {
            let p = free.free_cell_center(k);
            field.heading_anomaly(Vector3::new(p.x, p.y, 1.1)).abs().to_degrees()
        })
        .collect();
    errs.sort_by(f64::total_cmp);
    let q = |f: f64| errs[((errs.len() - 1) as f64 * f) as usize];
    (q(0.5), q(0.95), errs[errs.len() - 1])
}

#[test]
fn raw_compass_error_reaches_tens_of_degrees_in_places() {
    let plan = office_plan();
    let free = FreeSpace::new(&plan, 0.25, 0.3);
    for seed in 0..4 {
        let field = MagneticField::indoor(plan.bounds(), &MagneticConfig::default(), &mut rng(seed, 4));
        let (median, p95, max) = anomaly_stats(&field, &free);
        // Designed (measured ~5° median, ~22° p95, >150° max over seeds 0-3): moderate in most
        // places, tens of degrees in some, and wrong by far near strong sources.
        assert!((2.0..12.0).contains(&median), "seed {seed}: median {median:.1}°");
        assert!(p95 > 15.0 && max > 60.0, "seed {seed}: p95 {p95:.1}°, max {max:.1}°");
    }
}

#[test]
fn rssi_decreases_with_distance_and_walls() {
    let plan = office_plan();
    let free = FreeSpace::new(&plan, 0.25, 0.3);
    let cfg = WifiConfig { shadowing_db: 0.0, ..WifiConfig::default() };
    let mut world = WifiWorld::place(&plan, &free, cfg, &mut rng(1, 4));
    // An AP in the corridor; points east of it along the corridor (no walls).
    let ap = Vec2::new(5.5, 11.5);
    world.aps[0].position = ap;
    let along: Vec<f64> =
        (1..20).map(|i| world.mean_rssi_dbm(&plan, 0, Vec2::new(ap.x + i as f64 * 1.4, 11.5))).collect();
    assert!(along.windows(2).all(|w| w[1] < w[0]), "{along:?}");
    // Same distance, once through the room wall (hard) and once along the corridor.
    let open = world.mean_rssi_dbm(&plan, 0, Vec2::new(ap.x + 4.0, 11.5));
    let room = Vec2::new(ap.x + 2.0, 11.5 + libm::sqrt(12.0));
    let behind_wall = world.mean_rssi_dbm(&plan, 0, room);
    assert_eq!(plan.crossings(ap, room, WallKind::Hard), 1);
    assert!((open - behind_wall - cfg.hard_wall_db).abs() < 1e-9, "{open} vs {behind_wall}");
    // With shadowing on, the spatial field has the configured spread and stays fixed.
    let world = WifiWorld::place(&plan, &free, WifiConfig::default(), &mut rng(1, 4));
    let samples: Vec<f64> = (0..400)
        .map(|i| world.aps[0].shadowing_db(Vec2::new(i as f64 * 0.37 % 40.0, i as f64 * 0.53 % 25.0)))
        .collect();
    let sd = libm::sqrt(samples.iter().map(|v| v * v).sum::<f64>() / samples.len() as f64);
    assert!((2.5..5.5).contains(&sd), "shadowing sd {sd}");
}

#[test]
fn scans_cache_entries_like_android() {
    let out = run(120.0, Carry::Hand, 50.0, 9, SensorNoise::PHONE);
    let scans: Vec<&WifiScan> =
        out.events.iter().filter_map(|e| if let SensorEvent::Wifi(s) = e { Some(s) } else { None }).collect();
    assert!((35..=45).contains(&scans.len()), "3 s interval over 120 s: {}", scans.len());
    let (mut fresh, mut cached) = (0, 0);
    for s in &scans {
        assert!(!s.entries.is_empty());
        for e in &s.entries {
            assert!(e.last_seen_ns <= s.t_ns && e.rssi_dbm >= -92.0);
            if s.t_ns - e.last_seen_ns < 1_000_000_000 { fresh += 1 } else { cached += 1 }
        }
    }
    assert!(fresh > 0 && cached > 0, "fresh {fresh}, cached {cached}");
}

#[test]
fn same_seed_same_events_other_seed_differs() {
    let a = run(30.0, Carry::Pocket, 50.0, 42, SensorNoise::PHONE);
    let b = run(30.0, Carry::Pocket, 50.0, 42, SensorNoise::PHONE);
    let c = run(30.0, Carry::Pocket, 50.0, 43, SensorNoise::PHONE);
    assert_eq!(a.events, b.events);
    assert_ne!(a.events, c.events);
}

#[test]
fn bad_parameters_are_rejected() {
    let plan = office_plan();
    for cfg in [
        SimConfig { seconds: -1.0, ..SimConfig::default() },
        SimConfig { seconds: f64::NAN, ..SimConfig::default() },
        SimConfig { imu_hz: 0.0, ..SimConfig::default() },
        SimConfig { imu_hz: 500.0, ..SimConfig::default() },
        SimConfig { wifi_interval_s: 0.0, ..SimConfig::default() },
    ] {
        assert!(matches!(simulate(&plan, &cfg), Err(SimError::BadParameter(_))), "{cfg:?}");
    }
    // A plan whose outline is a sliver narrower than the walking clearance.
    let sliver = FloorPlan::new(
        "sliver".into(),
        vec![crate::geometry::Polygon {
            exterior: vec![
                Vec2::new(0.0, 0.0),
                Vec2::new(10.0, 0.0),
                Vec2::new(10.0, 0.4),
                Vec2::new(0.0, 0.4),
            ],
            holes: vec![],
        }],
        vec![],
        vec![],
    )
    .unwrap();
    assert_eq!(simulate(&sliver, &SimConfig::default()).unwrap_err(), SimError::NoFreeSpace);
}
