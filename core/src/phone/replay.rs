//! A recorded walk replayed through the localizer as the SDK feeds live samples: every event
//! through the [`SensorClock`] (per-stream time order, clock resets), then in the order the
//! SDK's time-ordering stage releases them ([`super::ordered::sort_key`]: time, then stream),
//! so that a replay and a phone fed the same samples give the same estimates bit for bit.

use super::clock::SensorClock;
use super::venue::{VenueLocalizer, VenueMaps};
use super::{PhoneConfig, PhoneLocalizer, PhoneMaps, PhoneStats};
use crate::event::{PositionEstimate, SensorEvent, TimeNs, Waypoint};
use crate::gait::track::StepModel;
use crate::geometry::Vec2;
use alloc::borrow::Cow;
use alloc::sync::Arc;
use alloc::vec::Vec;

/// Particle positions kept per snapshot, about.
pub const SNAPSHOT_POINTS: usize = 300;

/// What a replay produced.
#[derive(Debug, Clone, Default)]
pub struct Replay {
    /// Every estimate from the start on, in time order.
    pub estimates: Vec<PositionEstimate>,
    pub stats: PhoneStats,
    /// Events the clock refused (older than their stream's previous one) and clock resets
    /// it absorbed.
    pub refused: u64,
    pub clock_resets: u64,
    /// Per requested snapshot time: every k-th particle's position as the cloud stood then,
    /// k chosen so that about [`SNAPSHOT_POINTS`] remain.
    pub clouds: Vec<Vec<Vec2>>,
}

/// The indices of `events` in release order: time, then stream; events of equal key keep
/// their log order. A log in time order (as the importers and the simulator write them) only
/// has its runs of equal times put in stream order.
pub fn release_order(events: &[SensorEvent]) -> Vec<usize> {
    let mut ordered: Vec<usize> = (0..events.len()).collect();
    if events.is_sorted_by_key(SensorEvent::t_ns) {
        for run in ordered.chunk_by_mut(|&a, &b| events[a].t_ns() == events[b].t_ns()) {
            run.sort_by_key(|&i| super::ordered::sort_key(&events[i]));
        }
    } else {
        ordered.sort_by_key(|&i| super::ordered::sort_key(&events[i]));
    }
    ordered
}

/// `events` on the filter's clock and the clock that put them there: borrowed as they are when
/// no stream goes back in time (the clock would change nothing), else each admitted by a
/// [`SensorClock`] and the refused ones counted.
pub fn on_filter_clock(events: &[SensorEvent]) -> (Cow<'_, [SensorEvent]>, SensorClock, u64) {
    let mut last: [Option<TimeNs>; crate::event::Stream::ALL.len()] = Default::default();
    let monotone = events.iter().all(|e| {
        let slot = &mut last[e.stream().index()];
        let ok = slot.is_none_or(|l| e.t_ns() >= l);
        *slot = Some(e.t_ns());
        ok
    });
    let mut clock = SensorClock::default();
    if monotone {
        return (Cow::Borrowed(events), clock, 0);
    }
    let mut refused = 0;
    let mut admitted = Vec::with_capacity(events.len());
    for e in events {
        let mut e = e.clone();
        match clock.admit(&mut e) {
            Ok(()) => admitted.push(e),
            Err(_) => refused += 1,
        }
    }
    (Cow::Owned(admitted), clock, refused)
}

/// What a replay drives: a floor's localizer or a venue's.
trait Localize {
    fn push(&mut self, ev: &SensorEvent) -> Option<PositionEstimate>;
    /// Starts at the waypoint's position.
    fn start(&mut self, s: &Waypoint, sigma_m: f64);
    fn estimate(&self) -> Option<PositionEstimate>;
    fn particles(&self) -> &[super::Particle];
    fn stats(&self) -> PhoneStats;
}

impl Localize for PhoneLocalizer {
    fn push(&mut self, ev: &SensorEvent) -> Option<PositionEstimate> {
        PhoneLocalizer::push(self, ev)
    }
    fn start(&mut self, s: &Waypoint, sigma_m: f64) {
        self.set_position(s.t_ns, Vec2::new(s.x_m, s.y_m), sigma_m);
    }
    fn estimate(&self) -> Option<PositionEstimate> {
        PhoneLocalizer::estimate(self)
    }
    fn particles(&self) -> &[super::Particle] {
        PhoneLocalizer::particles(self)
    }
    fn stats(&self) -> PhoneStats {
        PhoneLocalizer::stats(self)
    }
}

/// A venue localizer with the floor its start waypoint is given on, and whether the floor
/// is known.
struct OnVenue {
    loc: VenueLocalizer,
    floor: usize,
    floor_known: bool,
}

impl Localize for OnVenue {
    fn push(&mut self, ev: &SensorEvent) -> Option<PositionEstimate> {
        self.loc.push(ev)
    }
    fn start(&mut self, s: &Waypoint, sigma_m: f64) {
        self.loc.set_position(s.t_ns, self.floor, Vec2::new(s.x_m, s.y_m), sigma_m, self.floor_known);
    }
    fn estimate(&self) -> Option<PositionEstimate> {
        self.loc.estimate()
    }
    fn particles(&self) -> &[super::Particle] {
        self.loc.particles()
    }
    fn stats(&self) -> PhoneStats {
        self.loc.stats()
    }
}

/// Replays `events` through a new localizer: started at `start` (tracking: at its position,
/// after the events up to its time) or, without one, globally (`cfg.global` is set). Keeps
/// the cloud at each of `snapshot_ns` (ascending).
pub fn replay(
    events: &[SensorEvent],
    start: Option<&Waypoint>,
    maps: &Arc<PhoneMaps>,
    model: &StepModel,
    cfg: PhoneConfig,
    snapshot_ns: &[TimeNs],
) -> Replay {
    let cfg = PhoneConfig { global: start.is_none(), ..cfg };
    let mut loc = PhoneLocalizer::new(Arc::clone(maps), cfg, model);
    run(&mut loc, events, start, cfg.start_sigma_m, snapshot_ns)
}

/// [`replay`] through a venue's localizer: the start waypoint (its position in the frame of
/// floor `floor`, an index of the venue's floors) on that floor when `floor_known`, else on
/// any floor where it lies inside the plan. Without a start, a global start on every floor.
pub fn replay_venue(
    events: &[SensorEvent],
    start: Option<&Waypoint>,
    floor: usize,
    floor_known: bool,
    venue: &Arc<VenueMaps>,
    cfg: PhoneConfig,
    snapshot_ns: &[TimeNs],
) -> Replay {
    let cfg = PhoneConfig { global: start.is_none(), ..cfg };
    let mut loc = OnVenue { loc: VenueLocalizer::new(Arc::clone(venue), cfg), floor, floor_known };
    if start.is_none() && floor_known {
        // A global start on a known floor: only that floor is in question.
        loc.loc.restrict_to(floor);
    }
    run(&mut loc, events, start, cfg.start_sigma_m, snapshot_ns)
}

fn run<L: Localize>(
    loc: &mut L,
    events: &[SensorEvent],
    start: Option<&Waypoint>,
    sigma_m: f64,
    snapshot_ns: &[TimeNs],
) -> Replay {
    let (events, clock, refused) = on_filter_clock(events);
    let events: &[SensorEvent] = &events;
    let mut clouds = Vec::new();
    let mut next_snap = 0;
    let mut out = Vec::new();
    let mut started = start.is_none();
    for ev in release_order(events).into_iter().map(|i| &events[i]) {
        while next_snap < snapshot_ns.len() && ev.t_ns() > snapshot_ns[next_snap] {
            let ps = loc.particles();
            let stride = (ps.len() / SNAPSHOT_POINTS).max(1);
            clouds.push(ps.iter().step_by(stride).map(|q| q.p).collect());
            next_snap += 1;
        }
        if !started
            && let Some(s) = start
            && ev.t_ns() > s.t_ns
        {
            loc.start(s, sigma_m);
            started = true;
            out.extend(loc.estimate());
        }
        if let Some(e) = loc.push(ev)
            && started
        {
            out.push(e);
        }
    }
    if !started && let Some(s) = start {
        loc.start(s, sigma_m);
        out.extend(loc.estimate());
    }
    if clock.resets() > 0 {
        out.iter_mut().for_each(|e| *e = clock.to_caller(*e));
    }
    Replay { estimates: out, stats: loc.stats(), refused, clock_resets: clock.resets(), clouds }
}
