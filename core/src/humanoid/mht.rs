//! Selective multi-hypothesis UKF (thesis ch. 7): a few Gaussian terms over the pose, each
//! updated with its maximum-likelihood correspondence only; "false positive" is one more
//! choice (the percept then leaves the term unchanged); a term's weight is how well it has
//! been explaining percepts conclusively lately, not a product of likelihoods; sensor
//! resetting spawns low-weight terms from pairs of percepts of one image; merging and pruning
//! keep the count small. The output is the strongest term.

use super::lines::{self, FieldLine, LinePercept, MatchTolerance, SegmentPercept};
use super::sim::{SIGMA_BEARING, SIGMA_DEPRESSION, SIGMA_IMAGE_PITCH};
use super::{Field, Percept, Pose, pose_candidates, predict};
use crate::filter::kalman::{Gaussian, Matrix, UnscentedParams, Vector};
use crate::math::wrap_angle;
use alloc::vec::Vec;

#[inline]
fn sq(x: f64) -> f64 {
    x * x
}

/// Tuning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MhtConfig {
    /// Mahalanobis² gate of a correspondence (2 dof).
    pub gate: f64,
    pub max_terms: usize,
    /// Smoothing of a term's explanation score per percept.
    pub score_rate: f64,
    /// Spawn new terms when the best score is below this (and every second anyway).
    pub reset_below: f64,
    /// Apply an image's percepts as one stacked update with the shared pitch error (eq. 5.12)
    /// instead of one by one as independent.
    pub stacked: bool,
    /// Field lines by app. A's consistent correspondences of the whole image (each term picks
    /// the assignment nearest to it), instead of each segment's own nearest line.
    pub consistent_lines: bool,
    /// Mahalanobis² gate (3 dof) of a term against a line assignment's pose.
    pub line_gate: f64,
}

impl Default for MhtConfig {
    fn default() -> Self {
        MhtConfig {
            gate: 11.8,
            max_terms: 8,
            score_rate: 0.08,
            reset_below: 0.6,
            stacked: true,
            consistent_lines: true,
            line_gate: 16.3,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Term {
    g: Gaussian<3>,
    score: f64,
    age: u32,
}

/// The filter.
#[derive(Debug, Clone)]
pub struct MhtUkf {
    field: Field,
    lines: Vec<FieldLine>,
    tol: MatchTolerance,
    cfg: MhtConfig,
    terms: Vec<Term>,
    frames: u64,
}

/// Line assignments spawn terms only when there are at most this many.
const LINE_RESET_MAX: usize = 2;

/// Angular variances of a segment's ends (bearing, depression, the image's common pitch), inflated
/// like the point model's.
fn line_noise_vars() -> (f64, f64, f64) {
    (sq(1.5 * SIGMA_BEARING), sq(1.5 * SIGMA_DEPRESSION), sq(SIGMA_IMAGE_PITCH))
}

fn r_matrix() -> Matrix<2, 2> {
    Matrix::<2, 2>::new(sq(1.5 * SIGMA_BEARING), 0.0, 0.0, sq(1.5 * SIGMA_DEPRESSION) + sq(SIGMA_IMAGE_PITCH))
}

/// Odometry increment → process noise (biped odometry: rotation worst).
pub fn odometry_noise(d: &Pose) -> Matrix<3, 3> {
    let t = libm::sqrt(d[0] * d[0] + d[1] * d[1]);
    let st = 0.15 * t + 0.002;
    let sr = 0.35 * d[2].abs() + 0.05 * t + 0.003;
    Matrix::<3, 3>::from_diagonal(&Vector::<3>::new(st * st, st * st, sr * sr))
}

fn moved(x: &Vector<3>, d: &Pose) -> Vector<3> {
    let (s, c) = libm::sincos(x[2]);
    // No wrap here: sigma points straddling ±π must stay continuous.
    Vector::<3>::new(x[0] + c * d[0] - s * d[1], x[1] + s * d[0] + c * d[1], x[2] + d[2])
}

impl MhtUkf {
    pub fn new(field: Field, cfg: MhtConfig, start: Pose) -> Self {
        let g = Gaussian::new(
            Vector::<3>::new(start[0], start[1], start[2]),
            Matrix::<3, 3>::from_diagonal(&Vector::<3>::new(0.04, 0.04, 0.02)),
        );
        let lines = super::lines::field_lines(&field.dims);
        MhtUkf {
            field,
            lines,
            tol: MatchTolerance::default(),
            cfg,
            terms: alloc::vec![Term { g, score: 0.8, age: 0 }],
            frames: 0,
        }
    }

    pub fn terms(&self) -> usize {
        self.terms.len()
    }

    /// The strongest term's pose.
    pub fn estimate(&self) -> Pose {
        self.terms
            .iter()
            .max_by(|a, b| a.score.total_cmp(&b.score))
            .map_or([0.0; 3], |t| [t.g.mean[0], t.g.mean[1], wrap_angle(t.g.mean[2])])
    }

    /// One camera frame without field lines.
    pub fn step(&mut self, odometry: &Pose, percepts: &[Percept]) {
        self.step_with_lines(odometry, percepts, &[]);
    }

    /// One camera frame: odometry since the last, its point percepts (one stacked update per
    /// term), then its field-line segments (app. A–B), sensor resetting, merging and pruning.
    pub fn step_with_lines(&mut self, odometry: &Pose, percepts: &[Percept], segments: &[SegmentPercept]) {
        self.frames += 1;
        let q = odometry_noise(odometry);
        let up = UnscentedParams::default();
        for t in &mut self.terms {
            let _ = t.g.predict_ukf(|x| moved(x, odometry), &q, &up);
            t.g.mean[2] = wrap_angle(t.g.mean[2]);
            t.age += 1;
        }
        self.update_points(percepts, &up);
        let line_poses = if segments.is_empty() {
            Vec::new()
        } else if self.cfg.consistent_lines {
            self.update_lines(segments)
        } else {
            let vars = line_noise_vars();
            for s in segments {
                let r = lines::segment_noise(s, vars.0, vars.1, vars.2);
                for t in &mut self.terms {
                    lines::update(&mut t.g, &self.lines, &s.line(), &r, self.cfg.gate);
                }
            }
            Vec::new()
        };
        self.reset(percepts, &line_poses);
        self.merge_and_prune();
    }

    /// App. A–B: the image's consistent line assignments; each term takes the one nearest to
    /// it (Mahalanobis, within the line gate) and updates with its lines; a term no assignment
    /// fits is left unchanged (the false-positive choice) and scores 0. Returns the discrete
    /// poses of the assignments, for sensor resetting.
    fn update_lines(&mut self, segments: &[SegmentPercept]) -> Vec<Pose> {
        let m = lines::consistent_correspondences(segments, &self.lines, &self.field.dims, 0.7, &self.tol);
        if m.matches.is_empty() {
            return Vec::new(); // the set holds a false positive: rejected as a whole
        }
        let vars = line_noise_vars();
        let zs: Vec<(LinePercept, Matrix<2, 2>)> =
            segments.iter().map(|s| (s.line(), lines::segment_noise(s, vars.0, vars.1, vars.2))).collect();
        // How far an assignment's pose may be off: the projection error of the segments.
        let slack = Matrix::<3, 3>::from_diagonal(&Vector::<3>::new(sq(0.25), sq(0.25), sq(0.12)));
        for t in &mut self.terms {
            let mean: Pose = [t.g.mean[0], t.g.mean[1], t.g.mean[2]];
            let Some(si) = (t.g.cov + slack).try_inverse() else { continue };
            let d2s = m.matches.iter().enumerate().map(|(k, x)| {
                let p = x.closest_to(&mean);
                let d = Vector::<3>::new(p[0] - mean[0], p[1] - mean[1], wrap_angle(p[2] - mean[2]));
                ((d.transpose() * si * d)[(0, 0)], k)
            });
            let outcome = match nearest_within(d2s, self.cfg.line_gate) {
                Some((score, k)) => {
                    for (j, (z, r)) in m.matches[k].lines.iter().zip(&zs) {
                        if let Some(j) = j {
                            lines::update_gated(&mut t.g, &self.lines[*j], z, r, self.cfg.gate);
                        }
                    }
                    score
                }
                None => 0.0,
            };
            t.score += self.cfg.score_rate * (outcome - t.score);
        }
        m.matches.iter().filter(|x| x.free.is_none()).map(|x| x.pose).collect()
    }

    /// The point percepts of one image.
    fn update_points(&mut self, percepts: &[Percept], up: &UnscentedParams) {
        let r = r_matrix();
        if self.cfg.stacked {
            for t in &mut self.terms {
                // Correspondences at the predicted belief, then one stacked update per three.
                let mut items = Vec::new();
                for p in percepts {
                    let outcome = match correspond(&self.field, &t.g, p, &r, self.cfg.gate) {
                        Some((score, fx, fy)) => {
                            items.push((*p, fx, fy));
                            score
                        }
                        None => 0.0,
                    };
                    t.score += self.cfg.score_rate * (outcome - t.score);
                }
                for chunk in items.chunks(3) {
                    match chunk.len() {
                        1 => update_stacked::<2>(&mut t.g, chunk, up),
                        2 => update_stacked::<4>(&mut t.g, chunk, up),
                        _ => update_stacked::<6>(&mut t.g, chunk, up),
                    }
                }
            }
        } else {
            for p in percepts {
                for t in &mut self.terms {
                    let outcome = update_term(&self.field, &mut t.g, p, &r, self.cfg.gate, up);
                    t.score += self.cfg.score_rate * (outcome - t.score);
                }
            }
        }
    }

    /// Sensor resetting: low-weight terms at the poses of pairs of point percepts and of the
    /// image's line assignments (app. A), when the best term explains too little, and once a
    /// second anyway.
    fn reset(&mut self, percepts: &[Percept], line_poses: &[Pose]) {
        let best = self.terms.iter().map(|t| t.score).fold(0.0, f64::max);
        if (percepts.len() < 2 && line_poses.is_empty())
            || (best >= self.cfg.reset_below && !self.frames.is_multiple_of(15))
        {
            return;
        }
        // Line poses only when they are few: two perpendicular lines alone fit many places.
        let from_lines = if line_poses.len() <= LINE_RESET_MAX { line_poses } else { &[] };
        let field = &self.field;
        let from_pairs = (0..percepts.len()).flat_map(|i| {
            (i + 1..percepts.len()).flat_map(move |j| pose_candidates(field, &percepts[i], &percepts[j], 0.3))
        });
        let mut spawned = 0;
        for c in from_lines.iter().copied().chain(from_pairs) {
            if spawned >= 3 {
                break;
            }
            let near = self.terms.iter().any(|t| {
                libm::hypot(t.g.mean[0] - c[0], t.g.mean[1] - c[1]) < 0.5
                    && wrap_angle(t.g.mean[2] - c[2]).abs() < 0.4
            });
            if near {
                continue;
            }
            let g = Gaussian::new(
                Vector::<3>::new(c[0], c[1], c[2]),
                Matrix::<3, 3>::from_diagonal(&Vector::<3>::new(0.09, 0.09, 0.04)),
            );
            self.terms.push(Term { g, score: 0.35, age: 0 });
            spawned += 1;
        }
    }

    fn merge_and_prune(&mut self) {
        self.terms.sort_by(|a, b| b.score.total_cmp(&a.score));
        let mut kept: Vec<Term> = Vec::with_capacity(self.terms.len());
        for t in self.terms.drain(..) {
            let dup = kept.iter().any(|k| {
                libm::hypot(k.g.mean[0] - t.g.mean[0], k.g.mean[1] - t.g.mean[1]) < 0.3
                    && wrap_angle(k.g.mean[2] - t.g.mean[2]).abs() < 0.3
            });
            let weak = t.score < 0.15 && t.age > 45;
            // The last term standing is never pruned.
            let drop = dup || (weak && !kept.is_empty());
            if !drop {
                kept.push(t);
            }
        }
        kept.truncate(self.cfg.max_terms);
        self.terms = kept;
    }
}

/// Updates one term with a percept's maximum-likelihood correspondence. Returns how well the
/// term explained it: 1 conclusively (one feature fits), 0.5 ambiguously, 0 not at all (the
/// false-positive choice: the term is left unchanged).
fn update_term(
    field: &Field,
    g: &mut Gaussian<3>,
    p: &Percept,
    r: &Matrix<2, 2>,
    gate: f64,
    up: &UnscentedParams,
) -> f64 {
    let Some((score, fx, fy)) = correspond(field, g, p, r, gate) else { return 0.0 };
    let pose: Pose = [g.mean[0], g.mean[1], g.mean[2]];
    let (b0, _) = predict(&pose, fx, fy);
    // The measured bearing unwrapped next to the prediction, so sigma-point means never wrap.
    let z = Vector::<2>::new(b0 + wrap_angle(p.bearing - b0), p.depression);
    let h = |x: &Vector<3>| {
        let (b, d) = predict(&[x[0], x[1], x[2]], fx, fy);
        Vector::<2>::new(b0 + wrap_angle(b - b0), d)
    };
    if g.update_ukf(&z, h, r, up).is_ok() {
        g.mean[2] = wrap_angle(g.mean[2]);
    }
    score
}

/// The maximum-likelihood correspondence of a percept for a term: (score, feature x, y), or
/// `None` when no feature is within the gate (the false-positive choice).
fn correspond(
    field: &Field,
    g: &Gaussian<3>,
    p: &Percept,
    r: &Matrix<2, 2>,
    gate: f64,
) -> Option<(f64, f64, f64)> {
    let pose: Pose = [g.mean[0], g.mean[1], g.mean[2]];
    let d2s = field.of_class(p.class).filter_map(|f| {
        let (b, d) = predict(&pose, f.x, f.y);
        let nu = Vector::<2>::new(wrap_angle(p.bearing - b), p.depression - d);
        // Jacobian at the mean by central differences: S = H P Hᵀ + R for the gate.
        let mut h = Matrix::<2, 3>::zeros();
        for k in 0..3 {
            let e = 1e-4;
            let (mut a, mut c) = (pose, pose);
            a[k] += e;
            c[k] -= e;
            let (ba, da) = predict(&a, f.x, f.y);
            let (bc, dc) = predict(&c, f.x, f.y);
            h[(0, k)] = wrap_angle(ba - bc) / (2.0 * e);
            h[(1, k)] = (da - dc) / (2.0 * e);
        }
        let si = (h * g.cov * h.transpose() + r).try_inverse()?;
        Some(((nu.transpose() * si * nu)[(0, 0)], (f.x, f.y)))
    });
    nearest_within(d2s, gate).map(|(score, (fx, fy))| (score, fx, fy))
}

/// The nearest of `candidates` (Mahalanobis², candidate) if it is within `gate`, with how
/// conclusively it explains the percept: 1 when no other candidate is within the gate, 0.5
/// otherwise. `None`: nothing within the gate (the false-positive choice).
fn nearest_within<T>(candidates: impl Iterator<Item = (f64, T)>, gate: f64) -> Option<(f64, T)> {
    let mut best: Option<(f64, T)> = None;
    let mut second = f64::INFINITY;
    for (d2, x) in candidates {
        match &best {
            Some((b, _)) if d2 >= *b => second = second.min(d2),
            _ => {
                if let Some((b, _)) = &best {
                    second = second.min(*b);
                }
                best = Some((d2, x));
            }
        }
    }
    let (d2, x) = best?;
    if d2 > gate {
        return None;
    }
    Some((if second > gate { 1.0 } else { 0.5 }, x))
}

/// Eq. 5.12: the percepts of one image in one stacked update. Their vertical angles share the
/// camera's pitch error, so the stacked noise has σ²_pitch between every pair of vertical
/// components; applying them one by one as independent would count that error K times.
fn update_stacked<const M: usize>(g: &mut Gaussian<3>, items: &[(Percept, f64, f64)], up: &UnscentedParams) {
    let k = M / 2;
    debug_assert_eq!(items.len(), k);
    let pose: Pose = [g.mean[0], g.mean[1], g.mean[2]];
    let b0: Vec<f64> = items.iter().map(|(_, fx, fy)| predict(&pose, *fx, *fy).0).collect();
    let mut z = Vector::<M>::zeros();
    let mut r = Matrix::<M, M>::zeros();
    let (vb, vd, vp) = (sq(1.5 * SIGMA_BEARING), sq(1.5 * SIGMA_DEPRESSION), sq(SIGMA_IMAGE_PITCH));
    for (i, (p, _, _)) in items.iter().enumerate() {
        z[2 * i] = b0[i] + wrap_angle(p.bearing - b0[i]);
        z[2 * i + 1] = p.depression;
        r[(2 * i, 2 * i)] = vb;
        for j in 0..k {
            r[(2 * i + 1, 2 * j + 1)] = vp + if i == j { vd } else { 0.0 };
        }
    }
    let h = |x: &Vector<3>| {
        let mut out = Vector::<M>::zeros();
        for (i, (_, fx, fy)) in items.iter().enumerate() {
            let (b, d) = predict(&[x[0], x[1], x[2]], *fx, *fy);
            out[2 * i] = b0[i] + wrap_angle(b - b0[i]);
            out[2 * i + 1] = d;
        }
        out
    };
    if g.update_ukf(&z, h, &r, up).is_ok() {
        g.mean[2] = wrap_angle(g.mean[2]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::humanoid::{FeatureClass, FieldDims};

    fn belief() -> Gaussian<3> {
        Gaussian::new(
            Vector::<3>::new(1.0, 0.5, 0.2),
            Matrix::<3, 3>::from_diagonal(&Vector::<3>::new(0.04, 0.04, 0.01)),
        )
    }

    /// One percept stacked is the single update; two stacked match an EKF update with the
    /// stacked noise of eq. 5.12.
    #[test]
    fn the_stacked_update_reduces_to_the_single_one_and_matches_the_ekf_with_the_stacked_noise() {
        let field = Field::new(FieldDims::default());
        let up = UnscentedParams::default();
        let truth: Pose = [1.1, 0.4, 0.25];
        let see = |x: f64, y: f64| {
            let (b, d) = predict(&truth, x, y);
            Percept { class: FeatureClass::PenaltyMark, bearing: b, depression: d + 0.01 }
        };
        let p = see(3.2, 0.0);
        let (mut a, mut b) = (belief(), belief());
        update_term(&field, &mut a, &p, &r_matrix(), 11.8, &up);
        update_stacked::<2>(&mut b, &[(p, 3.2, 0.0)], &up);
        assert!((a.mean - b.mean).norm() < 1e-12 && (a.cov - b.cov).norm() < 1e-12);

        // Two percepts stacked: the same as an EKF update with the stacked noise of eq. 5.12
        // (σ²_pitch between the two vertical angles), to linearisation error.
        let q = Percept { class: FeatureClass::XCrossing, ..see(0.0, 0.75) };
        let items = [(p, 3.2, 0.0), (q, 0.0, 0.75)];
        // A tight prior keeps the UKF's and the EKF's linearisations together.
        let tight = Gaussian::new(
            Vector::<3>::new(1.1, 0.42, 0.24),
            Matrix::<3, 3>::from_diagonal(&Vector::<3>::new(4e-4, 4e-4, 1e-4)),
        );
        let mut stacked = tight;
        update_stacked::<4>(&mut stacked, &items, &up);
        let mut ekf = tight;
        let m0: Pose = [ekf.mean[0], ekf.mean[1], ekf.mean[2]];
        let hf = |x: &Vector<3>| {
            let mut o = Vector::<4>::zeros();
            for (i, (_, fx, fy)) in items.iter().enumerate() {
                let (bb, dd) = predict(&[x[0], x[1], x[2]], *fx, *fy);
                o[2 * i] = bb;
                o[2 * i + 1] = dd;
            }
            o
        };
        let mut jac = Matrix::<4, 3>::zeros();
        for k in 0..3 {
            let (mut xa, mut xb) = (ekf.mean, ekf.mean);
            xa[k] += 1e-6;
            xb[k] -= 1e-6;
            let d = (hf(&xa) - hf(&xb)) / 2e-6;
            for i in 0..4 {
                jac[(i, k)] = d[i];
            }
        }
        let (vb, vd, vp) = (sq(1.5 * SIGMA_BEARING), sq(1.5 * SIGMA_DEPRESSION), sq(SIGMA_IMAGE_PITCH));
        let r = Matrix::<4, 4>::from_row_slice(&[
            vb,
            0.0,
            0.0,
            0.0, //
            0.0,
            vd + vp,
            0.0,
            vp, //
            0.0,
            0.0,
            vb,
            0.0, //
            0.0,
            vp,
            0.0,
            vd + vp,
        ]);
        let z = Vector::<4>::new(p.bearing, p.depression, q.bearing, q.depression);
        let _ = m0;
        ekf.update_ekf(&z, hf, &jac, &r).unwrap();
        assert!((ekf.mean - stacked.mean).norm() < 1e-4, "{} vs {}", ekf.mean, stacked.mean);
        assert!((ekf.cov - stacked.cov).norm() < 0.02 * ekf.cov.norm(), "{} vs {}", ekf.cov, stacked.cov);
    }
}
