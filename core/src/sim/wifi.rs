//! Wi-Fi access points and scans.
//!
//! RSSI (dBm) = P0 − 10·n·log10(d) − (hard walls crossed)·L_hard − (soft walls)·L_soft +
//! shadowing(x, y) + per-scan noise, where the shadowing is a smooth random field fixed per AP
//! (a sum of random plane waves) so that a map can learn it. Readings under the detection
//! threshold are not reported. Like Android, a scan returns a mix of fresh readings and cached
//! ones from earlier scans, each with its own `last_seen` time.

use super::route::FreeSpace;
use crate::event::{MacAddress, TimeNs, WifiEntry, WifiScan};
use crate::geometry::{FloorPlan, Vec2, WallKind};
use crate::random::{SimRng, gauss, uniform};
use alloc::format;
use alloc::vec::Vec;
use rand::RngExt;

/// Parameters of the Wi-Fi model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WifiConfig {
    /// One access point per this many m² of floor.
    pub m2_per_ap: f64,
    /// Received power at 1 m (dBm).
    pub p0_dbm: f64,
    /// Path-loss exponent.
    pub path_loss_exponent: f64,
    pub hard_wall_db: f64,
    pub soft_wall_db: f64,
    /// Standard deviation of the spatial shadowing (dB).
    pub shadowing_db: f64,
    /// Standard deviation of per-scan noise (dB).
    pub scan_noise_db: f64,
    pub detection_threshold_dbm: f64,
    /// Probability that an AP's reading in a scan is fresh (else the cached one is repeated).
    pub fresh_probability: f64,
    /// Cached readings older than this are dropped (s).
    pub cache_max_age_s: f64,
}

impl Default for WifiConfig {
    fn default() -> Self {
        WifiConfig {
            m2_per_ap: 70.0,
            p0_dbm: -38.0,
            path_loss_exponent: 2.2,
            hard_wall_db: 5.0,
            soft_wall_db: 2.0,
            shadowing_db: 4.0,
            scan_noise_db: 2.0,
            detection_threshold_dbm: -92.0,
            fresh_probability: 0.45,
            cache_max_age_s: 20.0,
        }
    }
}

/// One plane wave of the shadowing field.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Wave {
    kx: f64,
    ky: f64,
    phase: f64,
}

/// A simulated access point.
#[derive(Debug, Clone, PartialEq)]
pub struct AccessPoint {
    pub bssid: MacAddress,
    pub ssid: alloc::string::String,
    pub freq_mhz: u32,
    pub position: Vec2,
    waves: Vec<Wave>,
    shadow_scale: f64,
}

impl AccessPoint {
    /// Spatial shadowing (dB) at `p`: zero mean, standard deviation `shadowing_db`.
    pub fn shadowing_db(&self, p: Vec2) -> f64 {
        self.waves.iter().map(|w| libm::cos(w.kx * p.x + w.ky * p.y + w.phase)).sum::<f64>()
            * self.shadow_scale
    }
}

/// The set of APs of a floor and their propagation model.
#[derive(Debug, Clone)]
pub struct WifiWorld {
    pub cfg: WifiConfig,
    pub aps: Vec<AccessPoint>,
}

impl WifiWorld {
    /// Places APs in the free space of `plan` (spread out: at least 5 m apart when possible).
    pub fn place(plan: &FloorPlan, free: &FreeSpace, cfg: WifiConfig, rng: &mut SimRng) -> WifiWorld {
        let b = plan.bounds();
        let n = libm::ceil((b.width() * b.height()) / cfg.m2_per_ap).max(1.0) as usize;
        let mut aps: Vec<AccessPoint> = Vec::new();
        let mut tries = 0;
        while aps.len() < n && tries < 100 * n && free.free_count() > 0 {
            tries += 1;
            let p = free.free_cell_center(rng.random_range(0..free.free_count()));
            if tries < 50 * n && aps.iter().any(|a| a.position.distance(p) < 5.0) {
                continue;
            }
            let i = aps.len() as u64 + 1;
            let waves = (0..16)
                .map(|_| {
                    // Wavelengths of 3–10 m: the shadowing varies over a few metres.
                    let lambda = uniform(rng, 3.0, 10.0);
                    let dir = uniform(rng, 0.0, 2.0 * core::f64::consts::PI);
                    let k = 2.0 * core::f64::consts::PI / lambda;
                    Wave { kx: k * libm::cos(dir), ky: k * libm::sin(dir), phase: uniform(rng, 0.0, 6.3) }
                })
                .collect::<Vec<_>>();
            // A sum of m unit cosines with random phases has variance m/2.
            let shadow_scale = cfg.shadowing_db / libm::sqrt(waves.len() as f64 / 2.0);
            aps.push(AccessPoint {
                bssid: MacAddress(0x0200_0000_0000 | i),
                ssid: format!("office-{i}"),
                freq_mhz: if i.is_multiple_of(3) {
                    5180 + 20 * (i as u32 % 8)
                } else {
                    2412 + 5 * (i as u32 % 11)
                },
                position: p,
                waves,
                shadow_scale,
            });
        }
        WifiWorld { cfg, aps }
    }

    /// Noise-free RSSI (dBm) of AP `k` at `p`, without the detection threshold.
    pub fn mean_rssi_dbm(&self, plan: &FloorPlan, k: usize, p: Vec2) -> f64 {
        let ap = &self.aps[k];
        let d = ap.position.distance(p).max(1.0);
        let hard = plan.crossings(ap.position, p, WallKind::Hard) as f64;
        let soft = plan.crossings(ap.position, p, WallKind::Soft) as f64;
        self.cfg.p0_dbm
            - 10.0 * self.cfg.path_loss_exponent * libm::log10(d)
            - hard * self.cfg.hard_wall_db
            - soft * self.cfg.soft_wall_db
            + ap.shadowing_db(p)
    }
}

/// Android-like scanner state: the OS cache of last readings per AP.
#[derive(Debug, Clone)]
pub struct Scanner {
    cache: Vec<Option<(f32, TimeNs)>>,
}

impl Scanner {
    pub fn new(world: &WifiWorld) -> Scanner {
        Scanner { cache: alloc::vec![None; world.aps.len()] }
    }

    /// One scan at `t_ns` with the phone at `p`.
    pub fn scan(
        &mut self,
        world: &WifiWorld,
        plan: &FloorPlan,
        t_ns: TimeNs,
        p: Vec2,
        rng: &mut SimRng,
    ) -> WifiScan {
        let cfg = &world.cfg;
        let mut entries = Vec::new();
        for (k, ap) in world.aps.iter().enumerate() {
            let fresh = rng.random::<f64>() < cfg.fresh_probability || self.cache[k].is_none();
            if fresh {
                let rssi = world.mean_rssi_dbm(plan, k, p) + cfg.scan_noise_db * gauss(rng);
                if rssi >= cfg.detection_threshold_dbm {
                    // The reading was taken during the scan, a little before its report.
                    let seen = t_ns - (uniform(rng, 0.0, 0.3) * 1e9) as TimeNs;
                    self.cache[k] = Some((libm::round(rssi) as f32, seen));
                }
            }
            if let Some((rssi, seen)) = self.cache[k] {
                if crate::event::dt_s(t_ns, seen) > cfg.cache_max_age_s {
                    self.cache[k] = None;
                    continue;
                }
                entries.push(WifiEntry {
                    bssid: ap.bssid,
                    ssid: ap.ssid.clone(),
                    rssi_dbm: rssi,
                    freq_mhz: ap.freq_mhz,
                    last_seen_ns: seen,
                });
            }
        }
        WifiScan { t_ns, entries }
    }
}
