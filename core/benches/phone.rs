//! Particle-filter costs at 1000 particles on the office maps: one motion update (odometry
//! step with walls, path prior and noise), one Wi-Fi update (a real simulated scan), and the
//! global start's draw of the cloud from one scan; the wall test of one move; the weights'
//! normalisation and its exponential; the motion pass's normals and sine/cosine; opening a
//! map bundle.
//!
//!     cargo bench -p lodestone-core --bench phone

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use lodestone_core::bundle::{MapBundle, Provenance};
use lodestone_core::event::SensorEvent;
use lodestone_core::gait::track::StepModel;
use lodestone_core::geometry::Vec2;
use lodestone_core::phone::{PhoneConfig, PhoneLocalizer, PhoneMaps};
use lodestone_core::sim::office::office_plan;
use lodestone_core::sim::{SimConfig, simulate};
use std::sync::Arc;

fn benches(c: &mut Criterion) {
    let plan = office_plan();
    let out = simulate(&plan, &SimConfig { seconds: 360.0, seed: 3, ..SimConfig::default() }).unwrap();
    let maps = Arc::new(PhoneMaps::from_surveys(plan.clone(), &[out.events.as_slice()]).unwrap());
    let scan = out
        .events
        .iter()
        .find_map(
            |e| if let SensorEvent::Wifi(s) = e { (s.entries.len() > 8).then(|| s.clone()) } else { None },
        )
        .unwrap();
    // A localizer that moves its cloud every `steps_per_update` steps.
    let fresh_with = |steps_per_update: usize| {
        let mut loc = PhoneLocalizer::new(
            Arc::clone(&maps),
            PhoneConfig { steps_per_update, ..PhoneConfig::default() },
            &StepModel::DEFAULT,
        );
        loc.set_position(0, Vec2::new(20.0, 11.5), 1.0);
        loc
    };
    let fresh = || fresh_with(PhoneConfig::default().steps_per_update);
    let per_step = || fresh_with(1);
    // The wall test of one 0.7 m move anywhere in the office: the localizer's (clearance
    // shortcuts, then the start cell's wall list) against the plan's index walk.
    let moves: Vec<(Vec2, Vec2)> = (0..4096u64)
        .map(|i| {
            let a = Vec2::new((i % 397) as f64 * 0.1, (i % 251) as f64 * 0.1);
            (a, a + Vec2::new((i as f64).cos() * 0.7, (i as f64).sin() * 0.7))
        })
        .collect();
    let mut g = c.benchmark_group("phone_wall_test");
    g.throughput(Throughput::Elements(1));
    for (name, fast) in
        [("check_move, 0.7 m move (PhoneMaps)", true), ("check_move, 0.7 m move (FloorPlan)", false)]
    {
        g.bench_function(name, |b| {
            let mut i = 0;
            b.iter(|| {
                i = (i + 1) % moves.len();
                let (p, q) = moves[i];
                std::hint::black_box(if fast { maps.check_move(p, q) } else { maps.plan.check_move(p, q) })
            })
        });
    }
    g.finish();
    // Opening a map: the bundle decoded (the Wi-Fi fields' fine grids interpolated from
    // their coarse planes) and the localizer's derived grids built (wall clearance and
    // lists, magnitude levels) — what an app waits for before its first estimate.
    let bundle = MapBundle {
        plan: maps.plan.clone(),
        wifi: maps.wifi.clone(),
        magnetic: maps.magnetic.clone(),
        walkable: maps.walkable.clone(),
        provenance: Provenance::default(),
    }
    .encode();
    let mut g = c.benchmark_group("phone_maps");
    g.bench_function(format!("open the office bundle ({} KB)", bundle.len() / 1024), |b| {
        b.iter(|| PhoneMaps::from_bundle(MapBundle::decode(std::hint::black_box(&bundle)).expect("decodes")))
    });
    g.finish();
    let mut g = c.benchmark_group("phone_pf_1000");
    g.throughput(Throughput::Elements(1));
    // One update per step (`steps_per_update` 1), and one update of two gathered steps (the
    // default): the second costs what one update of the cloud costs per two steps.
    g.bench_function("motion update (one step, walls, path prior)", |b| {
        let mut t = 0;
        b.iter_batched_ref(
            per_step,
            |loc| {
                t += 500_000_000;
                loc.apply_step(t, 0.7, if (t / 500_000_000) % 20 < 10 { 0.0 } else { std::f64::consts::PI })
                    .expect("finite step");
            },
            BatchSize::LargeInput,
        )
    });
    g.bench_function("motion update (two gathered steps, walls, path prior)", |b| {
        let mut t = 0;
        b.iter_batched_ref(
            || fresh_with(2),
            |loc| {
                for _ in 0..2 {
                    t += 500_000_000;
                    let h = if (t / 500_000_000) % 20 < 10 { 0.0 } else { std::f64::consts::PI };
                    loc.apply_step(t, 0.7, h).expect("finite step");
                }
            },
            BatchSize::LargeInput,
        )
    });
    g.bench_function("motion update (straight step: wall-direction prior on)", |b| {
        // Four straight steps before the measured one make it a straight step.
        let straight = || {
            let mut loc = per_step();
            for k in 1..=4 {
                loc.apply_step(k * 500_000_000, 0.7, 0.0).expect("finite step");
            }
            loc
        };
        b.iter_batched_ref(
            straight,
            |loc| loc.apply_step(5 * 500_000_000, 0.7, 0.0).expect("finite step"),
            BatchSize::LargeInput,
        )
    });
    let mut scan = scan.clone();
    g.bench_function(format!("wifi update ({} entries)", scan.entries.len()), |b| {
        b.iter_batched_ref(
            fresh,
            |loc| {
                // Fresh readings each time (seen just now).
                scan.t_ns += 3_000_000_000;
                for e in scan.entries.iter_mut() {
                    e.last_seen_ns = scan.t_ns;
                }
                loc.push(&SensorEvent::Wifi(scan.clone()))
            },
            BatchSize::LargeInput,
        )
    });
    // Global start: the first informative scan seeds the cloud by drawing 1000 particles from
    // the Wi-Fi likelihood over the whole floor (10 000 candidates on the update's lattice).
    let first = scan.clone();
    g.bench_function(
        format!("global start: cloud drawn from one scan ({} entries)", first.entries.len()),
        |b| {
            let global = || {
                PhoneLocalizer::new(
                    Arc::clone(&maps),
                    PhoneConfig { global: true, ..PhoneConfig::default() },
                    &StepModel::DEFAULT,
                )
            };
            b.iter_batched_ref(
                global,
                |loc| {
                    let e = loc.push(&SensorEvent::Wifi(first.clone()));
                    assert!(e.is_some(), "the scan seeds the cloud");
                    e
                },
                BatchSize::LargeInput,
            )
        },
    );
    // Normalisation of 1000 spread log-weights (a cloud after a few updates, some particles
    // dead), and the exponential it is made of: `math::exp_nonpositive` in one pass over the
    // weights against `libm::exp` per weight.
    let log_lik: Vec<f64> = (0..1000)
        .map(|i| if i % 97 == 0 { f64::NEG_INFINITY } else { -0.013 * ((i * 7919) % 1000) as f64 })
        .collect();
    g.bench_function("normalise (spread weights)", |b| {
        use lodestone_core::filter::particle::{ParticleConfig, ParticleFilter};
        b.iter_batched_ref(
            || {
                let mut pf = ParticleFilter::new(vec![0u8; 1000], ParticleConfig::default(), 0);
                let mut j = 0;
                pf.update(|_| {
                    j += 1;
                    log_lik[j - 1]
                });
                pf
            },
            |pf| pf.normalise(),
            BatchSize::LargeInput,
        )
    });
    let mut out = vec![0.0f64; log_lik.len()];
    for (name, fast) in
        [("exp of 1000 weights (exp_nonpositive)", true), ("exp of 1000 weights (libm)", false)]
    {
        g.bench_function(name, |b| {
            b.iter(|| {
                let x = std::hint::black_box(&log_lik);
                if fast {
                    for (o, v) in out.iter_mut().zip(x) {
                        *o = lodestone_core::math::exp_nonpositive(*v);
                    }
                } else {
                    for (o, v) in out.iter_mut().zip(x) {
                        *o = libm::exp(*v);
                    }
                }
                std::hint::black_box(&out);
            })
        });
    }
    // The motion pass's other per-particle primitives: six standard normals per particle
    // (the filter's ziggurat, two samples per 64-bit draw, against rand_distr's) and the
    // sine and cosine of its heading (`math::sincos` against `libm::sincos`).
    for (name, ours) in
        [("1000 normals (filter ziggurat, pairs)", true), ("1000 normals (rand_distr)", false)]
    {
        use lodestone_core::filter::particle::{FilterRng, normal_pair};
        use rand::{RngExt, SeedableRng};
        let mut r = FilterRng::seed_from_u64(1);
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut acc = 0.0;
                for _ in 0..500 {
                    let (x, y) = if ours {
                        normal_pair(&mut r)
                    } else {
                        (r.sample(rand_distr::StandardNormal), r.sample(rand_distr::StandardNormal))
                    };
                    acc += x + y;
                }
                std::hint::black_box(acc)
            })
        });
    }
    let headings: Vec<f64> = (0..1000).map(|i| (i as f64 * 0.618_034).sin() * 3.5).collect();
    for (name, ours) in [("sincos of 1000 headings (math)", true), ("sincos of 1000 headings (libm)", false)]
    {
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut acc = 0.0;
                for h in std::hint::black_box(&headings) {
                    let (s, c) = if ours { lodestone_core::math::sincos(*h) } else { libm::sincos(*h) };
                    acc += s * c;
                }
                std::hint::black_box(acc)
            })
        });
    }
    g.finish();
}

criterion_group!(phone, benches);
criterion_main!(phone);
