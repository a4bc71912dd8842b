//! `lodestone map build | plot | eval`: signal maps from survey logs, and how good they are.

use crate::input::{self, Needs, read_bundle};
use crate::progress::Bars;
use anyhow::{Result, bail};
use lodestone_core::bundle::build::{BuildReport, MapBuildOptions, Origin, build_bundle, position_surveys};
use lodestone_core::event::SensorEvent;
use lodestone_core::exec::{Silent, Threads};
use lodestone_core::field::scoring::{MapEval, eval_maps};
use lodestone_core::field::survey::Positioning;
use lodestone_core::field::wifi::WifiSurvey;
use lodestone_core::geometry::Vec2;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// `lodestone map build`: the bundle of the floor `plan_path` from the survey logs, written
/// to `out`. Returns the build's report and the bundle's size (bytes).
pub fn map_build(
    plan_path: &Path,
    out: &Path,
    logs: &[PathBuf],
    opts: &MapBuildOptions,
    threads: usize,
) -> Result<(BuildReport, u64)> {
    let plan = input::read_plan(plan_path)?;
    if logs.is_empty() {
        bail!("map build needs at least one survey log");
    }
    input::output_file(out)?;
    let t0 = Instant::now();
    let events = input::read_logs_with(logs, &[Needs::Sensors, Needs::Waypoints])?;
    let refs: Vec<&[SensorEvent]> = events.iter().map(|e| e.as_slice()).collect();
    // Absolute paths, so that `map eval` can find the surveys for its baseline.
    let origin = Origin::of_files(logs);
    let (bundle, mut report) = build_bundle(plan, &refs, origin, opts, &Threads(threads), &Bars::default())?;
    report.seconds = t0.elapsed().as_secs_f64();
    let bytes = bundle.encode();
    input::write_file(out, &bytes)?;
    Ok((report, bytes.len() as u64))
}

pub fn print_build(r: &BuildReport, out: &Path, bytes: u64) {
    println!("map: {} -> {} ({:.2} MB)", build_line(r), out.display(), bytes as f64 / 1e6);
}

/// What a floor's build did, in one line.
fn build_line(r: &BuildReport) -> String {
    format!(
        "{} surveys ({} unusable), legs odometry/linear {}/{}; Wi-Fi {} BSSIDs seen, {} kept ({} failed), \
         {} observations, {} scans (residual correlation within a scan {}); magnetometer {} samples; \
         {:.1} s",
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
    )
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
    let test_events = input::read_logs_with(tests, &[Needs::Waypoints])?;
    let survey_paths: Vec<PathBuf> = if surveys.is_empty() {
        bundle.provenance.surveys.iter().map(PathBuf::from).filter(|p| p.is_file()).collect()
    } else {
        surveys.to_vec()
    };
    let survey_events = input::read_logs_with(&survey_paths, &[Needs::Sensors, Needs::Waypoints])?;
    let survey_wifi = (!survey_events.is_empty()).then(|| {
        let refs: Vec<&[SensorEvent]> = survey_events.iter().map(|e| e.as_slice()).collect();
        wifi_survey_of(&refs, threads)
    });
    let refs: Vec<&[SensorEvent]> = test_events.iter().map(|e| e.as_slice()).collect();
    let r = eval_maps(&bundle.wifi, bundle.magnetic.as_ref(), survey_wifi.as_ref(), &refs, &Threads(threads));
    if r.observations + r.unmapped_observations == 0 && r.mag_samples == 0 {
        let names: Vec<String> = tests.iter().map(|p| p.display().to_string()).collect();
        bail!(
            "{}: no Wi-Fi or magnetic observation between two tapped waypoints to score the maps with",
            names.join(", ")
        );
    }
    Ok(r)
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
    WifiSurvey::from_logs(logs, &position_surveys(logs, Positioning::Odometry, &Threads(threads), &Silent))
}

/// `lodestone map plot`: SVG heat maps of mean and standard deviation (and detection
/// probability) for the given BSSIDs — by default the four most observed —, of the path
/// prior's weight per step (`walkable.svg`) and of the magnetic field's magnitude, declination
/// and uncertainty. A venue's floors each get a directory of their own under `out`, named
/// after the floor. Returns the files written.
pub fn map_plot(bundle_path: &Path, out: &Path, bssids: &[String]) -> Result<Vec<PathBuf>> {
    let venue = input::read_venue(bundle_path)?;
    input::output_dir(out)?;
    if let [floor] = venue.floors.as_slice() {
        return plot_floor(&floor.map, out, bssids);
    }
    let mut written = Vec::new();
    for f in &venue.floors {
        let dir = out.join(input::safe_file_name(&f.info.name));
        input::output_dir(&dir)?;
        written.extend(plot_floor(&f.map, &dir, bssids)?);
    }
    Ok(written)
}

/// [`map_plot`] of one floor's maps.
fn plot_floor(
    bundle: &lodestone_core::bundle::MapBundle,
    out: &Path,
    bssids: &[String],
) -> Result<Vec<PathBuf>> {
    use crate::plot::plot_heatmap;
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

/// One floor of a venue build.
#[derive(Debug, Clone, serde::Serialize)]
pub struct VenueFloorReport {
    pub ordinal: i32,
    pub name: String,
    pub dir: PathBuf,
    #[serde(flatten)]
    pub report: BuildReport,
}

/// What `map build --venue` did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct VenueBuildReport {
    pub venue_id: String,
    pub map_version: u64,
    pub floors: Vec<VenueFloorReport>,
    /// Wall-clock time of the whole build (s).
    pub seconds: f64,
    pub bytes: u64,
}

/// The venue's id: the `SiteID` of its first trace, else the directory's name.
fn venue_id(dir: &Path, floors: &[PathBuf]) -> String {
    let from_trace = floors.iter().find_map(|f| {
        let first = lodestone_core::ilc::list_traces(f).ok()?.into_iter().next()?;
        lodestone_core::ilc::read_trace(&first).ok()?.header.get("SiteID").cloned()
    });
    from_trace
        .unwrap_or_else(|| dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default())
}

/// `lodestone map build --venue`: every floor of a dataset folder (floor directories as the
/// public dataset's, each with its plan and traces) built from all its traces, one floor after
/// the other on every core (one floor's traces in memory at a time), into one venue bundle.
pub fn map_build_venue(
    dir: &Path,
    out: &Path,
    opts: &MapBuildOptions,
    threads: usize,
) -> Result<VenueBuildReport> {
    use lodestone_core::venue::{Venue, VenueFloor};
    input::input_dir(dir)?;
    let floor_dirs = lodestone_core::ilc::list_floors(dir)?;
    if floor_dirs.is_empty() {
        return Err(input::file_error(dir, "holds no floor directory (a folder with floor_info.json)"));
    }
    input::output_file(out)?;
    let t0 = Instant::now();
    let mut floors = Vec::new();
    let mut reports = Vec::new();
    for (i, fd) in floor_dirs.iter().enumerate() {
        let floor = crate::import::read_ilc_floor(fd)?;
        let paths = lodestone_core::ilc::list_traces(fd)?;
        if paths.is_empty() {
            return Err(input::file_error(
                &fd.join("path_data_files"),
                "holds no traces (*.txt or *.txt.gz)",
            ));
        }
        let info = floor.venue_info(i as i32);
        let (ordinal, name) = (info.ordinal, info.name.clone());
        if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
            eprintln!("floor {name} ({}/{}): {} traces", i + 1, floor_dirs.len(), paths.len());
        }
        let exec = Threads(threads);
        let events = crate::eval::read_traces(&paths, threads)?;
        let refs: Vec<&[SensorEvent]> = events.iter().map(|e| e.as_slice()).collect();
        let origin = Origin::of_files(&paths);
        let t = Instant::now();
        let (bundle, mut report) = build_bundle(floor.plan, &refs, origin, opts, &exec, &Bars::default())?;
        report.seconds = t.elapsed().as_secs_f64();
        floors.push(VenueFloor { info, map: bundle });
        reports.push(VenueFloorReport { ordinal, name, dir: fd.clone(), report });
    }
    let id = venue_id(dir, &floor_dirs);
    let version = floors.iter().map(|f| f.map.provenance.created_unix_s).max().unwrap_or(0);
    let venue =
        Venue::new(id, version, floors, Vec::new()).map_err(|e| input::file_error(dir, e.to_string()))?;
    let bytes = venue.encode();
    input::write_file(out, &bytes)?;
    reports.sort_by_key(|r| r.ordinal);
    Ok(VenueBuildReport {
        venue_id: venue.id,
        map_version: venue.map_version,
        floors: reports,
        seconds: t0.elapsed().as_secs_f64(),
        bytes: bytes.len() as u64,
    })
}

pub fn print_venue_build(r: &VenueBuildReport, out: &Path) {
    for f in &r.floors {
        println!("{} (ordinal {}): {}", f.name, f.ordinal, build_line(&f.report));
    }
    println!(
        "venue {} version {}: {} floors, {:.1} s -> {} ({:.2} MB)",
        r.venue_id,
        r.map_version,
        r.floors.len(),
        r.seconds,
        out.display(),
        r.bytes as f64 / 1e6
    );
}

/// `lodestone map venue`: floor bundles (ordinal, name, file) assembled into one venue bundle
/// written to `out`, every floor georeferenced by `georef` when given. Returns the venue and
/// the file's size (bytes).
pub fn map_venue(
    out: &Path,
    id: Option<String>,
    map_version: Option<u64>,
    georef: Option<lodestone_core::venue::Georeference>,
    floors: &[(i32, String, PathBuf)],
) -> Result<(lodestone_core::venue::Venue, u64)> {
    use lodestone_core::venue::{FloorInfo, Venue, VenueFloor};
    input::output_file(out)?;
    let mut vf = Vec::new();
    for (ordinal, name, path) in floors {
        let map = read_bundle(path)?;
        let info =
            FloorInfo { ordinal: *ordinal, name: name.clone(), elevation_m: None, georeference: georef };
        vf.push(VenueFloor { info, map });
    }
    let id = id.unwrap_or_else(|| vf.first().map(|f| f.map.plan.floor_id.clone()).unwrap_or_default());
    let version =
        map_version.unwrap_or_else(|| vf.iter().map(|f| f.map.provenance.created_unix_s).max().unwrap_or(0));
    let v = Venue::new(id, version, vf, Vec::new()).map_err(|e| input::file_error(out, e.to_string()))?;
    let bytes = v.encode();
    input::write_file(out, &bytes)?;
    Ok((v, bytes.len() as u64))
}
