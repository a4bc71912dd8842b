//! The clearance grid of a floor plan: a lower bound of every point's distance to the nearest
//! wall, the walls near each cell, and each cell's inside-the-outline flag. The particle
//! filter's wall test skips moves shorter than their end points' clearances and tests the
//! others against their cell's wall list only.

use super::{FloorPlan, Segment, Vec2, WallContacts};
use alloc::vec::Vec;

/// The distance from each 0.5 m cell's centre to the nearest wall (any kind), capped at
/// `Clearance::CAP_M` (3 m); a point's clearance is bounded below by its cell's distance minus
/// its own distance from the centre (triangle inequality; 0 outside the plan's bounds).
///
/// Each cell also lists the walls within `Clearance::NEAR_M` (2 m) of its square (compressed
/// rows), so the exact test of a move no longer than that visits only those walls, without
/// walking the plan's wall index.
#[derive(Debug, Clone)]
pub struct Clearance {
    pub(crate) origin: Vec2,
    pub(crate) nx: usize,
    /// The grid's columns and rows as floats (the look-up's bounds test).
    pub(crate) size: (f64, f64),
    d: Vec<f32>,
    /// `near[near_start[c]..near_start[c + 1]]`: the walls (indices into the plan's walls)
    /// within `NEAR_M` of cell `c`; empty `near_start` when the lists were not built.
    pub(crate) near_start: Vec<u32>,
    pub(crate) near: Vec<u32>,
    /// Per cell, whether its centre lies inside the plan's outline
    /// ([`FloorPlan::is_inside`], to the bit); empty when the grid was not built.
    pub(crate) inside: Vec<bool>,
}

impl Clearance {
    pub(crate) const CELL_M: f64 = 0.5;
    /// The clearance's cap (m): beyond two gathered steps with their noise (moves up to
    /// twice as long still pass on their two end points' clearances).
    pub(crate) const CAP_M: f64 = 3.0;
    /// Grids beyond this many cells are not built (every move is then tested).
    const MAX_CELLS: usize = 4_000_000;

    /// The grid of `plan` (empty when the plan is empty or too large for it).
    pub fn new(plan: &FloorPlan) -> Clearance {
        let b = plan.bounds();
        let cell = Self::CELL_M;
        let (nx, ny) = if b.is_empty() {
            (0, 0)
        } else {
            ((libm::ceil(b.width() / cell) as usize).max(1), (libm::ceil(b.height() / cell) as usize).max(1))
        };
        if nx.saturating_mul(ny) > Self::MAX_CELLS || nx == 0 {
            return Clearance {
                origin: Vec2::default(),
                nx: 0,
                size: (0.0, 0.0),
                d: Vec::new(),
                near_start: Vec::new(),
                near: Vec::new(),
                inside: Vec::new(),
            };
        }
        // Each wall lowers the cells within the cap of it (a cell farther from every wall
        // keeps the cap, a lower bound of its distance): a walk over the walls' surroundings
        // instead of a nearest-wall query per cell.
        let mut dist = alloc::vec![Self::CAP_M; nx * ny];
        Self::visit_near(plan, b.min, cell, (nx, ny), Self::CAP_M, &mut |c, _, d| {
            if d < dist[c] {
                dist[c] = d;
            }
        });
        // Rounded down a millimetre so that the f32 never exceeds the distance.
        let d = dist.iter().map(|&d| (d - 1e-3).max(0.0) as f32).collect();
        let (near_start, near) = Self::near_lists(plan, b.min, cell, nx, ny);
        let inside = Self::inside_centres(plan, b.min, cell, nx, ny);
        Clearance { origin: b.min, nx, size: (nx as f64, ny as f64), d, near_start, near, inside }
    }

    /// Per cell, [`FloorPlan::is_inside`] at its centre, to the bit: row by row, each outline
    /// polygon's [`fill_row`](crate::geometry::Polygon::fill_row) (one pass over its edges per
    /// row instead of a full ring test per centre), as the walkable grid's open space is found.
    fn inside_centres(plan: &FloorPlan, origin: Vec2, cell: f64, nx: usize, ny: usize) -> Vec<bool> {
        let mut inside = alloc::vec![false; nx * ny];
        let mut crossings = Vec::new();
        for (iy, row) in inside.chunks_exact_mut(nx.max(1)).enumerate() {
            let y = origin.y + (iy as f64 + 0.5) * cell;
            for poly in &plan.outline {
                poly.fill_row(y, origin.x, cell, &mut crossings, row);
            }
        }
        inside
    }

    /// Moves up to this long (m) are tested against their start cell's wall list: two
    /// gathered steps (`PhoneConfig::steps_per_update`) with their noise.
    pub(crate) const NEAR_M: f64 = 2.0;
    /// Beyond this many list entries (16 MB) the lists are not built (moves use the wall
    /// index); a mall floor of 1 000 walls needs about 190 000.
    const MAX_NEAR: usize = 1 << 22;

    /// Per cell, the walls within `NEAR_M` of any point of it: a wall is listed when its
    /// distance from the cell's centre is at most `NEAR_M` plus the half-diagonal (a point of
    /// the cell is within the half-diagonal of the centre). Two passes: count, then fill.
    fn near_lists(plan: &FloorPlan, origin: Vec2, cell: f64, nx: usize, ny: usize) -> (Vec<u32>, Vec<u32>) {
        let reach = Self::NEAR_M + 0.5 * core::f64::consts::SQRT_2 * cell + 1e-9;
        let visit = |f: &mut dyn FnMut(usize, u32)| {
            Self::visit_near(plan, origin, cell, (nx, ny), reach, &mut |c, i, _| f(c, i));
        };
        let mut start = alloc::vec![0u32; nx * ny + 1];
        let mut total = 0usize;
        visit(&mut |c, _| {
            start[c + 1] += 1;
            total += 1;
        });
        if total > Self::MAX_NEAR || plan.walls().len() > u32::MAX as usize {
            return (Vec::new(), Vec::new());
        }
        for c in 0..nx * ny {
            start[c + 1] += start[c];
        }
        let mut fill: Vec<u32> = start[..nx * ny].to_vec();
        let mut near = alloc::vec![0u32; total];
        visit(&mut |c, i| {
            near[fill[c] as usize] = i;
            fill[c] += 1;
        });
        (start, near)
    }

    /// Calls `f(cell, wall, distance)` for every cell of the grid (`n` columns and rows of
    /// `cell` m from `origin`) whose centre lies within `reach` of a wall, wall by wall.
    fn visit_near(
        plan: &FloorPlan,
        origin: Vec2,
        cell: f64,
        n: (usize, usize),
        reach: f64,
        f: &mut dyn FnMut(usize, u32, f64),
    ) {
        let span = |lo: f64, hi: f64, o: f64, n: usize| {
            let g = |v: f64| ((v - o) / cell).clamp(0.0, n as f64 - 1.0) as usize;
            (g(lo - reach), g(hi + reach))
        };
        for (i, w) in plan.walls().iter().enumerate() {
            let s = &w.segment;
            let (x0, x1) = span(s.a.x.min(s.b.x), s.a.x.max(s.b.x), origin.x, n.0);
            let (y0, y1) = span(s.a.y.min(s.b.y), s.a.y.max(s.b.y), origin.y, n.1);
            for iy in y0..=y1 {
                for ix in x0..=x1 {
                    let c =
                        Vec2::new(origin.x + (ix as f64 + 0.5) * cell, origin.y + (iy as f64 + 0.5) * cell);
                    let d = s.distance_to(c);
                    if d <= reach {
                        f(iy * n.0 + ix, i as u32, d);
                    }
                }
            }
        }
    }

    /// The exact wall test of `p → q` against `p`'s cell's list — whether it touches a hard
    /// wall and how many soft walls it touches, by [`FloorPlan::check_move`]'s rule — or
    /// `None` when the move is too long for the lists or starts outside them.
    #[inline]
    pub fn check_move_near(&self, plan: &FloorPlan, p: Vec2, q: Vec2, d2: f64) -> Option<(bool, usize)> {
        if self.near_start.is_empty() || d2 > Self::NEAR_M * Self::NEAR_M {
            return None;
        }
        let (_, c) = self.grid_coords(p)?;
        let (a, b) = (self.near_start[c] as usize, self.near_start[c + 1] as usize);
        let step = Segment::new(p, q);
        let reach = step.bounds();
        let walls = plan.walls();
        let mut contacts = WallContacts::default();
        // The box test first, inline: most listed walls are nowhere near a short step.
        let hard = self.near[a..b].iter().any(|&i| {
            walls.get(i as usize).is_some_and(|w| w.segment.box_meets(&reach))
                && contacts.touch(walls, i as usize, &step)
        });
        Some((hard, contacts.soft()))
    }

    /// Where `p` lies in its cell (grid units from the cell's corner) and the cell's index,
    /// when it lies on the grid (a product by the reciprocal, exact for the 0.5 m cell).
    #[inline]
    fn grid_coords(&self, p: Vec2) -> Option<((f64, f64), usize)> {
        let inv = 1.0 / Self::CELL_M;
        let (gx, gy) = ((p.x - self.origin.x) * inv, (p.y - self.origin.y) * inv);
        // For gx ≥ 0, gx < nx is trunc(gx) < nx (nx is an integer); NaN fails `>=`.
        if !(gx >= 0.0 && gy >= 0.0 && gx < self.size.0 && gy < self.size.1) {
            return None;
        }
        // In range (the grid has at most `MAX_CELLS` cells), so the truncations are exact.
        let (ix, iy) = (gx as u32, gy as u32);
        Some(((gx - f64::from(ix), gy - f64::from(iy)), iy as usize * self.nx + ix as usize))
    }

    /// A lower bound of the distance from `p` to the nearest wall (0: unknown).
    #[inline]
    pub fn at(&self, p: Vec2) -> f64 {
        self.at_cell(p).map_or(0.0, |(d, _)| d)
    }

    /// [`at`](Self::at) and `p`'s cell, when `p` lies on the grid.
    #[inline]
    fn at_cell(&self, p: Vec2) -> Option<(f64, usize)> {
        let ((fx, fy), c) = self.grid_coords(p)?;
        let cell = Self::CELL_M;
        let (dx, dy) = ((fx - 0.5).abs() * cell, (fy - 0.5).abs() * cell);
        // |(dx, dy)| ≤ max + (√2 − 1)·min (within 8 %, no square root): the bound stays a
        // lower bound, and a looser one only sends a move to the exact wall test.
        Some((self.d[c] as f64 - (dx.max(dy) + 0.414_213_6 * dx.min(dy)), c))
    }

    /// Whether `p` lies inside the plan's outline, when the grid can tell: where no wall
    /// lies within `p`'s distance of its cell's centre (a positive [`at`](Self::at)), no
    /// outline edge separates the two, and `p` is inside exactly when the centre is. `None`
    /// near the walls, off the grid and for a grid not built.
    #[inline]
    pub fn inside(&self, p: Vec2) -> Option<bool> {
        let (d, c) = self.at_cell(p)?;
        if d > 0.0 { self.inside.get(c).copied() } else { None }
    }
}
