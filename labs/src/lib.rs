//! Helpers shared by the studies in `examples/` (see `README.md`): the localizer, odometry and
//! map building of `lodestone-core` in the shapes the studies call them in.

use lodestone_core::bundle::build::{BuildReport, MapBuildOptions, build_maps};
use lodestone_core::event::{PositionEstimate, SensorEvent, TimeNs, Waypoint, WifiScan, waypoints_of};
use lodestone_core::exec::{Silent, Threads};
use lodestone_core::field::magnetic::MagneticMap;
use lodestone_core::field::walkable::WalkableGrid;
use lodestone_core::field::wifi::WifiMap;
use lodestone_core::gait::track::{StepModel, dead_reckoning};
use lodestone_core::geometry::{FloorPlan, Vec2};
use lodestone_core::phone::replay::replay;
use lodestone_core::phone::{PhoneConfig, PhoneMaps, PhoneStats};
use std::sync::Arc;

/// A study's command line: paths, and `NAME=VALUE` settings of [`PhoneConfig`] (JSON values)
/// on top of the defaults with the seed `$SEED` (0 without it).
pub fn study_args() -> anyhow::Result<(Vec<std::path::PathBuf>, PhoneConfig)> {
    let mut paths = Vec::new();
    let mut cfg = PhoneConfig {
        seed: std::env::var("SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(0),
        ..PhoneConfig::default()
    };
    for a in std::env::args().skip(1) {
        if let Some((k, v)) = a.split_once('=') {
            let mut json = serde_json::to_value(cfg)?;
            json[k] = serde_json::from_str(v)?;
            cfg = serde_json::from_value(json)?;
        } else {
            paths.push(std::path::PathBuf::from(a));
        }
    }
    Ok((paths, cfg))
}

/// The particle filter over one walk: started at `start` (tracking) or globally.
pub fn run_pf(
    events: &[SensorEvent],
    start: Option<&Waypoint>,
    maps: &Arc<PhoneMaps>,
    model: &StepModel,
    cfg: PhoneConfig,
) -> (Vec<PositionEstimate>, PhoneStats) {
    let r = replay(events, start, maps, model, cfg, &[]);
    (r.estimates, r.stats)
}

/// [`run_pf`], also keeping a sample of the cloud at each of `snapshot_ns`.
pub fn run_pf_with_clouds(
    events: &[SensorEvent],
    start: Option<&Waypoint>,
    maps: &Arc<PhoneMaps>,
    model: &StepModel,
    cfg: PhoneConfig,
    snapshot_ns: &[TimeNs],
) -> (Vec<PositionEstimate>, PhoneStats, Vec<Vec<Vec2>>) {
    let r = replay(events, start, maps, model, cfg, snapshot_ns);
    (r.estimates, r.stats, r.clouds)
}

/// A floor's maps on `threads` workers: Wi-Fi, magnetic, walkable grid and the build's report.
pub fn build_all(
    surveys: &[&[SensorEvent]],
    plan: &FloorPlan,
    opts: &MapBuildOptions,
    threads: usize,
) -> anyhow::Result<(WifiMap, Option<MagneticMap>, WalkableGrid, BuildReport)> {
    let m = build_maps(surveys, plan, opts, &Threads(threads), &Silent)?;
    Ok((m.wifi, m.magnetic, m.walkable, m.report))
}

/// [`build_all`]'s maps as the localizer takes them.
pub fn phone_maps(
    surveys: &[&[SensorEvent]],
    plan: &FloorPlan,
    opts: &MapBuildOptions,
    threads: usize,
) -> anyhow::Result<(PhoneMaps, BuildReport)> {
    let m = build_maps(surveys, plan, opts, &Threads(threads), &Silent)?;
    let report = m.report.clone();
    Ok((m.into_phone_maps(plan.clone()), report))
}

/// Calls `f` with each Wi-Fi scan of each walk (in log order), the walk's taps, and the time
/// of the walk's scan before it (5 s earlier for the first): readings seen after it are the
/// scan's fresh ones.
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
/// estimate are left out.
pub fn leg_heading_errors(events: &[SensorEvent], model: &StepModel, min_leg_m: f64) -> Vec<(f64, f64)> {
    let wps = waypoints_of(events);
    let Some(first) = wps.first() else { return Vec::new() };
    let od = dead_reckoning(events, first, model).estimates;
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
