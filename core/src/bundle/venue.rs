//! The venue file (format version 2): a "VENU" section (JSON: id, map version, each floor's
//! ordinal, name, elevation and georeference, the connectors), then one "FLOR" section per
//! floor in the same order, each holding that floor's sections exactly as a single-floor
//! bundle's payload. The floors' sections are decoded from the one inflated payload, so a
//! venue allocates no more than a single-floor bundle of its size would.

use super::{BundleError, FORMAT_VERSION, MapBundle, Reader, VENUE_FORMAT_VERSION, Writer, frame, unframe};
use crate::venue::{Connector, FloorInfo, MAX_FLOORS, Venue, VenueFloor};
use alloc::string::{String, ToString};
use alloc::vec::Vec;
use serde::{Deserialize, Serialize};

#[derive(Serialize, Deserialize)]
struct VenueRecord {
    id: String,
    map_version: u64,
    floors: Vec<FloorInfo>,
    #[serde(default)]
    connectors: Vec<Connector>,
}

impl Venue {
    /// Encodes the venue (format version 2, whatever its number of floors).
    pub fn encode(&self) -> Vec<u8> {
        let rec = VenueRecord {
            id: self.id.clone(),
            map_version: self.map_version,
            floors: self.floors.iter().map(|f| f.info.clone()).collect(),
            connectors: self.connectors.clone(),
        };
        let mut payload = Writer(Vec::new());
        payload.section(b"VENU", &serde_json::to_vec(&rec).unwrap_or_default());
        for f in &self.floors {
            payload.section(b"FLOR", &f.map.encode_payload());
        }
        frame(VENUE_FORMAT_VERSION, &payload.0)
    }

    /// Decodes a venue file, or a single-floor bundle as a venue of one floor
    /// ([`Venue::single`]). Every check of [`MapBundle::decode`] applies to each floor, and
    /// the venue must be well formed ([`Venue::new`]).
    pub fn decode(bytes: &[u8]) -> Result<Venue, BundleError> {
        let (version, payload) = unframe(bytes)?;
        if version == FORMAT_VERSION {
            return Ok(Venue::single(MapBundle::decode_payload(&payload)?));
        }
        let mut r = Reader { b: &payload, what: "venue section" };
        let mut rec: Option<VenueRecord> = None;
        let mut maps: Vec<MapBundle> = Vec::new();
        while let Some((tag, body)) = r.section()? {
            match tag {
                b"VENU" if rec.is_none() => {
                    let v: VenueRecord =
                        serde_json::from_slice(body).map_err(|_| BundleError::Corrupt("venue JSON"))?;
                    if v.floors.len() > MAX_FLOORS {
                        return Err(BundleError::TooLarge("floors"));
                    }
                    rec = Some(v);
                }
                b"VENU" => return Err(BundleError::Corrupt("two venue sections")),
                b"FLOR" => {
                    let expected = rec.as_ref().ok_or(BundleError::Missing("VENU"))?.floors.len();
                    if maps.len() == expected {
                        return Err(BundleError::Corrupt("more floor sections than floors"));
                    }
                    maps.push(MapBundle::decode_payload(body)?);
                }
                _ => {} // a newer writer's optional section
            }
        }
        let rec = rec.ok_or(BundleError::Missing("VENU"))?;
        if maps.len() != rec.floors.len() {
            return Err(BundleError::Missing("FLOR"));
        }
        let floors = rec.floors.into_iter().zip(maps).map(|(info, map)| VenueFloor { info, map }).collect();
        Venue::new(rec.id, rec.map_version, floors, rec.connectors)
            .map_err(|e| BundleError::BadVenue(e.to_string()))
    }
}
