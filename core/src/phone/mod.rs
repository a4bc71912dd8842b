//! The pedestrian localizer (thesis §6.3): a particle filter over 2-D positions, moved by the
//! gait odometry, killed by hard walls, penalised by soft ones, weighted by the Wi-Fi maps and
//! the magnetic map.
//!
//! [`PhoneLocalizer`] composes small components, as nav2's AMCL keeps its filter apart from its
//! motion and sensor models:
//! - [`config`]: the settings ([`PhoneConfig`]) and the Wi-Fi mode.
//! - [`maps`]: the maps, loaded once and shared ([`PhoneMaps`]).
//! - [`motion`]: the pedestrian motion model with walls, path prior and wall-direction prior.
//!   **State** per particle: position, a heading bias and a stride scale; bias and scale
//!   random-walk slowly, so the cloud learns the walker's stride and the orientation filter's
//!   heading error instead of only spreading.
//! - [`wifi`]: which scans are used and each particle's likelihood of a scan.
//! - [`magnetic`]: the field magnitude over each step against the magnetic map.
//! - `history`: where the particles were when a reading was heard.
//! - `estimate`: the densest cluster, its accuracy radius and confidence.
//! - `start`: the known start, the global start from the first informative scan, and where
//!   augmented-MCL injection draws recovery particles.
//! - [`clock`], [`ordered`] and [`replay`]: per-stream time order and clock resets, the time
//!   order of live sensor batches, and the replay of recorded logs through both.
//!
//! **Modes**: tracking from a known start (heading unknown beyond the odometry's), and global
//! localization from the first Wi-Fi scan, with augmented-MCL injection for recovery; all
//! particles dying re-initialises around the last good estimate and is counted. A known start
//! is a fix; a global start declares one ([`PositionEstimate::fixed`]) when its cloud has
//! gathered ([`PhoneConfig::fix_confidence`]).

pub mod clock;
pub mod config;
mod estimate;
mod history;
pub mod magnetic;
pub mod maps;
pub mod motion;
pub mod ordered;
pub mod replay;
mod start;
pub mod venue;
pub mod wifi;

pub use config::{
    DEFAULT_WIFI_CORRELATION, MAX_STEPS_PER_UPDATE, MAX_WIFI_LEAD_S, PhoneConfig, UnknownName, WifiMode,
};
pub use maps::PhoneMaps;
pub use motion::{WALL_DIRECTION_BINS, wall_directions};

use crate::event::{EventError, PositionEstimate, SensorEvent, TimeNs, WifiScan};
use crate::filter::particle::{FilterRng, ParticleConfig, ParticleFilter};
use crate::gait::GaitOdometry;
use crate::gait::calibration::Calibration;
use crate::gait::track::StepModel;
use crate::geometry::Vec2;
use crate::orientation::OrientationConfig;
use alloc::sync::Arc;
use alloc::vec::Vec;
use history::History;
use motion::PedestrianMotion;
use wifi::WifiModel;

/// The motion evidence of an update in which every particle died (a log-likelihood).
pub const DEAD_CLOUD_LOG_EVIDENCE: f64 = -7.0;

/// One hypothesis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Particle {
    /// Position (m, floor frame).
    pub p: Vec2,
    /// Added to the odometry's heading (rad).
    pub heading_bias: f64,
    /// Factor on the odometry's step lengths.
    pub scale: f64,
}

/// Counters: what happened to the input and to the filter.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PhoneStats {
    pub steps: u64,
    pub scans_used: u64,
    pub scans_throttled: u64,
    /// Scans with no fresh entry of a mapped BSSID (nothing to learn).
    pub scans_uninformative: u64,
    pub wifi_readings: u64,
    pub unknown_bssids: u64,
    /// Scans refused for their time: before the previous scan, or far from the IMU's clock.
    pub scans_bad_time: u64,
    /// Every particle died (walls): re-initialised around the last good estimate.
    pub recoveries: u64,
    pub injections: u64,
    pub resamples: u64,
}

/// The localizer.
#[derive(Debug)]
pub struct PhoneLocalizer {
    cfg: PhoneConfig,
    maps: Arc<PhoneMaps>,
    odo: GaitOdometry,
    /// The step model's stride scale and heading offset, applied to every step.
    cal: Calibration,
    pf: Option<ParticleFilter<Particle>>,
    history: History,
    motion: PedestrianMotion,
    wifi: WifiModel,
    /// Latest valid IMU sample time (the clock Wi-Fi scans are checked against).
    last_imu_t: Option<TimeNs>,
    last: Option<PositionEstimate>,
    /// The cloud's last estimate and its mean heading bias and stride scale: where the
    /// gathered steps are added to for the estimate between motion updates.
    base: Option<(PositionEstimate, f64, f64)>,
    stats: PhoneStats,
    /// A fix is declared ([`PhoneConfig::fix_confidence`]); since when the estimates have
    /// met the fix's conditions without a break, while none is.
    fixed: bool,
    fix_since: Option<TimeNs>,
    /// The stream of the start's and the Wi-Fi proposal's draws (the filter has its own).
    init_rng: FilterRng,
    /// Log of the cloud's total weight after each motion update since the last
    /// [`take_motion_evidence`](Self::take_motion_evidence), summed: how well the walk fits
    /// this floor's walls, paths and magnetic map.
    motion_evidence: f64,
}

impl PhoneLocalizer {
    /// A localizer with the step model `model` (cadence weight of the step length; stride
    /// scale and heading offset applied to every step).
    pub fn new(maps: Arc<PhoneMaps>, cfg: PhoneConfig, model: &StepModel) -> Self {
        use rand::SeedableRng;
        PhoneLocalizer {
            cfg,
            odo: GaitOdometry::new(
                model.gait(),
                OrientationConfig { tilt_walk: cfg.tilt_noise, ..OrientationConfig::default() },
            ),
            cal: model.calibration(),
            pf: None,
            history: History::default(),
            motion: PedestrianMotion::new(&cfg, &maps),
            wifi: WifiModel::default(),
            maps,
            last_imu_t: None,
            last: None,
            base: None,
            stats: PhoneStats::default(),
            fixed: false,
            fix_since: None,
            init_rng: FilterRng::seed_from_u64(cfg.seed ^ 0x005E_ED0F_1A17),
            motion_evidence: 0.0,
        }
    }

    /// The motion updates' evidence since the last call (log of the weight the updates kept,
    /// summed; a cloud that died entirely counts [`DEAD_CLOUD_LOG_EVIDENCE`]), and resets it.
    pub fn take_motion_evidence(&mut self) -> f64 {
        core::mem::take(&mut self.motion_evidence)
    }

    pub fn stats(&self) -> PhoneStats {
        let mut s = self.stats;
        s.resamples = self.pf.as_ref().map_or(0, |p| p.resamples());
        s
    }

    pub fn estimate(&self) -> Option<PositionEstimate> {
        self.last
    }

    pub fn particles(&self) -> &[Particle] {
        self.pf.as_ref().map_or(&[], |p| p.particles())
    }

    /// The particles and their normalised weights (empty before a start).
    pub fn cloud(&self) -> (&[Particle], &[f64]) {
        self.pf.as_ref().map_or((&[], &[]), |p| (p.particles(), p.weight_slice()))
    }

    /// Starts (or restarts) tracking at a known position with `sigma_m` spread.
    /// A known position is a fix.
    pub fn set_position(&mut self, t_ns: TimeNs, p: Vec2, sigma_m: f64) {
        self.fixed = true;
        self.restart_at(t_ns, p, sigma_m);
    }

    /// A new cloud around `p` with `sigma_m` spread (the fix stays as it was).
    fn restart_at(&mut self, t_ns: TimeNs, p: Vec2, sigma_m: f64) {
        let particles = start::draw_start(&self.maps, &self.cfg, &mut self.init_rng, p, sigma_m);
        self.start_filter(particles);
        self.history.clear();
        self.record(t_ns);
        self.extract(t_ns);
    }

    /// The scan correlation in use: the configured one, else the maps' measured one, else
    /// [`DEFAULT_WIFI_CORRELATION`].
    pub fn scan_correlation(&self) -> f64 {
        self.cfg.wifi_correlation.or(self.maps.scan_correlation).unwrap_or(DEFAULT_WIFI_CORRELATION)
    }

    fn start_filter(&mut self, particles: Vec<Particle>) {
        match &mut self.pf {
            Some(pf) => pf.reset(particles),
            None => self.pf = Some(ParticleFilter::new(particles, ParticleConfig::default(), self.cfg.seed)),
        }
        // Steps gathered for the old cloud are not the new one's.
        self.motion.drop_gathered();
    }

    fn record(&mut self, t: TimeNs) {
        if let Some(pf) = &self.pf {
            self.history.record(t, pf.particles(), self.wifi.prev_scan_t());
        }
    }

    /// Feeds one event; returns a new estimate after a step or a Wi-Fi update.
    pub fn push(&mut self, ev: &SensorEvent) -> Option<PositionEstimate> {
        if ev.validate().is_err() {
            // Invalid samples are counted by the orientation filter; nothing to do here.
            self.odo.push(ev);
            return None;
        }
        if matches!(ev, SensorEvent::Accel(_) | SensorEvent::Gyro(_) | SensorEvent::Mag(_)) {
            self.last_imu_t = Some(self.last_imu_t.map_or(ev.t_ns(), |l| l.max(ev.t_ns())));
        }
        if let SensorEvent::Mag(m) = ev {
            self.motion.observe_magnetometer(m.x as f64, m.y as f64, m.z as f64);
        }
        if let Some(step) = self.odo.push_valid(ev) {
            self.stats.steps += step.steps as u64;
            if self.pf.is_some() {
                return self.step(step.t_ns, step.length_m, step.heading_world_rad);
            }
        }
        if let SensorEvent::Wifi(scan) = ev {
            return self.wifi(scan);
        }
        None
    }

    /// Moves the cloud by one step of `length` (m) towards `heading` (rad, world, before the
    /// survey calibration) — what each gait step does; public for external step sources.
    /// A NaN or infinite length or heading, or a negative length, is refused (nothing
    /// changes); a step before the filter has started is ignored.
    pub fn apply_step(&mut self, t: TimeNs, length: f64, heading: f64) -> Result<(), EventError> {
        if !length.is_finite() || !heading.is_finite() {
            return Err(EventError::NonFinite);
        }
        if length < 0.0 {
            return Err(EventError::OutOfRange);
        }
        if self.pf.is_some() {
            self.step(t, length, heading);
        }
        Ok(())
    }

    /// Gathers one step; moves the cloud when `steps_per_update` are gathered, else carries
    /// the estimate along by the gathered steps.
    fn step(&mut self, t: TimeNs, length: f64, heading: f64) -> Option<PositionEstimate> {
        let length = length * self.cal.scale;
        let heading = heading + self.cal.heading_offset_rad;
        if self.motion.gather(&self.cfg, t, length, heading) {
            return self.move_cloud();
        }
        self.carried_estimate(t)
    }

    /// The last estimate carried along by the gathered steps (the cloud's mean heading bias
    /// and stride scale applied to them); where that would cross a hard wall, the cloud
    /// moves now instead (the filter, not a straight line, decides what a wall does).
    fn carried_estimate(&mut self, t: TimeNs) -> Option<PositionEstimate> {
        let Some((base, bias, scale)) = self.base else { return self.move_cloud() };
        let d = self.motion.displacement();
        let (s, c) = crate::math::sincos(bias);
        let mut e = PositionEstimate {
            t_ns: self.last.map_or(t, |l| l.t_ns.max(t)),
            x_m: base.x_m + scale * (c * d.x - s * d.y),
            y_m: base.y_m + scale * (s * d.x + c * d.y),
            heading_world_rad: self.walking_heading(bias),
            ..base
        };
        if self.maps.check_move(Vec2::new(base.x_m, base.y_m), Vec2::new(e.x_m, e.y_m)).0 {
            return self.move_cloud();
        }
        self.declare_fix(&mut e);
        self.last = Some(e);
        Some(e)
    }

    /// The walking heading: the odometry's, calibrated and turned by a heading bias.
    fn walking_heading(&self, bias: f64) -> Option<f64> {
        self.odo.heading_world_rad().map(|h| crate::math::wrap_angle(h + self.cal.heading_offset_rad + bias))
    }

    /// Moves the cloud by the gathered steps ([`motion`]), keeps the particles' points at the
    /// inner steps in the history, settles and records. Returns the moved cloud's estimate
    /// (`None` without steps).
    fn move_cloud(&mut self) -> Option<PositionEstimate> {
        let Some(pf) = self.pf.as_mut() else {
            self.motion.drop_gathered();
            return None;
        };
        let moved = self.motion.move_cloud(pf, &self.maps, &self.cfg)?;
        // History entries at the inner steps' times (before the resampling below, which
        // reorders them with the rest).
        for (t, pos) in moved.inner {
            self.history.push_inner(t, pos);
        }
        self.motion_evidence += self.settle(moved.t).unwrap_or(DEAD_CLOUD_LOG_EVIDENCE);
        self.record(moved.t);
        self.extract(moved.t)
    }

    /// After a weight change: recover from total death, normalise, resample. Returns the log
    /// of the total weight before normalising (`None` when every particle died).
    fn settle(&mut self, t: TimeNs) -> Option<f64> {
        let pf = self.pf.as_mut()?;
        let Some(lse) = pf.normalise() else {
            // Every hypothesis died: start again around the last good estimate.
            self.stats.recoveries += 1;
            // (The cloud's own last estimate, not one carried by steps since.)
            let (c, s) = match self.base.map(|b| b.0).or(self.last) {
                Some(e) => (Vec2::new(e.x_m, e.y_m), (e.accuracy_m / self.cfg.accuracy_factor()).max(2.0)),
                None => (pf.particles()[0].p, 3.0),
            };
            self.restart_at(t, c, s);
            return None;
        };
        if pf.resample_if_needed(false) {
            // Particle j now descends from particle ancestors[j]: its past positions are
            // that particle's.
            self.history.follow_lineage(pf.ancestors());
        }
        Some(lse)
    }

    /// A Wi-Fi scan: its fresh readings of mapped BSSIDs weigh the cloud (or, in global mode
    /// before any cloud, seed it); a sustained drop of the cloud's likelihood injects
    /// particles drawn from the scan.
    fn wifi(&mut self, scan: &WifiScan) -> Option<PositionEstimate> {
        let readings = self.wifi.readings(scan, self.last_imu_t, &self.maps, &self.cfg, &mut self.stats)?;
        let maps = Arc::clone(&self.maps);
        let cfg = self.cfg;
        let rho = self.scan_correlation();
        let Some(pf) = self.pf.as_mut() else {
            if !cfg.global {
                return None;
            }
            // Global localization: the first informative scan seeds the cloud.
            let particles = start::sample_from_wifi(
                &maps,
                &cfg,
                rho,
                &mut self.init_rng,
                &readings,
                cfg.particles.max(1),
                None,
            );
            if particles.is_empty() {
                return None;
            }
            self.start_filter(particles);
            self.record(scan.t_ns);
            return self.extract(scan.t_ns);
        };
        let ll = wifi::scan_loglik(&mut self.history, pf.particles(), &readings, &maps, &cfg);
        let temper = wifi::scan_temper(readings.len(), rho) * self.wifi.time_weight();
        let mut j = 0;
        // Mean likelihood (before normalising) for the augmented-MCL averages.
        let prior: Vec<f64> = pf.weights().collect();
        pf.update(|_| {
            let v = temper * ll[j];
            j += 1;
            v
        });
        // Per reading (a geometric mean), so that scans with many and with few readings are
        // comparable: the augmented-MCL averages watch how well the cloud explains a reading.
        let per = 1.0 / readings.len() as f64;
        // (A reading's log-likelihood is at most a density's logarithm: ≤ 0 for the map's
        // variances of several dB², where the branch-free exponential serves.)
        let exp = |x: f64| if x <= 0.0 { crate::math::exp_nonpositive(x) } else { libm::exp(x) };
        let mean_lik: f64 = prior.iter().zip(&ll).map(|(w, l)| w * exp(l * per)).sum();
        pf.observe_likelihood(mean_lik);
        let share = pf.injection_share();
        let t = scan.t_ns;
        self.settle(t);
        // Recovery by injection: the per-scan likelihood is noisy, so only a clear,
        // sustained drop triggers it.
        if (cfg.global || cfg.inject_when_tracking) && share > cfg.injection_threshold {
            let k = (share * 0.5 * cfg.particles as f64) as usize;
            let near = start::injection_area(&cfg, self.last);
            let fresh =
                start::sample_from_wifi(&maps, &cfg, rho, &mut self.init_rng, &readings, k.max(1), near);
            if let Some(pf) = &mut self.pf
                && !fresh.is_empty()
            {
                let mut i = 0;
                let injected = pf.inject(share * 0.5, |_| {
                    i += 1;
                    fresh[(i - 1) % fresh.len()]
                });
                if injected > 0 {
                    self.stats.injections += 1;
                    self.history.forget_past(pf.replaced(), pf.particles());
                }
            }
        }
        self.record(t);
        let e = self.extract(t)?;
        // Steps gathered before the scan are still to come: the estimate carries them.
        if self.motion.gathered() > 0 { self.carried_estimate(t) } else { Some(e) }
    }

    /// The densest cluster's mean, accuracy radius and confidence, as the new estimate.
    fn extract(&mut self, t: TimeNs) -> Option<PositionEstimate> {
        // Estimates come out in time order (a step's analysis tick can be a little older than
        // the Wi-Fi scan just used).
        let t = self.last.map_or(t, |l| l.t_ns.max(t));
        let pf = self.pf.as_ref()?;
        let c = estimate::densest_cluster(pf.particles(), pf.weight_slice(), self.cfg.cluster_radius_m)?;
        let mut e = PositionEstimate {
            floor_probability: None,
            t_ns: t,
            x_m: c.mean.x,
            y_m: c.mean.y,
            floor: None,
            heading_world_rad: self.walking_heading(c.heading_bias),
            accuracy_m: c.accuracy_m * self.cfg.accuracy_factor(),
            confidence: c.confidence,
            fixed: false,
        };
        self.declare_fix(&mut e);
        self.last = Some(e);
        self.base = Some((e, c.heading_bias, c.scale));
        Some(e)
    }

    /// Marks `e` fixed once a fix is declared: at a known start, or when the estimates have
    /// met [`PhoneConfig::fix_confidence`]'s conditions for [`PhoneConfig::fix_hold_s`].
    fn declare_fix(&mut self, e: &mut PositionEstimate) {
        if !self.fixed {
            let cfg = &self.cfg;
            if e.confidence >= cfg.fix_confidence
                && e.accuracy_m <= cfg.fix_accuracy_m * cfg.accuracy_factor()
            {
                let since = *self.fix_since.get_or_insert(e.t_ns);
                self.fixed = e.t_ns.saturating_sub(since) >= config::seconds_ns(cfg.fix_hold_s, 600.0);
            } else {
                self.fix_since = None;
            }
        }
        e.fixed = self.fixed;
    }
}

#[cfg(all(test, feature = "sim"))]
mod tests;
