//! `lodestone eval` and `lodestone eval-floor` (docs/design.md, "Evaluation protocol").

use crate::input::{Needs, file_error, read_log_with};
use anyhow::{Result, bail};
use lodestone_core::bundle::build::{MapBuildOptions, build_maps};
use lodestone_core::eval::{ErrorStats, ScoredPoint, after_fix, first_fix, score_at_waypoints};
use lodestone_core::event::{PositionEstimate, SensorEvent, TimeNs, Waypoint, truth_poses_of, waypoints_of};
use lodestone_core::exec::{Executor, Threads};
use lodestone_core::gait::calibration::DisplacementPair;
use lodestone_core::gait::track::{
    StepModel, dead_reckoning, fit_step_model, select_step_model, survey_pairs,
};
use lodestone_core::geometry::{FloorPlan, Vec2};
use lodestone_core::ilc;
use lodestone_core::pdr::BaselinePdr;
use lodestone_core::phone::replay::replay;
use lodestone_core::phone::{PhoneConfig, PhoneMaps, WifiMode};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Localization method of `eval-floor`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Gait odometry (orientation Kalman filter + sliding-DFT step analysis) from the first
    /// waypoint, no map; stride scale and heading offset calibrated on the survey walks.
    Pdr,
    /// The placeholder baseline: OS rotation vector heading, fixed 0.7 m stride, step peaks.
    Baseline,
    /// The particle filter: gait odometry, walls, Wi-Fi and magnetic maps built from the
    /// survey walks.
    Pf,
}

/// How the localizer is started.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Start {
    /// At the first waypoint (position known, heading unknown).
    Waypoint,
    /// With no position.
    Unknown,
}

/// Whether a venue evaluation tells the localizer each walk's floor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FloorMode {
    /// Every floor of the venue is in question from the start.
    Unknown,
    /// The walk's floor is given (its start's floor, or its only floor for a global start).
    Given,
}

/// How well a venue's localizer found the floors of a set of walks.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct FloorFigures {
    /// Share of the scored waypoints whose estimate is on the walk's floor (0 to 1).
    pub floor_accuracy: f64,
    /// Median over the walks whose floor settled right of the time (s since the walk's first
    /// sample) from which every estimate is on the walk's floor.
    pub time_to_floor_s: Option<f64>,
    /// Share of the walks whose last estimate is on their floor.
    pub walks_floor_settled: f64,
}

impl FloorFigures {
    fn of(walks: &[TraceEval]) -> Option<FloorFigures> {
        let floors: Vec<&TraceFloor> = walks.iter().filter_map(|t| t.floor.as_ref()).collect();
        if floors.is_empty() {
            return None;
        }
        let (right, n) = floors.iter().fold((0usize, 0usize), |(r, n), f| (r + f.right, n + f.scored));
        let times: Vec<Option<f64>> = floors.iter().map(|f| f.time_to_floor_s).collect();
        Some(FloorFigures {
            floor_accuracy: if n == 0 { 0.0 } else { right as f64 / n as f64 },
            time_to_floor_s: median_time_to_fix(&times),
            walks_floor_settled: times.iter().filter(|t| t.is_some()).count() as f64 / floors.len() as f64,
        })
    }
}

/// One walk's floor, from a venue's localizer.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TraceFloor {
    /// Scored waypoints, and those whose estimate was on the walk's floor.
    pub scored: usize,
    pub right: usize,
    /// Seconds from the walk's first sample until the floor is right and stays right
    /// (`null`: the last estimate is on another floor).
    pub time_to_floor_s: Option<f64>,
}

/// Statistics of a set of scored points, with nulls when there are none.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Summary {
    pub waypoints: usize,
    pub mean_m: Option<f64>,
    pub median_m: Option<f64>,
    pub p75_m: Option<f64>,
    pub p90_m: Option<f64>,
    pub max_m: Option<f64>,
}

impl Summary {
    pub fn of(errors: &[f64]) -> Summary {
        match ErrorStats::from_errors(errors) {
            None => Summary::default(),
            Some(s) => Summary {
                waypoints: s.n,
                mean_m: Some(s.mean_m),
                median_m: Some(s.median_m),
                p75_m: Some(s.p75_m),
                p90_m: Some(s.p90_m),
                max_m: Some(s.max_m),
            },
        }
    }
}

/// Result of `lodestone eval`.
#[derive(Debug, Clone, Serialize)]
pub struct LogEval {
    pub log: PathBuf,
    pub estimates: PathBuf,
    /// Statistics at the waypoints after the first (the first is where a tracked walk starts).
    #[serde(flatten)]
    pub summary: Summary,
    /// Waypoints that came before the first estimate.
    pub unscored: usize,
    /// Seconds from the log's first record to the first estimate declared fixed (`null`:
    /// none is).
    pub time_to_fix_s: Option<f64>,
    /// Against the dense truth (`/truth/pose`), when the log has it (simulated logs).
    pub dense: Option<Summary>,
    pub points: Vec<ScoredPoint>,
}

fn estimates_of(events: &[SensorEvent]) -> Vec<PositionEstimate> {
    let mut v: Vec<PositionEstimate> = events
        .iter()
        .filter_map(|e| if let SensorEvent::Estimate(p) = e { Some(*p) } else { None })
        .collect();
    v.sort_by_key(|e| e.t_ns);
    v
}

/// Scores an estimate log against the truth in a sensor log.
pub fn eval_log(log: &Path, estimates: &Path) -> Result<LogEval> {
    let truth = read_log_with(log, &[Needs::Waypoints])?;
    let est = read_log_with(estimates, &[Needs::Estimates])?;
    let ests = estimates_of(&est.events);
    let wps = waypoints_of(&truth.events);
    if wps.len() < 2 {
        return Err(file_error(
            log,
            "holds one tapped waypoint: the first is the start, a second is needed to score",
        ));
    }
    let (points, unscored) = score_at_waypoints(wps.get(1..).unwrap_or_default(), &ests);
    let errors: Vec<f64> = points.iter().map(|p| p.error_m).collect();
    let t0 = truth.events.iter().map(SensorEvent::t_ns).min().unwrap_or(0);
    let poses = truth_poses_of(&truth.events);
    let dense = (!poses.is_empty()).then(|| {
        let as_wp: Vec<Waypoint> =
            poses.iter().map(|p| Waypoint { t_ns: p.t_ns, x_m: p.x_m, y_m: p.y_m, floor: p.floor }).collect();
        let (pts, _) = score_at_waypoints(&as_wp, &ests);
        Summary::of(&pts.iter().map(|p| p.error_m).collect::<Vec<_>>())
    });
    Ok(LogEval {
        log: log.to_path_buf(),
        estimates: estimates.to_path_buf(),
        summary: Summary::of(&errors),
        unscored,
        time_to_fix_s: seconds_since(first_fix(&ests), t0),
        dense,
        points,
    })
}

/// Options of `eval-floor`.
#[derive(Debug, Clone)]
pub struct FloorEvalOptions {
    pub floor_dir: PathBuf,
    pub test_every: usize,
    pub method: Method,
    pub start: Start,
    pub threads: usize,
    /// The localizer's settings of `--method pf` (its Wi-Fi mode and seed are reported for
    /// every method).
    pub config: PhoneConfig,
}

/// One test walk's result.
#[derive(Debug, Clone, Serialize)]
pub struct TraceEval {
    pub trace: String,
    #[serde(flatten)]
    pub summary: Summary,
    pub unscored: usize,
    /// Seconds from the walk's first sample to the first estimate the localizer declared
    /// fixed (`null`: it never did).
    pub time_to_fix_s: Option<f64>,
    /// The errors at the scored waypoints from the fix on (empty without a fix).
    pub errors_after_fix_m: Vec<f64>,
    /// With `--venue`: how the floor was found.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub floor: Option<TraceFloor>,
    pub cpu_s: f64,
    pub errors_m: Vec<f64>,
    #[serde(skip)]
    pub os_heading_diff_rad: Vec<f64>,
    /// The walk's first sample time (the origin of its times to fix).
    #[serde(skip)]
    pub t0_ns: TimeNs,
    #[serde(skip)]
    pub estimates: Vec<PositionEstimate>,
    #[serde(skip)]
    pub waypoints: Vec<Waypoint>,
    /// Particle positions (a sample) at each waypoint time, for `--method pf` plots.
    #[serde(skip)]
    pub clouds: Vec<Vec<Vec2>>,
}

/// A trace that could not be used.
#[derive(Debug, Clone, Serialize)]
pub struct SkippedTrace {
    pub trace: String,
    pub error: String,
}

/// The JSON fields of `eval-floor` that the contract (docs/design.md) requires.
pub const FLOOR_EVAL_CONTRACT_FIELDS: [&str; 17] = [
    "floor",
    "method",
    "start",
    "wifi",
    "traces",
    "waypoints",
    "mean_m",
    "median_m",
    "p75_m",
    "p90_m",
    "max_m",
    "time_to_fix_s",
    "walks_fixed",
    "mean_after_fix_m",
    "p90_after_fix_m",
    "cpu_s",
    "per_trace",
];

/// Result of `eval-floor`; the field names are the contract of docs/design.md.
#[derive(Debug, Clone, Serialize)]
pub struct FloorEval {
    pub floor: String,
    pub method: Method,
    pub start: Start,
    pub wifi: WifiMode,
    pub seed: u64,
    pub test_every: usize,
    /// Test walks evaluated.
    pub traces: usize,
    /// Survey walks available for building maps.
    pub surveys: usize,
    /// Scored waypoints over all test walks and their error statistics.
    #[serde(flatten)]
    pub summary: Summary,
    /// Median over the walks that got a fix of the time (s since the walk's first sample)
    /// to the localizer's first declared fix; `null` when none did.
    pub time_to_fix_s: Option<f64>,
    /// Share of the test walks that got a fix (0 to 1).
    pub walks_fixed: f64,
    /// Mean and p90 error at the scored waypoints from each walk's fix on.
    pub mean_after_fix_m: Option<f64>,
    pub p90_after_fix_m: Option<f64>,
    /// With `--venue`: the floor figures.
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub floors: Option<FloorFigures>,
    /// CPU seconds spent localizing (import and map building excluded).
    pub cpu_s: f64,
    /// Step model fitted on the survey walks (methods pdr and pf), as `cadence_weight`,
    /// `stride_scale`, `heading_offset_deg`, `pairs`, `rms_residual_m`.
    #[serde(serialize_with = "step_model_report")]
    pub calibration: Option<StepModel>,
    /// Median |our walking heading − OS rotation vector heading| over all steps (method pdr).
    pub os_heading_diff_median_deg: Option<f64>,
    pub skipped_traces: Vec<SkippedTrace>,
    pub per_trace: Vec<TraceEval>,
}

/// A fitted step model in `eval-floor`'s JSON: the heading offset in degrees.
fn step_model_report<S: serde::Serializer>(m: &Option<StepModel>, s: S) -> Result<S::Ok, S::Error> {
    #[derive(Serialize)]
    struct Report {
        cadence_weight: f64,
        stride_scale: f64,
        heading_offset_deg: f64,
        pairs: usize,
        rms_residual_m: f64,
        os_heading_guard_deg: Option<f64>,
        amplitude_exponent: f64,
    }
    m.map(|m| Report {
        cadence_weight: m.cadence_weight,
        stride_scale: m.stride_scale,
        heading_offset_deg: m.heading_offset_rad.to_degrees(),
        pairs: m.pairs,
        rms_residual_m: m.rms_residual_m,
        os_heading_guard_deg: m.os_heading_guard_rad.map(f64::to_degrees),
        amplitude_exponent: m.amplitude_exponent,
    })
    .serialize(s)
}

/// The median of the walks' times to fix over the walks that got one.
fn median_time_to_fix(times: &[Option<f64>]) -> Option<f64> {
    let mut v: Vec<f64> = times.iter().flatten().copied().collect();
    v.sort_by(f64::total_cmp);
    lodestone_core::eval::percentile_sorted(&v, 50.0)
}

/// `t_ns` in seconds since `t0_ns`.
fn seconds_since(t_ns: Option<TimeNs>, t0_ns: TimeNs) -> Option<f64> {
    t_ns.map(|t| t.saturating_sub(t0_ns) as f64 * 1e-9)
}

/// The events of one walk.
pub type Walk = Vec<SensorEvent>;

/// Reads a public-dataset floor and the events of its test and survey walks (the protocol's
/// split, every `k`-th trace a test walk); unreadable traces come back empty.
pub fn load_floor_split(
    floor_dir: &Path,
    k: usize,
    threads: usize,
) -> Result<(ilc::IlcFloor, Vec<Walk>, Vec<Walk>)> {
    let floor = crate::import::read_ilc_floor(floor_dir)?;
    let paths = ilc::list_traces(floor_dir)?;
    let (tests, surveys) = split_traces(&paths, k.max(1));
    let load = |ps: &[&PathBuf]| -> Vec<Vec<SensorEvent>> {
        Threads(threads).map(ps, &|p| ilc::read_trace(p).map(|t| t.events).unwrap_or_default())
    };
    Ok((floor, load(&tests), load(&surveys)))
}

/// The events of every trace in `paths`, read on `threads` workers; the first unreadable
/// trace is the error.
pub fn read_traces(paths: &[PathBuf], threads: usize) -> Result<Vec<Walk>> {
    let refs: Vec<&PathBuf> = paths.iter().collect();
    let walks = Threads(threads).map(&refs, &|p| ilc::read_trace(p).map(|t| t.events));
    Ok(walks.into_iter().collect::<Result<Vec<Walk>, _>>()?)
}

/// The protocol's split: sorted traces, every `k`-th (from index 0) a test walk, the rest
/// surveys.
pub fn split_traces(sorted: &[PathBuf], k: usize) -> (Vec<&PathBuf>, Vec<&PathBuf>) {
    let (tests, surveys): (Vec<_>, Vec<_>) = sorted.iter().enumerate().partition(|(i, _)| i % k == 0);
    (tests.into_iter().map(|(_, p)| p).collect(), surveys.into_iter().map(|(_, p)| p).collect())
}

/// Runs the evaluation protocol on one floor directory of the public dataset.
pub fn eval_floor(opts: &FloorEvalOptions) -> Result<(FloorEval, FloorPlan)> {
    let pb = crate::progress::bar(0, "eval-floor");
    let r = eval_floor_with(opts, &pb);
    pb.finish_and_clear();
    r
}

/// [`eval_floor`] advancing `pb` (lengthened by this floor's work) instead of bars of its own.
pub fn eval_floor_with(
    opts: &FloorEvalOptions,
    pb: &indicatif::ProgressBar,
) -> Result<(FloorEval, FloorPlan)> {
    let prepared = prepare_floor(opts, &opts.floor_dir, pb)?;
    let maps = prepared.maps.clone();
    let model = prepared.model.unwrap_or(StepModel::DEFAULT);
    let engine = Engine::Floor(maps.as_ref());
    floor_report(prepared, opts, pb, |p| evaluate_trace(p, opts, &model, engine))
}

/// A floor ready for its test walks: read, split, and (except for the baseline) its step
/// model and (`pf`) its maps learned from the surveys.
struct PreparedFloor {
    floor: ilc::IlcFloor,
    tests: Vec<PathBuf>,
    surveys: usize,
    maps: Option<Arc<PhoneMaps>>,
    model: Option<StepModel>,
}

fn prepare_floor(
    opts: &FloorEvalOptions,
    floor_dir: &Path,
    pb: &indicatif::ProgressBar,
) -> Result<PreparedFloor> {
    if opts.test_every == 0 || (opts.test_every == 1 && opts.method != Method::Baseline) {
        bail!(
            "--test-every must be at least 2 for --method {} (every trace a test walk leaves no survey)",
            format!("{:?}", opts.method).to_lowercase()
        );
    }
    if opts.start == Start::Unknown && opts.method != Method::Pf {
        bail!(
            "--method {:?} is dead reckoning from the first waypoint: it needs --start waypoint",
            opts.method
        );
    }
    let floor = crate::import::read_ilc_floor(floor_dir)?;
    let paths = ilc::list_traces(floor_dir)?;
    if paths.is_empty() {
        return Err(file_error(&floor_dir.join("path_data_files"), "holds no traces (*.txt or *.txt.gz)"));
    }
    let (tests, surveys) = split_traces(&paths, opts.test_every);
    let exec = Threads(opts.threads);
    let bar = crate::progress::OneBar(pb);
    pb.set_message(floor.plan.floor_id.clone());
    pb.inc_length((tests.len() + if opts.method == Method::Baseline { 0 } else { surveys.len() }) as u64);
    let mut maps = None;
    let model = match opts.method {
        Method::Pf => {
            // Maps and step model from the surveys only.
            let events = exec.map(&surveys, &|p| {
                let e = ilc::read_trace(p).map(|t| t.events);
                pb.inc(1);
                e
            });
            let events = events.into_iter().collect::<Result<Vec<Vec<SensorEvent>>, _>>()?;
            let refs: Vec<&[SensorEvent]> = events.iter().map(|e| e.as_slice()).collect();
            let model = fit_step_model(&refs, &exec);
            let built = build_maps(&refs, &floor.plan, &MapBuildOptions::default(), &exec, &bar)?;
            maps = Some(Arc::new(built.into_phone_maps(floor.plan.clone())));
            Some(model.unwrap_or(StepModel::DEFAULT))
        }
        Method::Pdr => {
            // Pairs per survey and per cadence weight.
            let per_survey = exec.map(&surveys, &|p| {
                let pairs = ilc::read_trace(p).map(|t| survey_pairs(&t.events));
                pb.inc(1);
                pairs
            });
            let per_survey =
                per_survey.into_iter().collect::<Result<Vec<Vec<Vec<DisplacementPair>>>, _>>()?;
            // Without surveys there is nothing to learn from: no correction.
            Some(select_step_model(&per_survey).unwrap_or(StepModel::DEFAULT))
        }
        Method::Baseline => None,
    };
    Ok(PreparedFloor {
        floor,
        tests: tests.into_iter().cloned().collect(),
        surveys: surveys.len(),
        maps,
        model,
    })
}

/// Localizes the floor's test walks (`run`, one per walk, on the floor's threads) and gathers
/// the floor's result.
fn floor_report(
    prepared: PreparedFloor,
    opts: &FloorEvalOptions,
    pb: &indicatif::ProgressBar,
    run: impl Fn(&Path) -> Result<TraceEval> + Sync,
) -> Result<(FloorEval, FloorPlan)> {
    let PreparedFloor { floor, tests, surveys, model, .. } = prepared;
    let exec = Threads(opts.threads);
    let refs: Vec<&PathBuf> = tests.iter().collect();
    let results = exec.map(&refs, &|p| {
        let r = run(p);
        pb.inc(1);
        r
    });
    let mut per_trace = Vec::new();
    let mut skipped = Vec::new();
    for (r, p) in results.into_iter().zip(&tests) {
        match r {
            Ok(t) => per_trace.push(t),
            // A trace that cannot be read is damaged data, not a walk to leave out.
            Err(e) if e.is::<ilc::IlcError>() => return Err(e),
            Err(e) => skipped.push(SkippedTrace { trace: ilc::trace_id(p), error: format!("{e:#}") }),
        }
    }
    let f = WalkFigures::of(&per_trace);
    let report = FloorEval {
        floor: floor.plan.floor_id.clone(),
        method: opts.method,
        start: opts.start,
        wifi: opts.config.wifi,
        seed: opts.config.seed,
        test_every: opts.test_every,
        traces: per_trace.len(),
        surveys,
        summary: f.summary,
        time_to_fix_s: f.time_to_fix_s,
        walks_fixed: f.walks_fixed,
        mean_after_fix_m: f.mean_after_fix_m,
        p90_after_fix_m: f.p90_after_fix_m,
        floors: f.floors,
        cpu_s: f.cpu_s,
        calibration: model,
        os_heading_diff_median_deg: f.os_heading_diff_median_deg,
        skipped_traces: skipped,
        per_trace,
    };
    Ok((report, floor.plan))
}

/// `eval-floor --venue`: every floor directory of `venue_dir` under the protocol (each
/// floor's maps and step model from its own surveys), each test walk localized in the whole
/// venue — on its own floor with [`FloorMode::Given`], with every floor in question with
/// [`FloorMode::Unknown`]. Positions are scored on the walk's floor (an estimate on another
/// floor at the same longitude and latitude), the floor beside them. Method `pf` only.
pub fn eval_venue(
    venue_dir: &Path,
    floor_mode: FloorMode,
    opts: &FloorEvalOptions,
    pb: &indicatif::ProgressBar,
) -> Result<Vec<(FloorEval, FloorPlan)>> {
    use lodestone_core::phone::venue::VenueMaps;
    if opts.method != Method::Pf {
        bail!("--venue localizes with the particle filter: it needs --method pf");
    }
    crate::input::input_dir(venue_dir)?;
    let dirs = ilc::list_floors(venue_dir)?;
    if dirs.is_empty() {
        return Err(file_error(venue_dir, "holds no floor directory (a folder with floor_info.json)"));
    }
    let mut prepared: Vec<(i32, PreparedFloor)> = Vec::new();
    let mut floors = Vec::new();
    for (i, d) in dirs.iter().enumerate() {
        let p = prepare_floor(opts, d, pb)?;
        let info = p.floor.venue_info(i as i32);
        if let Some((_, other)) = prepared.iter().find(|(o, _)| *o == info.ordinal) {
            bail!(
                "{} and {} are both floor {}",
                other.floor.plan.floor_id,
                p.floor.plan.floor_id,
                info.ordinal
            );
        }
        let maps = p.maps.clone().ok_or_else(|| anyhow::anyhow!("no maps for the particle filter"))?;
        let ordinal = info.ordinal;
        floors.push((info, maps, p.model.unwrap_or(StepModel::DEFAULT)));
        prepared.push((ordinal, p));
    }
    let id = venue_dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let venue = Arc::new(VenueMaps::new(id, 0, floors, Vec::new()));
    let mut out = Vec::new();
    for (ordinal, p) in prepared {
        let Some(index) = venue.floor_index(ordinal) else { bail!("floor {ordinal} is not in the venue") };
        let model = p.model.unwrap_or(StepModel::DEFAULT);
        let engine = Engine::Venue { venue: &venue, floor: index, known: floor_mode == FloorMode::Given };
        out.push(floor_report(p, opts, pb, |t| evaluate_trace(t, opts, &model, engine))?);
    }
    Ok(out)
}

/// What localizes a test walk.
#[derive(Clone, Copy)]
enum Engine<'a> {
    /// One floor's maps (`None` for the methods without maps).
    Floor(Option<&'a Arc<PhoneMaps>>),
    /// A venue, the walk on floor `floor` (index), given to the localizer when `known`.
    Venue { venue: &'a Arc<lodestone_core::phone::venue::VenueMaps>, floor: usize, known: bool },
}

/// The figures of a set of test walks, over all their scored waypoints.
struct WalkFigures {
    summary: Summary,
    time_to_fix_s: Option<f64>,
    walks_fixed: f64,
    mean_after_fix_m: Option<f64>,
    p90_after_fix_m: Option<f64>,
    floors: Option<FloorFigures>,
    cpu_s: f64,
    os_heading_diff_median_deg: Option<f64>,
}

impl WalkFigures {
    fn of(walks: &[TraceEval]) -> WalkFigures {
        let errors: Vec<f64> = walks.iter().flat_map(|t| t.errors_m.iter().copied()).collect();
        let ttf: Vec<Option<f64>> = walks.iter().map(|t| t.time_to_fix_s).collect();
        let after: Vec<f64> = walks.iter().flat_map(|t| t.errors_after_fix_m.iter().copied()).collect();
        let mut heading: Vec<f64> =
            walks.iter().flat_map(|t| t.os_heading_diff_rad.iter().map(|x| x.abs().to_degrees())).collect();
        heading.sort_by(f64::total_cmp);
        let after = Summary::of(&after);
        WalkFigures {
            summary: Summary::of(&errors),
            time_to_fix_s: median_time_to_fix(&ttf),
            walks_fixed: if walks.is_empty() {
                0.0
            } else {
                ttf.iter().filter(|t| t.is_some()).count() as f64 / walks.len() as f64
            },
            mean_after_fix_m: after.mean_m,
            p90_after_fix_m: after.p90_m,
            floors: FloorFigures::of(walks),
            cpu_s: walks.iter().map(|t| t.cpu_s).sum(),
            os_heading_diff_median_deg: lodestone_core::eval::percentile_sorted(&heading, 50.0),
        }
    }
}

/// `eval-floor` over several floors: the pooled figures (every scored waypoint of every floor)
/// and each floor's own result.
#[derive(Debug, Clone, Serialize)]
pub struct MultiFloorEval {
    #[serde(flatten)]
    pub pooled: FloorEval,
    pub per_floor: Vec<FloorEval>,
}

/// Pools single-floor results: the walks of every floor, their figures recomputed over all
/// scored waypoints; `floor` joins the floors' ids with `+`.
pub fn pool_floors(per_floor: Vec<FloorEval>) -> Result<MultiFloorEval> {
    let Some(first) = per_floor.first() else { bail!("no floors to pool") };
    let per_trace: Vec<TraceEval> = per_floor.iter().flat_map(|f| f.per_trace.iter().cloned()).collect();
    let f = WalkFigures::of(&per_trace);
    let pooled = FloorEval {
        floor: per_floor.iter().map(|f| f.floor.as_str()).collect::<Vec<_>>().join("+"),
        method: first.method,
        start: first.start,
        wifi: first.wifi,
        seed: first.seed,
        test_every: first.test_every,
        traces: per_trace.len(),
        surveys: per_floor.iter().map(|f| f.surveys).sum(),
        summary: f.summary,
        time_to_fix_s: f.time_to_fix_s,
        walks_fixed: f.walks_fixed,
        mean_after_fix_m: f.mean_after_fix_m,
        p90_after_fix_m: f.p90_after_fix_m,
        floors: f.floors,
        cpu_s: f.cpu_s,
        calibration: None,
        os_heading_diff_median_deg: f.os_heading_diff_median_deg,
        skipped_traces: per_floor.iter().flat_map(|f| f.skipped_traces.iter().cloned()).collect(),
        per_trace,
    };
    Ok(MultiFloorEval { pooled, per_floor })
}

fn evaluate_trace(
    path: &Path,
    opts: &FloorEvalOptions,
    model: &StepModel,
    engine: Engine<'_>,
) -> Result<TraceEval> {
    let trace = ilc::read_trace(path)?;
    let waypoints = trace.waypoints();
    let Some(first) = waypoints.first() else { bail!("trace has no waypoints") };
    let t0: TimeNs = trace.events.first().map_or(first.t_ns, SensorEvent::t_ns);
    let cpu = cpu_time::ThreadTime::now();
    let mut clouds = Vec::new();
    let (estimates, os_heading_diff_rad) = match opts.method {
        Method::Pdr => {
            let t = dead_reckoning(&trace.events, first, model);
            (t.estimates, t.os_heading_diff_rad)
        }
        Method::Baseline => (BaselinePdr::replay(&trace.events, first), Vec::new()),
        Method::Pf => {
            let start = (opts.start == Start::Waypoint).then_some(first);
            let times: Vec<TimeNs> = waypoints.iter().map(|w| w.t_ns).collect();
            let cfg = PhoneConfig { particles: opts.config.particles.max(1), ..opts.config };
            let r = match engine {
                Engine::Floor(Some(maps)) => replay(&trace.events, start, maps, model, cfg, &times),
                Engine::Floor(None) => bail!("no maps for the particle filter"),
                Engine::Venue { venue, floor, known } => lodestone_core::phone::replay::replay_venue(
                    &trace.events,
                    start,
                    floor,
                    known,
                    venue,
                    cfg,
                    &times,
                ),
            };
            clouds = r.clouds;
            (r.estimates, Vec::new())
        }
    };
    let cpu_s = cpu.elapsed().as_secs_f64();
    let mut estimates = estimates;
    let mut floor = None;
    if let Engine::Venue { venue, floor: index, .. } = engine {
        // An estimate on another floor is scored where it is on the walk's floor.
        for e in &mut estimates {
            if let Some(from) = e.floor.and_then(|o| venue.floor_index(o))
                && let Some(q) = venue.transfer(from, index, Vec2::new(e.x_m, e.y_m))
            {
                (e.x_m, e.y_m) = (q.x, q.y);
            }
        }
        let ordinal = venue.floors[index].info.ordinal;
        let hits = lodestone_core::eval::floor_at_waypoints(&waypoints[1..], &estimates, ordinal);
        floor = Some(TraceFloor {
            scored: hits.len(),
            right: hits.iter().filter(|h| **h).count(),
            time_to_floor_s: seconds_since(lodestone_core::eval::floor_settled(&estimates, ordinal), t0),
        });
    }
    let (points, unscored) = score_at_waypoints(&waypoints[1..], &estimates);
    let fix = first_fix(&estimates);
    let errors_m: Vec<f64> = points.iter().map(|p| p.error_m).collect();
    Ok(TraceEval {
        trace: trace.id.clone(),
        summary: Summary::of(&errors_m),
        unscored,
        time_to_fix_s: seconds_since(fix, t0),
        errors_after_fix_m: after_fix(&points, fix).iter().map(|q| q.error_m).collect(),
        floor,
        cpu_s,
        errors_m,
        os_heading_diff_rad,
        t0_ns: t0,
        estimates,
        waypoints,
        clouds,
    })
}

fn fmt_m(v: Option<f64>) -> String {
    v.map_or("-".into(), |v| format!("{v:.2}"))
}

/// Human summary of `eval-floor`.
pub fn print_floor_eval(r: &FloorEval) {
    println!(
        "floor {}  method {:?}  start {:?}  wifi {:?}  test walks {} (every {}th), surveys {}",
        r.floor, r.method, r.start, r.wifi, r.traces, r.test_every, r.surveys
    );
    println!("{:<28} {:>5} {:>7} {:>7} {:>7} {:>7}", "trace", "wps", "mean", "median", "p90", "max");
    for t in &r.per_trace {
        println!(
            "{:<28} {:>5} {:>7} {:>7} {:>7} {:>7}",
            t.trace,
            t.summary.waypoints,
            fmt_m(t.summary.mean_m),
            fmt_m(t.summary.median_m),
            fmt_m(t.summary.p90_m),
            fmt_m(t.summary.max_m)
        );
    }
    println!(
        "{:<28} {:>5} {:>7} {:>7} {:>7} {:>7}   (metres; p75 {}; cpu {:.3} s)",
        "ALL",
        r.summary.waypoints,
        fmt_m(r.summary.mean_m),
        fmt_m(r.summary.median_m),
        fmt_m(r.summary.p90_m),
        fmt_m(r.summary.max_m),
        fmt_m(r.summary.p75_m),
        r.cpu_s
    );
    if r.start == Start::Unknown {
        print_fix(r);
    }
    for s in &r.skipped_traces {
        println!("skipped {}: {}", s.trace, s.error);
    }
}

/// Human summary of `eval-floor` over several floors: one line per floor, then the pool.
pub fn print_multi_floor_eval(m: &MultiFloorEval) {
    let r = &m.pooled;
    println!(
        "{} floors  method {:?}  start {:?}  wifi {:?}  test walks {} (every {}th), surveys {}",
        m.per_floor.len(),
        r.method,
        r.start,
        r.wifi,
        r.traces,
        r.test_every,
        r.surveys
    );
    println!("{:<28} {:>5} {:>7} {:>7} {:>7} {:>7}", "floor", "wps", "mean", "median", "p90", "max");
    for f in m.per_floor.iter().chain([r]) {
        let name = if std::ptr::eq(f, r) { "pooled" } else { f.floor.as_str() };
        println!(
            "{:<28} {:>5} {:>7} {:>7} {:>7} {:>7}",
            name,
            f.summary.waypoints,
            fmt_m(f.summary.mean_m),
            fmt_m(f.summary.median_m),
            fmt_m(f.summary.p90_m),
            fmt_m(f.summary.max_m)
        );
    }
    if r.start == Start::Unknown {
        print_fix(r);
    }
    for f in m.per_floor.iter().chain([r]).filter(|f| f.floors.is_some()) {
        let name = if std::ptr::eq(f, r) { "pooled" } else { f.floor.as_str() };
        print_floors(name, f);
    }
    for s in &r.skipped_traces {
        println!("skipped {}: {}", s.trace, s.error);
    }
}

/// The floor figures' line of a human summary.
fn print_floors(name: &str, r: &FloorEval) {
    if let Some(f) = r.floors {
        println!(
            "floor found {name}: {:.1} % of scored waypoints on the right floor; settled right on {:.0} % of walks, median {} s after the start",
            100.0 * f.floor_accuracy,
            100.0 * f.walks_floor_settled,
            f.time_to_floor_s.map_or("-".into(), |t| format!("{t:.1}"))
        );
    }
}

/// The declared fix's line of a human summary.
fn print_fix(r: &FloorEval) {
    println!(
        "declared fix: {:.0} % of {} walks, median {} s after the start; from the fix on mean {} m, p90 {} m",
        100.0 * r.walks_fixed,
        r.traces,
        r.time_to_fix_s.map_or("-".into(), |t| format!("{t:.1}")),
        fmt_m(r.mean_after_fix_m),
        fmt_m(r.p90_after_fix_m)
    );
}

/// Human summary of `eval`.
pub fn print_log_eval(r: &LogEval) {
    let s = &r.summary;
    println!(
        "{} waypoints scored ({} before the first estimate): mean {} m, median {} m, p90 {} m, max {} m",
        s.waypoints,
        r.unscored,
        fmt_m(s.mean_m),
        fmt_m(s.median_m),
        fmt_m(s.p90_m),
        fmt_m(s.max_m)
    );
    if let Some(d) = &r.dense {
        println!(
            "dense truth ({} poses): mean {} m, median {} m, p90 {} m",
            d.waypoints,
            fmt_m(d.mean_m),
            fmt_m(d.median_m),
            fmt_m(d.p90_m)
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_takes_every_kth_from_index_zero() {
        let paths: Vec<PathBuf> = (0..11).map(|i| PathBuf::from(format!("{i:02}"))).collect();
        let (t, s) = split_traces(&paths, 5);
        assert_eq!(t, vec![&paths[0], &paths[5], &paths[10]]);
        assert_eq!(s.len(), 8);
    }

    #[test]
    fn median_time_to_fix_is_over_the_walks_that_fix() {
        assert_eq!(median_time_to_fix(&[Some(1.0), Some(3.0), None]), Some(2.0));
        assert_eq!(median_time_to_fix(&[Some(1.0), None, None]), Some(1.0));
        assert_eq!(median_time_to_fix(&[None]), None);
        assert_eq!(median_time_to_fix(&[]), None);
    }
}
