//! How far the scalable Wi-Fi fields (binned data, hyper-parameters fitted on a subset of the
//! bins, quantised grids) are from the exact GP on the raw observations, on a public-dataset
//! floor: for the most observed BSSIDs, the exact GP is fitted on every raw survey observation
//! (hyper-parameters by maximum marginal likelihood) and both are compared at the test walks'
//! observations.
//!
//!     cargo run --release -p lodestone-mapping --example gp_approximation -- ../shared/data/ilc/site1/F1 [N]
use lodestone_core::event::SensorEvent;
use lodestone_core::field::gp::{ExactGp, FitOptions, GpData, MeanMode, SeHyper, fit_hyper};
use lodestone_core::field::wifi::{WifiMapConfig, build_field};
use lodestone_core::geometry::Vec2;
use lodestone_mapping::map::wifi_survey_of;
use std::time::Instant;

fn as_slices(v: &[Vec<SensorEvent>]) -> Vec<&[SensorEvent]> {
    v.iter().map(|e| e.as_slice()).collect()
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let dir = std::path::PathBuf::from(args.get(1).map_or("../shared/data/ilc/site1/F1", |s| s.as_str()));
    let n_bssids: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(20);
    let threads = lodestone_mapping::import::default_threads();
    let (floor, test_events, survey_events) = lodestone_mapping::eval::load_floor_split(&dir, 5, threads)?;
    let survey = wifi_survey_of(&as_slices(&survey_events), threads);
    let test = wifi_survey_of(&as_slices(&test_events), threads);
    let cfg = WifiMapConfig::default();
    let bounds = floor.plan.bounds();
    let mut rows = Vec::new();
    println!(
        "{:<18} {:>5} {:>6} {:>9} {:>9} {:>8} {:>8} {:>8} {:>8}",
        "bssid", "obs", "tests", "ℓ exact", "ℓ ours", "|Δμ| dB", "|Δσ| dB", "rmse ex", "rmse us"
    );
    for b in survey.candidates(cfg.min_observations).into_iter().take(n_bssids) {
        let obs = &survey.observations[&b];
        let Some(tobs) = test.observations.get(&b) else { continue };
        let t0 = Instant::now();
        let ours = build_field(&survey, b, &bounds, &cfg)?;
        let t_ours = t0.elapsed().as_secs_f64();
        let x: Vec<[f64; 2]> = obs.iter().map(|o| o.0).collect();
        let y: Vec<f64> = obs.iter().map(|o| o.1).collect();
        let data = GpData::from_points(&x, &y);
        let (_, v) = data.moments();
        let t1 = Instant::now();
        let start = SeHyper { signal_var: v.max(1.0), length_scale_m: 8.0, noise_var: (v / 4.0).max(1.0) };
        let fit = fit_hyper(
            &data,
            MeanMode::Estimated,
            &FitOptions { bounds: cfg.bounds, starts: vec![start], max_iterations: 100 },
        )?;
        let exact = ExactGp::new(&data, fit.hyper, MeanMode::Estimated)?;
        let t_exact = t1.elapsed().as_secs_f64();
        let q: Vec<[f64; 2]> = tobs.iter().map(|o| o.0).collect();
        let pe = exact.predict_many(&q);
        let (mut dmu, mut dsd, mut se, mut so) = (0.0, 0.0, 0.0, 0.0);
        for ((p, z), (m, var)) in tobs.iter().zip(&pe) {
            let po = ours.predict(Vec2::new(p[0], p[1]));
            dmu += (po.mean_dbm - m).abs();
            dsd += (po.var_db2.sqrt() - (var + fit.hyper.noise_var).sqrt()).abs();
            se += (z - m).powi(2);
            so += (z - po.mean_dbm).powi(2);
        }
        let n = tobs.len() as f64;
        println!(
            "{:<18} {:>5} {:>6} {:>9.2} {:>9.2} {:>8.2} {:>8.2} {:>8.2} {:>8.2}   ({:.3} s vs exact {:.2} s)",
            b.to_string(),
            obs.len(),
            tobs.len(),
            fit.hyper.length_scale_m,
            ours.hyper.length_scale_m,
            dmu / n,
            dsd / n,
            (se / n).sqrt(),
            (so / n).sqrt(),
            t_ours,
            t_exact
        );
        rows.push((n, dmu, dsd, se, so, t_ours, t_exact));
    }
    let tot: f64 = rows.iter().map(|r| r.0).sum();
    println!(
        "all: {} test observations: mean |Δμ| {:.2} dB, mean |Δσ| {:.2} dB; RMSE exact {:.2} dB, ours {:.2} dB; time {:.2} s vs exact {:.1} s",
        tot,
        rows.iter().map(|r| r.1).sum::<f64>() / tot,
        rows.iter().map(|r| r.2).sum::<f64>() / tot,
        (rows.iter().map(|r| r.3).sum::<f64>() / tot).sqrt(),
        (rows.iter().map(|r| r.4).sum::<f64>() / tot).sqrt(),
        rows.iter().map(|r| r.5).sum::<f64>(),
        rows.iter().map(|r| r.6).sum::<f64>()
    );
    Ok(())
}
