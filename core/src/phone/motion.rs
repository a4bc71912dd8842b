//! The pedestrian motion model (thesis §6.3): each gait step moves every particle by the
//! step turned by the particle's heading bias and scaled by its stride, with the thesis's
//! three noises (heading, step length, white translation) and slow random walks of bias and
//! stride; moves through hard walls kill, soft walls, the path prior, the wall-direction
//! prior and the magnetic model weigh. Steps are gathered and applied
//! [`PhoneConfig::steps_per_update`] at a time.

use super::config::{MAX_STEPS_PER_UPDATE, PhoneConfig};
use super::magnetic::magnitude_loglik;
use super::{Particle, PhoneMaps};
use crate::event::TimeNs;
use crate::filter::particle::{ParticleFilter, normal_pair};
use crate::geometry::{FloorPlan, Vec2};
use alloc::collections::VecDeque;
use alloc::vec::Vec;

/// Bins of [`wall_directions`] over 180°.
pub const WALL_DIRECTION_BINS: usize = 180;

/// The length-weighted share of a plan's walls per direction modulo 180° (sums to 1; all
/// zero without walls).
pub fn wall_directions(plan: &FloorPlan) -> Vec<f64> {
    let mut h = alloc::vec![0.0; WALL_DIRECTION_BINS];
    let mut total = 0.0;
    for w in plan.walls() {
        let d = w.segment.b - w.segment.a;
        let len = libm::sqrt(d.x * d.x + d.y * d.y);
        if len > 0.0 {
            h[direction_bin(d.y, d.x)] += len;
            total += len;
        }
    }
    if total > 0.0 {
        h.iter_mut().for_each(|v| *v /= total);
    }
    h
}

/// The bin of direction (x, y) modulo 180° among [`WALL_DIRECTION_BINS`].
#[inline]
pub(crate) fn direction_bin(y: f64, x: f64) -> usize {
    let mut a = fast_atan2(y, x);
    if a < 0.0 {
        a += core::f64::consts::PI;
    }
    ((a * (WALL_DIRECTION_BINS as f64 / core::f64::consts::PI)) as usize).min(WALL_DIRECTION_BINS - 1)
}

/// atan2 to about 1.2e-5 rad: octant reduction and the polynomial of Abramowitz & Stegun
/// 4.4.49 for atan on [0, 1] (a table look-up does not need libm's last digits).
#[inline]
pub(crate) fn fast_atan2(y: f64, x: f64) -> f64 {
    use core::f64::consts::{FRAC_PI_2, PI};
    let (ax, ay) = (x.abs(), y.abs());
    let (mn, mx) = if ax < ay { (ax, ay) } else { (ay, ax) };
    // Zero (or NaN) length: no direction.
    if mx.is_nan() || mx <= 0.0 {
        return 0.0;
    }
    let a = mn / mx;
    let s = a * a;
    let mut r =
        a * (0.999_866_0 + s * (-0.330_299_5 + s * (0.180_141_0 + s * (-0.085_133_0 + s * 0.020_835_1))));
    if ay > ax {
        r = FRAC_PI_2 - r;
    }
    if x < 0.0 {
        r = PI - r;
    }
    if y < 0.0 { -r } else { r }
}

/// The wall-direction prior of a straight step: τ·ln((1 − ε) + ε·π·p(θ)) per direction bin,
/// p the walls' direction density smoothed by a wrapped Gaussian of σ (mod 180°).
#[derive(Debug, Clone)]
pub(crate) struct DirectionPrior {
    pub(crate) table: Vec<f64>,
}

impl DirectionPrior {
    pub(crate) fn new(cfg: &PhoneConfig, walls: &[f64]) -> DirectionPrior {
        let n = walls.len().max(1);
        let eps = if cfg.direction_weight.is_finite() { cfg.direction_weight.clamp(0.0, 1.0) } else { 0.0 };
        let temper = if cfg.direction_temper.is_finite() { cfg.direction_temper.max(0.0) } else { 0.0 };
        let sigma = if cfg.direction_kernel_rad.is_finite() {
            cfg.direction_kernel_rad.clamp(0.01, 1.0)
        } else {
            0.125
        };
        let bin = core::f64::consts::PI / n as f64;
        let total: f64 = walls.iter().sum();
        // The wrapped kernel depends on the bins' difference i − j alone: one value per
        // difference (2n − 1 of them) instead of one per pair of bins (n²: the 180² · 3
        // exponentials made a new localizer cost 7 % of the test walks' filter time).
        let kernel: Vec<f64> = (0..2 * n - 1)
            .map(|e| {
                let d = (e as f64 - (n - 1) as f64) * bin;
                // Wrapped over ±1 period of 180°.
                (-1..=1)
                    .map(|m| {
                        let x = d + m as f64 * core::f64::consts::PI;
                        libm::exp(-0.5 * x * x / (sigma * sigma))
                    })
                    .sum()
            })
            .collect();
        let table = (0..n)
            .map(|i| {
                // Density relative to uniform: Σ_j share_j · kernel(i − j) / (1/π).
                let dens: f64 = if total > 0.0 {
                    walls
                        .iter()
                        .enumerate()
                        .filter(|(_, w)| **w > 0.0)
                        .map(|(j, w)| {
                            let k = kernel[i + n - 1 - j];
                            w / total * k / (sigma * libm::sqrt(2.0 * core::f64::consts::PI))
                        })
                        .sum::<f64>()
                        * core::f64::consts::PI
                } else {
                    1.0
                };
                temper * libm::log((1.0 - eps) + eps * dens)
            })
            .collect();
        DirectionPrior { table }
    }

    /// The prior's log-weight of heading `h` (rad, any turn): its bin modulo 180°, taken from
    /// the angle itself (no arctangent of its sine and cosine).
    #[inline]
    pub(crate) fn log_weight(&self, h: f64) -> f64 {
        use core::f64::consts::PI;
        let a = h - PI * crate::math::floor(h * (1.0 / PI));
        let bin = (a * (self.table.len() as f64 / PI)) as usize;
        self.table[bin.min(self.table.len() - 1)]
    }
}

/// One gathered step: its time, the stretch's displacement up to it (after the survey
/// calibration, before each particle's heading bias and stride scale), the mean magnetometer
/// magnitude over it, and the variance of its white translational noise.
#[derive(Debug, Clone, Copy, Default)]
struct PendingStep {
    t: TimeNs,
    cum: Vec2,
    mag: Option<f64>,
    noise_var: f64,
    /// The step's heading when it is straight (the wall-direction prior's), else `None`.
    straight: Option<f64>,
}

/// The steps gathered since the cloud last moved.
#[derive(Debug, Clone, Default)]
struct PendingSteps {
    steps: [PendingStep; MAX_STEPS_PER_UPDATE],
    n: usize,
}

impl PendingSteps {
    /// The gathered steps' summed displacement (zero without steps).
    fn displacement(&self) -> Vec2 {
        self.n.checked_sub(1).map_or(Vec2::default(), |i| self.steps[i].cum)
    }
}

/// The motion model's state: the steps gathered since the cloud last moved and what the
/// next step needs to know of the ones before it.
#[derive(Debug)]
pub(crate) struct PedestrianMotion {
    pending: PendingSteps,
    last_step_t: Option<TimeNs>,
    /// The last step headings of the odometry (for the straight-walking test).
    recent_headings: VecDeque<f64>,
    /// The wall-direction prior's log-weight per heading bin.
    direction_prior: DirectionPrior,
    /// The magnetometer's field magnitude (µT) summed over the current step, and its samples.
    mag_sum: f64,
    mag_n: u32,
    /// The move pass's moves between its two passes (each live particle's end point and
    /// heading error), kept to reuse the allocation.
    moves: Vec<(Vec2, f64)>,
}

/// What a move of the cloud left behind: the time of its last step, and the particles'
/// points at each step before the last (Wi-Fi readings heard there are scored there).
#[derive(Debug)]
pub(crate) struct Moved {
    pub t: TimeNs,
    pub inner: Vec<(TimeNs, Vec<Vec2>)>,
}

impl PedestrianMotion {
    pub(crate) fn new(cfg: &PhoneConfig, maps: &PhoneMaps) -> PedestrianMotion {
        PedestrianMotion {
            pending: PendingSteps::default(),
            last_step_t: None,
            recent_headings: VecDeque::new(),
            direction_prior: DirectionPrior::new(cfg, &maps.wall_directions),
            mag_sum: 0.0,
            mag_n: 0,
            moves: Vec::new(),
        }
    }

    /// Adds a magnetometer sample (µT, device frame) to the current step's field magnitude.
    pub(crate) fn observe_magnetometer(&mut self, x: f64, y: f64, z: f64) {
        let n = libm::sqrt(x * x + y * y + z * z);
        self.mag_sum += n;
        self.mag_n += 1;
    }

    /// Steps gathered and not yet applied.
    pub(crate) fn gathered(&self) -> usize {
        self.pending.n
    }

    /// Forgets the gathered steps (a new cloud).
    pub(crate) fn drop_gathered(&mut self) {
        self.pending.n = 0;
    }

    /// The gathered steps' summed displacement (m; zero without steps).
    pub(crate) fn displacement(&self) -> Vec2 {
        self.pending.displacement()
    }

    /// Gathers one calibrated step of `length` (m) towards `heading` (rad, world) at `t`;
    /// `true` when `steps_per_update` are gathered and the cloud should move.
    pub(crate) fn gather(&mut self, cfg: &PhoneConfig, t: TimeNs, length: f64, heading: f64) -> bool {
        let per_update = cfg.steps_per_update.clamp(1, MAX_STEPS_PER_UPDATE);
        let dt = self.last_step_t.map_or(0.5, |l| (t.saturating_sub(l) as f64 * 1e-9).clamp(0.0, 5.0));
        self.last_step_t = Some(t);
        let mag = (self.mag_n > 0).then(|| self.mag_sum / self.mag_n as f64);
        (self.mag_sum, self.mag_n) = (0.0, 0);
        // Heuristic drift elimination, generalised: on a straight stretch, headings parallel
        // to the plan's walls are likelier.
        let straight = self.recent_headings.len() >= cfg.straight_window
            && self
                .recent_headings
                .iter()
                .all(|p| crate::math::wrap_angle(heading - p).abs() < cfg.straight_tolerance_rad);
        self.recent_headings.push_back(heading);
        while self.recent_headings.len() > cfg.straight_window {
            self.recent_headings.pop_front();
        }
        let noise = cfg.xy_noise_m + cfg.standing_noise_m * libm::sqrt(dt);
        let pend = &mut self.pending;
        let before = pend.displacement();
        let (sh, ch) = crate::math::sincos(heading);
        pend.steps[pend.n] = PendingStep {
            t,
            cum: before + Vec2::new(length * ch, length * sh),
            mag,
            noise_var: noise * noise,
            straight: straight.then_some(heading),
        };
        pend.n += 1;
        pend.n >= per_update
    }

    /// Moves every particle by the gathered steps (the thesis's three noises plus slow
    /// random walks of heading bias and stride scale, scaled to the number of steps), kills
    /// the moves through hard walls and weights by soft walls, the path prior, the
    /// wall-direction prior and the field magnitude at each step's point. `None` without
    /// gathered steps.
    pub(crate) fn move_cloud(
        &mut self,
        pf: &mut ParticleFilter<Particle>,
        maps: &PhoneMaps,
        cfg: &PhoneConfig,
    ) -> Option<Moved> {
        let k = self.pending.n;
        if k == 0 {
            return None;
        }
        self.pending.n = 0;
        let steps = self.pending.steps;
        let soft_log = libm::log(cfg.soft_wall_penalty.clamp(1e-6, 1.0));
        // The path prior's log weight per walkable-grid level (a level beyond these: 0).
        let path_logs: [f64; crate::field::walkable::WalkableGrid::OPEN as usize + 1] =
            core::array::from_fn(|level| libm::log(cfg.path_prior_weight(level as u8)));
        let path_prior = path_logs.iter().any(|l| *l < 0.0);
        let steps = &steps[..k];
        let d = steps[k - 1].cum;
        // Independent per-step noises over k steps: the walks' and the white noise's
        // variances add up (×k), the heading and length errors of a displacement k times
        // as long average out (÷k).
        let kf = k as f64;
        let sk = libm::sqrt(kf);
        let (bias_sd, scale_sd) = (cfg.bias_walk_rad * sk, cfg.scale_walk * sk);
        let (heading_sd, length_sd) = (cfg.heading_noise_rad / sk, cfg.length_noise / sk);
        let noise = libm::sqrt(steps.iter().map(|s| s.noise_var).sum::<f64>());
        let directions = (cfg.direction_weight > 0.0).then_some(&self.direction_prior);
        let magnitude = maps.magnetic.as_ref().filter(|_| cfg.magnitude_temper > 0.0);
        let levels = maps.magnitude.as_ref();
        // The particles' points at the steps before the last (Wi-Fi readings heard there are
        // scored there); a particle that does not move keeps its place.
        let mut inner: Vec<Vec<Vec2>> =
            (1..k).map(|_| pf.particles().iter().map(|q| q.p).collect()).collect();
        // Two passes over the cloud: the noises and the moves first (arithmetic on each
        // particle's own state and the random stream), then the maps' look-ups at the moved
        // points (independent of the stream, so the look-ups of consecutive particles can be
        // under way together). A particle that does not move (dead) is skipped by both.
        let mut moves = core::mem::take(&mut self.moves);
        moves.clear();
        pf.predict_indexed(|i, q, r| {
            let ((g0, g1), (g2, g3), (g4, g5)) = (normal_pair(r), normal_pair(r), normal_pair(r));
            q.heading_bias += bias_sd * g0;
            q.scale = (q.scale + scale_sd * g1).clamp(0.5, 1.6);
            let turn = q.heading_bias + heading_sd * g2;
            let f = q.scale * (1.0 + length_sd * g3);
            let (s, c) = crate::math::sincos(turn);
            let (fc, fs) = (f * c, f * s);
            let white = Vec2::new(noise * g4, noise * g5);
            let to = q.p + Vec2::new(fc * d.x - fs * d.y, fs * d.x + fc * d.y) + white;
            for (j, st) in steps[..k - 1].iter().enumerate() {
                let (u, w) = (st.cum, white * ((j + 1) as f64 / kf));
                inner[j][i] = q.p + Vec2::new(fc * u.x - fs * u.y + w.x, fs * u.x + fc * u.y + w.y);
            }
            moves.push((to, turn));
            0.0
        });
        let mut next = moves.iter();
        pf.predict_indexed(|i, q, _| {
            let Some(&(to, turn)) = next.next() else { return 0.0 };
            let (hard, soft) = maps.check_move(q.p, to);
            if hard {
                // Killed where it stood: its inner points are its place.
                for pos in inner.iter_mut() {
                    pos[i] = q.p;
                }
                return f64::NEG_INFINITY;
            }
            let mut ll = soft as f64 * soft_log;
            for (j, st) in steps.iter().enumerate() {
                let at = if j + 1 == k { to } else { inner[j][i] };
                if path_prior && let Some(w) = &maps.walkable {
                    ll += path_logs.get(w.level(at) as usize).copied().unwrap_or(0.0);
                }
                // The field magnitude over the step, scored at the particle's point after it.
                if let (Some(m), Some(z)) = (magnitude, st.mag) {
                    ll += magnitude_loglik(m, levels, at, z, cfg.magnitude_temper);
                }
                if let (Some(dp), Some(h)) = (directions, st.straight) {
                    ll += dp.log_weight(h + turn);
                }
            }
            q.p = to;
            ll
        });
        self.moves = moves;
        let inner = steps.iter().zip(inner).map(|(st, pos)| (st.t, pos)).collect();
        Some(Moved { t: steps[k - 1].t, inner })
    }
}
