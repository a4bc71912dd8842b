//! Walkable free space of a plan and shortest paths through it.
//!
//! Free space is a grid of square cells whose centres are inside the outline, outside every
//! hard area, and at least a clearance away from every hard wall. Paths are 8-connected
//! shortest paths (A*) between cells, shortened by line of sight (string pulling) so the
//! walker cuts corners like a person; every segment of a returned path is checked against the
//! plan's hard walls.

use crate::geometry::{FloorPlan, Vec2, WallKind};
use alloc::collections::BinaryHeap;
use alloc::vec;
use alloc::vec::Vec;
use core::cmp::Ordering;

/// Distance from walls that walkers keep when there is room (m).
const COMFORT_M: f64 = 0.9;

/// Free-space grid of a plan.
#[derive(Debug, Clone)]
pub struct FreeSpace {
    origin: Vec2,
    cell_m: f64,
    nx: usize,
    ny: usize,
    free: Vec<bool>,
    /// Distance of each cell centre to the nearest hard wall (m).
    wall_m: Vec<f32>,
    free_cells: Vec<usize>,
    clearance_m: f64,
}

#[derive(Debug, PartialEq)]
struct Node {
    f: f64,
    cell: usize,
}
impl Eq for Node {}
impl PartialOrd for Node {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Node {
    fn cmp(&self, o: &Self) -> Ordering {
        // Min-heap on f, ties broken by cell for determinism.
        o.f.total_cmp(&self.f).then_with(|| o.cell.cmp(&self.cell))
    }
}

impl FreeSpace {
    /// Grids `plan` with `cell_m` cells, keeping `clearance_m` from hard walls.
    pub fn new(plan: &FloorPlan, cell_m: f64, clearance_m: f64) -> FreeSpace {
        let b = plan.bounds();
        let nx = ((b.width() / cell_m) as usize).max(1);
        let ny = ((b.height() / cell_m) as usize).max(1);
        let mut free = vec![false; nx * ny];
        let mut wall_m = vec![0f32; nx * ny];
        let hard_areas: Vec<_> = plan.areas.iter().filter(|a| a.kind == WallKind::Hard).collect();
        for iy in 0..ny {
            for ix in 0..nx {
                let c = Vec2::new(b.min.x + (ix as f64 + 0.5) * cell_m, b.min.y + (iy as f64 + 0.5) * cell_m);
                let d = plan.nearest_wall(c, Some(WallKind::Hard)).map_or(f64::INFINITY, |(d, _)| d);
                let ok = d >= clearance_m
                    && plan.is_inside(c)
                    && !hard_areas.iter().any(|a| a.polygon.contains(c));
                free[iy * nx + ix] = ok;
                wall_m[iy * nx + ix] = d.min(1e6) as f32;
            }
        }
        let free_cells = (0..nx * ny).filter(|&i| free[i]).collect();
        FreeSpace { origin: b.min, cell_m, nx, ny, free, wall_m, free_cells, clearance_m }
    }

    /// Number of free cells.
    pub fn free_count(&self) -> usize {
        self.free_cells.len()
    }

    /// Centre of the `k`-th free cell (k < [`FreeSpace::free_count`]).
    pub fn free_cell_center(&self, k: usize) -> Vec2 {
        self.center(self.free_cells[k % self.free_cells.len().max(1)])
    }

    fn center(&self, c: usize) -> Vec2 {
        Vec2::new(
            self.origin.x + ((c % self.nx) as f64 + 0.5) * self.cell_m,
            self.origin.y + ((c / self.nx) as f64 + 0.5) * self.cell_m,
        )
    }

    fn cell_of(&self, p: Vec2) -> Option<usize> {
        let ix = crate::math::floor((p.x - self.origin.x) / self.cell_m);
        let iy = crate::math::floor((p.y - self.origin.y) / self.cell_m);
        (ix >= 0.0 && iy >= 0.0 && (ix as usize) < self.nx && (iy as usize) < self.ny)
            .then(|| iy as usize * self.nx + ix as usize)
    }

    /// Whether `p` lies in a free cell.
    pub fn is_free(&self, p: Vec2) -> bool {
        self.cell_of(p).is_some_and(|c| self.free[c])
    }

    /// Distance from `p`'s cell centre to the nearest hard wall (0 outside the grid).
    pub fn wall_distance(&self, p: Vec2) -> f64 {
        self.cell_of(p).map_or(0.0, |c| self.wall_m[c] as f64)
    }

    /// Whether the straight segment stays in free cells at least `min_wall_m` from hard walls
    /// (sampled every quarter cell) and crosses no hard wall.
    pub fn line_of_sight(&self, plan: &FloorPlan, a: Vec2, b: Vec2, min_wall_m: f64) -> bool {
        let n = ((a.distance(b) / (0.25 * self.cell_m)) as usize).max(1);
        (0..=n).all(|i| {
            let p = a + (b - a) * (i as f64 / n as f64);
            self.is_free(p) && self.wall_distance(p) >= min_wall_m
        }) && !plan.crosses_hard_wall(a, b)
    }

    /// Shortest path from `a` to `b` (both in free cells) as a polyline, or `None` when they
    /// are not connected.
    pub fn path(&self, plan: &FloorPlan, a: Vec2, b: Vec2) -> Option<Vec<Vec2>> {
        let (s, g) = (self.cell_of(a)?, self.cell_of(b)?);
        if !self.free[s] || !self.free[g] {
            return None;
        }
        let n = self.nx * self.ny;
        let mut cost = vec![f64::INFINITY; n];
        let mut prev = vec![usize::MAX; n];
        let mut heap = BinaryHeap::new();
        let h = |c: usize| self.center(c).distance(self.center(g));
        cost[s] = 0.0;
        heap.push(Node { f: h(s), cell: s });
        while let Some(Node { cell, .. }) = heap.pop() {
            if cell == g {
                break;
            }
            let (x, y) = ((cell % self.nx) as i64, (cell / self.nx) as i64);
            for (dx, dy) in [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)] {
                let (qx, qy) = (x + dx, y + dy);
                if qx < 0 || qy < 0 || qx >= self.nx as i64 || qy >= self.ny as i64 {
                    continue;
                }
                let q = qy as usize * self.nx + qx as usize;
                // Diagonal moves may not cut a blocked corner.
                let corner_ok = dx == 0
                    || dy == 0
                    || (self.free[y as usize * self.nx + qx as usize]
                        && self.free[qy as usize * self.nx + x as usize]);
                if !self.free[q] || !corner_ok {
                    continue;
                }
                let step = if dx != 0 && dy != 0 { core::f64::consts::SQRT_2 } else { 1.0 } * self.cell_m;
                // People keep away from walls when there is room: cells closer than the
                // comfort distance cost more, so paths run down the middle of corridors.
                let near = (COMFORT_M - self.wall_m[q] as f64).max(0.0) / COMFORT_M;
                let step = step * (1.0 + 3.0 * near);
                let c = cost[cell] + step;
                if c < cost[q] {
                    cost[q] = c;
                    prev[q] = cell;
                    heap.push(Node { f: c + h(q), cell: q });
                }
            }
        }
        if !cost[g].is_finite() {
            return None;
        }
        let mut cells = vec![g];
        while let Some(&c) = cells.last() {
            if c == s {
                break;
            }
            cells.push(prev[c]);
        }
        cells.reverse();
        let mut pts: Vec<Vec2> = cells.iter().map(|&c| self.center(c)).collect();
        pts[0] = a;
        if let Some(last) = pts.last_mut() {
            *last = b;
        }
        Some(self.pull_string(plan, &pts))
    }

    /// Greedy line-of-sight shortening of a grid path: a shortcut may not come closer to a
    /// wall than the comfort distance, or than its own end points are (doors are narrow).
    fn pull_string(&self, plan: &FloorPlan, pts: &[Vec2]) -> Vec<Vec2> {
        let mut out = vec![pts[0]];
        let mut i = 0;
        while i + 1 < pts.len() {
            let mut j = pts.len() - 1;
            let ok = |j: usize| {
                let need = COMFORT_M.min(self.wall_distance(pts[i])).min(self.wall_distance(pts[j]))
                    - 0.5 * self.cell_m;
                self.line_of_sight(plan, pts[i], pts[j], need)
            };
            while j > i + 1 && !ok(j) {
                j -= 1;
            }
            out.push(pts[j]);
            i = j;
        }
        out
    }

    /// The clearance this grid keeps from hard walls.
    pub fn clearance_m(&self) -> f64 {
        self.clearance_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::office::office_plan;

    #[test]
    fn office_paths_go_through_doors_and_never_cross_walls() {
        let plan = office_plan();
        let fs = FreeSpace::new(&plan, 0.25, 0.3);
        assert!(fs.free_count() > 10_000);
        // From room N1 to room S4: must leave through N1's door and enter S4's.
        let a = Vec2::new(3.0, 20.0);
        let b = Vec2::new(26.0, 5.0);
        let path = fs.path(&plan, a, b).unwrap();
        for w in path.windows(2) {
            assert!(!plan.crosses_hard_wall(w[0], w[1]), "{:?} -> {:?}", w[0], w[1]);
        }
        let len: f64 = path.windows(2).map(|w| w[0].distance(w[1])).sum();
        assert!(len > a.distance(b) && len < 1.5 * a.distance(b), "{len}");
        assert!(
            path.iter().any(|p| (p.y - 13.0).abs() < 0.6 && (p.x - 3.0).abs() < 0.6),
            "via N1's door: {path:?}"
        );
    }

    #[test]
    fn unreachable_goal_has_no_path() {
        let plan = office_plan();
        let fs = FreeSpace::new(&plan, 0.25, 0.3);
        assert!(fs.path(&plan, Vec2::new(3.0, 20.0), Vec2::new(35.4, 18.4)).is_none()); // inside the column
        assert!(fs.path(&plan, Vec2::new(3.0, 20.0), Vec2::new(50.0, 5.0)).is_none()); // off the plan
    }
}
