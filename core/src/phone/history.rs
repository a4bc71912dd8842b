//! The particles' recent positions: where each particle was when a Wi-Fi reading was heard
//! (a scan's entries are seconds old). Entries follow the cloud's lineage through resampling
//! (a particle's past is its ancestor's) and forget the past of injected particles.

use super::Particle;
use super::wifi::Cells;
use crate::event::TimeNs;
use crate::geometry::Vec2;
use alloc::collections::VecDeque;
use alloc::vec::Vec;

/// How long the history reaches back (ns; Wi-Fi cache ages beyond are placed at the oldest
/// entry).
const HISTORY_NS: TimeNs = 20_000_000_000;

/// The particles' positions at one time, and their lattice cells once a reading needed them.
#[derive(Debug)]
struct Entry {
    t: TimeNs,
    pos: Vec<Vec2>,
    cells: Option<Cells>,
}

/// Recent particle positions, oldest first.
#[derive(Debug, Default)]
pub(crate) struct History {
    entries: VecDeque<Entry>,
    /// A buffer for reordering entries.
    spare: Vec<Vec2>,
}

impl History {
    pub(crate) fn clear(&mut self) {
        self.entries.clear();
    }

    /// Records the cloud's positions at `t`. Entries no later reading can use are dropped
    /// first: those before the one that covers the last scan (`prev_scan_t`: a later scan's
    /// readings are fresh only after it; they need not follow the lineage either) and those
    /// beyond the history's reach. The last one dropped lends its buffer.
    pub(crate) fn record(&mut self, t: TimeNs, particles: &[Particle], prev_scan_t: Option<TimeNs>) {
        let stale = prev_scan_t.map_or(0, |ps| self.entries.partition_point(|h| h.t <= ps).saturating_sub(1));
        let aged = self.entries.iter().take_while(|h| t.saturating_sub(h.t) > HISTORY_NS).count();
        let mut pos = Vec::new();
        for _ in 0..stale.max(aged) {
            if let Some(h) = self.entries.pop_front() {
                pos = h.pos;
            }
        }
        pos.clear();
        pos.extend(particles.iter().map(|q| q.p));
        self.entries.push_back(Entry { t, pos, cells: None });
    }

    /// Adds the particles' points at an inner step of a motion update (never before the last
    /// entry's time).
    pub(crate) fn push_inner(&mut self, t: TimeNs, pos: Vec<Vec2>) {
        let t = self.entries.back().map_or(t, |h| h.t.max(t));
        self.entries.push_back(Entry { t, pos, cells: None });
    }

    /// Reorders each entry's positions after a resampling (particle j drew from
    /// `ancestors[j]`); an entry's cells are dropped (found again if a reading needs them).
    pub(crate) fn follow_lineage(&mut self, ancestors: &[u32]) {
        for e in self.entries.iter_mut() {
            if e.pos.len() != ancestors.len() {
                continue;
            }
            self.spare.clear();
            self.spare.extend(ancestors.iter().map(|&a| e.pos[a as usize]));
            core::mem::swap(&mut e.pos, &mut self.spare);
            e.cells = None;
        }
    }

    /// An injected particle has no past: each entry's position of the `replaced` ones becomes
    /// their present one (`now`), so a later reading from before now scores them where they
    /// are; the entries' cells are dropped.
    pub(crate) fn forget_past(&mut self, replaced: &[u32], now: &[Particle]) {
        for e in self.entries.iter_mut() {
            for &i in replaced {
                if let (Some(slot), Some(q)) = (e.pos.get_mut(i as usize), now.get(i as usize)) {
                    *slot = q.p;
                }
            }
            e.cells = None;
        }
    }

    /// The entry a reading heard at `t` is scored at: the last one at or before `t + lead_ns`
    /// (the latest when all are before; the first when all are after), `None` when the
    /// history is empty or that entry holds another number of particles than `n` (it is from
    /// before a re-initialisation).
    pub(crate) fn entry_for(&self, t: TimeNs, lead_ns: i64, n: usize) -> Option<usize> {
        let t = t.saturating_add(lead_ns);
        let i = self.entries.partition_point(|h| h.t <= t).saturating_sub(1);
        self.entries.get(i).filter(|h| h.pos.len() == n).map(|_| i)
    }

    /// Finds entry `i`'s lattice cells (of `cell_m`) unless it has them.
    pub(crate) fn cells_at(&mut self, i: usize, cell_m: f64) {
        if let Some(e) = self.entries.get_mut(i)
            && e.cells.is_none()
        {
            e.cells = Some(Cells::of(&e.pos, cell_m));
        }
    }

    /// Entry `i`'s lattice cells, if found.
    pub(crate) fn cells(&self, i: usize) -> Option<&Cells> {
        self.entries.get(i).and_then(|e| e.cells.as_ref())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::particle::{ParticleConfig, ParticleFilter};
    use crate::phone::config::{MAX_WIFI_LEAD_S, PhoneConfig, seconds_ns};

    /// After a resampling, a history entry's position j is the past position of particle j's
    /// ancestor, so a Wi-Fi reading from before the resampling scores each particle where its
    /// own lineage was (it scored an unrelated particle's position before this was kept).
    #[test]
    fn history_follows_the_lineage_through_resampling() {
        let n = 64;
        let start: Vec<Particle> =
            (0..n).map(|i| Particle { p: Vec2::new(i as f64, 0.0), heading_bias: 0.0, scale: 1.0 }).collect();
        let mut pf = ParticleFilter::new(start, ParticleConfig::default(), 7);
        let mut history = History::default();
        history.record(0, pf.particles(), None);
        // Every particle moves north; x tells its lineage apart.
        pf.predict(|q, _| {
            q.p.y += 1.0;
            0.0
        });
        pf.update(|q| -0.02 * (q.p.x - 40.0) * (q.p.x - 40.0));
        pf.normalise().unwrap();
        assert!(pf.resample_if_needed(true));
        history.follow_lineage(pf.ancestors());
        let then = &history.entries[0].pos;
        let mut moved = 0;
        for (j, q) in pf.particles().iter().enumerate() {
            assert_eq!(then[j], Vec2::new(q.p.x, 0.0), "particle {j}");
            moved += usize::from(q.p.x != j as f64);
        }
        assert!(moved > n / 2, "the test needs a resampling that reorders the cloud");
        // An entry of another size (from before a re-initialisation) is left alone.
        history.entries.push_back(Entry { t: 1, pos: alloc::vec![Vec2::new(9.0, 9.0); 3], cells: None });
        history.follow_lineage(pf.ancestors());
        assert_eq!(history.entries[1].pos, alloc::vec![Vec2::new(9.0, 9.0); 3]);
    }

    /// A reading is scored at the history entry `wifi_lead_s` after its `last_seen`: the last
    /// entry at or before that time, the latest when the lead reaches past it, none from before a
    /// re-initialisation; a lead that is negative or NaN counts as 0 and a huge one as the cap.
    #[test]
    fn a_reading_is_scored_a_lead_after_it_was_heard() {
        let s = 1_000_000_000i64;
        let entry =
            |t: i64, n: usize| Entry { t, pos: alloc::vec![Vec2::new(t as f64, 0.0); n], cells: None };
        // Steps every half second from 10 s; the first entry is from before a re-initialisation.
        let mut history = History::default();
        history.entries.push_back(entry(9 * s, 3));
        for k in 0..8 {
            history.entries.push_back(entry(10 * s + k * s / 2, 4));
        }
        let at = |t: i64, lead_s: f64| {
            history.entry_for(t, seconds_ns(lead_s, MAX_WIFI_LEAD_S), 4).map(|i| history.entries[i].t)
        };
        let heard = 10 * s + 6 * s / 10; // 10.6 s
        assert_eq!(at(heard, 0.0), Some(10 * s + s / 2));
        assert_eq!(at(heard, 1.0), Some(11 * s + s / 2));
        assert_eq!(at(heard, PhoneConfig::default().wifi_lead_s), Some(11 * s + s / 2));
        assert_eq!(at(heard, 0.4), Some(11 * s), "an entry exactly at the time is taken");
        // Past the latest entry (13.5 s): the latest.
        assert_eq!(at(heard, 4.0), Some(13 * s + s / 2));
        assert_eq!(at(13 * s, 1.0), Some(13 * s + s / 2));
        // Leads out of range.
        assert_eq!(at(heard, -3.0), at(heard, 0.0));
        assert_eq!(at(heard, f64::NAN), at(heard, 0.0));
        assert_eq!(seconds_ns(f64::INFINITY, MAX_WIFI_LEAD_S), seconds_ns(MAX_WIFI_LEAD_S, MAX_WIFI_LEAD_S));
        assert_eq!(at(i64::MAX, 1.0), Some(13 * s + s / 2), "no overflow");
        // Before the re-initialisation's first entry: the entry there holds another cloud.
        assert_eq!(at(9 * s, 0.0), None);
        assert_eq!(at(9 * s, 1.0), Some(10 * s));
        assert_eq!(History::default().entry_for(heard, 0, 4), None);
    }
}
