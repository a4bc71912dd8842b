//! Does the walker's body shadow Wi-Fi? On held-out surveys of a public-dataset floor (the
//! surveys of eval-floor's split, every 5th validating, maps from the others), each fresh
//! reading's residual against the map at the true position, regressed on c = cos(h − β): h the
//! walking direction (the tapped leg's), β the bearing from the position to the field's peak
//! (its strongest mapped mean, a stand-in for the access point). Prints the slope and the RMS
//! before and after, held out and in sample, by distance to the peak.
//!
//!     cargo run --release -p lodestone-mapping --example diag_shadow -- ../shared/data/ilc/site1/F1
use lodestone_core::event::{SensorEvent, Waypoint};
use lodestone_core::geometry::Vec2;
use lodestone_labs::each_wifi_scan;

/// Position and walking direction at `t` on the straight legs between the taps.
fn truth_at(wps: &[Waypoint], t: i64) -> Option<(Vec2, f64)> {
    let k = wps.partition_point(|w| w.t_ns <= t);
    if k == 0 || k == wps.len() {
        return None;
    }
    let (a, b) = (&wps[k - 1], &wps[k]);
    let (dx, dy) = (b.x_m - a.x_m, b.y_m - a.y_m);
    if dx.hypot(dy) < 3.0 {
        return None;
    }
    let u = (t - a.t_ns) as f64 / (b.t_ns - a.t_ns) as f64;
    Some((Vec2::new(a.x_m + u * dx, a.y_m + u * dy), dy.atan2(dx)))
}

struct Fit {
    n: f64,
    sc: f64,
    scc: f64,
    sr: f64,
    srr: f64,
    src: f64,
}

impl Fit {
    fn new() -> Fit {
        Fit { n: 0.0, sc: 0.0, scc: 0.0, sr: 0.0, srr: 0.0, src: 0.0 }
    }
    fn add(&mut self, r: f64, c: f64) {
        self.n += 1.0;
        self.sc += c;
        self.scc += c * c;
        self.sr += r;
        self.srr += r * r;
        self.src += r * c;
    }
    /// Least-squares slope of r on c (with intercept).
    fn slope(&self) -> f64 {
        let cov = self.src / self.n - self.sr / self.n * self.sc / self.n;
        let var = self.scc / self.n - (self.sc / self.n).powi(2);
        cov / var
    }
    /// RMS of r, and of r − k·c.
    fn rms(&self, k: f64) -> (f64, f64) {
        let a = self.srr / self.n;
        let b = (self.srr - 2.0 * k * self.src + k * k * self.scc) / self.n;
        (a.sqrt(), b.sqrt())
    }
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let dir = std::path::PathBuf::from(&args[1]);
    let threads = lodestone_mapping::import::default_threads();
    let (floor, _, surveys) = lodestone_mapping::eval::load_floor_split(&dir, 5, threads)?;
    let fold: usize = std::env::var("FOLD").map_or(0, |v| v.parse().unwrap());
    let (mut v, mut s) = (Vec::new(), Vec::new());
    for (i, e) in surveys.into_iter().enumerate() {
        if i % 5 == fold { v.push(e) } else { s.push(e) }
    }
    let refs: Vec<&[SensorEvent]> = s.iter().map(|v| v.as_slice()).collect();
    let (wifi, _, _, _) = lodestone_labs::build_all(&refs, &floor.plan, &Default::default(), threads)?;
    let b = floor.plan.bounds();
    let mut nodes = vec![];
    let mut y = b.min.y + 1.0;
    while y < b.max.y {
        let mut x = b.min.x + 1.0;
        while x < b.max.x {
            nodes.push(Vec2::new(x, y));
            x += 2.0
        }
        y += 2.0
    }
    let peaks: Vec<Vec2> = wifi
        .fields()
        .iter()
        .map(|f| {
            let mut best = (f64::NEG_INFINITY, nodes[0]);
            for &p in &nodes {
                let pr = f.predict(p);
                if pr.p_detect > 0.5 && pr.mean_dbm > best.0 {
                    best = (pr.mean_dbm, p)
                }
            }
            best.1
        })
        .collect();
    const BANDS: [f64; 5] = [5.0, 10.0, 20.0, 40.0, 1e9];
    for (name, walks) in [("held out", &v), ("in sample", &s)] {
        let mut fits: Vec<Fit> = BANDS.iter().map(|_| Fit::new()).collect();
        let mut all = Fit::new();
        each_wifi_scan(walks, |wps, sc, since| {
            for en in &sc.entries {
                if en.last_seen_ns <= since {
                    continue;
                }
                let Some(k) = wifi.index_of(en.bssid) else { continue };
                let Some((p, h)) = truth_at(wps, en.last_seen_ns) else { continue };
                let pr = wifi.fields()[k].predict(p);
                if pr.p_detect < 0.3 {
                    continue;
                }
                let r = en.rssi_dbm as f64 - pr.mean_dbm;
                let d = peaks[k] - p;
                let dist = d.x.hypot(d.y);
                let c = (h - d.y.atan2(d.x)).cos();
                let band = BANDS.iter().position(|&m| dist < m).unwrap();
                fits[band].add(r, c);
                all.add(r, c);
            }
        });
        let k = all.slope();
        let (r0, r1) = all.rms(k);
        println!("{name}: {} readings, slope {k:.2} dB, RMS {r0:.2} -> {r1:.2} dB", all.n);
        for (m, f) in BANDS.iter().zip(&fits) {
            if f.n < 10.0 {
                continue;
            }
            let k = f.slope();
            let (r0, r1) = f.rms(k);
            println!("  peak within {m:>4} m: {:>7} readings, slope {k:.2} dB, RMS {r0:.2} -> {r1:.2}", f.n);
        }
    }
    // Single-scan maximum likelihood on the 2 m grid, with the shadow term k·c added to the
    // map's mean (c from the true walking direction), held out: error and along-track offset.
    let cells: Vec<Vec2> = nodes.iter().copied().filter(|&p| floor.plan.is_inside(p)).collect();
    let (nu, extra) = (4.0f64, 4.0f64);
    for kk in [0.0, 1.5, 3.0, 4.5] {
        let (mut n, mut err, mut along, mut cross) = (0.0, 0.0, 0.0, 0.0);
        each_wifi_scan(&v, |wps, sc, since| {
            let Some((tp, h)) = truth_at(wps, sc.t_ns) else { return };
            let rd: Vec<(usize, f64)> = sc
                .entries
                .iter()
                .filter(|en| en.last_seen_ns > since)
                .filter_map(|en| wifi.index_of(en.bssid).map(|k| (k, en.rssi_dbm as f64)))
                .collect();
            if rd.len() < 3 {
                return;
            }
            let (uh, vh) = (h.cos(), h.sin());
            let mut best = (f64::NEG_INFINITY, tp);
            for &c in &cells {
                let mut l = 0.0;
                for &(k, z) in &rd {
                    let pr = wifi.fields()[k].predict(c);
                    let d = peaks[k] - c;
                    let dn = d.x.hypot(d.y).max(1.0);
                    let cs = (uh * d.x + vh * d.y) / dn;
                    let var = pr.var_db2 + extra;
                    let r = z - pr.mean_dbm - kk * cs;
                    l += pr.p_detect.clamp(0.02, 1.0).ln()
                        - 0.5 * var.ln()
                        - 0.5 * (nu + 1.0) * (1.0 + r * r / (var * nu)).ln();
                }
                if l > best.0 {
                    best = (l, c)
                }
            }
            let d = best.1 - tp;
            n += 1.0;
            err += d.x.hypot(d.y);
            along += d.x * uh + d.y * vh;
            cross += (-d.x * vh + d.y * uh).abs();
        });
        println!(
            "k {kk}: {n} scans, ML error {:.2} m, along-track {:+.2} m, |cross| {:.2} m",
            err / n,
            along / n,
            cross / n
        );
    }
    Ok(())
}
