//! The localizer's settings: [`PhoneConfig`], read from a file by `lodestone locate
//! --config` and `eval-floor --config` (JSON, every field optional, unknown fields refused).
//! Where a default was chosen by measurement, its field names the experiment in
//! `docs/experiments/`.

use serde::{Deserialize, Serialize};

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

/// Tuning of the localizer. Units are in the names or the docs; every value has a default
/// ([`PhoneConfig::default`]), so a configuration file names only what it changes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PhoneConfig {
    /// Particles of the filter (1000; cost is linear in it).
    pub particles: usize,
    /// Seed of every random draw: the same data and seed give the same estimates.
    pub seed: u64,
    pub wifi: WifiMode,
    /// Per-step heading noise (rad; 0.08).
    pub heading_noise_rad: f64,
    /// Per-step relative step-length noise (0.08).
    pub length_noise: f64,
    /// White translational noise per step (m; 0.05) and per second standing (m/√s; 0.05).
    pub xy_noise_m: f64,
    pub standing_noise_m: f64,
    /// Random walk of the heading bias per step (rad; 0.01) and its initial spread (rad; 0.15).
    pub bias_walk_rad: f64,
    pub bias_init_rad: f64,
    /// Random walk of the stride scale per step (0.005) and its initial spread (0.08,
    /// `docs/experiments/stride-scale-spread.md`).
    pub scale_walk: f64,
    pub scale_init: f64,
    /// Weight factor per soft wall crossed (0.3).
    pub soft_wall_penalty: f64,
    /// Weight factor per step that ends off the walkable cells ([`super::PhoneMaps::walkable`]:
    /// neither near a survey's path nor in the plan's open space; in practice, inside a shop
    /// no survey crossed). 1: no path prior. 0.3 (`docs/experiments/path-prior.md`).
    pub off_path_penalty: f64,
    /// Weight factor per step that ends in the plan's open space but away from the surveys'
    /// paths (1: the open space is as walkable as the surveyed paths).
    pub open_space_penalty: f64,
    /// Student-t degrees of freedom of the RSSI likelihood (4).
    pub wifi_nu: f64,
    /// Variance added to the map's (dB²; 4): phone-to-phone differences the surveys do not see.
    pub wifi_extra_var_db2: f64,
    /// Correlation ρ between the RSSI residuals of one scan's readings: a scan of n readings
    /// is weighted as n/(1 + (n−1)ρ) independent ones (its log-likelihood times
    /// 1/(1 + (n−1)ρ)). `None` (the default): the value the maps measured on their surveys
    /// ([`super::PhoneMaps::scan_correlation`]), else [`DEFAULT_WIFI_CORRELATION`]
    /// (`docs/experiments/scan-correlation.md`).
    pub wifi_correlation: Option<f64>,
    /// Time over which the residuals of successive scans decorrelate (s; 10; 0: never
    /// correlated; `docs/experiments/scan-decorrelation.md`):
    /// a scan this soon or sooner after the previous one used weighs the cloud with the share
    /// Δt / this of its log-likelihood. Successive scans at one place share the phone's
    /// offset, the body's shadowing and the map's local error.
    pub wifi_decorrelation_s: f64,
    /// Lattice on which a scan's likelihood is evaluated (m; 2): each particle takes the value
    /// at its lattice cell's centre.
    pub wifi_cell_m: f64,
    /// Exponent of the field-magnitude likelihood per step (0.1; 0: off).
    pub magnitude_temper: f64,
    /// Initial position spread in tracking mode (m; 0.5).
    pub start_sigma_m: f64,
    /// Global localization: the first informative Wi-Fi scan seeds the cloud. When false (the
    /// default) the filter waits for [`super::PhoneLocalizer::set_position`].
    pub global: bool,
    /// Augmented-MCL injection from the Wi-Fi proposal also when tracking from a known start
    /// (true; always on in global mode).
    pub inject_when_tracking: bool,
    /// Inject when 1 − w_fast/w_slow exceeds this (augmented MCL; 0.3).
    pub injection_threshold: f64,
    /// When tracking, injected particles are drawn within this distance of the estimate (m;
    /// 5; 0: anywhere on the floor).
    pub injection_radius_m: f64,
    /// Global mode: while the estimate's confidence (its cluster's share of the weight) is at
    /// least this, injection draws within [`injection_radius_m`](Self::injection_radius_m) of
    /// it as when tracking, else over the whole floor (0.5; 0: always the whole floor).
    pub global_settle_confidence: f64,
    /// Particles within this distance of the densest cell make the estimate (m; 3).
    pub cluster_radius_m: f64,
    /// The accuracy radius ([`crate::event::PositionEstimate::accuracy_m`], the radius holding
    /// the truth 68 % of the time) over the cloud's RMS distance from the estimate (1.85,
    /// `docs/experiments/accuracy-radius.md`).
    pub accuracy_scale: f64,
    /// Global mode: the localizer declares a fix ([`crate::event::PositionEstimate::fixed`])
    /// once its estimates have held at least `fix_confidence` (0.5) of the cloud's weight in
    /// their cluster, with the cloud's RMS distance from them at most `fix_accuracy_m` (m; 6), for
    /// `fix_hold_s` (s; 0) without a break (`docs/experiments/declared-fix.md`). A fix, once
    /// declared, holds until the next start. A known start is a fix from the first estimate
    /// on.
    pub fix_confidence: f64,
    pub fix_accuracy_m: f64,
    pub fix_hold_s: f64,
    /// Wall-direction heading prior (heuristic drift elimination, generalised): a share ε of
    /// straight steps runs parallel to the plan's walls (0.7; 0: off); their direction density
    /// is the walls' (length-weighted, modulo 180°) smoothed by a Gaussian of σ (rad; 0.125);
    /// the prior enters each straight step with exponent τ (0.3: successive steps of one
    /// stretch are not independent evidence).
    pub direction_weight: f64,
    pub direction_kernel_rad: f64,
    pub direction_temper: f64,
    /// A step is straight when the last `straight_window` (4) step headings lie within
    /// `straight_tolerance_rad` (0.26) of it.
    pub straight_tolerance_rad: f64,
    pub straight_window: usize,
    /// Tilt random walk of the localizer's own orientation filter (rad/√s; 0.08; the
    /// odometry's is 0, see `OrientationConfig::tilt_walk`): lets gravity correct tilt errors
    /// the gyro model leaves out (`docs/experiments/tilt-noise.md`).
    pub tilt_noise: f64,
    /// Steps gathered into one motion update of the cloud (1 to [`MAX_STEPS_PER_UPDATE`]; 2):
    /// the gathered steps move each particle once, by their summed displacement turned by
    /// its heading error and scaled by its stride, with the per-step noises scaled so that
    /// their variance over the steps is unchanged; each step's field magnitude, path prior,
    /// wall-direction weight and Wi-Fi history point are still taken at that step's own
    /// point, and only the wall test is one segment. Between updates the estimate is carried
    /// by the gathered steps (a carried estimate that would cross a hard wall moves the cloud
    /// at once). 1 is the thesis's update per step (`docs/experiments/steps-per-update.md`).
    pub steps_per_update: usize,
    /// [`WifiMode::Throttled`]: a scan is used only this long (s, at most 30; 10) after the
    /// last one used, so that the four scans two minutes allow spread over the walk instead of
    /// coming one after the other (0: the first four). On a phone it is the schedule an app
    /// under the limit would request its scans at (`docs/experiments/throttled-gap.md`).
    pub throttled_gap_s: f64,
    /// A Wi-Fi reading is scored at each particle's position this long (s, at most
    /// [`MAX_WIFI_LEAD_S`]; 1) after its `last_seen`, or at the particle's latest position
    /// when that is sooner (0: at `last_seen`): a scan's readings look like ones heard a little
    /// further along the walk (`docs/experiments/wifi-lead.md`).
    pub wifi_lead_s: f64,
    /// Exponent on a scan's floor evidence beyond its readings' correlation and time weight
    /// (1; [`super::venue`], `docs/experiments/floor-evidence.md`).
    pub floor_temper: f64,
    /// Exponent on each floor's motion evidence (how well its walls, paths and magnetic map
    /// fit the steps: the log of the weight each motion update keeps; 0.3; 0: off;
    /// `docs/experiments/floor-evidence.md`).
    pub floor_motion_temper: f64,
    /// Entering a connector opens each floor it joins at this probability against the floor
    /// the walker is on (0.05).
    pub floor_change_probability: f64,
    /// Error of the barometer's height change over a transit (m; 1.0): sensor noise and the
    /// drift of the weather over a minute.
    pub baro_sigma_m: f64,
    /// Height of a storey for floors whose elevation the venue does not give (m; 4.0).
    pub storey_height_m: f64,
    /// A floor whose probability falls below this is no longer tracked (1e-3; at most 0.5;
    /// the likeliest floor always stays).
    pub floor_drop_probability: f64,
}

/// Most [`PhoneConfig::wifi_lead_s`] can be (s).
pub const MAX_WIFI_LEAD_S: f64 = 5.0;

/// Most steps [`PhoneConfig::steps_per_update`] can gather.
pub const MAX_STEPS_PER_UPDATE: usize = 4;

/// The scan correlation ρ for maps that did not measure one
/// (`docs/experiments/scan-correlation.md`).
pub const DEFAULT_WIFI_CORRELATION: f64 = 0.13;

impl PhoneConfig {
    /// [`accuracy_scale`](Self::accuracy_scale) when usable (finite, 0.1 to 10), else 1.
    pub fn accuracy_factor(&self) -> f64 {
        let k = self.accuracy_scale;
        if k.is_finite() && (0.1..=10.0).contains(&k) { k } else { 1.0 }
    }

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
            wifi_decorrelation_s: 10.0,
            wifi_cell_m: 2.0,
            magnitude_temper: 0.1,
            start_sigma_m: 0.5,
            global: false,
            inject_when_tracking: true,
            injection_threshold: 0.3,
            injection_radius_m: 5.0,
            global_settle_confidence: 0.5,
            cluster_radius_m: 3.0,
            accuracy_scale: 1.85,
            fix_confidence: 0.5,
            fix_accuracy_m: 6.0,
            fix_hold_s: 0.0,
            direction_weight: 0.7,
            direction_kernel_rad: 0.125,
            direction_temper: 0.3,
            straight_tolerance_rad: 0.26,
            straight_window: 4,
            tilt_noise: 0.08,
            steps_per_update: 2,
            throttled_gap_s: 10.0,
            wifi_lead_s: 1.0,
            floor_temper: 1.0,
            floor_motion_temper: 0.3,
            floor_change_probability: 0.05,
            baro_sigma_m: 1.0,
            storey_height_m: 4.0,
            floor_drop_probability: 1e-3,
        }
    }
}

/// A duration setting of `s` seconds in nanoseconds, clamped to [0, `max_s`] (NaN: 0, by the
/// saturating float-to-integer conversion).
pub(crate) fn seconds_ns(s: f64, max_s: f64) -> i64 {
    (s.clamp(0.0, max_s) * 1e9) as i64
}
