//! Conveyor trackers: the cost of one filter update (predict + measurement + resampling when
//! due), measured over 100 consecutive updates of a simulated drive (criterion reports the
//! time per update through the throughput setting).
//!
//!     cargo bench -p lodestone-core --bench conveyor

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use lodestone_core::conveyor::Track;
use lodestone_core::conveyor::filters::{Kind, prepare, run_kalman, run_pf};
use lodestone_core::conveyor::sim::{DriveConfig, drive};

fn benches(c: &mut Criterion) {
    let track = Track::table_4_1_loop();
    let d = drive(&track, &DriveConfig { seed: 1, ..DriveConfig::default() });
    let mut p = prepare(&d, 10);
    // 100 updates from the moving part of the drive.
    p.z = p.z[300..400].to_vec();
    p.disturbance_idx = None;
    let mut g = c.benchmark_group("conveyor_update");
    g.throughput(Throughput::Elements(p.z.len() as u64));
    for n in [25usize, 1000] {
        g.bench_function(format!("pf2d, {n} particles"), |b| {
            b.iter(|| run_pf(&track, &p, Kind::Pf2d, n, 0.5, 1, 0.0))
        });
        g.bench_function(format!("pf3d, {n} particles"), |b| {
            b.iter(|| run_pf(&track, &p, Kind::Pf3d, n, 0.03, 1, 0.0))
        });
    }
    g.bench_function("ukf", |b| b.iter(|| run_kalman(&track, &p, Kind::Ukf, 0.03, 0.0)));
    g.bench_function("ekf", |b| b.iter(|| run_kalman(&track, &p, Kind::Ekf, 0.03, 0.0)));
    g.finish();
}

criterion_group!(conveyor, benches);
criterion_main!(conveyor);
