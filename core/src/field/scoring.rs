//! How good a floor's maps are on walks they were not built from: every positioned Wi-Fi
//! observation of a mapped BSSID and every positioned magnetometer reading of test walks,
//! predicted by the maps and scored (`lodestone map eval`).

use crate::bundle::build::position_surveys;
use crate::event::{Bssid, SensorEvent};
use crate::exec::{Executor, Silent};
use crate::field::magnetic::{MagneticMap, positioned_readings};
use crate::field::survey::{Positioning, SurveyTrack};
use crate::field::wifi::{WifiMap, WifiSurvey};
use crate::geometry::Vec2;
use crate::math::wrap_angle;
use alloc::collections::BTreeMap;
use alloc::vec::Vec;
use serde::Serialize;

/// `map eval` results. The first six fields are the contract; the rest are extensions.
#[derive(Debug, Clone, Serialize)]
pub struct MapEval {
    /// Scored test observations (of BSSIDs that have a map).
    pub observations: usize,
    pub rssi_rmse_db: Option<f64>,
    /// Share of observations within ±2σ of the prediction (σ² = latent + noise variance).
    pub rssi_within_2sigma: Option<f64>,
    /// The same RMSE for the nearest survey observation of the BSSID (`None` without surveys).
    pub nn_rssi_rmse_db: Option<f64>,
    /// RMSE of the field magnitude (µT): the fingerprint that needs no heading.
    pub mag_rmse_ut: Option<f64>,
    /// The same for a constant field (the survey mean).
    pub const_mag_rmse_ut: Option<f64>,
    /// Test observations of BSSIDs without a map (not scored).
    pub unmapped_observations: usize,
    pub mag_samples: usize,
    /// RMSE per world-frame component (east, north, up; µT), map and constant field.
    pub mag_component_rmse_ut: Option<[f64; 3]>,
    pub const_mag_component_rmse_ut: Option<[f64; 3]>,
    /// Mean absolute error of the declination (deg) where the horizontal field exceeds 5 µT,
    /// map and constant field.
    pub declination_mae_deg: Option<f64>,
    pub const_declination_mae_deg: Option<f64>,
    pub test_logs: usize,
}

fn rmse(sq: &[f64]) -> Option<f64> {
    (!sq.is_empty()).then(|| libm::sqrt(sq.iter().sum::<f64>() / sq.len() as f64))
}

/// Survey observations per BSSID in 10 m buckets, for the nearest-neighbour baseline.
type Buckets = BTreeMap<(Bssid, i64, i64), Vec<([f64; 2], f64)>>;

struct Nearest {
    cell: f64,
    buckets: Buckets,
}

impl Nearest {
    fn new(wifi: &WifiSurvey) -> Nearest {
        let cell = 10.0;
        let mut buckets = Buckets::default();
        for (b, obs) in &wifi.observations {
            for o in obs {
                let k = (*b, libm::floor(o.0[0] / cell) as i64, libm::floor(o.0[1] / cell) as i64);
                buckets.entry(k).or_default().push(*o);
            }
        }
        Nearest { cell, buckets }
    }

    fn query(&self, b: Bssid, p: [f64; 2]) -> Option<f64> {
        let (cx, cy) = (libm::floor(p[0] / self.cell) as i64, libm::floor(p[1] / self.cell) as i64);
        let mut best: Option<(f64, f64)> = None;
        for r in 0..40i64 {
            for dx in -r..=r {
                for dy in -r..=r {
                    if dx.abs() != r && dy.abs() != r {
                        continue;
                    }
                    if let Some(v) = self.buckets.get(&(b, cx + dx, cy + dy)) {
                        for (q, z) in v {
                            let d = (q[0] - p[0]) * (q[0] - p[0]) + (q[1] - p[1]) * (q[1] - p[1]);
                            if best.is_none_or(|bb| d < bb.0) {
                                best = Some((d, *z));
                            }
                        }
                    }
                }
            }
            // Anything in a further ring is at least r·cell away.
            if let Some((d, z)) = best
                && libm::sqrt(d) <= r as f64 * self.cell
            {
                return Some(z);
            }
        }
        best.map(|b| b.1)
    }
}

/// Scores maps on test logs: every positioned Wi-Fi observation of a mapped BSSID and every
/// positioned magnetometer reading. `survey` supplies the nearest-neighbour baseline.
pub fn eval_maps<E: Executor>(
    wifi_map: &WifiMap,
    magnetic: Option<&MagneticMap>,
    survey_wifi: Option<&WifiSurvey>,
    tests: &[&[SensorEvent]],
    exec: &E,
) -> MapEval {
    let tracks = position_surveys(tests, Positioning::Odometry, exec, &Silent);
    let test_wifi = WifiSurvey::from_logs(tests, &tracks);
    let nn = survey_wifi.map(Nearest::new);
    let (mut wsq, mut nn_sq, mut inside, mut unmapped) = (Vec::new(), Vec::new(), 0usize, 0usize);
    for (b, obs) in &test_wifi.observations {
        let Some(f) = wifi_map.field(*b) else {
            unmapped += obs.len();
            continue;
        };
        for (p, z) in obs {
            let pred = f.predict(Vec2::new(p[0], p[1]));
            let e = z - pred.mean_dbm;
            wsq.push(e * e);
            if e.abs() <= 2.0 * libm::sqrt(pred.var_db2) {
                inside += 1;
            }
            if let Some(v) = nn.as_ref().and_then(|n| n.query(*b, *p)) {
                nn_sq.push((z - v) * (z - v));
            }
        }
    }
    let usable: Vec<&SurveyTrack> = tracks.iter().flatten().collect();
    let readings = positioned_readings(&usable);
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let (mut dec, mut cdec) = (Vec::new(), Vec::new());
    let mut sq: [Vec<f64>; 4] = Default::default();
    let mut csq: [Vec<f64>; 4] = Default::default();
    if let Some(m) = magnetic {
        let consts: [f64; 4] = core::array::from_fn(|c| m.components[c].mean_ut);
        for (p, v) in &readings {
            let pred = m.predict(Vec2::new(p[0], p[1]));
            let vm = libm::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
            for c in 0..4 {
                let (z, zp) = if c < 3 { (v[c], pred.field_ut[c]) } else { (vm, pred.magnitude_ut) };
                sq[c].push((z - zp) * (z - zp));
                csq[c].push((z - consts[c]) * (z - consts[c]));
            }
            if libm::sqrt(v[0] * v[0] + v[1] * v[1]) > 5.0 {
                let truth = libm::atan2(v[0], v[1]);
                let (d, _) = pred.declination();
                dec.push(wrap_angle(d - truth).abs().to_degrees());
                cdec.push(wrap_angle(libm::atan2(consts[0], consts[1]) - truth).abs().to_degrees());
            }
        }
    }
    let comps = |s: &[Vec<f64>; 4]| -> Option<[f64; 3]> { Some([rmse(&s[0])?, rmse(&s[1])?, rmse(&s[2])?]) };
    MapEval {
        observations: wsq.len(),
        rssi_rmse_db: rmse(&wsq),
        rssi_within_2sigma: (!wsq.is_empty()).then(|| inside as f64 / wsq.len() as f64),
        nn_rssi_rmse_db: rmse(&nn_sq),
        mag_rmse_ut: rmse(&sq[3]),
        const_mag_rmse_ut: rmse(&csq[3]),
        unmapped_observations: unmapped,
        mag_samples: readings.len(),
        mag_component_rmse_ut: comps(&sq),
        const_mag_component_rmse_ut: comps(&csq),
        declination_mae_deg: mean(&dec),
        const_declination_mae_deg: mean(&cdec),
        test_logs: tests.len(),
    }
}
