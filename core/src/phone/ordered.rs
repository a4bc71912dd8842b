//! Time order for sensor streams that arrive in per-sensor batches.
//!
//! A phone delivers each sensor on its own schedule: 64 accelerometer samples, then 64 of the
//! gyroscope covering the same second, a Wi-Fi scan whenever it completes. The localizer needs
//! one time-ordered sequence. [`OrderedLocalizer`] buffers what arrives and releases it in the
//! order of the key (time, stream, arrival): an item is released once every continuous stream
//! seen so far has delivered a later sample, or once it is `hold` older than the newest sample
//! (a stalled or stopped sensor cannot hold the others back), and nothing is released during
//! the first `hold` of sensor time (so that every sensor has been seen once). Given the same
//! samples, the released sequence — and so every estimate — is the same however they were
//! batched, as long as no stream lags the others by more than `hold`; it is also the order
//! [`sort_key`] gives a recorded log, which is what makes a replay through the SDK agree bit for
//! bit with `lodestone locate`. A sample older than what was already released is late: it is
//! passed straight to the localizer (whose own checks refuse stale IMU samples) and counted.
//! Memory is bounded: beyond `MAX_BUFFERED` items the oldest are released.

use super::venue::VenueLocalizer;
use crate::event::{PositionEstimate, SensorEvent, TimeNs};
use crate::geometry::Vec2;
use alloc::collections::BTreeMap;
use alloc::vec::Vec;

/// Streams that arrive continuously (their progress moves the release point): the IMU family
/// and the barometer (`Stream::is_continuous`).
const CONTINUOUS: usize = crate::event::Stream::CONTINUOUS;

/// Rank of a "start here" command among items of the same time: after every event.
const COMMAND_RANK: u8 = u8::MAX;

/// Most items held at once (about 25 s of a 200 Hz phone's three IMU streams).
const MAX_BUFFERED: usize = 16_384;

/// The order every consumer of a log agrees on: time, then stream.
pub fn sort_key(ev: &SensorEvent) -> (TimeNs, u8) {
    (ev.t_ns(), ev.stream().index() as u8)
}

#[derive(Debug, Clone)]
enum Item {
    Event(SensorEvent),
    SetPosition { floor: usize, p: Vec2, sigma_m: f64, known: bool },
}

/// Counters of the ordering stage.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct OrderingStats {
    /// Items that arrived after later ones had been released.
    pub late: u64,
    /// Items released early because the buffer was full.
    pub forced: u64,
}

/// A [`VenueLocalizer`] fed through a time-ordering buffer.
#[derive(Debug)]
pub struct OrderedLocalizer {
    loc: VenueLocalizer,
    buf: BTreeMap<(TimeNs, u8, u64), Item>,
    seq: u64,
    last_t: [Option<TimeNs>; CONTINUOUS],
    first_t: Option<TimeNs>,
    newest: Option<TimeNs>,
    released: Option<TimeNs>,
    hold_ns: TimeNs,
    stats: OrderingStats,
}

impl OrderedLocalizer {
    /// Default hold: 2 s of sensor time.
    pub const DEFAULT_HOLD_NS: TimeNs = 2_000_000_000;

    pub fn new(loc: VenueLocalizer, hold_ns: TimeNs) -> Self {
        OrderedLocalizer {
            loc,
            buf: BTreeMap::new(),
            seq: 0,
            last_t: [None; CONTINUOUS],
            first_t: None,
            newest: None,
            released: None,
            hold_ns: hold_ns.max(0),
            stats: OrderingStats::default(),
        }
    }

    pub fn localizer(&self) -> &VenueLocalizer {
        &self.loc
    }

    pub fn localizer_mut(&mut self) -> &mut VenueLocalizer {
        &mut self.loc
    }

    pub fn ordering_stats(&self) -> OrderingStats {
        self.stats
    }

    /// Items waiting for their turn.
    pub fn buffered(&self) -> usize {
        self.buf.len()
    }

    /// Adds an event; returns the estimates of everything it let through, in time order.
    pub fn push(&mut self, ev: SensorEvent) -> Vec<PositionEstimate> {
        let (t, rank) = sort_key(&ev);
        let s = ev.stream().index();
        if ev.stream().is_continuous() {
            self.last_t[s] = Some(self.last_t[s].map_or(t, |l| l.max(t)));
        }
        self.insert(t, rank, Item::Event(ev))
    }

    /// "The phone is at `p` (± `sigma_m`; in the frame of floor `floor`, an index of the
    /// venue's floors, and on that floor when `known`) at `t_ns`": applied in time order, after
    /// the events of that instant (so, like a sample, it waits for the other streams to catch
    /// up). See [`VenueLocalizer::set_position`].
    pub fn set_position(
        &mut self,
        t_ns: TimeNs,
        floor: usize,
        p: Vec2,
        sigma_m: f64,
        known: bool,
    ) -> Vec<PositionEstimate> {
        self.insert(t_ns, COMMAND_RANK, Item::SetPosition { floor, p, sigma_m, known })
    }

    /// Releases everything held (end of a log, the app pausing).
    pub fn flush(&mut self) -> Vec<PositionEstimate> {
        let mut out = Vec::new();
        while let Some((k, item)) = self.buf.pop_first() {
            self.apply(k.0, item, &mut out);
        }
        out
    }

    fn insert(&mut self, t: TimeNs, rank: u8, item: Item) -> Vec<PositionEstimate> {
        let mut out = Vec::new();
        self.first_t.get_or_insert(t);
        self.newest = Some(self.newest.map_or(t, |n| n.max(t)));
        if self.released.is_some_and(|r| t < r) {
            self.stats.late += 1;
            self.apply(t, item, &mut out);
            return out;
        }
        self.seq += 1;
        self.buf.insert((t, rank, self.seq), item);
        self.release(&mut out);
        out
    }

    fn release(&mut self, out: &mut Vec<PositionEstimate>) {
        let (Some(first), Some(newest)) = (self.first_t, self.newest) else { return };
        while self.buf.len() > MAX_BUFFERED {
            let Some((k, item)) = self.buf.pop_first() else { break };
            self.stats.forced += 1;
            self.apply(k.0, item, out);
        }
        if newest.saturating_sub(first) < self.hold_ns {
            return;
        }
        // Everything up to `stale` is released whatever the streams do; below `common`, every
        // continuous stream has moved past.
        let stale = newest.saturating_sub(self.hold_ns);
        let common = self.last_t.iter().flatten().min().copied();
        while let Some((&(t, _, _), _)) = self.buf.first_key_value() {
            if !(t <= stale || common.is_some_and(|c| t < c)) {
                break;
            }
            let Some((k, item)) = self.buf.pop_first() else { break };
            self.apply(k.0, item, out);
        }
    }

    fn apply(&mut self, t: TimeNs, item: Item, out: &mut Vec<PositionEstimate>) {
        self.released = Some(self.released.map_or(t, |r| r.max(t)));
        match item {
            Item::Event(ev) => {
                if let Some(e) = self.loc.push(&ev) {
                    out.push(e);
                }
            }
            Item::SetPosition { floor, p, sigma_m, known } => {
                self.loc.set_position(t, floor, p, sigma_m, known);
                if let Some(e) = self.loc.estimate() {
                    out.push(e);
                }
            }
        }
    }
}

#[cfg(all(test, feature = "sim"))]
mod tests {
    use super::*;
    use crate::event::{Stream, Vec3Sample};

    /// A localizer over the office plan without signal maps: ordering needs no more.
    fn bare_localizer() -> VenueLocalizer {
        let maps = alloc::sync::Arc::new(crate::phone::PhoneMaps::new(
            crate::sim::office::office_plan(),
            Default::default(),
            None,
            None,
        ));
        let venue = crate::phone::venue::VenueMaps::single(maps, Default::default());
        VenueLocalizer::new(alloc::sync::Arc::new(venue), Default::default())
    }

    #[test]
    fn per_sensor_batches_come_out_in_time_order() {
        // Pushed as 3 batches of 100 per sensor; released in (time, stream) order.
        let ev = |s: Stream, i: i64| {
            let v = Vec3Sample { t_ns: i * 20_000_000, x: 0.0, y: 0.0, z: 9.8, accuracy: 3 };
            match s {
                Stream::Accel => SensorEvent::Accel(v),
                Stream::Gyro => SensorEvent::Gyro(v),
                _ => SensorEvent::Mag(v),
            }
        };
        let loc = bare_localizer();
        let mut o = OrderedLocalizer::new(loc, OrderedLocalizer::DEFAULT_HOLD_NS);
        let mut order: Vec<(TimeNs, u8)> = Vec::new();
        // Watch the release order through the buffer itself: what is left is always a suffix
        // of the key order, so draining it after each push gives the sequence.
        for b in 0..3 {
            for s in [Stream::Accel, Stream::Gyro, Stream::Mag] {
                for i in b * 100..(b + 1) * 100 {
                    let before: Vec<(TimeNs, u8)> = o.buf.keys().map(|k| (k.0, k.1)).collect();
                    o.push(ev(s, i));
                    let after: Vec<(TimeNs, u8)> = o.buf.keys().map(|k| (k.0, k.1)).collect();
                    let mut all = before.clone();
                    all.push((i * 20_000_000, s.index() as u8));
                    all.sort();
                    let gone: Vec<_> = all.iter().filter(|k| !after.contains(k)).copied().collect();
                    order.extend(gone);
                }
            }
        }
        o.flush();
        assert_eq!(o.ordering_stats().late, 0);
        assert!(order.windows(2).all(|w| w[0] <= w[1]), "released out of order");
        assert!(o.buffered() == 0);
    }

    #[test]
    fn a_stalled_stream_holds_nothing_past_the_hold_and_late_samples_are_counted() {
        let loc = bare_localizer();
        let mut o = OrderedLocalizer::new(loc, 1_000_000_000);
        let v = |t: TimeNs| Vec3Sample { t_ns: t, x: 0.0, y: 0.0, z: 9.8, accuracy: 3 };
        // The gyro delivers once and stalls; the accelerometer goes on for 3 s.
        o.push(SensorEvent::Gyro(v(0)));
        for i in 0..=150 {
            o.push(SensorEvent::Accel(v(i * 20_000_000)));
        }
        // Only the last second is held.
        assert!((45..=55).contains(&o.buffered()), "{} held", o.buffered());
        // A gyro sample from before what was released is late: counted, not buffered.
        o.push(SensorEvent::Gyro(v(500_000_000)));
        assert_eq!(o.ordering_stats().late, 1);
        o.flush();
        assert_eq!(o.buffered(), 0);
    }
}
