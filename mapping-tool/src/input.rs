//! The command line's files: every input read here is checked for what it is before it is
//! parsed, and every failure is one [`FileError`] that names the file and the cause. Outputs
//! are checked before long work starts, so that a mistyped output path costs no minutes.

use anyhow::Result;
use lodestone_core::bundle::MapBundle;
use lodestone_core::event::SensorEvent;
use lodestone_core::geometry::FloorPlan;
use lodestone_core::log::{Log, LogError};
use std::io::Read;
use std::path::{Path, PathBuf};

/// A file the command cannot use: which one and why.
#[derive(Debug, thiserror::Error)]
#[error("{}: {cause}", path.display())]
pub struct FileError {
    pub path: PathBuf,
    pub cause: String,
}

/// The error naming `path`.
pub fn file_error(path: &Path, cause: impl Into<String>) -> anyhow::Error {
    FileError { path: path.to_path_buf(), cause: cause.into() }.into()
}

/// An I/O error's cause in words, without the OS error number.
fn io_cause(e: &std::io::Error) -> String {
    use std::io::ErrorKind::*;
    match e.kind() {
        NotFound => "no such file or directory".into(),
        PermissionDenied => "permission denied".into(),
        IsADirectory => "is a directory, not a file".into(),
        NotADirectory => "a part of the path is not a directory".into(),
        AlreadyExists => "already exists".into(),
        _ => {
            let s = e.to_string();
            match s.find(" (os error") {
                Some(i) => s[..i].to_string(),
                None => s,
            }
        }
    }
}

/// `e` as a [`FileError`] on `path`.
pub fn io_error(path: &Path, e: &std::io::Error) -> anyhow::Error {
    file_error(path, io_cause(e))
}

/// What a file's first bytes say it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Empty,
    Mcap,
    Bundle,
    Gzip,
    Json,
    Text,
    Binary,
}

impl Kind {
    fn of(head: &[u8]) -> Kind {
        let first_visible = head.iter().find(|b| !b.is_ascii_whitespace());
        if head.is_empty() {
            Kind::Empty
        } else if head.starts_with(lodestone_core::log::MCAP_MAGIC) {
            Kind::Mcap
        } else if head.starts_with(&lodestone_core::bundle::MAGIC) {
            Kind::Bundle
        } else if head.starts_with(&[0x1f, 0x8b]) {
            Kind::Gzip
        } else if first_visible.is_some_and(|&b| b == b'{' || b == b'[') {
            Kind::Json
        } else if std::str::from_utf8(head).is_ok() {
            Kind::Text
        } else {
            Kind::Binary
        }
    }

    fn describe(self) -> &'static str {
        match self {
            Kind::Empty => "an empty file",
            Kind::Mcap => "an MCAP log",
            Kind::Bundle => "a Lodestone map bundle",
            Kind::Gzip => "gzip data",
            Kind::Json => "JSON",
            Kind::Text => "text",
            Kind::Binary => "binary data",
        }
    }
}

/// The file's kind from its first 64 bytes; a missing file, a directory or an empty file is an
/// error.
fn sniff(path: &Path) -> Result<Kind> {
    let meta = std::fs::metadata(path).map_err(|e| io_error(path, &e))?;
    if meta.is_dir() {
        return Err(file_error(path, "is a directory, not a file"));
    }
    let mut head = Vec::with_capacity(64);
    std::fs::File::open(path)
        .and_then(|f| f.take(64).read_to_end(&mut head))
        .map_err(|e| io_error(path, &e))?;
    match Kind::of(&head) {
        Kind::Empty => Err(file_error(path, "empty file")),
        k => Ok(k),
    }
}

/// The file `path` must be `want`; `expected` names what the command needed.
fn expect_kind(path: &Path, want: &[Kind], expected: &str) -> Result<Kind> {
    let kind = sniff(path)?;
    if want.contains(&kind) {
        return Ok(kind);
    }
    let found = match kind {
        Kind::Text | Kind::Binary => String::new(),
        k => format!(" (it is {})", k.describe()),
    };
    Err(file_error(path, format!("not {expected}{found}")))
}

/// Reads a whole file of at most `limit` bytes.
fn read_bounded(path: &Path, limit: u64) -> Result<Vec<u8>> {
    let len = std::fs::metadata(path).map_err(|e| io_error(path, &e))?.len();
    if len > limit {
        return Err(file_error(path, format!("{len} bytes, larger than the {limit}-byte limit")));
    }
    std::fs::read(path).map_err(|e| io_error(path, &e))
}

/// The largest map bundle read (bytes).
pub const MAX_BUNDLE_BYTES: u64 = 1 << 30;
/// The largest JSON configuration read (bytes).
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

/// A log's cause of failure in words, with what to do about a truncation.
fn log_cause(e: &LogError) -> String {
    match e {
        LogError::Io(e) => io_cause(e),
        LogError::Truncated { offset } => format!(
            "truncated near byte {offset} (`lodestone log repair` writes what precedes the damage to a \
             complete log)"
        ),
        e => e.to_string(),
    }
}

/// Reads a whole MCAP log; any damage is an error.
pub fn read_log(path: &Path) -> Result<Log> {
    let (log, err) = read_log_recovering(path)?;
    match err {
        Some(e) => Err(file_error(path, log_cause(&e))),
        None => Ok(log),
    }
}

/// Reads an MCAP log up to its first damage, returning that damage. A file that is not an
/// MCAP log, or one whose header is already damaged, is an error.
pub fn read_log_recovering(path: &Path) -> Result<(Log, Option<LogError>)> {
    expect_kind(path, &[Kind::Mcap], "an MCAP log")?;
    let (log, err) =
        lodestone_core::log::read_log_recovering(path).map_err(|e| file_error(path, log_cause(&e)))?;
    if let Some(e) = &err
        && log.meta.is_none()
        && log.events.is_empty()
    {
        return Err(file_error(path, format!("{} (nothing readable before it)", log_cause(e))));
    }
    Ok((log, err))
}

/// What a command needs a log to hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Needs {
    /// Phone sensor data (accelerometer or gyroscope samples).
    Sensors,
    /// At least one tapped waypoint (`/truth/waypoint`).
    Waypoints,
    /// Position estimates (`/estimate/pose`).
    Estimates,
}

/// Reads a log and checks that it holds everything `needs` asks for.
pub fn read_log_with(path: &Path, needs: &[Needs]) -> Result<Log> {
    let log = read_log(path)?;
    let has = |f: fn(&SensorEvent) -> bool| log.events.iter().any(f);
    let sensors = has(|e| {
        matches!(e, SensorEvent::Accel(_) | SensorEvent::Gyro(_) | SensorEvent::AccelUncalibrated(_))
    });
    let estimates = has(|e| matches!(e, SensorEvent::Estimate(_)));
    let waypoints = has(|e| matches!(e, SensorEvent::Waypoint(_)));
    let it_is = if estimates && !sensors {
        " (it is an estimate log)"
    } else if sensors && !estimates {
        " (it is a sensor log)"
    } else {
        ""
    };
    for need in needs {
        let (ok, what) = match need {
            Needs::Sensors => (sensors, "accelerometer or gyroscope samples"),
            Needs::Waypoints => (waypoints, "tapped waypoint (/truth/waypoint)"),
            Needs::Estimates => (estimates, "/estimate/pose messages"),
        };
        if !ok {
            let it_is = if *need == Needs::Estimates || !sensors { it_is } else { "" };
            return Err(file_error(path, format!("holds no {what}{it_is}")));
        }
    }
    Ok(log)
}

/// Reads several logs, each as [`read_log_with`].
pub fn read_logs_with(paths: &[PathBuf], needs: &[Needs]) -> Result<Vec<Vec<SensorEvent>>> {
    paths.iter().map(|p| read_log_with(p, needs).map(|l| l.events)).collect()
}

/// Reads and decodes a map bundle.
pub fn read_bundle(path: &Path) -> Result<MapBundle> {
    expect_kind(path, &[Kind::Bundle], "a Lodestone map bundle")?;
    let bytes = read_bounded(path, MAX_BUNDLE_BYTES)?;
    MapBundle::decode(&bytes).map_err(|e| file_error(path, e.to_string()))
}

/// Reads a map bundle as a venue: a venue file, or a single-floor bundle as a venue of one
/// floor.
pub fn read_venue(path: &Path) -> Result<lodestone_core::venue::Venue> {
    expect_kind(path, &[Kind::Bundle], "a Lodestone map bundle")?;
    let bytes = read_bounded(path, MAX_BUNDLE_BYTES)?;
    lodestone_core::venue::Venue::decode(&bytes).map_err(|e| file_error(path, e.to_string()))
}

/// `name` as one path component: letters, digits, `-`, `_` and `.` kept, anything else `_`.
pub fn safe_file_name(name: &str) -> String {
    let s: String =
        name.chars().map(|c| if c.is_alphanumeric() || "-_.".contains(c) { c } else { '_' }).collect();
    if s.is_empty() || s.chars().all(|c| c == '.') { "_".into() } else { s }
}

/// Reads a GeoJSON floor plan.
pub fn read_plan(path: &Path) -> Result<FloorPlan> {
    expect_kind(path, &[Kind::Json], "a GeoJSON floor plan")?;
    let bytes = read_bounded(path, lodestone_core::geojson::MAX_GEOJSON_BYTES)?;
    let text = std::str::from_utf8(&bytes).map_err(|_| file_error(path, "not UTF-8 text"))?;
    lodestone_core::geojson::floorplan_from_geojson(text)
        .map_err(|e| file_error(path, format!("not a usable GeoJSON floor plan: {e}")))
}

/// Reads a JSON file into `T`; `what` names the expected content in errors.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path, what: &str) -> Result<T> {
    expect_kind(path, &[Kind::Json], what)?;
    let bytes = read_bounded(path, MAX_CONFIG_BYTES)?;
    serde_json::from_slice(&bytes).map_err(|e| file_error(path, format!("not {what}: {e}")))
}

/// Checks that `path` is an existing directory.
pub fn input_dir(path: &Path) -> Result<()> {
    match std::fs::metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Err(file_error(path, "no such directory")),
        Err(e) => Err(io_error(path, &e)),
        Ok(m) if !m.is_dir() => Err(file_error(path, "not a directory")),
        Ok(_) => Ok(()),
    }
}

/// Checks that `path` can be created as a file: its directory exists and it is not itself a
/// directory.
pub fn output_file(path: &Path) -> Result<()> {
    if path.is_dir() {
        return Err(file_error(path, "is a directory; an output file is needed here"));
    }
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !parent.is_dir() {
        return Err(file_error(path, format!("its directory {} does not exist", parent.display())));
    }
    Ok(())
}

/// Creates the output directory `path` (and its parents) unless it exists.
pub fn output_dir(path: &Path) -> Result<()> {
    if path.exists() && !path.is_dir() {
        return Err(file_error(path, "exists and is not a directory; an output directory is needed here"));
    }
    std::fs::create_dir_all(path).map_err(|e| file_error(path, format!("cannot create: {}", io_cause(&e))))
}

/// Writes `bytes` to `path`.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).map_err(|e| file_error(path, format!("cannot write: {}", io_cause(&e))))
}

/// Writes `value` as pretty JSON to `path`.
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<()> {
    write_file(path, &serde_json::to_vec_pretty(value)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_from_first_bytes() {
        assert_eq!(Kind::of(b""), Kind::Empty);
        assert_eq!(Kind::of(lodestone_core::log::MCAP_MAGIC), Kind::Mcap);
        assert_eq!(Kind::of(&lodestone_core::bundle::MAGIC), Kind::Bundle);
        assert_eq!(Kind::of(b"  \n{\"type\""), Kind::Json);
        assert_eq!(Kind::of(b"TYPE_WAYPOINT"), Kind::Text);
        assert_eq!(Kind::of(&[0xff, 0xfe, 0x00, 0x81]), Kind::Binary);
    }

    #[test]
    fn io_causes_drop_the_os_error_number() {
        let e = std::io::Error::from_raw_os_error(5);
        assert!(!io_cause(&e).contains("os error"), "{}", io_cause(&e));
    }
}
