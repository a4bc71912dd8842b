//! Orientation filter tests: static convergence, simulated walks against truth, bad input.

use super::*;
use crate::event::{RotationVectorSample, Vec3Sample};
use crate::sim::office::office_plan;
use crate::sim::phone::Carry;
use crate::sim::{SensorNoise, SimConfig, simulate};
use alloc::vec::Vec;
use nalgebra::Quaternion;

fn v3(t: i64, v: Vector3<f64>) -> Vec3Sample {
    Vec3Sample { t_ns: t, x: v.x as f32, y: v.y as f32, z: v.z as f32, accuracy: 3 }
}

/// A device held still at `truth` in a clean Earth field, fed for `seconds` at 50 Hz.
fn feed_static(f: &mut OrientationFilter, truth: UnitQuaternion<f64>, seconds: f64, gyro: bool) {
    let b_world = Vector3::new(0.0, 25.0, -43.3);
    let a = truth.inverse_transform_vector(&Vector3::new(0.0, 0.0, G));
    let m = truth.inverse_transform_vector(&b_world);
    for i in 1..=(seconds * 50.0) as i64 {
        let t = i * 20_000_000;
        f.push(&SensorEvent::Accel(v3(t, a)));
        if gyro {
            f.push(&SensorEvent::Gyro(v3(t, Vector3::new(1e-4 * (i % 3) as f64, 0.0, 0.0))));
        }
        f.push(&SensorEvent::Mag(v3(t, m + Vector3::new(0.0, 1e-3 * (i % 5) as f64, 0.0))));
    }
}

#[test]
fn converges_to_a_static_attitude_with_and_without_gyro() {
    let truth = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1);
    for gyro in [true, false] {
        let mut f = OrientationFilter::new(OrientationConfig::default());
        feed_static(&mut f, truth, 20.0, gyro);
        let err = f.attitude().angle_to(&truth).to_degrees();
        assert!(err < 1.5, "gyro {gyro}: {err}°");
        assert!(f.yaw_std() < 0.3);
    }
}

fn quat(w: [f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(w[0], w[1], w[2], w[3]))
}

#[test]
fn tracks_simulated_walks() {
    for carry in [Carry::Hand, Carry::Pocket] {
        let cfg = SimConfig { seconds: 180.0, carry, seed: 3, ..SimConfig::default() };
        let out = simulate(&office_plan(), &cfg).unwrap();
        let mut f = OrientationFilter::new(OrientationConfig::default());
        let (mut tilt, mut yaw) = (Vec::new(), Vec::new());
        let mut truth = None;
        for e in &out.events {
            if let SensorEvent::TruthPose(p) = e {
                truth = p.world_from_device_wxyz.map(quat);
            }
            f.push(e);
            if let (SensorEvent::Accel(a), Some(q)) = (e, truth) {
                if a.t_ns < crate::sim::T0_NS + 5_000_000_000 {
                    continue;
                }
                let est = f.attitude();
                // Tilt: angle between the estimated and true "up" in the device frame.
                let (up_e, up_t) =
                    (est.inverse_transform_vector(&Vector3::z()), q.inverse_transform_vector(&Vector3::z()));
                tilt.push(up_e.angle(&up_t).to_degrees());
                let d = q * est.inverse();
                yaw.push(crate::math::wrap_angle(twist_yaw(&d)).abs().to_degrees());
            }
        }
        tilt.sort_by(f64::total_cmp);
        yaw.sort_by(f64::total_cmp);
        let (t50, y50) = (tilt[tilt.len() / 2], yaw[yaw.len() / 2]);
        // Measured: tilt ~1°, yaw a few degrees (the compass is disturbed by design).
        assert!(t50 < 3.0, "{carry:?}: median tilt error {t50:.2}°");
        assert!(y50 < 12.0, "{carry:?}: median yaw error {y50:.2}°");
    }
}

#[test]
fn bad_samples_are_rejected_without_touching_the_state() {
    let truth = UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3);
    let mut f = OrientationFilter::new(OrientationConfig::default());
    feed_static(&mut f, truth, 2.0, true);
    let before = (f.attitude(), f.gyro_bias(), f.yaw_std());
    let t = 2_000_000_000 + 10;
    assert!(!f.push(&SensorEvent::Gyro(v3(t, Vector3::new(f64::NAN, 0.0, 0.0)))));
    assert!(!f.push(&SensorEvent::Accel(v3(t, Vector3::new(0.0, f64::INFINITY, 9.8)))));
    assert!(!f.push(&SensorEvent::Accel(v3(1_000, Vector3::new(0.0, 0.0, 9.8)))), "out of order");
    assert_eq!((f.attitude(), f.gyro_bias(), f.yaw_std()), before);
    let s = f.stats();
    assert_eq!((s.rejected_invalid, s.rejected_out_of_order), (2, 1));
}

#[test]
fn gaps_do_not_integrate_and_frozen_sensors_are_detected() {
    let truth = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5);
    let mut f = OrientationFilter::new(OrientationConfig::default());
    feed_static(&mut f, truth, 2.0, true);
    let q0 = f.attitude();
    // A gyro sample 3 s later with a large rate: the gap is not integrated.
    f.push(&SensorEvent::Gyro(v3(5_000_000_000, Vector3::new(0.0, 0.0, 2.0))));
    assert_eq!(f.stats().gaps, 1);
    assert!(f.attitude().angle_to(&q0) < 1e-6);
    // The same accelerometer reading over and over: frozen after 25 repeats.
    let mut f = OrientationFilter::new(OrientationConfig::default());
    for i in 1..=60 {
        f.push(&SensorEvent::Accel(v3(i * 20_000_000, Vector3::new(0.1, 0.2, 9.8))));
    }
    assert!(f.stats().frozen >= 30, "{:?}", f.stats());
    // A saturated axis skips the gravity update.
    let mut f = OrientationFilter::new(OrientationConfig::default());
    feed_static(&mut f, truth, 1.0, true);
    f.push(&SensorEvent::Accel(v3(2_000_000_000, Vector3::new(78.4, 0.0, 9.8))));
    assert_eq!(f.stats().saturated, 1);
}

#[test]
fn os_heading_fusion_pulls_the_yaw() {
    let truth = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5);
    let cfg = OrientationConfig { os_heading_noise: Some(0.05), ..OrientationConfig::default() };
    let mut f = OrientationFilter::new(cfg);
    feed_static(&mut f, truth, 1.0, true);
    // The OS says the yaw is 0.3 rad more: after a few fused samples we are near it.
    let os = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3) * truth;
    for i in 0..20 {
        let t = 1_000_000_000 + i * 600_000_000;
        f.push(&SensorEvent::RotationVector(RotationVectorSample::from_wxyz(t, [os.w, os.i, os.j, os.k], 3)));
    }
    assert!(f.attitude().angle_to(&os) < 0.1, "{}", f.attitude().angle_to(&os));
    let _ = SensorNoise::NONE;
}

/// Found by fuzzing the SDK: gravity exactly along the device x axis with the magnetic field
/// parallel to it left no horizontal axis to build the frame from; the NaN matrix then sent
/// nalgebra's iterative rotation fit into an endless loop. Every degenerate first sample must
/// give a finite attitude at once.
#[test]
fn degenerate_first_samples_initialise_to_a_finite_attitude() {
    for (a, m) in [
        (Vector3::new(9.8, 0.0, 0.0), Vector3::new(5.0, 0.0, 0.0)),
        (Vector3::new(-9.8, 0.0, 0.0), Vector3::new(-40.0, 0.0, 0.0)),
        (Vector3::new(0.0, 9.8, 0.0), Vector3::new(0.0, 1.0, 0.0)),
        (Vector3::new(0.0, 0.0, 3.0e38), Vector3::new(0.0, 0.0, 3.0e38)),
        (Vector3::new(2.0, 0.0, 0.0), Vector3::new(0.0, 0.0, 0.0)),
    ] {
        let mut f = OrientationFilter::new(OrientationConfig::default());
        f.push(&SensorEvent::Mag(v3(1_000_000, m)));
        f.push(&SensorEvent::Accel(v3(2_000_000, a)));
        let q = f.attitude();
        assert!(q.coords.iter().all(|c| c.is_finite()), "{a:?} {m:?}: {q:?}");
        // Gravity maps to world up.
        let up = q.transform_vector(&a.normalize());
        assert!((up.z - 1.0).abs() < 1e-6, "{a:?} {m:?}: up {up:?}");
    }
}

/// The tilt random walk widens only the tilt part of the attitude uncertainty (gravity then
/// corrects tilt sooner), and a still phone still converges with it.
#[test]
fn tilt_walk_widens_the_tilt_variance_only() {
    let truth = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1);
    let run = |tilt_walk: f64| {
        let mut f = OrientationFilter::new(OrientationConfig { tilt_walk, ..OrientationConfig::default() });
        feed_static(&mut f, truth, 20.0, true);
        (f.covariance(), f.attitude().angle_to(&truth).to_degrees())
    };
    let (p0, _) = run(0.0);
    let (p1, err) = run(0.08);
    assert!(err < 1.5, "{err}°");
    for i in 0..2 {
        assert!(p1[(i, i)] > 2.0 * p0[(i, i)], "tilt axis {i}: {} vs {}", p1[(i, i)], p0[(i, i)]);
    }
    let yaw_ratio = p1[(2, 2)] / p0[(2, 2)];
    assert!((yaw_ratio - 1.0).abs() < 0.05, "yaw variance changed by {yaw_ratio}");
}

/// The block form of F P Fᵀ equals the full product.
#[test]
fn block_covariance_propagation_equals_the_full_product() {
    let m = nalgebra::Matrix6::from_fn(|i, j| ((i * 7 + j * 3) % 11) as f64 * 0.1 - 0.4);
    let p0 = m * m.transpose() + nalgebra::Matrix6::identity();
    let g = Matrix3::from_fn(|i, j| ((i + 2 * j) as f64 * 0.37).sin() * 0.02);
    let mut f = nalgebra::Matrix6::identity();
    f.fixed_view_mut::<3, 3>(0, 3).copy_from(&g);
    let want = f * p0 * f.transpose();
    let mut p = p0;
    propagate_covariance(&mut p, &g);
    assert!((p - want).abs().max() < 1e-14, "{}", (p - want).abs().max());
}

#[test]
fn held_magnetic_updates_leave_the_yaw_to_the_gyro() {
    // A still device in a place whose field points 0.4 rad off the Earth's: updated, the yaw
    // follows the disturbance; held (the odometry holds them while the phone stands in one
    // place), it stays where the clean readings put it. Without a gyroscope the compass is all
    // the yaw has, and the hold is ignored.
    let truth = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5);
    let disturbed = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.4)
        .transform_vector(&Vector3::new(0.0, 25.0, -43.3));
    let a = truth.inverse_transform_vector(&Vector3::new(0.0, 0.0, G));
    let m = truth.inverse_transform_vector(&disturbed);
    let moved = |gyro: bool, hold: bool| {
        let mut f = OrientationFilter::new(OrientationConfig::default());
        feed_static(&mut f, truth, 2.0, gyro);
        f.hold_magnetic_updates(hold);
        let before = f.attitude();
        for i in 101..=600 {
            let t = i * 20_000_000;
            f.push(&SensorEvent::Accel(v3(t, a)));
            if gyro {
                f.push(&SensorEvent::Gyro(v3(t, Vector3::new(1e-4 * (i % 3) as f64, 0.0, 0.0))));
            }
            f.push(&SensorEvent::Mag(v3(t, m)));
        }
        f.attitude().angle_to(&before)
    };
    let (updated, held, no_gyro) = (moved(true, false), moved(true, true), moved(false, true));
    assert!(updated > 0.05, "updated: the yaw moved {updated} rad");
    assert!(held < 0.01, "held: the yaw moved {held} rad");
    assert!(no_gyro > 0.05, "held without a gyroscope: the yaw moved {no_gyro} rad");
}
