//! Positions for every sample of a survey walk from its tapped waypoints (thesis §6.2.2): the
//! gait odometry between two consecutive taps, bent by one similarity (scale + rotation) so it
//! starts at the first tap and ends at the second. Where the odometry is unreliable on a leg
//! (too short, wrong length or direction by far) the leg falls back to linear interpolation
//! between the taps in time. One pass also yields the magnetometer readings rotated into the
//! world frame, with the leg's rotation applied so that they refer to the floor's true north.

use crate::event::{SensorEvent, TimeNs, Waypoint};
use crate::gait::{GaitConfig, GaitOdometry};
use crate::geometry::Vec2;
use crate::math::wrap_angle;
use crate::orientation::OrientationConfig;
use alloc::vec::Vec;
use nalgebra::Vector3;

/// How survey positions between taps are made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Positioning {
    /// Odometry anchored at both taps, linear where the odometry is unreliable.
    #[default]
    Odometry,
    /// Linear interpolation between taps in time.
    Linear,
}

/// A leg's odometry is used when it has walked at least this far (m)…
const MIN_ODOMETRY_M: f64 = 0.5;
/// …its length is within this factor of the tapped displacement…
const MAX_SCALE_FACTOR: f64 = 2.0;
/// …and its direction within this angle of it (rad).
const MAX_ROTATION_RAD: f64 = 1.0;

/// One anchored point of the survey track.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackPoint {
    pub t_ns: TimeNs,
    pub p: Vec2,
}

/// A magnetometer reading in the world frame (µT; x east, y north, z up), at the time of the
/// reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldMag {
    pub t_ns: TimeNs,
    pub field_ut: [f64; 3],
}

/// The positioned survey.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SurveyTrack {
    /// Time-ordered anchored points, from the first to the last tap.
    pub points: Vec<TrackPoint>,
    /// World-frame magnetometer readings between the first and last tap, rotated by the
    /// leg's heading correction.
    pub mag: Vec<WorldMag>,
    pub legs_odometry: usize,
    pub legs_linear: usize,
    /// The walk's own heading offset (rad: the circular median of the rotations of its legs'
    /// odometry onto their taps, over the legs whose lengths agree), against which its legs'
    /// directions were checked; `None` when it has fewer than three such legs, and the
    /// caller's fallback served.
    pub heading_reference_rad: Option<f64>,
}

impl SurveyTrack {
    /// Position at `t` (linear between track points); `None` outside the tapped interval.
    pub fn position_at(&self, t: TimeNs) -> Option<Vec2> {
        let first = self.points.first()?;
        let last = self.points.last()?;
        if t < first.t_ns || t > last.t_ns {
            return None;
        }
        let i = self.points.partition_point(|p| p.t_ns <= t);
        if i == 0 {
            return Some(first.p);
        }
        if i >= self.points.len() {
            return Some(last.p);
        }
        let (a, b) = (self.points[i - 1], self.points[i]);
        let span = b.t_ns.saturating_sub(a.t_ns) as f64;
        let f = if span > 0.0 { t.saturating_sub(a.t_ns) as f64 / span } else { 0.0 };
        Some(a.p + (b.p - a.p) * f)
    }
}

#[derive(Debug, Clone, Copy)]
struct OdoPoint {
    t_ns: TimeNs,
    p: Vec2,
}

/// One leg of a survey walk, its odometry against its two taps.
struct Leg {
    /// The first tap, and the odometry's point at its time.
    pa: Vec2,
    oa: Vec2,
    /// Tapped over odometry length, and the rotation of the odometry's direction onto the
    /// taps' (rad).
    scale: f64,
    rot: f64,
    lengths_agree: bool,
}

/// The walk's heading offset, against which each leg's direction is checked: the median
/// rotation of the legs whose lengths agree, where there are at least three (so that one
/// failed leg cannot decide it). The offset is the plan's turn against the compass's north
/// plus the phone's own error: 0 only on a north-up plan, which other buildings' plans need
/// not be (a fixed test against 0 made most legs of a plan turned by 1.2 rad linear:
/// `field::tests::survey_positions_turn_with_a_turned_plan`).
fn heading_reference(legs: &[Leg]) -> Option<f64> {
    let rots: Vec<f64> = legs.iter().filter(|l| l.lengths_agree).map(|l| l.rot).collect();
    (rots.len() >= 3).then(|| circular_median(&rots))
}

/// A circular median: the angles unwrapped about their mean direction, then the middle one.
fn circular_median(angles: &[f64]) -> f64 {
    let (sn, cs) = angles.iter().fold((0.0, 0.0), |(s, c), r| (s + libm::sin(*r), c + libm::cos(*r)));
    let centre = libm::atan2(sn, cs);
    let mut around: Vec<f64> = angles.iter().map(|r| wrap_angle(r - centre)).collect();
    around.sort_by(f64::total_cmp);
    wrap_angle(centre + around[around.len() / 2])
}

/// Positions every survey of a floor (in order; `position` positions one walk with a
/// fallback offset, e.g. [`position_survey_with`] in parallel): first each walk on its own,
/// then again the walks too short for their own heading offset, checked against the floor's
/// (the circular median of the other walks' offsets) instead of 0. `position` is called with
/// the indices of the walks to position and returns their tracks in that order.
pub fn position_surveys(
    count: usize,
    mut position: impl FnMut(&[usize], f64) -> Vec<Option<SurveyTrack>>,
) -> Vec<Option<SurveyTrack>> {
    let all: Vec<usize> = (0..count).collect();
    let mut tracks = position(&all, 0.0);
    let offsets: Vec<f64> = tracks.iter().flatten().filter_map(|t| t.heading_reference_rad).collect();
    if offsets.is_empty() {
        return tracks;
    }
    let floor = circular_median(&offsets);
    let short: Vec<usize> = (0..tracks.len())
        .filter(|&i| tracks[i].as_ref().is_some_and(|t| t.heading_reference_rad.is_none()))
        .collect();
    if !short.is_empty() && floor != 0.0 {
        for (i, t) in short.iter().zip(position(&short, floor)) {
            tracks[*i] = t;
        }
    }
    tracks
}

fn odometry_at(path: &[OdoPoint], t: TimeNs) -> Vec2 {
    let i = path.partition_point(|p| p.t_ns <= t);
    if i == 0 {
        return path.first().map_or(Vec2::default(), |p| p.p);
    }
    if i >= path.len() {
        return path[path.len() - 1].p;
    }
    let (a, b) = (path[i - 1], path[i]);
    let span = b.t_ns.saturating_sub(a.t_ns) as f64;
    let f = if span > 0.0 { t.saturating_sub(a.t_ns) as f64 / span } else { 0.0 };
    a.p + (b.p - a.p) * f
}

/// Positions a survey log. `None` when it has fewer than two waypoints. A walk with fewer
/// than three legs whose lengths agree checks its legs' directions against 0 (a north-up
/// plan); [`position_surveys`] gives such walks the floor's offset instead.
pub fn position_survey(events: &[SensorEvent], mode: Positioning) -> Option<SurveyTrack> {
    position_survey_with(events, mode, 0.0)
}

/// [`position_survey`] with the heading offset (rad) against which a walk too short for its
/// own is checked.
pub fn position_survey_with(
    events: &[SensorEvent],
    mode: Positioning,
    fallback_rad: f64,
) -> Option<SurveyTrack> {
    let mut wps: Vec<Waypoint> = events
        .iter()
        .filter_map(|e| if let SensorEvent::Waypoint(w) = e { Some(*w) } else { None })
        .collect();
    wps.sort_by_key(|w| w.t_ns);
    wps.dedup_by_key(|w| w.t_ns);
    if wps.len() < 2 {
        return None;
    }
    // One odometry pass: the dead-reckoned path and the world-frame magnetometer.
    let mut odo = GaitOdometry::new(GaitConfig::default(), OrientationConfig::default());
    let t0 = events.iter().map(|e| e.t_ns()).min().unwrap_or(0).min(wps[0].t_ns);
    let mut path = alloc::vec![OdoPoint { t_ns: t0, p: Vec2::default() }];
    let mut pos = Vec2::default();
    let mut mag_raw: Vec<WorldMag> = Vec::new();
    for ev in events {
        if let Some(step) = odo.push(ev)
            && step.t_ns >= path[path.len() - 1].t_ns
        {
            pos = pos
                + Vec2::new(
                    step.length_m * libm::cos(step.heading_world_rad),
                    step.length_m * libm::sin(step.heading_world_rad),
                );
            path.push(OdoPoint { t_ns: step.t_ns, p: pos });
        }
        if let SensorEvent::Mag(m) = ev
            && odo.orientation().is_initialised()
            && ev.validate().is_ok()
        {
            let w = odo.orientation().attitude() * Vector3::new(m.x as f64, m.y as f64, m.z as f64);
            mag_raw.push(WorldMag { t_ns: m.t_ns, field_ut: [w.x, w.y, w.z] });
        }
    }
    // Each leg's odometry against its taps: length, and the rotation that turns the
    // odometry's direction onto the taps'.
    let legs: Vec<Leg> = wps
        .windows(2)
        .map(|leg| {
            let (pa, pb) = (Vec2::new(leg[0].x_m, leg[0].y_m), Vec2::new(leg[1].x_m, leg[1].y_m));
            let truth = pb - pa;
            let oa = odometry_at(&path, leg[0].t_ns);
            let od = odometry_at(&path, leg[1].t_ns) - oa;
            let (lt, lo) = (truth.norm(), od.norm());
            let lengths_agree = lo >= MIN_ODOMETRY_M
                && lt >= 1.0
                && lo / lt <= MAX_SCALE_FACTOR
                && lt / lo <= MAX_SCALE_FACTOR;
            let rot = wrap_angle(libm::atan2(truth.y, truth.x) - libm::atan2(od.y, od.x));
            Leg { pa, oa, scale: if lo > 0.0 { lt / lo } else { 0.0 }, rot, lengths_agree }
        })
        .collect();
    let own = heading_reference(&legs);
    let reference = own.unwrap_or(fallback_rad);
    let mut track = SurveyTrack { heading_reference_rad: own, ..SurveyTrack::default() };
    let mut rotations: Vec<Option<f64>> = Vec::new();
    for (leg, w) in legs.iter().zip(wps.windows(2)) {
        let (a, b) = (w[0], w[1]);
        let usable = mode == Positioning::Odometry
            && leg.lengths_agree
            && wrap_angle(leg.rot - reference).abs() <= MAX_ROTATION_RAD;
        track.points.push(TrackPoint { t_ns: a.t_ns, p: leg.pa });
        if usable {
            track.legs_odometry += 1;
            let (s, rot) = (leg.scale, leg.rot);
            let (sn, cs) = (libm::sin(rot), libm::cos(rot));
            let first = path.partition_point(|p| p.t_ns <= a.t_ns);
            for q in path[first..].iter().take_while(|q| q.t_ns < b.t_ns) {
                let d = q.p - leg.oa;
                let p = leg.pa + Vec2::new(s * (cs * d.x - sn * d.y), s * (sn * d.x + cs * d.y));
                track.points.push(TrackPoint { t_ns: q.t_ns, p });
            }
            rotations.push(Some(rot));
        } else {
            track.legs_linear += 1;
            rotations.push(None);
        }
    }
    let last = wps[wps.len() - 1];
    track.points.push(TrackPoint { t_ns: last.t_ns, p: Vec2::new(last.x_m, last.y_m) });
    // Heading correction of the world frame per leg: the leg's own rotation, else the circular
    // median of the walk's reliable legs (the filter's heading offset on this walk), else the
    // offset its legs were checked against (not 0: the plan need not be north-up).
    let reliable: Vec<f64> = rotations.iter().flatten().copied().collect();
    let fallback = if reliable.is_empty() { reference } else { circular_median(&reliable) };
    for m in mag_raw {
        if m.t_ns < wps[0].t_ns || m.t_ns > last.t_ns {
            continue;
        }
        let leg = wps.partition_point(|w| w.t_ns <= m.t_ns).saturating_sub(1).min(rotations.len() - 1);
        let r = rotations[leg].unwrap_or(fallback);
        let (sn, cs) = (libm::sin(r), libm::cos(r));
        let [x, y, z] = m.field_ut;
        track.mag.push(WorldMag { t_ns: m.t_ns, field_ut: [cs * x - sn * y, sn * x + cs * y, z] });
    }
    Some(track)
}
