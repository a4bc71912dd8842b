//! Property tests of the maths: the orientation quaternion stays unit, covariances
//! stay symmetric positive semi-definite through every filter update, particle weights stay
//! normalised and finite, resampling keeps the count, and the indexed wall queries agree with a
//! brute-force pass over every wall.
//!
//! `PROPTEST_CASES=N cargo test -p lodestone-core --test properties` for a longer run.

use lodestone_core::event::{SensorEvent, Vec3Sample};
use lodestone_core::filter::kalman::{Gaussian, Matrix, UnscentedParams, Vector};
use lodestone_core::filter::particle::{ParticleConfig, ParticleFilter};
use lodestone_core::geometry::{Area, FloorPlan, Polygon, Segment, Vec2, Wall, WallKind};
use lodestone_core::orientation::{OrientationConfig, OrientationFilter};
use proptest::prelude::*;

/// Symmetric, and no eigenvalue below −tol·(1 + largest).
fn is_psd<const N: usize>(p: &Matrix<N, N>) -> Result<(), String> {
    if !p.iter().all(|v| v.is_finite()) {
        return Err(format!("non-finite covariance {p}"));
    }
    let asym = (p - p.transpose()).abs().max();
    let eig = nalgebra::DMatrix::from_iterator(N, N, p.iter().copied()).symmetric_eigenvalues();
    let (lo, hi) = (eig.min(), eig.max().abs());
    if asym > 1e-9 * (1.0 + hi) || lo < -1e-9 * (1.0 + hi) {
        return Err(format!("asymmetry {asym:e}, smallest eigenvalue {lo:e}: {p}"));
    }
    Ok(())
}

fn spd3() -> impl Strategy<Value = Matrix<3, 3>> {
    (prop::array::uniform9(-1.0f64..1.0), 1e-4f64..5.0).prop_map(|(a, d)| {
        let m = Matrix::<3, 3>::from_row_slice(&a);
        m * m.transpose() + Matrix::<3, 3>::identity() * d
    })
}

fn vec3() -> impl Strategy<Value = Vector<3>> {
    prop::array::uniform3(-10.0f64..10.0).prop_map(|a| Vector::<3>::from_row_slice(&a))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Any sequence of gyro, accelerometer and magnetometer samples (values anywhere in the
    /// sensors' ranges, irregular times) keeps the attitude a unit quaternion and its
    /// covariance symmetric PSD.
    #[test]
    fn the_orientation_quaternion_stays_unit(
        samples in prop::collection::vec((0u8..3, 1u32..60_000_000, prop::array::uniform3(-40.0f32..40.0)), 1..300)
    ) {
        let mut f = OrientationFilter::new(OrientationConfig::default());
        let mut t = 1_000_000_000i64;
        for (kind, dt, v) in samples {
            t += dt as i64;
            let s = Vec3Sample { t_ns: t, x: v[0], y: v[1], z: v[2], accuracy: 3 };
            let ev = match kind {
                0 => SensorEvent::Gyro(Vec3Sample { x: v[0] / 4.0, y: v[1] / 4.0, z: v[2] / 4.0, ..s }),
                1 => SensorEvent::Accel(s),
                _ => SensorEvent::Mag(Vec3Sample { x: v[0] * 2.0, y: v[1] * 2.0, z: v[2] * 2.0, ..s }),
            };
            f.push(&ev);
            let q = f.attitude();
            prop_assert!((q.norm() - 1.0).abs() < 1e-9, "|q| = {}", q.norm());
            prop_assert!(q.coords.iter().all(|c| c.is_finite()));
            is_psd(&f.covariance()).map_err(TestCaseError::fail)?;
        }
    }

    /// Linear, EKF and UKF steps on random beliefs, models and measurements keep the
    /// covariance symmetric PSD (or refuse the update with a typed error and change nothing).
    #[test]
    fn covariances_stay_psd_through_every_update(
        p0 in spd3(), q in spd3(), r in spd3(), m0 in vec3(), z in vec3(),
        f in prop::array::uniform9(-2.0f64..2.0), steps in 1usize..12,
    ) {
        let f = Matrix::<3, 3>::from_row_slice(&f);
        let up = UnscentedParams::default();
        let (q, r) = (q * 0.01, r * 0.01);
        let mut g = Gaussian::new(m0, p0);
        for k in 0..steps {
            match k % 4 {
                0 => g.predict_linear(&f, &q),
                1 => {
                    let before = g;
                    let h = Matrix::<3, 3>::identity();
                    if g.update_ekf(&z, |x| h * x, &h, &r).is_err() {
                        prop_assert_eq!(g, before);
                    }
                }
                2 => {
                    let before = g;
                    if g.predict_ukf(|x| Vector::<3>::new(x[0] + 0.1 * x[1].sin(), x[1] + 0.1 * x[2], 0.9 * x[2]), &q, &up).is_err() {
                        prop_assert_eq!(g, before);
                    }
                }
                _ => {
                    let before = g;
                    let h = |x: &Vector<3>| Vector::<3>::new(x[0].hypot(x[1] + 1.0), x[1].atan2(x[0] + 2.0), x[2]);
                    if g.update_ukf(&z, h, &r, &up).is_err() {
                        prop_assert_eq!(g, before);
                    }
                }
            }
            is_psd(&g.cov).map_err(TestCaseError::fail)?;
            prop_assert!(g.mean.iter().all(|v| v.is_finite()));
        }
    }

    /// Weights stay normalised and finite through updates with any log-likelihoods (−∞ and
    /// NaN included); resampling keeps the particle count.
    #[test]
    fn particle_weights_stay_normalised_and_resampling_keeps_the_count(
        n in 1usize..300,
        rounds in prop::collection::vec(prop::collection::vec(prop_oneof![
            8 => -50.0f64..50.0,
            1 => Just(f64::NEG_INFINITY),
            1 => Just(f64::NAN),
            1 => Just(-1e300f64),
        ], 1..40), 1..8),
        seed in any::<u64>(),
    ) {
        let mut pf = ParticleFilter::new((0..n).collect::<Vec<usize>>(), ParticleConfig::default(), seed);
        for ll in rounds {
            pf.update(|&i| ll[i % ll.len()]);
            match pf.normalise() {
                Some(_) => {
                    let w: Vec<f64> = pf.weights().collect();
                    prop_assert_eq!(w.len(), n);
                    prop_assert!(w.iter().all(|v| v.is_finite() && *v >= 0.0));
                    prop_assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-9);
                    pf.resample_if_needed(true);
                    prop_assert_eq!(pf.len(), n);
                    let w: Vec<f64> = pf.weights().collect();
                    prop_assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-9);
                }
                // Every particle dead: the filter says so, and the caller re-initialises.
                None => {
                    prop_assert!(pf.all_dead());
                    pf.reset((0..n).collect());
                }
            }
        }
    }

    /// The wall index answers exactly what a pass over every wall answers: hard crossings,
    /// soft crossing counts, and the nearest wall.
    #[test]
    fn wall_queries_agree_with_brute_force(
        walls in prop::collection::vec((prop::array::uniform4(0.0f64..60.0), any::<bool>()), 0..60),
        moves in prop::collection::vec(prop::array::uniform4(-5.0f64..65.0), 1..40),
    ) {
        let square = |x0: f64, y0: f64, x1: f64, y1: f64| Polygon {
            exterior: vec![Vec2::new(x0, y0), Vec2::new(x1, y0), Vec2::new(x1, y1), Vec2::new(x0, y1)],
            holes: vec![],
        };
        let lines: Vec<Wall> = walls
            .iter()
            .filter(|(c, _)| (c[0], c[1]) != (c[2], c[3]))
            .map(|(c, hard)| Wall {
                segment: Segment::new(Vec2::new(c[0], c[1]), Vec2::new(c[2], c[3])),
                kind: if *hard { WallKind::Hard } else { WallKind::Soft },
            })
            .collect();
        let areas = vec![Area { name: "shop".into(), kind: WallKind::Soft, polygon: square(20.0, 20.0, 27.5, 31.0) }];
        let plan = FloorPlan::new("p".into(), vec![square(0.0, 0.0, 60.0, 60.0)], areas, lines).unwrap();
        for m in moves {
            let (p, q) = (Vec2::new(m[0], m[1]), Vec2::new(m[2], m[3]));
            let step = Segment::new(p, q);
            let hits = |kind| plan.walls().iter().filter(|w| w.kind == kind && w.segment.intersects(&step)).count();
            let (hard, soft) = (hits(WallKind::Hard), hits(WallKind::Soft));
            prop_assert_eq!(plan.crosses_hard_wall(p, q), hard > 0);
            prop_assert_eq!(plan.crossings(p, q, WallKind::Hard), hard);
            prop_assert_eq!(plan.soft_crossings(p, q), soft);
            let (h, s) = plan.check_move(p, q);
            prop_assert_eq!(h, hard > 0);
            if !h {
                prop_assert_eq!(s, soft.min(16));
            }
            let brute = plan.walls().iter().map(|w| w.segment.distance_to(p)).fold(f64::INFINITY, f64::min);
            let (d, i) = plan.nearest_wall(p, None).unwrap();
            prop_assert!((d - brute).abs() < 1e-9, "index {d} vs brute force {brute}");
            prop_assert!((plan.walls()[i].segment.distance_to(p) - d).abs() < 1e-9);
        }
    }
}
