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
pub fn ilc_floor_or_skip(test: &str) -> Option<PathBuf> {
    match ilc_data_dir() {
        Some(d) => Some(d.join("site1/F1")),
        None => {
            eprintln!(
                "SKIPPED {test}: public ILC data not found (set LODESTONE_ILC_DIR or place it at ../shared/data/ilc)"
            );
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
