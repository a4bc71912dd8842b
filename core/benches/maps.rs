//! Map look-up costs: one (particle, BSSID) Wi-Fi prediction and one magnetic prediction, on
//! maps learned from a simulated 6-minute office survey.
//!
//!     cargo bench -p lodestone-core --bench maps

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use lodestone_core::geometry::Vec2;
use lodestone_core::sim::office::office_plan;
use lodestone_core::sim::{SimConfig, simulate};
use rand::{RngExt, SeedableRng};
use std::hint::black_box;

fn benches(c: &mut Criterion) {
    let plan = office_plan();
    let out = simulate(&plan, &SimConfig { seconds: 360.0, seed: 3, ..SimConfig::default() }).unwrap();
    let maps =
        lodestone_core::phone::PhoneMaps::from_surveys(plan.clone(), &[out.events.as_slice()]).unwrap();
    let (wifi, mag) = (maps.wifi, maps.magnetic.unwrap());
    let b = plan.bounds();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    // Global localization: particles all over the floor. Tracking: a cloud of σ = 3 m.
    let uniform: Vec<Vec2> = (0..1000)
        .map(|_| Vec2::new(rng.random_range(b.min.x..b.max.x), rng.random_range(b.min.y..b.max.y)))
        .collect();
    let gauss = |rng: &mut rand_chacha::ChaCha8Rng| {
        let (u, v): (f64, f64) = (rng.random_range(1e-12..1.0), rng.random_range(0.0..1.0));
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    };
    let cloud: Vec<Vec2> =
        (0..1000).map(|_| Vec2::new(20.0 + 3.0 * gauss(&mut rng), 12.0 + 3.0 * gauss(&mut rng))).collect();
    let fields: Vec<usize> = (0..wifi.fields().len()).collect();
    let mut g = c.benchmark_group("maps");
    for (name, particles) in [("tracking cloud", &cloud), ("uniform over the floor", &uniform)] {
        g.throughput(Throughput::Elements((particles.len() * fields.len()) as u64));
        g.bench_function(format!("wifi predict per (particle, BSSID), {name}"), |bch| {
            bch.iter(|| {
                let mut acc = 0.0;
                for p in particles.iter() {
                    for &k in &fields {
                        let pr = wifi.fields()[k].predict(*p);
                        acc += pr.mean_dbm + pr.var_db2 + pr.p_detect;
                    }
                }
                black_box(acc)
            })
        });
    }
    let particles = &uniform;
    g.throughput(Throughput::Elements(particles.len() as u64));
    g.bench_function("magnetic predict per position (4 components)", |bch| {
        bch.iter(|| {
            let mut acc = 0.0;
            for p in particles.iter() {
                let pr = mag.predict(*p);
                acc += pr.magnitude_ut + pr.field_ut[0];
            }
            black_box(acc)
        })
    });
    g.bench_function("magnetic magnitude per position (what each step reads)", |bch| {
        bch.iter(|| {
            let mut acc = 0.0;
            for p in particles.iter() {
                let (m, v) = mag.magnitude(*p);
                acc += m + v;
            }
            black_box(acc)
        })
    });
    g.bench_function("bssid index lookup (binary search)", |bch| {
        bch.iter(|| {
            let mut n = 0;
            for f in wifi.fields() {
                n += wifi.index_of(black_box(f.bssid)).unwrap_or(0);
            }
            black_box(n)
        })
    });
    g.finish();
}

criterion_group!(maps, benches);
criterion_main!(maps);
