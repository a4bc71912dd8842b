use super::*;
use crate::bundle::tests::square;
use crate::bundle::{BundleError, MapBundle};
use alloc::string::ToString;
use alloc::vec;

fn floor(ordinal: i32, name: &str, georeference: Option<Georeference>) -> VenueFloor {
    let mut map = crate::bundle::tests::sample_bundle();
    map.plan.floor_id = name.to_string();
    VenueFloor {
        info: FloorInfo { ordinal, name: name.into(), elevation_m: Some(4.5 * ordinal as f64), georeference },
        map,
    }
}

fn two_floors() -> Venue {
    let g0 = Georeference::from_anchor(LonLat { lon_deg: 120.0755, lat_deg: 30.2925 }, 0.0);
    // The upper floor's frame starts 10 m east of the lower one's and is turned by 0.2 rad.
    let o1 = g0.to_wgs84(Vec2::new(10.0, 0.0));
    let g1 = Georeference::from_anchor(o1, 0.2);
    let stairs = Connector {
        id: "stairs-a".into(),
        kind: ConnectorKind::Stairs,
        footprints: vec![
            Footprint { ordinal: 0, polygon: square(2.0, 2.0, 2.0) },
            Footprint { ordinal: 1, polygon: square(12.0, 2.0, 2.0) },
        ],
    };
    Venue::new("mall".into(), 7, vec![floor(1, "F2", Some(g1)), floor(0, "F1", Some(g0))], vec![stairs])
        .unwrap()
}

#[test]
fn a_venue_round_trips_through_its_file() {
    let v = two_floors();
    assert_eq!(v.floors[0].info.ordinal, 0, "floors are sorted by ordinal");
    let bytes = v.encode();
    let back = Venue::decode(&bytes).unwrap();
    assert_eq!((back.id.as_str(), back.map_version), ("mall", 7));
    assert_eq!(back.connectors, v.connectors);
    for (a, b) in back.floors.iter().zip(&v.floors) {
        assert_eq!(a.info, b.info);
        assert_eq!(a.map.encode(), b.map.encode());
    }
    assert_eq!(back.encode(), bytes, "encoding is deterministic");
    assert_eq!(MapBundle::decode(&bytes).unwrap_err(), BundleError::Venue);
}

#[test]
fn a_single_floor_bundle_opens_as_a_venue_of_one_floor() {
    let b = crate::bundle::tests::sample_bundle();
    let v = Venue::decode(&b.encode()).unwrap();
    assert_eq!(v.floors.len(), 1);
    assert_eq!((v.floors[0].info.ordinal, v.floors[0].info.name.as_str()), (0, "test/F1"));
    assert!(v.floors[0].info.georeference.is_none() && v.connectors.is_empty());
    assert_eq!(v.floors[0].map.encode(), b.encode());
}

#[test]
fn floors_meet_through_their_georeferences() {
    let v = two_floors();
    // The lower floor's (13, 3) is the upper floor's (3, 0) turned by 0.2 rad.
    let p = v.transfer(0, 1, Vec2::new(13.0, 3.0)).unwrap();
    let (s, c) = (libm::sin(0.2), libm::cos(0.2));
    let expect = Vec2::new(c * 3.0 - s * 3.0, s * 3.0 + c * 3.0);
    assert!(p.distance(expect) < 1e-3, "{p:?} {expect:?}");
    let back = v.transfer(1, 0, p).unwrap();
    assert!(back.distance(Vec2::new(13.0, 3.0)) < 1e-6);
    assert_eq!(v.transfer(0, 5, p), None);
}

#[test]
fn ill_formed_venues_are_refused() {
    let v = two_floors();
    let dup = Venue::new("x".into(), 1, vec![floor(0, "a", None), floor(0, "b", None)], vec![]);
    assert_eq!(dup.unwrap_err(), VenueError::DuplicateOrdinal(0));
    assert_eq!(Venue::new("x".into(), 1, vec![], vec![]).unwrap_err(), VenueError::NoFloors);
    let mut lone = v.connectors[0].clone();
    lone.footprints.truncate(1);
    let r = Venue::new("x".into(), 1, vec![floor(0, "a", None), floor(1, "b", None)], vec![lone]);
    assert!(matches!(r, Err(VenueError::BadConnector(_))));
    let mut far = v.connectors[0].clone();
    far.footprints[1].ordinal = 9;
    let r = Venue::new("x".into(), 1, vec![floor(0, "a", None), floor(1, "b", None)], vec![far]);
    assert!(matches!(r, Err(VenueError::BadConnector(_))));
    let bad = Georeference { origin: LonLat { lon_deg: 0.0, lat_deg: 0.0 }, m: [[0.0; 2]; 2] };
    let r = Venue::new("x".into(), 1, vec![floor(0, "a", Some(bad))], vec![]);
    assert_eq!(r.unwrap_err(), VenueError::BadGeoreference(0));
}

#[test]
fn damaged_venue_files_get_typed_errors() {
    let bytes = two_floors().encode();
    let (version, payload) = MapBundle::payload_of(&bytes).unwrap();
    assert_eq!(version, crate::bundle::VENUE_FORMAT_VERSION);
    // Cut after the venue section and the first floor: a floor is missing.
    let first_floor_end = {
        let venu = 8 + u32::from_le_bytes(payload[4..8].try_into().unwrap()) as usize;
        venu + 8 + u32::from_le_bytes(payload[venu + 4..venu + 8].try_into().unwrap()) as usize
    };
    let cut = MapBundle::frame_uncompressed(2, &payload[..first_floor_end]);
    assert_eq!(Venue::decode(&cut).unwrap_err(), BundleError::Missing("FLOR"));
    // A floor section before the venue section.
    let floors_only = MapBundle::frame_uncompressed(
        2,
        &payload[8 + u32::from_le_bytes(payload[4..8].try_into().unwrap()) as usize..],
    );
    assert_eq!(Venue::decode(&floors_only).unwrap_err(), BundleError::Missing("VENU"));
    // Every truncation and every flipped byte: an error or a venue, never a panic.
    for n in (0..bytes.len()).step_by(97) {
        let _ = Venue::decode(&bytes[..n]);
        let mut b = bytes.clone();
        b[n] ^= 0x5A;
        assert!(Venue::decode(&b).is_err(), "a flipped byte at {n} must fail the checksum or the header");
    }
    for n in (0..payload.len()).step_by(13) {
        let mut p = payload.clone();
        p[n] ^= 0xFF;
        let _ = Venue::decode(&MapBundle::frame_uncompressed(2, &p));
    }
}
