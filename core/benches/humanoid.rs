//! One update (a camera frame: odometry, its point percepts and field-line segments) of the
//! humanoid localizers.
//!
//!     cargo bench -p lodestone-core --bench humanoid

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use lodestone_core::humanoid::mht::{MhtConfig, MhtUkf};
use lodestone_core::humanoid::pf::ParticleLocalizer;
use lodestone_core::humanoid::sim::{RunConfig, run};
use lodestone_core::humanoid::{Field, FieldDims};

fn benches(c: &mut Criterion) {
    let field = Field::new(FieldDims::default());
    let (start, frames) = run(&field, &RunConfig { seed: 1, seconds: 30.0, ..RunConfig::default() });
    let mut g = c.benchmark_group("humanoid_update");
    g.throughput(Throughput::Elements(frames.len() as u64));
    g.bench_function("mht-ukf", |b| {
        b.iter(|| {
            let mut f = MhtUkf::new(field.clone(), MhtConfig::default(), start);
            for fr in &frames {
                f.step_with_lines(&fr.odometry, &fr.percepts, &fr.lines);
            }
            f.estimate()
        })
    });
    g.bench_function("pf, 100 particles", |b| {
        b.iter(|| {
            let mut f = ParticleLocalizer::new(field.clone(), 100, start, 1);
            for fr in &frames {
                f.step_with_lines(&fr.odometry, &fr.percepts, &fr.lines);
            }
            f.estimate()
        })
    });
    g.finish();
}

criterion_group!(humanoid, benches);
criterion_main!(humanoid);
