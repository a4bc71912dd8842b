//! Importer for the public Indoor Location Competition 2.0 (ILC) traces and floors (std only).
//!
//! A trace is a text file (optionally gzip-compressed) of lines `unix_ms<TAB>TYPE<TAB>values…`
//! with `#` header lines. The importer converts it into time-ordered [`SensorEvent`]s:
//!
//! - Unix milliseconds become nanoseconds (time base [`TimeBase::Unix`]).
//! - `TYPE_WIFI` lines sharing their first-column time form one scan; each entry keeps its
//!   own `last_seen` time (Android returns cached entries that are seconds old).
//! - Undocumented record types (`TYPE_BLUE`, `TYPE_BLU4`, `TYPE_DIST1`, `TYPE_DIST2`,
//!   `TYPE_SENSOR_MAGNETIC_FIELD_ACCURACY_CHANGED`) are skipped and counted per type; record
//!   types never seen before are skipped and counted as unknown.
//!
//! **Bad-line policy.** A line that cannot be used is skipped, counted, and reported with its
//! line number and reason ([`LineIssue`]); the rest of the trace is imported. Reasons:
//! wrong field count, a non-numeric or non-finite value, a value out of physical range, a
//! time that goes backwards within its stream (out of order), or a repeated time within an IMU
//! stream (duplicate). Streams are each kept in order and then merged by time. The **whole
//! trace fails** (an [`IlcError`]) when the file cannot be read, the gzip stream is corrupt or
//! cut short, or it holds no usable record at all. Nothing is dropped silently.

use crate::event::*;
use crate::geometry::{Area, FloorPlan, FloorPlanError, Polygon, Vec2, WallKind};
use crate::log::{LogMeta, TimeBase};
use crate::venue::{FloorInfo, Georeference, LonLat};
use serde_json::Value;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

/// At most this many individual line issues are kept per trace (all are counted).
pub const MAX_ISSUES: usize = 200;
/// Record types present in the public data but not documented: skipped and counted.
pub const UNDOCUMENTED_TYPES: [&str; 5] =
    ["TYPE_BLUE", "TYPE_BLU4", "TYPE_DIST1", "TYPE_DIST2", "TYPE_SENSOR_MAGNETIC_FIELD_ACCURACY_CHANGED"];
/// Lines longer than this are malformed (bounds memory on garbage input).
pub const MAX_LINE_BYTES: usize = 64 * 1024;

/// Why a trace or floor could not be imported.
#[derive(Debug, thiserror::Error)]
pub enum IlcError {
    #[error("{file}: {source}")]
    Io { file: String, source: io::Error },
    #[error("{file}: corrupt or truncated after line {line}: {reason}")]
    Corrupt { file: String, line: u64, reason: String },
    #[error("{file}: no usable records ({lines} lines, {skipped} skipped)")]
    Empty { file: String, lines: u64, skipped: u64 },
    #[error("{file}: {reason}")]
    BadFloor { file: String, reason: String },
    #[error("{file}: invalid floor plan: {source}")]
    Plan { file: String, source: FloorPlanError },
}

/// What kind of problem a skipped line had.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum IssueKind {
    Malformed,
    OutOfOrder,
    Duplicate,
    UnknownType,
}

/// One skipped line.
#[derive(Debug, Clone, PartialEq)]
pub struct LineIssue {
    pub line: u64,
    pub kind: IssueKind,
    pub reason: String,
}

/// Counters of one trace's import.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ImportStats {
    pub lines: u64,
    /// Data records used, by ILC type.
    pub imported: BTreeMap<String, u64>,
    /// Undocumented record types skipped, by type.
    pub undocumented: BTreeMap<String, u64>,
    /// Skipped lines per kind of problem.
    pub skipped: BTreeMap<IssueKind, u64>,
    /// The first [`MAX_ISSUES`] skipped lines with their reasons.
    pub issues: Vec<LineIssue>,
    pub wifi_scans: u64,
}

impl ImportStats {
    /// Lines skipped because of a problem (undocumented types are not problems).
    pub fn problems(&self) -> u64 {
        self.skipped.values().sum()
    }

    fn issue(&mut self, line: u64, kind: IssueKind, reason: String) {
        *self.skipped.entry(kind).or_default() += 1;
        if self.issues.len() < MAX_ISSUES {
            self.issues.push(LineIssue { line, kind, reason });
        }
    }
}

/// One imported trace.
#[derive(Debug, Clone)]
pub struct IlcTrace {
    /// The trace id (file name without extensions).
    pub id: String,
    /// Header key/values (`SiteID`, `FloorName`, `Brand`, `Model`, `startTime`, …).
    pub header: BTreeMap<String, String>,
    /// All events, ordered by time (stable: streams keep their order).
    pub events: Vec<SensorEvent>,
    pub stats: ImportStats,
}

impl IlcTrace {
    /// Metadata for the trace's log.
    pub fn log_meta(&self) -> LogMeta {
        let h = |k: &str| self.header.get(k).cloned().unwrap_or_default();
        let device = [h("Brand"), h("Model")].join(" ").trim().to_string();
        let mut meta = LogMeta::new(
            if device.is_empty() { "unknown".to_string() } else { device },
            format!("ilc:{}", self.id),
            TimeBase::Unix,
        );
        let site = h("SiteID");
        let floor = h("FloorName");
        if !floor.is_empty() {
            meta.floor_id = Some(if site.is_empty() { floor } else { format!("{site}/{floor}") });
        }
        for (k, v) in &self.header {
            meta.extra.insert(format!("ilc.{k}"), v.clone());
        }
        meta.extra.insert("trace_id".into(), self.id.clone());
        meta
    }

    /// The trace's waypoints in time order.
    pub fn waypoints(&self) -> Vec<Waypoint> {
        self.events
            .iter()
            .filter_map(|e| if let SensorEvent::Waypoint(w) = e { Some(*w) } else { None })
            .collect()
    }
}

/// The trace id of a path: its file name without `.txt` / `.txt.gz`.
pub fn trace_id(path: &Path) -> String {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    name.trim_end_matches(".gz").trim_end_matches(".txt").to_string()
}

/// A gzip trace may decompress to at most this many times its size (or [`MIN_GZ_LIMIT`]);
/// the dataset's traces decompress about 5 to 10 times.
pub const MAX_GZ_EXPANSION: u64 = 64;
/// The decompression limit of a small gzip trace (bytes).
pub const MIN_GZ_LIMIT: u64 = 16 << 20;

/// A reader that fails once more than `limit` bytes came out of it.
struct Bounded<R> {
    inner: R,
    left: u64,
    limit: u64,
}

impl<R: Read> Read for Bounded<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.left = self.left.checked_sub(n as u64).ok_or_else(|| {
            io::Error::new(
                io::ErrorKind::InvalidData,
                format!("decompresses to more than {} bytes, {MAX_GZ_EXPANSION} times its size", self.limit),
            )
        })?;
        Ok(n)
    }
}

/// Reads a trace file (`.txt` or `.txt.gz`).
pub fn read_trace(path: &Path) -> Result<IlcTrace, IlcError> {
    let file = path.display().to_string();
    let f = File::open(path).map_err(|source| IlcError::Io { file: file.clone(), source })?;
    let gz = path.extension().is_some_and(|e| e == "gz");
    let reader: Box<dyn Read> = if gz {
        let len = f.metadata().map_err(|source| IlcError::Io { file: file.clone(), source })?.len();
        let limit = len.saturating_mul(MAX_GZ_EXPANSION).max(MIN_GZ_LIMIT);
        Box::new(Bounded { inner: flate2::read::MultiGzDecoder::new(f), left: limit, limit })
    } else {
        Box::new(f)
    };
    parse_trace(BufReader::with_capacity(256 * 1024, reader), &trace_id(path), &file)
}

fn ms(field: &str) -> Result<i64, String> {
    let v: i64 = field.trim().parse().map_err(|_| format!("time {field:?} is not an integer"))?;
    // Unix ms from 1970 to 2262 (where ns overflow i64): anything else is not a timestamp.
    if !(0..=i64::MAX / 1_000_000).contains(&v) {
        return Err(format!("time {v} ms is out of range"));
    }
    Ok(v * 1_000_000)
}

/// Field `i` as a finite number (`f32` for raw samples, `f64` for positions).
fn num<T: std::str::FromStr + Into<f64> + Copy>(fields: &[&str], i: usize, what: &str) -> Result<T, String> {
    let s = fields.get(i).ok_or_else(|| format!("missing {what}"))?.trim();
    let v: T = s.parse().map_err(|_| format!("{what} {s:?} is not a number"))?;
    if !v.into().is_finite() {
        return Err(format!("{what} is {s} (not finite)"));
    }
    Ok(v)
}

fn int<T: std::str::FromStr>(fields: &[&str], i: usize, what: &str) -> Result<T, String> {
    let s = fields.get(i).ok_or_else(|| format!("missing {what}"))?.trim();
    s.parse().map_err(|_| format!("{what} {s:?} is not a valid integer"))
}

fn count(fields: &[&str], allowed: &[usize]) -> Result<(), String> {
    if allowed.contains(&fields.len()) {
        Ok(())
    } else {
        Err(format!(
            "{} values, expected {}",
            fields.len(),
            allowed.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(" or ")
        ))
    }
}

fn vec3(t: TimeNs, v: &[&str]) -> Result<Vec3Sample, String> {
    count(v, &[3, 4])?;
    let accuracy = if v.len() == 4 { int(v, 3, "accuracy")? } else { -1 };
    Ok(Vec3Sample {
        t_ns: t,
        x: num::<f32>(v, 0, "x")?,
        y: num::<f32>(v, 1, "y")?,
        z: num::<f32>(v, 2, "z")?,
        accuracy,
    })
}

fn uncal(t: TimeNs, v: &[&str]) -> Result<UncalibratedSample, String> {
    count(v, &[6, 7])?;
    let accuracy = if v.len() == 7 { int(v, 6, "accuracy")? } else { -1 };
    Ok(UncalibratedSample {
        t_ns: t,
        x: num::<f32>(v, 0, "x")?,
        y: num::<f32>(v, 1, "y")?,
        z: num::<f32>(v, 2, "z")?,
        bias_x: num::<f32>(v, 3, "bias x")?,
        bias_y: num::<f32>(v, 4, "bias y")?,
        bias_z: num::<f32>(v, 5, "bias z")?,
        accuracy,
    })
}

/// A parsed data line, before the per-stream order checks.
enum Parsed {
    Event(SensorEvent),
    Wifi(TimeNs, WifiEntry),
    Undocumented,
}

fn parse_line(t: TimeNs, ty: &str, v: &[&str]) -> Result<Option<Parsed>, String> {
    let ev = match ty {
        "TYPE_ACCELEROMETER" => SensorEvent::Accel(vec3(t, v)?),
        "TYPE_GYROSCOPE" => SensorEvent::Gyro(vec3(t, v)?),
        "TYPE_MAGNETIC_FIELD" => SensorEvent::Mag(vec3(t, v)?),
        "TYPE_ACCELEROMETER_UNCALIBRATED" => SensorEvent::AccelUncalibrated(uncal(t, v)?),
        "TYPE_GYROSCOPE_UNCALIBRATED" => SensorEvent::GyroUncalibrated(uncal(t, v)?),
        "TYPE_MAGNETIC_FIELD_UNCALIBRATED" => SensorEvent::MagUncalibrated(uncal(t, v)?),
        "TYPE_ROTATION_VECTOR" => {
            count(v, &[3, 4])?;
            let accuracy = if v.len() == 4 { int(v, 3, "accuracy")? } else { -1 };
            SensorEvent::RotationVector(RotationVectorSample {
                t_ns: t,
                x: num::<f32>(v, 0, "x")?,
                y: num::<f32>(v, 1, "y")?,
                z: num::<f32>(v, 2, "z")?,
                w: None,
                accuracy,
            })
        }
        "TYPE_PRESSURE" => {
            count(v, &[1, 2])?;
            SensorEvent::Pressure(PressureSample { t_ns: t, hpa: num::<f32>(v, 0, "pressure")? })
        }
        "TYPE_WIFI" => {
            count(v, &[5])?;
            let bssid: MacAddress = v[1].trim().parse().map_err(|e| format!("BSSID {:?}: {e}", v[1]))?;
            let entry = WifiEntry {
                bssid,
                ssid: v[0].to_string(),
                rssi_dbm: num::<f32>(v, 2, "RSSI")?,
                freq_mhz: int(v, 3, "frequency")?,
                last_seen_ns: ms(v[4])?,
            };
            return Ok(Some(Parsed::Wifi(t, entry)));
        }
        "TYPE_BEACON" => {
            count(v, &[7, 8])?;
            let distance = num::<f32>(v, 5, "distance")?;
            SensorEvent::Ble(BleBeacon {
                t_ns: t,
                uuid: v[0].to_string(),
                major: int(v, 1, "major")?,
                minor: int(v, 2, "minor")?,
                tx_power_dbm: num::<f32>(v, 3, "tx power")?,
                rssi_dbm: num::<f32>(v, 4, "RSSI")?,
                distance_m: (distance >= 0.0).then_some(distance),
                mac: v[6].trim().parse().map_err(|e| format!("MAC {:?}: {e}", v[6]))?,
            })
        }
        "TYPE_WAYPOINT" => {
            count(v, &[2])?;
            SensorEvent::Waypoint(Waypoint {
                t_ns: t,
                x_m: num::<f64>(v, 0, "x")?,
                y_m: num::<f64>(v, 1, "y")?,
                floor: None,
            })
        }
        _ if UNDOCUMENTED_TYPES.contains(&ty) => return Ok(Some(Parsed::Undocumented)),
        _ => return Ok(None),
    };
    ev.validate().map_err(|e| e.to_string())?;
    Ok(Some(Parsed::Event(ev)))
}

/// Per-stream order state of one trace.
#[derive(Default)]
struct Streams {
    events: Vec<SensorEvent>,
    last_t: [Option<TimeNs>; Stream::ALL.len()],
    /// The scan being assembled: its time and entries.
    scan: Option<WifiScan>,
    /// Scans by time, for lines of an earlier scan that arrive after a later one started.
    done_scans: BTreeMap<TimeNs, usize>,
}

impl Streams {
    fn close_scan(&mut self) {
        if let Some(scan) = self.scan.take() {
            self.done_scans.insert(scan.t_ns, self.events.len());
            self.events.push(SensorEvent::Wifi(scan));
        }
    }
}

/// Parses a trace from any buffered reader. `file` labels errors.
pub fn parse_trace<R: BufRead>(mut reader: R, id: &str, file: &str) -> Result<IlcTrace, IlcError> {
    let mut stats = ImportStats::default();
    let mut header = BTreeMap::new();
    let mut s = Streams::default();
    let mut buf = Vec::with_capacity(256);
    let mut line_no = 0u64;
    loop {
        buf.clear();
        let n = reader.by_ref().take(MAX_LINE_BYTES as u64 + 1).read_until(b'\n', &mut buf).map_err(|e| {
            IlcError::Corrupt { file: file.to_string(), line: line_no, reason: e.to_string() }
        })?;
        if n == 0 {
            break;
        }
        line_no += 1;
        stats.lines += 1;
        if buf.len() > MAX_LINE_BYTES && buf.last() != Some(&b'\n') {
            // Skip the rest of an overlong line.
            stats.issue(line_no, IssueKind::Malformed, format!("line longer than {MAX_LINE_BYTES} bytes"));
            loop {
                buf.clear();
                let k =
                    reader.by_ref().take(MAX_LINE_BYTES as u64).read_until(b'\n', &mut buf).map_err(|e| {
                        IlcError::Corrupt { file: file.to_string(), line: line_no, reason: e.to_string() }
                    })?;
                if k == 0 || buf.last() == Some(&b'\n') {
                    break;
                }
            }
            continue;
        }
        let Ok(line) = std::str::from_utf8(&buf) else {
            stats.issue(line_no, IssueKind::Malformed, "not valid UTF-8".into());
            continue;
        };
        let line = line.trim_end_matches(['\n', '\r']);
        if line.trim().is_empty() {
            continue;
        }
        if let Some(h) = line.strip_prefix('#') {
            parse_header(h, &mut header);
            continue;
        }
        let fields: Vec<&str> = line.split('\t').collect();
        if fields.len() < 2 {
            stats.issue(line_no, IssueKind::Malformed, "fewer than two tab-separated fields".into());
            continue;
        }
        let t = match ms(fields[0]) {
            Ok(t) => t,
            Err(e) => {
                stats.issue(line_no, IssueKind::Malformed, e);
                continue;
            }
        };
        let ty = fields[1].trim();
        // Drop one trailing empty field (some writers end lines with a tab).
        let mut values = &fields[2..];
        if values.last().is_some_and(|v| v.is_empty()) && ty != "TYPE_WIFI" {
            values = &values[..values.len() - 1];
        }
        match parse_line(t, ty, values) {
            Err(reason) => stats.issue(line_no, IssueKind::Malformed, format!("{ty}: {reason}")),
            Ok(None) => stats.issue(line_no, IssueKind::UnknownType, format!("unknown record type {ty:?}")),
            Ok(Some(Parsed::Undocumented)) => *stats.undocumented.entry(ty.to_string()).or_default() += 1,
            Ok(Some(Parsed::Wifi(t, entry))) => add_wifi(&mut s, &mut stats, line_no, t, entry),
            Ok(Some(Parsed::Event(ev))) => {
                let stream = ev.stream();
                let prev = s.last_t[stream.index()];
                let imu = !matches!(stream, Stream::Ble);
                match prev {
                    Some(p) if t < p => stats.issue(
                        line_no,
                        IssueKind::OutOfOrder,
                        format!(
                            "{ty} at {} ms is before the previous one at {} ms",
                            t / 1_000_000,
                            p / 1_000_000
                        ),
                    ),
                    Some(p) if t == p && imu => stats.issue(
                        line_no,
                        IssueKind::Duplicate,
                        format!("{ty} repeats time {} ms", t / 1_000_000),
                    ),
                    _ => {
                        s.last_t[stream.index()] = Some(t);
                        *stats.imported.entry(ty.to_string()).or_default() += 1;
                        s.events.push(ev);
                    }
                }
            }
        }
    }
    s.close_scan();
    stats.wifi_scans = s.done_scans.len() as u64;
    if s.events.is_empty() {
        return Err(IlcError::Empty {
            file: file.to_string(),
            lines: stats.lines,
            skipped: stats.problems(),
        });
    }
    let mut events = s.events;
    events.sort_by_key(SensorEvent::t_ns);
    Ok(IlcTrace { id: id.to_string(), header, events, stats })
}

fn add_wifi(s: &mut Streams, stats: &mut ImportStats, line: u64, t: TimeNs, entry: WifiEntry) {
    let current = s.scan.as_ref().map(|sc| sc.t_ns);
    if current != Some(t) {
        if let Some(&i) = s.done_scans.get(&t) {
            // A line of an earlier scan arriving late: it still belongs to that scan.
            if let SensorEvent::Wifi(scan) = &mut s.events[i] {
                push_entry(scan, stats, line, entry);
            }
            return;
        }
        if current.is_some_and(|c| t < c) {
            stats.issue(
                line,
                IssueKind::OutOfOrder,
                format!("TYPE_WIFI at {} ms is before the scan in progress", t / 1_000_000),
            );
            return;
        }
        s.close_scan();
        s.scan = Some(WifiScan { t_ns: t, entries: Vec::new() });
    }
    if let Some(scan) = s.scan.as_mut() {
        push_entry(scan, stats, line, entry);
    }
}

fn push_entry(scan: &mut WifiScan, stats: &mut ImportStats, line: u64, entry: WifiEntry) {
    // One BSSID can appear twice in a scan as two real readings (seen in the public data: on
    // two channels, or once with and once without its SSID, with different last-seen times).
    // Only a repeat of the same reading (BSSID, SSID, frequency, last seen) is a duplicate.
    if scan.entries.iter().any(|e| {
        e.bssid == entry.bssid
            && e.freq_mhz == entry.freq_mhz
            && e.ssid == entry.ssid
            && e.last_seen_ns == entry.last_seen_ns
    }) {
        stats.issue(
            line,
            IssueKind::Duplicate,
            format!("BSSID {} at {} MHz appears twice in one scan", entry.bssid, entry.freq_mhz),
        );
        return;
    }
    *stats.imported.entry("TYPE_WIFI".into()).or_default() += 1;
    scan.entries.push(entry);
}

fn parse_header(h: &str, header: &mut BTreeMap<String, String>) {
    let parts: Vec<&str> = h.split('\t').map(str::trim).filter(|p| !p.is_empty()).collect();
    // Sensor description lines: "type:1  name:…  vendor:…"
    if parts.first().is_some_and(|p| p.starts_with("type:")) {
        let get = |k: &str| parts.iter().find_map(|p| p.strip_prefix(k)).unwrap_or_default();
        header.insert(format!("sensor.{}", get("type:")), format!("{} ({})", get("name:"), get("vendor:")));
        return;
    }
    for p in parts {
        if let Some((k, v)) = p.split_once(':') {
            header.insert(k.trim().to_string(), v.trim().to_string());
        }
    }
}

/// The trace files of a floor directory (`path_data_files/*.txt[.gz]`), sorted by trace id.
pub fn list_traces(floor_dir: &Path) -> Result<Vec<PathBuf>, IlcError> {
    let dir = floor_dir.join("path_data_files");
    let io_err = |source| IlcError::Io { file: dir.display().to_string(), source };
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map_err(io_err)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let n = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            n.ends_with(".txt") || n.ends_with(".txt.gz")
        })
        .collect();
    v.sort_by_key(|p| trace_id(p));
    Ok(v)
}

/// The floor directories of a venue directory (`site1/B1`, `site1/F1`, …: every directory
/// holding a `floor_info.json`), sorted by name.
pub fn list_floors(venue_dir: &Path) -> Result<Vec<PathBuf>, IlcError> {
    let file = venue_dir.display().to_string();
    let rd = std::fs::read_dir(venue_dir).map_err(|source| IlcError::Io { file: file.clone(), source })?;
    let mut v = Vec::new();
    for e in rd {
        let e = e.map_err(|source| IlcError::Io { file: file.clone(), source })?;
        if e.path().join("floor_info.json").is_file() {
            v.push(e.path());
        }
    }
    v.sort();
    Ok(v)
}

/// Linear map from the GeoJSON's lon/lat onto the floor frame: the bounding box of the first
/// feature (the outline) maps onto [0, width] × [0, height].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LonLatToFloor {
    pub lon_min: f64,
    pub lon_max: f64,
    pub lat_min: f64,
    pub lat_max: f64,
    pub width_m: f64,
    pub height_m: f64,
}

impl LonLatToFloor {
    /// The same map as a [`Georeference`] (floor frame to lon/lat).
    pub fn georeference(&self) -> Georeference {
        Georeference {
            origin: LonLat { lon_deg: self.lon_min, lat_deg: self.lat_min },
            m: [
                [(self.lon_max - self.lon_min) / self.width_m, 0.0],
                [0.0, (self.lat_max - self.lat_min) / self.height_m],
            ],
        }
    }

    pub fn apply(&self, lon: f64, lat: f64) -> Vec2 {
        Vec2::new(
            (lon - self.lon_min) / (self.lon_max - self.lon_min) * self.width_m,
            (lat - self.lat_min) / (self.lat_max - self.lat_min) * self.height_m,
        )
    }
}

/// An imported floor.
#[derive(Debug, Clone)]
pub struct IlcFloor {
    pub plan: FloorPlan,
    pub transform: LonLatToFloor,
    /// The outline's `floor_num` as an ordinal (1 → 0, 2 → 1, …; −1 → −1: the dataset has no
    /// floor 0) and its `name`, when the outline carries them.
    pub ordinal: Option<i32>,
    pub name: Option<String>,
    /// Polygons and holes left out because their ring has fewer than three distinct points
    /// (they bound no area; a floor plan would refuse them, and with them the whole floor).
    pub degenerate_rings_skipped: usize,
}

impl IlcFloor {
    /// The floor as a venue lists it: the outline's ordinal and name (else `fallback_ordinal`
    /// and the floor directory's name, the last part of the plan's id), no elevation (the
    /// dataset gives none), its georeference.
    pub fn venue_info(&self, fallback_ordinal: i32) -> FloorInfo {
        let id = &self.plan.floor_id;
        FloorInfo {
            ordinal: self.ordinal.unwrap_or(fallback_ordinal),
            name: self.name.clone().unwrap_or_else(|| id.rsplit('/').next().unwrap_or(id).to_string()),
            elevation_m: None,
            georeference: Some(self.transform.georeference()),
        }
    }
}

/// Whether a ring bounds an area at all: at least three distinct points.
fn ring_has_area(ring: &[Vec2]) -> bool {
    let mut distinct: Vec<Vec2> = Vec::with_capacity(3);
    for p in ring {
        if !distinct.contains(p) {
            distinct.push(*p);
            if distinct.len() == 3 {
                return true;
            }
        }
    }
    false
}

fn polygons_of(geom: &Value) -> Option<Vec<Vec<Vec<[f64; 2]>>>> {
    let coords = geom.get("coordinates")?;
    let ring = |r: &Value| -> Option<Vec<[f64; 2]>> {
        r.as_array()?.iter().map(|p| Some([p.get(0)?.as_f64()?, p.get(1)?.as_f64()?])).collect()
    };
    let poly = |p: &Value| -> Option<Vec<Vec<[f64; 2]>>> { p.as_array()?.iter().map(ring).collect() };
    match geom.get("type")?.as_str()? {
        "Polygon" => Some(vec![poly(coords)?]),
        "MultiPolygon" => coords.as_array()?.iter().map(poly).collect(),
        _ => None,
    }
}

/// Reads `floor_info.json` and `geojson_map.json` of a floor directory: the outline (first
/// feature) becomes the hard outline, every other polygon a soft area (shops have no doors in
/// the data).
pub fn read_floor(floor_dir: &Path) -> Result<IlcFloor, IlcError> {
    let read = |name: &str| -> Result<String, IlcError> {
        let path = floor_dir.join(name);
        let file = path.display().to_string();
        match std::fs::read_to_string(&path) {
            Err(e) if e.kind() == io::ErrorKind::InvalidData => {
                Err(IlcError::BadFloor { file, reason: "not valid JSON: not UTF-8 text".into() })
            }
            r => r.map_err(|source| IlcError::Io { file, source }),
        }
    };
    let (info, map) = (read("floor_info.json")?, read("geojson_map.json")?);
    let floor_id = {
        let floor = floor_dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let site = floor_dir.parent().and_then(Path::file_name).map(|n| n.to_string_lossy().into_owned());
        site.map_or(floor.clone(), |s| format!("{s}/{floor}"))
    };
    parse_floor(&info, &map, floor_id, floor_dir)
}

/// [`read_floor`] on the two files' text; `floor_dir` only names them in errors.
pub fn parse_floor(
    info_text: &str,
    map_text: &str,
    floor_id: String,
    floor_dir: &Path,
) -> Result<IlcFloor, IlcError> {
    let read_json = |name: &str, text: &str| -> Result<Value, IlcError> {
        serde_json::from_str(text).map_err(|e| IlcError::BadFloor {
            file: floor_dir.join(name).display().to_string(),
            reason: format!("not valid JSON: {e}"),
        })
    };
    let info = read_json("floor_info.json", info_text)?;
    let bad = |file: &str, reason: &str| IlcError::BadFloor {
        file: floor_dir.join(file).display().to_string(),
        reason: reason.into(),
    };
    let dim = |k: &str| {
        info.pointer(&format!("/map_info/{k}")).and_then(Value::as_f64).filter(|v| v.is_finite() && *v > 0.0)
    };
    let (Some(width_m), Some(height_m)) = (dim("width"), dim("height")) else {
        return Err(bad("floor_info.json", "map_info.width / map_info.height missing or not positive"));
    };
    let map = read_json("geojson_map.json", map_text)?;
    let features = map.get("features").and_then(Value::as_array).filter(|f| !f.is_empty());
    let Some(features) = features else { return Err(bad("geojson_map.json", "no features")) };
    let outline_ll = features[0].get("geometry").and_then(polygons_of).ok_or_else(|| {
        bad("geojson_map.json", "first feature (the outline) is not a Polygon or MultiPolygon")
    })?;
    let (mut lon_min, mut lon_max, mut lat_min, mut lat_max) =
        (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for p in outline_ll.iter().flatten().flatten() {
        lon_min = lon_min.min(p[0]);
        lon_max = lon_max.max(p[0]);
        lat_min = lat_min.min(p[1]);
        lat_max = lat_max.max(p[1]);
    }
    if !(lon_max > lon_min && lat_max > lat_min) {
        return Err(bad("geojson_map.json", "outline has an empty bounding box"));
    }
    let tf = LonLatToFloor { lon_min, lon_max, lat_min, lat_max, width_m, height_m };
    let to_polygon = |rings: &Vec<Vec<[f64; 2]>>| -> Polygon {
        let conv = |r: &Vec<[f64; 2]>| {
            let mut v: Vec<Vec2> = r.iter().map(|p| tf.apply(p[0], p[1])).collect();
            if v.len() > 1 && v.first() == v.last() {
                v.pop();
            }
            v
        };
        Polygon {
            exterior: rings.first().map(conv).unwrap_or_default(),
            holes: rings.iter().skip(1).map(conv).collect(),
        }
    };
    // A ring without area (a slip of the map's drawing: a point, a line) bounds nothing: it
    // is left out and counted rather than failing the floor. The outline must keep a polygon.
    let mut skipped = 0;
    let mut keep = |mut p: Polygon| -> Option<Polygon> {
        let holes = p.holes.len();
        p.holes.retain(|h| ring_has_area(h));
        skipped += holes - p.holes.len();
        if ring_has_area(&p.exterior) {
            Some(p)
        } else {
            skipped += 1 + p.holes.len();
            None
        }
    };
    let outline: Vec<Polygon> = outline_ll.iter().map(to_polygon).filter_map(&mut keep).collect();
    let mut areas = Vec::new();
    for f in &features[1..] {
        // Features without polygon geometry (points, labels) carry no walls.
        let Some(polys) = f.get("geometry").and_then(polygons_of) else { continue };
        let name = f.pointer("/properties/name").and_then(Value::as_str).unwrap_or_default().to_string();
        for p in &polys {
            if let Some(polygon) = keep(to_polygon(p)) {
                areas.push(Area { name: name.clone(), kind: WallKind::Soft, polygon });
            }
        }
    }
    let plan = FloorPlan::new(floor_id, outline, areas, Vec::new()).map_err(|source| IlcError::Plan {
        file: floor_dir.join("geojson_map.json").display().to_string(),
        source,
    })?;
    let props = features[0].get("properties");
    let ordinal = props
        .and_then(|p| p.get("floor_num"))
        .and_then(Value::as_i64)
        .and_then(|n| i32::try_from(n).ok())
        .filter(|&n| n != 0)
        .map(|n| if n > 0 { n - 1 } else { n });
    let name = props.and_then(|p| p.get("name")).and_then(Value::as_str).map(str::to_string);
    Ok(IlcFloor { plan, transform: tf, ordinal, name, degenerate_rings_skipped: skipped })
}

#[cfg(test)]
mod tests;
