//! A venue: the floors of one building, each with its plan and maps, the vertical connectors
//! between them (stairs, escalators, lifts) and where each floor lies on the globe.
//!
//! Floors are named by their **ordinal** (0 the ground or entrance floor, negative below it,
//! as IMDF's `level.ordinal`); each floor keeps its own frame (its plan's metres), and the
//! floors meet through their georeferences: a point of one floor is on another floor at the
//! same longitude and latitude. A venue is stored as one `.lsmap` ([`crate::bundle`]'s
//! format version 2); a single-floor bundle opens as a venue of one floor.

pub mod geo;

use crate::bundle::MapBundle;
use crate::geometry::{Polygon, Vec2};
use alloc::string::String;
use alloc::vec::Vec;
pub use geo::{Georeference, LonLat};
use serde::{Deserialize, Serialize};

/// Most floors a venue holds.
pub const MAX_FLOORS: usize = 256;

/// What joins floors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ConnectorKind {
    Stairs,
    Escalator,
    Elevator,
    Ramp,
}

/// Where a connector stands on one floor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Footprint {
    pub ordinal: i32,
    /// In that floor's frame (m).
    pub polygon: Polygon,
}

/// A way between floors: a walker inside a footprint may leave on any other floor of the
/// connector, inside its footprint there.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Connector {
    pub id: String,
    pub kind: ConnectorKind,
    /// At least two, on different floors.
    pub footprints: Vec<Footprint>,
}

impl Connector {
    /// The floors it joins.
    pub fn ordinals(&self) -> impl Iterator<Item = i32> + '_ {
        self.footprints.iter().map(|f| f.ordinal)
    }

    /// Its footprint on `ordinal`, when it stops there.
    pub fn on(&self, ordinal: i32) -> Option<&Polygon> {
        self.footprints.iter().find(|f| f.ordinal == ordinal).map(|f| &f.polygon)
    }
}

/// What a venue says about one floor, beside its maps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FloorInfo {
    pub ordinal: i32,
    /// As people say it ("B1", "F2", "Mezzanine").
    pub name: String,
    /// Height of the floor above the venue's reference (m), when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elevation_m: Option<f64>,
    /// The floor frame on the globe, when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub georeference: Option<Georeference>,
}

/// One floor of a venue.
#[derive(Debug, Clone)]
pub struct VenueFloor {
    pub info: FloorInfo,
    pub map: MapBundle,
}

/// A venue.
#[derive(Debug, Clone)]
pub struct Venue {
    /// Names the venue for apps and map servers (stable across map versions).
    pub id: String,
    /// Increases with every map release of the venue.
    pub map_version: u64,
    /// In ascending ordinal.
    pub floors: Vec<VenueFloor>,
    pub connectors: Vec<Connector>,
}

/// Why a venue is not well formed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VenueError {
    #[error("a venue needs at least one floor")]
    NoFloors,
    #[error("a venue holds at most {MAX_FLOORS} floors")]
    TooManyFloors,
    #[error("floor ordinal {0} appears twice")]
    DuplicateOrdinal(i32),
    #[error("floor {0}'s georeference is not finite and invertible")]
    BadGeoreference(i32),
    #[error("floor {0}'s elevation is not finite")]
    BadElevation(i32),
    #[error("connector {0:?} needs footprints on at least two floors of the venue")]
    BadConnector(String),
}

impl Venue {
    /// A venue from its parts, floors sorted by ordinal and checked: unique ordinals, valid
    /// georeferences and elevations, connectors between known floors with finite footprints.
    pub fn new(
        id: String,
        map_version: u64,
        mut floors: Vec<VenueFloor>,
        connectors: Vec<Connector>,
    ) -> Result<Venue, VenueError> {
        if floors.is_empty() {
            return Err(VenueError::NoFloors);
        }
        if floors.len() > MAX_FLOORS {
            return Err(VenueError::TooManyFloors);
        }
        floors.sort_by_key(|f| f.info.ordinal);
        for w in floors.windows(2) {
            if w[0].info.ordinal == w[1].info.ordinal {
                return Err(VenueError::DuplicateOrdinal(w[0].info.ordinal));
            }
        }
        for f in &floors {
            if f.info.georeference.is_some_and(|g| !g.is_valid()) {
                return Err(VenueError::BadGeoreference(f.info.ordinal));
            }
            if f.info.elevation_m.is_some_and(|e| !e.is_finite()) {
                return Err(VenueError::BadElevation(f.info.ordinal));
            }
        }
        for c in &connectors {
            let known = |o: i32| floors.iter().any(|f| f.info.ordinal == o);
            let mut ords: Vec<i32> = c.ordinals().collect();
            ords.sort_unstable();
            ords.dedup();
            let finite = c.footprints.iter().all(|f| {
                f.polygon.exterior.len() >= 3
                    && f.polygon
                        .exterior
                        .iter()
                        .chain(f.polygon.holes.iter().flatten())
                        .all(|p| p.is_finite())
            });
            if ords.len() < 2
                || ords.len() != c.footprints.len()
                || !ords.iter().all(|&o| known(o))
                || !finite
            {
                return Err(VenueError::BadConnector(c.id.clone()));
            }
        }
        Ok(Venue { id, map_version, floors, connectors })
    }

    /// A venue of one floor (ordinal 0, named after the plan, no georeference): what a
    /// single-floor bundle opens as.
    pub fn single(map: MapBundle) -> Venue {
        let name = map.plan.floor_id.clone();
        Venue {
            id: name.clone(),
            map_version: map.provenance.created_unix_s,
            floors: alloc::vec![VenueFloor {
                info: FloorInfo { ordinal: 0, name, elevation_m: None, georeference: None },
                map
            }],
            connectors: Vec::new(),
        }
    }

    /// The index of the floor with `ordinal`.
    pub fn floor_index(&self, ordinal: i32) -> Option<usize> {
        self.floors.binary_search_by_key(&ordinal, |f| f.info.ordinal).ok()
    }

    /// `p` on floor `from` (index) expressed on floor `to`: the same point of the globe; the
    /// same metres when neither floor is georeferenced (floors drawn in one frame).
    pub fn transfer(&self, from: usize, to: usize, p: Vec2) -> Option<Vec2> {
        let (a, b) = (self.floors.get(from)?, self.floors.get(to)?);
        transfer_between(a.info.georeference.as_ref(), b.info.georeference.as_ref(), from == to, p)
    }

    /// The WGS84 position of `p` on floor `floor` (index), when the floor is georeferenced.
    pub fn to_wgs84(&self, floor: usize, p: Vec2) -> Option<LonLat> {
        Some(self.floors.get(floor)?.info.georeference?.to_wgs84(p))
    }
}

/// `p` of a floor georeferenced by `a` on a floor georeferenced by `b`: the same place of the
/// globe; the same metres on the same floor (`same`) or when neither is georeferenced.
pub fn transfer_between(
    a: Option<&Georeference>,
    b: Option<&Georeference>,
    same: bool,
    p: Vec2,
) -> Option<Vec2> {
    if same {
        return Some(p);
    }
    match (a, b) {
        (Some(a), Some(b)) => a.to_other(b, p),
        (None, None) => Some(p),
        _ => None,
    }
}

#[cfg(test)]
mod tests;
