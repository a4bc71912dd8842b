//! The walker: goal-directed walks through free space with human gait timing.
//!
//! Legs go along shortest paths between random goals, at a speed drawn from 0.8–1.6 m/s, with
//! pauses at some goals. Cadence follows the constant *walk ratio* model (step length divided
//! by cadence is nearly constant for a person across speeds: Sekiya & Nagasaki 1998), so
//! step frequency f = sqrt(v / (60·W)) with W ≈ 0.005–0.0062 m/(steps/min), which gives
//! 1.5–2.3 Hz over the speed range and step length L = v / f. The same model holds while
//! speeding up and slowing down: the cadence is the leg's times sqrt(v / v_leg), so a walker
//! coming to a halt takes fewer, shorter steps rather than tiny steps at full cadence.

use super::route::FreeSpace;
use crate::geometry::{FloorPlan, Vec2};
use crate::math::{atan2, wrap_angle};
use crate::random::{SimRng, uniform};
use alloc::vec::Vec;
use rand::RngExt;

/// Walking speed range (m/s).
pub const SPEED_RANGE: (f64, f64) = (0.8, 1.6);
/// Step frequency range (Hz).
pub const STEP_HZ_RANGE: (f64, f64) = (1.5, 2.3);

const ACCEL_MPS2: f64 = 1.0;
const TURN_RATE_RAD_S: f64 = 2.5;

/// One leg of the walk, for tests and reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegInfo {
    pub t_start_s: f64,
    pub t_end_s: f64,
    pub speed_mps: f64,
    pub step_hz: f64,
    pub step_length_m: f64,
}

/// Instantaneous torso state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorsoState {
    pub position: Vec2,
    /// Torso forward direction (rad, counter-clockwise from east).
    pub heading: f64,
    /// Heading rate (rad/s).
    pub turn_rate: f64,
    pub speed: f64,
    /// Longitudinal acceleration dv/dt (m/s²).
    pub accel_long: f64,
    /// Gait phase in steps (one unit per step; integer = heel strike).
    pub phase: f64,
    pub step_hz: f64,
    /// Gait intensity 0 (standing) … 1 (walking at leg speed).
    pub envelope: f64,
    /// Leg target speed (sets gait amplitudes).
    pub target_speed: f64,
}

/// The walker.
#[derive(Debug, Clone)]
pub struct Walker {
    walk_ratio: f64,
    /// The current leg's cadence at its target speed (Hz).
    leg_hz: f64,
    path: Vec<Vec2>,
    seg: usize,
    along: f64,
    pause_left_s: f64,
    pause_after: f64,
    pub state: TorsoState,
    pub legs: Vec<LegInfo>,
    /// Times (s) of heel strikes while walking.
    pub steps_s: Vec<f64>,
    /// Gait intensity (envelope) at each heel strike.
    pub step_envelopes: Vec<f64>,
    pub distance_m: f64,
    t_s: f64,
}

impl Walker {
    /// A walker standing at a random free position.
    pub fn new(free: &FreeSpace, rng: &mut SimRng) -> Walker {
        let start = free.free_cell_center(rng.random_range(0..free.free_count().max(1)));
        Walker {
            walk_ratio: uniform(rng, 0.0050, 0.0062),
            leg_hz: 1.8,
            path: alloc::vec![start],
            seg: 0,
            along: 0.0,
            pause_left_s: uniform(rng, 1.0, 2.0),
            pause_after: 0.0,
            state: TorsoState {
                position: start,
                heading: uniform(rng, -3.1, 3.1),
                turn_rate: 0.0,
                speed: 0.0,
                accel_long: 0.0,
                phase: 0.0,
                step_hz: 1.8,
                envelope: 0.0,
                target_speed: 1.0,
            },
            legs: Vec::new(),
            steps_s: Vec::new(),
            step_envelopes: Vec::new(),
            distance_m: 0.0,
            t_s: 0.0,
        }
    }

    /// Sets the walk ratio (m per step/min) for the legs to come.
    pub fn set_walk_ratio(&mut self, w: f64) {
        self.walk_ratio = w;
    }

    fn remaining(&self) -> f64 {
        let mut r = 0.0;
        for i in self.seg..self.path.len().saturating_sub(1) {
            r += self.path[i].distance(self.path[i + 1]);
        }
        r - self.along
    }

    fn start_leg(&mut self, plan: &FloorPlan, free: &FreeSpace, rng: &mut SimRng) {
        for _ in 0..200 {
            let goal = free.free_cell_center(rng.random_range(0..free.free_count().max(1)));
            if goal.distance(self.state.position) < 4.0 {
                continue;
            }
            if let Some(path) = free.path(plan, self.state.position, goal) {
                let v = uniform(rng, SPEED_RANGE.0, SPEED_RANGE.1);
                let f = libm::sqrt(v / (60.0 * self.walk_ratio)).clamp(STEP_HZ_RANGE.0, STEP_HZ_RANGE.1);
                self.path = path;
                self.seg = 0;
                self.along = 0.0;
                self.state.target_speed = v;
                self.leg_hz = f;
                self.pause_after = if rng.random::<f64>() < 0.4 { uniform(rng, 1.0, 6.0) } else { 0.3 };
                self.legs.push(LegInfo {
                    t_start_s: self.t_s,
                    t_end_s: f64::NAN,
                    speed_mps: v,
                    step_hz: f,
                    step_length_m: v / f,
                });
                return;
            }
        }
        // Nowhere to go (tiny free space): keep standing.
        self.pause_left_s = 5.0;
    }

    /// Advances by `dt` seconds.
    pub fn advance(&mut self, dt: f64, plan: &FloorPlan, free: &FreeSpace, rng: &mut SimRng) {
        self.t_s += dt;
        let v_old = self.state.speed;
        if self.pause_left_s > 0.0 {
            self.pause_left_s -= dt;
            self.state.speed = (self.state.speed - 1.5 * dt).max(0.0);
            if self.pause_left_s <= 0.0 {
                self.start_leg(plan, free, rng);
            }
        } else {
            let remaining = self.remaining();
            let brake = libm::sqrt(2.0 * ACCEL_MPS2 * remaining.max(0.0));
            self.state.speed =
                (self.state.speed + ACCEL_MPS2 * dt).min(self.state.target_speed).min(brake.max(0.15));
            let mut step = (self.state.speed * dt).min(remaining.max(0.0));
            self.distance_m += step;
            while step > 0.0 && self.seg + 1 < self.path.len() {
                let len = self.path[self.seg].distance(self.path[self.seg + 1]);
                if self.along + step < len {
                    self.along += step;
                    step = 0.0;
                } else {
                    step -= len - self.along;
                    self.seg += 1;
                    self.along = 0.0;
                }
            }
            if self.seg + 1 >= self.path.len() {
                // Arrived.
                self.state.position = *self.path.last().unwrap_or(&self.state.position);
                self.pause_left_s = self.pause_after;
                if let Some(l) = self.legs.last_mut() {
                    l.t_end_s = self.t_s;
                }
            } else {
                let (a, b) = (self.path[self.seg], self.path[self.seg + 1]);
                let len = a.distance(b).max(1e-9);
                self.state.position = a + (b - a) * (self.along / len);
            }
        }
        // Heading follows the path direction with a limited turn rate.
        if self.seg + 1 < self.path.len() && self.pause_left_s <= 0.0 {
            let d = self.path[self.seg + 1] - self.path[self.seg];
            let want = atan2(d.y, d.x);
            let err = wrap_angle(want - self.state.heading);
            let turn = err.clamp(-TURN_RATE_RAD_S * dt, TURN_RATE_RAD_S * dt);
            self.state.heading = wrap_angle(self.state.heading + turn);
            self.state.turn_rate = turn / dt;
        } else {
            self.state.turn_rate = 0.0;
        }
        self.state.accel_long = (self.state.speed - v_old) / dt;
        self.state.envelope = (self.state.speed / self.state.target_speed).clamp(0.0, 1.0);
        // Walk ratio at the current speed: f ∝ sqrt(v).
        self.state.step_hz = self.leg_hz * libm::sqrt(self.state.envelope);
        if self.state.envelope > 0.05 {
            let before = libm::floor(self.state.phase);
            self.state.phase += self.state.step_hz * dt;
            if libm::floor(self.state.phase) > before {
                self.steps_s.push(self.t_s);
                self.step_envelopes.push(self.state.envelope);
            }
        }
    }
}

/// The torso's gait acceleration (zero when standing).
pub fn gait_or_zero(s: &TorsoState) -> nalgebra::Vector3<f64> {
    if s.envelope > 0.0 { super::phone::gait_accel_torso(s) } else { nalgebra::Vector3::zeros() }
}
