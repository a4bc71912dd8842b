//! Long-run soak: a simulated walk of any length pushed through a
//! [`PositioningSession`] in fast-forward, generated on the fly chunk by chunk (never stored),
//! measuring memory, throughput and every position's sanity.
//!
//! The walk is a sequence of simulated walks of `chunk_s` each through the same office
//! (same building seed), spliced end to end on one clock; at the start of each the user taps
//! their position (as someone reopening the map would). IMU samples go in per-sensor batches
//! of 64 through `push_imu_batch` (the code path of the JNI batches), Wi-Fi scans as they
//! complete.
//!
//! ```text
//! cargo run --release -p lodestone-ffi --example soak -- --hours 24
//! ```

use crate::session::{PositionListener, PositioningSession, SessionConfig, WifiReading};
use crate::{LodestoneError, Position};
use lodestone_core::event::SensorEvent;
use lodestone_core::sim::office::office_plan;
use lodestone_core::sim::{SimConfig, simulate};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// What to soak.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoakConfig {
    pub hours: f64,
    pub seed: u64,
    pub particles: u32,
    /// Length of each generated walk (s).
    pub chunk_s: f64,
}

impl Default for SoakConfig {
    fn default() -> Self {
        SoakConfig { hours: 24.0, seed: 0, particles: 1000, chunk_s: 600.0 }
    }
}

/// The state after one chunk.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SoakSample {
    pub sim_hours: f64,
    pub events: u64,
    pub positions: u64,
    /// Positions with a NaN or infinite field (must stay 0).
    pub non_finite_positions: u64,
    pub refused: u64,
    pub wall_s: f64,
    /// Events per wall-clock second during this chunk (push and filter; generation excluded).
    pub chunk_events_per_s: f64,
    /// Peak and current resident memory of the process (KiB; Linux only).
    pub peak_rss_kib: Option<u64>,
    pub rss_kib: Option<u64>,
    /// Samples held by the session's ordering stage.
    pub buffered: u64,
}

#[derive(Debug, Default)]
struct Counter {
    n: AtomicU64,
    bad: AtomicU64,
}

impl PositionListener for Counter {
    fn on_position(&self, p: Position) {
        self.n.fetch_add(1, Ordering::Relaxed);
        let finite = p.x_m.is_finite()
            && p.y_m.is_finite()
            && p.accuracy_m.is_finite()
            && p.confidence.is_finite()
            && p.heading_rad.is_none_or(f64::is_finite);
        if !finite {
            self.bad.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// A map bundle of the built-in office from a simulated 240 s survey (building seed 3).
pub fn office_bundle() -> Result<Vec<u8>, LodestoneError> {
    let plan = office_plan();
    let survey = simulate(&plan, &SimConfig { seconds: 240.0, seed: 3, ..SimConfig::default() })
        .map_err(|e| LodestoneError::Internal { reason: e.to_string() })?;
    let maps = lodestone_core::bundle::build::build_maps(
        &[survey.events.as_slice()],
        &plan,
        &Default::default(),
        &lodestone_core::exec::Threads::all_cores(),
        &lodestone_core::exec::Silent,
    )
    .map_err(|e| LodestoneError::Internal { reason: e.to_string() })?;
    let bundle = lodestone_core::bundle::MapBundle {
        plan,
        wifi: maps.wifi,
        magnetic: maps.magnetic,
        walkable: Some(maps.walkable),
        provenance: lodestone_core::bundle::Provenance {
            wifi_scan_correlation: maps.report.wifi_scan_correlation,
            ..Default::default()
        },
    };
    Ok(bundle.encode())
}

/// A two-floor venue of the office bundle's maps (both floors the same, one frame, stairs in a
/// corner, georeferenced): the venue input of the fuzz regressions.
pub fn office_venue() -> Result<Vec<u8>, LodestoneError> {
    use lodestone_core::geometry::{Polygon, Vec2};
    use lodestone_core::venue::{
        Connector, ConnectorKind, FloorInfo, Footprint, Georeference, LonLat, Venue, VenueFloor,
    };
    let map = lodestone_core::bundle::MapBundle::decode(&office_bundle()?)
        .map_err(|e| LodestoneError::Internal { reason: e.to_string() })?;
    let g = Georeference::from_anchor(LonLat { lon_deg: 8.5417, lat_deg: 47.3769 }, 0.0);
    let floor = |ordinal: i32, name: &str| VenueFloor {
        info: FloorInfo {
            ordinal,
            name: name.into(),
            elevation_m: Some(3.5 * ordinal as f64),
            georeference: Some(g),
        },
        map: map.clone(),
    };
    let square = Polygon {
        exterior: vec![Vec2::new(1.0, 1.0), Vec2::new(3.0, 1.0), Vec2::new(3.0, 3.0), Vec2::new(1.0, 3.0)],
        holes: vec![],
    };
    let stairs = Connector {
        id: "stairs".into(),
        kind: ConnectorKind::Stairs,
        footprints: vec![
            Footprint { ordinal: 0, polygon: square.clone() },
            Footprint { ordinal: 1, polygon: square },
        ],
    };
    let v = Venue::new("office".into(), 1, vec![floor(0, "Ground"), floor(1, "First")], vec![stairs])
        .map_err(|e| LodestoneError::Internal { reason: e.to_string() })?;
    Ok(v.encode())
}

/// (peak, current) resident memory in KiB from `/proc/self/status`.
pub fn rss_kib() -> (Option<u64>, Option<u64>) {
    let Ok(s) = std::fs::read_to_string("/proc/self/status") else { return (None, None) };
    let field = |name: &str| {
        s.lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse().ok())
    };
    (field("VmHWM:"), field("VmRSS:"))
}

/// Runs the soak; `on_chunk` sees the state after every chunk.
pub fn run_soak(
    cfg: &SoakConfig,
    bundle: &[u8],
    mut on_chunk: impl FnMut(&SoakSample),
) -> Result<Vec<SoakSample>, LodestoneError> {
    let session = PositioningSession::new(
        bundle.to_vec(),
        SessionConfig {
            particles: cfg.particles,
            seed: cfg.seed,
            ..crate::session::session_config_default()
        },
    )?;
    let counter = Arc::new(Counter::default());
    session.set_listener(Some(counter.clone()));
    let plan = office_plan();
    let chunks = (cfg.hours * 3600.0 / cfg.chunk_s).ceil().max(1.0) as u64;
    let chunk_ns = (cfg.chunk_s * 1e9) as i64;
    let t0 = Instant::now();
    let (mut events, mut refused) = (0u64, 0u64);
    let mut out = Vec::new();
    for k in 0..chunks {
        let sim = simulate(
            &plan,
            &SimConfig {
                seconds: cfg.chunk_s,
                seed: cfg.seed.wrapping_mul(1_000_003).wrapping_add(k),
                world_seed: Some(3),
                ..SimConfig::default()
            },
        )
        .map_err(|e| LodestoneError::Internal { reason: e.to_string() })?;
        let shift = k as i64 * chunk_ns;
        let tc = Instant::now();
        let mut batches: [(Vec<i64>, Vec<f32>); 3] = Default::default();
        let mut tapped = false;
        let mut n = 0u64;
        for ev in sim.events {
            let mut ev = ev;
            ev.shift_time(shift);
            let r = match &ev {
                SensorEvent::Waypoint(w) if !tapped => {
                    tapped = true;
                    session.set_position(w.t_ns, w.x_m, w.y_m, 0.5)
                }
                SensorEvent::Accel(a) | SensorEvent::Gyro(a) | SensorEvent::Mag(a) => {
                    let (i, id) = match &ev {
                        SensorEvent::Accel(_) => (0, 1),
                        SensorEvent::Gyro(_) => (1, 2),
                        _ => (2, 3),
                    };
                    let b = &mut batches[i];
                    b.0.push(a.t_ns);
                    b.1.extend([a.x, a.y, a.z]);
                    if b.0.len() < 64 {
                        continue;
                    }
                    let (ts, vs) = std::mem::take(b);
                    n += ts.len() as u64;
                    session.push_imu_batch(id, ts, vs).map(|_| ())
                }
                SensorEvent::Wifi(w) => {
                    n += 1;
                    session.push_wifi_scan(w.t_ns, w.entries.iter().map(WifiReading::from).collect())
                }
                _ => continue,
            };
            if r.is_err() {
                refused += 1;
            }
        }
        for (i, (ts, vs)) in batches.into_iter().enumerate() {
            n += ts.len() as u64;
            if !ts.is_empty() && session.push_imu_batch(i as i32 + 1, ts, vs).is_err() {
                refused += 1;
            }
        }
        events += n;
        let chunk_wall = tc.elapsed().as_secs_f64();
        let (peak, rss) = rss_kib();
        let sample = SoakSample {
            sim_hours: (k + 1) as f64 * cfg.chunk_s / 3600.0,
            events,
            positions: counter.n.load(Ordering::Relaxed),
            non_finite_positions: counter.bad.load(Ordering::Relaxed),
            refused,
            wall_s: t0.elapsed().as_secs_f64(),
            chunk_events_per_s: n as f64 / chunk_wall.max(1e-9),
            peak_rss_kib: peak,
            rss_kib: rss,
            buffered: session.stats().buffered,
        };
        on_chunk(&sample);
        out.push(sample);
    }
    session.flush();
    Ok(out)
}
