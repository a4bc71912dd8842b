//! The magnetic map: the field vector in the world frame (east, north, up; µT) and its
//! magnitude, learned from
//! positioned survey walks, each component a GP with its own hyper-parameters. From it come
//! the declination (the angle of the horizontal field east of the floor's +y axis), which the
//! particle filter uses to correct each particle's heading, and the magnitude and vertical
//! component, which are a fingerprint that needs no heading.
//!
//! Scale: a survey holds the magnetometer at 50 Hz for an hour or more. Readings are binned in
//! 0.5 m cells; hyper-parameters are fitted on the densest tile; the posterior is computed per
//! tile (12 m square) from the bins of the tile and a margin around it (local exact GPs: with
//! length scales of a metre or two, bins further than the margin have no influence).

use super::FieldError;
use super::binning::{bin_observations, subsample};
use super::gp::{ExactGp, FitOptions, GpBounds, GpData, MeanMode, SeHyper, fit_hyper};
use super::grid::{GridSpec, QuantGrid};
use super::survey::SurveyTrack;
use crate::geometry::{Aabb, Vec2};
use alloc::collections::BTreeMap;
use alloc::vec;
use alloc::vec::Vec;

/// Quantisation of the field components: −200 µT + 0.01 µT steps (u16: up to +455 µT).
pub const FIELD_OFFSET_UT: f64 = -200.0;
pub const FIELD_STEP_UT: f64 = 0.01;
/// Quantisation of the latent standard deviation: 0.05 µT steps (u8: up to 12.75 µT).
pub const MAG_STD_STEP_UT: f64 = 0.05;

/// Tuning of the magnetic map builder.
#[derive(Debug, Clone, PartialEq)]
pub struct MagneticMapConfig {
    pub bin_m: f64,
    pub cell_m: f64,
    pub tile_m: f64,
    pub margin_m: f64,
    /// At most this many bins enter one tile's GP (an even subset beyond).
    pub max_tile_bins: usize,
    pub fit_bins: usize,
    pub bounds: GpBounds,
}

impl Default for MagneticMapConfig {
    fn default() -> Self {
        MagneticMapConfig {
            bin_m: 1.0,
            cell_m: 0.5,
            tile_m: 12.0,
            margin_m: 4.0,
            max_tile_bins: 600,
            fit_bins: 250,
            bounds: GpBounds {
                signal_var: (0.01, 2500.0),
                length_scale_m: (0.3, 30.0),
                noise_var: (0.01, 400.0),
            },
        }
    }
}

/// One component of the field.
#[derive(Debug, Clone, PartialEq)]
pub struct MagComponent {
    pub hyper: SeHyper,
    pub mean_ut: f64,
    pub mean: QuantGrid<u16>,
    pub std: QuantGrid<u8>,
}

/// Which quantity each component of [`MagneticMap::components`] maps.
pub const COMPONENT_NAMES: [&str; 4] = ["east", "north", "up", "magnitude"];

/// The learned field over one floor.
#[derive(Debug, Clone, PartialEq)]
pub struct MagneticMap {
    /// East, north, up and the magnitude. The magnitude is mapped on its own: it needs no
    /// orientation at all (|B| is the same in every frame), so it is free of the heading errors
    /// of the surveys that blur the horizontal components.
    pub components: [MagComponent; 4],
    pub samples: u64,
}

/// The map's prediction at a position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagPrediction {
    /// Expected field (east, north, up; µT).
    pub field_ut: [f64; 3],
    /// Variance of one reading per component (latent + noise; µT²).
    pub var_ut2: [f64; 3],
    /// Expected field magnitude (µT) and the variance of one reading of it (µT²).
    pub magnitude_ut: f64,
    pub magnitude_var_ut2: f64,
}

impl MagPrediction {
    /// Angle of the horizontal field east of the +y (north) axis (rad), and its standard
    /// deviation from the component variances (first order).
    pub fn declination(&self) -> (f64, f64) {
        let [e, n, _] = self.field_ut;
        let h2 = (e * e + n * n).max(1e-12);
        let var = (n * n * self.var_ut2[0] + e * e * self.var_ut2[1]) / (h2 * h2);
        (libm::atan2(e, n), libm::sqrt(var))
    }

    /// Angle of the field below the horizontal (rad).
    pub fn inclination(&self) -> f64 {
        let [e, n, u] = self.field_ut;
        libm::atan2(-u, libm::sqrt(e * e + n * n))
    }
}

impl MagneticMap {
    /// Whether every grid has the same spec (what [`predict`](Self::predict) relies on).
    pub fn is_consistent(&self) -> bool {
        let s = self.components[0].mean.spec;
        self.components
            .iter()
            .all(|c| c.mean.spec == s && c.std.spec == s && c.mean.is_consistent() && c.std.is_consistent())
    }

    /// The field magnitude alone (µT) and its variance (µT²) at `p`: what the magnitude
    /// likelihood needs on every step for every particle — a quarter of [`predict`](Self::predict)'s
    /// look-ups, same values.
    #[inline]
    pub fn magnitude(&self, p: Vec2) -> (f64, f64) {
        let comp = &self.components[3];
        let (idx, w) = comp.mean.spec.bilinear(p);
        let s = comp.std.at_weights(&idx, &w);
        (comp.mean.at_weights(&idx, &w), s * s + comp.hyper.noise_var)
    }

    #[inline]
    pub fn predict(&self, p: Vec2) -> MagPrediction {
        // All grids share one spec (built so, checked when a bundle is decoded).
        let (idx, w) = self.components[0].mean.spec.bilinear(p);
        let c = |i: usize| {
            let comp = &self.components[i];
            let s = comp.std.at_weights(&idx, &w);
            (comp.mean.at_weights(&idx, &w), s * s + comp.hyper.noise_var)
        };
        let (a, b, d, m) = (c(0), c(1), c(2), c(3));
        MagPrediction {
            field_ut: [a.0, b.0, d.0],
            var_ut2: [a.1, b.1, d.1],
            magnitude_ut: m.0,
            magnitude_var_ut2: m.1,
        }
    }
}

/// Positioned world-frame readings of all survey tracks: `(position, [east, north, up])`.
pub fn positioned_readings(tracks: &[&SurveyTrack]) -> Vec<([f64; 2], [f64; 3])> {
    let mut out = Vec::new();
    for t in tracks {
        for m in &t.mag {
            if let Some(p) = t.position_at(m.t_ns)
                && m.field_ut.iter().all(|v| v.is_finite())
            {
                out.push(([p.x, p.y], m.field_ut));
            }
        }
    }
    out
}

/// Builds the map from positioned readings over `floor`'s bounds.
pub fn build_magnetic_map(
    readings: &[([f64; 2], [f64; 3])],
    floor: &Aabb,
    cfg: &MagneticMapConfig,
) -> Result<MagneticMap, FieldError> {
    if readings.len() < 10 || floor.is_empty() {
        return Err(FieldError::NoData);
    }
    let spec = GridSpec::covering(floor.min, floor.max, cfg.cell_m);
    // Tiles of whole cells.
    let tile_cells = libm::round(cfg.tile_m / cfg.cell_m).max(1.0) as u32;
    let (tx, ty) = (spec.nx.div_ceil(tile_cells), spec.ny.div_ceil(tile_cells));
    let value = |v: &[f64; 3], c: usize| {
        if c < 3 { v[c] } else { libm::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) }
    };
    let binned: [GpData; 4] = core::array::from_fn(|c| {
        bin_observations(readings.iter().map(|(p, v)| (*p, value(v, c))), cfg.bin_m)
    });
    // Bins per tile (the three components share bin positions).
    let tile_of = |p: [f64; 2]| -> Option<(u32, u32)> {
        let ix = libm::floor((p[0] - spec.origin[0]) / (cfg.cell_m * tile_cells as f64));
        let iy = libm::floor((p[1] - spec.origin[1]) / (cfg.cell_m * tile_cells as f64));
        (ix >= 0.0 && iy >= 0.0 && (ix as u32) < tx && (iy as u32) < ty).then_some((ix as u32, iy as u32))
    };
    let mut per_tile: BTreeMap<(u32, u32), usize> = BTreeMap::new();
    for p in &binned[0].x {
        if let Some(t) = tile_of(*p) {
            *per_tile.entry(t).or_default() += 1;
        }
    }
    let Some((&densest, _)) = per_tile.iter().max_by_key(|(k, n)| (**n, core::cmp::Reverse(**k))) else {
        return Err(FieldError::NoData);
    };
    let mut comps: Vec<MagComponent> = Vec::with_capacity(4);
    for data in &binned {
        let local = select(data, &tile_box(&spec, tile_cells, densest, 0.0), usize::MAX);
        let (_, v) = local.moments();
        let within = if local.observations() > local.len() as f64 {
            local.within_ss / (local.observations() - local.len() as f64)
        } else {
            v / 10.0
        };
        let b = cfg.bounds;
        let start = SeHyper {
            signal_var: v.max(0.1).clamp(b.signal_var.0, b.signal_var.1),
            length_scale_m: 1.5f64.clamp(b.length_scale_m.0, b.length_scale_m.1),
            noise_var: within.max(0.05).clamp(b.noise_var.0, b.noise_var.1),
        };
        let opts = FitOptions { bounds: b, starts: vec![start], max_iterations: 60 };
        let fit = fit_hyper(&subsample(&local, cfg.fit_bins), MeanMode::Estimated, &opts)?;
        // The global constant mean: all bins, count-weighted.
        let (global_mean, _) = data.moments();
        let prior_std = libm::sqrt(fit.hyper.signal_var);
        let mut mean_vals = vec![global_mean; spec.cells()];
        let mut std_vals = vec![prior_std; spec.cells()];
        for &tile in per_tile.keys() {
            let region = select(data, &tile_box(&spec, tile_cells, tile, cfg.margin_m), cfg.max_tile_bins);
            if region.len() < 2 {
                continue;
            }
            let gp = ExactGp::new(&region, fit.hyper, MeanMode::Fixed(global_mean))?;
            let (x0, y0) = (tile.0 * tile_cells, tile.1 * tile_cells);
            let (nx, ny) = ((spec.nx - x0).min(tile_cells), (spec.ny - y0).min(tile_cells));
            let origin = [spec.origin[0] + x0 as f64 * cfg.cell_m, spec.origin[1] + y0 as f64 * cfg.cell_m];
            let pred = gp.predict_grid(origin, cfg.cell_m, nx as usize, ny as usize);
            for j in 0..ny {
                for i in 0..nx {
                    let (m, var) = pred[(j * nx + i) as usize];
                    let c = ((y0 + j) * spec.nx + x0 + i) as usize;
                    mean_vals[c] = m;
                    std_vals[c] = libm::sqrt(var);
                }
            }
        }
        comps.push(MagComponent {
            hyper: fit.hyper,
            mean_ut: global_mean,
            mean: QuantGrid::quantise(spec, &mean_vals, FIELD_OFFSET_UT, FIELD_STEP_UT),
            std: QuantGrid::quantise(spec, &std_vals, 0.0, MAG_STD_STEP_UT),
        });
    }
    let components: [MagComponent; 4] = comps.try_into().map_err(|_| FieldError::FitFailed)?;
    Ok(MagneticMap { components, samples: readings.len() as u64 })
}

fn tile_box(spec: &GridSpec, tile_cells: u32, tile: (u32, u32), margin: f64) -> Aabb {
    let size = spec.cell_m * tile_cells as f64;
    let lo = Vec2::new(
        spec.origin[0] + tile.0 as f64 * size - margin,
        spec.origin[1] + tile.1 as f64 * size - margin,
    );
    let hi = Vec2::new(lo.x + size + 2.0 * margin, lo.y + size + 2.0 * margin);
    Aabb { min: lo, max: hi }
}

/// The bins inside `b`, at most `max` (an even subset).
fn select(data: &GpData, b: &Aabb, max: usize) -> GpData {
    let mut out = GpData::default();
    let mut within_share = 0.0;
    for i in 0..data.len() {
        let p = data.x[i];
        if p[0] >= b.min.x && p[0] < b.max.x && p[1] >= b.min.y && p[1] < b.max.y {
            out.x.push(p);
            out.y.push(data.y[i]);
            out.counts.push(data.counts[i]);
            within_share += data.counts[i];
        }
    }
    out.within_ss = data.within_ss * within_share / data.observations().max(1.0);
    subsample(&out, max)
}
