//! The maps the localizer reads, loaded once and shared: the floor plan with its clearance
//! grid, the Wi-Fi and magnetic maps, the walkable grid (the path prior) and the walls'
//! directions.

use super::magnetic::MagnitudeLevels;
use super::motion::wall_directions;
use crate::event::SensorEvent;
use crate::field::magnetic::MagneticMap;
use crate::field::wifi::WifiMap;
use crate::geometry::{Clearance, FloorPlan, Vec2};
use alloc::vec::Vec;

/// The maps the localizer uses (shared, read-only).
#[derive(Debug, Clone)]
pub struct PhoneMaps {
    pub plan: FloorPlan,
    pub wifi: WifiMap,
    pub magnetic: Option<MagneticMap>,
    /// Where people walk (a soft motion prior), if known: the cells near the surveys' paths
    /// (the bundle's grid) and the plan's open space, inside the outline and outside every
    /// area ([`crate::field::walkable::WalkableGrid::add_open_space`], added when the maps
    /// load).
    pub walkable: Option<crate::field::walkable::WalkableGrid>,
    pub(crate) clearance: Clearance,
    /// The magnetic map's magnitude as the motion pass reads it (from `magnetic`).
    pub(crate) magnitude: Option<MagnitudeLevels>,
    /// Length-weighted share of the walls per direction, modulo 180°, in
    /// [`super::motion::WALL_DIRECTION_BINS`] bins from 0.
    pub wall_directions: Vec<f64>,
    /// The equicorrelation of one scan's RSSI residuals measured on the surveys
    /// ([`crate::field::wifi::scan_correlation`]), if known: the localizer's scan weight.
    pub scan_correlation: Option<f64>,
}

impl PhoneMaps {
    pub fn new(
        plan: FloorPlan,
        wifi: WifiMap,
        magnetic: Option<MagneticMap>,
        walkable: Option<crate::field::walkable::WalkableGrid>,
    ) -> PhoneMaps {
        let clearance = Clearance::new(&plan);
        let wall_directions = wall_directions(&plan);
        let magnitude = magnetic.as_ref().and_then(MagnitudeLevels::of);
        // The surveys' cells and the plan's open space: a corridor no survey walked is as
        // walkable as one they did; the prior weighs against shop interiors nobody crossed.
        let walkable = walkable.map(|mut w| {
            w.add_open_space(&plan);
            w
        });
        PhoneMaps {
            plan,
            wifi,
            magnetic,
            walkable,
            clearance,
            magnitude,
            wall_directions,
            scan_correlation: None,
        }
    }

    /// The same maps with the scan correlation their surveys measured (ignored unless
    /// finite and in [0, 1)).
    pub fn with_scan_correlation(mut self, rho: Option<f64>) -> PhoneMaps {
        self.scan_correlation = rho.filter(|r| (0.0..1.0).contains(r));
        self
    }

    /// The maps of a decoded bundle, with the scan correlation its surveys measured.
    pub fn from_bundle(b: crate::bundle::MapBundle) -> PhoneMaps {
        PhoneMaps::new(b.plan, b.wifi, b.magnetic, b.walkable)
            .with_scan_correlation(b.provenance.wifi_scan_correlation)
    }

    /// Maps learned from survey walks with the default settings, in one thread: Wi-Fi
    /// fields, the magnetic map and the walkable grid ([`crate::bundle::build::build_maps`]).
    /// `None` when no survey has two waypoints.
    pub fn from_surveys(plan: FloorPlan, surveys: &[&[SensorEvent]]) -> Option<PhoneMaps> {
        use crate::bundle::build::{MapBuildOptions, build_maps};
        let built = build_maps(
            surveys,
            &plan,
            &MapBuildOptions::default(),
            &crate::exec::Sequential,
            &crate::exec::Silent,
        );
        built.ok().map(|m| m.into_phone_maps(plan))
    }

    /// [`FloorPlan::is_inside`], the same answer: from the clearance grid away from the walls,
    /// by the plan's own test near them (its cost grows with the outline's vertices; a global
    /// start tests tens of thousands of candidate points).
    #[inline]
    pub fn is_inside(&self, p: Vec2) -> bool {
        self.clearance.inside(p).unwrap_or_else(|| self.plan.is_inside(p))
    }

    /// The wall tests of a move, skipped when the move is shorter than the sum of its two
    /// end points' clearances: a wall touching the segment at w would be at least c(p) from
    /// p and c(q) from q, and |p − w| + |w − q| = |p − q|. Most steps cost two look-ups; only
    /// moves that brush a wall take the exact test.
    #[inline]
    pub fn check_move(&self, p: Vec2, q: Vec2) -> (bool, usize) {
        let d2 = (q.x - p.x) * (q.x - p.x) + (q.y - p.y) * (q.y - p.y);
        let c = self.clearance.at(p);
        if c > 0.0 && d2 < c * c {
            return (false, 0);
        }
        let c = c.max(0.0) + self.clearance.at(q).max(0.0);
        if c > 0.0 && d2 < c * c {
            return (false, 0);
        }
        if let Some(r) = self.clearance.check_move_near(&self.plan, p, q, d2) {
            return r;
        }
        self.plan.check_move(p, q)
    }
}
