//! The sensor clock as the localizer sees it: per-stream time order, and clock resets.
//!
//! A phone's sensor streams each keep their own time order; a sample older than its stream's
//! previous one is refused. A continuous stream (IMU, barometer) going back by more than
//! [`CLOCK_RESET_NS`] is a reboot or clock reset, not jitter: the new clock is made to continue
//! 1 ms after the newest sample seen, so the filter keeps its particles, heading and stride,
//! and estimates are reported back on the clock they belong to. A Wi-Fi scan or beacon going
//! back is refused whatever its age. The live SDK and the replay of a recorded log both pass
//! every event through a [`SensorClock`] before time-ordering it.

use crate::event::{PositionEstimate, SensorEvent, Stream, TimeNs};
use alloc::vec::Vec;

/// A continuous stream's clock going back by more than this (ns) is a clock reset.
pub const CLOCK_RESET_NS: TimeNs = 5_000_000_000;

/// Clock epochs remembered for reporting (estimates older than these are long delivered).
const MAX_EPOCHS: usize = 4;

const STREAMS: usize = Stream::ALL.len();

/// Why an event was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ClockError {
    /// The event's time (ns, on the caller's clock) is before its stream's previous one.
    #[error("timestamp {t_ns} ns is before the stream's previous one ({previous_ns} ns)")]
    OutOfOrder { t_ns: TimeNs, previous_ns: TimeNs },
}

/// Per-stream time order and clock resets (see the module docs).
#[derive(Debug, Clone, Default)]
pub struct SensorClock {
    last_t: [Option<TimeNs>; STREAMS],
    /// Added to the caller's timestamps: grows at each clock reset.
    offset: TimeNs,
    /// (first filter time, offset) of the recent clock epochs.
    epochs: Vec<(TimeNs, TimeNs)>,
    resets: u64,
}

impl SensorClock {
    /// Puts `ev` on the filter's clock: refused when it goes back in its stream (a continuous
    /// stream going back far is a clock reset, absorbed and counted).
    pub fn admit(&mut self, ev: &mut SensorEvent) -> Result<(), ClockError> {
        let stream = ev.stream();
        let s = stream.index();
        ev.shift_time(self.offset);
        let t = ev.t_ns();
        if let Some(l) = self.last_t[s]
            && t < l
        {
            if l.saturating_sub(t) <= CLOCK_RESET_NS || !stream.is_continuous() {
                let (t_ns, previous_ns) = (t.saturating_sub(self.offset), l.saturating_sub(self.offset));
                ev.shift_time(self.offset.saturating_neg());
                return Err(ClockError::OutOfOrder { t_ns, previous_ns });
            }
            // A reboot or clock reset: the new clock continues 1 ms after the newest sample.
            let newest = self.last_t.iter().flatten().max().copied().unwrap_or(l);
            let dt = newest.saturating_add(1_000_000).saturating_sub(t);
            ev.shift_time(dt);
            self.offset = self.offset.saturating_add(dt);
            if self.epochs.len() == MAX_EPOCHS {
                self.epochs.remove(0);
            }
            self.epochs.push((ev.t_ns(), self.offset));
            self.resets += 1;
        }
        self.last_t[s] = Some(ev.t_ns());
        Ok(())
    }

    /// A time on the caller's clock (now) as the filter's.
    pub fn to_filter(&self, t_ns: TimeNs) -> TimeNs {
        t_ns.saturating_add(self.offset)
    }

    /// An estimate back on the caller's clock: that of the epoch it falls in.
    pub fn to_caller(&self, e: PositionEstimate) -> PositionEstimate {
        let offset = self.epochs.iter().rev().find(|(start, _)| e.t_ns >= *start).map_or(0, |(_, o)| *o);
        PositionEstimate { t_ns: e.t_ns.saturating_sub(offset), ..e }
    }

    /// Clock resets absorbed so far.
    pub fn resets(&self) -> u64 {
        self.resets
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::event::{PressureSample, Vec3Sample};

    fn accel(t: TimeNs) -> SensorEvent {
        SensorEvent::Accel(Vec3Sample { t_ns: t, x: 0.0, y: 0.0, z: 9.8, accuracy: 3 })
    }

    #[test]
    fn a_reset_continues_the_clock_and_estimates_return_to_theirs() {
        let s = 1_000_000_000;
        let mut c = SensorClock::default();
        for t in [100 * s, 101 * s] {
            let mut e = accel(t);
            c.admit(&mut e).unwrap();
            assert_eq!(e.t_ns(), t);
        }
        // A small step back is refused, on the caller's clock, and changes nothing.
        let mut back = accel(100 * s);
        assert_eq!(c.admit(&mut back), Err(ClockError::OutOfOrder { t_ns: 100 * s, previous_ns: 101 * s }));
        assert_eq!(back.t_ns(), 100 * s);
        // A reboot: the clock starts again near 0 and continues 1 ms after the newest sample.
        let mut e = accel(2 * s);
        c.admit(&mut e).unwrap();
        assert_eq!((e.t_ns(), c.resets()), (101 * s + 1_000_000, 1));
        let mut later = SensorEvent::Pressure(PressureSample { t_ns: 3 * s, hpa: 1000.0 });
        c.admit(&mut later).unwrap();
        assert_eq!(later.t_ns(), 102 * s + 1_000_000);
        assert_eq!(c.to_filter(3 * s), 102 * s + 1_000_000);
        let est = |t| PositionEstimate {
            floor_probability: None,
            t_ns: t,
            x_m: 0.0,
            y_m: 0.0,
            floor: None,
            heading_world_rad: None,
            accuracy_m: 1.0,
            confidence: 1.0,
            fixed: true,
        };
        assert_eq!(c.to_caller(est(102 * s + 1_000_000)).t_ns, 3 * s);
        assert_eq!(c.to_caller(est(100 * s)).t_ns, 100 * s, "an estimate from before the reset");
    }
}
