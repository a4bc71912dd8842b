//! Diagnostic: how well does the gait odometry measure the survey walks' legs (tap to tap)?
//! Never an evaluation: it reads the surveys of the eval-floor split only.
//!
//!     cargo run --release -p lodestone-mapping --example diag_legs -- ../shared/data/ilc/site1/F1
//!
//! For every leg of at least 2 m it compares the odometry's path length (constant stride, each
//! walk scaled by its own total so that the walker's stride drops out) with the taps' straight
//! distance, binned by leg length. A residual that grows with the leg is a stride error; one
//! that stays put is a per-leg error (where the taps are, when they were pressed, how the walker
//! stopped and turned at them). It also prints, within each walk, the correlation of each leg's
//! mean cadence with its true speed (legs ≥ 4 m): positive if the cadence carries speed, and
//! how the walkers move around a tap: the median spread of the accelerometer magnitude over
//! half-second windows at offsets from each tap (the walks' first and last taps left out).
use lodestone_core::event::waypoints_of;
use lodestone_core::gait::track::{StepModel, dead_reckoning as run_odometry};

/// One leg: truth distance (m), odometry path length (m), duration (s), mean cadence (Hz).
struct Leg {
    truth_m: f64,
    path_m: f64,
    secs: f64,
    hz: f64,
}

fn correlation(pairs: &[(f64, f64)]) -> f64 {
    let (sxy, sxx, syy) =
        pairs.iter().fold((0.0, 0.0, 0.0), |(a, b, c), &(x, y)| (a + x * y, b + x * x, c + y * y));
    sxy / (sxx * syy).sqrt()
}

fn main() -> anyhow::Result<()> {
    let dir = std::path::PathBuf::from(std::env::args().nth(1).expect("floor dir"));
    let threads = lodestone_mapping::import::default_threads();
    let (_floor, _test, surveys) = lodestone_mapping::eval::load_floor_split(&dir, 5, threads)?;
    let model = StepModel { cadence_weight: 0.0, ..StepModel::DEFAULT };
    let mut residuals: Vec<(f64, f64)> = Vec::new();
    let mut cadence_speed: Vec<(f64, f64)> = Vec::new();
    // Offsets (half seconds) from a tap: the spreads seen there.
    let offsets: Vec<i64> = (-4..=4).collect();
    let mut spread_at: Vec<Vec<f64>> = vec![Vec::new(); offsets.len()];
    for ev in &surveys {
        let wps = waypoints_of(ev);
        let accel: Vec<(i64, f64)> = ev
            .iter()
            .filter_map(|e| match e {
                lodestone_core::event::SensorEvent::Accel(a) => {
                    Some((a.t_ns, ((a.x * a.x + a.y * a.y + a.z * a.z) as f64).sqrt()))
                }
                _ => None,
            })
            .collect();
        for w in wps.iter().skip(1).take(wps.len().saturating_sub(2)) {
            for (k, out) in offsets.iter().zip(spread_at.iter_mut()) {
                let c = w.t_ns + k * 500_000_000;
                let (a, b) = (
                    accel.partition_point(|s| s.0 < c - 250_000_000),
                    accel.partition_point(|s| s.0 < c + 250_000_000),
                );
                if b - a > 5 {
                    let n = (b - a) as f64;
                    let m = accel[a..b].iter().map(|s| s.1).sum::<f64>() / n;
                    out.push((accel[a..b].iter().map(|s| (s.1 - m) * (s.1 - m)).sum::<f64>() / n).sqrt());
                }
            }
        }
        let Some(first) = wps.first() else { continue };
        let steps = run_odometry(ev, first, &model).steps;
        let legs: Vec<Leg> = wps
            .windows(2)
            .map(|w| {
                let on: Vec<_> = steps.iter().filter(|s| s.t_ns > w[0].t_ns && s.t_ns <= w[1].t_ns).collect();
                Leg {
                    truth_m: (w[1].x_m - w[0].x_m).hypot(w[1].y_m - w[0].y_m),
                    path_m: on.iter().map(|s| s.length_m).sum(),
                    secs: (w[1].t_ns - w[0].t_ns) as f64 * 1e-9,
                    hz: if on.is_empty() {
                        0.0
                    } else {
                        on.iter().map(|s| s.step_hz).sum::<f64>() / on.len() as f64
                    },
                }
            })
            .filter(|l| l.truth_m >= 2.0 && l.path_m > 0.0)
            .collect();
        if legs.len() < 3 {
            continue;
        }
        let scale = legs.iter().map(|l| l.truth_m).sum::<f64>() / legs.iter().map(|l| l.path_m).sum::<f64>();
        residuals.extend(legs.iter().map(|l| (l.truth_m, l.path_m * scale - l.truth_m)));
        let long: Vec<&Leg> = legs.iter().filter(|l| l.truth_m >= 4.0 && l.secs > 0.0).collect();
        if long.len() >= 3 {
            let n = long.len() as f64;
            let (mh, mv) = (
                long.iter().map(|l| l.hz).sum::<f64>() / n,
                long.iter().map(|l| l.truth_m / l.secs).sum::<f64>() / n,
            );
            cadence_speed.extend(long.iter().map(|l| (l.hz - mh, l.truth_m / l.secs - mv)));
        }
    }
    println!("leg length   legs   RMS (path - truth)   mean");
    for (lo, hi) in [(2.0, 4.0), (4.0, 6.0), (6.0, 8.0), (8.0, 10.0), (10.0, 12.0), (12.0, 40.0)] {
        let bin: Vec<f64> = residuals.iter().filter(|r| r.0 >= lo && r.0 < hi).map(|r| r.1).collect();
        if bin.is_empty() {
            continue;
        }
        let n = bin.len() as f64;
        let rms = (bin.iter().map(|r| r * r).sum::<f64>() / n).sqrt();
        println!("{lo:4.0}-{hi:<4.0} m {:7} {rms:14.2} m {:9.2} m", bin.len(), bin.iter().sum::<f64>() / n);
    }
    println!(
        "within-walk correlation of cadence with true speed (legs >= 4 m): {:.3} over {} legs",
        correlation(&cadence_speed),
        cadence_speed.len()
    );
    println!("accelerometer magnitude spread around a tap (median over taps, 0.5 s windows):");
    for (k, mut v) in offsets.iter().zip(spread_at) {
        v.sort_by(f64::total_cmp);
        if let Some(m) = v.get(v.len() / 2) {
            println!("  {:+.1} s  {m:.2} m/s²  ({} taps)", *k as f64 * 0.5, v.len());
        }
    }
    Ok(())
}
