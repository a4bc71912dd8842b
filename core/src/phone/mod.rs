//! The pedestrian localizer (thesis §6.3): a particle filter over 2-D positions, moved by the
//! gait odometry, killed by hard walls, penalised by soft ones, weighted by the Wi-Fi maps and
//! the magnetic map.
//!
//! - **State** per particle: position, a heading bias and a stride scale. The thesis's three
//!   motion noises (heading error, step-length scale error, white translational noise) act
//!   per step; bias and scale also random-walk slowly, so the cloud learns the walker's stride
//!   and the orientation filter's heading error instead of only spreading.
//! - **Walls**: a move that touches a hard wall kills the particle; each soft wall crossed
//!   multiplies its weight by `soft_wall_penalty` (shop fronts without doors in the data).
//! - **Wi-Fi**: every fresh entry (seen since the previous scan) of a mapped BSSID, at the
//!   particle's position `wifi_lead_s` (1 s) after its `last_seen` (at most its latest; a
//!   scan's readings look like ones heard a little further along the walk), kept in a short
//!   history that follows the cloud's lineage through resampling (the position of its
//!   ancestor) — scores
//!   log p_detect + log t_ν(z; μ, σ²) with the map's mean and variance (latent + noise; heavy
//!   tail, thesis eq. 3.48); mapped BSSIDs the map expects to hear (p_detect ≥ 0.5 at the cloud)
//!   but the scan did not contribute log(1 − p_detect). The whole scan is tempered by one
//!   exponent: its readings share the phone's offset, the body's shadowing and the map's
//!   spatially correlated errors, so they are not independent. With an equal correlation ρ
//!   between the residuals of n readings, they carry the information of n/(1 + (n−1)ρ)
//!   independent ones, so the scan's summed log-likelihood is scaled by 1/(1 + (n−1)ρ)
//!   (ρ measured on the surveys when the maps are built, `PhoneMaps::scan_correlation`, or
//!   set by `PhoneConfig::wifi_correlation`): a scan of 14 readings keeps much of its weight,
//!   one of 180 (a mall) is not 13 times as certain.
//! - **Magnetic**: per particle the declination at its position corrects the odometry heading
//!   (scaled by `declination_gain`), and the field magnitude over the step is scored against the
//!   map (orientation-free fingerprint).
//! - **Estimate**: the densest cluster (1.5 m grid, best 3×3 neighbourhood, mean of the
//!   particles within 3 m of it), not the mean of a multi-modal cloud; accuracy radius and
//!   confidence come from that cluster.
//! - **Modes**: tracking from a known start (heading unknown beyond the odometry's), and global
//!   localization from the first Wi-Fi scan (candidates over the floor weighted by the Wi-Fi
//!   likelihood), with augmented-MCL injection for recovery; all particles dying re-initialises
//!   around the last good estimate and is counted.

use crate::event::{Bssid, EventError, PositionEstimate, SensorEvent, TimeNs, WifiScan};
use crate::field::grid::Quant;
use crate::field::magnetic::MagneticMap;
use crate::field::wifi::WifiMap;
use crate::filter::particle::{FilterRng, ParticleConfig, ParticleFilter, gauss, normal, normal_pair};
use crate::gait::GaitOdometry;
use crate::gait::calibration::Calibration;
use crate::gait::track::StepModel;
use crate::geometry::{FloorPlan, Vec2};
use crate::orientation::OrientationConfig;
use alloc::collections::{BTreeMap, VecDeque};
use alloc::sync::Arc;
use alloc::vec::Vec;
use rand::RngExt;

/// Which Wi-Fi scans the localizer uses. Written `all`, `throttled`, `off` (serde, `FromStr`,
/// `Display`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WifiMode {
    /// Every scan.
    #[default]
    All,
    /// At most 4 scans per 2 minutes (Android 9+ foreground limit), each at least
    /// [`PhoneConfig::throttled_gap_s`] after the last one used.
    Throttled,
    /// No Wi-Fi: odometry, walls and the magnetic map only.
    Off,
}

impl WifiMode {
    /// Every mode, in the order of their names.
    pub const ALL: [WifiMode; 3] = [WifiMode::All, WifiMode::Throttled, WifiMode::Off];

    /// The mode's name.
    pub fn name(self) -> &'static str {
        match self {
            WifiMode::All => "all",
            WifiMode::Throttled => "throttled",
            WifiMode::Off => "off",
        }
    }
}

impl core::fmt::Display for WifiMode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

impl core::str::FromStr for WifiMode {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        WifiMode::ALL.into_iter().find(|m| m.name() == s).ok_or(UnknownName)
    }
}

/// A name that is none of a setting's values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("unknown value")]
pub struct UnknownName;

/// Tuning of the localizer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhoneConfig {
    pub particles: usize,
    pub seed: u64,
    pub wifi: WifiMode,
    /// Per-step heading noise (rad).
    pub heading_noise_rad: f64,
    /// Per-step relative step-length noise.
    pub length_noise: f64,
    /// White translational noise per step (m) and per second standing (m/√s).
    pub xy_noise_m: f64,
    pub standing_noise_m: f64,
    /// Random walk of the heading bias per step (rad) and its initial spread (rad).
    pub bias_walk_rad: f64,
    pub bias_init_rad: f64,
    /// Random walk of the stride scale per step and its initial spread.
    pub scale_walk: f64,
    pub scale_init: f64,
    /// Weight factor per soft wall crossed.
    pub soft_wall_penalty: f64,
    /// Weight factor per step that ends off the walkable cells ([`PhoneMaps::walkable`]:
    /// neither near a survey's path nor in the plan's open space; in practice, inside a shop
    /// no survey crossed). 1: no path prior.
    pub off_path_penalty: f64,
    /// Weight factor per step that ends in the plan's open space but away from the surveys'
    /// paths (1: the open space is as walkable as the surveyed paths).
    pub open_space_penalty: f64,
    /// Student-t degrees of freedom of the RSSI likelihood.
    pub wifi_nu: f64,
    /// Variance added to the map's (dB²): phone-to-phone differences the surveys do not see.
    pub wifi_extra_var_db2: f64,
    /// Correlation ρ between the RSSI residuals of one scan's readings: a scan of n readings
    /// is weighted as n/(1 + (n−1)ρ) independent ones (its log-likelihood times
    /// 1/(1 + (n−1)ρ)). `None` (the default): the value the maps measured on their surveys
    /// ([`PhoneMaps::scan_correlation`]), else [`DEFAULT_WIFI_CORRELATION`].
    pub wifi_correlation: Option<f64>,
    pub use_nondetections: bool,
    /// Lattice on which a scan's likelihood is evaluated (m), and whether particles take it
    /// interpolated from the four nodes around them (else from their cell's centre).
    pub wifi_cell_m: f64,
    pub wifi_bilinear: bool,
    /// Share of the mapped declination applied as a heading correction (0: off).
    pub declination_gain: f64,
    /// Exponent of the magnitude likelihood per step (0: off).
    pub magnitude_temper: f64,
    /// Initial position spread in tracking mode (m).
    pub start_sigma_m: f64,
    /// Global localization: the first informative Wi-Fi scan seeds the cloud. When false the
    /// filter waits for [`PhoneLocalizer::set_position`].
    pub global: bool,
    /// Augmented-MCL injection from the Wi-Fi proposal also when tracking from a known start
    /// (always on in global mode).
    pub inject_when_tracking: bool,
    /// Inject when 1 − w_fast/w_slow exceeds this (augmented MCL).
    pub injection_threshold: f64,
    /// When tracking, injected particles are drawn within this distance of the estimate (m;
    /// 0: anywhere on the floor).
    pub injection_radius_m: f64,
    /// Global mode: while the estimate's confidence (its cluster's share of the weight) is at
    /// least this, injection draws within [`injection_radius_m`](Self::injection_radius_m) of
    /// it as when tracking, else over the whole floor (0: always the whole floor).
    pub global_settle_confidence: f64,
    /// Roughening after each resampling (regularised particle filter): heading-bias (rad) and
    /// position (m) jitter, so that copies of one particle spread again at once.
    pub roughen_heading_rad: f64,
    pub roughen_m: f64,
    /// Particles within this distance of the densest cell make the estimate (m).
    pub cluster_radius_m: f64,
    /// Wall-direction heading prior (heuristic drift elimination, generalised): a share ε of
    /// straight steps runs parallel to the plan's walls (0: off); their direction density is
    /// the walls' (length-weighted, modulo 180°) smoothed by a Gaussian of σ (rad); the prior
    /// enters each straight step with exponent τ (successive steps of one stretch are not
    /// independent evidence).
    pub direction_weight: f64,
    pub direction_kernel_rad: f64,
    pub direction_temper: f64,
    /// A step is straight when the last `straight_window` step headings lie within
    /// `straight_tolerance_rad` of it.
    pub straight_tolerance_rad: f64,
    pub straight_window: usize,
    /// Tilt random walk of the localizer's own orientation filter (rad/√s; the odometry's
    /// is 0, see `OrientationConfig::tilt_walk`): lets gravity correct tilt errors the gyro
    /// model leaves out. 0.08 was chosen by cross-validation over the surveys (five seeds:
    /// mean 3.62 → 3.41 m, p90 7.9 → 7.1 m on site1/F1; a larger gyro noise on every axis,
    /// tried first, gave 3.47 m, and the gain came from the tilt axes alone). The simulated
    /// office, whose gyro has no such errors, does not gain from it.
    pub tilt_noise: f64,
    /// Steps gathered into one motion update of the cloud (1 to [`MAX_STEPS_PER_UPDATE`]):
    /// the gathered steps move each particle once, by their summed displacement turned by
    /// its heading error and scaled by its stride, with the per-step noises scaled so that
    /// their variance over the steps is unchanged; each step's field magnitude, path prior,
    /// wall-direction weight and Wi-Fi history point are still taken at that step's own
    /// point, and only the wall test is one segment. Between updates the estimate is carried
    /// by the gathered steps (a carried estimate that would cross a hard wall moves the cloud
    /// at once). 1 is the thesis's update per step; 2, the default, was chosen by
    /// cross-validation over the surveys (CV 3.207 against 3.212 m per step, 3.33 m at 4)
    /// for a fifth fewer instructions.
    pub steps_per_update: usize,
    /// [`WifiMode::Throttled`]: a scan is used only this long (s, at most 30) after the last
    /// one used, so that the four scans two minutes allow spread over the walk instead of
    /// coming one after the other (0: the first four). Scans a few seconds apart are heard at
    /// nearly one place and share the map's errors there. 10 s was chosen by paired
    /// cross-validation over the surveys (site1/F1, throttled: −0.128 ± 0.032 m against the
    /// first four, seeds 0–5; −0.140 ± 0.031 m at seeds 6–11; 6 / 8 / 12 / 15 / 20 / 30 s:
    /// −0.082 / −0.108 / −0.117 / −0.116 / −0.030 / −0.065 m). On a phone it is the
    /// schedule an app under the limit would request its scans at.
    pub throttled_gap_s: f64,
    /// A Wi-Fi reading is scored at each particle's position this long (s, at most
    /// [`MAX_WIFI_LEAD_S`]) after its `last_seen`, or at the particle's latest position when
    /// that is sooner (0: at `last_seen`). On held-out surveys of site1/F1 a single scan's
    /// most likely position lies 1.4–1.7 m ahead of the truth along the walk
    /// (`examples/diag_shadow`), about a second of walking; the walker's body, which shadows
    /// the access points behind them, is one cause. 1 s was chosen by paired
    /// cross-validation over the surveys (−0.055 ± 0.016 m against 0; 0.5 / 1.5 / 2 s:
    /// −0.040 / −0.045 / −0.027 m; the entry after `last_seen` instead of the one before,
    /// −0.014 ± 0.018 m, so it is more than the history's step spacing).
    pub wifi_lead_s: f64,
}

/// Most [`PhoneConfig::wifi_lead_s`] can be (s).
pub const MAX_WIFI_LEAD_S: f64 = 5.0;

/// Most steps [`PhoneConfig::steps_per_update`] can gather.
pub const MAX_STEPS_PER_UPDATE: usize = 4;

impl PhoneConfig {
    /// The path prior's weight for a step that ends in a walkable-grid cell marked `level`
    /// ([`crate::field::walkable::WalkableGrid`]: 0 off the walkable cells, `OPEN` in the open
    /// space away from the surveys' paths, anything else near them), clamped to [1e-6, 1].
    pub fn path_prior_weight(&self, level: u8) -> f64 {
        match level {
            0 => self.off_path_penalty,
            crate::field::walkable::WalkableGrid::OPEN => self.open_space_penalty,
            _ => 1.0,
        }
        .clamp(1e-6, 1.0)
    }
}

impl Default for PhoneConfig {
    fn default() -> Self {
        PhoneConfig {
            particles: 1000,
            seed: 0,
            wifi: WifiMode::All,
            heading_noise_rad: 0.08,
            length_noise: 0.08,
            xy_noise_m: 0.05,
            standing_noise_m: 0.05,
            bias_walk_rad: 0.01,
            bias_init_rad: 0.15,
            scale_walk: 0.005,
            scale_init: 0.08,
            soft_wall_penalty: 0.3,
            off_path_penalty: 0.3,
            open_space_penalty: 1.0,
            wifi_nu: 4.0,
            wifi_extra_var_db2: 4.0,
            wifi_correlation: None,
            use_nondetections: false,
            wifi_cell_m: 2.0,
            wifi_bilinear: false,
            declination_gain: 0.0,
            magnitude_temper: 0.1,
            start_sigma_m: 0.5,
            global: false,
            inject_when_tracking: true,
            injection_threshold: 0.3,
            injection_radius_m: 5.0,
            global_settle_confidence: 0.5,
            roughen_heading_rad: 0.0,
            roughen_m: 0.0,
            cluster_radius_m: 3.0,
            direction_weight: 0.7,
            direction_kernel_rad: 0.125,
            direction_temper: 0.3,
            straight_tolerance_rad: 0.26,
            straight_window: 4,
            tilt_noise: 0.08,
            steps_per_update: 2,
            throttled_gap_s: 10.0,
            wifi_lead_s: 1.0,
        }
    }
}

/// The scan correlation ρ for maps that did not measure one (chosen by cross-validation
/// over the site1/F1 surveys before ρ was measured; those surveys measure 0.17–0.19).
pub const DEFAULT_WIFI_CORRELATION: f64 = 0.13;

/// One hypothesis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Particle {
    pub p: Vec2,
    pub heading_bias: f64,
    pub scale: f64,
}

/// The maps the localizer uses (shared, read-only).
#[derive(Debug, Clone)]
pub struct PhoneMaps {
    pub plan: FloorPlan,
    pub wifi: WifiMap,
    pub magnetic: Option<MagneticMap>,
    /// Where people walk (a soft motion prior), if known: the cells near the surveys' paths
    /// (the bundle's grid) and the plan's open space, inside the outline and outside every
    /// area ([`crate::field::walkable::WalkableGrid::add_open_space`], added when the maps
    /// load).
    pub walkable: Option<crate::field::walkable::WalkableGrid>,
    clearance: Clearance,
    /// The magnetic map's magnitude as the motion pass reads it (from `magnetic`).
    magnitude: Option<MagnitudeLevels>,
    /// Length-weighted share of the walls per direction, modulo 180°, in
    /// [`WALL_DIRECTION_BINS`] bins from 0.
    pub wall_directions: Vec<f64>,
    /// The equicorrelation of one scan's RSSI residuals measured on the surveys
    /// ([`crate::field::wifi::scan_correlation`]), if known: the localizer's scan weight.
    pub scan_correlation: Option<f64>,
}

impl PhoneMaps {
    pub fn new(
        plan: FloorPlan,
        wifi: WifiMap,
        magnetic: Option<MagneticMap>,
        walkable: Option<crate::field::walkable::WalkableGrid>,
    ) -> PhoneMaps {
        let clearance = Clearance::new(&plan);
        let wall_directions = wall_directions(&plan);
        let magnitude = magnetic.as_ref().and_then(MagnitudeLevels::of);
        // The surveys' cells and the plan's open space: a corridor no survey walked is as
        // walkable as one they did; the prior weighs against shop interiors nobody crossed.
        let walkable = walkable.map(|mut w| {
            w.add_open_space(&plan);
            w
        });
        PhoneMaps {
            plan,
            wifi,
            magnetic,
            walkable,
            clearance,
            magnitude,
            wall_directions,
            scan_correlation: None,
        }
    }

    /// The same maps with the scan correlation their surveys measured (ignored unless
    /// finite and in [0, 1)).
    pub fn with_scan_correlation(mut self, rho: Option<f64>) -> PhoneMaps {
        self.scan_correlation = rho.filter(|r| (0.0..1.0).contains(r));
        self
    }

    /// The maps of a decoded bundle, with the scan correlation its surveys measured.
    pub fn from_bundle(b: crate::bundle::MapBundle) -> PhoneMaps {
        PhoneMaps::new(b.plan, b.wifi, b.magnetic, b.walkable)
            .with_scan_correlation(b.provenance.wifi_scan_correlation)
    }

    /// Maps learned from survey walks with the default settings, in one thread: Wi-Fi
    /// fields, the magnetic map and the walkable grid ([`crate::bundle::build::build_maps`]).
    /// `None` when no survey has two waypoints.
    pub fn from_surveys(plan: FloorPlan, surveys: &[&[SensorEvent]]) -> Option<PhoneMaps> {
        use crate::bundle::build::{MapBuildOptions, build_maps};
        let built = build_maps(
            surveys,
            &plan,
            &MapBuildOptions::default(),
            &crate::exec::Sequential,
            &crate::exec::Silent,
        );
        built.ok().map(|m| m.into_phone_maps(plan))
    }

    /// [`FloorPlan::is_inside`], the same answer: from the clearance grid away from the walls,
    /// by the plan's own test near them (its cost grows with the outline's vertices; a global
    /// start tests tens of thousands of candidate points).
    #[inline]
    pub fn is_inside(&self, p: Vec2) -> bool {
        self.clearance.inside(p).unwrap_or_else(|| self.plan.is_inside(p))
    }

    /// The wall tests of a move, skipped when the move is shorter than the sum of its two
    /// end points' clearances: a wall touching the segment at w would be at least c(p) from
    /// p and c(q) from q, and |p − w| + |w − q| = |p − q|. Most steps cost two look-ups; only
    /// moves that brush a wall take the exact test.
    #[inline]
    pub fn check_move(&self, p: Vec2, q: Vec2) -> (bool, usize) {
        let d2 = (q.x - p.x) * (q.x - p.x) + (q.y - p.y) * (q.y - p.y);
        let c = self.clearance.at(p);
        if c > 0.0 && d2 < c * c {
            return (false, 0);
        }
        let c = c.max(0.0) + self.clearance.at(q).max(0.0);
        if c > 0.0 && d2 < c * c {
            return (false, 0);
        }
        if let Some(r) = self.clearance.check_move_near(&self.plan, p, q, d2) {
            return r;
        }
        self.plan.check_move(p, q)
    }
}

/// The magnetic magnitude's mean and deviation levels side by side, one pair per node (as
/// f32, exact for the u16 and u8 levels): the motion pass's look-up at every step of every
/// particle reads one array and converts nothing, and gives
/// [`MagneticMap::magnitude`]'s values bit for bit.
#[derive(Debug, Clone)]
struct MagnitudeLevels {
    spec: crate::field::grid::GridSpec,
    levels: Vec<[f32; 2]>,
    /// Value = offset + step · level, of the mean and of the deviation.
    mean: (f32, f32),
    std: (f32, f32),
    noise_var: f64,
}

impl MagnitudeLevels {
    /// `None` when the mean and deviation grids do not share one spec (then the map's own
    /// look-up serves).
    fn of(m: &MagneticMap) -> Option<MagnitudeLevels> {
        let c = &m.components[3];
        let ok = c.mean.spec == c.std.spec && c.mean.is_consistent() && c.std.is_consistent();
        ok.then(|| MagnitudeLevels {
            spec: c.mean.spec,
            levels: c.mean.data.iter().zip(&c.std.data).map(|(a, b)| [a.level(), b.level()]).collect(),
            mean: (c.mean.offset, c.mean.step),
            std: (c.std.offset, c.std.step),
            noise_var: c.hyper.noise_var,
        })
    }

    /// The field magnitude (µT) and the variance of one reading of it (µT²) at `p`.
    #[inline]
    fn at(&self, p: Vec2) -> (f64, f64) {
        let (idx, w) = self.spec.bilinear(p);
        let v = &self.levels;
        let (a, b, c, d) = (v[idx[0]], v[idx[1]], v[idx[2]], v[idx[3]]);
        let lm = w[0] * a[0] + w[1] * b[0] + w[2] * c[0] + w[3] * d[0];
        let ls = w[0] * a[1] + w[1] * b[1] + w[2] * c[1] + w[3] * d[1];
        let s = (self.std.0 + self.std.1 * ls) as f64;
        ((self.mean.0 + self.mean.1 * lm) as f64, s * s + self.noise_var)
    }
}

/// Bins of [`wall_directions`] over 180°.
pub const WALL_DIRECTION_BINS: usize = 180;

/// The length-weighted share of a plan's walls per direction modulo 180° (sums to 1; all
/// zero without walls).
pub fn wall_directions(plan: &FloorPlan) -> Vec<f64> {
    let mut h = alloc::vec![0.0; WALL_DIRECTION_BINS];
    let mut total = 0.0;
    for w in plan.walls() {
        let d = w.segment.b - w.segment.a;
        let len = libm::sqrt(d.x * d.x + d.y * d.y);
        if len > 0.0 {
            h[direction_bin(d.y, d.x)] += len;
            total += len;
        }
    }
    if total > 0.0 {
        h.iter_mut().for_each(|v| *v /= total);
    }
    h
}

/// The bin of direction (x, y) modulo 180° among [`WALL_DIRECTION_BINS`].
#[inline]
fn direction_bin(y: f64, x: f64) -> usize {
    let mut a = fast_atan2(y, x);
    if a < 0.0 {
        a += core::f64::consts::PI;
    }
    ((a * (WALL_DIRECTION_BINS as f64 / core::f64::consts::PI)) as usize).min(WALL_DIRECTION_BINS - 1)
}

/// atan2 to about 1.2e-5 rad: octant reduction and the polynomial of Abramowitz & Stegun
/// 4.4.49 for atan on [0, 1] (a table look-up does not need libm's last digits).
#[inline]
fn fast_atan2(y: f64, x: f64) -> f64 {
    use core::f64::consts::{FRAC_PI_2, PI};
    let (ax, ay) = (x.abs(), y.abs());
    let (mn, mx) = if ax < ay { (ax, ay) } else { (ay, ax) };
    // Zero (or NaN) length: no direction.
    if mx.is_nan() || mx <= 0.0 {
        return 0.0;
    }
    let a = mn / mx;
    let s = a * a;
    let mut r =
        a * (0.999_866_0 + s * (-0.330_299_5 + s * (0.180_141_0 + s * (-0.085_133_0 + s * 0.020_835_1))));
    if ay > ax {
        r = FRAC_PI_2 - r;
    }
    if x < 0.0 {
        r = PI - r;
    }
    if y < 0.0 { -r } else { r }
}

/// The wall-direction prior of a straight step: τ·ln((1 − ε) + ε·π·p(θ)) per direction bin,
/// p the walls' direction density smoothed by a wrapped Gaussian of σ (mod 180°).
#[derive(Debug, Clone)]
struct DirectionPrior {
    table: Vec<f64>,
}

impl DirectionPrior {
    fn new(cfg: &PhoneConfig, walls: &[f64]) -> DirectionPrior {
        let n = walls.len().max(1);
        let eps = if cfg.direction_weight.is_finite() { cfg.direction_weight.clamp(0.0, 1.0) } else { 0.0 };
        let temper = if cfg.direction_temper.is_finite() { cfg.direction_temper.max(0.0) } else { 0.0 };
        let sigma = if cfg.direction_kernel_rad.is_finite() {
            cfg.direction_kernel_rad.clamp(0.01, 1.0)
        } else {
            0.125
        };
        let bin = core::f64::consts::PI / n as f64;
        let total: f64 = walls.iter().sum();
        // The wrapped kernel depends on the bins' difference i − j alone: one value per
        // difference (2n − 1 of them) instead of one per pair of bins (n²: the 180² · 3
        // exponentials made a new localizer cost 7 % of the test walks' filter time).
        let kernel: Vec<f64> = (0..2 * n - 1)
            .map(|e| {
                let d = (e as f64 - (n - 1) as f64) * bin;
                // Wrapped over ±1 period of 180°.
                (-1..=1)
                    .map(|m| {
                        let x = d + m as f64 * core::f64::consts::PI;
                        libm::exp(-0.5 * x * x / (sigma * sigma))
                    })
                    .sum()
            })
            .collect();
        let table = (0..n)
            .map(|i| {
                // Density relative to uniform: Σ_j share_j · kernel(i − j) / (1/π).
                let dens: f64 = if total > 0.0 {
                    walls
                        .iter()
                        .enumerate()
                        .filter(|(_, w)| **w > 0.0)
                        .map(|(j, w)| {
                            let k = kernel[i + n - 1 - j];
                            w / total * k / (sigma * libm::sqrt(2.0 * core::f64::consts::PI))
                        })
                        .sum::<f64>()
                        * core::f64::consts::PI
                } else {
                    1.0
                };
                temper * libm::log((1.0 - eps) + eps * dens)
            })
            .collect();
        DirectionPrior { table }
    }

    /// The prior's log-weight of heading `h` (rad, any turn): its bin modulo 180°, taken from
    /// the angle itself (no arctangent of its sine and cosine).
    #[inline]
    fn log_weight(&self, h: f64) -> f64 {
        use core::f64::consts::PI;
        let a = h - PI * crate::math::floor(h * (1.0 / PI));
        let bin = (a * (self.table.len() as f64 / PI)) as usize;
        self.table[bin.min(self.table.len() - 1)]
    }
}

/// The distance from each 0.5 m cell's centre to the nearest wall (any kind), capped at
/// [`Clearance::CAP_M`]; a point's clearance is bounded below by its cell's distance minus
/// its own distance from the centre (triangle inequality; 0 outside the plan's bounds).
///
/// Each cell also lists the walls within [`Clearance::NEAR_M`] of its square (compressed
/// rows), so the exact test of a move no longer than that visits only those walls, without
/// walking the plan's wall index.
#[derive(Debug, Clone)]
struct Clearance {
    origin: Vec2,
    nx: usize,
    /// The grid's columns and rows as floats (the look-up's bounds test).
    size: (f64, f64),
    d: Vec<f32>,
    /// `near[near_start[c]..near_start[c + 1]]`: the walls (indices into the plan's walls)
    /// within `NEAR_M` of cell `c`; empty `near_start` when the lists were not built.
    near_start: Vec<u32>,
    near: Vec<u32>,
    /// Per cell, whether its centre lies inside the plan's outline
    /// ([`FloorPlan::is_inside`], to the bit); empty when the grid was not built.
    inside: Vec<bool>,
}

impl Clearance {
    const CELL_M: f64 = 0.5;
    /// The clearance's cap (m): beyond two gathered steps with their noise (moves up to
    /// twice as long still pass on their two end points' clearances).
    const CAP_M: f64 = 3.0;
    /// Grids beyond this many cells are not built (every move is then tested).
    const MAX_CELLS: usize = 4_000_000;

    fn new(plan: &FloorPlan) -> Clearance {
        let b = plan.bounds();
        let cell = Self::CELL_M;
        let (nx, ny) = if b.is_empty() {
            (0, 0)
        } else {
            ((libm::ceil(b.width() / cell) as usize).max(1), (libm::ceil(b.height() / cell) as usize).max(1))
        };
        if nx.saturating_mul(ny) > Self::MAX_CELLS || nx == 0 {
            return Clearance {
                origin: Vec2::default(),
                nx: 0,
                size: (0.0, 0.0),
                d: Vec::new(),
                near_start: Vec::new(),
                near: Vec::new(),
                inside: Vec::new(),
            };
        }
        // Each wall lowers the cells within the cap of it (a cell farther from every wall
        // keeps the cap, a lower bound of its distance): a walk over the walls' surroundings
        // instead of a nearest-wall query per cell.
        let mut dist = alloc::vec![Self::CAP_M; nx * ny];
        Self::visit_near(plan, b.min, cell, (nx, ny), Self::CAP_M, &mut |c, _, d| {
            if d < dist[c] {
                dist[c] = d;
            }
        });
        // Rounded down a millimetre so that the f32 never exceeds the distance.
        let d = dist.iter().map(|&d| (d - 1e-3).max(0.0) as f32).collect();
        let (near_start, near) = Self::near_lists(plan, b.min, cell, nx, ny);
        let inside = Self::inside_centres(plan, b.min, cell, nx, ny);
        Clearance { origin: b.min, nx, size: (nx as f64, ny as f64), d, near_start, near, inside }
    }

    /// Per cell, [`FloorPlan::is_inside`] at its centre, to the bit: row by row, each outline
    /// polygon's [`fill_row`](crate::geometry::Polygon::fill_row) (one pass over its edges per
    /// row instead of a full ring test per centre), as the walkable grid's open space is found.
    fn inside_centres(plan: &FloorPlan, origin: Vec2, cell: f64, nx: usize, ny: usize) -> Vec<bool> {
        let mut inside = alloc::vec![false; nx * ny];
        let mut crossings = Vec::new();
        for (iy, row) in inside.chunks_exact_mut(nx.max(1)).enumerate() {
            let y = origin.y + (iy as f64 + 0.5) * cell;
            for poly in &plan.outline {
                poly.fill_row(y, origin.x, cell, &mut crossings, row);
            }
        }
        inside
    }

    /// Moves up to this long (m) are tested against their start cell's wall list: two
    /// gathered steps ([`PhoneConfig::steps_per_update`]) with the noise (1.5 m sent a share
    /// of them to the wall index: 51.3 against 50.6 M instructions on a site1/F1 walk).
    const NEAR_M: f64 = 2.0;
    /// Beyond this many list entries (16 MB) the lists are not built (moves use the wall
    /// index); site1/F1's 1 008 walls need 189 000 over 169 000 cells (137 000 within 1.5 m).
    const MAX_NEAR: usize = 1 << 22;

    /// Per cell, the walls within `NEAR_M` of any point of it: a wall is listed when its
    /// distance from the cell's centre is at most `NEAR_M` plus the half-diagonal (a point of
    /// the cell is within the half-diagonal of the centre). Two passes: count, then fill.
    fn near_lists(plan: &FloorPlan, origin: Vec2, cell: f64, nx: usize, ny: usize) -> (Vec<u32>, Vec<u32>) {
        let reach = Self::NEAR_M + 0.5 * core::f64::consts::SQRT_2 * cell + 1e-9;
        let visit = |f: &mut dyn FnMut(usize, u32)| {
            Self::visit_near(plan, origin, cell, (nx, ny), reach, &mut |c, i, _| f(c, i));
        };
        let mut start = alloc::vec![0u32; nx * ny + 1];
        let mut total = 0usize;
        visit(&mut |c, _| {
            start[c + 1] += 1;
            total += 1;
        });
        if total > Self::MAX_NEAR || plan.walls().len() > u32::MAX as usize {
            return (Vec::new(), Vec::new());
        }
        for c in 0..nx * ny {
            start[c + 1] += start[c];
        }
        let mut fill: Vec<u32> = start[..nx * ny].to_vec();
        let mut near = alloc::vec![0u32; total];
        visit(&mut |c, i| {
            near[fill[c] as usize] = i;
            fill[c] += 1;
        });
        (start, near)
    }

    /// Calls `f(cell, wall, distance)` for every cell of the grid (`n` columns and rows of
    /// `cell` m from `origin`) whose centre lies within `reach` of a wall, wall by wall.
    fn visit_near(
        plan: &FloorPlan,
        origin: Vec2,
        cell: f64,
        n: (usize, usize),
        reach: f64,
        f: &mut dyn FnMut(usize, u32, f64),
    ) {
        let span = |lo: f64, hi: f64, o: f64, n: usize| {
            let g = |v: f64| ((v - o) / cell).clamp(0.0, n as f64 - 1.0) as usize;
            (g(lo - reach), g(hi + reach))
        };
        for (i, w) in plan.walls().iter().enumerate() {
            let s = &w.segment;
            let (x0, x1) = span(s.a.x.min(s.b.x), s.a.x.max(s.b.x), origin.x, n.0);
            let (y0, y1) = span(s.a.y.min(s.b.y), s.a.y.max(s.b.y), origin.y, n.1);
            for iy in y0..=y1 {
                for ix in x0..=x1 {
                    let c =
                        Vec2::new(origin.x + (ix as f64 + 0.5) * cell, origin.y + (iy as f64 + 0.5) * cell);
                    let d = s.distance_to(c);
                    if d <= reach {
                        f(iy * n.0 + ix, i as u32, d);
                    }
                }
            }
        }
    }

    /// The exact wall test of `p → q` against `p`'s cell's list — whether it touches a hard
    /// wall and how many soft walls it touches, by [`FloorPlan::check_move`]'s rule — or
    /// `None` when the move is too long for the lists or starts outside them.
    #[inline]
    fn check_move_near(&self, plan: &FloorPlan, p: Vec2, q: Vec2, d2: f64) -> Option<(bool, usize)> {
        if self.near_start.is_empty() || d2 > Self::NEAR_M * Self::NEAR_M {
            return None;
        }
        let (_, c) = self.grid_coords(p)?;
        let (a, b) = (self.near_start[c] as usize, self.near_start[c + 1] as usize);
        let step = crate::geometry::Segment::new(p, q);
        let reach = step.bounds();
        let walls = plan.walls();
        let mut contacts = crate::geometry::WallContacts::default();
        // The box test first, inline: most listed walls are nowhere near a short step.
        let hard = self.near[a..b].iter().any(|&i| {
            walls.get(i as usize).is_some_and(|w| w.segment.box_meets(&reach))
                && contacts.touch(walls, i as usize, &step)
        });
        Some((hard, contacts.soft()))
    }

    /// Where `p` lies in its cell (grid units from the cell's corner) and the cell's index,
    /// when it lies on the grid (a product by the reciprocal, exact for the 0.5 m cell).
    #[inline]
    fn grid_coords(&self, p: Vec2) -> Option<((f64, f64), usize)> {
        let inv = 1.0 / Self::CELL_M;
        let (gx, gy) = ((p.x - self.origin.x) * inv, (p.y - self.origin.y) * inv);
        // For gx ≥ 0, gx < nx is trunc(gx) < nx (nx is an integer); NaN fails `>=`.
        if !(gx >= 0.0 && gy >= 0.0 && gx < self.size.0 && gy < self.size.1) {
            return None;
        }
        // In range (the grid has at most `MAX_CELLS` cells), so the truncations are exact.
        let (ix, iy) = (gx as u32, gy as u32);
        Some(((gx - f64::from(ix), gy - f64::from(iy)), iy as usize * self.nx + ix as usize))
    }

    /// A lower bound of the distance from `p` to the nearest wall (0: unknown).
    #[inline]
    fn at(&self, p: Vec2) -> f64 {
        self.at_cell(p).map_or(0.0, |(d, _)| d)
    }

    /// [`at`](Self::at) and `p`'s cell, when `p` lies on the grid.
    #[inline]
    fn at_cell(&self, p: Vec2) -> Option<(f64, usize)> {
        let ((fx, fy), c) = self.grid_coords(p)?;
        let cell = Self::CELL_M;
        let (dx, dy) = ((fx - 0.5).abs() * cell, (fy - 0.5).abs() * cell);
        // |(dx, dy)| ≤ max + (√2 − 1)·min (within 8 %, no square root): the bound stays a
        // lower bound, and a looser one only sends a move to the exact wall test.
        Some((self.d[c] as f64 - (dx.max(dy) + 0.414_213_6 * dx.min(dy)), c))
    }

    /// Whether `p` lies inside the plan's outline, when the grid can tell: where no wall
    /// lies within `p`'s distance of its cell's centre (a positive [`at`](Self::at)), no
    /// outline edge separates the two, and `p` is inside exactly when the centre is. `None`
    /// near the walls, off the grid and for a grid not built.
    #[inline]
    fn inside(&self, p: Vec2) -> Option<bool> {
        let (d, c) = self.at_cell(p)?;
        if d > 0.0 { self.inside.get(c).copied() } else { None }
    }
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
    cal: Calibration,
    pf: Option<ParticleFilter<Particle>>,
    /// Recent particle positions (time, positions), for Wi-Fi readings placed at `last_seen`.
    history: VecDeque<HistoryEntry>,
    /// A buffer for reordering history entries.
    spare: Vec<Vec2>,
    /// The motion pass's moves between its two passes (each live particle's end point and
    /// heading error), kept to reuse the allocation.
    moves: Vec<(Vec2, f64)>,
    scan_times: VecDeque<TimeNs>,
    prev_scan_t: Option<TimeNs>,
    last_step_t: Option<TimeNs>,
    /// The last step headings of the odometry (for the straight-walking test).
    recent_headings: VecDeque<f64>,
    /// The wall-direction prior's log-weight per heading bin.
    direction_prior: DirectionPrior,
    /// Latest valid IMU sample time (the clock Wi-Fi scans are checked against).
    last_imu_t: Option<TimeNs>,
    mag_sum: f64,
    mag_n: u32,
    last: Option<PositionEstimate>,
    /// Steps not yet applied to the cloud ([`PhoneConfig::steps_per_update`]).
    pending: PendingSteps,
    /// The cloud's last estimate and its mean heading bias and stride scale: where the
    /// gathered steps are added to for the estimate between motion updates.
    base: Option<(PositionEstimate, f64, f64)>,
    stats: PhoneStats,
    init_rng: FilterRng,
}

/// One gathered step: its time, the stretch's displacement up to it (after the survey
/// calibration, before each particle's heading bias and stride scale), the mean magnetometer
/// magnitude over it, and the variance of its white translational noise.
#[derive(Debug, Clone, Copy, Default)]
struct PendingStep {
    t: TimeNs,
    cum: Vec2,
    mag: Option<f64>,
    noise_var: f64,
    /// The step's heading when it is straight (the wall-direction prior's), else `None`.
    straight: Option<f64>,
}

/// The steps gathered since the cloud last moved.
#[derive(Debug, Clone, Default)]
struct PendingSteps {
    steps: [PendingStep; MAX_STEPS_PER_UPDATE],
    n: usize,
}

impl PendingSteps {
    /// The gathered steps' summed displacement (zero without steps).
    fn displacement(&self) -> Vec2 {
        self.n.checked_sub(1).map_or(Vec2::default(), |i| self.steps[i].cum)
    }
}

/// The Wi-Fi lattice's cell (m): the setting when it is usable, else 1 m.
fn lattice_cell(cell_m: f64) -> f64 {
    if cell_m.is_finite() && cell_m >= 0.1 { cell_m } else { 1.0 }
}

/// The lattice cell holding `p` (integer coordinates: p lies in [k, k + 1)·cell; a product
/// by the reciprocal, exact for the default 2 m cell).
#[inline]
fn lattice_key(p: Vec2, cell: f64) -> (i64, i64) {
    lattice_coords(p, 1.0 / cell).0
}

/// [`lattice_key`] from the cell's reciprocal, with `p`'s position inside the cell (0..1 each).
#[inline]
fn lattice_coords(p: Vec2, inv: f64) -> ((i64, i64), (f64, f64)) {
    let (gx, gy) = (p.x * inv, p.y * inv);
    let (kx, ky) = (floor_key(gx), floor_key(gy));
    ((kx, ky), (gx - kx as f64, gy - ky as f64))
}

/// The lattice node id held in `slot` of an index; a slot not met yet (`u32::MAX`) gets the
/// next id, and the node's position (`at`) is appended to `centres`.
#[inline]
fn node_id(slot: &mut u32, centres: &mut Vec<Vec2>, at: impl FnOnce() -> Vec2) -> u32 {
    if *slot == u32::MAX {
        *slot = centres.len() as u32;
        centres.push(at());
    }
    *slot
}

/// ⌊x⌋ as an integer, saturating (NaN: 0) — `floor(x) as i64` without the float floor.
#[inline]
fn floor_key(x: f64) -> i64 {
    let t = x as i64;
    t.saturating_sub(((t as f64) > x) as i64)
}

/// The point at `k + shift` (in cells): the cell's corner node (shift 0) or centre (0.5).
#[inline]
fn lattice_point(k: (i64, i64), cell: f64, shift: f64) -> Vec2 {
    Vec2::new((k.0 as f64 + shift) * cell, (k.1 as f64 + shift) * cell)
}

/// Where a scan's likelihood is evaluated: on the nodes of a lattice of `wifi_cell_m`, and
/// each particle's value interpolated bilinearly from the four nodes around it (or, with
/// `bilinear` off, the centre of its cell). The maps' mean grids are 2 m, so a 2 m lattice
/// loses little and costs a quarter of a 1 m one.
#[derive(Debug, Default, Clone)]
struct Cells {
    /// Per particle: its cell's node (the lower-left one with `bilinear`).
    node: Vec<u32>,
    /// With `bilinear` only, per particle: the other three nodes (+x, +y, +x+y) and the four
    /// weights; empty otherwise (a particle's value is its one node's).
    corners: Vec<([u32; 3], [f64; 4])>,
    /// The nodes' positions, in the order the particles first reach them.
    centres: Vec<Vec2>,
}

impl Cells {
    /// A dense index over the cloud's bounding box when it is small (the usual case), a
    /// sorted map otherwise.
    fn of(pos: &[Vec2], cell: f64, bilinear: bool) -> Cells {
        let cell = lattice_cell(cell);
        if !bilinear && let Some(out) = Self::of_centres(pos, cell) {
            return out;
        }
        Self::of_any(pos, cell, bilinear)
    }

    /// [`of`](Self::of) for any cloud and either look-up.
    fn of_any(pos: &[Vec2], cell: f64, bilinear: bool) -> Cells {
        // Lattice coordinates of a position: nodes at multiples of `cell` (bilinear), cell
        // centres otherwise.
        let shift = if bilinear { 0.0 } else { 0.5 };
        let inv = 1.0 / cell;
        let node = |k: (i64, i64)| lattice_point(k, cell, shift);
        let mut out = Cells {
            node: Vec::with_capacity(pos.len()),
            corners: Vec::with_capacity(if bilinear { pos.len() } else { 0 }),
            centres: Vec::new(),
        };
        // Each particle's cell (its lower-left node, as `lattice_key` finds it for the scans'
        // other look-ups), once; its position inside the cell is found again where the
        // bilinear weights need it.
        let keys: Vec<(i64, i64)> = pos.iter().map(|p| lattice_coords(*p, inv).0).collect();
        let (mut lo, mut hi) = ((i64::MAX, i64::MAX), (i64::MIN, i64::MIN));
        for k in &keys {
            lo = (lo.0.min(k.0), lo.1.min(k.1));
            hi = (hi.0.max(k.0.saturating_add(1)), hi.1.max(k.1.saturating_add(1)));
        }
        let (w, h) =
            (hi.0.saturating_sub(lo.0).saturating_add(1), hi.1.saturating_sub(lo.1).saturating_add(1));
        // Node ids (u32::MAX: not met yet): dense over the bounding box when it is small.
        // (Only when no key saturated — absurd coordinates from corrupt input — so that a
        // corner, key + 1, is inside the box.)
        let small = w > 0 && h > 0 && w.saturating_mul(h) <= 65_536 && hi.0 < i64::MAX && hi.1 < i64::MAX;
        let mut dense = (!pos.is_empty() && small).then(|| alloc::vec![u32::MAX; (w * h) as usize]);
        if let (Some(ids), false) = (&mut dense, bilinear) {
            // The usual case, one node per particle from the dense index.
            for &k in &keys {
                let slot = &mut ids[((k.1 - lo.1) * w + (k.0 - lo.0)) as usize];
                out.node.push(node_id(slot, &mut out.centres, || node(k)));
            }
            return out;
        }
        let mut sparse: BTreeMap<(i64, i64), u32> = BTreeMap::new();
        // The four corners in order: the cell's node, then +x, +y, +x+y.
        let step = [(0, 0), (1, 0), (0, 1), (1, 1)];
        let used = if bilinear { 4 } else { 1 };
        for (p, &k) in pos.iter().zip(&keys) {
            let mut idx = [0u32; 4];
            match &mut dense {
                Some(ids) => {
                    // Inside the bounding box: the corners are cells +1, +w and +w+1 away.
                    let base = ((k.1 - lo.1) * w + (k.0 - lo.0)) as usize;
                    let wu = w as usize;
                    for (i, (d, o)) in step.iter().zip([0, 1, wu, wu + 1]).take(used).enumerate() {
                        idx[i] =
                            node_id(&mut ids[base + o], &mut out.centres, || node((k.0 + d.0, k.1 + d.1)));
                    }
                }
                None => {
                    for (i, d) in step.iter().take(used).enumerate() {
                        // Saturating: absurd coordinates (corrupt input) must not overflow.
                        let c = (k.0.saturating_add(d.0), k.1.saturating_add(d.1));
                        idx[i] = node_id(sparse.entry(c).or_insert(u32::MAX), &mut out.centres, || node(c));
                    }
                }
            }
            out.node.push(idx[0]);
            if bilinear {
                let (u, v) = lattice_coords(*p, inv).1;
                let ws = [(1.0 - u) * (1.0 - v), u * (1.0 - v), (1.0 - u) * v, u * v];
                out.corners.push(([idx[1], idx[2], idx[3]], ws));
            }
        }
        out
    }

    /// [`of`](Self::of) without interpolation, for the usual cloud: every coordinate within
    /// a billion cells of the origin and a bounding box of at most 65 536 cells (else
    /// `None`). The same nodes in the same order, from 32-bit keys found with the box in one
    /// pass (no saturating arithmetic: nothing can overflow in that range).
    fn of_centres(pos: &[Vec2], cell: f64) -> Option<Cells> {
        const LIMIT: f64 = 1e9;
        let inv = 1.0 / cell;
        // floor(g) for |g| < 1e9 (the truncation is exact there).
        let floor = |g: f64| {
            let t = g as i32;
            t - (f64::from(t) > g) as i32
        };
        let mut keys: Vec<(i32, i32)> = Vec::with_capacity(pos.len());
        let (mut lo, mut hi) = ((i32::MAX, i32::MAX), (i32::MIN, i32::MIN));
        for p in pos {
            let (gx, gy) = (p.x * inv, p.y * inv);
            // (NaN fails too.)
            if !(gx.abs() < LIMIT && gy.abs() < LIMIT) {
                return None;
            }
            let k = (floor(gx), floor(gy));
            lo = (lo.0.min(k.0), lo.1.min(k.1));
            hi = (hi.0.max(k.0), hi.1.max(k.1));
            keys.push(k);
        }
        if keys.is_empty() {
            return None;
        }
        // (Spans below 2·10⁹: no overflow.)
        let (w, h) = ((hi.0 - lo.0) as usize + 1, (hi.1 - lo.1) as usize + 1);
        if w.saturating_mul(h) > 65_536 {
            return None;
        }
        let mut ids = alloc::vec![u32::MAX; w * h];
        let mut out = Cells { node: Vec::with_capacity(pos.len()), corners: Vec::new(), centres: Vec::new() };
        for &(kx, ky) in &keys {
            let slot = &mut ids[(ky - lo.1) as usize * w + (kx - lo.0) as usize];
            let k = (i64::from(kx), i64::from(ky));
            out.node.push(node_id(slot, &mut out.centres, || lattice_point(k, cell, 0.5)));
        }
        Some(out)
    }

    /// Adds each particle's interpolated share of `per_node` to `ll`.
    fn spread(&self, per_node: &[f64], ll: &mut [f64]) {
        if self.corners.is_empty() {
            for (l, &i) in ll.iter_mut().zip(&self.node) {
                *l += per_node[i as usize];
            }
            return;
        }
        for ((l, &i), (idx, w)) in ll.iter_mut().zip(&self.node).zip(&self.corners) {
            *l += w[0] * per_node[i as usize]
                + w[1] * per_node[idx[0] as usize]
                + w[2] * per_node[idx[1] as usize]
                + w[3] * per_node[idx[2] as usize];
        }
    }
}

/// Points as a lattice: their distinct x and y coordinates (sorted) and each point's pair of
/// indices into them — how a scan's cell centres (columns and rows of the Wi-Fi lattice) are
/// handed to [`WifiField::predict_lattice`](crate::field::wifi::WifiField::predict_lattice).
#[derive(Debug, Default)]
struct Lattice {
    xs: Vec<f64>,
    ys: Vec<f64>,
    at: Vec<(u32, u32)>,
}

impl Lattice {
    fn of(&mut self, points: &[Vec2]) {
        let axis = |v: &mut Vec<f64>, get: fn(&Vec2) -> f64| {
            v.clear();
            v.extend(points.iter().map(get));
            v.sort_by(f64::total_cmp);
            v.dedup_by(|a, b| a.total_cmp(b).is_eq());
        };
        axis(&mut self.xs, |p| p.x);
        axis(&mut self.ys, |p| p.y);
        let index = |v: &[f64], c: f64| v.binary_search_by(|a| a.total_cmp(&c)).unwrap_or(0) as u32;
        self.at.clear();
        self.at.extend(points.iter().map(|p| (index(&self.xs, p.x), index(&self.ys, p.y))));
    }
}

/// The particles' positions at one time, and their cells once a Wi-Fi reading needed them.
#[derive(Debug)]
struct HistoryEntry {
    t: TimeNs,
    pos: Vec<Vec2>,
    cells: Option<Cells>,
}

/// Reorders each history entry's positions after a resampling (particle j drew from
/// `ancestors[j]`); an entry's cells are dropped (found again if a reading needs them).
fn follow_lineage(history: &mut VecDeque<HistoryEntry>, ancestors: &[u32], spare: &mut Vec<Vec2>) {
    for e in history.iter_mut() {
        if e.pos.len() != ancestors.len() {
            continue;
        }
        spare.clear();
        spare.extend(ancestors.iter().map(|&a| e.pos[a as usize]));
        core::mem::swap(&mut e.pos, spare);
        e.cells = None;
    }
}

/// An injected particle has no past: each history entry's position of the `replaced` ones
/// becomes their present one (`now`), so a later reading from before now scores them where
/// they are; the entries' cells are dropped.
fn forget_past(history: &mut VecDeque<HistoryEntry>, replaced: &[u32], now: &[Particle]) {
    for e in history.iter_mut() {
        for &i in replaced {
            if let (Some(slot), Some(q)) = (e.pos.get_mut(i as usize), now.get(i as usize)) {
                *slot = q.p;
            }
        }
        e.cells = None;
    }
}

/// How long the position history reaches back (Wi-Fi cache ages beyond are placed at the
/// oldest entry).
const HISTORY_NS: TimeNs = 20_000_000_000;

impl PhoneLocalizer {
    /// A localizer with the step model `model` (cadence weight of the step length; stride
    /// scale and heading offset applied to every step).
    pub fn new(maps: Arc<PhoneMaps>, cfg: PhoneConfig, model: &StepModel) -> Self {
        use rand::SeedableRng;
        let (gait, cal) = (model.gait(), model.calibration());
        let direction_prior = DirectionPrior::new(&cfg, &maps.wall_directions);
        PhoneLocalizer {
            cfg,
            maps,
            odo: GaitOdometry::new(
                gait,
                OrientationConfig { tilt_walk: cfg.tilt_noise, ..OrientationConfig::default() },
            ),
            cal,
            pf: None,
            history: VecDeque::new(),
            spare: Vec::new(),
            moves: Vec::new(),
            scan_times: VecDeque::new(),
            prev_scan_t: None,
            last_step_t: None,
            recent_headings: VecDeque::new(),
            direction_prior,
            last_imu_t: None,
            mag_sum: 0.0,
            mag_n: 0,
            last: None,
            pending: PendingSteps::default(),
            base: None,
            stats: PhoneStats::default(),
            init_rng: FilterRng::seed_from_u64(cfg.seed ^ 0x005E_ED0F_1A17),
        }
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

    /// Starts (or restarts) tracking at a known position with `sigma_m` spread.
    pub fn set_position(&mut self, t_ns: TimeNs, p: Vec2, sigma_m: f64) {
        let n = self.cfg.particles.max(1);
        let sigma = if sigma_m.is_finite() && sigma_m > 0.0 { sigma_m } else { self.cfg.start_sigma_m };
        let cfg = self.cfg;
        let maps = &self.maps;
        let b = maps.plan.bounds();
        let near = Vec2::new(p.x.clamp(b.min.x, b.max.x), p.y.clamp(b.min.y, b.max.y));
        let reach = (0.25 * (b.max - b.min).norm()).max(sigma);
        let rng = &mut self.init_rng;
        let particles: Vec<Particle> = (0..n)
            .map(|_| {
                // Twenty draws at σ. A start outside the plan or in a wall (a tap beside the
                // outline, an estimate carried out of it) then draws around its nearest point
                // of the plan's box, widening by a quarter per try up to a quarter of the box's
                // diagonal, so that the cloud starts in the nearest free space instead of
                // where no move can enter the plan.
                let mut q = p;
                let (mut s, mut c) = (sigma, p);
                for k in 0..120 {
                    if k >= 20 {
                        (s, c) = ((s * 1.25).min(reach), near);
                    }
                    q = c + Vec2::new(s * gauss(rng), s * gauss(rng));
                    if maps.is_inside(q) {
                        break;
                    }
                }
                Particle {
                    p: q,
                    heading_bias: cfg.bias_init_rad * gauss(rng),
                    scale: 1.0 + cfg.scale_init * gauss(rng),
                }
            })
            .collect();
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
        self.pending.n = 0;
    }

    fn record(&mut self, t: TimeNs) {
        if let Some(pf) = &self.pf {
            // Entries no later reading can use are dropped: those before the one that covers
            // the last scan (a later scan's readings are fresh only after it; they need not
            // follow the lineage either) and those beyond the history's reach. The last one
            // dropped lends its buffer.
            let stale = self
                .prev_scan_t
                .map_or(0, |ps| self.history.partition_point(|h| h.t <= ps).saturating_sub(1));
            let aged = self.history.iter().take_while(|h| t.saturating_sub(h.t) > HISTORY_NS).count();
            let mut pos = Vec::new();
            for _ in 0..stale.max(aged) {
                if let Some(h) = self.history.pop_front() {
                    pos = h.pos;
                }
            }
            pos.clear();
            pos.extend(pf.particles().iter().map(|q| q.p));
            self.history.push_back(HistoryEntry { t, pos, cells: None });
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
            let (x, y, z) = (m.x as f64, m.y as f64, m.z as f64);
            let n = libm::sqrt(x * x + y * y + z * z);
            self.mag_sum += n;
            self.mag_n += 1;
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
        let cfg = self.cfg;
        let length = length * self.cal.scale;
        let heading = heading + self.cal.heading_offset_rad;
        let per_update = cfg.steps_per_update.clamp(1, MAX_STEPS_PER_UPDATE);
        let dt = self.last_step_t.map_or(0.5, |l| (t.saturating_sub(l) as f64 * 1e-9).clamp(0.0, 5.0));
        self.last_step_t = Some(t);
        let mag = (self.mag_n > 0).then(|| self.mag_sum / self.mag_n as f64);
        (self.mag_sum, self.mag_n) = (0.0, 0);
        // Heuristic drift elimination, generalised: on a straight stretch, headings parallel
        // to the plan's walls are likelier.
        let straight = self.recent_headings.len() >= cfg.straight_window
            && self
                .recent_headings
                .iter()
                .all(|p| crate::math::wrap_angle(heading - p).abs() < cfg.straight_tolerance_rad);
        self.recent_headings.push_back(heading);
        while self.recent_headings.len() > cfg.straight_window {
            self.recent_headings.pop_front();
        }
        let noise = cfg.xy_noise_m + cfg.standing_noise_m * libm::sqrt(dt);
        let pend = &mut self.pending;
        let before = pend.displacement();
        let (sh, ch) = crate::math::sincos(heading);
        pend.steps[pend.n] = PendingStep {
            t,
            cum: before + Vec2::new(length * ch, length * sh),
            mag,
            noise_var: noise * noise,
            straight: straight.then_some(heading),
        };
        pend.n += 1;
        if pend.n >= per_update {
            return self.move_cloud();
        }
        self.carried_estimate(t)
    }

    /// The last estimate carried along by the gathered steps (the cloud's mean heading bias
    /// and stride scale applied to them); where that would cross a hard wall, the cloud
    /// moves now instead (the filter, not a straight line, decides what a wall does).
    fn carried_estimate(&mut self, t: TimeNs) -> Option<PositionEstimate> {
        let Some((base, bias, scale)) = self.base else { return self.move_cloud() };
        let d = self.pending.displacement();
        let (s, c) = crate::math::sincos(bias);
        let e = PositionEstimate {
            t_ns: self.last.map_or(t, |l| l.t_ns.max(t)),
            x_m: base.x_m + scale * (c * d.x - s * d.y),
            y_m: base.y_m + scale * (s * d.x + c * d.y),
            heading_world_rad: self.walking_heading(bias),
            ..base
        };
        if self.maps.check_move(Vec2::new(base.x_m, base.y_m), Vec2::new(e.x_m, e.y_m)).0 {
            return self.move_cloud();
        }
        self.last = Some(e);
        Some(e)
    }

    /// The walking heading: the odometry's, calibrated and turned by a heading bias.
    fn walking_heading(&self, bias: f64) -> Option<f64> {
        self.odo.heading_world_rad().map(|h| crate::math::wrap_angle(h + self.cal.heading_offset_rad + bias))
    }

    /// Moves every particle by the gathered steps (the thesis's three noises plus slow
    /// random walks of heading bias and stride scale, scaled to the number of steps), kills
    /// the moves through hard walls and weights by soft walls, the path prior, the
    /// wall-direction prior and the field magnitude at each step's point.
    /// Returns the moved cloud's estimate (`None` without steps).
    fn move_cloud(&mut self) -> Option<PositionEstimate> {
        let k = self.pending.n;
        if k == 0 {
            return None;
        }
        self.pending.n = 0;
        let steps = self.pending.steps;
        let cfg = self.cfg;
        let maps = Arc::clone(&self.maps);
        let soft_log = libm::log(cfg.soft_wall_penalty.clamp(1e-6, 1.0));
        // The path prior's log weight per walkable-grid level (a level beyond these: 0).
        let path_logs: [f64; crate::field::walkable::WalkableGrid::OPEN as usize + 1] =
            core::array::from_fn(|level| libm::log(cfg.path_prior_weight(level as u8)));
        let path_prior = path_logs.iter().any(|l| *l < 0.0);
        let pf = self.pf.as_mut()?;
        let steps = &steps[..k];
        let d = steps[k - 1].cum;
        // Independent per-step noises over k steps: the walks' and the white noise's
        // variances add up (×k), the heading and length errors of a displacement k times
        // as long average out (÷k).
        let kf = k as f64;
        let sk = libm::sqrt(kf);
        let (bias_sd, scale_sd) = (cfg.bias_walk_rad * sk, cfg.scale_walk * sk);
        let (heading_sd, length_sd) = (cfg.heading_noise_rad / sk, cfg.length_noise / sk);
        let noise = libm::sqrt(steps.iter().map(|s| s.noise_var).sum::<f64>());
        let directions = (cfg.direction_weight > 0.0).then_some(&self.direction_prior);
        let magnitude = maps.magnetic.as_ref().filter(|_| cfg.magnitude_temper > 0.0);
        let levels = maps.magnitude.as_ref();
        // The particles' points at the steps before the last (Wi-Fi readings heard there are
        // scored there); a particle that does not move keeps its place.
        let mut inner: Vec<Vec<Vec2>> =
            (1..k).map(|_| pf.particles().iter().map(|q| q.p).collect()).collect();
        // Two passes over the cloud: the noises and the moves first (arithmetic on each
        // particle's own state and the random stream), then the maps' look-ups at the moved
        // points (independent of the stream, so the look-ups of consecutive particles can be
        // under way together). A particle that does not move (dead) is skipped by both.
        let mut moves = core::mem::take(&mut self.moves);
        moves.clear();
        pf.predict_indexed(|i, q, r| {
            let ((g0, g1), (g2, g3), (g4, g5)) = (normal_pair(r), normal_pair(r), normal_pair(r));
            q.heading_bias += bias_sd * g0;
            q.scale = (q.scale + scale_sd * g1).clamp(0.5, 1.6);
            let mut turn = q.heading_bias + heading_sd * g2;
            if cfg.declination_gain != 0.0
                && let Some(m) = &maps.magnetic
            {
                let (dec, sd) = m.predict(q.p).declination();
                if sd < 0.3 {
                    // The map's declination is the field's angle east of north; the odometry
                    // assumed magnetic north is +y, so a field turned east by d turned the
                    // heading measured from it west by d.
                    turn -= cfg.declination_gain * dec;
                }
            }
            let f = q.scale * (1.0 + length_sd * g3);
            let (s, c) = crate::math::sincos(turn);
            let (fc, fs) = (f * c, f * s);
            let white = Vec2::new(noise * g4, noise * g5);
            let to = q.p + Vec2::new(fc * d.x - fs * d.y, fs * d.x + fc * d.y) + white;
            for (j, st) in steps[..k - 1].iter().enumerate() {
                let (u, w) = (st.cum, white * ((j + 1) as f64 / kf));
                inner[j][i] = q.p + Vec2::new(fc * u.x - fs * u.y + w.x, fs * u.x + fc * u.y + w.y);
            }
            moves.push((to, turn));
            0.0
        });
        let mut next = moves.iter();
        pf.predict_indexed(|i, q, _| {
            let Some(&(to, turn)) = next.next() else { return 0.0 };
            let (hard, soft) = maps.check_move(q.p, to);
            if hard {
                // Killed where it stood: its inner points are its place.
                for pos in inner.iter_mut() {
                    pos[i] = q.p;
                }
                return f64::NEG_INFINITY;
            }
            let mut ll = soft as f64 * soft_log;
            for (j, st) in steps.iter().enumerate() {
                let at = if j + 1 == k { to } else { inner[j][i] };
                if path_prior && let Some(w) = &maps.walkable {
                    ll += path_logs.get(w.level(at) as usize).copied().unwrap_or(0.0);
                }
                // The field magnitude over the step, scored at the particle's point after it.
                if let (Some(m), Some(z)) = (magnitude, st.mag) {
                    let (mean, var) = match levels {
                        Some(l) => l.at(at),
                        None => m.magnitude(at),
                    };
                    let l = -0.5 * cfg.magnitude_temper * (z - mean) * (z - mean) / var.max(1.0);
                    ll += if l.is_nan() { f64::NEG_INFINITY } else { l };
                }
                if let (Some(dp), Some(h)) = (directions, st.straight) {
                    ll += dp.log_weight(h + turn);
                }
            }
            q.p = to;
            ll
        });
        self.moves = moves;
        // History entries at the inner steps' times (before the resampling below, which
        // reorders them with the rest), never before the last entry.
        for (st, pos) in steps.iter().zip(inner) {
            let t = self.history.back().map_or(st.t, |h| h.t.max(st.t));
            self.history.push_back(HistoryEntry { t, pos, cells: None });
        }
        let t = steps[k - 1].t;
        self.settle(t);
        self.record(t);
        self.extract(t)
    }

    /// After a weight change: recover from total death, normalise, resample.
    fn settle(&mut self, t: TimeNs) {
        let Some(pf) = &mut self.pf else { return };
        if pf.normalise().is_none() {
            // Every hypothesis died: start again around the last good estimate.
            self.stats.recoveries += 1;
            // (The cloud's own last estimate, not one carried by steps since.)
            let (c, s) = match self.base.map(|b| b.0).or(self.last) {
                Some(e) => (Vec2::new(e.x_m, e.y_m), e.accuracy_m.max(2.0)),
                None => (pf.particles()[0].p, 3.0),
            };
            self.set_position(t, c, s);
            return;
        }
        let (rh, rm) = (self.cfg.roughen_heading_rad, self.cfg.roughen_m);
        let resampled = pf.resample_if_needed(false);
        if resampled {
            // Particle j now descends from particle ancestors[j]: its past positions are
            // that particle's.
            follow_lineage(&mut self.history, pf.ancestors(), &mut self.spare);
        }
        if resampled && (rh > 0.0 || rm > 0.0) {
            let maps = &self.maps;
            pf.predict(|q, r| {
                q.heading_bias += rh * normal(r);
                let to = q.p + Vec2::new(rm * normal(r), rm * normal(r));
                if maps.is_inside(to) {
                    q.p = to;
                }
                0.0
            });
        }
    }

    fn wifi(&mut self, scan: &WifiScan) -> Option<PositionEstimate> {
        // A scan out of order, or a minute away from the IMU clock, is a corrupt timestamp:
        // refused, so that it cannot poison the freshness test of the scans after it.
        let off_clock =
            self.last_imu_t.is_some_and(|t| scan.t_ns.saturating_sub(t).unsigned_abs() > 60_000_000_000);
        if self.prev_scan_t.is_some_and(|p| scan.t_ns < p) || off_clock {
            self.stats.scans_bad_time += 1;
            return None;
        }
        let fresh_since = self.prev_scan_t.unwrap_or(scan.t_ns.saturating_sub(5_000_000_000));
        self.prev_scan_t = Some(scan.t_ns);
        match self.cfg.wifi {
            WifiMode::Off => return None,
            WifiMode::Throttled => {
                while self.scan_times.front().is_some_and(|t| scan.t_ns.saturating_sub(*t) >= 120_000_000_000)
                {
                    self.scan_times.pop_front();
                }
                let gap = seconds_ns(self.cfg.throttled_gap_s, 30.0);
                if self.scan_times.len() >= 4
                    || self.scan_times.back().is_some_and(|t| scan.t_ns.saturating_sub(*t) < gap)
                {
                    self.stats.scans_throttled += 1;
                    return None;
                }
                self.scan_times.push_back(scan.t_ns);
            }
            WifiMode::All => {}
        }
        let maps = Arc::clone(&self.maps);
        // Fresh readings of mapped BSSIDs: (field index, rssi, last_seen).
        let mut readings: Vec<(usize, f64, TimeNs)> = Vec::new();
        let mut heard: Vec<Bssid> = Vec::new();
        for e in &scan.entries {
            if e.last_seen_ns <= fresh_since || e.last_seen_ns > scan.t_ns.saturating_add(1_000_000_000) {
                continue;
            }
            heard.push(e.bssid);
            match maps.wifi.index_of(e.bssid) {
                Some(k) => readings.push((k, e.rssi_dbm as f64, e.last_seen_ns)),
                None => self.stats.unknown_bssids += 1,
            }
        }
        if readings.is_empty() {
            self.stats.scans_uninformative += 1;
            return None;
        }
        self.stats.scans_used += 1;
        self.stats.wifi_readings += readings.len() as u64;
        if self.pf.is_none() {
            if !self.cfg.global {
                return None;
            }
            // Global localization: the first informative scan seeds the cloud.
            let particles = self.sample_from_wifi(&readings, self.cfg.particles.max(1), None);
            if particles.is_empty() {
                return None;
            }
            self.start_filter(particles);
            self.record(scan.t_ns);
            return self.extract(scan.t_ns);
        }
        heard.sort();
        // BSSIDs expected here but not heard: judged at the current estimate.
        let mut missing: Vec<usize> = Vec::new();
        if self.cfg.use_nondetections
            && let Some(e) = self.last
        {
            let c = Vec2::new(e.x_m, e.y_m);
            for (k, f) in maps.wifi.fields().iter().enumerate() {
                if heard.binary_search(&f.bssid).is_err()
                    && f.grid.spec.contains(c)
                    && f.predict(c).p_detect >= 0.5
                {
                    missing.push(k);
                }
            }
        }
        let cfg = self.cfg;
        // Positions of the particles at each reading's time plus the lead (the latest when
        // that is later), by history index.
        let n = self.pf.as_ref().map_or(0, |p| p.len());
        let lead_ns = seconds_ns(cfg.wifi_lead_s, MAX_WIFI_LEAD_S);
        let hist: Vec<Option<usize>> =
            readings.iter().map(|(_, _, t)| reading_entry(&self.history, *t, lead_ns, n)).collect();
        let mut ll = alloc::vec![0.0f64; n];
        // The current cloud's cells: for readings without a usable history entry (none yet,
        // or one from before a re-initialisation) and for the non-detections.
        let current_cells = (hist.iter().any(|h| h.is_none()) || !missing.is_empty()).then(|| {
            let current: Vec<Vec2> =
                self.pf.as_ref().map_or(Vec::new(), |pf| pf.particles().iter().map(|q| q.p).collect());
            Cells::of(&current, cfg.wifi_cell_m, cfg.wifi_bilinear)
        });
        for i in hist.iter().flatten() {
            let e = &mut self.history[*i];
            if e.cells.is_none() {
                e.cells = Some(Cells::of(&e.pos, cfg.wifi_cell_m, cfg.wifi_bilinear));
            }
        }
        // Readings are grouped by the history entry their time falls on; each reading is
        // evaluated once per occupied cell, summed per cell, and the sums spread over the
        // particles once per group.
        let mut order: Vec<usize> = (0..readings.len()).collect();
        order.sort_by_key(|&r| hist[r]);
        let mut at = 0;
        let mut per_cell: Vec<f64> = Vec::new();
        let mut sums: Vec<ReadingsLoglik> = Vec::new();
        let (mut lattice, mut axes) = (Lattice::default(), crate::field::wifi::LatticeAxes::default());
        while at < order.len() {
            let h = hist[order[at]];
            let end = at + order[at..].iter().take_while(|&&r| hist[r] == h).count();
            let cells = match h {
                Some(i) => self.history[i].cells.as_ref(),
                None => current_cells.as_ref(),
            };
            let Some(cells) = cells else { break };
            // Reading by reading, each over all the cells (one field's grid at a time, its
            // look-up's parts found once per lattice column and row).
            lattice.of(&cells.centres);
            sums.clear();
            sums.resize(cells.centres.len(), ReadingsLoglik::default());
            for &r in &order[at..end] {
                let (f, z) = (&maps.wifi.fields()[readings[r].0], readings[r].1);
                let mut acc = sums.iter_mut();
                f.predict_lattice(&lattice.xs, &lattice.ys, &lattice.at, &mut axes, |pr| {
                    if let Some(a) = acc.next() {
                        a.add(pr, z, &cfg);
                    }
                });
            }
            per_cell.clear();
            per_cell.extend(sums.iter().map(|a| a.total(&cfg)));
            cells.spread(&per_cell, &mut ll);
            at = end;
        }
        if let Some(cells) = current_cells.as_ref().filter(|_| !missing.is_empty()) {
            for &k in &missing {
                let f = &maps.wifi.fields()[k];
                let vals: Vec<f64> = cells
                    .centres
                    .iter()
                    .map(|c| libm::log(1.0 - f.predict(*c).p_detect.clamp(0.0, 0.95)))
                    .collect();
                cells.spread(&vals, &mut ll);
            }
        }
        let temper = scan_temper(readings.len() + missing.len(), self.scan_correlation());
        let Some(pf) = &mut self.pf else { return None };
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
        let per = 1.0 / (readings.len() + missing.len()) as f64;
        // (A reading's log-likelihood is at most a density's logarithm: ≤ 0 for the map's
        // variances of several dB², where the branch-free exponential serves.)
        let exp = |x: f64| if x <= 0.0 { crate::math::exp_nonpositive(x) } else { libm::exp(x) };
        let mean_lik: f64 = prior.iter().zip(&ll).map(|(w, l)| w * exp(l * per)).sum();
        pf.observe_likelihood(mean_lik);
        let share = pf.injection_share();
        let t = scan.t_ns;
        self.settle(t);
        // Recovery by injection where there is no known start to trust (global mode): the
        // per-scan likelihood is noisy, so only a clear, sustained drop triggers it.
        if (self.cfg.global || self.cfg.inject_when_tracking) && share > self.cfg.injection_threshold {
            let k = (share * 0.5 * self.cfg.particles as f64) as usize;
            let near = self.injection_area();
            let fresh = self.sample_from_wifi(&readings, k.max(1), near);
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
                    forget_past(&mut self.history, pf.replaced(), pf.particles());
                }
            }
        }
        self.record(t);
        let e = self.extract(t)?;
        // Steps gathered before the scan are still to come: the estimate carries them.
        if self.pending.n > 0 { self.carried_estimate(t) } else { Some(e) }
    }

    /// Where recovery injects (centre, radius), `None` for the whole floor. Tracking from a
    /// known start, it looks for the walker near the estimate: a far-away place with similar
    /// access points is no better explanation than the odometry's error since the start. In
    /// global mode it searches the floor until an estimate holds
    /// [`PhoneConfig::global_settle_confidence`] of the cloud, and near that estimate while one
    /// does.
    fn injection_area(&self) -> Option<(Vec2, f64)> {
        let (cfg, e) = (&self.cfg, self.last?);
        let settled = cfg.global_settle_confidence > 0.0 && e.confidence >= cfg.global_settle_confidence;
        (cfg.injection_radius_m > 0.0 && (!cfg.global || settled))
            .then(|| (Vec2::new(e.x_m, e.y_m), cfg.injection_radius_m))
    }

    /// Draws `n` particles over the floor (or within `near`'s radius of its centre) in
    /// proportion to the Wi-Fi likelihood of `readings`: candidates uniform inside the
    /// outline, resampled by likelihood. Empty when no candidate lies inside the plan.
    fn sample_from_wifi(
        &mut self,
        readings: &[(usize, f64, TimeNs)],
        n: usize,
        near: Option<(Vec2, f64)>,
    ) -> Vec<Particle> {
        let maps = Arc::clone(&self.maps);
        let mut b = maps.plan.bounds();
        if let Some((c, r)) = near {
            b = crate::geometry::Aabb {
                min: Vec2::new(b.min.x.max(c.x - r), b.min.y.max(c.y - r)),
                max: Vec2::new(b.max.x.min(c.x + r), b.max.y.min(c.y + r)),
            };
        }
        let cfg = self.cfg;
        let rho = self.scan_correlation();
        let rng = &mut self.init_rng;
        // Candidates: ten per particle over the floor; within a search disc (at most 15 m or
        // so) two per particle are already dense against the metres over which the Wi-Fi
        // likelihood changes.
        let m = if near.is_some() { (n * 2).clamp(300, 2000) } else { (n * 10).clamp(2000, 50_000) };
        let temper = scan_temper(readings.len(), rho);
        // The likelihood on the lattice of the Wi-Fi update (the centres of its cells):
        // candidates in one cell share its value, so a draw costs one evaluation per occupied
        // cell, not one per candidate (in a 15 m search disc most candidates share a cell; in
        // a draw over a whole mall floor about a quarter do).
        let cell = lattice_cell(cfg.wifi_cell_m);
        let ((kx0, ky0), (kx1, ky1)) = (lattice_key(b.min, cell), lattice_key(b.max, cell));
        let span = |hi: i64, lo: i64| hi.saturating_sub(lo).saturating_add(1).max(0) as usize;
        let (nx, ny) = (span(kx1, kx0), span(ky1, ky0));
        // Each candidate's cell among the distinct cells drawn (`centres`), found through an
        // index per lattice cell of the box (`u32::MAX`: not drawn yet) unless the box is vast
        // (then each candidate has a cell of its own).
        let mut slots =
            if nx.saturating_mul(ny) <= 1 << 20 { alloc::vec![u32::MAX; nx * ny] } else { Vec::new() };
        let mut cands: Vec<(Vec2, f64)> = Vec::with_capacity(m);
        let mut cand_cell: Vec<u32> = Vec::with_capacity(m);
        let mut centres: Vec<Vec2> = Vec::new();
        let mut tries = 0;
        while cands.len() < m && tries < 50 * m {
            tries += 1;
            let p = Vec2::new(
                rng.random_range(b.min.x..b.max.x.max(b.min.x + 1e-9)),
                rng.random_range(b.min.y..b.max.y.max(b.min.y + 1e-9)),
            );
            if !maps.is_inside(p) || near.is_some_and(|(c, r)| p.distance(c) > r) {
                continue;
            }
            let (kx, ky) = lattice_key(p, cell);
            let slot = (!slots.is_empty()).then(|| {
                kx.saturating_sub(kx0).clamp(0, nx as i64 - 1) as usize
                    + ky.saturating_sub(ky0).clamp(0, ny as i64 - 1) as usize * nx
            });
            let at = match slot.and_then(|i| slots.get(i)) {
                Some(&c) if c != u32::MAX => c,
                _ => {
                    // (At most `m` ≤ 50 000 cells: the index fits.)
                    let c = centres.len() as u32;
                    centres.push(lattice_point((kx, ky), cell, 0.5));
                    if let Some(v) = slot.and_then(|i| slots.get_mut(i)) {
                        *v = c;
                    }
                    c
                }
            };
            cands.push((p, 0.0));
            cand_cell.push(at);
        }
        // The scan's likelihood at the drawn cells' centres, reading by reading over all of
        // them (one field's grid at a time, as the Wi-Fi update scores a scan), summed per
        // cell in the readings' order: the bits of `readings_loglik` at each centre.
        let mut lattice = Lattice::default();
        lattice.of(&centres);
        let mut axes = crate::field::wifi::LatticeAxes::default();
        let mut sums = alloc::vec![ReadingsLoglik::default(); centres.len()];
        for (k, z, _) in readings {
            let mut acc = sums.iter_mut();
            maps.wifi.fields()[*k].predict_lattice(&lattice.xs, &lattice.ys, &lattice.at, &mut axes, |pr| {
                if let Some(a) = acc.next() {
                    a.add(pr, *z, &cfg);
                }
            });
        }
        let per_cell: Vec<f64> = sums.iter().map(|a| a.total(&cfg)).collect();
        for (c, &at) in cands.iter_mut().zip(&cand_cell) {
            c.1 = temper * per_cell.get(at as usize).copied().unwrap_or(0.0);
        }
        if cands.is_empty() {
            // No candidate inside the plan (a degenerate plan or search area): nothing to draw.
            return Vec::new();
        }
        let max = cands.iter().map(|c| c.1).fold(f64::NEG_INFINITY, f64::max);
        let w: Vec<f64> = cands.iter().map(|c| libm::exp(c.1 - max)).collect();
        let total: f64 = w.iter().sum();
        let step = total / n as f64;
        let mut u = rng.random::<f64>() * step;
        let (mut c, mut i) = (w[0], 0);
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            while u > c && i + 1 < w.len() {
                i += 1;
                c += w[i];
            }
            let jitter = Vec2::new(0.5 * gauss(rng), 0.5 * gauss(rng));
            out.push(Particle {
                p: cands[i].0 + jitter,
                heading_bias: cfg.bias_init_rad * gauss(rng),
                scale: 1.0 + cfg.scale_init * gauss(rng),
            });
            u += step;
        }
        out
    }

    /// The densest cluster's mean, accuracy radius and confidence.
    fn extract(&mut self, t: TimeNs) -> Option<PositionEstimate> {
        // Estimates come out in time order (a step's analysis tick can be a little older than
        // the Wi-Fi scan just used).
        let t = self.last.map_or(t, |l| l.t_ns.max(t));
        let pf = self.pf.as_ref()?;
        let cell = 1.5;
        let ws = pf.weight_slice();
        // One pass for the cloud's bounds and moments: total weight, Σw·d, Σw·|d|² with d
        // the offset from the first particle (small numbers even in a plan with large
        // coordinates; the spread about the cluster's mean follows from them) and Σw·bias.
        let o = pf.particles().first().map_or(Vec2::default(), |q| q.p);
        let (mut lo, mut hi) =
            (Vec2::new(f64::INFINITY, f64::INFINITY), Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY));
        let (mut total, mut sum_d, mut sum_d2, mut sum_bias, mut sum_scale) =
            (0.0, Vec2::default(), 0.0, 0.0, 0.0);
        // Comparisons rather than f64::min/max (which carry NaN rules the bounds do not
        // need: a NaN coordinate leaves them unchanged either way).
        let (mn, mx) =
            (|a: f64, b: f64| if b < a { b } else { a }, |a: f64, b: f64| if b > a { b } else { a });
        for (q, &w) in pf.particles().iter().zip(ws) {
            lo = Vec2::new(mn(lo.x, q.p.x), mn(lo.y, q.p.y));
            hi = Vec2::new(mx(hi.x, q.p.x), mx(hi.y, q.p.y));
            let d = q.p - o;
            total += w;
            sum_d = sum_d + d * w;
            sum_d2 += w * (d.x * d.x + d.y * d.y);
            sum_bias += w * q.heading_bias;
            sum_scale += w * q.scale;
        }
        if total.is_nan() || total <= 0.0 {
            return None;
        }
        // Weight per 1.5 m cell on a dense grid over the cloud (a sorted map when it is spread
        // over a large area, e.g. right after a global start).
        let inv = 1.0 / cell;
        // Offsets from the cloud's lower corner are never negative: truncation is the floor.
        let key = |p: Vec2| (((p.x - lo.x) * inv) as i64, ((p.y - lo.y) * inv) as i64);
        let (kx, ky) = key(hi);
        // Saturating: a cloud set kilometres wide (a bad start) takes the sorted-map path.
        let (nx, ny) = (kx.saturating_add(1).max(1) as usize, ky.saturating_add(1).max(1) as usize);
        let best: (i64, i64) = if nx.saturating_mul(ny) <= 65_536 {
            // A margin of one empty cell all round: neighbourhoods need no bounds tests.
            let w = nx + 2;
            let mut grid = alloc::vec![0.0f64; w * (ny + 2)];
            for (q, wt) in pf.particles().iter().zip(ws) {
                let (i, j) = key(q.p);
                grid[(j as usize + 1) * w + i as usize + 1] += wt;
            }
            // The 3×3 sums, separably (column triples, then rows of them); the sums of the
            // best candidates are then taken again in one fixed order, so that the chosen
            // cell does not depend on the rounding of the separable sums.
            let mut col = alloc::vec![0.0f64; w * ny];
            for j in 0..ny {
                for i in 0..w {
                    col[j * w + i] = grid[j * w + i] + grid[(j + 1) * w + i] + grid[(j + 2) * w + i];
                }
            }
            let box_sum = |i: usize, j: usize| col[j * w + i] + col[j * w + i + 1] + col[j * w + i + 2];
            let occupied = |i: usize, j: usize| grid[(j + 1) * w + i + 1] > 0.0;
            let mut top = f64::NEG_INFINITY;
            for j in 0..ny {
                for i in 0..nx {
                    if occupied(i, j) {
                        top = top.max(box_sum(i, j));
                    }
                }
            }
            let exact = |i: usize, j: usize| {
                let mut s = 0.0;
                for di in 0..3 {
                    for dj in 0..3 {
                        s += grid[(j + dj) * w + i + di];
                    }
                }
                s
            };
            // Rounding moves a sum of nine weights (total 1) by far less than this.
            let tol = 1e-9 * total.max(top);
            let mut best = ((0, 0), f64::NEG_INFINITY);
            for j in 0..ny {
                for i in 0..nx {
                    if occupied(i, j) && box_sum(i, j) >= top - tol {
                        let s = exact(i, j);
                        if s > best.1 {
                            best = ((i as i64, j as i64), s);
                        }
                    }
                }
            }
            best.0
        } else {
            let mut cells: BTreeMap<(i64, i64), f64> = BTreeMap::new();
            for (q, w) in pf.particles().iter().zip(ws) {
                *cells.entry(key(q.p)).or_default() += w;
            }
            let mut best = ((0, 0), f64::NEG_INFINITY);
            for &(i, j) in cells.keys() {
                let s: f64 = (-1..=1)
                    .flat_map(|di| (-1..=1).map(move |dj| (i + di, j + dj)))
                    .filter_map(|k| cells.get(&k))
                    .sum();
                if s > best.1 {
                    best = ((i, j), s);
                }
            }
            best.0
        };
        let center = Vec2::new(lo.x + (best.0 as f64 + 0.5) * cell, lo.y + (best.1 as f64 + 0.5) * cell);
        let r2 = self.cfg.cluster_radius_m * self.cfg.cluster_radius_m;
        let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
        for (q, &w) in pf.particles().iter().zip(ws) {
            let d = q.p - center;
            if d.x * d.x + d.y * d.y <= r2 {
                sw += w;
                sx += w * q.p.x;
                sy += w * q.p.y;
            }
        }
        if sw <= 0.0 {
            return None;
        }
        let mean = Vec2::new(sx / sw, sy / sw);
        // Σw·|p − mean|² = Σw·|d|² − 2 m·Σw·d + |m|²·Σw with m = mean − o (never below 0 in
        // exact arithmetic).
        let m = mean - o;
        let var = (sum_d2 - 2.0 * (m.x * sum_d.x + m.y * sum_d.y) + (m.x * m.x + m.y * m.y) * total).max(0.0);
        let heading = self.walking_heading(sum_bias / total);
        let e = PositionEstimate {
            t_ns: t,
            x_m: mean.x,
            y_m: mean.y,
            floor: None,
            heading_world_rad: heading,
            accuracy_m: libm::sqrt(var / total).max(0.5),
            confidence: (sw / total).clamp(0.0, 1.0),
        };
        self.last = Some(e);
        self.base = Some((e, sum_bias / total, sum_scale / total));
        Some(e)
    }
}

/// The history entry a reading heard at `t` is scored at: the last one at or before
/// `t + lead_ns` (the latest when all are before; the first when all are after), `None` when
/// the history is empty or that entry holds another number of particles than `n` (it is from
/// before a re-initialisation).
fn reading_entry(history: &VecDeque<HistoryEntry>, t: TimeNs, lead_ns: i64, n: usize) -> Option<usize> {
    let t = t.saturating_add(lead_ns);
    let i = history.partition_point(|h| h.t <= t).saturating_sub(1);
    history.get(i).filter(|h| h.pos.len() == n).map(|_| i)
}

/// A duration setting of `s` seconds in nanoseconds, clamped to [0, `max_s`] (NaN: 0, by the
/// saturating float-to-integer conversion).
fn seconds_ns(s: f64, max_s: f64) -> i64 {
    (s.clamp(0.0, max_s) * 1e9) as i64
}

/// The exponent of a scan of `n` readings whose residuals correlate by `rho`: 1/(1 + (n−1)ρ),
/// the effective number of independent readings per reading.
#[inline]
fn scan_temper(n: usize, rho: f64) -> f64 {
    1.0 / (1.0 + n.saturating_sub(1) as f64 * rho.clamp(0.0, 1.0))
}

/// Log-likelihood of one RSSI reading `z` given the map's prediction: detection probability
/// times a Student-t of the reading around the mapped mean.
#[cfg(test)]
fn reading_loglik(pr: crate::field::wifi::WifiPrediction, z: f64, cfg: &PhoneConfig) -> f64 {
    residual_loglik(z - pr.mean_dbm, pr.var_db2 + cfg.wifi_extra_var_db2, pr.p_detect, cfg.wifi_nu)
}

/// [`ReadingsLoglik`] over one place's readings in one go: the reference the filter's sums
/// (place by place, in the readings' order) are tested against.
#[cfg(test)]
fn readings_loglik(
    readings: impl Iterator<Item = (crate::field::wifi::WifiPrediction, f64)>,
    cfg: &PhoneConfig,
) -> f64 {
    let mut acc = ReadingsLoglik::default();
    for (pr, z) in readings {
        acc.add(pr, z, cfg);
    }
    acc.total(cfg)
}

/// The summed log-likelihood (log p_detect + log t_ν, as each reading's alone) of several
/// readings at one place (the hot loop of every scan), one reading at a time:
/// Σ ½·log(p²/var) − ½(ν+1)·Σ log(1 + r²/(ν·var)), with the logarithms of products of up to
/// eight factors, so that eight readings cost two logarithms instead of sixteen.
/// Factors far from 1 (a degenerate map or setting) take their own logarithms, so products
/// never underflow or overflow. A scan visits its readings in the outer loop and the places
/// in the inner one (one field's grid at a time) and still sums each place's readings in the
/// same order, to the same bits.
#[derive(Debug, Clone, Copy)]
struct ReadingsLoglik {
    /// The running products of the detection and tail factors, and how many each holds.
    det: f64,
    tail: f64,
    n: u32,
    /// The logarithms of the products completed so far.
    sum: f64,
}

impl Default for ReadingsLoglik {
    fn default() -> Self {
        ReadingsLoglik { det: 1.0, tail: 1.0, n: 0, sum: 0.0 }
    }
}

impl ReadingsLoglik {
    const CHUNK: u32 = 8;
    const LO: f64 = 1e-30;
    const HI: f64 = 1e30;

    #[inline]
    fn add(&mut self, pr: crate::field::wifi::WifiPrediction, z: f64, cfg: &PhoneConfig) {
        let var = pr.var_db2 + cfg.wifi_extra_var_db2;
        let p = pr.p_detect.clamp(0.02, 1.0);
        let r = z - pr.mean_dbm;
        let (d, t) = (p * p / var, 1.0 + r * r / (var * cfg.wifi_nu));
        if (Self::LO..=Self::HI).contains(&d) && (Self::LO..=Self::HI).contains(&t) {
            self.det *= d;
            self.tail *= t;
            self.n += 1;
            if self.n == Self::CHUNK {
                self.sum += 0.5 * libm::log(self.det) - 0.5 * (cfg.wifi_nu + 1.0) * libm::log(self.tail);
                (self.det, self.tail, self.n) = (1.0, 1.0, 0);
            }
        } else {
            self.sum += 0.5 * libm::log(d) - 0.5 * (cfg.wifi_nu + 1.0) * libm::log(t);
        }
    }

    #[inline]
    fn total(&self, cfg: &PhoneConfig) -> f64 {
        if self.n > 0 {
            self.sum + (0.5 * libm::log(self.det) - 0.5 * (cfg.wifi_nu + 1.0) * libm::log(self.tail))
        } else {
            self.sum
        }
    }
}

/// log p_detect + log t_ν(r; 0, var) (up to a constant), one reading at a time: the
/// reference [`readings_loglik`] is tested against.
#[cfg(test)]
fn residual_loglik(r: f64, var: f64, p_detect: f64, nu: f64) -> f64 {
    libm::log(p_detect.clamp(0.02, 1.0) / libm::sqrt(var))
        - 0.5 * (nu + 1.0) * libm::log(1.0 + r * r / (var * nu))
}

pub mod ordered;
pub mod replay;

#[cfg(test)]
mod tests;
