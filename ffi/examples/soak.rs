//! The long soak: `cargo run --release -p lodestone-ffi --features testing --example soak -- --hours 24
//! [--particles N] [--seed S] [--json OUT]`. Prints one line per simulated hour (and the last
//! chunk): events, positions, NaN positions, events/s, peak and current RSS.

use lodestone_ffi::soak::{SoakConfig, office_bundle, run_soak};

fn main() {
    let mut cfg = SoakConfig::default();
    let mut json: Option<String> = None;
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut i = 0;
    while i < args.len() {
        let v = args.get(i + 1).cloned().unwrap_or_default();
        match args[i].as_str() {
            "--hours" => cfg.hours = v.parse().expect("--hours H"),
            "--particles" => cfg.particles = v.parse().expect("--particles N"),
            "--seed" => cfg.seed = v.parse().expect("--seed S"),
            "--json" => json = Some(v),
            other => panic!("unknown argument {other} (--hours, --particles, --seed, --json)"),
        }
        i += 2;
    }
    let bundle = office_bundle().expect("office map");
    println!("soak: {} h simulated through PositioningSession, {} particles", cfg.hours, cfg.particles);
    let per_hour = (3600.0 / cfg.chunk_s).round() as usize;
    let mut k = 0usize;
    let samples = run_soak(&cfg, &bundle, |s| {
        k += 1;
        if k.is_multiple_of(per_hour.max(1)) || s.sim_hours >= cfg.hours {
            println!(
                "{:>6.2} h sim  {:>7.0} s wall  events {:>10}  positions {:>8}  NaN {}  refused {}  {:>8.0} events/s  peak RSS {} KiB  RSS {} KiB  held {}",
                s.sim_hours,
                s.wall_s,
                s.events,
                s.positions,
                s.non_finite_positions,
                s.refused,
                s.chunk_events_per_s,
                s.peak_rss_kib.map_or("-".into(), |v| v.to_string()),
                s.rss_kib.map_or("-".into(), |v| v.to_string()),
                s.buffered
            );
        }
    })
    .expect("soak");
    if let Some(p) = json {
        std::fs::write(&p, serde_json::to_string_pretty(&samples).unwrap()).expect("write --json");
    }
}
