//! Particle-filter costs at 1000 particles on the office maps: one motion update (odometry
//! step with walls, path prior and noise), one Wi-Fi update (a real simulated scan), and the
//! global start's draw of the cloud from one scan; and the wall test of one move.
//!
//!     cargo bench -p lodestone-core --bench phone

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use lodestone_core::event::SensorEvent;
use lodestone_core::gait::GaitConfig;
use lodestone_core::gait::calibration::Calibration;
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
    let fresh = || {
        let mut loc = PhoneLocalizer::new(
            Arc::clone(&maps),
            PhoneConfig::default(),
            GaitConfig::default(),
            Calibration::IDENTITY,
        );
        loc.set_position(0, Vec2::new(20.0, 11.5), 1.0);
        loc
    };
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
    let mut g = c.benchmark_group("phone_pf_1000");
    g.throughput(Throughput::Elements(1));
    g.bench_function("motion update (one step, walls, path prior)", |b| {
        let mut t = 0;
        b.iter_batched_ref(
            fresh,
            |loc| {
                t += 500_000_000;
                loc.apply_step(t, 0.7, if (t / 500_000_000) % 20 < 10 { 0.0 } else { std::f64::consts::PI });
            },
            BatchSize::LargeInput,
        )
    });
    g.bench_function("motion update (straight step: wall-direction prior on)", |b| {
        // Four straight steps before the measured one make it a straight step.
        let straight = || {
            let mut loc = fresh();
            for k in 1..=4 {
                loc.apply_step(k * 500_000_000, 0.7, 0.0);
            }
            loc
        };
        b.iter_batched_ref(straight, |loc| loc.apply_step(5 * 500_000_000, 0.7, 0.0), BatchSize::LargeInput)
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
                    GaitConfig::default(),
                    Calibration::IDENTITY,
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
    g.finish();
}

criterion_group!(phone, benches);
criterion_main!(phone);
