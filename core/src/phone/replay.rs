//! A recorded walk replayed through the localizer as the SDK feeds live samples: every event
//! through the [`SensorClock`] (per-stream time order, clock resets), then in the order the
//! SDK's time-ordering stage releases them ([`super::ordered::sort_key`]: time, then stream),
//! so that a replay and a phone fed the same samples give the same estimates bit for bit.

use super::clock::SensorClock;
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
    let (events, clock, refused) = on_filter_clock(events);
    let events: &[SensorEvent] = &events;
    let mut clouds = Vec::new();
    let mut next_snap = 0;
    let cfg = PhoneConfig { global: start.is_none(), ..cfg };
    let mut loc = PhoneLocalizer::new(Arc::clone(maps), cfg, model);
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
            loc.set_position(s.t_ns, Vec2::new(s.x_m, s.y_m), cfg.start_sigma_m);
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
        loc.set_position(s.t_ns, Vec2::new(s.x_m, s.y_m), cfg.start_sigma_m);
        out.extend(loc.estimate());
    }
    if clock.resets() > 0 {
        out.iter_mut().for_each(|e| *e = clock.to_caller(*e));
    }
    Replay { estimates: out, stats: loc.stats(), refused, clock_resets: clock.resets(), clouds }
}
