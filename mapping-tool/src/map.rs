//! `lodestone map build | plot | eval`: signal maps from survey logs, and how good they are.

use crate::import::par_map;
use anyhow::{Context, Result, bail};
use lodestone_core::bundle::{MapBundle, Provenance, StepModelRecord};
use lodestone_core::event::{Bssid, SensorEvent};
use lodestone_core::field::magnetic::{
    MagneticMap, MagneticMapConfig, build_magnetic_map, positioned_readings,
};
use lodestone_core::field::survey::{self, Positioning, SurveyTrack, position_survey_with};
use lodestone_core::field::walkable::WalkableGrid;
use lodestone_core::field::wifi::{WifiMap, WifiMapConfig, WifiSurvey, build_field};
use lodestone_core::geometry::{FloorPlan, Vec2};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Options of a map build.
#[derive(Debug, Clone)]
pub struct MapBuildOptions {
    pub positioning: Positioning,
    pub wifi: WifiMapConfig,
    pub magnetic: MagneticMapConfig,
    pub threads: usize,
}

impl Default for MapBuildOptions {
    fn default() -> Self {
        MapBuildOptions {
            positioning: Positioning::Odometry,
            wifi: WifiMapConfig::default(),
            magnetic: MagneticMapConfig::default(),
            threads: crate::import::default_threads(),
        }
    }
}

/// What a build did.
#[derive(Debug, Clone, Serialize)]
pub struct BuildReport {
    pub surveys: usize,
    /// Surveys without two waypoints (not positionable).
    pub surveys_unusable: usize,
    pub legs_odometry: usize,
    pub legs_linear: usize,
    pub bssids_seen: usize,
    pub bssids_kept: usize,
    pub bssids_failed: usize,
    pub wifi_observations: usize,
    pub wifi_scans: usize,
    pub mag_samples: u64,
    /// Equicorrelation of one scan's RSSI residuals against the map
    /// (`lodestone_core::field::wifi::scan_correlation`); `None` with too few scans.
    pub wifi_scan_correlation: Option<f64>,
    pub seconds: f64,
}

/// Positions every survey (in parallel; walks too short for their own heading offset
/// against the floor's, [`lodestone_core::field::survey::position_surveys`]).
pub fn position_surveys(
    surveys: &[&[SensorEvent]],
    mode: Positioning,
    threads: usize,
) -> Vec<Option<SurveyTrack>> {
    position_surveys_shown(surveys, mode, threads, &indicatif::ProgressBar::hidden())
}

/// [`position_surveys`], counting each positioned walk on `pb`.
fn position_surveys_shown(
    surveys: &[&[SensorEvent]],
    mode: Positioning,
    threads: usize,
    pb: &indicatif::ProgressBar,
) -> Vec<Option<SurveyTrack>> {
    survey::position_surveys(surveys.len(), |walks, fallback| {
        let some: Vec<&[SensorEvent]> = walks.iter().map(|&i| surveys[i]).collect();
        if walks.len() < surveys.len() {
            // The second pass, over the short walks.
            pb.inc_length(walks.len() as u64);
        }
        par_map(&some, threads, |ev| {
            let t = position_survey_with(ev, mode, fallback);
            pb.inc(1);
            t
        })
    })
}

/// Builds the Wi-Fi and magnetic maps of a floor from survey walks (each with ≥ 2 waypoints).
pub fn build_maps(
    surveys: &[&[SensorEvent]],
    plan: &FloorPlan,
    opts: &MapBuildOptions,
) -> Result<(WifiMap, Option<MagneticMap>, BuildReport)> {
    let (w, m, _, r) = build_all(surveys, plan, opts)?;
    Ok((w, m, r))
}

/// [`build_maps`] plus the walkable-area grid (cells within 2 m of a survey path).
pub fn build_all(
    surveys: &[&[SensorEvent]],
    plan: &FloorPlan,
    opts: &MapBuildOptions,
) -> Result<(WifiMap, Option<MagneticMap>, WalkableGrid, BuildReport)> {
    let t0 = Instant::now();
    let pb = crate::progress::bar(surveys.len() as u64, "positioning");
    let tracks = position_surveys_shown(surveys, opts.positioning, opts.threads, &pb);
    pb.finish_and_clear();
    let wifi = WifiSurvey::from_logs(surveys, &tracks);
    let usable: Vec<&SurveyTrack> = tracks.iter().flatten().collect();
    if usable.is_empty() {
        bail!("no survey log has two waypoints: nothing to position the samples with");
    }
    let bounds = plan.bounds();
    let candidates = wifi.candidates(opts.wifi.min_observations);
    let pb = crate::progress::bar(candidates.len() as u64 + 1, "wifi maps");
    let fields = par_map(&candidates, opts.threads, |b: &Bssid| {
        let f = build_field(&wifi, *b, &bounds, &opts.wifi);
        pb.inc(1);
        f
    });
    let failed = fields.iter().filter(|f| f.is_err()).count();
    let wifi_map = WifiMap::new(fields.into_iter().flatten().collect());
    let wifi_scan_correlation = lodestone_core::field::wifi::scan_correlation(
        &wifi_map,
        &wifi,
        lodestone_core::phone::PhoneConfig::default().wifi_extra_var_db2,
    );
    pb.set_message("magnetic map");
    let readings = positioned_readings(&usable);
    let magnetic = build_magnetic_map(&readings, &bounds, &opts.magnetic).ok();
    let walkable = WalkableGrid::from_tracks(&usable, &bounds, 1.0, 2.0);
    pb.finish_and_clear();
    let report = BuildReport {
        surveys: surveys.len(),
        surveys_unusable: tracks.iter().filter(|t| t.is_none()).count(),
        legs_odometry: usable.iter().map(|t| t.legs_odometry).sum(),
        legs_linear: usable.iter().map(|t| t.legs_linear).sum(),
        bssids_seen: wifi.observations.len(),
        bssids_kept: wifi_map.fields().len(),
        bssids_failed: failed,
        wifi_observations: wifi.observations.values().map(|v| v.len()).sum(),
        wifi_scans: wifi.scans.len(),
        mag_samples: readings.len() as u64,
        wifi_scan_correlation,
        seconds: t0.elapsed().as_secs_f64(),
    };
    Ok((wifi_map, magnetic, walkable, report))
}

/// [`build_all`]'s maps as the localizer takes them, with the scan correlation the surveys
/// measured.
pub fn phone_maps(
    surveys: &[&[SensorEvent]],
    plan: &FloorPlan,
    opts: &MapBuildOptions,
) -> Result<(lodestone_core::phone::PhoneMaps, BuildReport)> {
    let (wifi, magnetic, walkable, report) = build_all(surveys, plan, opts)?;
    let maps = lodestone_core::phone::PhoneMaps::new(plan.clone(), wifi, magnetic, Some(walkable))
        .with_scan_correlation(report.wifi_scan_correlation);
    Ok((maps, report))
}

/// `map eval` results. The first six fields are the contract; the rest are extensions.
#[derive(Debug, Clone, Serialize)]
pub struct MapEval {
    /// Scored test observations (of BSSIDs that have a map).
    pub observations: usize,
    pub rssi_rmse_db: Option<f64>,
    /// Share of observations within ±2σ of the prediction (σ² = latent + noise variance).
    pub rssi_within_2sigma: Option<f64>,
    /// The same RMSE for the nearest survey observation of the BSSID (`None` without surveys).
    pub nn_rssi_rmse_db: Option<f64>,
    /// RMSE of the field magnitude (µT): the fingerprint that needs no heading.
    pub mag_rmse_ut: Option<f64>,
    /// The same for a constant field (the survey mean).
    pub const_mag_rmse_ut: Option<f64>,
    /// Test observations of BSSIDs without a map (not scored).
    pub unmapped_observations: usize,
    pub mag_samples: usize,
    /// RMSE per world-frame component (east, north, up; µT), map and constant field.
    pub mag_component_rmse_ut: Option<[f64; 3]>,
    pub const_mag_component_rmse_ut: Option<[f64; 3]>,
    /// Mean absolute error of the declination (deg) where the horizontal field exceeds 5 µT,
    /// map and constant field.
    pub declination_mae_deg: Option<f64>,
    pub const_declination_mae_deg: Option<f64>,
    pub test_logs: usize,
}

fn rmse(sq: &[f64]) -> Option<f64> {
    (!sq.is_empty()).then(|| (sq.iter().sum::<f64>() / sq.len() as f64).sqrt())
}

/// Nearest survey observation of each BSSID (the baseline), by brute force on a coarse grid
/// of buckets.
type Buckets = std::collections::HashMap<(Bssid, i64, i64), Vec<([f64; 2], f64)>>;

struct Nearest {
    cell: f64,
    buckets: Buckets,
}

impl Nearest {
    fn new(wifi: &WifiSurvey) -> Nearest {
        let cell = 10.0;
        let mut buckets = Buckets::default();
        for (b, obs) in &wifi.observations {
            for o in obs {
                let k = (*b, (o.0[0] / cell).floor() as i64, (o.0[1] / cell).floor() as i64);
                buckets.entry(k).or_default().push(*o);
            }
        }
        Nearest { cell, buckets }
    }

    fn query(&self, b: Bssid, p: [f64; 2]) -> Option<f64> {
        let (cx, cy) = ((p[0] / self.cell).floor() as i64, (p[1] / self.cell).floor() as i64);
        let mut best: Option<(f64, f64)> = None;
        for r in 0..40i64 {
            for dx in -r..=r {
                for dy in -r..=r {
                    if dx.abs() != r && dy.abs() != r {
                        continue;
                    }
                    if let Some(v) = self.buckets.get(&(b, cx + dx, cy + dy)) {
                        for (q, z) in v {
                            let d = (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2);
                            if best.is_none_or(|bb| d < bb.0) {
                                best = Some((d, *z));
                            }
                        }
                    }
                }
            }
            // Anything in a further ring is at least r·cell away.
            if let Some((d, z)) = best
                && d.sqrt() <= r as f64 * self.cell
            {
                return Some(z);
            }
        }
        best.map(|b| b.1)
    }
}

/// Scores maps on test logs: every positioned Wi-Fi observation of a mapped BSSID and every
/// positioned magnetometer reading. `survey` supplies the nearest-neighbour baseline.
pub fn eval_maps(
    wifi_map: &WifiMap,
    magnetic: Option<&MagneticMap>,
    survey_wifi: Option<&WifiSurvey>,
    tests: &[&[SensorEvent]],
    threads: usize,
) -> MapEval {
    let tracks = position_surveys(tests, Positioning::Odometry, threads);
    let test_wifi = WifiSurvey::from_logs(tests, &tracks);
    let nn = survey_wifi.map(Nearest::new);
    let (mut wsq, mut nn_sq, mut inside, mut unmapped) = (Vec::new(), Vec::new(), 0usize, 0usize);
    for (b, obs) in &test_wifi.observations {
        let Some(f) = wifi_map.field(*b) else {
            unmapped += obs.len();
            continue;
        };
        for (p, z) in obs {
            let pred = f.predict(Vec2::new(p[0], p[1]));
            let e = z - pred.mean_dbm;
            wsq.push(e * e);
            if e.abs() <= 2.0 * pred.var_db2.sqrt() {
                inside += 1;
            }
            if let Some(v) = nn.as_ref().and_then(|n| n.query(*b, *p)) {
                nn_sq.push((z - v).powi(2));
            }
        }
    }
    let usable: Vec<&SurveyTrack> = tracks.iter().flatten().collect();
    let readings = positioned_readings(&usable);
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let (mut dec, mut cdec) = (Vec::new(), Vec::new());
    let mut sq: [Vec<f64>; 4] = Default::default();
    let mut csq: [Vec<f64>; 4] = Default::default();
    if let Some(m) = magnetic {
        let consts: [f64; 4] = std::array::from_fn(|c| m.components[c].mean_ut);
        for (p, v) in &readings {
            let pred = m.predict(Vec2::new(p[0], p[1]));
            let vm = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            for c in 0..4 {
                let (z, zp) = if c < 3 { (v[c], pred.field_ut[c]) } else { (vm, pred.magnitude_ut) };
                sq[c].push((z - zp).powi(2));
                csq[c].push((z - consts[c]).powi(2));
            }
            if (v[0] * v[0] + v[1] * v[1]).sqrt() > 5.0 {
                let truth = v[0].atan2(v[1]);
                let (d, _) = pred.declination();
                dec.push(lodestone_core::math::wrap_angle(d - truth).abs().to_degrees());
                cdec.push(
                    lodestone_core::math::wrap_angle(consts[0].atan2(consts[1]) - truth).abs().to_degrees(),
                );
            }
        }
    }
    let comps = |s: &[Vec<f64>; 4]| -> Option<[f64; 3]> { Some([rmse(&s[0])?, rmse(&s[1])?, rmse(&s[2])?]) };
    MapEval {
        observations: wsq.len(),
        rssi_rmse_db: rmse(&wsq),
        rssi_within_2sigma: (!wsq.is_empty()).then(|| inside as f64 / wsq.len() as f64),
        nn_rssi_rmse_db: rmse(&nn_sq),
        mag_rmse_ut: rmse(&sq[3]),
        const_mag_rmse_ut: rmse(&csq[3]),
        unmapped_observations: unmapped,
        mag_samples: readings.len(),
        mag_component_rmse_ut: comps(&sq),
        const_mag_component_rmse_ut: comps(&csq),
        declination_mae_deg: mean(&dec),
        const_declination_mae_deg: mean(&cdec),
        test_logs: tests.len(),
    }
}

/// Reads MCAP logs (recovering what precedes a truncation; a corrupt log is an error).
pub fn read_logs(paths: &[PathBuf]) -> Result<Vec<Vec<SensorEvent>>> {
    paths
        .iter()
        .map(|p| {
            let (log, err) = lodestone_core::log::read_log_recovering(p)
                .with_context(|| format!("reading {}", p.display()))?;
            if let Some(e) = err {
                eprintln!(
                    "warning: {}: {e} (using the {} messages before it)",
                    p.display(),
                    log.events.len()
                );
            }
            Ok(log.events)
        })
        .collect()
}

/// `lodestone map build`.
pub fn map_build(
    plan_path: &Path,
    out: &Path,
    logs: &[PathBuf],
    opts: &MapBuildOptions,
) -> Result<(BuildReport, u64)> {
    let text =
        std::fs::read_to_string(plan_path).with_context(|| format!("reading {}", plan_path.display()))?;
    let plan = lodestone_core::geojson::floorplan_from_geojson(&text)
        .with_context(|| format!("parsing {}", plan_path.display()))?;
    let (bundle, report) = build_bundle(plan, logs, opts)?;
    let bytes = bundle.encode();
    std::fs::write(out, &bytes).with_context(|| format!("writing {}", out.display()))?;
    Ok((report, bytes.len() as u64))
}

/// The bundle of a floor from its survey logs: maps, walkable grid, the step model fitted on
/// the surveys' taps, provenance. What `map build` writes and the phone SDK's `MapBuilder`
/// returns.
pub fn build_bundle(
    plan: FloorPlan,
    logs: &[PathBuf],
    opts: &MapBuildOptions,
) -> Result<(MapBundle, BuildReport)> {
    if logs.is_empty() {
        bail!("map build needs at least one survey log");
    }
    let events = read_logs(logs)?;
    let refs: Vec<&[SensorEvent]> = events.iter().map(|e| e.as_slice()).collect();
    let (wifi, magnetic, walkable, report) = build_all(&refs, &plan, opts)?;
    let per_survey: Vec<_> = par_map(&refs, opts.threads, |e| crate::eval::survey_pairs(e));
    let step_model = crate::eval::select_step_model(&per_survey).map(|m| StepModelRecord {
        cadence_weight: m.cadence_weight,
        stride_scale: m.calibration.scale,
        heading_offset_rad: m.calibration.heading_offset_rad,
    });
    let bundle = MapBundle {
        plan,
        wifi,
        magnetic,
        walkable: Some(walkable),
        provenance: Provenance {
            // Absolute paths, so that `map eval` can find the surveys for its baseline.
            surveys: logs
                .iter()
                .map(|p| {
                    std::fs::canonicalize(p).unwrap_or_else(|_| p.clone()).to_string_lossy().into_owned()
                })
                .collect(),
            created_unix_s: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs()),
            tool: format!("lodestone {}", lodestone_core::VERSION),
            step_model,
            wifi_scan_correlation: report.wifi_scan_correlation,
        },
    };
    Ok((bundle, report))
}

pub fn print_build(r: &BuildReport, out: &Path, bytes: u64) {
    println!(
        "map: {} surveys ({} unusable), legs odometry/linear {}/{}; Wi-Fi {} BSSIDs seen, {} kept ({} failed), \
         {} observations, {} scans (residual correlation within a scan {}); magnetometer {} samples; \
         {:.1} s -> {} ({:.2} MB)",
        r.surveys,
        r.surveys_unusable,
        r.legs_odometry,
        r.legs_linear,
        r.bssids_seen,
        r.bssids_kept,
        r.bssids_failed,
        r.wifi_observations,
        r.wifi_scans,
        r.wifi_scan_correlation.map_or("-".to_string(), |c| format!("{c:.3}")),
        r.mag_samples,
        r.seconds,
        out.display(),
        bytes as f64 / 1e6
    );
}

pub fn print_eval(r: &MapEval) {
    let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.2}"));
    println!(
        "Wi-Fi: {} test observations (+{} of unmapped BSSIDs): RMSE {} dB (nearest neighbour {} dB), within ±2σ {}",
        r.observations,
        r.unmapped_observations,
        f(r.rssi_rmse_db),
        f(r.nn_rssi_rmse_db),
        r.rssi_within_2sigma.map_or("-".into(), |x| format!("{:.1} %", 100.0 * x))
    );
    let c =
        |v: Option<[f64; 3]>| v.map_or("-".to_string(), |x| format!("{:.2}/{:.2}/{:.2}", x[0], x[1], x[2]));
    println!(
        "magnetic: {} samples: magnitude RMSE {} µT (constant field {} µT); east/north/up RMSE {} µT \
         (constant {}); declination error {}° (constant {}°)",
        r.mag_samples,
        f(r.mag_rmse_ut),
        f(r.const_mag_rmse_ut),
        c(r.mag_component_rmse_ut),
        c(r.const_mag_component_rmse_ut),
        f(r.declination_mae_deg),
        f(r.const_declination_mae_deg)
    );
}

/// Reads and decodes a bundle file.
pub fn read_bundle(path: &Path) -> Result<MapBundle> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    MapBundle::decode(&bytes).with_context(|| format!("decoding {}", path.display()))
}

/// `lodestone map eval`: scores the bundle on test logs. The nearest-neighbour baseline needs
/// the survey observations: from `surveys` if given, else from the survey logs recorded in the
/// bundle's provenance when they still exist.
pub fn map_eval(
    bundle_path: &Path,
    tests: &[PathBuf],
    surveys: &[PathBuf],
    threads: usize,
) -> Result<MapEval> {
    let bundle = read_bundle(bundle_path)?;
    if tests.is_empty() {
        bail!("map eval needs at least one test log");
    }
    let test_events = read_logs(tests)?;
    let survey_paths: Vec<PathBuf> = if surveys.is_empty() {
        bundle.provenance.surveys.iter().map(PathBuf::from).filter(|p| p.is_file()).collect()
    } else {
        surveys.to_vec()
    };
    let survey_events = read_logs(&survey_paths)?;
    let survey_wifi = (!survey_events.is_empty()).then(|| {
        let refs: Vec<&[SensorEvent]> = survey_events.iter().map(|e| e.as_slice()).collect();
        wifi_survey_of(&refs, threads)
    });
    let refs: Vec<&[SensorEvent]> = test_events.iter().map(|e| e.as_slice()).collect();
    Ok(eval_maps(&bundle.wifi, bundle.magnetic.as_ref(), survey_wifi.as_ref(), &refs, threads))
}

fn heatmap(
    origin: Vec2,
    (nx, ny, cell_m): (usize, usize, f64),
    values: Vec<f64>,
    unit: &str,
    range: Option<(f64, f64)>,
) -> crate::plot::Heatmap {
    crate::plot::Heatmap { origin, cell_m, nx, ny, values, range, unit: unit.into() }
}

/// The Wi-Fi observations and scans of positioned logs (every log with two taps).
pub fn wifi_survey_of(logs: &[&[SensorEvent]], threads: usize) -> WifiSurvey {
    WifiSurvey::from_logs(logs, &position_surveys(logs, Positioning::Odometry, threads))
}

/// `lodestone map plot`: SVG heat maps of mean and standard deviation (and detection
/// probability) for the given BSSIDs — by default the four most observed —, of the path
/// prior's weight per step (`walkable.svg`) and of the magnetic field's magnitude, declination
/// and uncertainty. Returns the files written.
pub fn map_plot(bundle_path: &Path, out: &Path, bssids: &[String]) -> Result<Vec<PathBuf>> {
    use crate::plot::plot_heatmap;
    let bundle = read_bundle(bundle_path)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let plan = &bundle.plan;
    let b = plan.bounds();
    let mut written = Vec::new();
    let grid = |cell: f64| {
        let nx = ((b.width() / cell).ceil() as usize).max(1);
        let ny = ((b.height() / cell).ceil() as usize).max(1);
        (nx, ny, cell)
    };
    let chosen: Vec<&lodestone_core::field::wifi::WifiField> = if bssids.is_empty() {
        let mut v: Vec<_> = bundle.wifi.fields().iter().collect();
        v.sort_by(|a, b| b.observations.cmp(&a.observations).then(a.bssid.cmp(&b.bssid)));
        v.into_iter().take(4).collect()
    } else {
        bssids
            .iter()
            .map(|s| {
                let mac: lodestone_core::event::MacAddress =
                    s.parse().map_err(|_| anyhow::anyhow!("{s}: not a BSSID (aa:bb:cc:dd:ee:ff)"))?;
                bundle
                    .wifi
                    .field(mac)
                    .ok_or_else(|| anyhow::anyhow!("{s}: no map for this BSSID in the bundle"))
            })
            .collect::<Result<_>>()?
    };
    for f in chosen {
        let (nx, ny, cell) = grid(1.0);
        let mut mean = vec![f64::NAN; nx * ny];
        let mut std = vec![f64::NAN; nx * ny];
        let mut det = vec![f64::NAN; nx * ny];
        for j in 0..ny {
            for i in 0..nx {
                let p = Vec2::new(b.min.x + (i as f64 + 0.5) * cell, b.min.y + (j as f64 + 0.5) * cell);
                if !f.grid.spec.contains(p) || !plan.is_inside(p) {
                    continue;
                }
                let pr = f.predict(p);
                mean[j * nx + i] = pr.mean_dbm;
                std[j * nx + i] = pr.var_db2.sqrt();
                det[j * nx + i] = pr.p_detect;
            }
        }
        let tag = f.bssid.to_string().replace(':', "");
        let h = |values: Vec<f64>, unit: &str, range: Option<(f64, f64)>| {
            heatmap(b.min, (nx, ny, cell), values, unit, range)
        };
        let title = |what: &str| {
            format!("{} {what} ({} obs., ℓ = {:.1} m)", f.bssid, f.observations, f.hyper.length_scale_m)
        };
        for (name, map, what) in [
            ("mean", h(mean, "dBm", None), "RSSI mean"),
            ("std", h(std, "dB", None), "RSSI standard deviation"),
            ("detect", h(det, "p", Some((0.0, 1.0))), "detection probability"),
        ] {
            let path = out.join(format!("wifi-{tag}-{name}.svg"));
            plot_heatmap(plan, &map, &title(what), &path)?;
            written.push(path);
        }
    }
    if let Some(walk) = &bundle.walkable {
        // The path prior as the localizer weighs it at the default settings: the surveys'
        // cells with the plan's open space added (as the maps do when they load).
        let mut walk = walk.clone();
        walk.add_open_space(plan);
        let cfg = lodestone_core::phone::PhoneConfig::default();
        let s = walk.spec;
        let values = (0..s.ny)
            .flat_map(|iy| (0..s.nx).map(move |ix| (ix, iy)))
            .zip(&walk.cells)
            .map(|((ix, iy), &level)| {
                let c = s.center(ix, iy);
                if plan.is_inside(Vec2::new(c[0], c[1])) { cfg.path_prior_weight(level) } else { f64::NAN }
            })
            .collect();
        let map = heatmap(
            Vec2::new(s.origin[0], s.origin[1]),
            (s.nx as usize, s.ny as usize, s.cell_m),
            values,
            "weight",
            Some((0.0, 1.0)),
        );
        let path = out.join("walkable.svg");
        let title = format!(
            "path prior per step: near a survey 1, open space {}, elsewhere {}",
            cfg.open_space_penalty, cfg.off_path_penalty
        );
        plot_heatmap(plan, &map, &title, &path)?;
        written.push(path);
    }
    if let Some(m) = &bundle.magnetic {
        let (nx, ny, cell) = grid(0.5);
        let prior = m.components[3].hyper.signal_var.sqrt();
        let mut mag = vec![f64::NAN; nx * ny];
        let mut dec = vec![f64::NAN; nx * ny];
        let mut std = vec![f64::NAN; nx * ny];
        for j in 0..ny {
            for i in 0..nx {
                let p = Vec2::new(b.min.x + (i as f64 + 0.5) * cell, b.min.y + (j as f64 + 0.5) * cell);
                if !plan.is_inside(p) {
                    continue;
                }
                let pr = m.predict(p);
                let latent = m.components[3].std.at(p);
                std[j * nx + i] = latent;
                // Where the map knows nothing (prior uncertainty), leave it blank.
                if latent < 0.95 * prior {
                    mag[j * nx + i] = pr.magnitude_ut;
                    dec[j * nx + i] = pr.declination().0.to_degrees();
                }
            }
        }
        let h = |values: Vec<f64>, unit: &str, range: Option<(f64, f64)>| {
            heatmap(b.min, (nx, ny, cell), values, unit, range)
        };
        for (name, map, what) in [
            ("magnitude", h(mag, "µT", None), "magnetic field magnitude"),
            ("declination", h(dec, "deg", Some((-90.0, 90.0))), "magnetic declination (east of north)"),
            ("std", h(std, "µT", None), "magnitude: latent standard deviation"),
        ] {
            let path = out.join(format!("mag-{name}.svg"));
            plot_heatmap(plan, &map, &format!("{what}, {} samples", m.samples), &path)?;
            written.push(path);
        }
    }
    Ok(written)
}

/// Options of `lodestone locate`.
#[derive(Debug, Clone)]
pub struct LocateOptions {
    /// Start at the log's first waypoint (tracking) instead of globally.
    pub start_at_waypoint: bool,
    pub config: lodestone_core::phone::PhoneConfig,
}

/// What `locate` did.
#[derive(Debug, Clone, Serialize)]
pub struct LocateReport {
    pub estimates: usize,
    pub steps: u64,
    pub scans_used: u64,
    pub scans_throttled: u64,
    pub unknown_bssids: u64,
    /// Times every particle died and the filter re-initialised around its last estimate.
    pub recoveries: u64,
    pub injections: u64,
    pub cpu_s: f64,
}

/// `lodestone locate`: runs the particle filter over a log with a map bundle and writes the
/// estimates (`/estimate/pose`) to an MCAP log.
pub fn locate(bundle_path: &Path, log_path: &Path, out: &Path, opts: &LocateOptions) -> Result<LocateReport> {
    let bundle = read_bundle(bundle_path)?;
    let (log, err) = lodestone_core::log::read_log_recovering(log_path)
        .with_context(|| format!("reading {}", log_path.display()))?;
    if let Some(e) = err {
        eprintln!("warning: {}: {e} (using the {} messages before it)", log_path.display(), log.events.len());
    }
    let waypoints = crate::eval::waypoints_of(&log.events);
    let start = if opts.start_at_waypoint {
        Some(*waypoints.first().ok_or_else(|| {
            anyhow::anyhow!("--start waypoint: {} has no /truth/waypoint", log_path.display())
        })?)
    } else {
        None
    };
    // The same step model the phone SDK builds from a bundle.
    let (gait, calibration) = lodestone_core::phone::step_model_of(bundle.provenance.step_model);
    let model = crate::eval::StepModel { cadence_weight: gait.cadence_weight, calibration };
    let maps = std::sync::Arc::new(lodestone_core::phone::PhoneMaps::from_bundle(bundle));
    let cpu = cpu_time::ThreadTime::now();
    let (estimates, stats) = crate::eval::run_pf(&log.events, start.as_ref(), &maps, &model, opts.config);
    let cpu_s = cpu.elapsed().as_secs_f64();
    // The estimates keep the sensor log's time base and floor.
    let meta = match &log.meta {
        Some(m) => {
            let mut e = lodestone_core::log::LogMeta::new(m.device.clone(), "lodestone locate", m.time_base);
            e.floor_id = m.floor_id.clone();
            e
        }
        None => lodestone_core::log::LogMeta::new(
            "unknown",
            "lodestone locate",
            lodestone_core::log::TimeBase::Simulation,
        ),
    };
    let events: Vec<SensorEvent> = estimates.iter().map(|e| SensorEvent::Estimate(*e)).collect();
    lodestone_core::log::write_log(out, &meta, &events)
        .with_context(|| format!("writing {}", out.display()))?;
    Ok(LocateReport {
        estimates: estimates.len(),
        steps: stats.steps,
        scans_used: stats.scans_used,
        scans_throttled: stats.scans_throttled,
        unknown_bssids: stats.unknown_bssids,
        recoveries: stats.recoveries,
        injections: stats.injections,
        cpu_s,
    })
}
