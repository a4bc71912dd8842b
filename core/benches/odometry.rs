//! Benchmarks of the odometry hot paths: `cargo bench -p lodestone-core --bench odometry`.

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use lodestone_core::event::SensorEvent;
use lodestone_core::gait::sdft::SlidingDft;
use lodestone_core::gait::{GaitConfig, GaitOdometry};
use lodestone_core::geometry::Vec2;
use lodestone_core::orientation::{OrientationConfig, OrientationFilter};
use lodestone_core::sim::office::office_plan;
use lodestone_core::sim::{SimConfig, simulate};
use std::hint::black_box;

fn imu_events() -> Vec<SensorEvent> {
    let out =
        simulate(&office_plan(), &SimConfig { seconds: 60.0, seed: 1, ..SimConfig::default() }).unwrap();
    out.events
        .into_iter()
        .filter(|e| matches!(e, SensorEvent::Accel(_) | SensorEvent::Gyro(_) | SensorEvent::Mag(_)))
        .collect()
}

fn benches(c: &mut Criterion) {
    let events = imu_events();
    let imu_samples = events.iter().filter(|e| matches!(e, SensorEvent::Accel(_))).count() as u64;

    let mut g = c.benchmark_group("orientation");
    g.throughput(Throughput::Elements(imu_samples));
    g.bench_function("update per IMU sample (accel+gyro+mag)", |b| {
        b.iter_batched(
            || OrientationFilter::new(OrientationConfig::default()),
            |mut f| {
                for e in &events {
                    f.push(e);
                }
                f
            },
            BatchSize::LargeInput,
        )
    });
    g.finish();

    let mut g = c.benchmark_group("sliding_dft");
    for bins in [8usize, 33, 64] {
        let hz: Vec<f64> = (0..bins).map(|i| 1.2 + 1.6 * i as f64 / bins as f64).collect();
        g.throughput(Throughput::Elements(1));
        g.bench_function(format!("push, {bins} bins, window 38"), |b| {
            let mut s = SlidingDft::with_hz(38, 15.0, &hz);
            let mut i = 0u64;
            b.iter(|| {
                i += 1;
                s.push(black_box((i as f64 * 0.7).sin()));
            })
        });
    }
    g.finish();

    let mut g = c.benchmark_group("gait_odometry");
    g.throughput(Throughput::Elements(imu_samples));
    g.bench_function("full odometry per IMU sample", |b| {
        b.iter_batched(
            || GaitOdometry::new(GaitConfig::default(), OrientationConfig::default()),
            |mut odo| {
                let mut steps = 0;
                for e in &events {
                    steps += odo.push(e).is_some() as u32;
                }
                black_box(steps)
            },
            BatchSize::LargeInput,
        )
    });
    g.finish();

    let plan = office_plan();
    let mut g = c.benchmark_group("floorplan");
    g.throughput(Throughput::Elements(1));
    g.bench_function("crosses_hard_wall, 0.7 m step (office)", |b| {
        let mut i = 0u64;
        b.iter(|| {
            i += 1;
            let a = Vec2::new((i % 397) as f64 * 0.1, (i % 251) as f64 * 0.1);
            let d = Vec2::new((i as f64).cos() * 0.7, (i as f64).sin() * 0.7);
            black_box(plan.crosses_hard_wall(a, a + d))
        })
    });
    g.finish();
}

criterion_group!(odometry, benches);
criterion_main!(odometry);
