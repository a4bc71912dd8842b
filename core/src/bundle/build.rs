//! A floor's maps and bundle from its survey walks: the surveys positioned between their
//! taps, a Gaussian-process field per well-observed BSSID, the magnetic map, the walkable
//! grid, the scan correlation and the step model. What `lodestone map build`, `eval-floor`
//! and the SDK's `MapBuilder` all run.

use super::{MapBundle, Provenance};
use crate::event::{Bssid, SensorEvent};
use crate::exec::{Executor, Progress};
use crate::field::magnetic::{MagneticMap, MagneticMapConfig, build_magnetic_map, positioned_readings};
use crate::field::survey::{self, Positioning, SurveyTrack, position_survey_with};
use crate::field::walkable::WalkableGrid;
use crate::field::wifi::{WifiMap, WifiMapConfig, WifiSurvey, build_field, scan_correlation};
use crate::gait::track::{StepModel, fit_step_model};
use crate::geometry::FloorPlan;
use crate::phone::{PhoneConfig, PhoneMaps};
use alloc::string::String;
use alloc::vec::Vec;
use serde::Serialize;

/// Settings of a map build.
#[derive(Debug, Clone, Default)]
pub struct MapBuildOptions {
    /// How survey samples are positioned between taps.
    pub positioning: Positioning,
    pub wifi: WifiMapConfig,
    pub magnetic: MagneticMapConfig,
}

/// Cell of the walkable grid (m) and the distance from a survey's path that counts as
/// walked (m).
const WALKABLE_CELL_M: f64 = 1.0;
const WALKABLE_REACH_M: f64 = 2.0;

/// Why no maps could be built.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BuildError {
    #[error("map build needs at least one survey log")]
    NoSurveys,
    #[error("no survey log has two waypoints: nothing to position the samples with")]
    NoPositionedSurvey,
}

/// What a build did.
#[derive(Debug, Clone, Default, Serialize)]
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
    /// ([`scan_correlation`]); `None` with too few scans.
    pub wifi_scan_correlation: Option<f64>,
    /// Wall-clock time of the build (s), when the caller measured it (0 otherwise).
    pub seconds: f64,
}

/// A floor's maps as built.
#[derive(Debug, Clone)]
pub struct BuiltMaps {
    pub wifi: WifiMap,
    pub magnetic: Option<MagneticMap>,
    /// Cells within 2 m of a survey's path.
    pub walkable: WalkableGrid,
    pub report: BuildReport,
}

impl BuiltMaps {
    /// The maps as the localizer takes them, with the scan correlation the surveys measured.
    pub fn into_phone_maps(self, plan: FloorPlan) -> PhoneMaps {
        PhoneMaps::new(plan, self.wifi, self.magnetic, Some(self.walkable))
            .with_scan_correlation(self.report.wifi_scan_correlation)
    }
}

/// Positions every survey (walks too short for their own heading offset against the
/// floor's, [`survey::position_surveys`]), each one on `exec`, counting them on `progress`.
pub fn position_surveys<E: Executor>(
    surveys: &[&[SensorEvent]],
    mode: Positioning,
    exec: &E,
    progress: &dyn Progress,
) -> Vec<Option<SurveyTrack>> {
    survey::position_surveys(surveys.len(), |walks, fallback| {
        let some: Vec<&[SensorEvent]> = walks.iter().map(|&i| surveys[i]).collect();
        if walks.len() < surveys.len() {
            // The second pass, over the short walks.
            progress.extend(walks.len() as u64);
        }
        exec.map(&some, &|ev| {
            let t = position_survey_with(ev, mode, fallback);
            progress.advance();
            t
        })
    })
}

/// The Wi-Fi and magnetic maps and the walkable grid of a floor from its survey walks
/// (those with two waypoints or more are used).
pub fn build_maps<E: Executor>(
    surveys: &[&[SensorEvent]],
    plan: &FloorPlan,
    opts: &MapBuildOptions,
    exec: &E,
    progress: &dyn Progress,
) -> Result<BuiltMaps, BuildError> {
    progress.stage("positioning", surveys.len() as u64);
    let tracks = position_surveys(surveys, opts.positioning, exec, progress);
    let wifi = WifiSurvey::from_logs(surveys, &tracks);
    let usable: Vec<&SurveyTrack> = tracks.iter().flatten().collect();
    if usable.is_empty() {
        progress.finish();
        return Err(BuildError::NoPositionedSurvey);
    }
    let bounds = plan.bounds();
    let candidates = wifi.candidates(opts.wifi.min_observations);
    progress.stage("wifi maps", candidates.len() as u64 + 1);
    let fields = exec.map(&candidates, &|b: &Bssid| {
        let f = build_field(&wifi, *b, &bounds, &opts.wifi);
        progress.advance();
        f
    });
    let failed = fields.iter().filter(|f| f.is_err()).count();
    let wifi_map = WifiMap::new(fields.into_iter().flatten().collect());
    let wifi_scan_correlation = scan_correlation(&wifi_map, &wifi, PhoneConfig::default().wifi_extra_var_db2);
    progress.stage("magnetic map", 1);
    let readings = positioned_readings(&usable);
    let magnetic = build_magnetic_map(&readings, &bounds, &opts.magnetic).ok();
    let walkable = WalkableGrid::from_tracks(&usable, &bounds, WALKABLE_CELL_M, WALKABLE_REACH_M);
    progress.finish();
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
        seconds: 0.0,
    };
    Ok(BuiltMaps { wifi: wifi_map, magnetic, walkable, report })
}

/// Where a bundle's surveys came from, for its provenance.
#[derive(Debug, Clone, Default)]
pub struct Origin {
    /// The survey logs' names (paths or ids), one per survey.
    pub surveys: Vec<String>,
    /// When the bundle is made (s since 1970).
    pub created_unix_s: u64,
}

#[cfg(feature = "std")]
impl Origin {
    /// Survey files by their absolute paths (as given when a path cannot be resolved), made now.
    pub fn of_files(paths: &[std::path::PathBuf]) -> Origin {
        Origin {
            surveys: paths
                .iter()
                .map(|p| {
                    std::fs::canonicalize(p).unwrap_or_else(|_| p.clone()).to_string_lossy().into_owned()
                })
                .collect(),
            created_unix_s: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs()),
        }
    }
}

/// The bundle of a floor from its survey walks: maps, walkable grid, the step model fitted on
/// the surveys' taps, provenance.
pub fn build_bundle<E: Executor>(
    plan: FloorPlan,
    surveys: &[&[SensorEvent]],
    origin: Origin,
    opts: &MapBuildOptions,
    exec: &E,
    progress: &dyn Progress,
) -> Result<(MapBundle, BuildReport), BuildError> {
    if surveys.is_empty() {
        return Err(BuildError::NoSurveys);
    }
    let maps = build_maps(surveys, &plan, opts, exec, progress)?;
    let step_model: Option<StepModel> = fit_step_model(surveys, exec);
    let bundle = MapBundle {
        plan,
        wifi: maps.wifi,
        magnetic: maps.magnetic,
        walkable: Some(maps.walkable),
        provenance: Provenance {
            surveys: origin.surveys,
            created_unix_s: origin.created_unix_s,
            tool: alloc::format!("lodestone {}", crate::VERSION),
            step_model,
            wifi_scan_correlation: maps.report.wifi_scan_correlation,
        },
    };
    Ok((bundle, maps.report))
}
