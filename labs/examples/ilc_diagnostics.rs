//! Diagnostics of the odometry on the public data: heading against the OS rotation vector,
//! the forward/vertical phase relation, yaw tracking on one trace, distance consistency and
//! step counts against the baseline. They print; nothing is asserted.
//!
//!     cargo run --release -p lodestone-tests --example ilc_diagnostics [NAME]
//!
//! (`TRACE=<id>` picks the trace of `yaw_vs_os_on_one_trace`, `MAGN=<rad>` its magnetic noise.)

use lodestone_core::gait::track::{StepModel, dead_reckoning as run_odometry};
use lodestone_core::ilc;

fn heading_vs_os_histogram() {
    let Some(floor) = lodestone_tests::ilc_floor_or_skip("heading_vs_os_histogram") else { return };
    let mut hist = [0usize; 12];
    for p in ilc::list_traces(&floor).unwrap().iter().step_by(3) {
        let t = ilc::read_trace(p).unwrap();
        let wps = t.waypoints();
        let track = run_odometry(&t.events, &wps[0], &StepModel::DEFAULT);
        let mut local = [0usize; 12];
        for d in &track.os_heading_diff_rad {
            let deg = d.to_degrees().rem_euclid(360.0);
            hist[(deg / 30.0) as usize % 12] += 1;
            local[(deg / 30.0) as usize % 12] += 1;
        }
        println!("{} steps {} {:?}", t.id, track.steps.len(), local);
    }
    println!("all {:?}", hist);
}

fn forward_phase_histogram() {
    use lodestone_core::event::SensorEvent;
    use lodestone_core::gait::{GaitConfig, GaitOdometry};
    use lodestone_core::orientation::OrientationConfig;
    let Some(floor) = lodestone_tests::ilc_floor_or_skip("forward_phase_histogram") else { return };
    let mut hist = [0usize; 12];
    let mut ratio = Vec::new();
    for p in ilc::list_traces(&floor).unwrap().iter().step_by(2) {
        let t = ilc::read_trace(p).unwrap();
        let mut odo = GaitOdometry::new(GaitConfig::default(), OrientationConfig::default());
        let mut os = None;
        for e in &t.events {
            if let SensorEvent::RotationVector(r) = e {
                os = lodestone_core::pdr::device_y_heading(r.quaternion_wxyz());
            }
            if odo.push(e).is_some()
                && let (Some(h), Some((ph, r))) = (os, os.and_then(|h| odo.phase_along(h)))
            {
                let _ = h;
                hist[(ph.to_degrees().rem_euclid(360.0) / 30.0) as usize % 12] += 1;
                ratio.push(r);
            }
        }
    }
    ratio.sort_by(f64::total_cmp);
    println!("phase of forward (OS heading) vs vertical, 30° bins from 0: {:?}", hist);
    println!("forward/vertical amplitude ratio median {:.2}", ratio[ratio.len() / 2]);
}

fn motion_on_a_quiet_trace() {
    use lodestone_core::event::SensorEvent;
    use lodestone_core::gait::{GaitConfig, GaitOdometry};
    use lodestone_core::orientation::OrientationConfig;
    let Some(floor) = lodestone_tests::ilc_floor_or_skip("motion") else { return };
    let p = floor.join("path_data_files/5dd9e7c59191710006b57065.txt.gz");
    let t = ilc::read_trace(&p).unwrap();
    let mut odo = GaitOdometry::new(GaitConfig::default(), OrientationConfig::default());
    let mut n = 0;
    for e in &t.events {
        odo.push(e);
        if let SensorEvent::Accel(a) = e {
            n += 1;
            if n % 25 == 0 {
                println!(
                    "{} {:?} {:?} {:?}",
                    a.t_ns / 1_000_000 % 100_000,
                    odo.motion(),
                    odo.debug_spectrum(),
                    odo.orientation().stats()
                );
            }
        }
    }
}

fn yaw_vs_os_on_one_trace() {
    use lodestone_core::event::SensorEvent;
    use lodestone_core::orientation::{OrientationConfig, OrientationFilter};
    let Some(floor) = lodestone_tests::ilc_floor_or_skip("yaw") else { return };
    let id = std::env::var("TRACE").unwrap_or("5dd9e7c1c5b77e0006b17333".into());
    let t = ilc::read_trace(&floor.join(format!("path_data_files/{id}.txt.gz"))).unwrap();
    let noise: f64 = std::env::var("MAGN").ok().and_then(|v| v.parse().ok()).unwrap_or(0.35);
    let mut f = OrientationFilter::new(OrientationConfig {
        mag_heading_noise: noise,
        ..OrientationConfig::default()
    });
    let mut os = None;
    let mut n = 0;
    for e in &t.events {
        if let SensorEvent::RotationVector(r) = e {
            os = lodestone_core::pdr::device_y_heading(r.quaternion_wxyz());
        }
        f.push(e);
        if let SensorEvent::Mag(m) = e {
            n += 1;
            if n % 50 == 0 {
                let q = f.attitude();
                let y = q * nalgebra::Vector3::y();
                let ours = y.y.atan2(y.x).to_degrees();
                let b = q * nalgebra::Vector3::new(m.x as f64, m.y as f64, m.z as f64);
                println!(
                    "{:>3} ours {:>6.0} os {:>6.0} yaw_sd {:>5.1} |B| {:>5.1} incl {:>5.1} ref {:?} gated {} bias {:.3?}",
                    n / 50,
                    ours,
                    os.unwrap_or(f64::NAN).to_degrees(),
                    f.yaw_std().to_degrees(),
                    b.norm(),
                    (-b.z / b.norm()).asin().to_degrees(),
                    f.reference_field().map(|(m, i)| (m.round(), i.to_degrees().round())),
                    f.stats().mag_gated,
                    f.gyro_bias().as_slice()
                );
            }
        }
    }
}

fn distance_consistency() {
    let run_pdr = lodestone_core::pdr::BaselinePdr::replay;
    let Some(floor) = lodestone_tests::ilc_floor_or_skip("distance") else { return };
    let (mut ours, mut base) = (Vec::new(), Vec::new());
    for p in ilc::list_traces(&floor).unwrap() {
        let t = ilc::read_trace(&p).unwrap();
        let wps = t.waypoints();
        if wps.len() < 3 {
            continue;
        }
        let truth: f64 = wps
            .windows(2)
            .map(|w| ((w[1].x_m - w[0].x_m).powi(2) + (w[1].y_m - w[0].y_m).powi(2)).sqrt())
            .sum();
        let t_end = wps.last().unwrap().t_ns;
        let track = run_odometry(&t.events, &wps[0], &StepModel::DEFAULT);
        let d_ours: f64 = track
            .steps
            .iter()
            .filter(|s| s.t_ns <= t_end)
            .map(|s| s.length_m * s.steps as f64 / s.steps.max(1) as f64)
            .sum();
        let b = run_pdr(&t.events, &wps[0]);
        let d_base = b.iter().filter(|e| e.t_ns <= t_end).count().saturating_sub(1) as f64 * 0.7;
        ours.push(truth / d_ours);
        base.push(truth / d_base);
    }
    let stats = |v: &mut Vec<f64>| {
        v.retain(|x| x.is_finite());
        v.sort_by(f64::total_cmp);
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
        (m, sd, v[v.len() / 10], v[v.len() * 9 / 10])
    };
    println!("truth/odometry distance ratio: ours {:?}  baseline {:?}", stats(&mut ours), stats(&mut base));
}

fn step_counts_per_trace() {
    let run_pdr = lodestone_core::pdr::BaselinePdr::replay;
    let Some(floor) = lodestone_tests::ilc_floor_or_skip("steps") else { return };
    for p in ilc::list_traces(&floor).unwrap().iter().step_by(4) {
        let t = ilc::read_trace(p).unwrap();
        let wps = t.waypoints();
        let track = run_odometry(&t.events, &wps[0], &StepModel::DEFAULT);
        let n_ours: u32 = track.steps.iter().map(|s| s.steps).sum();
        let fs: Vec<f64> = track.steps.iter().map(|s| s.step_hz).collect();
        let fmean = fs.iter().sum::<f64>() / fs.len().max(1) as f64;
        let n_base = run_pdr(&t.events, &wps[0]).len() - 1;
        let dur = (wps.last().unwrap().t_ns - wps[0].t_ns) as f64 * 1e-9;
        println!(
            "{} dur {:5.1}s ours {:4} base {:4} f {:.2} onsets {}",
            t.id,
            dur,
            n_ours,
            n_base,
            fmean,
            track.steps.iter().filter(|s| s.steps > 1).count()
        );
    }
}

fn main() {
    let only = std::env::args().nth(1);
    let all: [(&str, fn()); 6] = [
        ("heading_vs_os_histogram", heading_vs_os_histogram),
        ("forward_phase_histogram", forward_phase_histogram),
        ("motion_on_a_quiet_trace", motion_on_a_quiet_trace),
        ("yaw_vs_os_on_one_trace", yaw_vs_os_on_one_trace),
        ("distance_consistency", distance_consistency),
        ("step_counts_per_trace", step_counts_per_trace),
    ];
    for (name, f) in all {
        if only.as_deref().is_none_or(|o| o == name) {
            println!("== {name}");
            f();
        }
    }
}
