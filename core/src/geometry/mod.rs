//! 2-D geometry in a floor's metric frame: points, segments, polygons, and the floor plan.

mod clearance;
mod floorplan;
mod grid;

pub use clearance::Clearance;
pub(crate) use floorplan::WallContacts;
pub use floorplan::{Area, FloorPlan, FloorPlanError, Wall, WallKind};
pub use grid::WallIndex;

use alloc::vec::Vec;
use core::ops::{Add, Mul, Sub};
use serde::{Deserialize, Serialize};

/// A point or vector in the floor frame (metres, x east, y north).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vec2 {
    pub x: f64,
    pub y: f64,
}

impl Vec2 {
    pub const fn new(x: f64, y: f64) -> Self {
        Vec2 { x, y }
    }
    pub fn dot(self, o: Vec2) -> f64 {
        self.x * o.x + self.y * o.y
    }
    /// z component of the 3-D cross product.
    pub fn cross(self, o: Vec2) -> f64 {
        self.x * o.y - self.y * o.x
    }
    pub fn norm(self) -> f64 {
        crate::math::sqrt(self.dot(self))
    }
    pub fn distance(self, o: Vec2) -> f64 {
        (self - o).norm()
    }
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

impl Add for Vec2 {
    type Output = Vec2;
    fn add(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x + o.x, self.y + o.y)
    }
}
impl Sub for Vec2 {
    type Output = Vec2;
    fn sub(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x - o.x, self.y - o.y)
    }
}
impl Mul<f64> for Vec2 {
    type Output = Vec2;
    fn mul(self, s: f64) -> Vec2 {
        Vec2::new(self.x * s, self.y * s)
    }
}

/// A closed line segment from `a` to `b`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    pub a: Vec2,
    pub b: Vec2,
}

/// Sign of the turn a → b → c: > 0 counter-clockwise, < 0 clockwise, 0 collinear.
pub fn orient(a: Vec2, b: Vec2, c: Vec2) -> f64 {
    (b - a).cross(c - a)
}

fn on_segment_if_collinear(a: Vec2, b: Vec2, p: Vec2) -> bool {
    p.x >= a.x.min(b.x) && p.x <= a.x.max(b.x) && p.y >= a.y.min(b.y) && p.y <= a.y.max(b.y)
}

impl Segment {
    pub const fn new(a: Vec2, b: Vec2) -> Self {
        Segment { a, b }
    }

    /// The segment's closed bounding box.
    #[inline]
    pub fn bounds(&self) -> Aabb {
        Aabb {
            min: Vec2::new(self.a.x.min(self.b.x), self.a.y.min(self.b.y)),
            max: Vec2::new(self.a.x.max(self.b.x), self.a.y.max(self.b.y)),
        }
    }

    /// Whether the segment's bounding box meets the closed box `b`: a segment that shares a
    /// point with another meets the other's box.
    #[inline]
    pub fn box_meets(&self, b: &Aabb) -> bool {
        let s = self.bounds();
        s.min.x <= b.max.x && b.min.x <= s.max.x && s.min.y <= b.max.y && b.min.y <= s.max.y
    }

    /// Whether two closed segments share at least one point: proper crossings, touching at an
    /// end point and collinear overlap all count. A step that ends exactly on a wall has
    /// reached the wall. Segments whose bounding boxes are apart share no point: that cheaper
    /// test comes first.
    pub fn intersects(&self, o: &Segment) -> bool {
        if !self.box_meets(&o.bounds()) {
            return false;
        }
        let d1 = orient(o.a, o.b, self.a);
        let d2 = orient(o.a, o.b, self.b);
        let d3 = orient(self.a, self.b, o.a);
        let d4 = orient(self.a, self.b, o.b);
        if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
            && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
        {
            return true;
        }
        (d1 == 0.0 && on_segment_if_collinear(o.a, o.b, self.a))
            || (d2 == 0.0 && on_segment_if_collinear(o.a, o.b, self.b))
            || (d3 == 0.0 && on_segment_if_collinear(self.a, self.b, o.a))
            || (d4 == 0.0 && on_segment_if_collinear(self.a, self.b, o.b))
    }

    /// Euclidean distance from `p` to the closest point of the segment.
    pub fn distance_to(&self, p: Vec2) -> f64 {
        let ab = self.b - self.a;
        let len2 = ab.dot(ab);
        let t = if len2 > 0.0 { ((p - self.a).dot(ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
        (self.a + ab * t).distance(p)
    }

    /// Whether the segment passes through the closed rectangle [lo, hi] (Liang–Barsky).
    pub fn touches_box(&self, lo: Vec2, hi: Vec2) -> bool {
        let d = self.b - self.a;
        let mut t0 = 0.0f64;
        let mut t1 = 1.0f64;
        for (p, q) in
            [(-d.x, self.a.x - lo.x), (d.x, hi.x - self.a.x), (-d.y, self.a.y - lo.y), (d.y, hi.y - self.a.y)]
        {
            if p == 0.0 {
                if q < 0.0 {
                    return false;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
                if t0 > t1 {
                    return false;
                }
            }
        }
        true
    }

    pub fn length(&self) -> f64 {
        self.a.distance(self.b)
    }
}

/// A polygon: one exterior ring and any number of holes. Rings are stored open (the last
/// vertex is not a repeat of the first).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Polygon {
    pub exterior: Vec<Vec2>,
    pub holes: Vec<Vec<Vec2>>,
}

/// Even-odd test of `p` against one ring.
pub fn point_in_ring(ring: &[Vec2], p: Vec2) -> bool {
    let mut inside = false;
    let n = ring.len();
    if n < 3 {
        return false;
    }
    let mut j = n - 1;
    for i in 0..n {
        let (a, b) = (ring[i], ring[j]);
        if (a.y > p.y) != (b.y > p.y) {
            let x_cross = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
            if p.x < x_cross {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

/// The edges of a ring, closing it.
pub fn ring_edges(ring: &[Vec2]) -> impl Iterator<Item = Segment> + '_ {
    let n = ring.len();
    (0..n).filter_map(move |i| {
        let (a, b) = (ring[i], ring[(i + 1) % n]);
        (a != b).then_some(Segment::new(a, b))
    })
}

/// Signed area of a ring (positive when counter-clockwise).
pub fn ring_area(ring: &[Vec2]) -> f64 {
    let n = ring.len();
    let mut s = 0.0;
    for i in 0..n {
        s += ring[i].cross(ring[(i + 1) % n]);
    }
    s / 2.0
}

impl Polygon {
    /// Whether `p` is inside the exterior ring and outside every hole.
    pub fn contains(&self, p: Vec2) -> bool {
        point_in_ring(&self.exterior, p) && !self.holes.iter().any(|h| point_in_ring(h, p))
    }

    /// Sets `row[ix]` for each `ix` whose point (`x0 + (ix + ½)·cell`, `y`) the polygon
    /// [`contains`](Self::contains) — the same answer, to the bit — leaving the others as they
    /// are: the exterior's crossings of the row's line as [`point_in_ring`] computes them (same
    /// edge order, same formula), sorted once, instead of a full ring test per point.
    /// `crossings` is scratch space.
    pub fn fill_row(&self, y: f64, x0: f64, cell: f64, crossings: &mut Vec<f64>, row: &mut [bool]) {
        let ring = &self.exterior;
        let n = ring.len();
        if n < 3 {
            return;
        }
        crossings.clear();
        let mut j = n - 1;
        for i in 0..n {
            let (a, b) = (ring[i], ring[j]);
            if (a.y > y) != (b.y > y) {
                crossings.push(a.x + (y - a.y) / (b.y - a.y) * (b.x - a.x));
            }
            j = i;
        }
        crossings.sort_unstable_by(f64::total_cmp);
        let nx = row.len();
        // A point is inside when an odd number of crossings lie strictly to its right, that
        // is (their count being even) when it lies in [x₁, x₂), [x₃, x₄), ….
        for pair in crossings.chunks_exact(2) {
            let (lo, hi) = (pair[0], pair[1]);
            // Candidate cells, one more on either side; the exact test decides.
            let first = libm::floor((lo - x0) / cell - 0.5).max(0.0);
            let last = (libm::ceil((hi - x0) / cell - 0.5) + 1.0).min(nx as f64);
            if first >= last {
                continue;
            }
            for (ix, c) in row.iter_mut().enumerate().take(last as usize).skip(first as usize) {
                let cx = x0 + (ix as f64 + 0.5) * cell;
                if cx >= lo && cx < hi && !self.holes.iter().any(|h| point_in_ring(h, Vec2::new(cx, y))) {
                    *c = true;
                }
            }
        }
    }

    /// All boundary edges (exterior and holes).
    pub fn edges(&self) -> impl Iterator<Item = Segment> + '_ {
        ring_edges(&self.exterior).chain(self.holes.iter().flat_map(|h| ring_edges(h)))
    }

    /// Area in m² (holes subtracted).
    pub fn area(&self) -> f64 {
        ring_area(&self.exterior).abs() - self.holes.iter().map(|h| ring_area(h).abs()).sum::<f64>()
    }
}

/// An axis-aligned rectangle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Aabb {
    pub min: Vec2,
    pub max: Vec2,
}

impl Aabb {
    /// The empty box (absorbs nothing; `extend` grows it).
    pub const EMPTY: Aabb = Aabb {
        min: Vec2::new(f64::INFINITY, f64::INFINITY),
        max: Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
    };
    pub fn extend(&mut self, p: Vec2) {
        self.min.x = self.min.x.min(p.x);
        self.min.y = self.min.y.min(p.y);
        self.max.x = self.max.x.max(p.x);
        self.max.y = self.max.y.max(p.y);
    }
    pub fn is_empty(&self) -> bool {
        !(self.min.x <= self.max.x && self.min.y <= self.max.y)
    }
    pub fn width(&self) -> f64 {
        self.max.x - self.min.x
    }
    pub fn height(&self) -> f64 {
        self.max.y - self.min.y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seg(ax: f64, ay: f64, bx: f64, by: f64) -> Segment {
        Segment::new(Vec2::new(ax, ay), Vec2::new(bx, by))
    }

    #[test]
    fn proper_crossing_and_miss() {
        assert!(seg(0.0, 0.0, 2.0, 2.0).intersects(&seg(0.0, 2.0, 2.0, 0.0)));
        assert!(!seg(0.0, 0.0, 1.0, 1.0).intersects(&seg(0.0, 2.0, 0.9, 1.2)));
        // parallel, not collinear
        assert!(!seg(0.0, 0.0, 2.0, 0.0).intersects(&seg(0.0, 1.0, 2.0, 1.0)));
    }

    #[test]
    fn segment_box_test() {
        let s = seg(1.0, 3.0, 0.0, 1.0);
        let b = |x0: f64, y0: f64, x1: f64, y1: f64| Aabb { min: Vec2::new(x0, y0), max: Vec2::new(x1, y1) };
        assert_eq!(s.bounds(), b(0.0, 1.0, 1.0, 3.0));
        assert!(s.box_meets(&b(0.5, 0.0, 2.0, 1.5)));
        // Closed: a box that only touches an edge meets it.
        assert!(s.box_meets(&b(1.0, 3.0, 2.0, 4.0)));
        assert!(!s.box_meets(&b(1.001, 0.0, 2.0, 4.0)));
        assert!(!s.box_meets(&b(-1.0, 3.001, 2.0, 4.0)));
        // A segment crossing the box's corner region but not its box still meets the box test
        // (it is only a necessary condition), and intersects() decides.
        let t = seg(0.0, 2.9, 0.2, 5.0);
        assert!(t.box_meets(&s.bounds()) && !t.intersects(&s));
    }

    #[test]
    fn touching_counts_as_contact() {
        // endpoint on the other segment's interior (T junction)
        assert!(seg(1.0, 0.0, 1.0, 1.0).intersects(&seg(0.0, 0.0, 2.0, 0.0)));
        // shared endpoint
        assert!(seg(0.0, 0.0, 1.0, 1.0).intersects(&seg(1.0, 1.0, 2.0, 0.0)));
        // stops just short
        assert!(!seg(1.0, 0.001, 1.0, 1.0).intersects(&seg(0.0, 0.0, 2.0, 0.0)));
    }

    #[test]
    fn collinear_cases() {
        // overlapping
        assert!(seg(0.0, 0.0, 2.0, 0.0).intersects(&seg(1.0, 0.0, 3.0, 0.0)));
        // one contains the other
        assert!(seg(0.0, 0.0, 4.0, 0.0).intersects(&seg(1.0, 0.0, 2.0, 0.0)));
        // touching end to end
        assert!(seg(0.0, 0.0, 1.0, 0.0).intersects(&seg(1.0, 0.0, 2.0, 0.0)));
        // collinear but disjoint
        assert!(!seg(0.0, 0.0, 1.0, 0.0).intersects(&seg(1.5, 0.0, 2.0, 0.0)));
        // vertical collinear disjoint
        assert!(!seg(0.0, 0.0, 0.0, 1.0).intersects(&seg(0.0, 1.5, 0.0, 2.0)));
        // degenerate point segment on a segment
        assert!(seg(0.5, 0.0, 0.5, 0.0).intersects(&seg(0.0, 0.0, 1.0, 0.0)));
    }

    #[test]
    fn segment_box_overlap() {
        let (lo, hi) = (Vec2::new(0.0, 0.0), Vec2::new(1.0, 1.0));
        assert!(seg(-1.0, 0.5, 2.0, 0.5).touches_box(lo, hi)); // passes through
        assert!(seg(0.2, 0.2, 0.3, 0.3).touches_box(lo, hi)); // inside
        assert!(seg(-1.0, 0.0, 1.0, 2.0).touches_box(lo, hi)); // through the corner (0, 1)
        assert!(!seg(-1.0, 1.5, 1.0, 3.0).touches_box(lo, hi));
        assert!(!seg(2.0, -1.0, 2.0, 2.0).touches_box(lo, hi)); // vertical, outside
    }

    #[test]
    fn point_segment_distance() {
        let s = seg(0.0, 0.0, 2.0, 0.0);
        assert!((s.distance_to(Vec2::new(1.0, 1.0)) - 1.0).abs() < 1e-12);
        assert!((s.distance_to(Vec2::new(3.0, 0.0)) - 1.0).abs() < 1e-12);
        assert!((s.distance_to(Vec2::new(-3.0, 4.0)) - 5.0).abs() < 1e-12);
    }

    #[test]
    fn polygon_with_hole() {
        let sq = |x0: f64, y0: f64, s: f64| {
            alloc::vec![
                Vec2::new(x0, y0),
                Vec2::new(x0 + s, y0),
                Vec2::new(x0 + s, y0 + s),
                Vec2::new(x0, y0 + s)
            ]
        };
        let p = Polygon { exterior: sq(0.0, 0.0, 10.0), holes: alloc::vec![sq(4.0, 4.0, 2.0)] };
        assert!(p.contains(Vec2::new(1.0, 1.0)));
        assert!(!p.contains(Vec2::new(5.0, 5.0)));
        assert!(!p.contains(Vec2::new(11.0, 5.0)));
        assert!((p.area() - 96.0).abs() < 1e-9);
        assert_eq!(p.edges().count(), 8);
    }
}
