//! The intralogistics frontend (thesis §2.2, §4.1): a container with a 3-axis accelerometer
//! rides a roller conveyor; the track is a directed graph of segments and the unit's state is
//! its position along it.
//!
//! - [`Track`]: segments (length, curvature, exits with switching probabilities); the thesis's
//!   table 4.1 loop built in; serde.
//! - [`sim`]: a unit driven along the track at 1 kHz, imperfectly mounted and calibrated.
//! - [`filters`]: the particle filters with the 3-D state (y, ẏ, ÿ) and the 2-D state (y, ẏ)
//!   with forward acceleration as control, the UKF and the EKF (eq. 4.9), on the shared
//!   toolbox; disturbance mapping by per-particle history (§4.1.4).
//! - [`offline`]: the batch solution of §4.1.2 (segmentation into constant-acceleration
//!   intervals, non-linear least squares), with dead reckoning for comparison.

pub mod filters;
pub mod offline;
pub mod sim;

use alloc::vec::Vec;
use serde::{Deserialize, Serialize};

/// Where a segment may lead, and how often units go that way.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Exit {
    /// Index of the next segment in [`Track::segments`].
    pub to: usize,
    pub probability: f64,
}

/// One piece of track.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    pub id: u32,
    pub length_m: f64,
    /// 1 / radius (1/m); 0 on straights. Its sign says left (+) or right (−).
    pub curvature: f64,
    /// Junctions and sorters have several exits; an empty list ends the track (a sink).
    pub exits: Vec<Exit>,
}

/// A directed graph of segments; nodes are implicit (a segment's end joins its exits' starts).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Track {
    pub segments: Vec<Segment>,
}

/// A position on the track: segment index and metres from its start.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackPos {
    pub seg: usize,
    pub offset_m: f64,
}

impl Track {
    /// The thesis's table 4.1 loop: straight 3.125 m, curve 3.142 m (c = 1/m), straight
    /// 3.125 m, curve 3.142 m, closed.
    // 3.142 m is the table's length of a quarter-circle pair, not an approximation of π.
    #[allow(clippy::approx_constant)]
    pub fn table_4_1_loop() -> Track {
        let seg = |id: u32, l: f64, c: f64, to: usize| Segment {
            id,
            length_m: l,
            curvature: c,
            exits: alloc::vec![Exit { to, probability: 1.0 }],
        };
        Track {
            segments: alloc::vec![
                seg(1, 3.125, 0.0, 1),
                seg(2, 3.142, 1.0, 2),
                seg(3, 3.125, 0.0, 3),
                seg(4, 3.142, 1.0, 0)
            ],
        }
    }

    /// Checks lengths, curvatures, exit indices and probabilities.
    pub fn validate(&self) -> Result<(), &'static str> {
        if self.segments.is_empty() {
            return Err("a track needs a segment");
        }
        for s in &self.segments {
            if !(s.length_m.is_finite() && s.length_m > 0.0 && s.curvature.is_finite()) {
                return Err("segment lengths must be positive and curvatures finite");
            }
            if s.exits
                .iter()
                .any(|e| e.to >= self.segments.len() || e.probability.is_nan() || e.probability < 0.0)
            {
                return Err("an exit names no segment or has a negative probability");
            }
            let p: f64 = s.exits.iter().map(|e| e.probability).sum();
            if !s.exits.is_empty() && (p - 1.0).abs() > 1e-6 {
                return Err("exit probabilities of a segment must sum to 1");
            }
        }
        Ok(())
    }

    pub fn curvature(&self, p: TrackPos) -> f64 {
        self.segments[p.seg].curvature
    }

    /// The most likely predecessor of a segment (for a unit rolling backwards).
    fn predecessor(&self, seg: usize) -> Option<usize> {
        let mut best: Option<(usize, f64)> = None;
        for (i, s) in self.segments.iter().enumerate() {
            for e in &s.exits {
                if e.to == seg && best.is_none_or(|(_, p)| e.probability > p) {
                    best = Some((i, e.probability));
                }
            }
        }
        best.map(|b| b.0)
    }

    /// Moves `ds` metres along the track (backwards when negative). At a junction `choose`
    /// picks the exit (given the exits, returns an index into them); at a sink or a start
    /// without predecessor the unit stops at the end.
    pub fn advance(&self, mut p: TrackPos, ds: f64, mut choose: impl FnMut(&[Exit]) -> usize) -> TrackPos {
        p.offset_m += ds;
        for _ in 0..64 {
            let len = self.segments[p.seg].length_m;
            if p.offset_m > len {
                let exits = &self.segments[p.seg].exits;
                if exits.is_empty() {
                    p.offset_m = len;
                    break;
                }
                let k = if exits.len() == 1 { 0 } else { choose(exits).min(exits.len() - 1) };
                p.offset_m -= len;
                p.seg = exits[k].to;
            } else if p.offset_m < 0.0 {
                match self.predecessor(p.seg) {
                    Some(q) => {
                        p.seg = q;
                        p.offset_m += self.segments[q].length_m;
                    }
                    None => {
                        p.offset_m = 0.0;
                        break;
                    }
                }
            } else {
                break;
            }
        }
        p
    }

    /// The position `s` metres from `start` along the most probable route.
    pub fn along(&self, start: TrackPos, s: f64) -> TrackPos {
        self.advance(start, s, |exits| {
            exits
                .iter()
                .enumerate()
                .max_by(|a, b| a.1.probability.total_cmp(&b.1.probability))
                .map_or(0, |e| e.0)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_loop_wraps_and_runs_backwards() {
        let t = Track::table_4_1_loop();
        t.validate().unwrap();
        let total: f64 = t.segments.iter().map(|s| s.length_m).sum();
        let p = t.along(TrackPos { seg: 0, offset_m: 0.0 }, total + 4.0);
        assert_eq!(p.seg, 1);
        assert!((p.offset_m - (4.0 - 3.125)).abs() < 1e-9);
        let back = t.advance(TrackPos { seg: 0, offset_m: 0.5 }, -1.0, |_| 0);
        assert_eq!(back.seg, 3);
        assert!((back.offset_m - (t.segments[3].length_m - 0.5)).abs() < 1e-9);
        let mut bad = t.clone();
        bad.segments[0].exits[0].to = 9;
        assert!(bad.validate().is_err());
    }
}
