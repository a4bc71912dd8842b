//! Gait odometry (thesis §6.1.2, fig. 6.2): device orientation → world-frame acceleration →
//! three 1-D sliding DFTs (vertical, east, north) → step frequency, walking direction, steps.
//!
//! - **Resampling.** IMU samples arrive at any rate and with jitter; the world-frame
//!   acceleration is averaged into fixed analysis ticks (default 15 Hz, below the slowest
//!   supported IMU rate of 16 Hz so a tick is never empty), which both low-passes
//!   (anti-aliasing) and gives the DFT the uniform sampling it assumes. A tick that still
//!   gets no sample (jitter) repeats the previous value, so the time axis never compresses.
//! - **Step frequency** is the peak of the vertical spectrum in 1.2–2.8 Hz (bins every 0.05 Hz,
//!   refined by parabolic interpolation). Steps are the integer crossings of the integrated
//!   step frequency while walking, so the step count follows the frequency, not peak picking.
//! - **Walking test.** The vertical peak must be strong (amplitude) and dominant (share of the
//!   band's power), the sideways component at half the step frequency must be present (the
//!   stance foot alternates), and the rhythm must still show in the last stride (the window
//!   lags a stop by over a second). A phone on the leg (pocket) gets credit for steps through a
//!   drop-out of this test while a weak rhythm at the cadence persists (a slow-down). Otherwise the motion is `Still` (little energy) or
//!   `Handling` (energy without gait rhythm: the phone is being moved by hand); no steps then.
//! - **Start.** After a reset the analysis waits for `min_window_s` of signal (1.5 s), not
//!   the whole window: the spectrum of a partly filled window is that of the samples so far.
//!   A log that starts mid-walk then moves after 1.5 s, and the onset counts the steps in it.
//! - **Walking direction.** At the step frequency the horizontal phasor (east, north) traces an
//!   ellipse whose major axis is the forward axis; its sign comes from the phase relative to
//!   the vertical phasor: forward acceleration leads the vertical one (the push-off follows
//!   touch-down), by about 40° in the public phone traces (a 30° histogram over ~3,000 steps
//!   peaks at 30–60°, with 90 % of steps within ±90° of it). The phasors are taken over the
//!   last stride only (fresh after a turn; the half-frequency sway cancels over a stride). The
//!   direction is kept *relative to the device's own yaw* (its twist about the vertical,
//!   averaged over the same stride), measured only on straight stretches, and smoothed over
//!   steps; the heading is the device's yaw over the last stride plus that offset (the
//!   stride mean cancels the yaw sway of hand and hips at the stride frequency). So the gyro
//!   carries the heading through turns without the window's lag, and a single wrong phase
//!   cannot flip it (the thesis's "direction flips" failure, §6.1.3). A persistent
//!   disagreement re-seeds the offset. When the phone is held in front (its +y axis near
//!   horizontal, or in a landscape grip its raised side edge) and the gait direction agrees
//!   with that axis, the offset is pulled to it: the pose is a far less noisy direction cue
//!   than the DFT phase, which then only confirms it (and resolves pockets and backward
//!   walking). Before any direction has been measured, that axis is the heading. A re-grip
//!   of a phone held tilted in front (a turn about the screen's normal, which leaves minus
//!   the normal's horizontal part pointing forward) is seen in the attitude and turns the
//!   offset at once, before the gait can measure the new grip.
//! - **Step length** L = s·f_ref·(1 − α + α·f/f_ref): α = 1 is the walk-ratio model (step
//!   length proportional to cadence for one person, Sekiya & Nagasaki 1998), α = 0 a constant
//!   stride; the per-user scale `s` and α are estimated by later stages (calibration on survey
//!   taps picks α; the particle filter refines s). It depends on the frequency
//!   only, never on the DFT phase, so wrong phase estimates cannot produce wrong step lengths
//!   (the failure of thesis fig. 6.10).

pub mod calibration;
pub mod sdft;
#[cfg(feature = "sim")]
pub mod simcheck;
pub mod track;

use crate::event::{SensorEvent, TimeNs};
use crate::orientation::{G, OrientationConfig, OrientationFilter};
use alloc::vec;
use alloc::vec::Vec;
use core::f64::consts::PI;
use nalgebra::Vector3;
use sdft::{Complex, SlidingDft};

/// Vertical amplitude at the last cadence (m/s²) that still counts as stepping slowly.
const WEAK_STEP_MPS2: f64 = 0.12;

/// Default of [`GaitConfig::min_window_s`].
const MIN_WINDOW_S: f64 = 1.5;

/// Mean resultant length of the device yaw over a stride above which the stride counts as
/// straight walking (yaw spread within about ±15°).
const STRAIGHT_RESULTANT: f64 = 0.965;

/// What the person is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    Still,
    Walking,
    /// Energy without a gait rhythm (the phone is handled).
    Handling,
}

/// One detected step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepEvent {
    pub t_ns: TimeNs,
    pub length_m: f64,
    pub heading_world_rad: f64,
    pub length_var: f64,
    pub heading_var: f64,
    /// Step frequency (Hz) at this step.
    pub step_hz: f64,
    /// Steps this event stands for: 1, or more at walking onset, when the steps already in the
    /// analysis window are counted at once (`length_m` covers all of them).
    pub steps: u32,
    /// 0..1: how clearly the spectrum shows walking.
    pub confidence: f64,
}

/// Tuning of [`GaitOdometry`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitConfig {
    pub analysis_hz: f64,
    pub window_s: f64,
    pub band_hz: (f64, f64),
    pub bin_spacing_hz: f64,
    /// Minimum vertical amplitude at the step frequency (m/s²).
    pub min_amplitude_mps2: f64,
    /// Minimum share of the band's spectral power in the peak's neighbourhood.
    pub min_peak_share: f64,
    /// Minimum sideways amplitude at half the step frequency (m/s²).
    pub min_sideways_mps2: f64,
    /// Step length scale s in L = s·f (m·s).
    pub stride_scale: f64,
    /// How much the step length follows the cadence: L = s·f_ref·(1 − α + α·f/f_ref). α = 1 is
    /// the walk-ratio model (step length ∝ cadence), α = 0 a constant stride. Which fits a
    /// population is an empirical question: calibration picks it from survey walks.
    pub cadence_weight: f64,
    /// f_ref of the step-length model (Hz).
    pub reference_step_hz: f64,
    /// How much the step length follows the vertical acceleration's amplitude A at the step
    /// frequency: the length is multiplied by (A / A_ref)^β (Weinberg's step-length model
    /// takes β = ¼ of the peak-to-peak range). 0 (the default): not at all. Each floor's step
    /// model chooses it on the surveys ([`track::StepModel::amplitude_exponent`]).
    pub amplitude_exponent: f64,
    /// A_ref of the amplitude term (m/s²).
    pub reference_amplitude_mps2: f64,
    /// Phase by which forward acceleration leads the vertical one (rad).
    pub forward_phase_rad: f64,
    /// Gaps longer than this (s) reset the DFT windows.
    pub max_gap_s: f64,
    /// Analysis starts once this much of the window (s) has filled after a start or a gap;
    /// until the window is full the spectrum is that of the samples so far. A walk already
    /// under way when the log starts then moves the estimate after this long instead of
    /// after a whole window.
    pub min_window_s: f64,
    /// When the OS rotation vector is in the stream: a step whose walking heading strays more
    /// than this (rad) from the OS heading of the phone's top walks along that heading.
    /// `None` (the default): the walking heading always. Each floor's step model chooses it
    /// on the surveys ([`track::StepModel::os_heading_guard_rad`],
    /// `docs/experiments/os-heading-guard.md`).
    pub os_heading_guard_rad: Option<f64>,
}

/// An OS heading older than this (s) at a step is not used.
pub const OS_HEADING_MAX_AGE_S: f64 = 1.0;

impl Default for GaitConfig {
    fn default() -> Self {
        GaitConfig {
            analysis_hz: 15.0,
            window_s: 2.5,
            band_hz: (1.2, 2.8),
            bin_spacing_hz: 0.05,
            min_amplitude_mps2: 0.3,
            min_peak_share: 0.25,
            min_sideways_mps2: 0.05,
            stride_scale: 0.37,
            cadence_weight: 1.0,
            reference_step_hz: 1.9,
            amplitude_exponent: 0.0,
            reference_amplitude_mps2: 2.0,
            // Measured on the public ILC phone traces (phase of the acceleration along the OS
            // heading relative to the vertical at the step frequency): mode ≈ 40°.
            forward_phase_rad: 40f64.to_radians(),
            max_gap_s: 0.5,
            min_window_s: MIN_WINDOW_S,
            os_heading_guard_rad: None,
        }
    }
}

/// Counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GaitStats {
    pub steps: u64,
    pub resets: u64,
    pub direction_reseeds: u64,
    pub ambiguous_directions: u64,
    /// Re-grips seen in the device's attitude (a turn of the phone about its screen's normal
    /// while held in front), each carried into the walking direction at once.
    pub regrips: u64,
    /// Steps that walked along the OS heading ([`GaitConfig::os_heading_guard_rad`]).
    pub guarded_steps: u64,
}

/// The unit vector a share `w` of the way from unit vector `a` to `b` (their weighted sum,
/// normalised).
fn blend_unit(a: (f64, f64), b: (f64, f64), w: f64) -> (f64, f64) {
    let (c, s) = (a.0 * (1.0 - w) + b.0 * w, a.1 * (1.0 - w) + b.1 * w);
    let norm = libm::sqrt(c * c + s * s).max(1e-12);
    (c / norm, s / norm)
}

/// Analysis ticks a re-grip is followed after the grip last moved (3° a tick or more).
const GRIP_SETTLE_TICKS: u32 = 8;

/// How a phone held in front sits in the hand ([`GaitOdometry`]'s re-grip tracking).
#[derive(Debug, Clone, Copy)]
struct Grip {
    /// The azimuth of the world's up in the screen's plane (rad): the reference, which
    /// follows a settled grip slowly and a re-grip tick by tick.
    azimuth: f64,
    /// The screen's forward direction (minus its normal's horizontal part) relative to the
    /// device twist yaw (unit vector), with `azimuth`.
    forward: (f64, f64),
    /// Ticks left to follow a re-grip in progress (0: settled).
    following: u32,
    last_azimuth: f64,
}

/// The odometry: orientation filter + sliding DFTs + step logic.
#[derive(Debug, Clone)]
pub struct GaitOdometry {
    cfg: GaitConfig,
    orientation: OrientationFilter,
    freqs: Vec<f64>,
    vertical: SlidingDft,
    /// Windows of the horizontal world axes (no bins).
    east: SlidingDft,
    north: SlidingDft,
    tick_ns: TimeNs,
    next_tick: Option<TimeNs>,
    acc_sum: Vector3<f64>,
    acc_n: u32,
    last_tick_value: Vector3<f64>,
    last_accel_t: Option<TimeNs>,
    motion: Motion,
    last_spectrum: (f64, f64, f64, f64),
    was_walking: bool,
    last_walking_t: Option<TimeNs>,
    /// Time (s) since walking dropped out during which a weak step rhythm persisted (pocket).
    weak_stepping_s: f64,
    phase: f64,
    step_hz: f64,
    confidence: f64,
    /// Device twist yaw (its rotation about the vertical) per analysis tick, as unit vectors,
    /// over the DFT window: the direction measured over a window is relative to the device's
    /// mean yaw over that same window.
    yaw_ring: Vec<(f64, f64)>,
    yaw_head: usize,
    /// Smoothed walking direction relative to the device twist yaw (unit vector).
    relative_dir: Option<(f64, f64)>,
    /// The latest OS rotation vector (w, x, y, z, world from device) and its time.
    os_attitude: Option<(TimeNs, [f64; 4])>,
    disagreements: u32,
    /// How a phone held in front sits in the hand (None out of that pose).
    grip: Option<Grip>,
    stats: GaitStats,
}

impl GaitOdometry {
    pub fn new(cfg: GaitConfig, orientation: OrientationConfig) -> Self {
        let n = libm::round(cfg.window_s * cfg.analysis_hz).max(4.0) as usize;
        let count = libm::round((cfg.band_hz.1 - cfg.band_hz.0) / cfg.bin_spacing_hz) as usize + 1;
        let freqs: Vec<f64> = (0..count).map(|i| cfg.band_hz.0 + i as f64 * cfg.bin_spacing_hz).collect();
        let dft = || SlidingDft::with_hz(n, cfg.analysis_hz, &freqs);
        GaitOdometry {
            cfg,
            orientation: OrientationFilter::new(orientation),
            vertical: dft(),
            // Only the vertical bins are read; the horizontal axes need their windows alone
            // (their bins, slid and re-anchored for nothing, were a fifth of the odometry's
            // instructions).
            east: SlidingDft::new(n, &[]),
            north: SlidingDft::new(n, &[]),
            freqs,
            tick_ns: libm::round(1e9 / cfg.analysis_hz) as TimeNs,
            next_tick: None,
            acc_sum: Vector3::zeros(),
            acc_n: 0,
            last_tick_value: Vector3::zeros(),
            last_accel_t: None,
            motion: Motion::Still,
            last_spectrum: (0.0, 0.0, 0.0, 0.0),
            was_walking: false,
            last_walking_t: None,
            weak_stepping_s: 0.0,
            phase: 0.0,
            step_hz: 0.0,
            confidence: 0.0,
            yaw_ring: vec![(1.0, 0.0); n],
            yaw_head: 0,
            relative_dir: None,
            os_attitude: None,
            disagreements: 0,
            grip: None,
            stats: GaitStats::default(),
        }
    }

    pub fn orientation(&self) -> &OrientationFilter {
        &self.orientation
    }

    pub fn motion(&self) -> Motion {
        self.motion
    }

    pub fn stats(&self) -> GaitStats {
        self.stats
    }

    /// Sets the per-user stride scale (from calibration).
    pub fn set_stride_scale(&mut self, s: f64) {
        if s.is_finite() && s > 0.0 {
            self.cfg.stride_scale = s;
        }
    }

    /// The current walking heading (world), once a direction has been seen: the device's yaw
    /// over the last stride plus the smoothed walking direction relative to it.
    pub fn heading_world_rad(&self) -> Option<f64> {
        let (rc, rs) = match self.relative_dir {
            Some(d) => d,
            // Before the gait has shown a direction: a phone held in front points where the
            // person walks.
            None => {
                let (x, y) = self.front_axis()?;
                return Some(libm::atan2(y, x));
            }
        };
        // Walking straight, the device's yaw averaged over the last stride: the yaw sway of
        // hand and hips at the stride frequency cancels. Turning, its current yaw (no lag).
        let stride = if self.step_hz > 0.0 {
            libm::round(2.0 * self.cfg.analysis_hz / self.step_hz).max(1.0) as usize
        } else {
            0
        };
        let (yc, ys) = if stride > 0 && self.yaw_straightness(stride) >= STRAIGHT_RESULTANT {
            self.mean_yaw(stride)
        } else {
            self.twist_yaw()
        };
        let (c, s) = (yc * rc - ys * rs, ys * rc + yc * rs);
        (c * c + s * s > 1e-9).then(|| libm::atan2(s, c))
    }

    /// Ticks at the end of the window with walking-level vertical energy (0.5 s energy above
    /// a quarter of the window's).
    fn active_ticks(&self, fs: f64) -> usize {
        // The filled part of the window only (after a start it begins with zeros).
        let filled = self.vertical.filled();
        let x: Vec<f64> = self.vertical.window().skip(self.vertical.len() - filled).collect();
        let n = x.len();
        let k = libm::round(0.5 * fs).max(2.0) as usize;
        let total = x.iter().map(|v| v * v).sum::<f64>() / n as f64;
        let mut end = n;
        while end >= k {
            let e = x[end - k..end].iter().map(|v| v * v).sum::<f64>() / k as f64;
            if e < 0.25 * total {
                break;
            }
            end -= 1;
        }
        n - end
    }

    /// Diagnostics: the phase (rad) of the horizontal acceleration along `heading_world_rad`
    /// relative to the vertical one at the current step frequency, over the last stride, and
    /// its relative strength (|along| / |vertical|). The gait model expects +π/2 forward.
    pub fn phase_along(&self, heading_world_rad: f64) -> Option<(f64, f64)> {
        if self.step_hz <= 0.0 || !self.vertical.is_full() {
            return None;
        }
        let omega = 2.0 * PI * self.step_hz / self.cfg.analysis_hz;
        let m = libm::round(4.0 * PI / omega) as usize;
        let [v, he, hn] = SlidingDft::direct_recent_each([&self.vertical, &self.east, &self.north], omega, m);
        let along = he.scale(libm::cos(heading_world_rad)).plus(hn.scale(libm::sin(heading_world_rad)));
        let rel = along.times(v.conj());
        (v.norm() > 0.0).then(|| (rel.arg(), along.norm() / v.norm()))
    }

    /// Diagnostics: (peak frequency Hz, vertical amplitude m/s², peak share, sideways m/s²) of
    /// the last analysis tick.
    pub fn debug_spectrum(&self) -> (f64, f64, f64, f64) {
        self.last_spectrum
    }

    /// Mean resultant length of the twist yaw over the last `k` ticks (1 = no turn).
    fn yaw_straightness(&self, k: usize) -> f64 {
        let k = k.clamp(1, self.yaw_ring.len());
        let (c, s) = self.yaw_sum(k);
        libm::sqrt(c * c + s * s) / k as f64
    }

    /// Sum of the last `k` twist-yaw unit vectors.
    fn yaw_sum(&self, k: usize) -> (f64, f64) {
        // Newest first: the ring before its head backwards, then the rest backwards (and
        // round again for a longer k, as indices modulo the length would).
        let (newer, older) = self.yaw_ring.split_at(self.yaw_head);
        newer
            .iter()
            .rev()
            .chain(older.iter().rev())
            .cycle()
            .take(k)
            .fold((0.0, 0.0), |(c, s), &(yc, ys)| (c + yc, s + ys))
    }

    /// Mean of the last `k` twist-yaw unit vectors.
    fn mean_yaw(&self, k: usize) -> (f64, f64) {
        let (c, s) = self.yaw_sum(k);
        let norm = libm::sqrt(c * c + s * s);
        if norm > 1e-9 { (c / norm, s / norm) } else { (1.0, 0.0) }
    }

    /// The device's rotation about the world vertical (twist of the swing–twist
    /// decomposition), defined for every attitude but upside-down-half-turns.
    fn twist_yaw(&self) -> (f64, f64) {
        let yaw = crate::orientation::twist_yaw(&self.orientation.attitude());
        (libm::cos(yaw), libm::sin(yaw))
    }

    /// Feeds one event; returns a step when one completed.
    pub fn push(&mut self, ev: &SensorEvent) -> Option<StepEvent> {
        self.push_checked(ev, true)
    }

    /// [`push`](Self::push) of an event its caller has validated (`SensorEvent::validate`
    /// passed; the orientation filter then does not check it again).
    pub(crate) fn push_valid(&mut self, ev: &SensorEvent) -> Option<StepEvent> {
        self.push_checked(ev, false)
    }

    #[inline(always)]
    fn push_checked(&mut self, ev: &SensorEvent, check: bool) -> Option<StepEvent> {
        // A phone standing still reads one place's field again and again: each reading would
        // count as new evidence for the heading while all share that place's disturbance, so
        // the compass waits for the next step (once walking has shown a direction; before, the
        // heading has nothing else). Only `Still`: while the phone is handled it turns
        // (`docs/experiments/gait-odometry.md`).
        self.orientation.hold_magnetic_updates(self.motion == Motion::Still && self.relative_dir.is_some());
        let used = if check { self.orientation.push(ev) } else { self.orientation.push_valid(ev) };
        if let SensorEvent::RotationVector(r) = ev {
            if check && ev.validate().is_err() {
                return None;
            }
            self.os_attitude = Some((r.t_ns, r.quaternion_wxyz()));
            return None;
        }
        let SensorEvent::Accel(a) = ev else { return None };
        if !used || !self.orientation.is_initialised() {
            return None;
        }
        let t = a.t_ns;
        if self.last_accel_t.is_some_and(|l| crate::event::dt_s(t, l) > self.cfg.max_gap_s) {
            self.reset_windows();
        }
        self.last_accel_t = Some(t);
        let aw = self.orientation.attitude() * Vector3::new(a.x as f64, a.y as f64, a.z as f64)
            - Vector3::new(0.0, 0.0, G);
        let next = *self.next_tick.get_or_insert(t.saturating_add(self.tick_ns));
        let mut out = None;
        let mut tick = next;
        while t >= tick {
            // Ticks between samples (jitter) repeat the previous value: the DFT's time axis
            // must stay uniform. Gaps longer than max_gap_s were reset above.
            let value = if self.acc_n > 0 { self.acc_sum / self.acc_n as f64 } else { self.last_tick_value };
            self.last_tick_value = value;
            self.acc_sum = Vector3::zeros();
            self.acc_n = 0;
            if let Some(step) = self.analyse(value, tick) {
                out = Some(step);
            }
            tick = tick.saturating_add(self.tick_ns);
            if tick == TimeNs::MAX {
                break; // the end of time: a corrupt timestamp, not a walk
            }
        }
        self.next_tick = Some(tick);
        self.acc_sum += aw;
        self.acc_n += 1;
        out
    }

    fn reset_windows(&mut self) {
        self.vertical.reset();
        self.east.reset();
        self.north.reset();
        self.next_tick = None;
        self.acc_sum = Vector3::zeros();
        self.acc_n = 0;
        self.motion = Motion::Still;
        self.stats.resets += 1;
    }

    /// One analysis tick with the mean world acceleration of the tick.
    fn analyse(&mut self, a: Vector3<f64>, t: TimeNs) -> Option<StepEvent> {
        let yaw = self.twist_yaw();
        self.yaw_ring[self.yaw_head] = yaw;
        self.yaw_head = (self.yaw_head + 1) % self.yaw_ring.len();
        self.vertical.push(a.z);
        self.east.push(a.x);
        self.north.push(a.y);
        // Samples in the window so far: the spectrum of a partly filled window is that of
        // those samples (the rest of the ring is zero), normalised by their count.
        let filled = self.vertical.filled();
        let min_fill = libm::round(self.cfg.min_window_s * self.cfg.analysis_hz).max(4.0) as usize;
        if filled < min_fill.min(self.vertical.len()) {
            return None;
        }
        let n = filled as f64;
        let fs = self.cfg.analysis_hz;
        let bins = self.vertical.bins();
        let power: Vec<f64> = bins.iter().map(|b| b.re * b.re + b.im * b.im).collect();
        let (k, _) =
            power.iter().enumerate().fold((0, -1.0), |best, (i, &p)| if p > best.1 { (i, p) } else { best });
        // Parabolic refinement on the magnitude.
        let mag = |i: usize| libm::sqrt(power[i]);
        let delta = if k > 0 && k + 1 < power.len() {
            let (l, c, r) = (mag(k - 1), mag(k), mag(k + 1));
            let den = l - 2.0 * c + r;
            if den.abs() > 1e-12 { (0.5 * (l - r) / den).clamp(-0.5, 0.5) } else { 0.0 }
        } else {
            0.0
        };
        let f = self.freqs[k] + delta * self.cfg.bin_spacing_hz;
        let omega = 2.0 * PI * f / fs;
        let v = self.vertical.direct(omega);
        let amplitude = 2.0 * v.norm() / n;
        let total: f64 = power.iter().sum();
        let near: f64 = power
            .iter()
            .enumerate()
            .filter(|(i, _)| (*i as f64 - k as f64).abs() <= 3.0)
            .map(|(_, p)| p)
            .sum();
        let share = if total > 0.0 { near / total } else { 0.0 };
        let half = omega / 2.0;
        let side = {
            let [e, nn] = SlidingDft::direct_recent_each([&self.east, &self.north], half, self.east.len());
            2.0 * libm::sqrt(e.re * e.re + e.im * e.im + nn.re * nn.re + nn.im * nn.im) / n
        };
        let in_band = f > self.cfg.band_hz.0 && f < self.cfg.band_hz.1;
        let energy = self.vertical.window().map(|x| x * x).sum::<f64>() / n;
        // The window lags: when the last half second is quiet, the person has stopped.
        let recent_n = libm::round(0.5 * fs).max(2.0) as usize;
        let recent = self.vertical.window().skip(self.vertical.len() - recent_n).map(|x| x * x).sum::<f64>()
            / recent_n as f64;
        // …and the step rhythm must be present in the last stride too, not only in the window.
        let stride = (libm::round(4.0 * PI / omega) as usize).clamp(2, filled);
        let recent_amp = 2.0 * self.vertical.direct_recent(omega, stride).norm() / stride as f64;
        let stopped =
            recent < 0.1 * energy || recent_amp < (0.4 * amplitude).max(self.cfg.min_amplitude_mps2);
        self.last_spectrum = (f, amplitude, share, side);
        let walking = in_band
            && !stopped
            && amplitude >= self.cfg.min_amplitude_mps2
            && share >= self.cfg.min_peak_share
            && side >= self.cfg.min_sideways_mps2;
        self.motion = if walking {
            Motion::Walking
        } else if energy > 0.5 {
            Motion::Handling
        } else {
            Motion::Still
        };
        if !walking {
            self.was_walking = false;
            let y_world = self.orientation.attitude() * Vector3::y();
            let on_leg = y_world.z.abs() >= 0.77;
            if on_leg && self.step_hz > 0.0 && self.last_walking_t.is_some() {
                let w = 2.0 * PI * self.step_hz / fs;
                let stride = (libm::round(4.0 * PI / w) as usize).clamp(2, filled);
                let weak = 2.0 * self.vertical.direct_recent(w, stride).norm() / stride as f64;
                if weak >= WEAK_STEP_MPS2 {
                    self.weak_stepping_s += 1.0 / fs;
                } else {
                    self.weak_stepping_s = 0.0;
                }
            } else {
                self.weak_stepping_s = 0.0;
            }
            return None;
        }
        self.step_hz = f;
        self.confidence =
            ((share - self.cfg.min_peak_share) / (1.0 - self.cfg.min_peak_share)).clamp(0.0, 1.0);
        self.update_direction(omega, filled);
        let before = libm::floor(self.phase);
        if !self.was_walking {
            // Onset: the window already holds the first steps; count its active tail, but never
            // time already counted before a short drop-out of the walking test.
            let mut active = self.active_ticks(fs) as f64 / fs;
            if let Some(last) = self.last_walking_t {
                let gap = crate::event::dt_s(t, last);
                // A phone on the leg (pocket: its +y near vertical) only moves when the leg does,
                // so a step rhythm that stayed visible through a drop-out of the walking test
                // was stepping (a slow-down, a turn at a goal). A phone held in front moves with
                // the hands too, so it gets no such credit.
                active = active.min(gap).max(self.weak_stepping_s.min(gap));
            }
            self.weak_stepping_s = 0.0;
            self.phase += f * active;
        } else {
            self.phase += f / fs;
        }
        self.was_walking = true;
        self.last_walking_t = Some(t);
        let steps = (libm::floor(self.phase) - before).max(0.0) as u32;
        if steps == 0 {
            return None;
        }
        let heading = self.heading_world_rad()?;
        let heading = self.guarded_heading(heading, t);
        self.stats.steps += steps as u64;
        let (a, f_ref) = (self.cfg.cadence_weight, self.cfg.reference_step_hz);
        let mut length = self.cfg.stride_scale * f_ref * (1.0 - a + a * f / f_ref) * steps as f64;
        if self.cfg.amplitude_exponent != 0.0 {
            // (The walking test keeps the amplitude at least `min_amplitude_mps2` > 0.)
            let amplitude = self.last_spectrum.1.max(self.cfg.min_amplitude_mps2);
            length *= libm::pow(amplitude / self.cfg.reference_amplitude_mps2, self.cfg.amplitude_exponent);
        }
        let yaw_var = self.orientation.yaw_std() * self.orientation.yaw_std();
        Some(StepEvent {
            t_ns: t,
            length_m: length,
            heading_world_rad: heading,
            length_var: (0.08 * length) * (0.08 * length),
            heading_var: yaw_var + {
                let d = 0.1 + 0.3 * (1.0 - self.confidence);
                d * d
            },
            step_hz: f,
            steps,
            confidence: self.confidence,
        })
    }

    /// Where a phone held in front points (world, horizontal unit vector): its top (+y), or
    /// in a landscape grip the side edge (±x) that is raised most — a phone held to be read
    /// leans back toward the face, so its edge away from the walker is its highest. A phone
    /// within 8° of flat has no raised edge and counts as upright (+y). None when that axis is
    /// more than 50° from horizontal (the phone upright, or along the leg in a pocket).
    fn front_axis(&self) -> Option<(f64, f64)> {
        let q = self.orientation.attitude();
        let y = q * Vector3::y();
        let x = q * Vector3::x();
        let axis = if x.z.abs() > y.z.abs() && x.z.abs() >= 0.14 { x * x.z.signum() } else { y };
        if axis.z.abs() >= 0.77 {
            return None;
        }
        let n = libm::sqrt(axis.x * axis.x + axis.y * axis.y);
        Some((axis.x / n, axis.y / n))
    }

    /// The heading a step walks along: its walking heading, or the OS heading of the phone's
    /// top (+y, when within 60° of horizontal) when the walking heading strays more than the
    /// guard's angle from it.
    fn guarded_heading(&mut self, heading: f64, t: TimeNs) -> f64 {
        let (Some(limit), Some((t_os, q))) = (self.cfg.os_heading_guard_rad, self.os_attitude) else {
            return heading;
        };
        if crate::event::dt_s(t, t_os).abs() > OS_HEADING_MAX_AGE_S {
            return heading;
        }
        let [w, x, y, z] = q;
        let q_os = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
        let a = q_os * Vector3::y();
        if libm::sqrt(a.x * a.x + a.y * a.y) < 0.5 {
            return heading;
        }
        let os_front = libm::atan2(a.y, a.x);
        if crate::math::wrap_angle(heading - os_front).abs() > limit {
            self.stats.guarded_steps += 1;
            return os_front;
        }
        heading
    }

    /// Carries a re-grip into the walking direction at once; true while one is followed. A
    /// phone held in front and tilted toward the face has its screen's normal leaning back
    /// toward the walker, so minus the normal's horizontal part points forward. A re-grip
    /// (portrait to landscape and back) turns the phone about that normal: it leaves this
    /// direction where it was, while the device's twist yaw, and with it the walking direction
    /// relative to the yaw, moves by about the turn. The turn shows in the azimuth of the
    /// world's up within the screen's plane: when it moves more than 30° from its slowly
    /// followed reference, the relative walking direction turns with the forward direction's
    /// change relative to the yaw, tick by tick, until the grip has been still for
    /// [`GRIP_SETTLE_TICKS`]. Without this the gait's own direction needed a stride after the
    /// re-grip and two disagreeing measurements: four or five steps about 90° off.
    fn follow_grip(&mut self) -> bool {
        let q = self.orientation.attitude();
        let up = q.inverse() * Vector3::z();
        let in_screen = libm::sqrt(up.x * up.x + up.y * up.y);
        // Held in front: screen up within 75° of the sky, tilted at least 15° from flat (below
        // that the azimuth and the normal's lean are noise; the public traces' phones are held
        // within about 6° of flat). Out of that pose the grip is forgotten, so that a tick is
        // never compared with a grip from before the phone was laid flat or lowered (a false
        // re-grip otherwise; `docs/experiments/gait-odometry.md`).
        if up.z < 0.26 || in_screen < 0.26 {
            self.grip = None;
            return false;
        }
        let azimuth = libm::atan2(up.x, up.y);
        let normal = q * Vector3::z();
        let n = libm::sqrt(normal.x * normal.x + normal.y * normal.y);
        let (yc, ys) = self.twist_yaw();
        let (fx, fy) = (-normal.x / n, -normal.y / n);
        let forward = (yc * fx + ys * fy, yc * fy - ys * fx);
        let Some(grip) = self.grip.as_mut() else {
            self.grip = Some(Grip { azimuth, forward, following: 0, last_azimuth: azimuth });
            return false;
        };
        let step = crate::math::wrap_angle(azimuth - grip.last_azimuth).abs();
        grip.last_azimuth = azimuth;
        let change = crate::math::wrap_angle(azimuth - grip.azimuth);
        let regrip = grip.following == 0 && change.abs() > 30f64.to_radians();
        if grip.following > 0 || regrip {
            // Rotate by the forward direction's change: new = old · (forward / reference).
            // The increments telescope: over a whole re-grip the walking direction turns by
            // the change between its first and its last tick.
            let r = grip.forward;
            let (dc, ds) = (forward.0 * r.0 + forward.1 * r.1, forward.1 * r.0 - forward.0 * r.1);
            if let Some((rc, rs)) = self.relative_dir {
                self.relative_dir = Some((rc * dc - rs * ds, rs * dc + rc * ds));
            }
            grip.azimuth = azimuth;
            grip.forward = forward;
            // Followed until the grip has been still for GRIP_SETTLE_TICKS.
            if regrip || step > 3f64.to_radians() {
                grip.following = GRIP_SETTLE_TICKS;
            } else {
                grip.following -= 1;
            }
            if regrip {
                self.stats.regrips += 1;
                self.disagreements = 0;
            }
            true
        } else {
            // Settled: the reference follows slowly (about 1.3 s at 15 Hz), so that a re-grip
            // (a quarter turn in about a second) leaves it behind instead of dragging it along.
            grip.azimuth += 0.05 * change;
            grip.forward = blend_unit(grip.forward, forward, 0.05);
            false
        }
    }

    /// Measures the walking direction at the step frequency and folds it into the smoothed
    /// device-frame direction.
    fn update_direction(&mut self, omega: f64, filled: usize) {
        // While a re-grip is followed, the stride's phasors, its mean yaw and the phone's +y
        // mix the grips before and after: no measurement.
        if self.follow_grip() {
            return;
        }
        // Over the last stride (two steps) only: fresh after a turn or a re-grip, and the
        // sideways sway at half the step frequency cancels over a whole stride.
        let m = (libm::round(4.0 * PI / omega) as usize).clamp(1, filled.max(1));
        let [v, he, hn] = SlidingDft::direct_recent_each([&self.vertical, &self.east, &self.north], omega, m);
        // Major axis of the ellipse traced by (Re, Im) of (he, hn): principal eigenvector of
        // M = a·aᵀ + b·bᵀ with a = (he.re, hn.re), b = (he.im, hn.im).
        let (mxx, myy, mxy) =
            (he.re * he.re + he.im * he.im, hn.re * hn.re + hn.im * hn.im, he.re * hn.re + he.im * hn.im);
        let axis = 0.5 * libm::atan2(2.0 * mxy, mxx - myy);
        let (ux, uy) = (libm::cos(axis), libm::sin(axis));
        // Phasor of the acceleration along the axis, relative to the vertical phasor.
        let along = he.scale(ux).plus(hn.scale(uy));
        let rel = along.times(v.conj()).times(Complex::from_polar(1.0, -self.cfg.forward_phase_rad));
        let strength = rel.norm();
        if strength <= 0.0 {
            return;
        }
        // |cos| small: the phase says neither forward nor backward.
        let cos = rel.re / strength;
        if cos.abs() < 0.3 {
            self.stats.ambiguous_directions += 1;
            return;
        }
        // A turn inside the window mixes two directions: measure only on straight stretches
        // (yaw spread within about ±15°); through turns the gyro carries the heading.
        if self.relative_dir.is_some() && self.yaw_straightness(m) < STRAIGHT_RESULTANT {
            return;
        }
        let sign = cos.signum();
        let (wx, wy) = (sign * ux, sign * uy);
        // Relative to the device's mean yaw over the same stride (a turn moves both alike).
        let (yc, ys) = self.mean_yaw(m);
        let relative = |x: f64, y: f64| (yc * x + ys * y, yc * y - ys * x);
        let d = relative(wx, wy);
        // Pose prior: a phone held in front points its top (+y, or in landscape its raised side
        // edge) where the person walks. Used when that axis is within 50° of horizontal and
        // the gait direction agrees with it.
        let prior = self.front_axis().map(|(x, y)| relative(x, y));
        let agree = |a: (f64, f64), b: (f64, f64)| a.0 * b.0 + a.1 * b.1 > 0.5;
        let target = match prior {
            Some(p) if agree(p, d) => p,
            _ => d,
        };
        match self.relative_dir {
            None => self.relative_dir = Some(target),
            Some(cur) if agree(cur, d) => {
                self.disagreements = 0;
                self.relative_dir = Some(blend_unit(cur, target, 0.15 + 0.25 * cos.abs()));
            }
            Some(_) => {
                self.disagreements += 1;
                if self.disagreements >= 2 {
                    // Persistent disagreement: the phone was re-gripped.
                    self.stats.direction_reseeds += 1;
                    self.relative_dir = Some(target);
                    self.disagreements = 0;
                }
            }
        }
    }
}

#[cfg(all(test, feature = "sim"))]
mod tests;
