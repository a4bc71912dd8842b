//! A quick look at the conveyor trackers on simulated drives (not the bench): success counts
//! and mean final errors per filter. `NOISE=σ` (moving accelerometer noise, m/s²) and
//! `MOUNT=deg` (largest mounting rotation) change the simulation.
//!
//!     cargo run --release -p lodestone-core --example conveyor_probe -- [RUNS]
use lodestone_core::conveyor::filters::{Kind, prepare, run_kalman, run_pf};
use lodestone_core::conveyor::sim::{DriveConfig, drive};
use lodestone_core::conveyor::{Track, offline};
fn main() {
    let track = Track::table_4_1_loop();
    let runs: u64 = std::env::args().nth(1).map_or(20, |a| a.parse().unwrap());
    let mut tot = std::collections::BTreeMap::<String, (u32, f64)>::new();
    for seed in 0..runs {
        let nm: f64 = std::env::var("NOISE").map_or(1.5, |v| v.parse().unwrap());
        let mr: f64 = std::env::var("MOUNT").map_or(4.0, |v| v.parse().unwrap());
        let d = drive(
            &track,
            &DriveConfig { seed, noise_moving: nm, mounting_rad: mr.to_radians(), ..Default::default() },
        );
        let p = prepare(&d, 10);
        let truth = d.truth.last().unwrap().travelled_m;
        let mut add = |k: String, ok: bool, e: f64| {
            let x = tot.entry(k).or_default();
            x.0 += ok as u32;
            x.1 += e;
        };
        for n in [15usize, 25, 100, 1000] {
            let q2: f64 = std::env::var("Q2").map_or(0.5, |v| v.parse().unwrap());
            let o = run_pf(&track, &p, Kind::Pf2d, n, q2, seed, truth);
            add(format!("pf2d n={n}"), o.success, o.final_error_m);
            let o = run_pf(&track, &p, Kind::Pf3d, n, 0.03, seed, truth);
            add(format!("pf3d n={n}"), o.success, o.final_error_m);
        }
        let o = run_kalman(&track, &p, Kind::Ukf, 0.03, truth);
        add("ukf".into(), o.success, o.final_error_m);
        let o = run_kalman(&track, &p, Kind::Ekf, 0.03, truth);
        add("ekf".into(), o.success, o.final_error_m);
        let f = offline::fit(&track, &p, 5);
        add("offline".into(), (f.final_travelled_m - truth).abs() < 1.0, (f.final_travelled_m - truth).abs());
        add(
            "dead reckoning".into(),
            (f.dead_reckoning_m - truth).abs() < 1.0,
            (f.dead_reckoning_m - truth).abs(),
        );
        if seed == 0 {
            println!(
                "sigma {:.3} blocks {} dist idx {:?} truth {:.2} borders {} yaw {:.3}",
                p.sigma,
                p.z.len(),
                p.disturbance_idx,
                truth,
                f.borders.len(),
                f.yaw_rad
            );
        }
    }
    for (k, (ok, e)) in tot {
        println!("{k:<16} success {:>3}/{runs}  mean final error {:.2} m", ok, e / runs as f64);
    }
}
