//! Where people walk: a grid marking the cells near any positioned survey path. The survey
//! walks of a floor trace its corridors; a particle filter can use the grid as a soft motion
//! prior (a shop interior or a void that no survey ever crossed is unlikely, not impossible).
//! The plan's open space — inside the outline, outside every area — can be added to it
//! ([`WalkableGrid::add_open_space`]): a corridor no survey walked is walkable all the same.

use super::grid::GridSpec;
use super::survey::SurveyTrack;
use crate::geometry::{Aabb, FloorPlan, Polygon, Vec2};
use alloc::vec;
use alloc::vec::Vec;

/// Cells within `radius_m` of a survey path ([`WalkableGrid::SURVEYED`]), in the plan's open
/// space and no nearer a path ([`WalkableGrid::OPEN`]), or neither (0).
#[derive(Debug, Clone, PartialEq)]
pub struct WalkableGrid {
    pub spec: GridSpec,
    pub cells: Vec<u8>,
}

impl WalkableGrid {
    /// A cell near a survey path.
    pub const SURVEYED: u8 = 1;
    /// A cell of the plan's open space that no survey path came near.
    pub const OPEN: u8 = 2;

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
                        cells[(iy * nx + ix) as usize] = Self::SURVEYED;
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

    /// Marks every cell whose centre lies inside the plan's outline and outside all of its
    /// areas (shops, rooms, obstacles) as [`WalkableGrid::OPEN`]: the plan's open space, where
    /// people may walk whether or not a survey went there. Cells near a survey path stay
    /// [`WalkableGrid::SURVEYED`] (a survey through a shop keeps it). Row by row
    /// ([`Polygon::fill_row`]: each ring's crossings with the row of cell centres, in the
    /// even-odd rule of [`point_in_ring`](crate::geometry::point_in_ring)), so
    /// a cell is marked exactly when `plan.is_inside(c)` holds and no area's polygon contains
    /// `c`. A grid whose cells do not match its spec is left as it is.
    pub fn add_open_space(&mut self, plan: &FloorPlan) {
        if !self.is_consistent() {
            return;
        }
        let nx = self.spec.nx as usize;
        let ny = self.spec.ny as usize;
        // Each polygon's extent in y: rows outside it skip the polygon.
        let spans = |p: &Polygon| {
            p.exterior
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v.y), hi.max(v.y)))
        };
        let outline: Vec<(&Polygon, (f64, f64))> = plan.outline.iter().map(|p| (p, spans(p))).collect();
        let areas: Vec<(&Polygon, (f64, f64))> =
            plan.areas.iter().map(|a| (&a.polygon, spans(&a.polygon))).collect();
        let mut crossings: Vec<f64> = Vec::new();
        let mut inside = vec![false; nx];
        let mut covered = vec![false; nx];
        for iy in 0..ny {
            let y = self.spec.origin[1] + (iy as f64 + 0.5) * self.spec.cell_m;
            inside.iter_mut().for_each(|c| *c = false);
            covered.iter_mut().for_each(|c| *c = false);
            for (polys, row) in [(&outline, &mut inside), (&areas, &mut covered)] {
                for &(poly, (lo, hi)) in polys.iter() {
                    if y < lo || y > hi {
                        continue;
                    }
                    poly.fill_row(y, self.spec.origin[0], self.spec.cell_m, &mut crossings, row);
                }
            }
            let base = iy * nx;
            for ix in 0..nx {
                if inside[ix] && !covered[ix] && self.cells[base + ix] == 0 {
                    self.cells[base + ix] = Self::OPEN;
                }
            }
        }
    }

    /// Whether `p` is in a walkable cell, near a survey path or in the open space (outside
    /// the grid: no).
    #[inline]
    pub fn walked(&self, p: Vec2) -> bool {
        self.level(p) != 0
    }

    /// The cell's mark at `p`: [`WalkableGrid::SURVEYED`], [`WalkableGrid::OPEN`] or 0 (also
    /// outside the grid).
    #[inline]
    pub fn level(&self, p: Vec2) -> u8 {
        let gx = (p.x - self.spec.origin[0]) / self.spec.cell_m;
        let gy = (p.y - self.spec.origin[1]) / self.spec.cell_m;
        if !(gx >= 0.0 && gy >= 0.0 && gx < self.spec.nx as f64 && gy < self.spec.ny as f64) {
            return 0;
        }
        // In range (below nx, ny, which are u32), so the truncations are exact.
        self.cells[gy as u32 as usize * self.spec.nx as usize + gx as u32 as usize]
    }

    /// Share of walked cells.
    pub fn coverage(&self) -> f64 {
        self.cells.iter().filter(|c| **c != 0).count() as f64 / self.cells.len().max(1) as f64
    }

    pub fn is_consistent(&self) -> bool {
        self.spec.is_valid() && self.cells.len() == self.spec.cells()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Area, WallKind};
    use alloc::string::String;

    fn ring(pts: &[(f64, f64)]) -> Vec<Vec2> {
        pts.iter().map(|&(x, y)| Vec2::new(x, y)).collect()
    }

    /// An L-shaped outline with a courtyard hole, a slanted shop, a shop with a hole of its
    /// own (a kiosk's surroundings inside it are open again only if outside every area), and
    /// a hard obstacle.
    fn plan() -> FloorPlan {
        let outline = vec![Polygon {
            exterior: ring(&[(0.0, 0.0), (30.0, 0.0), (30.0, 12.0), (14.3, 12.0), (14.3, 25.0), (0.0, 25.0)]),
            holes: vec![ring(&[(3.0, 15.0), (8.2, 15.0), (8.2, 21.7), (3.0, 21.7)])],
        }];
        let area = |name: &str, kind, polygon| Area { name: String::from(name), kind, polygon };
        let areas = vec![
            area(
                "slanted shop",
                WallKind::Soft,
                Polygon { exterior: ring(&[(2.0, 2.0), (11.3, 3.1), (9.7, 9.4), (1.2, 7.7)]), holes: vec![] },
            ),
            area(
                "shop with a light well",
                WallKind::Soft,
                Polygon {
                    exterior: ring(&[(16.0, 2.0), (28.0, 2.0), (28.0, 10.0), (16.0, 10.0)]),
                    holes: vec![ring(&[(19.0, 4.0), (23.0, 4.0), (21.0, 8.0)])],
                },
            ),
            area(
                "column",
                WallKind::Hard,
                Polygon {
                    exterior: ring(&[(12.0, 1.0), (13.0, 1.0), (13.0, 2.0), (12.0, 2.0)]),
                    holes: vec![],
                },
            ),
        ];
        FloorPlan::new(String::from("test"), outline, areas, vec![]).unwrap()
    }

    #[test]
    fn open_space_is_the_outline_minus_the_areas_cell_by_cell() {
        let plan = plan();
        for (cell, offset) in [(1.0, 0.0), (0.5, 0.13), (2.0, -0.7)] {
            let lo = Vec2::new(plan.bounds().min.x + offset, plan.bounds().min.y + offset);
            let spec = GridSpec::covering(lo, plan.bounds().max, cell);
            let mut grid = WalkableGrid { spec, cells: vec![0; spec.cells()] };
            grid.add_open_space(&plan);
            let (mut open, mut closed) = (0, 0);
            for iy in 0..spec.ny {
                for ix in 0..spec.nx {
                    let c = spec.center(ix, iy);
                    let p = Vec2::new(c[0], c[1]);
                    let expect = plan.is_inside(p) && !plan.areas.iter().any(|a| a.polygon.contains(p));
                    let got = grid.cells[(iy * spec.nx + ix) as usize] == WalkableGrid::OPEN;
                    assert_eq!(got, expect, "cell {ix},{iy} at {p:?} (cell {cell} m)");
                    if expect { open += 1 } else { closed += 1 }
                }
            }
            // Both kinds occur, so the comparison is not trivially true.
            assert!(open > 10 && closed > 10, "{open} open, {closed} closed");
        }
        // Spot checks: the corridor, the courtyard, a shop, the light well (inside the
        // shop's hole: open), outside the L.
        let spec = GridSpec::covering(plan.bounds().min, plan.bounds().max, 0.5);
        let mut grid = WalkableGrid { spec, cells: vec![0; spec.cells()] };
        grid.add_open_space(&plan);
        assert!(grid.walked(Vec2::new(14.0, 11.0)));
        assert!(!grid.walked(Vec2::new(5.0, 18.0)));
        assert!(!grid.walked(Vec2::new(6.0, 5.0)));
        assert!(grid.walked(Vec2::new(21.0, 5.0)));
        assert!(!grid.walked(Vec2::new(25.0, 20.0)));
    }

    #[test]
    fn open_space_keeps_the_surveyed_cells() {
        let plan = plan();
        let spec = GridSpec::covering(plan.bounds().min, plan.bounds().max, 1.0);
        let mut cells = vec![0; spec.cells()];
        // A survey through the slanted shop, and one cell outside the outline.
        let mut mark = |p: Vec2| {
            let ix = ((p.x - spec.origin[0]) / spec.cell_m) as u32;
            let iy = ((p.y - spec.origin[1]) / spec.cell_m) as u32;
            cells[(iy * spec.nx + ix) as usize] = WalkableGrid::SURVEYED;
        };
        mark(Vec2::new(6.0, 5.0));
        mark(Vec2::new(25.0, 20.0));
        let mut grid = WalkableGrid { spec, cells };
        grid.add_open_space(&plan);
        assert_eq!(grid.level(Vec2::new(6.0, 5.0)), WalkableGrid::SURVEYED);
        assert_eq!(grid.level(Vec2::new(25.0, 20.0)), WalkableGrid::SURVEYED);
        assert_eq!(grid.level(Vec2::new(14.0, 11.0)), WalkableGrid::OPEN);
        assert_eq!(grid.level(Vec2::new(7.5, 5.5)), 0);
        assert_eq!(grid.level(Vec2::new(-1.0, 5.0)), 0);
        assert!(grid.walked(Vec2::new(14.0, 11.0)) && !grid.walked(Vec2::new(7.5, 5.5)));
        // Cells that do not match the spec (a corrupt grid): left as they are, no panic.
        let mut short = WalkableGrid { spec, cells: vec![0; 7] };
        short.add_open_space(&plan);
        assert_eq!(short.cells, vec![0; 7]);
    }
}
