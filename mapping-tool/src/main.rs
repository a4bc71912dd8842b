//! `lodestone`: the Lodestone command line. Its contract: docs/design.md.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use lodestone_core::field::survey::Positioning;
use lodestone_core::phone::{PhoneConfig, WifiMode};
use lodestone_core::sim::SimConfig;
use lodestone_mapping::eval::{self, FloorEvalOptions, Method, Start};
use lodestone_mapping::simulate::{self, CarryArg};
use lodestone_mapping::{demo, import, locate, map, plot};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(name = "lodestone", version, about = "Lodestone indoor positioning: import, evaluate, plot")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum ConveyorCommand {
    /// Thesis §4.1.3 on simulated drives: particle filters (3-D, 2-D) over particle counts and
    /// process noises, UKF, EKF, the offline optimizer and disturbance mapping.
    Bench {
        #[arg(long, default_value_t = 100)]
        runs: usize,
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

#[derive(Subcommand, Debug)]
enum HumanoidCommand {
    /// The multi-hypothesis UKF against the particle filter on simulated SPL runs.
    Bench {
        #[arg(long, default_value_t = 20)]
        runs: usize,
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

#[derive(Subcommand, Debug)]
enum Command {
    /// The whole pipeline on the built-in office: simulate a survey and a walk, localize,
    /// print an error table and write plots.
    Demo {
        #[arg(long, default_value = "lodestone-demo")]
        out: PathBuf,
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
        #[arg(long, allow_negative_numbers = true)]
        seconds: f64,
        #[arg(long, value_enum, default_value_t = CarryArg::Hand)]
        carry: CarryArg,
        #[arg(long, default_value_t = 50.0)]
        imu_hz: f64,
        #[arg(long, default_value_t = 3.0)]
        wifi_interval_s: f64,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Seed of the building (access points, magnetic disturbances); default: --seed. Walks
        /// with the same world seed walk through the same building (a survey and a test walk).
        #[arg(long)]
        world_seed: Option<u64>,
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
        #[arg(long)]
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
        /// Floor directory (path_data_files/, floor_info.json, geojson_map.json).
        floor_dir: PathBuf,
        /// Every K-th trace (sorted by id, the first being index 0) is a test walk.
        #[arg(long, default_value_t = 5)]
        test_every: usize,
        #[arg(long, value_enum, default_value_t = Method::Pdr)]
        method: Method,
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
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Particles of `--method pf` [default: 1000, or the configuration's].
        #[arg(long)]
        particles: Option<usize>,
    },
}

#[derive(Subcommand, Debug)]
enum MapCmd {
    /// Learn Wi-Fi and magnetic maps from survey logs (with tapped waypoints) into a bundle.
    Build {
        #[arg(long)]
        floorplan: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Survey positions between taps: odometry anchored at both taps, or linear.
        #[arg(long, value_enum, default_value_t = PositioningArg::Odometry)]
        positions: PositioningArg,
        /// BSSIDs with fewer observations get no map.
        #[arg(long, default_value_t = 20)]
        min_observations: usize,
        #[arg(long)]
        threads: Option<usize>,
        #[arg(long)]
        json: Option<PathBuf>,
        #[arg(required = true)]
        surveys: Vec<PathBuf>,
    },
    /// Heat maps (SVG) of the strongest BSSIDs' maps, of the path prior and of the magnetic field.
    Plot {
        bundle: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// BSSIDs to draw (default: the four most observed).
        #[arg(long)]
        bssid: Vec<String>,
    },
    /// Predict every observation of test logs and score the maps.
    Eval {
        bundle: PathBuf,
        #[arg(required = true)]
        tests: Vec<PathBuf>,
        /// Survey logs for the nearest-neighbour baseline (default: those the bundle names).
        #[arg(long)]
        surveys: Vec<PathBuf>,
        #[arg(long)]
        json: Option<PathBuf>,
        #[arg(long)]
        threads: Option<usize>,
    },
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum PositioningArg {
    Odometry,
    Linear,
}

#[derive(Subcommand, Debug)]
enum LogCmd {
    /// Re-index a truncated or unfinished log (an app killed while recording): every message
    /// up to the damage is written to a complete, indexed log.
    Repair {
        log: PathBuf,
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

#[derive(Subcommand, Debug)]
enum ImportCmd {
    /// Indoor Location Competition 2.0 floor -> DIR/floorplan.geojson and DIR/logs/<trace>.mcap.
    Ilc {
        floor_dir: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
}

fn write_json(path: &PathBuf, value: &impl serde::Serialize) -> Result<()> {
    std::fs::write(path, serde_json::to_vec_pretty(value)?)
        .with_context(|| format!("writing {}", path.display()))
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Import(ImportCmd::Ilc { floor_dir, out }) => {
            let report = import::import_ilc_floor(&floor_dir, &out)?;
            import::print_summary(&report, &out);
            if report.traces_failed > 0 {
                anyhow::bail!("{} of {} traces failed to import", report.traces_failed, report.traces.len());
            }
        }
        Command::Map(MapCmd::Build {
            floorplan,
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
            let (r, bytes) = map::map_build(&floorplan, &out, &surveys, &opts, threads)?;
            map::print_build(&r, &out, bytes);
            if let Some(j) = json {
                write_json(&j, &r)?;
            }
        }
        Command::Locate { map: bundle, log, out, start, wifi, particles, seed, config, json } => {
            let config = phone_config(config.as_deref(), wifi, particles, seed)?;
            let lo = locate::LocateOptions {
                start_at_waypoint: start == Start::Waypoint,
                config: PhoneConfig { particles: config.particles.max(1), ..config },
            };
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
        Command::Map(MapCmd::Plot { bundle, out, bssid }) => {
            let files = map::map_plot(&bundle, &out, &bssid)?;
            println!("{} heat maps in {}", files.len(), out.display());
        }
        Command::Map(MapCmd::Eval { bundle, tests, surveys, json, threads }) => {
            let r =
                map::map_eval(&bundle, &tests, &surveys, threads.unwrap_or_else(import::default_threads))?;
            map::print_eval(&r);
            if let Some(j) = json {
                write_json(&j, &r)?;
            }
        }
        Command::Conveyor { what: ConveyorCommand::Bench { runs, json } } => {
            let b = lodestone_mapping::conveyor::bench(runs, lodestone_mapping::import::default_threads());
            lodestone_mapping::conveyor::print(&b);
            if let Some(path) = json {
                std::fs::write(&path, serde_json::to_string_pretty(&b)?)?;
            }
        }
        Command::Log(LogCmd::Repair { log, out, json }) => {
            let (l, err) = lodestone_core::log::read_log_recovering(&log)
                .with_context(|| format!("opening {}", log.display()))?;
            let meta = l.meta.clone().unwrap_or_else(|| {
                lodestone_core::log::LogMeta::new("unknown", "repaired", lodestone_core::log::TimeBase::Boot)
            });
            lodestone_core::log::write_log(&out, &meta, &l.events)
                .with_context(|| format!("writing {}", out.display()))?;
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
            let b = lodestone_mapping::humanoid::bench(runs, lodestone_mapping::import::default_threads());
            lodestone_mapping::humanoid::print(&b);
            if let Some(path) = json {
                std::fs::write(&path, serde_json::to_string_pretty(&b)?)?;
            }
        }
        Command::Demo { out, seed } => {
            let r = demo::run_demo(&out, seed)?;
            demo::print_demo(&r, &out);
        }
        Command::Simulate { plan, seconds, carry, imu_hz, wifi_interval_s, seed, world_seed, out } => {
            let plan = simulate::load_plan(&plan)?;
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
            let r = eval::eval_log(&log, &estimates)?;
            eval::print_log_eval(&r);
            if let Some(j) = json {
                write_json(&j, &r)?;
            }
        }
        Command::EvalFloor {
            floor_dir,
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
            let opts = FloorEvalOptions {
                floor_dir,
                test_every,
                method,
                start,
                threads: threads.unwrap_or_else(import::default_threads),
                config: phone_config(config.as_deref(), wifi, particles, seed)?,
            };
            let (r, plan) = eval::eval_floor(&opts)?;
            eval::print_floor_eval(&r);
            if let Some(j) = json {
                write_json(&j, &r)?;
            }
            if let Some(dir) = plots {
                std::fs::create_dir_all(&dir)?;
                for t in &r.per_trace {
                    let title = format!(
                        "{} {:?}: mean {:.1} m",
                        t.trace,
                        r.method,
                        t.summary.mean_m.unwrap_or(f64::NAN)
                    );
                    plot::plot_trace(
                        &plan,
                        &t.waypoints,
                        &t.estimates,
                        &t.clouds,
                        &title,
                        &dir.join(format!("{}.svg", t.trace)),
                    )?;
                }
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
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            serde_json::from_str(&text)
                .with_context(|| format!("{}: not a localizer configuration", p.display()))?
        }
    };
    cfg.wifi = wifi.unwrap_or(cfg.wifi);
    cfg.particles = particles.unwrap_or(cfg.particles);
    cfg.seed = seed.unwrap_or(cfg.seed);
    Ok(cfg)
}
