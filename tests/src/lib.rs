//! Shared helpers of the end-to-end tests.
//!
//! Tests that need the public ILC data look for it in `$LODESTONE_ILC_DIR`, else in
//! `../shared/data/ilc` next to the workspace; when it is absent they print why and return.
//! Tests that need the Python `mcap` reader fail when `LODESTONE_REQUIRE_PYTHON=1` (set by the
//! project's test command, which installs it) and skip with a message otherwise.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The workspace root.
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().map(Path::to_path_buf).unwrap_or_default()
}

/// A folder under the repository's `fixtures/`.
pub fn fixture(rel: &str) -> PathBuf {
    workspace_root().join("fixtures").join(rel)
}

/// The public ILC data root, if present.
pub fn ilc_data_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("LODESTONE_ILC_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace_root().join("../shared/data/ilc"));
    dir.join("site1/F1/path_data_files").is_dir().then_some(dir)
}

/// The site1/F1 floor of the public data, or `None` after printing why the test is skipped.
/// With `LODESTONE_REQUIRE_ILC=1` a missing dataset fails the test instead.
pub fn ilc_floor_or_skip(test: &str) -> Option<PathBuf> {
    match ilc_data_dir() {
        Some(d) => Some(d.join("site1/F1")),
        None if std::env::var("LODESTONE_REQUIRE_ILC").is_ok_and(|v| v == "1") => {
            panic!(
                "{test}: LODESTONE_REQUIRE_ILC=1 but the public ILC data is not at ../shared/data/ilc (or $LODESTONE_ILC_DIR)"
            )
        }
        None => {
            eprintln!(
                "SKIPPED {test}: public ILC data not found (set LODESTONE_ILC_DIR or place it at ../shared/data/ilc)"
            );
            None
        }
    }
}

/// The floors of site1 in the public data (B1, F1–F4), or `None` after printing why the
/// test is skipped. With `LODESTONE_REQUIRE_ILC=1` a missing dataset or floor fails the test.
pub fn ilc_site1_floors_or_skip(test: &str) -> Option<Vec<PathBuf>> {
    let site = ilc_floor_or_skip(test)?.parent().map(Path::to_path_buf)?;
    let floors: Vec<PathBuf> = ["B1", "F1", "F2", "F3", "F4"].iter().map(|f| site.join(f)).collect();
    match floors.iter().find(|f| !f.join("path_data_files").is_dir()) {
        None => Some(floors),
        Some(f) if std::env::var("LODESTONE_REQUIRE_ILC").is_ok_and(|v| v == "1") => {
            panic!("{test}: LODESTONE_REQUIRE_ILC=1 but {} has no path_data_files", f.display())
        }
        Some(f) => {
            eprintln!("SKIPPED {test}: {} has no path_data_files", f.display());
            None
        }
    }
}

/// Message counts per topic of each file, read by the official Python MCAP reader; `None`
/// (after printing why) when Python or its `mcap` package is missing and not required.
pub fn python_topic_counts(files: &[PathBuf]) -> Option<BTreeMap<String, BTreeMap<String, u64>>> {
    let script = workspace_root().join("tests/python/count_topics.py");
    let out = Command::new("python3").arg(&script).args(files).output();
    let required = std::env::var("LODESTONE_REQUIRE_PYTHON").is_ok_and(|v| v == "1");
    match out {
        Ok(o) if o.status.success() => {
            Some(serde_json::from_slice(&o.stdout).expect("count_topics.py printed invalid JSON"))
        }
        other => {
            let why = match other {
                Ok(o) => String::from_utf8_lossy(&o.stderr).into_owned(),
                Err(e) => e.to_string(),
            };
            assert!(!required, "Python MCAP reader required but unavailable: {why}");
            eprintln!("SKIPPED: Python mcap reader unavailable (pip install mcap): {why}");
            None
        }
    }
}

/// Message counts per topic by our own streaming reader.
pub fn rust_topic_counts(file: &Path) -> BTreeMap<String, u64> {
    let mut r = lodestone_core::log::LogReader::open(file).expect("open log");
    for ev in r.by_ref() {
        ev.expect("our reader failed on our own log");
    }
    r.topic_counts().clone()
}

/// Asserts two event sequences are equal, reporting only the first difference (the full
/// sequences are far too long to print).
pub fn assert_same_events(
    got: &[lodestone_core::event::SensorEvent],
    want: &[lodestone_core::event::SensorEvent],
    what: &str,
) {
    if let Some(i) = got.iter().zip(want).position(|(a, b)| a != b) {
        panic!("{what}: event {i} differs:\n got  {:?}\n want {:?}", got[i], want[i]);
    }
    assert_eq!(got.len(), want.len(), "{what}: lengths differ");
}

/// Writes a copy of an ILC floor folder (`floor_info.json`, `geojson_map.json`,
/// `path_data_files/*.txt.gz`) turned by `deg` degrees counter-clockwise about its centre,
/// plan and tapped waypoints alike, and shifted so that the turned outline's bounding box
/// starts at the origin again: a floor whose plan is not north-up, from phones whose sensors
/// are unchanged. The GeoJSON of the copy is in floor metres (the format's linear lon/lat
/// transform then maps it onto itself). Returns the turned floor's width and height.
pub fn write_turned_ilc_floor(src: &Path, dst: &Path, deg: f64) -> std::io::Result<(f64, f64)> {
    use serde_json::Value;
    use std::io::{BufRead, Write};
    let bad = |what: &str| std::io::Error::new(std::io::ErrorKind::InvalidData, what.to_string());
    let info: Value = serde_json::from_slice(&std::fs::read(src.join("floor_info.json"))?)?;
    let size = |k: &str| info["map_info"][k].as_f64().ok_or_else(|| bad("floor_info.json: no map_info size"));
    let (w, h) = (size("width")?, size("height")?);
    let mut geo: Value = serde_json::from_slice(&std::fs::read(src.join("geojson_map.json"))?)?;
    // Visits every [x, y] position of a GeoJSON coordinates tree.
    fn positions(v: &mut Value, f: &mut dyn FnMut(&mut Vec<Value>)) {
        if let Value::Array(a) = v {
            if a.first().is_some_and(Value::is_number) {
                f(a);
            } else {
                a.iter_mut().for_each(|x| positions(x, f));
            }
        }
    }
    let xy = |a: &Vec<Value>| (a[0].as_f64().unwrap_or(f64::NAN), a[1].as_f64().unwrap_or(f64::NAN));
    // The format's frame: the first feature's (the outline's) lon/lat box onto [0, w] × [0, h].
    let mut b = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
    positions(&mut geo["features"][0]["geometry"]["coordinates"], &mut |a| {
        let (x, y) = xy(a);
        b = (b.0.min(x), b.1.min(y), b.2.max(x), b.3.max(y));
    });
    if !(b.2 > b.0 && b.3 > b.1) {
        return Err(bad("geojson_map.json: no outline"));
    }
    let metres = |(lon, lat): (f64, f64)| ((lon - b.0) / (b.2 - b.0) * w, (lat - b.1) / (b.3 - b.1) * h);
    let (s, c) = deg.to_radians().sin_cos();
    let turn = |(x, y): (f64, f64)| {
        let (dx, dy) = (x - 0.5 * w, y - 0.5 * h);
        (0.5 * w + c * dx - s * dy, 0.5 * h + s * dx + c * dy)
    };
    let mut lo = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
    positions(&mut geo["features"][0]["geometry"]["coordinates"], &mut |a| {
        let (x, y) = turn(metres(xy(a)));
        lo = (lo.0.min(x), lo.1.min(y), lo.2.max(x), lo.3.max(y));
    });
    let place = |p: (f64, f64)| {
        let (x, y) = turn(p);
        (x - lo.0, y - lo.1)
    };
    if let Some(features) = geo["features"].as_array_mut() {
        for f in features {
            positions(&mut f["geometry"]["coordinates"], &mut |a| {
                let (x, y) = place(metres(xy(a)));
                (a[0], a[1]) = (x.into(), y.into());
            });
        }
    }
    let (w2, h2) = (lo.2 - lo.0, lo.3 - lo.1);
    std::fs::create_dir_all(dst.join("path_data_files"))?;
    std::fs::write(dst.join("geojson_map.json"), serde_json::to_vec(&geo)?)?;
    let info2 = serde_json::json!({"map_info": {"width": w2, "height": h2}});
    std::fs::write(dst.join("floor_info.json"), serde_json::to_vec(&info2)?)?;
    for e in std::fs::read_dir(src.join("path_data_files"))? {
        let e = e?;
        let name = e.file_name();
        let input = std::io::BufReader::new(flate2::read::GzDecoder::new(std::fs::File::open(e.path())?));
        let file = std::fs::File::create(dst.join("path_data_files").join(&name))?;
        let mut out =
            flate2::write::GzEncoder::new(std::io::BufWriter::new(file), flate2::Compression::fast());
        for line in input.lines() {
            let line = line?;
            let mut f: Vec<&str> = line.split('\t').collect();
            let (x, y);
            if f.len() >= 4 && f[1] == "TYPE_WAYPOINT" {
                let p = (f[2].parse::<f64>(), f[3].parse::<f64>());
                let (Ok(px), Ok(py)) = p else { return Err(bad("a waypoint's coordinates do not parse")) };
                let q = place((px, py));
                (x, y) = (q.0.to_string(), q.1.to_string());
                (f[2], f[3]) = (&x, &y);
            }
            writeln!(out, "{}", f.join("\t"))?;
        }
        out.finish()?.flush()?;
    }
    Ok((w2, h2))
}
