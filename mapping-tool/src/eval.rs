//! `lodestone eval` and `lodestone eval-floor` (DESIGN.md, "Evaluation protocol").

use anyhow::{Context, Result, bail};
use lodestone_core::eval::{ErrorStats, ScoredPoint, after_fix, score_at_waypoints, time_to_fix_s};
use lodestone_core::event::{PositionEstimate, SensorEvent, TimeNs, TruthPose, Waypoint, WifiScan};
use lodestone_core::gait::calibration::{Calibration, DisplacementPair, fit_similarity};
use lodestone_core::gait::{GaitConfig, GaitOdometry, StepEvent};
use lodestone_core::geometry::{FloorPlan, Vec2};
use lodestone_core::ilc;
use lodestone_core::log::read_log;
use lodestone_core::orientation::OrientationConfig;
use lodestone_core::pdr::{BaselinePdr, BaselinePdrConfig};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Error threshold that defines a fix (m).
pub const FIX_THRESHOLD_M: f64 = 3.0;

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

/// Which Wi-Fi scans the localizer may use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Wifi {
    /// Every scan.
    All,
    /// At most 4 scans per 2 minutes (Android 9+ foreground limit).
    Throttled,
    /// No Wi-Fi.
    Off,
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
    pub time_to_fix_s: Option<f64>,
    /// Against the dense truth (`/truth/pose`), when the log has it (simulated logs).
    pub dense: Option<Summary>,
    pub points: Vec<ScoredPoint>,
}

/// The `/truth/waypoint` events of a log, in log order.
pub fn waypoints_of(events: &[SensorEvent]) -> Vec<Waypoint> {
    events.iter().filter_map(|e| if let SensorEvent::Waypoint(w) = e { Some(*w) } else { None }).collect()
}

/// The `/truth/pose` events of a log, in log order.
pub fn truth_poses_of(events: &[SensorEvent]) -> Vec<TruthPose> {
    events.iter().filter_map(|e| if let SensorEvent::TruthPose(p) = e { Some(*p) } else { None }).collect()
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
    let truth = read_log(log).with_context(|| format!("reading {}", log.display()))?;
    let est = read_log(estimates).with_context(|| format!("reading {}", estimates.display()))?;
    let ests = estimates_of(&est.events);
    if ests.is_empty() {
        bail!("{} holds no /estimate/pose messages", estimates.display());
    }
    let wps = waypoints_of(&truth.events);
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
        time_to_fix_s: time_to_fix_s(&points, FIX_THRESHOLD_M, t0),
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
    pub wifi: Wifi,
    pub seed: u64,
    pub threads: usize,
    /// Particles of `--method pf`.
    pub particles: usize,
}

/// One test walk's result.
#[derive(Debug, Clone, Serialize)]
pub struct TraceEval {
    pub trace: String,
    #[serde(flatten)]
    pub summary: Summary,
    pub unscored: usize,
    pub time_to_fix_s: Option<f64>,
    /// The errors at the waypoints from the fix on (all below 3 m by the fix's definition;
    /// empty when the walk never fixes).
    pub errors_after_fix_m: Vec<f64>,
    pub cpu_s: f64,
    pub errors_m: Vec<f64>,
    #[serde(skip)]
    pub os_heading_diff_rad: Vec<f64>,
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

/// The JSON fields of `eval-floor` that DESIGN.md's contract requires.
pub const FLOOR_EVAL_CONTRACT_FIELDS: [&str; 14] = [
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
    "cpu_s",
    "per_trace",
];

/// Result of `eval-floor`; the field names are the contract of DESIGN.md.
#[derive(Debug, Clone, Serialize)]
pub struct FloorEval {
    pub floor: String,
    pub method: Method,
    pub start: Start,
    pub wifi: Wifi,
    pub seed: u64,
    pub test_every: usize,
    /// Test walks evaluated.
    pub traces: usize,
    /// Survey walks available for building maps.
    pub surveys: usize,
    /// Scored waypoints over all test walks and their error statistics.
    #[serde(flatten)]
    pub summary: Summary,
    /// Median over test walks of the time (s since the walk's first sample) after which the
    /// error stays below 3 m; `null` when fewer than half the walks reach a fix.
    pub time_to_fix_s: Option<f64>,
    pub fix_failures: usize,
    /// Mean error at the waypoints from each walk's fix on, over the walks that fix (every
    /// such error is below 3 m by the fix's definition: read it with `fix_failures`).
    pub mean_after_fix_m: Option<f64>,
    /// CPU seconds spent localizing (import and map building excluded).
    pub cpu_s: f64,
    /// Calibration fitted on the survey walks (method pdr).
    pub calibration: Option<CalibrationReport>,
    /// Median |our walking heading − OS rotation vector heading| over all steps (method pdr).
    pub os_heading_diff_median_deg: Option<f64>,
    pub skipped_traces: Vec<SkippedTrace>,
    pub per_trace: Vec<TraceEval>,
}

/// The survey calibration as reported.
#[derive(Debug, Clone, Serialize)]
pub struct CalibrationReport {
    /// Step-length model chosen on the surveys (0 constant stride … 1 walk ratio).
    pub cadence_weight: f64,
    pub stride_scale: f64,
    pub heading_offset_deg: f64,
    pub pairs: usize,
    pub rms_residual_m: f64,
}

/// Dead reckoning with the gait odometry from `start`, corrected by `cal`. Returns the
/// estimates (one at the start, then one per step) and the steps themselves (uncorrected).
pub fn run_odometry(events: &[SensorEvent], start: &Waypoint, model: &StepModel) -> OdometryTrack {
    let cal = &model.calibration;
    let gait = GaitConfig { cadence_weight: model.cadence_weight, ..GaitConfig::default() };
    let mut odo = GaitOdometry::new(gait, OrientationConfig::default());
    let mut pos = Vec2::new(start.x_m, start.y_m);
    let mut track = OdometryTrack {
        estimates: vec![PositionEstimate {
            t_ns: start.t_ns,
            x_m: pos.x,
            y_m: pos.y,
            floor: None,
            heading_world_rad: None,
            accuracy_m: 1.0,
            confidence: 0.0,
        }],
        steps: Vec::new(),
        os_heading_diff_rad: Vec::new(),
    };
    let mut os_heading = None;
    let mut travelled = 0.0;
    for ev in events {
        if let SensorEvent::RotationVector(r) = ev {
            os_heading = lodestone_core::pdr::device_y_heading(r.quaternion_wxyz());
        }
        let Some(step) = odo.push(ev) else { continue };
        if step.t_ns <= start.t_ns {
            continue;
        }
        if let Some(h) = os_heading {
            track.os_heading_diff_rad.push(lodestone_core::math::wrap_angle(step.heading_world_rad - h));
        }
        track.steps.push(step);
        let d = cal.apply(Vec2::new(
            step.length_m * lodestone_core::math::cos(step.heading_world_rad),
            step.length_m * lodestone_core::math::sin(step.heading_world_rad),
        ));
        pos = pos + d;
        travelled += step.length_m * cal.scale;
        track.estimates.push(PositionEstimate {
            t_ns: step.t_ns,
            x_m: pos.x,
            y_m: pos.y,
            floor: None,
            heading_world_rad: Some(lodestone_core::math::wrap_angle(
                step.heading_world_rad + cal.heading_offset_rad,
            )),
            // Dead reckoning drifts: a few percent of the distance walked.
            accuracy_m: 1.0 + 0.05 * travelled,
            confidence: step.confidence,
        });
    }
    track
}

/// Calls `f` with each Wi-Fi scan of each walk (in log order), the walk's taps, and the time
/// of the walk's scan before it (5 s earlier for the first): readings seen after it are the
/// scan's fresh ones. For diagnostics (`examples/diag_wifi`, `diag_shadow`).
pub fn each_wifi_scan(walks: &[Vec<SensorEvent>], mut f: impl FnMut(&[Waypoint], &WifiScan, TimeNs)) {
    for ev in walks {
        let wps = waypoints_of(ev);
        let mut prev = None;
        for e in ev {
            let SensorEvent::Wifi(sc) = e else { continue };
            let since = prev.unwrap_or(sc.t_ns.saturating_sub(5_000_000_000));
            prev = Some(sc.t_ns);
            f(&wps, sc, since);
        }
    }
}

/// Per leg of at least `min_leg_m` between consecutive taps of a walk: the direction of the
/// odometry's displacement over the leg minus the taps' direction (rad, wrapped) and the
/// odometry's displacement (m). Odometry from the first tap with `model`; legs before the first
/// estimate are left out. A diagnostic of the walk's heading error, never an evaluation.
pub fn leg_heading_errors(events: &[SensorEvent], model: &StepModel, min_leg_m: f64) -> Vec<(f64, f64)> {
    let wps = waypoints_of(events);
    let Some(first) = wps.first() else { return Vec::new() };
    let od = run_odometry(events, first, model).estimates;
    let at = |t: TimeNs| {
        let k = od.partition_point(|e| e.t_ns <= t);
        (k > 0).then(|| (od[k - 1].x_m, od[k - 1].y_m))
    };
    let mut out = Vec::new();
    for w in wps.windows(2) {
        let (dx, dy) = (w[1].x_m - w[0].x_m, w[1].y_m - w[0].y_m);
        if dx.hypot(dy) < min_leg_m {
            continue;
        }
        let (Some(a), Some(b)) = (at(w[0].t_ns), at(w[1].t_ns)) else { continue };
        let (ox, oy) = (b.0 - a.0, b.1 - a.1);
        out.push((lodestone_core::math::wrap_angle(oy.atan2(ox) - dy.atan2(dx)), ox.hypot(oy)));
    }
    out
}

/// What [`run_odometry`] produced.
#[derive(Debug, Clone, Default)]
pub struct OdometryTrack {
    pub estimates: Vec<PositionEstimate>,
    pub steps: Vec<StepEvent>,
    /// Per step: our walking heading minus the OS rotation vector's device-y heading.
    pub os_heading_diff_rad: Vec<f64>,
}

/// The step-length model and the calibration fitted for it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepModel {
    pub cadence_weight: f64,
    pub calibration: Calibration,
}

impl StepModel {
    /// The uncalibrated walk-ratio model.
    pub const DEFAULT: StepModel = StepModel { cadence_weight: 1.0, calibration: Calibration::IDENTITY };
}

/// Step-length models tried by [`calibrate`] (cadence weights α).
pub const CADENCE_WEIGHTS: [f64; 3] = [0.0, 0.5, 1.0];

/// Fits the step model on survey walks: for each cadence weight, the similarity (stride scale,
/// heading offset) from tap-to-tap displacements; keeps the weight with the smallest robust
/// residual. Only the surveys are used.
pub fn calibrate<'a>(surveys: impl Iterator<Item = &'a [SensorEvent]>) -> StepModel {
    let per_survey: Vec<Vec<Vec<DisplacementPair>>> = surveys.map(survey_pairs).collect();
    select_step_model(&per_survey).unwrap_or(StepModel::DEFAULT)
}

/// One survey's displacement pairs for each of [`CADENCE_WEIGHTS`].
pub fn survey_pairs(events: &[SensorEvent]) -> Vec<Vec<DisplacementPair>> {
    CADENCE_WEIGHTS
        .iter()
        .map(|&a| {
            displacement_pairs(events, &StepModel { cadence_weight: a, calibration: Calibration::IDENTITY })
        })
        .collect()
}

/// The step model with the smallest robust residual over all surveys' pairs (indexed
/// `[survey][cadence weight]`); `None` when no weight has any usable pair.
pub fn select_step_model(per_survey: &[Vec<Vec<DisplacementPair>>]) -> Option<StepModel> {
    CADENCE_WEIGHTS
        .iter()
        .enumerate()
        .filter_map(|(i, &a)| {
            let pairs: Vec<DisplacementPair> =
                per_survey.iter().flat_map(|s| s.get(i).into_iter().flatten().copied()).collect();
            fit_similarity(&pairs, 3.0).map(|calibration| StepModel { cadence_weight: a, calibration })
        })
        .min_by(|x, y| x.calibration.rms_residual_m.total_cmp(&y.calibration.rms_residual_m))
}

/// Odometry-versus-truth displacement pairs between consecutive waypoints of one walk.
pub fn displacement_pairs(events: &[SensorEvent], model: &StepModel) -> Vec<DisplacementPair> {
    let wps = waypoints_of(events);
    let Some(first) = wps.first() else { return Vec::new() };
    let uncalibrated = StepModel { cadence_weight: model.cadence_weight, calibration: Calibration::IDENTITY };
    let track = run_odometry(events, first, &uncalibrated);
    wps.windows(2)
        .map(|w| {
            let odometry = track.steps.iter().filter(|s| s.t_ns > w[0].t_ns && s.t_ns <= w[1].t_ns).fold(
                Vec2::default(),
                |acc, s| {
                    acc + Vec2::new(
                        s.length_m * lodestone_core::math::cos(s.heading_world_rad),
                        s.length_m * lodestone_core::math::sin(s.heading_world_rad),
                    )
                },
            );
            DisplacementPair { odometry, truth: Vec2::new(w[1].x_m - w[0].x_m, w[1].y_m - w[0].y_m) }
        })
        .collect()
}

/// Dead reckoning from the first waypoint: the placeholder baseline.
pub fn run_pdr(events: &[SensorEvent], start: &Waypoint) -> Vec<PositionEstimate> {
    let mut pdr = BaselinePdr::new(Vec2::new(start.x_m, start.y_m), BaselinePdrConfig::default());
    let mut out = vec![pdr.estimate(start.t_ns)];
    for ev in events {
        // Before the start only the heading may be learned.
        if ev.t_ns() < start.t_ns && !matches!(ev, SensorEvent::RotationVector(_)) {
            continue;
        }
        if let Some(e) = pdr.push(ev) {
            out.push(e);
        }
    }
    out
}

fn median_time_to_fix(times: &[Option<f64>]) -> Option<f64> {
    // Walks that never fix count as +inf: the median exists only if at least half fixed.
    let mut v: Vec<f64> = times.iter().map(|t| t.unwrap_or(f64::INFINITY)).collect();
    v.sort_by(f64::total_cmp);
    let m = lodestone_core::eval::percentile_sorted(&v, 50.0)?;
    m.is_finite().then_some(m)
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
        crate::import::par_map(ps, threads, |p| ilc::read_trace(p).map(|t| t.events).unwrap_or_default())
    };
    Ok((floor, load(&tests), load(&surveys)))
}

/// The protocol's split: sorted traces, every `k`-th (from index 0) a test walk, the rest
/// surveys.
pub fn split_traces(sorted: &[PathBuf], k: usize) -> (Vec<&PathBuf>, Vec<&PathBuf>) {
    let (tests, surveys): (Vec<_>, Vec<_>) = sorted.iter().enumerate().partition(|(i, _)| i % k == 0);
    (tests.into_iter().map(|(_, p)| p).collect(), surveys.into_iter().map(|(_, p)| p).collect())
}

/// Runs the evaluation protocol on one floor directory of the public dataset.
pub fn eval_floor(opts: &FloorEvalOptions) -> Result<(FloorEval, FloorPlan)> {
    if opts.test_every == 0 {
        bail!("--test-every must be at least 1");
    }
    if opts.start == Start::Unknown && opts.method != Method::Pf {
        bail!(
            "--method {:?} is dead reckoning from the first waypoint: it needs --start waypoint",
            opts.method
        );
    }
    let floor = crate::import::read_ilc_floor(&opts.floor_dir)?;
    let paths = ilc::list_traces(&opts.floor_dir)?;
    if paths.is_empty() {
        bail!("{} has no traces in path_data_files/", opts.floor_dir.display());
    }
    let (tests, surveys) = split_traces(&paths, opts.test_every);
    let mut maps = None;
    let model = match opts.method {
        Method::Pf => {
            // Maps and step model from the surveys only.
            let pb = crate::progress::bar(surveys.len() as u64, "reading");
            let events: Vec<Vec<SensorEvent>> = crate::import::par_map(&surveys, opts.threads, |p| {
                let e = ilc::read_trace(p).map(|t| t.events).unwrap_or_default();
                pb.inc(1);
                e
            });
            pb.finish_and_clear();
            let per_survey: Vec<Vec<Vec<DisplacementPair>>> =
                crate::import::par_map(&events, opts.threads, |e| survey_pairs(e));
            let refs: Vec<&[SensorEvent]> = events.iter().map(|e| e.as_slice()).collect();
            let build = crate::map::MapBuildOptions { threads: opts.threads, ..Default::default() };
            maps = Some(std::sync::Arc::new(crate::map::phone_maps(&refs, &floor.plan, &build)?.0));
            Some(select_step_model(&per_survey).unwrap_or(StepModel::DEFAULT))
        }
        Method::Pdr => {
            let pb = crate::progress::bar(surveys.len() as u64, "calibrating");
            // Pairs per survey and per cadence weight, computed in parallel.
            let per_survey: Vec<Vec<Vec<DisplacementPair>>> =
                crate::import::par_map(&surveys, opts.threads, |p| {
                    // An unreadable survey contributes nothing (test walks report their errors).
                    let pairs = ilc::read_trace(p).map(|t| survey_pairs(&t.events)).unwrap_or_default();
                    pb.inc(1);
                    pairs
                });
            pb.finish_and_clear();
            let best = select_step_model(&per_survey);
            // Without surveys there is nothing to learn from: no correction.
            Some(best.unwrap_or(StepModel::DEFAULT))
        }
        Method::Baseline => None,
    };
    let step_model = model.unwrap_or(StepModel::DEFAULT);
    let pb = crate::progress::bar(tests.len() as u64, "localizing");
    let results = crate::import::par_map(&tests, opts.threads, |p| {
        let r = evaluate_trace(p, opts, &step_model, maps.as_ref());
        pb.inc(1);
        r
    });
    pb.finish_and_clear();
    let mut per_trace = Vec::new();
    let mut skipped = Vec::new();
    for (r, p) in results.into_iter().zip(&tests) {
        match r {
            Ok(t) => per_trace.push(t),
            Err(e) => skipped.push(SkippedTrace { trace: ilc::trace_id(p), error: format!("{e:#}") }),
        }
    }
    let errors: Vec<f64> = per_trace.iter().flat_map(|t| t.errors_m.iter().copied()).collect();
    let s = Summary::of(&errors);
    let ttf: Vec<Option<f64>> = per_trace.iter().map(|t| t.time_to_fix_s).collect();
    let report = FloorEval {
        floor: floor.plan.floor_id.clone(),
        method: opts.method,
        start: opts.start,
        wifi: opts.wifi,
        seed: opts.seed,
        test_every: opts.test_every,
        traces: per_trace.len(),
        surveys: surveys.len(),
        summary: s,
        time_to_fix_s: median_time_to_fix(&ttf),
        fix_failures: ttf.iter().filter(|t| t.is_none()).count(),
        mean_after_fix_m: {
            let after: Vec<f64> =
                per_trace.iter().flat_map(|t| t.errors_after_fix_m.iter().copied()).collect();
            Summary::of(&after).mean_m
        },
        cpu_s: per_trace.iter().map(|t| t.cpu_s).sum(),
        calibration: model.map(|m| CalibrationReport {
            cadence_weight: m.cadence_weight,
            stride_scale: m.calibration.scale,
            heading_offset_deg: m.calibration.heading_offset_rad.to_degrees(),
            pairs: m.calibration.pairs,
            rms_residual_m: m.calibration.rms_residual_m,
        }),
        os_heading_diff_median_deg: {
            let mut d: Vec<f64> = per_trace
                .iter()
                .flat_map(|t| t.os_heading_diff_rad.iter().map(|x| x.abs().to_degrees()))
                .collect();
            d.sort_by(f64::total_cmp);
            lodestone_core::eval::percentile_sorted(&d, 50.0)
        },
        skipped_traces: skipped,
        per_trace,
    };
    Ok((report, floor.plan))
}

/// The particle filter over one walk: started at `start` (tracking) or globally.
pub fn run_pf(
    events: &[SensorEvent],
    start: Option<&Waypoint>,
    maps: &std::sync::Arc<lodestone_core::phone::PhoneMaps>,
    model: &StepModel,
    cfg: lodestone_core::phone::PhoneConfig,
) -> (Vec<PositionEstimate>, lodestone_core::phone::PhoneStats) {
    let (e, s, _) = run_pf_with_clouds(events, start, maps, model, cfg, &[]);
    (e, s)
}

/// [`run_pf`], also keeping (up to 300 of) the particle positions at each of `snapshot_ns`.
pub fn run_pf_with_clouds(
    events: &[SensorEvent],
    start: Option<&Waypoint>,
    maps: &std::sync::Arc<lodestone_core::phone::PhoneMaps>,
    model: &StepModel,
    cfg: lodestone_core::phone::PhoneConfig,
    snapshot_ns: &[TimeNs],
) -> (Vec<PositionEstimate>, lodestone_core::phone::PhoneStats, Vec<Vec<Vec2>>) {
    use lodestone_core::phone::PhoneLocalizer;
    let mut clouds = Vec::new();
    let mut next_snap = 0;
    let gait = GaitConfig { cadence_weight: model.cadence_weight, ..GaitConfig::default() };
    let cfg = lodestone_core::phone::PhoneConfig { global: start.is_none(), ..cfg };
    let mut loc = PhoneLocalizer::new(std::sync::Arc::clone(maps), cfg, gait, model.calibration);
    let mut out = Vec::new();
    let mut started = start.is_none();
    // The order the SDK's time-ordering stage releases samples in (time, then stream), so
    // that a replay through the SDK gives these estimates bit for bit.
    // A log in time order (as the importers and the simulator write them) needs only its runs
    // of equal times put in stream order (a sort of the whole log took 5 % of the replay's
    // time).
    let mut ordered: Vec<usize> = (0..events.len()).collect();
    if events.is_sorted_by_key(SensorEvent::t_ns) {
        for run in ordered.chunk_by_mut(|&a, &b| events[a].t_ns() == events[b].t_ns()) {
            run.sort_by_key(|&i| lodestone_core::phone::ordered::sort_key(&events[i]));
        }
    } else {
        ordered.sort_by_key(|&i| lodestone_core::phone::ordered::sort_key(&events[i]));
    }
    for ev in ordered.into_iter().map(|i| &events[i]) {
        while next_snap < snapshot_ns.len() && ev.t_ns() > snapshot_ns[next_snap] {
            let ps = loc.particles();
            let stride = (ps.len() / 300).max(1);
            clouds.push(ps.iter().step_by(stride).map(|q| q.p).collect());
            next_snap += 1;
        }
        if !started
            && let Some(s) = start
            && ev.t_ns() > s.t_ns
        {
            loc.set_position(s.t_ns, Vec2::new(s.x_m, s.y_m), cfg.start_sigma_m);
            started = true;
            out.extend(loc.estimate());
        }
        if let Some(e) = loc.push(ev)
            && started
        {
            out.push(e);
        }
    }
    if !started && let Some(s) = start {
        loc.set_position(s.t_ns, Vec2::new(s.x_m, s.y_m), cfg.start_sigma_m);
        out.extend(loc.estimate());
    }
    (out, loc.stats(), clouds)
}

/// The localizer's settings for `eval-floor`'s options.
pub fn pf_config(opts: &FloorEvalOptions) -> lodestone_core::phone::PhoneConfig {
    use lodestone_core::phone::{PhoneConfig, WifiUse};
    PhoneConfig {
        particles: opts.particles.max(1),
        seed: opts.seed,
        wifi: match opts.wifi {
            Wifi::All => WifiUse::All,
            Wifi::Throttled => WifiUse::Throttled,
            Wifi::Off => WifiUse::Off,
        },
        ..PhoneConfig::default()
    }
}

fn evaluate_trace(
    path: &Path,
    opts: &FloorEvalOptions,
    model: &StepModel,
    maps: Option<&std::sync::Arc<lodestone_core::phone::PhoneMaps>>,
) -> Result<TraceEval> {
    let trace = ilc::read_trace(path)?;
    let waypoints = trace.waypoints();
    let Some(first) = waypoints.first() else { bail!("trace has no waypoints") };
    let t0: TimeNs = trace.events.first().map_or(first.t_ns, SensorEvent::t_ns);
    let cpu = cpu_time::ThreadTime::now();
    let mut clouds = Vec::new();
    let (estimates, os_heading_diff_rad) = match opts.method {
        Method::Pdr => {
            let t = run_odometry(&trace.events, first, model);
            (t.estimates, t.os_heading_diff_rad)
        }
        Method::Baseline => (run_pdr(&trace.events, first), Vec::new()),
        Method::Pf => {
            let Some(maps) = maps else { bail!("no maps for the particle filter") };
            let start = (opts.start == Start::Waypoint).then_some(first);
            let times: Vec<TimeNs> = waypoints.iter().map(|w| w.t_ns).collect();
            let (est, _, c) = run_pf_with_clouds(&trace.events, start, maps, model, pf_config(opts), &times);
            clouds = c;
            (est, Vec::new())
        }
    };
    let cpu_s = cpu.elapsed().as_secs_f64();
    let (points, unscored) = score_at_waypoints(&waypoints[1..], &estimates);
    let errors_m: Vec<f64> = points.iter().map(|p| p.error_m).collect();
    Ok(TraceEval {
        trace: trace.id.clone(),
        summary: Summary::of(&errors_m),
        unscored,
        time_to_fix_s: time_to_fix_s(&points, FIX_THRESHOLD_M, t0),
        errors_after_fix_m: after_fix(&points, FIX_THRESHOLD_M)
            .map_or(Vec::new(), |p| p.iter().map(|q| q.error_m).collect()),
        cpu_s,
        errors_m,
        os_heading_diff_rad,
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
        println!(
            "time to fix (error below 3 m from then on): median {} s, {} of {} walks never fixed; \
             mean error from the fix on {} m (walks that fix)",
            r.time_to_fix_s.map_or("-".into(), |t| format!("{t:.1}")),
            r.fix_failures,
            r.traces,
            fmt_m(r.mean_after_fix_m)
        );
    }
    for s in &r.skipped_traces {
        println!("skipped {}: {}", s.trace, s.error);
    }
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
    fn median_time_to_fix_counts_failures_as_never() {
        assert_eq!(median_time_to_fix(&[Some(1.0), Some(3.0), None]), Some(3.0));
        assert_eq!(median_time_to_fix(&[Some(1.0), None, None]), None);
        assert_eq!(median_time_to_fix(&[]), None);
    }
}
