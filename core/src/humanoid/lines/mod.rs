//! Field lines (thesis app. A–B). A seen line is a segment on the ground in the robot frame;
//! its line in normal form (ρ, α) — distance from the robot and direction of its normal — is
//! what the Kalman update measures (app. B), with the analytic Jacobian. A line fixes the
//! distance to it and the heading relative to it, nothing along it.
//!
//! Which field line each seen segment is comes from app. A's consistent correspondences
//! ([`consistent_correspondences`]): the segments of one image are split by a main-direction
//! accumulator into two perpendicular sets, and every assignment of field lines that fits all
//! of them geometrically at one pose is enumerated, skipping every assignment that only differs
//! from a failed one after its first conflict. With perpendicular segments each assignment
//! fixes a pose; with parallel ones only an interval along the lines. A segment no assignment
//! explains makes the whole image's lines rejected (the thesis's choice: a set known to hold a
//! false positive is not used partly).

use super::{FieldDims, Pose};
use crate::filter::kalman::{Gaussian, Matrix, Vector};
use crate::math::wrap_angle;
use alloc::vec::Vec;
use core::f64::consts::{FRAC_PI_2, PI};

/// A field line n·p = c with unit normal n = (cos β, sin β); β is 0 (a line x = c, across the
/// field) or π/2 (a line y = c, along the field).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldLine {
    pub beta: f64,
    pub c: f64,
    /// Where the painted segment runs, along the line (m): y for lines x = c, x for y = c.
    pub extent: (f64, f64),
}

impl FieldLine {
    /// The field axis the line's normal points along: 0 (x) for x = c, 1 (y) for y = c.
    pub fn normal_axis(&self) -> usize {
        if self.beta.abs() < 0.1 { 0 } else { 1 }
    }
}

/// A line percept: distance (m) and normal direction (rad, robot frame) of the line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinePercept {
    pub rho: f64,
    pub alpha: f64,
}

/// A seen field-line segment: its two ends on the ground, robot frame (m). The ends are where
/// the view cut the line, rarely the painted line's own ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentPercept {
    pub a: [f64; 2],
    pub b: [f64; 2],
}

impl SegmentPercept {
    pub fn length(&self) -> f64 {
        libm::hypot(self.b[0] - self.a[0], self.b[1] - self.a[1])
    }

    /// The segment's direction folded into [0, π).
    pub fn direction(&self) -> f64 {
        fold(libm::atan2(self.b[1] - self.a[1], self.b[0] - self.a[0]), PI)
    }

    /// The segment's line in normal form, ρ ≥ 0.
    pub fn line(&self) -> LinePercept {
        let phi = self.direction();
        let (s, c) = libm::sincos(phi);
        let (nx, ny) = (-s, c);
        let rho = nx * self.a[0] + ny * self.a[1];
        if rho >= 0.0 {
            LinePercept { rho, alpha: libm::atan2(ny, nx) }
        } else {
            LinePercept { rho: -rho, alpha: libm::atan2(-ny, -nx) }
        }
    }

    /// Both ends in field coordinates for a robot at `pose`.
    fn on_field(&self, pose: &Pose) -> [[f64; 2]; 2] {
        let (s, c) = libm::sincos(pose[2]);
        let tr = |p: [f64; 2]| [pose[0] + c * p[0] - s * p[1], pose[1] + s * p[0] + c * p[1]];
        [tr(self.a), tr(self.b)]
    }
}

/// `x` folded into [0, period).
fn fold(x: f64, period: f64) -> f64 {
    let r = x % period;
    if r < 0.0 { r + period } else { r }
}

/// Distance of two angles on a circle of `period`.
fn circ_dist(a: f64, b: f64, period: f64) -> f64 {
    let d = fold(a - b, period);
    d.min(period - d)
}

/// The field's lines: touchlines, goal lines, halfway line, and the penalty areas' front and
/// side lines.
pub fn field_lines(d: &FieldDims) -> Vec<FieldLine> {
    let (hx, hy) = (d.length / 2.0, d.width / 2.0);
    let (pa, pl) = (d.penalty_area_width / 2.0, hx - d.penalty_area_length);
    let x = |c, e| FieldLine { beta: 0.0, c, extent: e };
    let y = |c, e| FieldLine { beta: FRAC_PI_2, c, extent: e };
    alloc::vec![
        y(hy, (-hx, hx)),
        y(-hy, (-hx, hx)),
        x(hx, (-hy, hy)),
        x(-hx, (-hy, hy)),
        x(0.0, (-hy, hy)),
        x(pl, (-pa, pa)),
        x(-pl, (-pa, pa)),
        y(pa, (pl, hx)),
        y(-pa, (pl, hx)),
        y(pa, (-hx, -pl)),
        y(-pa, (-hx, -pl)),
    ]
}

/// The line as the robot at `pose` sees it, in the representation with ρ ≥ 0.
pub fn measure(pose: &Pose, l: &FieldLine) -> LinePercept {
    let (s, c) = libm::sincos(l.beta);
    let rho = l.c - (c * pose[0] + s * pose[1]);
    let alpha = wrap_angle(l.beta - pose[2]);
    if rho >= 0.0 {
        LinePercept { rho, alpha }
    } else {
        LinePercept { rho: -rho, alpha: wrap_angle(alpha + PI) }
    }
}

/// ∂(ρ, α)/∂(x, y, θ) of [`measure`] (away from ρ = 0).
pub fn jacobian(pose: &Pose, l: &FieldLine) -> Matrix<2, 3> {
    let (s, c) = libm::sincos(l.beta);
    let sign = if l.c - (c * pose[0] + s * pose[1]) >= 0.0 { 1.0 } else { -1.0 };
    Matrix::<2, 3>::new(-sign * c, -sign * s, 0.0, 0.0, 0.0, -1.0)
}

/// The noise of a segment's (ρ, α), propagated from the angular noise of its two ends: each
/// end's horizontal and vertical angle as the camera saw it, the vertical ones sharing the
/// image's pitch error (σ² `pitch_var` between them).
pub fn segment_noise(
    seg: &SegmentPercept,
    bearing_var: f64,
    depression_var: f64,
    pitch_var: f64,
) -> Matrix<2, 2> {
    let h = super::CAMERA_HEIGHT_M;
    let to_angles = |p: [f64; 2]| {
        let d = libm::hypot(p[0], p[1]).max(1e-3);
        [libm::atan2(p[1], p[0]), libm::atan2(h, d)]
    };
    let to_ground = |b: f64, dep: f64| {
        let d = h / libm::tan(dep.max(1e-3));
        [d * libm::cos(b), d * libm::sin(b)]
    };
    let (ea, eb) = (to_angles(seg.a), to_angles(seg.b));
    let u = [ea[0], ea[1], eb[0], eb[1]];
    let z0 = seg.line();
    let f = |u: &[f64; 4]| {
        let s = SegmentPercept { a: to_ground(u[0], u[1]), b: to_ground(u[2], u[3]) };
        let l = s.line();
        // Continue the representation of the unperturbed line (no ρ-sign flip, no wrap).
        let (sa, ca) = libm::sincos(z0.alpha);
        let (sl, cl) = libm::sincos(l.alpha);
        let same = ca * cl + sa * sl >= 0.0;
        if same {
            [l.rho, z0.alpha + wrap_angle(l.alpha - z0.alpha)]
        } else {
            [-l.rho, z0.alpha + wrap_angle(l.alpha + PI - z0.alpha)]
        }
    };
    let mut j = Matrix::<2, 4>::zeros();
    for k in 0..4 {
        let e = 1e-6;
        let (mut p, mut m) = (u, u);
        p[k] += e;
        m[k] -= e;
        let (fp, fm) = (f(&p), f(&m));
        j[(0, k)] = (fp[0] - fm[0]) / (2.0 * e);
        j[(1, k)] = (fp[1] - fm[1]) / (2.0 * e);
    }
    let mut cu = Matrix::<4, 4>::zeros();
    cu[(0, 0)] = bearing_var;
    cu[(2, 2)] = bearing_var;
    cu[(1, 1)] = depression_var + pitch_var;
    cu[(3, 3)] = depression_var + pitch_var;
    cu[(1, 3)] = pitch_var;
    cu[(3, 1)] = pitch_var;
    let mut r = j * cu * j.transpose();
    // A floor for segments seen end-on or very short, where the linearisation says too little.
    r[(0, 0)] += 1e-6;
    r[(1, 1)] += 1e-6;
    r
}

/// Updates the belief with a line percept's maximum-likelihood line (EKF, analytic Jacobian),
/// each percept on its own. Returns whether a line was within `gate` (Mahalanobis², 2 dof).
pub fn update(
    g: &mut Gaussian<3>,
    lines: &[FieldLine],
    z: &LinePercept,
    r: &Matrix<2, 2>,
    gate: f64,
) -> bool {
    let mut best: Option<(f64, FieldLine)> = None;
    for l in lines {
        let Some(d2) = mahalanobis2(g, l, z, r) else { continue };
        if best.is_none_or(|b| d2 < b.0) {
            best = Some((d2, *l));
        }
    }
    let Some((d2, l)) = best else { return false };
    if d2 > gate {
        return false;
    }
    update_with(g, &l, z, r);
    true
}

/// [`update_with`] when the percept is within `gate` (Mahalanobis², 2 dof) of the line;
/// returns whether it was.
pub fn update_gated(
    g: &mut Gaussian<3>,
    l: &FieldLine,
    z: &LinePercept,
    r: &Matrix<2, 2>,
    gate: f64,
) -> bool {
    if mahalanobis2(g, l, z, r).is_none_or(|d2| d2 > gate) {
        return false;
    }
    update_with(g, l, z, r);
    true
}

/// Mahalanobis² of a line percept from its predicted measurement of field line `l` (`None`
/// when the innovation covariance is singular).
fn mahalanobis2(g: &Gaussian<3>, l: &FieldLine, z: &LinePercept, r: &Matrix<2, 2>) -> Option<f64> {
    let pose: Pose = [g.mean[0], g.mean[1], g.mean[2]];
    let p = measure(&pose, l);
    let nu = Vector::<2>::new(z.rho - p.rho, wrap_angle(z.alpha - p.alpha));
    let h = jacobian(&pose, l);
    let si = (h * g.cov * h.transpose() + r).try_inverse()?;
    Some((nu.transpose() * si * nu)[(0, 0)])
}

/// The line update of app. B with a given field line.
pub fn update_with(g: &mut Gaussian<3>, l: &FieldLine, z: &LinePercept, r: &Matrix<2, 2>) {
    let pose: Pose = [g.mean[0], g.mean[1], g.mean[2]];
    let p0 = measure(&pose, l);
    let zz = Vector::<2>::new(z.rho, p0.alpha + wrap_angle(z.alpha - p0.alpha));
    let h = jacobian(&pose, l);
    let hf = |x: &Vector<3>| {
        let p = measure(&[x[0], x[1], x[2]], l);
        Vector::<2>::new(p.rho, p0.alpha + wrap_angle(p.alpha - p0.alpha))
    };
    if g.update_ekf(&zz, hf, &h, r).is_ok() {
        g.mean[2] = wrap_angle(g.mean[2]);
    }
}

/// Tolerances of the geometric check of app. A.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatchTolerance {
    /// How far (rad) a segment's direction may be from the main direction or its normal.
    pub angle: f64,
    /// How far (m) an end may lie off its field line, or beyond its painted line's ends:
    /// `end_m` plus `sigmas` × the end's radial error, which grows with the square of its
    /// range: σr = (h² + d²)/h · `depression_sigma` for a camera at height h.
    pub end_m: f64,
    pub sigmas: f64,
    pub depression_sigma: f64,
    /// Segments used (the longest); the rest are left out of the enumeration.
    pub max_segments: usize,
    /// Assignments kept at most.
    pub max_matches: usize,
}

impl MatchTolerance {
    /// The tolerance of an end `r` (robot frame).
    pub fn at(&self, r: [f64; 2]) -> f64 {
        let h = super::CAMERA_HEIGHT_M;
        self.end_m + self.sigmas * (h * h + r[0] * r[0] + r[1] * r[1]) / h * self.depression_sigma
    }
}

impl Default for MatchTolerance {
    fn default() -> Self {
        MatchTolerance {
            angle: 0.26,
            end_m: 0.1,
            sigmas: 1.0,
            depression_sigma: 0.025,
            max_segments: 6,
            max_matches: 64,
        }
    }
}

/// One consistent assignment of field lines to the seen segments.
#[derive(Debug, Clone, PartialEq)]
pub struct LineMatch {
    /// The pose it implies (for parallel segments: the middle of [`LineMatch::free`]).
    pub pose: Pose,
    /// For parallel segments only: the field axis (0 = x, 1 = y) along which the pose is free
    /// and its interval there.
    pub free: Option<(usize, f64, f64)>,
    /// Per seen segment, its field line (index into the field lines); `None` for a segment
    /// left out (a direction outlier, or beyond `max_segments`).
    pub lines: Vec<Option<usize>>,
}

impl LineMatch {
    /// The pose of the match closest to `p` (within the free interval, if any).
    pub fn closest_to(&self, p: &Pose) -> Pose {
        let mut q = self.pose;
        if let Some((axis, lo, hi)) = self.free {
            q[axis] = p[axis].clamp(lo, hi);
        }
        q
    }
}

/// The result of [`consistent_correspondences`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LineMatches {
    pub main_direction: Option<f64>,
    pub matches: Vec<LineMatch>,
    /// Assignments checked (partial ones included): what the skipping saves.
    pub checked: usize,
    /// The enumeration stopped at `max_matches`.
    pub truncated: bool,
}

/// App. A, alg. 3 line 1: the main direction in [0, π/2). An accumulator of 1° cells over the
/// first quadrant; each segment, its direction folded into the quadrant (25°, 115°, 205° all
/// vote as 25°), votes with its length on every cell within `tol`. The direction is the
/// length-weighted mean of the best cell's voters, averaged on the 90° circle so that 89° and
/// 1° average to 0°.
pub fn main_direction(segs: &[SegmentPercept], tol: f64) -> Option<f64> {
    const CELLS: usize = 90;
    let q = FRAC_PI_2;
    let mut acc = [0.0f64; CELLS];
    for s in segs {
        let d = fold(s.direction(), q);
        for (k, a) in acc.iter_mut().enumerate() {
            let centre = (k as f64 + 0.5) * q / CELLS as f64;
            if circ_dist(d, centre, q) <= tol {
                *a += s.length();
            }
        }
    }
    let (best, votes) = acc.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1))?;
    if *votes <= 0.0 {
        return None;
    }
    let centre = (best as f64 + 0.5) * q / CELLS as f64;
    let (mut sx, mut sy) = (0.0, 0.0);
    for s in segs {
        let d = fold(s.direction(), q);
        if circ_dist(d, centre, q) <= tol {
            let (si, co) = libm::sincos(4.0 * d);
            sx += s.length() * co;
            sy += s.length() * si;
        }
    }
    Some(fold(libm::atan2(sy, sx) / 4.0, q))
}

/// App. A, alg. 3–4: every assignment of field lines to the seen segments that fits them all
/// at one pose on the carpet (the field plus `border_m`). Segments are ordered by importance
/// — the longest of each perpendicular set first, as they fix the pose, then by length — and
/// enumerated depth first: an assignment whose k-th segment conflicts is abandoned with every
/// assignment sharing its first k choices (alg. 4 line 15–17).
pub fn consistent_correspondences(
    segs: &[SegmentPercept],
    lines: &[FieldLine],
    dims: &FieldDims,
    border_m: f64,
    tol: &MatchTolerance,
) -> LineMatches {
    let mut out = LineMatches::default();
    // The longest segments, by index.
    let mut used: Vec<usize> = (0..segs.len()).filter(|&i| segs[i].length() > 1e-6).collect();
    used.sort_by(|&a, &b| segs[b].length().total_cmp(&segs[a].length()));
    used.truncate(tol.max_segments);
    let picked: Vec<SegmentPercept> = used.iter().map(|&i| segs[i]).collect();
    let Some(main) = main_direction(&picked, tol.angle) else { return out };
    out.main_direction = Some(main);
    // Line 2: the two perpendicular clusters; the rest are direction outliers.
    let (mut l1, mut l2) = (Vec::new(), Vec::new());
    for &i in &used {
        let d = segs[i].direction();
        if circ_dist(d, main, PI) <= tol.angle {
            l1.push(i);
        } else if circ_dist(d, main + FRAC_PI_2, PI) <= tol.angle {
            l2.push(i);
        }
    }
    // Fixed order: the longest of L1, the longest of L2, then the rest by length.
    let mut order: Vec<(usize, bool)> = Vec::new();
    let perpendicular = !l1.is_empty() && !l2.is_empty();
    if perpendicular {
        order.push((l1[0], true));
        order.push((l2[0], false));
        let mut rest: Vec<(usize, bool)> =
            l1[1..].iter().map(|&i| (i, true)).chain(l2[1..].iter().map(|&i| (i, false))).collect();
        rest.sort_by(|a, b| segs[b.0].length().total_cmp(&segs[a.0].length()));
        order.extend(rest);
    } else {
        order.extend(l1.iter().chain(&l2).map(|&i| (i, !l1.is_empty())));
    }
    let bounds = [dims.length / 2.0 + border_m, dims.width / 2.0 + border_m];
    for i in 0..4 {
        // Line 4: the heading that turns L1 onto a field axis (i = 0..3: the four ways).
        let theta = wrap_angle(i as f64 * FRAC_PI_2 - main);
        // Under this heading, segments of L1 run along x when i is even (lines y = c).
        let along_x = |in_l1: bool| in_l1 == (i % 2 == 0);
        let mut search = Search {
            segs,
            lines,
            order: &order,
            theta,
            bounds,
            tol,
            assign: Vec::with_capacity(order.len()),
            out: &mut out,
            along_x: &along_x,
        };
        if perpendicular {
            search.perpendicular(0);
        } else {
            search.parallel(0, None);
        }
        if out.truncated {
            break;
        }
    }
    out
}

/// The depth-first enumeration of one heading.
struct Search<'a, F: Fn(bool) -> bool> {
    segs: &'a [SegmentPercept],
    lines: &'a [FieldLine],
    order: &'a [(usize, bool)],
    theta: f64,
    bounds: [f64; 2],
    tol: &'a MatchTolerance,
    assign: Vec<usize>,
    out: &'a mut LineMatches,
    along_x: &'a F,
}

impl<F: Fn(bool) -> bool> Search<'_, F> {
    /// The field lines a segment may be under this heading: those along its field direction.
    fn candidates(&self, k: usize) -> impl Iterator<Item = usize> + '_ {
        let want_axis = if (self.along_x)(self.order[k].1) { 1 } else { 0 };
        (0..self.lines.len()).filter(move |&j| self.lines[j].normal_axis() == want_axis)
    }

    /// The segment's ends turned by the heading (robot position not added yet).
    fn turned(&self, k: usize) -> [[f64; 2]; 2] {
        self.segs[self.order[k].0].on_field(&[0.0, 0.0, self.theta])
    }

    /// Whether segment `k` fits field line `j` with the robot at `pose`.
    fn fits(&self, k: usize, j: usize, pose: &Pose) -> bool {
        let s = &self.segs[self.order[k].0];
        let l = &self.lines[j];
        let (n, a) = (l.normal_axis(), 1 - l.normal_axis());
        s.on_field(pose).iter().zip([s.a, s.b]).all(|(p, r)| {
            let e = self.tol.at(r);
            (p[n] - l.c).abs() <= e && p[a] >= l.extent.0 - e && p[a] <= l.extent.1 + e
        })
    }

    fn emit(&mut self, pose: Pose, free: Option<(usize, f64, f64)>) {
        if self.out.matches.len() >= self.tol.max_matches {
            self.out.truncated = true;
            return;
        }
        let mut lines = alloc::vec![None; self.segs.len()];
        for (k, &j) in self.assign.iter().enumerate() {
            lines[self.order[k].0] = Some(j);
        }
        self.out.matches.push(LineMatch { pose, free, lines });
    }

    /// Alg. 4: the first two choices fix the pose, every further one is checked against it.
    fn perpendicular(&mut self, k: usize) {
        if self.out.truncated {
            return;
        }
        if k == self.order.len() {
            let pose = self.pose_of_first_two();
            self.emit(pose, None);
            return;
        }
        let cands: Vec<usize> = self.candidates(k).collect();
        for j in cands {
            self.out.checked += 1;
            self.assign.push(j);
            let ok = if k == 0 {
                true // the pose needs the second choice too
            } else {
                let pose = self.pose_of_first_two();
                let on_carpet = pose[0].abs() <= self.bounds[0] && pose[1].abs() <= self.bounds[1];
                on_carpet && (k > 1 || self.fits(0, self.assign[0], &pose)) && self.fits(k, j, &pose)
            };
            if ok {
                self.perpendicular(k + 1);
            }
            self.assign.pop();
        }
    }

    /// The robot position that puts the first two segments on their lines.
    fn pose_of_first_two(&self) -> Pose {
        let mut pose = [0.0, 0.0, self.theta];
        for k in 0..2 {
            let l = &self.lines[self.assign[k]];
            let t = self.turned(k);
            let n = l.normal_axis();
            pose[n] = l.c - 0.5 * (t[0][n] + t[1][n]);
        }
        pose
    }

    /// Parallel segments only: the first choice fixes the coordinate across the lines, each
    /// further one must agree with it and narrows the interval along them.
    fn parallel(&mut self, k: usize, state: Option<(usize, f64, f64, f64)>) {
        if self.out.truncated {
            return;
        }
        if k == self.order.len() {
            if let Some((n, across, lo, hi)) = state {
                let a = 1 - n;
                let mut pose = [0.0, 0.0, self.theta];
                pose[n] = across;
                pose[a] = 0.5 * (lo + hi);
                self.emit(pose, Some((a, lo, hi)));
            }
            return;
        }
        let cands: Vec<usize> = self.candidates(k).collect();
        for j in cands {
            self.out.checked += 1;
            let l = self.lines[j];
            let (n, a) = (l.normal_axis(), 1 - l.normal_axis());
            let t = self.turned(k);
            let s = &self.segs[self.order[k].0];
            let across = match state {
                None => l.c - 0.5 * (t[0][n] + t[1][n]),
                Some((_, v, _, _)) => v,
            };
            let perp_ok =
                t.iter().zip([s.a, s.b]).all(|(p, r)| (p[n] + across - l.c).abs() <= self.tol.at(r));
            // Each end within its painted line (and tolerance): an interval of positions.
            let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
            for (p, r) in t.iter().zip([s.a, s.b]) {
                let e = self.tol.at(r);
                lo = lo.max(l.extent.0 - e - p[a]);
                hi = hi.min(l.extent.1 + e - p[a]);
            }
            lo = lo.max(-self.bounds[a]);
            hi = hi.min(self.bounds[a]);
            if let Some((_, _, plo, phi)) = state {
                lo = lo.max(plo);
                hi = hi.min(phi);
            }
            if perp_ok && lo <= hi && across.abs() <= self.bounds[n] {
                self.assign.push(j);
                self.parallel(k + 1, Some((n, across, lo, hi)));
                self.assign.pop();
            }
        }
    }
}

#[cfg(test)]
mod tests;
