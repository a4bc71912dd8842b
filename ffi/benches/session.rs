//! The Rust side of the SDK's sensor paths, without any foreign-language crossing: what one
//! accelerometer sample costs inside `PositioningSession` (validation, time ordering, gait
//! odometry; no start position, so the particle filter is idle), pushed one by one and in
//! batches of 64. The Kotlin benchmark (scripts/bench-bindings.sh) measures the same work
//! through uniffi and JNI; the difference is the crossing.
//!
//!     cargo bench -p lodestone-ffi --bench session

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use lodestone_ffi::{PositioningSession, session::session_config_default};
use std::sync::Arc;

fn office_bundle() -> Vec<u8> {
    let plan = lodestone_core::sim::office::office_plan();
    let survey = lodestone_core::sim::simulate(
        &plan,
        &lodestone_core::sim::SimConfig { seconds: 120.0, seed: 3, ..Default::default() },
    )
    .unwrap();
    let maps = lodestone_core::bundle::build::build_maps(
        &[survey.events.as_slice()],
        &plan,
        &Default::default(),
        &lodestone_core::exec::Threads::all_cores(),
        &lodestone_core::exec::Silent,
    )
    .unwrap();
    lodestone_core::bundle::MapBundle {
        plan,
        wifi: maps.wifi,
        magnetic: maps.magnetic,
        walkable: Some(maps.walkable),
        provenance: Default::default(),
    }
    .encode()
}

fn benches(c: &mut Criterion) {
    let bundle = office_bundle();
    let n = 6400usize;
    let t: Vec<i64> = (0..n as i64).map(|i| 1_000_000_000 + i * 5_000_000).collect();
    let v: Vec<f32> = (0..3 * n)
        .map(|i| {
            let s = (i / 3) as f64 * 0.005;
            match i % 3 {
                0 => (0.3 * (2.0 * std::f64::consts::PI * 0.9 * s).sin()) as f32,
                1 => (0.8 * (2.0 * std::f64::consts::PI * 1.8 * s).sin()) as f32,
                _ => (9.81 + 1.5 * (2.0 * std::f64::consts::PI * 1.8 * s).sin()) as f32,
            }
        })
        .collect();
    let fresh = || -> Arc<PositioningSession> {
        PositioningSession::new(bundle.clone(), session_config_default()).unwrap()
    };
    let mut g = c.benchmark_group("sdk_accel_6400_samples");
    g.throughput(Throughput::Elements(n as u64));
    g.sample_size(20);
    g.bench_function("one push per sample", |b| {
        b.iter_batched(
            fresh,
            |s| {
                for i in 0..n {
                    s.push_accelerometer(t[i], v[3 * i], v[3 * i + 1], v[3 * i + 2]).unwrap();
                }
            },
            BatchSize::LargeInput,
        )
    });
    g.bench_function("batches of 64", |b| {
        b.iter_batched(
            fresh,
            |s| {
                for a in (0..n).step_by(64) {
                    s.push_imu_batch(1, t[a..a + 64].to_vec(), v[3 * a..3 * a + 192].to_vec()).unwrap();
                }
            },
            BatchSize::LargeInput,
        )
    });
    g.finish();
}

criterion_group!(session, benches);
criterion_main!(session);
