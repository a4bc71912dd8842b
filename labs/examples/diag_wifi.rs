//! How much one Wi-Fi scan says about position, on held-out surveys of a public-dataset floor
//! (the surveys of eval-floor's split, every 5th validating, maps from the others — the test
//! walks are never read). Prints the RSSI residual at the true positions (overall, after a
//! per-walk and a per-scan offset), the error of the single-scan maximum-likelihood position
//! on a 2 m grid, and for a range of scan exponents the mean log density of the true position
//! under the tempered one-scan posterior: the exponent that maximises it is the calibrated one.
//! Then the same single-scan error for k-NN on the raw survey fingerprints (site1/F1: 7.2 m
//! mean at k = 3 or 5 against the map's 6.4 m), and the scan correlation ρ
//! (`field::wifi::scan_correlation`'s estimate) held out and in sample, and the calibration of
//! the map's variances: the mean r²/(σ² + EXTRA) of the fresh readings at the true positions,
//! by the map's latent σ there, held out and on the map's own surveys.
//!
//!     cargo run --release -p lodestone-mapping --example diag_wifi -- ../shared/data/ilc/site1/F1
//!
//! Environment: NU, EXTRA (Student-t ν, added variance), SB (σ of a per-scan offset marginalised
//! out, Gaussian), MINR / TOPK (drop weak readings / keep the K strongest), LOCAL (only cells
//! within this many metres of the truth: the posterior as a tracking filter sees it),
//! SURVEY_KEEP=m (maps from every m-th of the other surveys only).
use lodestone_core::event::waypoints_of;
use lodestone_core::event::{SensorEvent, Waypoint};
use lodestone_core::field::survey::Positioning;
use lodestone_core::field::wifi::{WifiSurvey, scan_correlation};
use lodestone_core::geometry::Vec2;
use lodestone_labs::each_wifi_scan;
/// The position at `t` on the straight legs between the taps (`None` outside them).
fn truth_at(wps: &[Waypoint], t: i64) -> Option<Vec2> {
    let k = wps.partition_point(|w| w.t_ns <= t);
    if k == 0 || k == wps.len() {
        return None;
    }
    let (a, b) = (&wps[k - 1], &wps[k]);
    let u = (t - a.t_ns) as f64 / (b.t_ns - a.t_ns) as f64;
    Some(Vec2::new(a.x_m + u * (b.x_m - a.x_m), a.y_m + u * (b.y_m - a.y_m)))
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let dir = std::path::PathBuf::from(&args[1]);
    let threads = lodestone_mapping::import::default_threads();
    let (floor, _, surveys) = lodestone_mapping::eval::load_floor_split(&dir, 5, threads)?;
    let (mut v, mut s) = (Vec::new(), Vec::new());
    for (i, e) in surveys.into_iter().enumerate() {
        if i % 5 == 0 { v.push(e) } else { s.push(e) }
    }
    // `SURVEY_KEEP=m`: the maps from every m-th of the other surveys only (a thin survey).
    if let Some(m) = std::env::var("SURVEY_KEEP").ok().and_then(|m| m.parse::<usize>().ok()) {
        s = s.into_iter().step_by(m.max(1)).collect();
    }
    let refs: Vec<&[SensorEvent]> = s.iter().map(|v| v.as_slice()).collect();
    let (wifi, _, _, _) = lodestone_labs::build_all(&refs, &floor.plan, &Default::default(), threads)?;
    let (mut all, mut walk_means, mut after_walk, mut after_scan) = (vec![], vec![], vec![], vec![]);
    for ev in &v {
        let wps = waypoints_of(ev);
        let truth = |t: i64| truth_at(&wps, t);
        let mut prev = None;
        let mut wr = vec![];
        let mut scans: Vec<Vec<f64>> = vec![];
        for e in ev {
            if let SensorEvent::Wifi(sc) = e {
                let since = prev.unwrap_or(sc.t_ns.saturating_sub(5_000_000_000));
                prev = Some(sc.t_ns);
                let mut sr = vec![];
                for en in &sc.entries {
                    if en.last_seen_ns <= since {
                        continue;
                    }
                    let Some(k) = wifi.index_of(en.bssid) else { continue };
                    let Some(p) = truth(en.last_seen_ns) else { continue };
                    let pr = wifi.fields()[k].predict(p);
                    if pr.p_detect < 0.3 {
                        continue;
                    }
                    let r = en.rssi_dbm as f64 - pr.mean_dbm;
                    sr.push(r);
                }
                wr.extend(sr.iter().copied());
                if !sr.is_empty() {
                    scans.push(sr)
                }
            }
        }
        if wr.len() < 10 {
            continue;
        }
        let m = wr.iter().sum::<f64>() / wr.len() as f64;
        walk_means.push(m);
        all.extend(wr.iter().copied());
        after_walk.extend(wr.iter().map(|r| r - m));
        for sr in &scans {
            let sm = sr.iter().sum::<f64>() / sr.len() as f64;
            after_scan.extend(sr.iter().map(|r| r - sm));
        }
    }
    // Scan-level localisation on a 2 m grid.
    let b = floor.plan.bounds();
    let mut cells = vec![];
    let mut y = b.min.y + 1.0;
    while y < b.max.y {
        let mut x = b.min.x + 1.0;
        while x < b.max.x {
            let p = Vec2::new(x, y);
            if floor.plan.is_inside(p) {
                cells.push(p)
            }
            x += 2.0
        }
        y += 2.0
    }
    let nu: f64 = std::env::var("NU").map(|v| v.parse().unwrap()).unwrap_or(4.0);
    let extra: f64 = std::env::var("EXTRA").map(|v| v.parse().unwrap()).unwrap_or(4.0);
    let minr: f64 = std::env::var("MINR").map(|v| v.parse().unwrap()).unwrap_or(-200.0);
    let topk: usize = std::env::var("TOPK").map(|v| v.parse().unwrap()).unwrap_or(10000);
    let sb2: f64 = std::env::var("SB").map(|v| v.parse::<f64>().unwrap().powi(2)).unwrap_or(0.0);
    let mut errs = vec![];
    let mut nread = 0usize;
    const TEMPERS: [f64; 8] = [0.005, 0.01, 0.02, 0.035, 0.05, 0.1, 0.25, 1.0];
    let (mut lpd, mut spread, mut merr) = ([0.0; 8], [0.0; 8], [0.0; 8]);
    each_wifi_scan(&v, |wps, sc, since| {
        let Some(tp) = truth_at(wps, sc.t_ns) else { return };
        let mut rd: Vec<(usize, f64)> = sc
            .entries
            .iter()
            .filter(|en| en.last_seen_ns > since && en.rssi_dbm as f64 >= minr)
            .filter_map(|en| wifi.index_of(en.bssid).map(|k| (k, en.rssi_dbm as f64)))
            .collect();
        rd.sort_by(|a, b| b.1.total_cmp(&a.1));
        rd.truncate(topk);
        nread += rd.len();
        if rd.is_empty() {
            return;
        }
        let mut best = (f64::NEG_INFINITY, tp);
        let mut lls: Vec<f64> = Vec::with_capacity(cells.len());
        let local: f64 = std::env::var("LOCAL").map_or(1e9, |v| v.parse().unwrap());
        let cells: Vec<Vec2> = cells.iter().copied().filter(|c| c.distance(tp) <= local).collect();
        for &c in &cells {
            let (mut l, mut sr, mut si) = (0.0, 0.0, 0.0);
            for &(k, z) in &rd {
                let pr = wifi.fields()[k].predict(c);
                let var = pr.var_db2 + extra;
                let r = z - pr.mean_dbm;
                if sb2 > 0.0 {
                    let rc = r.clamp(-3.0 * var.sqrt(), 3.0 * var.sqrt());
                    l += pr.p_detect.clamp(0.02, 1.0).ln() - 0.5 * var.ln() - 0.5 * rc * rc / var;
                    sr += rc / var;
                    si += 1.0 / var;
                } else {
                    l += pr.p_detect.clamp(0.02, 1.0).ln()
                        - 0.5 * var.ln()
                        - 0.5 * (nu + 1.0) * (1.0 + r * r / (var * nu)).ln();
                }
            }
            if sb2 > 0.0 {
                l += 0.5 * sr * sr / (1.0 / sb2 + si) - 0.5 * (1.0 + sb2 * si).ln();
            }
            lls.push(l);
            if l > best.0 {
                best = (l, c)
            }
        }
        // truth cell index (nearest cell centre)
        let ti = cells
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.distance(tp).total_cmp(&b.1.distance(tp)))
            .map(|x| x.0)
            .unwrap();
        for (j, &tau) in TEMPERS.iter().enumerate() {
            let m = lls.iter().fold(f64::NEG_INFINITY, |a, &l| a.max(tau * l));
            let z: f64 = lls.iter().map(|&l| (tau * l - m).exp()).sum();
            let lp = tau * lls[ti] - m - z.ln() - (4.0f64).ln();
            let (mut sx, mut sy) = (0.0, 0.0);
            for (c, &l) in cells.iter().zip(&lls) {
                let w = (tau * l - m).exp() / z;
                sx += w * c.x;
                sy += w * c.y;
            }
            let mut sd = 0.0;
            for (c, &l) in cells.iter().zip(&lls) {
                let w = (tau * l - m).exp() / z;
                sd += w * ((c.x - sx).powi(2) + (c.y - sy).powi(2));
            }
            lpd[j] += lp;
            spread[j] += sd;
            merr[j] += (sx - tp.x).powi(2) + (sy - tp.y).powi(2);
        }
        errs.push(((best.1.x - tp.x).powi(2) + (best.1.y - tp.y).powi(2)).sqrt());
    });
    errs.sort_by(f64::total_cmp);
    println!(
        "readings/scan {:.0} n {} mean {:.2} median {:.2} p90 {:.2}",
        nread as f64 / errs.len() as f64,
        errs.len(),
        errs.iter().sum::<f64>() / errs.len() as f64,
        errs[errs.len() / 2],
        errs[errs.len() * 9 / 10]
    );
    for j in 0..8 {
        let n = errs.len() as f64;
        println!(
            "temper {:.3}: mean log density of truth {:.2}  posterior rms spread {:.1} m  rms error of posterior mean {:.1} m",
            TEMPERS[j],
            lpd[j] / n,
            (spread[j] / n).sqrt(),
            (merr[j] / n).sqrt()
        );
    }
    // k-NN on the raw survey fingerprints (fresh readings of each scan at the scan's
    // interpolated truth), against the map's maximum likelihood above.
    let prints = |walks: &[Vec<SensorEvent>]| {
        let mut out: Vec<(Vec2, std::collections::HashMap<u64, f64>)> = vec![];
        each_wifi_scan(walks, |wps, sc, since| {
            let Some(tp) = truth_at(wps, sc.t_ns) else { return };
            let m: std::collections::HashMap<u64, f64> = sc
                .entries
                .iter()
                .filter(|en| en.last_seen_ns > since)
                .map(|en| (en.bssid.0, en.rssi_dbm as f64))
                .collect();
            if !m.is_empty() {
                out.push((tp, m));
            }
        });
        out
    };
    let (train, val) = (prints(&s), prints(&v));
    let floor_dbm = -100.0;
    for kk in [1usize, 3, 5, 10] {
        let mut ke = vec![];
        for (tp, m) in &val {
            let mut d: Vec<(f64, Vec2)> = train
                .iter()
                .map(|(p, t)| {
                    let mut s2 = 0.0;
                    for (b, z) in m {
                        let o = t.get(b).copied().unwrap_or(floor_dbm);
                        s2 += (z - o) * (z - o);
                    }
                    for (b, o) in t {
                        if !m.contains_key(b) {
                            s2 += (o - floor_dbm) * (o - floor_dbm);
                        }
                    }
                    (s2, *p)
                })
                .collect();
            d.sort_by(|a, b| a.0.total_cmp(&b.0));
            let n = kk.min(d.len());
            let (sx, sy) = d[..n].iter().fold((0.0, 0.0), |a, x| (a.0 + x.1.x, a.1 + x.1.y));
            ke.push(((sx / n as f64 - tp.x).powi(2) + (sy / n as f64 - tp.y).powi(2)).sqrt());
        }
        ke.sort_by(f64::total_cmp);
        println!(
            "kNN k={kk}: n {} mean {:.2} median {:.2} p90 {:.2}",
            ke.len(),
            ke.iter().sum::<f64>() / ke.len() as f64,
            ke[ke.len() / 2],
            ke[ke.len() * 9 / 10]
        );
    }
    // The scan correlation, by the estimate the map builder stores
    // (`field::wifi::scan_correlation`, on the surveys positioned as the builder positions
    // them): against the held-out map, and in sample against a map of every survey.
    let survey_of = |walks: &[Vec<SensorEvent>]| {
        let refs: Vec<&[SensorEvent]> = walks.iter().map(|w| w.as_slice()).collect();
        let tracks = lodestone_core::bundle::build::position_surveys(
            &refs,
            Positioning::Odometry,
            &lodestone_core::exec::Threads(threads),
            &lodestone_core::exec::Silent,
        );
        WifiSurvey::from_logs(&refs, &tracks)
    };
    let (held_out, rest) = (survey_of(&v), survey_of(&s));
    let all_refs: Vec<&[SensorEvent]> = s.iter().chain(&v).map(|w| w.as_slice()).collect();
    let (wifi_all, _, _, _) =
        lodestone_labs::build_all(&all_refs, &floor.plan, &Default::default(), threads)?;
    let f = |r: Option<f64>| r.map_or("-".to_string(), |r| format!("{r:.3}"));
    println!(
        "scan correlation rho: held out {}, the map's own surveys {}; with a map of every survey: in sample {} (the same walks), {} (the map's other walks)",
        f(scan_correlation(&wifi, &held_out, extra)),
        f(scan_correlation(&wifi, &rest, extra)),
        f(scan_correlation(&wifi_all, &held_out, extra)),
        f(scan_correlation(&wifi_all, &rest, extra))
    );
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    println!(
        "readings {} rms {:.2} | walk means {:?} | rms after walk offset {:.2} after scan offset {:.2}",
        all.len(),
        rms(&all),
        walk_means.iter().map(|m| (m * 10.0).round() / 10.0).collect::<Vec<_>>(),
        rms(&after_walk),
        rms(&after_scan)
    );
    // Calibration of the map's variances: mean squared standardised residual r² / (var +
    // EXTRA) of the fresh readings at the true positions (1 if the variances are right), by
    // the map's latent standard deviation there, on held-out walks and on the map's own.
    let calib = |walks: &[Vec<SensorEvent>]| {
        const EDGES: [f64; 5] = [2.0, 4.0, 6.0, 8.0, f64::INFINITY];
        let mut bins = [(0usize, 0.0f64, 0.0f64); 5];
        each_wifi_scan(walks, |wps, sc, since| {
            for en in sc.entries.iter().filter(|en| en.last_seen_ns > since) {
                let (Some(k), Some(p)) = (wifi.index_of(en.bssid), truth_at(wps, en.last_seen_ns)) else {
                    continue;
                };
                let f = &wifi.fields()[k];
                let pr = f.predict(p);
                if pr.p_detect < 0.3 {
                    continue;
                }
                let latent = (pr.var_db2 - f.hyper.noise_var).max(0.0).sqrt();
                let r = en.rssi_dbm as f64 - pr.mean_dbm;
                let b = EDGES.iter().position(|&e| latent < e).unwrap_or(4);
                bins[b].0 += 1;
                bins[b].1 += r * r / (pr.var_db2 + extra);
                bins[b].2 += pr.var_db2 + extra;
            }
        });
        let n: usize = bins.iter().map(|b| b.0).sum();
        let z: f64 = bins.iter().map(|b| b.1).sum();
        let mut out = format!("all {:.2} (n {n})", z / n.max(1) as f64);
        for (e, b) in EDGES.iter().zip(&bins) {
            if b.0 > 0 {
                out += &format!(
                    " | latent sd < {e}: {:.2} (n {}, mean var {:.1})",
                    b.1 / b.0 as f64,
                    b.0,
                    b.2 / b.0 as f64
                );
            }
        }
        out
    };
    println!("r^2/var held out: {}", calib(&v));
    println!("r^2/var own surveys: {}", calib(&s));
    Ok(())
}
