//! `lodestone`: the Lodestone command line. Its contract: docs/design.md.

use anyhow::{Result, bail};
use clap::{Parser, Subcommand};
use lodestone_core::field::survey::Positioning;
use lodestone_core::phone::{PhoneConfig, WifiMode};
use lodestone_core::sim::SimConfig;
use lodestone_mapping::eval::{self, FloorEvalOptions, FloorMode, Method, Start};
use lodestone_mapping::input::{self, output_dir, output_file, write_json};
use lodestone_mapping::simulate::{self, CarryArg};
use lodestone_mapping::{demo, import, locate, map, plot};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "lodestone",
    version,
    about = "Lodestone indoor positioning: simulate, import, build maps, localize, evaluate, plot, bench",
    after_help = "The contract of every subcommand and its JSON: docs/design.md."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum ConveyorCommand {
    /// Thesis §4.1.3 on simulated drives: particle filters (3-D, 2-D) over particle counts and
    /// process noises, UKF, EKF, the offline optimizer and disturbance mapping.
    Bench {
        /// Simulated drives scored (the process-noise sweep runs on a quarter as many others, at
        /// least 10).
        #[arg(long, default_value_t = 100, allow_negative_numbers = true, value_parser = count(1, 100_000))]
        runs: usize,
        /// Write the machine-readable results here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

#[derive(Subcommand, Debug)]
enum HumanoidCommand {
    /// The multi-hypothesis UKF against the particle filter on simulated SPL runs.
    Bench {
        /// Simulated 180 s runs.
        #[arg(long, default_value_t = 20, allow_negative_numbers = true, value_parser = count(1, 100_000))]
        runs: usize,
        /// Write the machine-readable results here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

#[derive(Subcommand, Debug)]
enum Command {
    /// The whole pipeline on the built-in office: simulate a survey and a walk, localize,
    /// print an error table and write plots.
    Demo {
        /// Directory for the logs, estimates, plots and demo.json (created if missing).
        #[arg(long, default_value = "lodestone-demo")]
        out: PathBuf,
        /// Seed of the building, the walks and the filters.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// The conveyor tracker (thesis §4.1): `lodestone conveyor bench`.
    Conveyor {
        #[command(subcommand)]
        what: ConveyorCommand,
    },
    /// The humanoid localizer (thesis ch. 7): `lodestone humanoid bench`.
    Humanoid {
        #[command(subcommand)]
        what: HumanoidCommand,
    },
    /// Simulate a phone log with exact ground truth.
    Simulate {
        /// `office` (built in) or a GeoJSON floor plan.
        #[arg(long)]
        plan: String,
        /// Length of the walk (s).
        #[arg(long, allow_negative_numbers = true, value_parser = positive("seconds", 7.0 * 86_400.0))]
        seconds: f64,
        /// How the phone is carried.
        #[arg(long, value_enum, default_value_t = CarryArg::Hand)]
        carry: CarryArg,
        /// Accelerometer, gyroscope and magnetometer rate (Hz).
        #[arg(long, allow_negative_numbers = true, default_value_t = 50.0, value_parser = positive("Hz", 1000.0))]
        imu_hz: f64,
        /// Time between Wi-Fi scans (s).
        #[arg(long, allow_negative_numbers = true, default_value_t = 3.0, value_parser = positive("seconds", 3600.0))]
        wifi_interval_s: f64,
        /// Seed of the walk and the sensor noise.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Seed of the building (access points, magnetic disturbances); default: --seed. Walks
        /// with the same world seed walk through the same building (a survey and a test walk).
        #[arg(long)]
        world_seed: Option<u64>,
        /// The MCAP log to write.
        #[arg(long)]
        out: PathBuf,
    },
    /// Import logs from other formats.
    #[command(subcommand)]
    Import(ImportCmd),
    /// Log maintenance: `lodestone log repair`.
    #[command(subcommand)]
    Log(LogCmd),
    /// Localize a log with a map bundle (particle filter); estimates go to an MCAP log.
    Locate {
        /// The floor's map bundle (`map build`).
        #[arg(long)]
        map: PathBuf,
        /// The sensor log to localize.
        #[arg(long)]
        log: PathBuf,
        /// Where the estimates go (an MCAP log of /estimate/pose).
        #[arg(long)]
        out: PathBuf,
        /// Start at the log's first waypoint (heading unknown) or with no position.
        #[arg(long, value_enum, default_value_t = Start::Waypoint)]
        start: Start,
        /// Which Wi-Fi scans to use [default: all, or the configuration's].
        #[arg(long, value_parser = wifi_parser())]
        wifi: Option<WifiMode>,
        /// Particles of the filter [default: 1000, or the configuration's].
        #[arg(long, allow_negative_numbers = true, value_parser = count(1, MAX_PARTICLES))]
        particles: Option<usize>,
        /// Seed of every random draw [default: 0, or the configuration's].
        #[arg(long)]
        seed: Option<u64>,
        /// The localizer's settings as JSON (the fields of `PhoneConfig`, each optional;
        /// unknown fields are refused). `--wifi`, `--particles` and `--seed` override it.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Write the run's counters here as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Signal maps: build from survey logs, plot, evaluate.
    #[command(subcommand)]
    Map(MapCmd),
    /// Score an estimate log against the truth of a sensor log.
    Eval {
        /// Sensor log with /truth/waypoint (and optionally /truth/pose).
        #[arg(long)]
        log: PathBuf,
        /// Log with /estimate/pose messages.
        #[arg(long)]
        estimates: PathBuf,
        /// Write machine-readable results here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Run the evaluation protocol on a floor of the public dataset.
    EvalFloor {
        /// Floor directories (path_data_files/, floor_info.json, geojson_map.json); with
        /// several, the figures pool every floor's waypoints and `per_floor` holds each one's.
        #[arg(required_unless_present = "venue", conflicts_with = "venue", num_args = 1..)]
        floor_dirs: Vec<PathBuf>,
        /// Evaluate in a whole venue instead: every floor directory of this folder, each test
        /// walk localized with every floor's maps (`--method pf`).
        #[arg(long, requires = "floor")]
        venue: Option<PathBuf>,
        /// With `--venue`: whether each walk's floor is given to the localizer.
        #[arg(long, value_enum, requires = "venue")]
        floor: Option<FloorMode>,
        /// Every K-th trace (sorted by id, the first being index 0) is a test walk.
        #[arg(long, default_value_t = 5, allow_negative_numbers = true, value_parser = count(1, 1_000_000))]
        test_every: usize,
        /// How the test walks are localized.
        #[arg(long, value_enum, default_value_t = Method::Pdr)]
        method: Method,
        /// Start at each test walk's first waypoint (heading unknown) or with no position
        /// (`--method pf` only).
        #[arg(long, value_enum, default_value_t = Start::Waypoint)]
        start: Start,
        /// Which Wi-Fi scans to use [default: all, or the configuration's].
        #[arg(long, value_parser = wifi_parser())]
        wifi: Option<WifiMode>,
        /// Seed of every random draw [default: 0, or the configuration's].
        #[arg(long)]
        seed: Option<u64>,
        /// The localizer's settings as JSON (the fields of `PhoneConfig`, each optional;
        /// unknown fields are refused). `--wifi`, `--particles` and `--seed` override it.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Write machine-readable results here.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Draw each test walk's estimate against its waypoints on the plan (SVG).
        #[arg(long)]
        plots: Option<PathBuf>,
        /// Worker threads [default: all cores].
        #[arg(long, allow_negative_numbers = true, value_parser = count(1, 1024))]
        threads: Option<usize>,
        /// Particles of `--method pf` [default: 1000, or the configuration's].
        #[arg(long, allow_negative_numbers = true, value_parser = count(1, MAX_PARTICLES))]
        particles: Option<usize>,
    },
}

#[derive(Subcommand, Debug)]
enum MapCmd {
    /// Learn Wi-Fi and magnetic maps from survey logs (with tapped waypoints) into a bundle.
    Build {
        /// The floor's GeoJSON plan (`import ilc` writes one).
        #[arg(long, required_unless_present = "venue", conflicts_with = "venue")]
        floorplan: Option<PathBuf>,
        /// Build a venue instead: every floor directory of this folder (each laid out as the
        /// public dataset's floors: plan files and path_data_files), all its traces surveys.
        #[arg(long)]
        venue: Option<PathBuf>,
        /// The map bundle to write (`.lsmap`).
        #[arg(long)]
        out: PathBuf,
        /// Survey positions between taps: odometry anchored at both taps, or linear.
        #[arg(long, value_enum, default_value_t = PositioningArg::Odometry)]
        positions: PositioningArg,
        /// BSSIDs with fewer observations get no map.
        #[arg(long, default_value_t = 20, allow_negative_numbers = true, value_parser = count(1, 1_000_000))]
        min_observations: usize,
        /// Worker threads [default: all cores].
        #[arg(long, allow_negative_numbers = true, value_parser = count(1, 1024))]
        threads: Option<usize>,
        /// Write the build's report here as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Survey logs (MCAP) with tapped waypoints.
        #[arg(required_unless_present = "venue", conflicts_with = "venue")]
        surveys: Vec<PathBuf>,
    },
    /// Assemble floor bundles into one venue bundle.
    Venue {
        /// The venue bundle to write (`.lsmap`).
        #[arg(long)]
        out: PathBuf,
        /// The venue's id [default: the first floor's plan id].
        #[arg(long)]
        id: Option<String>,
        /// The map version (increase it with every release of the venue's maps) [default: the
        /// newest floor bundle's build time, s since 1970].
        #[arg(long)]
        map_version: Option<u64>,
        /// Where every floor frame's origin lies, as LAT,LON (degrees, WGS84): the floors
        /// share one frame.
        #[arg(long, value_parser = lat_lon)]
        origin: Option<(f64, f64)>,
        /// With `--origin`: the frame's +y axis, degrees clockwise from north.
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, requires = "origin")]
        bearing_deg: f64,
        /// The floors, each ORDINAL:NAME=MAP.lsmap (0 the ground floor, negative below).
        #[arg(required = true, value_parser = floor_spec)]
        floors: Vec<(i32, String, PathBuf)>,
    },
    /// Heat maps (SVG) of the strongest BSSIDs' maps, of the path prior and of the magnetic field.
    Plot {
        /// The map bundle (`map build`).
        bundle: PathBuf,
        /// Directory for the SVG files (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// BSSIDs to draw (default: the four most observed).
        #[arg(long)]
        bssid: Vec<String>,
    },
    /// Predict every observation of test logs and score the maps.
    Eval {
        /// The map bundle (`map build`).
        bundle: PathBuf,
        /// Test logs with tapped waypoints, not among the bundle's surveys.
        #[arg(required = true)]
        tests: Vec<PathBuf>,
        /// Survey logs for the nearest-neighbour baseline (default: those the bundle names).
        #[arg(long)]
        surveys: Vec<PathBuf>,
        /// Write the scores here as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Worker threads [default: all cores].
        #[arg(long, allow_negative_numbers = true, value_parser = count(1, 1024))]
        threads: Option<usize>,
    },
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum PositioningArg {
    /// Gait odometry between two taps, stretched to end at the second.
    Odometry,
    /// A straight line at constant speed between two taps.
    Linear,
}

#[derive(Subcommand, Debug)]
enum LogCmd {
    /// Re-index a truncated or unfinished log (an app killed while recording): every message
    /// up to the damage is written to a complete, indexed log.
    Repair {
        /// The damaged log.
        log: PathBuf,
        /// The complete log to write.
        #[arg(long)]
        out: PathBuf,
        /// Write what was recovered here as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

#[derive(Subcommand, Debug)]
enum ImportCmd {
    /// Indoor Location Competition 2.0 floor -> DIR/floorplan.geojson and DIR/logs/<trace>.mcap.
    Ilc {
        /// Floor directory (path_data_files/, floor_info.json, geojson_map.json).
        floor_dir: PathBuf,
        /// Output directory (created if missing).
        #[arg(long)]
        out: PathBuf,
    },
}

/// The most particles a filter may be given.
const MAX_PARTICLES: usize = 1_000_000;

/// A whole-number option in `lo..=hi`.
fn count(lo: usize, hi: usize) -> impl clap::builder::TypedValueParser<Value = usize> {
    move |s: &str| -> Result<usize, String> {
        match s.parse::<usize>() {
            Ok(n) if (lo..=hi).contains(&n) => Ok(n),
            _ => Err(format!("must be a whole number from {lo} to {hi}")),
        }
    }
}

/// A number in `(0, hi]` with its unit.
fn positive(unit: &'static str, hi: f64) -> impl clap::builder::TypedValueParser<Value = f64> {
    move |s: &str| -> Result<f64, String> {
        match s.parse::<f64>() {
            Ok(x) if x > 0.0 && x <= hi => Ok(x),
            _ => Err(format!("must be more than 0 and at most {hi} {unit}")),
        }
    }
}

/// A user error, printed as one line: the outermost message, then each cause that adds to it.
fn render(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let c = cause.to_string();
        if out.is_empty() {
            out = c;
        } else if !out.contains(&c) {
            out.push_str(": ");
            out.push_str(&c);
        }
    }
    out
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        // A returned error is the user's (a file, an argument); a bug panics, and a panic keeps
        // its message and backtrace.
        Err(e) => {
            eprintln!("error: {}", render(&e));
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Import(ImportCmd::Ilc { floor_dir, out }) => {
            let report = import::import_ilc_floor(&floor_dir, &out)?;
            import::print_summary(&report, &out);
            if let Some(failed) = report.traces.iter().find(|t| t.error.is_some()) {
                let more = match report.traces_failed {
                    1 => String::new(),
                    n => format!(" ({n} of {} traces failed; import.json lists them)", report.traces.len()),
                };
                anyhow::bail!("{}{more}", failed.error.as_deref().unwrap_or_default());
            }
        }
        Command::Map(MapCmd::Build {
            floorplan,
            venue,
            out,
            positions,
            min_observations,
            threads,
            json,
            surveys,
        }) => {
            let opts = lodestone_core::bundle::build::MapBuildOptions {
                positioning: match positions {
                    PositioningArg::Odometry => Positioning::Odometry,
                    PositioningArg::Linear => Positioning::Linear,
                },
                wifi: lodestone_core::field::wifi::WifiMapConfig { min_observations, ..Default::default() },
                ..Default::default()
            };
            let threads = threads.unwrap_or_else(import::default_threads);
            json.iter().try_for_each(|j| output_file(j))?;
            match (venue, floorplan) {
                (Some(dir), _) => {
                    let r = map::map_build_venue(&dir, &out, &opts, threads)?;
                    map::print_venue_build(&r, &out);
                    if let Some(j) = json {
                        write_json(&j, &r)?;
                    }
                }
                (None, Some(floorplan)) => {
                    let (r, bytes) = map::map_build(&floorplan, &out, &surveys, &opts, threads)?;
                    map::print_build(&r, &out, bytes);
                    if let Some(j) = json {
                        write_json(&j, &r)?;
                    }
                }
                (None, None) => bail!("map build needs --floorplan PLAN.geojson or --venue DIR"),
            }
        }
        Command::Locate { map: bundle, log, out, start, wifi, particles, seed, config, json } => {
            let config = phone_config(config.as_deref(), wifi, particles, seed)?;
            output_file(&out)?;
            json.iter().try_for_each(|j| output_file(j))?;
            let lo = locate::LocateOptions { start_at_waypoint: start == Start::Waypoint, config };
            let r = locate::locate(&bundle, &log, &out, &lo)?;
            println!(
                "located {} estimates over {} steps, {} Wi-Fi scans used ({} throttled, {} unknown BSSIDs), \
                 {} recoveries; {:.3} s CPU -> {}",
                r.estimates,
                r.steps,
                r.scans_used,
                r.scans_throttled,
                r.unknown_bssids,
                r.recoveries,
                r.cpu_s,
                out.display()
            );
            if let Some(j) = json {
                write_json(&j, &r)?;
            }
        }
        Command::Map(MapCmd::Venue { out, id, map_version, origin, bearing_deg, floors }) => {
            let georef = origin.map(|(lat, lon)| {
                lodestone_core::venue::Georeference::from_anchor(
                    lodestone_core::venue::LonLat { lon_deg: lon, lat_deg: lat },
                    bearing_deg.to_radians(),
                )
            });
            let (v, bytes) = map::map_venue(&out, id, map_version, georef, &floors)?;
            println!(
                "venue {} version {}: {} floors -> {} ({:.2} MB)",
                v.id,
                v.map_version,
                v.floors.len(),
                out.display(),
                bytes as f64 / 1e6
            );
        }
        Command::Map(MapCmd::Plot { bundle, out, bssid }) => {
            let files = map::map_plot(&bundle, &out, &bssid)?;
            println!("{} heat maps in {}", files.len(), out.display());
        }
        Command::Map(MapCmd::Eval { bundle, tests, surveys, json, threads }) => {
            json.iter().try_for_each(|j| output_file(j))?;
            let r =
                map::map_eval(&bundle, &tests, &surveys, threads.unwrap_or_else(import::default_threads))?;
            map::print_eval(&r);
            if let Some(j) = json {
                write_json(&j, &r)?;
            }
        }
        Command::Conveyor { what: ConveyorCommand::Bench { runs, json } } => {
            json.iter().try_for_each(|j| output_file(j))?;
            let bars = lodestone_mapping::progress::Bars::default();
            let b = lodestone_mapping::conveyor::bench(runs, import::default_threads(), &bars);
            lodestone_mapping::conveyor::print(&b);
            if let Some(path) = json {
                write_json(&path, &b)?;
            }
        }
        Command::Log(LogCmd::Repair { log, out, json }) => {
            output_file(&out)?;
            json.iter().try_for_each(|j| output_file(j))?;
            let (l, err) = input::read_log_recovering(&log)?;
            let meta = l.meta.clone().unwrap_or_else(|| {
                lodestone_core::log::LogMeta::new("unknown", "repaired", lodestone_core::log::TimeBase::Boot)
            });
            lodestone_core::log::write_log(&out, &meta, &l.events)
                .map_err(|e| input::file_error(&out, format!("cannot write: {e}")))?;
            let report = serde_json::json!({
                "messages": l.events.len(),
                "truncated": err.is_some(),
                "damage": err.as_ref().map(|e| e.to_string()),
                "header_found": l.meta.is_some(),
            });
            match &err {
                Some(e) => println!(
                    "{}: {} messages recovered up to the damage ({e}); written to {}",
                    log.display(),
                    l.events.len(),
                    out.display()
                ),
                None => println!(
                    "{}: intact, {} messages; re-indexed to {}",
                    log.display(),
                    l.events.len(),
                    out.display()
                ),
            }
            if let Some(p) = json {
                write_json(&p, &report)?;
            }
        }
        Command::Humanoid { what: HumanoidCommand::Bench { runs, json } } => {
            json.iter().try_for_each(|j| output_file(j))?;
            let bars = lodestone_mapping::progress::Bars::default();
            let b = lodestone_mapping::humanoid::bench(runs, import::default_threads(), &bars);
            lodestone_mapping::humanoid::print(&b);
            if let Some(path) = json {
                write_json(&path, &b)?;
            }
        }
        Command::Demo { out, seed } => {
            let r = demo::run_demo(&out, seed)?;
            demo::print_demo(&r, &out);
        }
        Command::Simulate { plan, seconds, carry, imu_hz, wifi_interval_s, seed, world_seed, out } => {
            let plan = simulate::load_plan(&plan)?;
            output_file(&out)?;
            let cfg = SimConfig {
                seconds,
                imu_hz,
                carry: carry.into(),
                wifi_interval_s,
                seed,
                world_seed,
                ..SimConfig::default()
            };
            let sim = simulate::simulate_to_file(&plan, &cfg, &out)?;
            simulate::print_summary(&sim, &cfg, &out);
        }
        Command::Eval { log, estimates, json } => {
            json.iter().try_for_each(|j| output_file(j))?;
            let r = eval::eval_log(&log, &estimates)?;
            eval::print_log_eval(&r);
            if let Some(j) = json {
                write_json(&j, &r)?;
            }
        }
        Command::EvalFloor {
            floor_dirs,
            venue,
            floor,
            test_every,
            method,
            start,
            wifi,
            seed,
            config,
            json,
            plots,
            threads,
            particles,
        } => {
            json.iter().try_for_each(|j| output_file(j))?;
            if let Some(dir) = &plots {
                output_dir(dir)?;
            }
            let config = phone_config(config.as_deref(), wifi, particles, seed)?;
            let threads = threads.unwrap_or_else(import::default_threads);
            let pb = lodestone_mapping::progress::bar(0, "eval-floor");
            let mut floors = Vec::new();
            if let Some(dir) = &venue {
                let opts =
                    FloorEvalOptions { floor_dir: dir.clone(), test_every, method, start, threads, config };
                floors = eval::eval_venue(dir, floor.unwrap_or(FloorMode::Unknown), &opts, &pb)?;
            }
            for floor_dir in floor_dirs {
                let opts = FloorEvalOptions { floor_dir, test_every, method, start, threads, config };
                floors.push(eval::eval_floor_with(&opts, &pb)?);
            }
            pb.finish_and_clear();
            if let Some(dir) = &plots {
                for (r, plan) in &floors {
                    for t in &r.per_trace {
                        let title = format!(
                            "{} {:?}: mean {:.1} m",
                            t.trace,
                            r.method,
                            t.summary.mean_m.unwrap_or(f64::NAN)
                        );
                        let path = dir.join(format!("{}.svg", t.trace));
                        plot::plot_trace(plan, &t.waypoints, &t.estimates, &t.clouds, &title, &path)?;
                    }
                }
            }
            if floors.len() == 1 && venue.is_none() {
                let (r, _) = &floors[0];
                eval::print_floor_eval(r);
                if let Some(j) = json {
                    write_json(&j, r)?;
                }
            } else {
                let m = eval::pool_floors(floors.into_iter().map(|(r, _)| r).collect())?;
                eval::print_multi_floor_eval(&m);
                if let Some(j) = json {
                    write_json(&j, &m)?;
                }
            }
            if let Some(dir) = plots {
                println!("plots: {}", dir.display());
            }
        }
    }
    Ok(())
}

/// `--wifi`'s values, with their help.
fn wifi_parser() -> impl clap::builder::TypedValueParser<Value = WifiMode> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new([
        PossibleValue::new("all").help("Every scan"),
        PossibleValue::new("throttled").help("At most 4 scans per 2 minutes (Android 9+ foreground limit)"),
        PossibleValue::new("off").help("No Wi-Fi"),
    ])
    .map(|s| s.parse::<WifiMode>().unwrap_or_default())
}

/// The localizer's settings: the configuration file's (the defaults without one), then the
/// options given on the command line.
fn phone_config(
    path: Option<&std::path::Path>,
    wifi: Option<WifiMode>,
    particles: Option<usize>,
    seed: Option<u64>,
) -> Result<PhoneConfig> {
    let mut cfg = match path {
        None => PhoneConfig::default(),
        Some(p) => input::read_json(p, "a localizer configuration")?,
    };
    cfg.wifi = wifi.unwrap_or(cfg.wifi);
    cfg.particles = particles.unwrap_or(cfg.particles);
    cfg.seed = seed.unwrap_or(cfg.seed);
    Ok(cfg)
}

/// `LAT,LON` in degrees on the globe.
fn lat_lon(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = s.split_once(',').ok_or("expected LAT,LON (degrees)")?;
    let (lat, lon): (f64, f64) = (
        a.trim().parse().map_err(|_| "latitude: not a number")?,
        b.trim().parse().map_err(|_| "longitude: not a number")?,
    );
    if !(-90.0..=90.0).contains(&lat) || !(-180.0..=180.0).contains(&lon) {
        return Err(format!("{lat}, {lon}: not a latitude and longitude in degrees"));
    }
    Ok((lat, lon))
}

/// `ORDINAL:NAME=MAP.lsmap`.
fn floor_spec(s: &str) -> Result<(i32, String, PathBuf), String> {
    let (head, path) = s.split_once('=').ok_or("expected ORDINAL:NAME=MAP.lsmap")?;
    let (ord, name) = head.split_once(':').ok_or("expected ORDINAL:NAME=MAP.lsmap")?;
    let ord: i32 = ord.trim().parse().map_err(|_| format!("{ord}: the ordinal is not an integer"))?;
    if name.trim().is_empty() || path.is_empty() {
        return Err("expected ORDINAL:NAME=MAP.lsmap with a name and a file".into());
    }
    Ok((ord, name.trim().to_string(), PathBuf::from(path)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    /// Every subcommand and every option and positional argument has a description in `--help`.
    #[test]
    fn help_describes_everything() {
        fn walk(cmd: &clap::Command, path: &str, missing: &mut Vec<String>) {
            let path = format!("{path} {}", cmd.get_name());
            if cmd.get_about().is_none() {
                missing.push(path.clone());
            }
            for arg in cmd.get_arguments() {
                let builtin = matches!(arg.get_id().as_str(), "help" | "version");
                if !builtin && arg.get_help().is_none() {
                    missing.push(format!("{path} {}", arg.get_id()));
                }
                for v in arg.get_possible_values() {
                    if v.get_help().is_none() {
                        missing.push(format!("{path} {} {}", arg.get_id(), v.get_name()));
                    }
                }
            }
            for sub in cmd.get_subcommands().filter(|s| s.get_name() != "help") {
                walk(sub, &path, missing);
            }
        }
        let mut missing = Vec::new();
        walk(&Cli::command(), "", &mut missing);
        assert!(missing.is_empty(), "no help text: {missing:#?}");
    }

    #[test]
    fn a_cause_already_in_the_message_is_not_repeated() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let e = anyhow::Error::new(io).context("x.mcap: no such file");
        assert_eq!(render(&e), "x.mcap: no such file");
        let e = anyhow::anyhow!("disk full").context("writing x.mcap");
        assert_eq!(render(&e), "writing x.mcap: disk full");
    }
}
