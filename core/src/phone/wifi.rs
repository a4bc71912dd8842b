//! The Wi-Fi model (thesis §6.3): which scans are used, and the likelihood of a scan's fresh
//! readings at each particle. A reading scores log p_detect + log t_ν(z; μ, σ²) with the map's
//! mean and variance (latent + noise + [`PhoneConfig::wifi_extra_var_db2`]; a heavy tail,
//! thesis eq. 3.48), at the particle's position a little after the reading was heard (kept in
//! the position history). The whole scan is tempered by one exponent: its readings share
//! the phone's offset, the body's shadowing and the map's spatially correlated errors, so with
//! an equal correlation ρ between the residuals of n readings they carry the information of
//! n/(1 + (n−1)ρ) independent ones.

use super::config::{MAX_WIFI_LEAD_S, PhoneConfig, WifiMode, seconds_ns};
use super::history::History;
use super::{Particle, PhoneMaps, PhoneStats};
use crate::event::{TimeNs, WifiScan};
use crate::field::wifi::LatticeAxes;
use crate::geometry::Vec2;
use alloc::collections::{BTreeMap, VecDeque};
use alloc::vec::Vec;

/// A fresh reading of a mapped BSSID: the field's index in the map, the RSSI (dBm) and when
/// the OS last saw the access point (ns).
pub(crate) type Reading = (usize, f64, TimeNs);

/// The Wi-Fi model's state: which scans are used (their times, the throttle).
#[derive(Debug, Default)]
pub(crate) struct WifiModel {
    /// Times of the scans used within the last two minutes ([`WifiMode::Throttled`]).
    scan_times: VecDeque<TimeNs>,
    /// The previous scan's time: a reading is fresh when it was seen after it.
    prev_scan_t: Option<TimeNs>,
    /// The last scan with readings to use, and the weight of that scan for its time since the
    /// one used before it ([`PhoneConfig::wifi_decorrelation_s`]).
    last_used_t: Option<TimeNs>,
    time_weight: f64,
}

impl WifiModel {
    /// The previous scan's time.
    pub(crate) fn prev_scan_t(&self) -> Option<TimeNs> {
        self.prev_scan_t
    }

    /// The weight (0..1] of the scan [`Self::readings`] last returned: the time since the scan
    /// used before it over [`PhoneConfig::wifi_decorrelation_s`], at most 1 (1 for the first
    /// scan, or with no decorrelation time).
    pub(crate) fn time_weight(&self) -> f64 {
        self.time_weight
    }

    /// The fresh readings of mapped BSSIDs in `scan`, when the scan is to be used: not out of
    /// order, not a minute away from the IMU clock (`last_imu_t`; a corrupt timestamp that
    /// would poison the freshness test of the scans after it), allowed by `cfg.wifi`, and
    /// holding a reading seen since the previous scan (up to 1 s after its own time) of a
    /// BSSID the map knows. Counts what it refuses in `stats`.
    pub(crate) fn readings(
        &mut self,
        scan: &WifiScan,
        last_imu_t: Option<TimeNs>,
        maps: &PhoneMaps,
        cfg: &PhoneConfig,
        stats: &mut PhoneStats,
    ) -> Option<Vec<Reading>> {
        let fresh_since = self.accept(scan, last_imu_t, cfg, stats)?;
        let mut readings: Vec<Reading> = Vec::new();
        for e in fresh_entries(scan, fresh_since) {
            match maps.wifi.index_of(e.bssid) {
                Some(k) => readings.push((k, e.rssi_dbm as f64, e.last_seen_ns)),
                None => stats.unknown_bssids += 1,
            }
        }
        if readings.is_empty() {
            stats.scans_uninformative += 1;
            return None;
        }
        stats.scans_used += 1;
        stats.wifi_readings += readings.len() as u64;
        self.mark_used(scan.t_ns, cfg);
        Some(readings)
    }

    /// Whether `scan` is to be used at all (not out of order, not a minute away from the IMU
    /// clock `last_imu_t`, allowed by `cfg.wifi`), and if so since when a reading is fresh
    /// (the previous scan's time; 5 s before the first scan). Counts what it refuses.
    pub(crate) fn accept(
        &mut self,
        scan: &WifiScan,
        last_imu_t: Option<TimeNs>,
        cfg: &PhoneConfig,
        stats: &mut PhoneStats,
    ) -> Option<TimeNs> {
        let off_clock =
            last_imu_t.is_some_and(|t| scan.t_ns.saturating_sub(t).unsigned_abs() > 60_000_000_000);
        if self.prev_scan_t.is_some_and(|p| scan.t_ns < p) || off_clock {
            stats.scans_bad_time += 1;
            return None;
        }
        let fresh_since = self.prev_scan_t.unwrap_or(scan.t_ns.saturating_sub(5_000_000_000));
        self.prev_scan_t = Some(scan.t_ns);
        match cfg.wifi {
            WifiMode::Off => return None,
            WifiMode::Throttled => {
                while self.scan_times.front().is_some_and(|t| scan.t_ns.saturating_sub(*t) >= 120_000_000_000)
                {
                    self.scan_times.pop_front();
                }
                let gap = seconds_ns(cfg.throttled_gap_s, 30.0);
                if self.scan_times.len() >= 4
                    || self.scan_times.back().is_some_and(|t| scan.t_ns.saturating_sub(*t) < gap)
                {
                    stats.scans_throttled += 1;
                    return None;
                }
                self.scan_times.push_back(scan.t_ns);
            }
            WifiMode::All => {}
        }
        Some(fresh_since)
    }

    /// A scan at `t` is used: its weight for the time since the one used before it.
    pub(crate) fn mark_used(&mut self, t: TimeNs, cfg: &PhoneConfig) {
        let tau = seconds_ns(cfg.wifi_decorrelation_s, 600.0);
        self.time_weight = match self.last_used_t {
            Some(last) if tau > 0 => (t.saturating_sub(last) as f64 / tau as f64).clamp(1e-3, 1.0),
            _ => 1.0,
        };
        self.last_used_t = Some(t);
    }
}

/// The entries of `scan` heard since `fresh_since` (and at most 1 s after the scan's time).
pub(crate) fn fresh_entries(
    scan: &WifiScan,
    fresh_since: TimeNs,
) -> impl Iterator<Item = &crate::event::WifiEntry> {
    scan.entries.iter().filter(move |e| {
        e.last_seen_ns > fresh_since && e.last_seen_ns <= scan.t_ns.saturating_add(1_000_000_000)
    })
}

/// Each particle's log-likelihood of a scan's `readings` (untempered): every reading scored
/// at the particle's position `cfg.wifi_lead_s` after it was heard ([`History::entry_for`]),
/// or where the particle is now (`now`) when the history has no entry for it. Readings are
/// grouped by the history entry their time falls on; each reading is evaluated once per
/// occupied lattice cell, summed per cell, and the sums spread over the particles once per
/// group.
pub(crate) fn scan_loglik(
    history: &mut History,
    now: &[Particle],
    readings: &[Reading],
    maps: &PhoneMaps,
    cfg: &PhoneConfig,
) -> Vec<f64> {
    let n = now.len();
    let lead_ns = seconds_ns(cfg.wifi_lead_s, MAX_WIFI_LEAD_S);
    let hist: Vec<Option<usize>> =
        readings.iter().map(|(_, _, t)| history.entry_for(*t, lead_ns, n)).collect();
    let mut ll = alloc::vec![0.0f64; n];
    // The current cloud's cells: for readings without a usable history entry (none yet, or
    // one from before a re-initialisation).
    let current_cells = hist.iter().any(|h| h.is_none()).then(|| {
        let current: Vec<Vec2> = now.iter().map(|q| q.p).collect();
        Cells::of(&current, cfg.wifi_cell_m)
    });
    for i in hist.iter().flatten() {
        history.cells_at(*i, cfg.wifi_cell_m);
    }
    let mut order: Vec<usize> = (0..readings.len()).collect();
    order.sort_by_key(|&r| hist[r]);
    let mut at = 0;
    let mut per_cell: Vec<f64> = Vec::new();
    let mut sums: Vec<ReadingsLoglik> = Vec::new();
    let (mut lattice, mut axes) = (Lattice::default(), LatticeAxes::default());
    while at < order.len() {
        let h = hist[order[at]];
        let end = at + order[at..].iter().take_while(|&&r| hist[r] == h).count();
        let cells = match h {
            Some(i) => history.cells(i),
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
                    a.add(pr, z, cfg);
                }
            });
        }
        per_cell.clear();
        per_cell.extend(sums.iter().map(|a| a.total(cfg)));
        cells.spread(&per_cell, &mut ll);
        at = end;
    }
    ll
}

/// The Wi-Fi lattice's cell (m): the setting when it is usable, else 1 m.
pub(crate) fn lattice_cell(cell_m: f64) -> f64 {
    if cell_m.is_finite() && cell_m >= 0.1 { cell_m } else { 1.0 }
}

/// The lattice cell holding `p` (integer coordinates: p lies in [k, k + 1)·cell; a product
/// by the reciprocal, exact for the default 2 m cell).
#[inline]
pub(crate) fn lattice_key(p: Vec2, cell: f64) -> (i64, i64) {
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
pub(crate) fn floor_key(x: f64) -> i64 {
    let t = x as i64;
    t.saturating_sub(((t as f64) > x) as i64)
}

/// The point at `k + shift` (in cells): the cell's corner node (shift 0) or centre (0.5).
#[inline]
pub(crate) fn lattice_point(k: (i64, i64), cell: f64, shift: f64) -> Vec2 {
    Vec2::new((k.0 as f64 + shift) * cell, (k.1 as f64 + shift) * cell)
}

/// Where a scan's likelihood is evaluated: at the centres of the cells of a lattice of
/// `wifi_cell_m`, each particle taking its cell's value. The maps' mean grids are 2 m, so a
/// 2 m lattice loses little and costs a quarter of a 1 m one.
#[derive(Debug, Default, Clone)]
pub(crate) struct Cells {
    /// Per particle: its cell's node.
    pub(crate) node: Vec<u32>,
    /// The nodes' positions (cell centres), in the order the particles first reach them.
    pub(crate) centres: Vec<Vec2>,
}

impl Cells {
    /// A dense index over the cloud's bounding box when it is small (the usual case), a
    /// sorted map otherwise.
    pub(crate) fn of(pos: &[Vec2], cell: f64) -> Cells {
        let cell = lattice_cell(cell);
        if let Some(out) = Self::of_centres(pos, cell) {
            return out;
        }
        Self::of_any(pos, cell)
    }

    /// [`of`](Self::of) for any cloud.
    pub(crate) fn of_any(pos: &[Vec2], cell: f64) -> Cells {
        let inv = 1.0 / cell;
        let node = |k: (i64, i64)| lattice_point(k, cell, 0.5);
        let mut out = Cells { node: Vec::with_capacity(pos.len()), centres: Vec::new() };
        let keys: Vec<(i64, i64)> = pos.iter().map(|p| lattice_coords(*p, inv).0).collect();
        let (mut lo, mut hi) = ((i64::MAX, i64::MAX), (i64::MIN, i64::MIN));
        for k in &keys {
            lo = (lo.0.min(k.0), lo.1.min(k.1));
            hi = (hi.0.max(k.0.saturating_add(1)), hi.1.max(k.1.saturating_add(1)));
        }
        let (w, h) =
            (hi.0.saturating_sub(lo.0).saturating_add(1), hi.1.saturating_sub(lo.1).saturating_add(1));
        // Node ids (u32::MAX: not met yet): dense over the bounding box when it is small (and
        // no key saturated — absurd coordinates from corrupt input).
        let small = w > 0 && h > 0 && w.saturating_mul(h) <= 65_536 && hi.0 < i64::MAX && hi.1 < i64::MAX;
        if !pos.is_empty() && small {
            let mut ids = alloc::vec![u32::MAX; (w * h) as usize];
            for &k in &keys {
                let slot = &mut ids[((k.1 - lo.1) * w + (k.0 - lo.0)) as usize];
                out.node.push(node_id(slot, &mut out.centres, || node(k)));
            }
            return out;
        }
        let mut sparse: BTreeMap<(i64, i64), u32> = BTreeMap::new();
        for &k in &keys {
            out.node.push(node_id(sparse.entry(k).or_insert(u32::MAX), &mut out.centres, || node(k)));
        }
        out
    }
    /// [`of`](Self::of) for the usual cloud: every coordinate within
    /// a billion cells of the origin and a bounding box of at most 65 536 cells (else
    /// `None`). The same nodes in the same order, from 32-bit keys found with the box in one
    /// pass (no saturating arithmetic: nothing can overflow in that range).
    pub(crate) fn of_centres(pos: &[Vec2], cell: f64) -> Option<Cells> {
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
        let mut out = Cells { node: Vec::with_capacity(pos.len()), centres: Vec::new() };
        for &(kx, ky) in &keys {
            let slot = &mut ids[(ky - lo.1) as usize * w + (kx - lo.0) as usize];
            let k = (i64::from(kx), i64::from(ky));
            out.node.push(node_id(slot, &mut out.centres, || lattice_point(k, cell, 0.5)));
        }
        Some(out)
    }

    /// Adds each particle's share of `per_node` (one value per node) to `ll`.
    pub(crate) fn spread(&self, per_node: &[f64], ll: &mut [f64]) {
        for (l, &i) in ll.iter_mut().zip(&self.node) {
            *l += per_node[i as usize];
        }
    }
}

/// Points as a lattice: their distinct x and y coordinates (sorted) and each point's pair of
/// indices into them — how a scan's cell centres (columns and rows of the Wi-Fi lattice) are
/// handed to [`WifiField::predict_lattice`](crate::field::wifi::WifiField::predict_lattice).
#[derive(Debug, Default)]
pub(crate) struct Lattice {
    pub(crate) xs: Vec<f64>,
    pub(crate) ys: Vec<f64>,
    pub(crate) at: Vec<(u32, u32)>,
}

impl Lattice {
    pub(crate) fn of(&mut self, points: &[Vec2]) {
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

/// The exponent of a scan of `n` readings whose residuals correlate by `rho`: 1/(1 + (n−1)ρ),
/// the effective number of independent readings per reading.
#[inline]
pub(crate) fn scan_temper(n: usize, rho: f64) -> f64 {
    1.0 / (1.0 + n.saturating_sub(1) as f64 * rho.clamp(0.0, 1.0))
}

/// Log-likelihood of one RSSI reading `z` given the map's prediction: detection probability
/// times a Student-t of the reading around the mapped mean.
#[cfg(test)]
pub(crate) fn reading_loglik(pr: crate::field::wifi::WifiPrediction, z: f64, cfg: &PhoneConfig) -> f64 {
    residual_loglik(z - pr.mean_dbm, pr.var_db2 + cfg.wifi_extra_var_db2, pr.p_detect, cfg.wifi_nu)
}

/// [`ReadingsLoglik`] over one place's readings in one go: the reference the filter's sums
/// (place by place, in the readings' order) are tested against.
#[cfg(test)]
pub(crate) fn readings_loglik(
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
pub(crate) struct ReadingsLoglik {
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
    pub(crate) fn add(&mut self, pr: crate::field::wifi::WifiPrediction, z: f64, cfg: &PhoneConfig) {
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
    pub(crate) fn total(&self, cfg: &PhoneConfig) -> f64 {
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
pub(crate) fn residual_loglik(r: f64, var: f64, p_detect: f64, nu: f64) -> f64 {
    libm::log(p_detect.clamp(0.02, 1.0) / libm::sqrt(var))
        - 0.5 * (nu + 1.0) * libm::log(1.0 + r * r / (var * nu))
}
