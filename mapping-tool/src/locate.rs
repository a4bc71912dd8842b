//! `lodestone locate`: a log localized with a map bundle, the estimates written to a log.

use crate::input::{self, Needs};
use anyhow::Result;
use lodestone_core::event::{SensorEvent, waypoints_of};
use lodestone_core::phone::replay::{Replay, replay_venue};
use lodestone_core::phone::venue::VenueMaps;
use serde::Serialize;
use std::path::Path;
use std::sync::Arc;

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

/// `lodestone locate`: runs the particle filter over a log with a map bundle (one floor's or a
/// venue's) and writes the estimates (`/estimate/pose`, with their floor) to an MCAP log. A
/// start waypoint with a floor the venue has starts on that floor; without one, in the frame
/// of the venue's first floor, on any floor whose plan holds it.
pub fn locate(bundle_path: &Path, log_path: &Path, out: &Path, opts: &LocateOptions) -> Result<LocateReport> {
    let venue = Arc::new(VenueMaps::from_venue(input::read_venue(bundle_path)?));
    let needs: &[Needs] =
        if opts.start_at_waypoint { &[Needs::Sensors, Needs::Waypoints] } else { &[Needs::Sensors] };
    let log = input::read_log_with(log_path, needs)?;
    let start = if opts.start_at_waypoint { waypoints_of(&log.events).first().copied() } else { None };
    let floor = start.and_then(|s| s.floor).and_then(|o| venue.floor_index(o));
    let known = floor.is_some() || venue.floors.len() == 1;
    let cpu = cpu_time::ThreadTime::now();
    let Replay { estimates, stats, .. } =
        replay_venue(&log.events, start.as_ref(), floor.unwrap_or(0), known, &venue, opts.config, &[]);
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
        .map_err(|e| input::file_error(out, format!("cannot write: {e}")))?;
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
