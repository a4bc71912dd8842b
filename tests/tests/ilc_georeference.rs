//! The public data's floors on the globe: every floor frame to WGS84 and back within a
//! centimetre, every tapped waypoint inside its floor's GeoJSON outline in longitude and
//! latitude, and the floors' ordinals and names read from the outlines.

use lodestone_core::geometry::{Vec2, point_in_ring};
use lodestone_core::ilc;
use lodestone_tests::ilc_site1_floors_or_skip;

/// The outline's rings in lon/lat, straight from `geojson_map.json` (not through the importer).
fn outline_rings(floor_dir: &std::path::Path) -> Vec<Vec<Vec2>> {
    let text = std::fs::read_to_string(floor_dir.join("geojson_map.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let geom = &v["features"][0]["geometry"];
    let polys: Vec<&serde_json::Value> = match geom["type"].as_str().unwrap() {
        "Polygon" => vec![&geom["coordinates"]],
        _ => geom["coordinates"].as_array().unwrap().iter().collect(),
    };
    polys
        .iter()
        .map(|p| {
            p[0].as_array()
                .unwrap()
                .iter()
                .map(|c| Vec2::new(c[0].as_f64().unwrap(), c[1].as_f64().unwrap()))
                .collect()
        })
        .collect()
}

#[test]
fn site1_floors_round_trip_and_hold_their_waypoints_in_lon_lat() {
    let Some(floors) =
        ilc_site1_floors_or_skip("site1_floors_round_trip_and_hold_their_waypoints_in_lon_lat")
    else {
        return;
    };
    let mut ordinals = Vec::new();
    for dir in &floors {
        let floor = ilc::read_floor(dir).unwrap();
        let g = floor.transform.georeference();
        assert!(g.is_valid());
        ordinals.push((floor.ordinal.unwrap(), floor.name.clone().unwrap()));
        let rings = outline_rings(dir);
        let (mut n, mut worst) = (0usize, 0.0f64);
        for trace in ilc::list_traces(dir).unwrap() {
            for w in ilc::read_trace(&trace).unwrap().waypoints() {
                let p = Vec2::new(w.x_m, w.y_m);
                let ll = g.to_wgs84(p);
                worst = worst.max(g.to_floor(ll).unwrap().distance(p));
                let q = Vec2::new(ll.lon_deg, ll.lat_deg);
                // Inside an exterior ring of the outline (the dataset's own check, in lon/lat).
                assert!(
                    rings.iter().any(|r| point_in_ring(r, q)),
                    "{}: waypoint ({:.2}, {:.2}) at {q:?} is outside the outline",
                    dir.display(),
                    w.x_m,
                    w.y_m
                );
                n += 1;
            }
        }
        assert!(n > 400, "{}: only {n} waypoints", dir.display());
        assert!(worst < 0.01, "{}: round trip off by {worst} m", dir.display());
        // The importer's own transform is the georeference's inverse.
        let ll = g.to_wgs84(Vec2::new(37.5, 91.25));
        let back = floor.transform.apply(ll.lon_deg, ll.lat_deg);
        assert!(back.distance(Vec2::new(37.5, 91.25)) < 1e-6);
    }
    let want: Vec<(i32, String)> = [(-1, "B1"), (0, "F1"), (1, "F2"), (2, "F3"), (3, "F4")]
        .iter()
        .map(|(o, n)| (*o, n.to_string()))
        .collect();
    assert_eq!(ordinals, want);
}
