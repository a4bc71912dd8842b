//! Where people walk: a grid marking the cells near any positioned survey path. The survey
//! walks of a floor trace its corridors; a particle filter can use the grid as a soft motion
//! prior (a shop interior or a void that no survey ever crossed is unlikely, not impossible).

use super::grid::GridSpec;
use super::survey::SurveyTrack;
use crate::geometry::{Aabb, Vec2};
use alloc::vec;
use alloc::vec::Vec;

/// Cells within `radius_m` of a survey path (1) or not (0).
#[derive(Debug, Clone, PartialEq)]
pub struct WalkableGrid {
    pub spec: GridSpec,
    pub cells: Vec<u8>,
}

impl WalkableGrid {
    /// Marks every cell whose centre lies within `radius_m` of the tracks' paths (sampled
    /// every half cell along each segment).
    pub fn from_tracks(tracks: &[&SurveyTrack], floor: &Aabb, cell_m: f64, radius_m: f64) -> WalkableGrid {
        let spec = GridSpec::covering(floor.min, floor.max, cell_m);
        let (nx, ny) = (spec.nx as i64, spec.ny as i64);
        let mut cells = vec![0u8; spec.cells()];
        let r = libm::ceil(radius_m / cell_m) as i64;
        let mut mark = |p: Vec2| {
            let cx = libm::floor((p.x - spec.origin[0]) / cell_m) as i64;
            let cy = libm::floor((p.y - spec.origin[1]) / cell_m) as i64;
            for iy in (cy - r).max(0)..=(cy + r).min(ny - 1) {
                for ix in (cx - r).max(0)..=(cx + r).min(nx - 1) {
                    let c = spec.center(ix as u32, iy as u32);
                    let (dx, dy) = (c[0] - p.x, c[1] - p.y);
                    if dx * dx + dy * dy <= radius_m * radius_m {
                        cells[(iy * nx + ix) as usize] = 1;
                    }
                }
            }
        };
        for t in tracks {
            for w in t.points.windows(2) {
                let (a, b) = (w[0].p, w[1].p);
                let n = (libm::ceil(a.distance(b) / (0.5 * cell_m)) as usize).clamp(1, 10_000);
                for k in 0..=n {
                    mark(a + (b - a) * (k as f64 / n as f64));
                }
            }
        }
        WalkableGrid { spec, cells }
    }

    /// Whether `p` is in a walked cell (outside the grid: no).
    #[inline]
    pub fn walked(&self, p: Vec2) -> bool {
        let gx = (p.x - self.spec.origin[0]) / self.spec.cell_m;
        let gy = (p.y - self.spec.origin[1]) / self.spec.cell_m;
        if !(gx >= 0.0 && gy >= 0.0 && gx < self.spec.nx as f64 && gy < self.spec.ny as f64) {
            return false;
        }
        // In range (below nx, ny, which are u32), so the truncations are exact.
        self.cells[gy as u32 as usize * self.spec.nx as usize + gx as u32 as usize] != 0
    }

    /// Share of walked cells.
    pub fn coverage(&self) -> f64 {
        self.cells.iter().filter(|c| **c != 0).count() as f64 / self.cells.len().max(1) as f64
    }

    pub fn is_consistent(&self) -> bool {
        self.spec.is_valid() && self.cells.len() == self.spec.cells()
    }
}
