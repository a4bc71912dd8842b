//! Wi-Fi maps: one GP field per BSSID (RSSI mean and variance) plus a detection-probability
//! map, learned from positioned survey walks.
//!
//! - **Observations** are placed at each entry's `last_seen` time, not the scan time (Android
//!   returns cached entries that are seconds old), and one (BSSID, last_seen) pair counts once.
//! - **Detection**: a scan *detects* a BSSID when it holds an entry seen since the previous
//!   scan; otherwise the scan is a non-detection at the scan's position. The detection
//!   probability is a kernel-smoothed rate with a Beta prior — "not heard" is information the
//!   particle filter uses, and a GP over RSSI alone cannot say where an AP goes silent.
//! - **RSSI field**: observations binned (1.5 m cells, grown until ≤ `max_bins`), GP
//!   hyper-parameters fitted per BSSID by maximum marginal likelihood on an even subset of the
//!   bins, the posterior from all bins, evaluated on grids over the BSSID's own area.

use super::FieldError;
use super::binning::{bin_at_most, subsample};
use super::gp::{ExactGp, FitOptions, GpBounds, MeanMode, SeHyper, fit_hyper};
use super::grid::GridSpec;
use super::pathloss::PathLoss;
use super::survey::SurveyTrack;
use crate::event::{Bssid, SensorEvent, TimeNs};
use crate::geometry::{Aabb, Vec2};
use alloc::collections::{BTreeMap, BTreeSet};
use alloc::vec;
use alloc::vec::Vec;

/// Cached entries older than this at scan time are ignored (their position is unreliable).
const MAX_ENTRY_AGE_NS: TimeNs = 30_000_000_000;

/// Quantisation of the RSSI mean: −120 dBm + 0.5 dB steps (u8: up to +7.5 dBm).
pub const RSSI_OFFSET_DBM: f64 = -120.0;
pub const RSSI_STEP_DB: f64 = 0.5;
/// Quantisation of the latent standard deviation: 0.1 dB steps up to 25.5 dB.
pub const STD_STEP_DB: f64 = 0.1;

/// Tuning of the Wi-Fi map builder.
#[derive(Debug, Clone, PartialEq)]
pub struct WifiMapConfig {
    /// BSSIDs with fewer distinct observations get no map.
    pub min_observations: usize,
    pub bin_m: f64,
    pub max_bins: usize,
    /// Bins used for the hyper-parameter fit (an even subset).
    pub fit_bins: usize,
    pub bounds: GpBounds,
    /// Cell of the RSSI mean grid (m).
    pub mean_cell_m: f64,
    /// Cell on which the standard deviation and detection probability are computed before
    /// being interpolated onto the mean's grid (m).
    pub coarse_cell_m: f64,
    /// Margin around the BSSID's observations covered by its grids (m).
    pub margin_m: f64,
    /// Width of the detection-rate kernel (m).
    pub detection_kernel_m: f64,
    /// Weight (pseudo-scans) of the detection prior.
    pub detection_prior_weight: f64,
    /// The GP's mean: a log-distance path loss with its exponent in this range (low, high),
    /// fitted per access point ([`PathLoss`]); `None` (the default): a constant
    /// (`docs/experiments/signal-maps.md`).
    pub path_loss_exponent: Option<(f64, f64)>,
}

impl Default for WifiMapConfig {
    fn default() -> Self {
        WifiMapConfig {
            min_observations: 20,
            bin_m: 1.5,
            max_bins: 250,
            fit_bins: 100,
            bounds: GpBounds {
                signal_var: (1.0, 900.0),
                length_scale_m: (1.0, 60.0),
                noise_var: (0.5, 150.0),
            },
            mean_cell_m: 2.0,
            coarse_cell_m: 4.0,
            margin_m: 10.0,
            detection_kernel_m: 4.0,
            detection_prior_weight: 1.0,
            path_loss_exponent: None,
        }
    }
}

/// Survey data of all logs, per BSSID: positioned observations and scans.
#[derive(Debug, Clone, Default)]
pub struct WifiSurvey {
    /// Positioned (position, RSSI dBm) per BSSID.
    pub observations: BTreeMap<Bssid, Vec<([f64; 2], f64)>>,
    /// Every positioned scan: where, and which BSSIDs it freshly detected (sorted).
    pub scans: Vec<ScanRecord>,
    /// Entries dropped: outside the tapped interval, too old, or invalid.
    pub dropped_entries: u64,
}

/// One positioned scan.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanRecord {
    pub p: [f64; 2],
    pub detected: Vec<Bssid>,
    /// The fresh readings: BSSID, position at `last_seen`, RSSI (dBm).
    pub readings: Vec<(Bssid, [f64; 2], f64)>,
}

impl WifiSurvey {
    /// Adds one positioned survey log.
    pub fn add_log(&mut self, events: &[SensorEvent], track: &SurveyTrack) {
        let mut scans: Vec<&crate::event::WifiScan> =
            events.iter().filter_map(|e| if let SensorEvent::Wifi(s) = e { Some(s) } else { None }).collect();
        scans.sort_by_key(|s| s.t_ns);
        let mut seen: BTreeSet<(Bssid, TimeNs)> = BTreeSet::new();
        let mut prev_t: Option<TimeNs> = None;
        for scan in scans {
            let (mut detected, mut readings) = (Vec::new(), Vec::new());
            for e in &scan.entries {
                let valid = e.rssi_dbm.is_finite()
                    && (-150.0..=20.0).contains(&e.rssi_dbm)
                    && e.last_seen_ns <= scan.t_ns.saturating_add(1_000_000_000)
                    && scan.t_ns.saturating_sub(e.last_seen_ns) <= MAX_ENTRY_AGE_NS;
                if !valid {
                    self.dropped_entries += 1;
                    continue;
                }
                // Fresh: seen since the previous scan (the first scan: within 5 s).
                let since = prev_t.unwrap_or(scan.t_ns.saturating_sub(5_000_000_000));
                let fresh = e.last_seen_ns > since;
                if fresh {
                    detected.push(e.bssid);
                }
                let at = track.position_at(e.last_seen_ns);
                if let (true, Some(p)) = (fresh, at) {
                    readings.push((e.bssid, [p.x, p.y], e.rssi_dbm as f64));
                }
                if !seen.insert((e.bssid, e.last_seen_ns)) {
                    continue;
                }
                match at {
                    Some(p) => {
                        self.observations.entry(e.bssid).or_default().push(([p.x, p.y], e.rssi_dbm as f64))
                    }
                    None => self.dropped_entries += 1,
                }
            }
            prev_t = Some(scan.t_ns);
            if let Some(p) = track.position_at(scan.t_ns) {
                detected.sort();
                detected.dedup();
                self.scans.push(ScanRecord { p: [p.x, p.y], detected, readings });
            }
        }
    }

    /// The survey of many logs, each with its track (`None`: not positionable, skipped).
    pub fn from_logs(logs: &[&[SensorEvent]], tracks: &[Option<SurveyTrack>]) -> WifiSurvey {
        let mut w = WifiSurvey::default();
        for (ev, t) in logs.iter().zip(tracks) {
            if let Some(t) = t {
                w.add_log(ev, t);
            }
        }
        w
    }

    /// BSSIDs with at least `min` observations, most observed first (ties by BSSID).
    pub fn candidates(&self, min: usize) -> Vec<Bssid> {
        let mut v: Vec<(usize, Bssid)> =
            self.observations.iter().filter(|(_, o)| o.len() >= min).map(|(b, o)| (o.len(), *b)).collect();
        v.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
        v.into_iter().map(|(_, b)| b).collect()
    }
}

/// One BSSID's learned map.
#[derive(Debug, Clone, PartialEq)]
pub struct WifiField {
    pub bssid: Bssid,
    pub hyper: SeHyper,
    /// The GP's constant mean (dBm): the prediction far from all observations.
    pub mean_dbm: f64,
    pub observations: u32,
    /// RSSI mean, latent standard deviation and detection probability, interleaved per cell
    /// so that one look-up reads one spot of memory. Derived: the mean as learned, the other
    /// two interpolated from `coarse`.
    pub grid: WifiGrid,
    /// The standard deviation and detection probability as learned (smooth fields, kept on
    /// a coarser grid; this is what a bundle stores).
    pub coarse: CoarseGrids,
    /// Detection probability outside the grids.
    pub p_detect_outside: f64,
}

/// Per cell: levels of the RSSI mean (`RSSI_OFFSET_DBM + RSSI_STEP_DB·l`), of the latent
/// standard deviation (`STD_STEP_DB·l`; the observation noise is the field's `noise_var`) and
/// of the detection probability (`l/255`).
#[derive(Debug, Clone, PartialEq)]
pub struct WifiGrid {
    pub spec: GridSpec,
    pub cells: Vec<[u8; 3]>,
}

impl WifiGrid {
    pub fn is_consistent(&self) -> bool {
        self.spec.is_valid() && self.cells.len() == self.spec.cells()
    }

    /// The decoded (mean dBm, latent std dB, detection probability) of one cell.
    pub fn cell(&self, ix: u32, iy: u32) -> (f64, f64, f64) {
        let c = self.cells[iy as usize * self.spec.nx as usize + ix as usize];
        (RSSI_OFFSET_DBM + RSSI_STEP_DB * c[0] as f64, STD_STEP_DB * c[1] as f64, c[2] as f64 / 255.0)
    }
}

/// The scalar parts of a [`WifiField`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldHead {
    pub bssid: Bssid,
    pub hyper: SeHyper,
    pub mean_dbm: f64,
    pub observations: u32,
    pub p_detect_outside: f64,
}

/// Levels of the latent standard deviation and the detection probability on a coarse grid.
#[derive(Debug, Clone, PartialEq)]
pub struct CoarseGrids {
    pub spec: GridSpec,
    pub std: Vec<u8>,
    pub detect: Vec<u8>,
}

impl CoarseGrids {
    pub fn is_consistent(&self) -> bool {
        self.spec.is_valid() && self.std.len() == self.spec.cells() && self.detect.len() == self.spec.cells()
    }
}

/// Quantises a value to a u8 level (non-finite values become level 0).
fn level(v: f64, offset: f64, step: f64) -> u8 {
    let l = (v - offset) / step;
    if l.is_finite() { libm::round(l).clamp(0.0, 255.0) as u8 } else { 0 }
}

impl WifiField {
    /// Assembles a field from its learned parts: the mean levels on `fine` and the coarse
    /// grids, interpolated (bilinearly, in level space) onto the fine grid. Deterministic, so
    /// a decoded bundle equals the built one.
    pub fn from_parts(
        head: FieldHead,
        fine: GridSpec,
        mean_levels: Vec<u8>,
        coarse: CoarseGrids,
    ) -> WifiField {
        let FieldHead { bssid, hyper, mean_dbm, observations, p_detect_outside } = head;
        let interp = |plane: &[u8], idx: [usize; 4], w: [f32; 4]| -> u8 {
            let v: f32 = (0..4).map(|k| w[k] * plane[idx[k]] as f32).sum();
            libm::roundf(v).clamp(0.0, 255.0) as u8
        };
        let mut cells = Vec::with_capacity(fine.cells());
        // The coarse grids' bilinear weights at each fine cell's centre.
        coarse.spec.bilinear_at_centres(&fine, |idx, w| {
            let i = cells.len();
            cells.push([mean_levels[i], interp(&coarse.std, idx, w), interp(&coarse.detect, idx, w)]);
        });
        WifiField {
            bssid,
            hyper,
            mean_dbm,
            observations,
            grid: WifiGrid { spec: fine, cells },
            coarse,
            p_detect_outside,
        }
    }
}

/// Scratch space of [`WifiField::predict_lattice`]: each lattice coordinate's part of the
/// grid look-up (`None` off the grid).
#[derive(Debug, Clone, Default)]
pub struct LatticeAxes {
    x: Vec<Option<(u32, u32, f32)>>,
    y: Vec<Option<(u32, u32, f32)>>,
    /// On an aligned grid: each column's cell index and each row's first cell (`usize::MAX`
    /// off the grid).
    cols: Vec<usize>,
    rows: Vec<usize>,
    /// On an aligned grid: each point's cell bytes (`None` off the grid).
    vals: Vec<Option<[u8; 3]>>,
}

/// What a field predicts at one position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WifiPrediction {
    pub mean_dbm: f64,
    /// Variance of one observation there (latent + noise, dB²).
    pub var_db2: f64,
    pub p_detect: f64,
}

impl WifiField {
    /// Prediction at `p`; outside the field's grids, the prior (GP mean, prior variance).
    #[inline]
    pub fn predict(&self, p: Vec2) -> WifiPrediction {
        let spec = &self.grid.spec;
        self.predict_axes(spec.axis_inside(p.x, 0), spec.axis_inside(p.y, 1))
    }

    /// The prediction from the two axes' parts of a look-up ([`GridSpec::axis_inside`]).
    #[inline]
    fn predict_axes(&self, ax: Option<(u32, u32, f32)>, ay: Option<(u32, u32, f32)>) -> WifiPrediction {
        match (ax, ay) {
            // On a cell centre (a grid aligned with the lattice that scores the scans): weights
            // 1, 0, 0, 0, so the interpolation is that one cell's value, to the bit.
            (Some((x0, _, 0.0)), Some((y0, _, 0.0))) => {
                self.predict_cell(y0 as usize * self.grid.spec.nx as usize + x0 as usize)
            }
            (Some(a), Some(b)) => {
                let (idx, w) = self.grid.spec.weights_of(a, b);
                self.predict_with(idx, w)
            }
            _ => self.prior(),
        }
    }

    /// [`predict`](Self::predict) at the points `(xs[i], ys[j])` of a lattice for each
    /// `(i, j)` of `at`, in that order, to the same bits: the grid's axes' parts of each
    /// look-up are found once per coordinate instead of once per point (what a scan pays
    /// for every reading at every cell of the cloud). `axes` is scratch space.
    pub fn predict_lattice(
        &self,
        xs: &[f64],
        ys: &[f64],
        at: &[(u32, u32)],
        axes: &mut LatticeAxes,
        mut f: impl FnMut(WifiPrediction),
    ) {
        let spec = &self.grid.spec;
        let (ax, ay) = (&mut axes.x, &mut axes.y);
        ax.clear();
        ax.extend(xs.iter().map(|&x| spec.axis_inside(x, 0)));
        ay.clear();
        ay.extend(ys.iter().map(|&y| spec.axis_inside(y, 1)));
        // A grid aligned with the lattice (every point on a cell centre or off the grid, as
        // the maps are built): each look-up is one cell's index, column part + row part.
        // (One call of `f`, in one loop, so that it is inlined.)
        let centred = |a: &Option<(u32, u32, f32)>| a.is_none_or(|(_, _, t)| t == 0.0);
        let aligned = ax.iter().all(centred) && ay.iter().all(centred);
        let nx = spec.nx as usize;
        let (cols, rows) = (&mut axes.cols, &mut axes.rows);
        cols.clear();
        rows.clear();
        if aligned {
            cols.extend(ax.iter().map(|a| a.map_or(usize::MAX, |(x0, _, _)| x0 as usize)));
            rows.extend(ay.iter().map(|a| a.map_or(usize::MAX, |(y0, _, _)| y0 as usize * nx)));
        }
        if aligned {
            // The cells' bytes first, in a loop of loads only: each is likely a cache miss
            // (one grid among a floor's thousand), and with no arithmetic between them the
            // processor has many under way at once.
            let vals = &mut axes.vals;
            vals.clear();
            vals.extend(at.iter().map(|&(i, j)| {
                let (c, r) = (cols[i as usize], rows[j as usize]);
                (c != usize::MAX && r != usize::MAX).then(|| self.grid.cells[r + c])
            }));
            for v in vals.iter() {
                f(v.map_or_else(|| self.prior(), |v| self.cell_value(v)))
            }
        } else {
            for &(i, j) in at {
                f(self.predict_axes(ax[i as usize], ay[j as usize]))
            }
        }
    }

    /// Outside the grid: the prior (GP mean, prior variance, detection outside).
    #[inline]
    fn prior(&self) -> WifiPrediction {
        WifiPrediction {
            mean_dbm: self.mean_dbm,
            var_db2: self.hyper.signal_var + self.hyper.noise_var,
            p_detect: self.p_detect_outside,
        }
    }

    /// The prediction at one cell's centre: [`predict_with`](Self::predict_with) with weights
    /// 1, 0, 0, 0, to the same bits (1·v = v, and adding 0·w = +0 changes nothing).
    #[inline]
    fn predict_cell(&self, i: usize) -> WifiPrediction {
        self.cell_value(self.grid.cells[i])
    }

    /// The prediction of one cell's stored bytes.
    #[inline]
    fn cell_value(&self, v: [u8; 3]) -> WifiPrediction {
        let s = STD_STEP_DB * v[1] as f32 as f64;
        WifiPrediction {
            mean_dbm: RSSI_OFFSET_DBM + RSSI_STEP_DB * v[0] as f32 as f64,
            var_db2: s * s + self.hyper.noise_var,
            p_detect: v[2] as f32 as f64 * (1.0 / 255.0),
        }
    }

    /// The interpolated prediction from four cells and their weights.
    #[inline]
    pub(crate) fn predict_with(&self, idx: [usize; 4], w: [f32; 4]) -> WifiPrediction {
        let c = &self.grid.cells;
        let mut acc = [0.0f32; 3];
        for k in 0..4 {
            let v = c[idx[k]];
            acc[0] += w[k] * v[0] as f32;
            acc[1] += w[k] * v[1] as f32;
            acc[2] += w[k] * v[2] as f32;
        }
        let s = STD_STEP_DB * acc[1] as f64;
        WifiPrediction {
            mean_dbm: RSSI_OFFSET_DBM + RSSI_STEP_DB * acc[0] as f64,
            var_db2: s * s + self.hyper.noise_var,
            p_detect: acc[2] as f64 * (1.0 / 255.0),
        }
    }
}

/// All BSSID fields of a floor, sorted by BSSID.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WifiMap {
    /// Sorted by BSSID, one field each.
    fields: Vec<WifiField>,
    /// The fields' BSSIDs in their order: the look-up's binary search reads this compact
    /// array (8 bytes an entry) instead of one 192-byte field per probe, each probe a cache
    /// miss on a floor of a thousand maps. (The fields are read-only after `new`, so the
    /// two cannot disagree.)
    bssids: Vec<Bssid>,
}

impl WifiMap {
    pub fn new(mut fields: Vec<WifiField>) -> WifiMap {
        fields.sort_by_key(|f| f.bssid);
        fields.dedup_by_key(|f| f.bssid);
        let bssids = fields.iter().map(|f| f.bssid).collect();
        WifiMap { fields, bssids }
    }

    /// The fields, sorted by BSSID (indices as [`index_of`](Self::index_of) gives them).
    pub fn fields(&self) -> &[WifiField] {
        &self.fields
    }

    /// Index of a BSSID's field (binary search); `None` for BSSIDs without a map.
    pub fn index_of(&self, bssid: Bssid) -> Option<usize> {
        self.bssids.binary_search(&bssid).ok()
    }

    pub fn field(&self, bssid: Bssid) -> Option<&WifiField> {
        self.index_of(bssid).map(|i| &self.fields[i])
    }
}

/// Learns one BSSID's field from the survey. `floor` bounds the grids.
pub fn build_field(
    survey: &WifiSurvey,
    bssid: Bssid,
    floor: &Aabb,
    cfg: &WifiMapConfig,
) -> Result<WifiField, FieldError> {
    let obs = survey.observations.get(&bssid).ok_or(FieldError::NoData)?;
    if obs.len() < cfg.min_observations.max(2) {
        return Err(FieldError::NoData);
    }
    let (data, _cell) = bin_at_most(obs, cfg.bin_m, cfg.max_bins);
    if data.len() < 2 {
        return Err(FieldError::NoData);
    }
    let (raw_mean, v) = data.moments();
    let within = if data.observations() > data.len() as f64 {
        data.within_ss / (data.observations() - data.len() as f64)
    } else {
        v / 4.0
    };
    let clamp = |x: f64, b: (f64, f64)| x.clamp(b.0, b.1);
    let start = SeHyper {
        signal_var: clamp(v.max(1.0), cfg.bounds.signal_var),
        length_scale_m: clamp(8.0, cfg.bounds.length_scale_m),
        noise_var: clamp(within.max(1.0), cfg.bounds.noise_var),
    };
    // With a path-loss mean, the GP models what that mean leaves.
    let path_loss = cfg.path_loss_exponent.and_then(|n| PathLoss::fit(&subsample(&data, cfg.fit_bins), n));
    let (data, start) = match &path_loss {
        Some((m, left)) => (
            m.residuals(&data),
            SeHyper { signal_var: clamp((v * left).max(1.0), cfg.bounds.signal_var), ..start },
        ),
        None => (data, start),
    };
    let opts = FitOptions { bounds: cfg.bounds, starts: vec![start], max_iterations: 60 };
    let fit = fit_hyper(&subsample(&data, cfg.fit_bins), MeanMode::Estimated, &opts)?;
    let gp = ExactGp::new(&data, fit.hyper, MeanMode::Estimated)?;
    // The BSSID's area: its observations plus a margin, within the floor.
    let mut lo = Vec2::new(f64::INFINITY, f64::INFINITY);
    let mut hi = Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
    for (p, _) in obs {
        lo = Vec2::new(lo.x.min(p[0]), lo.y.min(p[1]));
        hi = Vec2::new(hi.x.max(p[0]), hi.y.max(p[1]));
    }
    let (mut lo, mut hi) =
        (lo - Vec2::new(cfg.margin_m, cfg.margin_m), hi + Vec2::new(cfg.margin_m, cfg.margin_m));
    if !floor.is_empty() {
        lo = Vec2::new(lo.x.max(floor.min.x), lo.y.max(floor.min.y));
        hi = Vec2::new(hi.x.min(floor.max.x), hi.y.min(floor.max.y));
    }
    if !(hi.x > lo.x && hi.y > lo.y) {
        return Err(FieldError::Invalid("observations lie outside the floor"));
    }
    // The grids' corner on a multiple of the mean's cell: the cell centres are then the
    // points (k + ½)·cell at which the localizer's Wi-Fi lattice of the same cell scores a
    // scan, and each of its look-ups reads one cell instead of interpolating four
    // ([`WifiField::predict_lattice`]).
    if cfg.mean_cell_m.is_finite() && cfg.mean_cell_m > 0.0 {
        let snap = |v: f64| libm::floor(v / cfg.mean_cell_m) * cfg.mean_cell_m;
        lo = Vec2::new(snap(lo.x), snap(lo.y));
    }
    let fine = GridSpec::covering(lo, hi, cfg.mean_cell_m);
    let coarse = GridSpec::covering(lo, hi, cfg.coarse_cell_m);
    // Each cell's mean is the mean of the prediction at its four corners: the particles
    // that a cell's value scores are spread over it, and the survey's positions (odometry
    // between taps) blur the map by metres (`docs/experiments/signal-maps.md`).
    // The corners as the centres of a grid shifted by half a cell, one more each way.
    let h = 0.5 * fine.cell_m;
    let at_corners = GridSpec {
        origin: [fine.origin[0] - h, fine.origin[1] - h],
        nx: fine.nx + 1,
        ny: fine.ny + 1,
        ..fine
    };
    let cx = at_corners.nx as usize;
    let mut corners = gp.predict_mean_grid(at_corners.origin, at_corners.cell_m, cx, at_corners.ny as usize);
    if let Some((m, _)) = &path_loss {
        for iy in 0..at_corners.ny {
            for ix in 0..at_corners.nx {
                corners[iy as usize * cx + ix as usize] += m.at(at_corners.center(ix, iy));
            }
        }
    }
    let mean_vals: Vec<f64> = (0..fine.ny as usize)
        .flat_map(|iy| (0..fine.nx as usize).map(move |ix| (ix, iy)))
        .map(|(ix, iy)| {
            let (r0, r1) = (iy * cx, (iy + 1) * cx);
            0.25 * (corners[r0 + ix] + corners[r0 + ix + 1] + corners[r1 + ix] + corners[r1 + ix + 1])
        })
        .collect();
    let std_vals: Vec<f64> = gp
        .predict_grid(coarse.origin, coarse.cell_m, coarse.nx as usize, coarse.ny as usize)
        .into_iter()
        .map(|(_, var)| libm::sqrt(var))
        .collect();
    let (detect_vals, p_out) = detection_grid(survey, bssid, &coarse, cfg);
    let coarse = CoarseGrids {
        spec: coarse,
        std: std_vals.iter().map(|v| level(*v, 0.0, STD_STEP_DB)).collect(),
        detect: detect_vals.iter().map(|v| level(*v, 0.0, 1.0 / 255.0)).collect(),
    };
    let head = FieldHead {
        bssid,
        hyper: fit.hyper,
        // Outside the grids (beyond the margin): the observations' mean level.
        mean_dbm: if path_loss.is_some() { raw_mean } else { gp.mean() },
        observations: obs.len() as u32,
        p_detect_outside: p_out,
    };
    Ok(WifiField::from_parts(
        head,
        fine,
        mean_vals.iter().map(|v| level(*v, RSSI_OFFSET_DBM, RSSI_STEP_DB)).collect(),
        coarse,
    ))
}

/// Kernel-smoothed detection rate on `spec` with a Beta prior at the rate of the scans in the
/// area; also the rate outside the area.
fn detection_grid(
    survey: &WifiSurvey,
    bssid: Bssid,
    spec: &GridSpec,
    cfg: &WifiMapConfig,
) -> (Vec<f64>, f64) {
    let (nx, ny) = (spec.nx as usize, spec.ny as usize);
    let mut hits = vec![0.0f64; nx * ny];
    let mut weight = vec![0.0f64; nx * ny];
    let h = cfg.detection_kernel_m.max(0.1);
    let reach = 3.0 * h;
    let (mut in_n, mut in_hit, mut out_n, mut out_hit) = (0.0, 0.0, 0.0, 0.0);
    for s in &survey.scans {
        let d = s.detected.binary_search(&bssid).is_ok();
        let p = Vec2::new(s.p[0], s.p[1]);
        if spec.contains(p) {
            in_n += 1.0;
            in_hit += d as u8 as f64;
        } else {
            out_n += 1.0;
            out_hit += d as u8 as f64;
        }
        let span = |c: f64, o: f64, n: usize| {
            let a = libm::floor((c - reach - o) / spec.cell_m).max(0.0) as usize;
            let b = (libm::ceil((c + reach - o) / spec.cell_m).max(0.0) as usize).min(n);
            (a.min(n), b)
        };
        let (fx0, fx1) = span(s.p[0], spec.origin[0], nx);
        let (fy0, fy1) = span(s.p[1], spec.origin[1], ny);
        for iy in fy0..fy1 {
            for ix in fx0..fx1 {
                let c = spec.center(ix as u32, iy as u32);
                let (dx, dy) = (c[0] - s.p[0], c[1] - s.p[1]);
                let w = libm::exp(-(dx * dx + dy * dy) / (2.0 * h * h));
                weight[iy * nx + ix] += w;
                if d {
                    hits[iy * nx + ix] += w;
                }
            }
        }
    }
    let a = cfg.detection_prior_weight;
    let prior = (in_hit + 0.5) / (in_n + 1.0);
    let vals = hits.iter().zip(&weight).map(|(hh, w)| (hh + a * prior) / (w + a)).collect();
    (vals, (out_hit + 0.5 * a * 0.02) / (out_n + a))
}

/// Builds every field for BSSIDs with enough observations, in the order of
/// [`WifiSurvey::candidates`]. BSSIDs whose fit fails are skipped (returned count).
pub fn build_map(survey: &WifiSurvey, floor: &Aabb, cfg: &WifiMapConfig) -> (WifiMap, usize) {
    let mut failed = 0;
    let mut fields = Vec::new();
    for b in survey.candidates(cfg.min_observations) {
        match build_field(survey, b, floor, cfg) {
            Ok(f) => fields.push(f),
            Err(_) => failed += 1,
        }
    }
    (WifiMap::new(fields), failed)
}

/// The equicorrelation ρ of one scan's RSSI residuals, measured on the surveys: for each
/// positioned scan, the residuals of its fresh readings of mapped BSSIDs (detection
/// probability ≥ 0.3) against `map` at their own positions, standardised by the map's
/// variance plus `extra_var_db2`; then the moment estimate
/// ρ = Σ_scans Σ_{i≠j} uᵢuⱼ / Σ_scans n(n−1), divided by the mean u². What the localizer's
/// scan weighting n/(1 + (n−1)ρ) needs (`PhoneConfig::wifi_correlation`): a scan whose
/// readings share an offset (the body's shadow, the phone's gain, a position error of the
/// survey) is worth fewer independent readings. In sample (the map was fitted to these
/// readings): on site1/F1 0.17–0.19 in sample against 0.19 on held-out surveys (example
/// `diag_wifi`). `None` with fewer than 20 scans of two readings or more, or no spread.
pub fn scan_correlation(map: &WifiMap, survey: &WifiSurvey, extra_var_db2: f64) -> Option<f64> {
    let (mut cross, mut pairs, mut sq, mut n_all, mut scans) = (0.0, 0.0, 0.0, 0.0, 0usize);
    let mut u = Vec::new();
    for s in &survey.scans {
        u.clear();
        for &(b, p, z) in &s.readings {
            let Some(f) = map.field(b) else { continue };
            let pr = f.predict(Vec2::new(p[0], p[1]));
            let var = pr.var_db2 + extra_var_db2;
            if pr.p_detect >= 0.3 && var > 0.0 && z.is_finite() {
                u.push((z - pr.mean_dbm) / libm::sqrt(var));
            }
        }
        if u.len() < 2 {
            continue;
        }
        let n = u.len() as f64;
        let s1: f64 = u.iter().sum();
        let s2: f64 = u.iter().map(|x| x * x).sum();
        cross += s1 * s1 - s2;
        pairs += n * (n - 1.0);
        sq += s2;
        n_all += n;
        scans += 1;
    }
    if scans < 20 || sq <= 0.0 {
        return None;
    }
    let rho = cross / pairs / (sq / n_all);
    rho.is_finite().then(|| rho.clamp(0.0, 0.9))
}
