//! Sensor logs as MCAP files (std only).
//!
//! One log is one MCAP file: zstd-compressed chunks, JSON-encoded messages with a JSON Schema
//! per topic (so Foxglove and the official MCAP readers open them), and a metadata record
//! named `lodestone` (device, source, floor id, time base). The log time of each message is
//! the sensor time in nanoseconds.
//!
//! [`LogReader`] streams: it holds one chunk at a time, never the whole file. It stops at the
//! first error and yields it, after every message that precedes it, so a truncated file gives
//! back everything up to the cut.

use crate::event::{SensorEvent, Stream, TimeNs};
use mcap::records::{MessageHeader, Metadata};
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, BufWriter, Read, Seek, Write};
use std::path::Path;

/// Version of the message layout written into every log's metadata.
pub const FORMAT_VERSION: &str = "1";
/// Name of the metadata record.
pub const METADATA_NAME: &str = "lodestone";
/// The eight bytes every MCAP file starts (and ends) with.
pub const MCAP_MAGIC: &[u8] = mcap::MAGIC;
/// No record or chunk may be larger than this when reading (bytes), whatever the input's
/// length: the largest single allocation a log can cause.
pub const MAX_RECORD_BYTES: usize = 64 << 20;
/// Of an input of known length, no record or chunk may be larger than this many times its
/// length (and [`MIN_RECORD_LIMIT`]), nor all messages together decompress to more.
pub const MAX_EXPANSION: u64 = 64;
/// The record limit of a small input (bytes): a chunk of our writer decompresses to at most
/// half of it.
pub const MIN_RECORD_LIMIT: usize = 1 << 20;

mod records;
pub use records::RecordError;

/// The record limit of an input of `len` bytes (`None`: unknown).
pub fn record_limit(len: Option<u64>) -> usize {
    match len {
        None => MAX_RECORD_BYTES,
        Some(n) => {
            let scaled = usize::try_from(n.saturating_mul(MAX_EXPANSION)).unwrap_or(usize::MAX);
            scaled.clamp(MIN_RECORD_LIMIT, MAX_RECORD_BYTES)
        }
    }
}

/// What the log's timestamps count from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeBase {
    /// Nanoseconds since the Unix epoch (ILC traces, wall-clock recordings).
    Unix,
    /// Nanoseconds since device boot (Android `SensorEvent.timestamp`).
    Boot,
    /// Simulated time, starting at 0.
    Simulation,
}

impl TimeBase {
    pub fn as_str(self) -> &'static str {
        match self {
            TimeBase::Unix => "unix_ns",
            TimeBase::Boot => "boot_ns",
            TimeBase::Simulation => "sim_ns",
        }
    }
    pub fn parse(s: &str) -> Option<TimeBase> {
        [TimeBase::Unix, TimeBase::Boot, TimeBase::Simulation].into_iter().find(|t| t.as_str() == s)
    }
}

/// The log's metadata record.
#[derive(Debug, Clone, PartialEq)]
pub struct LogMeta {
    /// Phone make and model, or the simulator.
    pub device: String,
    /// Where the log came from (`ilc:<trace-id>`, `sim:...`, `sdk`).
    pub source: String,
    /// The floor the log was recorded on, if known.
    pub floor_id: Option<String>,
    pub time_base: TimeBase,
    /// Any further key/value pairs.
    pub extra: BTreeMap<String, String>,
}

impl LogMeta {
    pub fn new(device: impl Into<String>, source: impl Into<String>, time_base: TimeBase) -> Self {
        LogMeta {
            device: device.into(),
            source: source.into(),
            floor_id: None,
            time_base,
            extra: BTreeMap::new(),
        }
    }

    fn to_map(&self) -> BTreeMap<String, String> {
        let mut m = self.extra.clone();
        m.insert("format_version".into(), FORMAT_VERSION.into());
        m.insert("device".into(), self.device.clone());
        m.insert("source".into(), self.source.clone());
        m.insert("time_base".into(), self.time_base.as_str().into());
        if let Some(f) = &self.floor_id {
            m.insert("floor_id".into(), f.clone());
        }
        m
    }

    fn from_map(mut m: BTreeMap<String, String>) -> Result<LogMeta, String> {
        let version = m.remove("format_version").unwrap_or_default();
        if version != FORMAT_VERSION {
            return Err(format!(
                "unsupported log format version {version:?} (this build reads {FORMAT_VERSION})"
            ));
        }
        let tb = m.remove("time_base").unwrap_or_default();
        let time_base = TimeBase::parse(&tb).ok_or_else(|| format!("unknown time base {tb:?}"))?;
        Ok(LogMeta {
            device: m.remove("device").unwrap_or_default(),
            source: m.remove("source").unwrap_or_default(),
            floor_id: m.remove("floor_id"),
            time_base,
            extra: m,
        })
    }
}

/// Everything that can go wrong reading or writing a log.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error("I/O error: {0}")]
    Io(#[from] io::Error),
    #[error("log is truncated: it ends in the middle of a record near byte {offset}")]
    Truncated { offset: u64 },
    #[error("corrupt MCAP data near byte {offset}: {source}")]
    Corrupt { offset: u64, source: mcap::McapError },
    #[error("corrupt MCAP record near byte {offset}: {source}")]
    BadRecord { offset: u64, source: RecordError },
    #[error(
        "the messages decompress to more than {limit} bytes, {MAX_EXPANSION} times the file's \
         size (a corrupt or hostile log)"
    )]
    TooExpanded { limit: u64 },
    #[error("malformed message on {topic} (message #{index}, near byte {offset}): {reason}")]
    Malformed { topic: String, index: u64, offset: u64, reason: String },
    #[error("bad metadata record: {0}")]
    Metadata(String),
    #[error("cannot write event on {topic}: {reason}")]
    InvalidEvent { topic: &'static str, reason: String },
    #[error("MCAP writer error: {0}")]
    Write(mcap::McapError),
}

/// JSON Schema (draft 2020-12) of each topic's messages.
pub fn json_schema(stream: Stream) -> &'static str {
    const VEC3: &str = r#"{"type":"object","title":"lodestone.Vec3Sample","properties":{"t_ns":{"type":"integer"},"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"accuracy":{"type":"integer","description":"Android accuracy status 0..3, -1 unknown"}},"required":["t_ns","x","y","z","accuracy"]}"#;
    const UNCAL: &str = r#"{"type":"object","title":"lodestone.UncalibratedSample","properties":{"t_ns":{"type":"integer"},"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"bias_x":{"type":"number"},"bias_y":{"type":"number"},"bias_z":{"type":"number"},"accuracy":{"type":"integer"}},"required":["t_ns","x","y","z","bias_x","bias_y","bias_z","accuracy"]}"#;
    match stream {
        Stream::Accel | Stream::Gyro | Stream::Mag => VEC3,
        Stream::AccelUncalibrated | Stream::GyroUncalibrated | Stream::MagUncalibrated => UNCAL,
        Stream::RotationVector => {
            r#"{"type":"object","title":"lodestone.RotationVectorSample","description":"world_from_device quaternion, world = east-north-up","properties":{"t_ns":{"type":"integer"},"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"},"accuracy":{"type":"integer"}},"required":["t_ns","x","y","z","accuracy"]}"#
        }
        Stream::Pressure => {
            r#"{"type":"object","title":"lodestone.PressureSample","properties":{"t_ns":{"type":"integer"},"hpa":{"type":"number"}},"required":["t_ns","hpa"]}"#
        }
        Stream::Wifi => {
            r#"{"type":"object","title":"lodestone.WifiScan","properties":{"t_ns":{"type":"integer"},"entries":{"type":"array","items":{"type":"object","properties":{"bssid":{"type":"string","pattern":"^[0-9a-f]{2}(:[0-9a-f]{2}){5}$"},"ssid":{"type":"string"},"rssi_dbm":{"type":"number"},"freq_mhz":{"type":"integer"},"last_seen_ns":{"type":"integer"}},"required":["bssid","ssid","rssi_dbm","freq_mhz","last_seen_ns"]}}},"required":["t_ns","entries"]}"#
        }
        Stream::Ble => {
            r#"{"type":"object","title":"lodestone.BleBeacon","properties":{"t_ns":{"type":"integer"},"uuid":{"type":"string"},"major":{"type":"integer"},"minor":{"type":"integer"},"tx_power_dbm":{"type":"number"},"rssi_dbm":{"type":"number"},"distance_m":{"type":"number"},"mac":{"type":"string"}},"required":["t_ns","uuid","major","minor","tx_power_dbm","rssi_dbm","mac"]}"#
        }
        Stream::Waypoint => {
            r#"{"type":"object","title":"lodestone.Waypoint","properties":{"t_ns":{"type":"integer"},"x_m":{"type":"number"},"y_m":{"type":"number"},"floor":{"type":"integer"}},"required":["t_ns","x_m","y_m"]}"#
        }
        Stream::TruthPose => {
            r#"{"type":"object","title":"lodestone.TruthPose","properties":{"t_ns":{"type":"integer"},"x_m":{"type":"number"},"y_m":{"type":"number"},"floor":{"type":"integer"},"floor_probability":{"type":"number"},"heading_world_rad":{"type":"number"},"world_from_device_wxyz":{"type":"array","items":{"type":"number"},"minItems":4,"maxItems":4}},"required":["t_ns","x_m","y_m","heading_world_rad"]}"#
        }
        Stream::Estimate => {
            r#"{"type":"object","title":"lodestone.PositionEstimate","properties":{"t_ns":{"type":"integer"},"x_m":{"type":"number"},"y_m":{"type":"number"},"floor":{"type":"integer"},"floor_probability":{"type":"number"},"heading_world_rad":{"type":"number"},"accuracy_m":{"type":"number"},"confidence":{"type":"number"},"fixed":{"type":"boolean"}},"required":["t_ns","x_m","y_m","accuracy_m","confidence"]}"#
        }
    }
}

fn encode(ev: &SensorEvent) -> serde_json::Result<Vec<u8>> {
    match ev {
        SensorEvent::Accel(s) | SensorEvent::Gyro(s) | SensorEvent::Mag(s) => serde_json::to_vec(s),
        SensorEvent::AccelUncalibrated(s)
        | SensorEvent::GyroUncalibrated(s)
        | SensorEvent::MagUncalibrated(s) => serde_json::to_vec(s),
        SensorEvent::RotationVector(s) => serde_json::to_vec(s),
        SensorEvent::Pressure(s) => serde_json::to_vec(s),
        SensorEvent::Wifi(s) => serde_json::to_vec(s),
        SensorEvent::Ble(s) => serde_json::to_vec(s),
        SensorEvent::Waypoint(s) => serde_json::to_vec(s),
        SensorEvent::TruthPose(s) => serde_json::to_vec(s),
        SensorEvent::Estimate(s) => serde_json::to_vec(s),
    }
}

/// Decodes one message of `stream`.
pub fn decode(stream: Stream, data: &[u8]) -> serde_json::Result<SensorEvent> {
    use serde_json::from_slice as j;
    Ok(match stream {
        Stream::Accel => SensorEvent::Accel(j(data)?),
        Stream::Gyro => SensorEvent::Gyro(j(data)?),
        Stream::Mag => SensorEvent::Mag(j(data)?),
        Stream::AccelUncalibrated => SensorEvent::AccelUncalibrated(j(data)?),
        Stream::GyroUncalibrated => SensorEvent::GyroUncalibrated(j(data)?),
        Stream::MagUncalibrated => SensorEvent::MagUncalibrated(j(data)?),
        Stream::RotationVector => SensorEvent::RotationVector(j(data)?),
        Stream::Pressure => SensorEvent::Pressure(j(data)?),
        Stream::Wifi => SensorEvent::Wifi(j(data)?),
        Stream::Ble => SensorEvent::Ble(j(data)?),
        Stream::Waypoint => SensorEvent::Waypoint(j(data)?),
        Stream::TruthPose => SensorEvent::TruthPose(j(data)?),
        Stream::Estimate => SensorEvent::Estimate(j(data)?),
    })
}

/// Options of [`LogWriter`].
#[derive(Debug, Clone, Copy)]
pub struct LogWriterOptions {
    /// Target uncompressed chunk size in bytes; a chunk is closed (and can be read back after a
    /// crash) once it grows beyond this.
    pub chunk_size: u64,
    /// zstd level.
    pub compression_level: u32,
}

impl Default for LogWriterOptions {
    fn default() -> Self {
        LogWriterOptions { chunk_size: 512 * 1024, compression_level: 3 }
    }
}

/// Writes events to an MCAP log. Channels (and their schemas) are added on first use.
pub struct LogWriter<W: Write + Seek> {
    inner: mcap::Writer<W>,
    channels: [Option<u16>; Stream::ALL.len()],
    sequence: [u32; Stream::ALL.len()],
    last_t: [Option<TimeNs>; Stream::ALL.len()],
}

impl<W: Write + Seek> std::fmt::Debug for LogWriter<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogWriter").field("sequence", &self.sequence).finish_non_exhaustive()
    }
}

impl LogWriter<BufWriter<File>> {
    /// Creates (truncates) a log file.
    pub fn create_file(path: &Path, meta: &LogMeta, opts: LogWriterOptions) -> Result<Self, LogError> {
        LogWriter::new(BufWriter::new(File::create(path)?), meta, opts)
    }
}

impl<W: Write + Seek> LogWriter<W> {
    /// Starts a log on `w` and writes the metadata record first, so that even a file cut
    /// short says where it came from.
    pub fn new(w: W, meta: &LogMeta, opts: LogWriterOptions) -> Result<Self, LogError> {
        let mut inner = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(opts.compression_level)
            .chunk_size(Some(opts.chunk_size))
            .profile("lodestone")
            .create(w)
            .map_err(LogError::Write)?;
        inner
            .write_metadata(&Metadata { name: METADATA_NAME.into(), metadata: meta.to_map() })
            .map_err(LogError::Write)?;
        Ok(LogWriter {
            inner,
            channels: [None; Stream::ALL.len()],
            sequence: [0; Stream::ALL.len()],
            last_t: [None; Stream::ALL.len()],
        })
    }

    fn channel(&mut self, stream: Stream) -> Result<u16, LogError> {
        if let Some(id) = self.channels[stream.index()] {
            return Ok(id);
        }
        let schema = self
            .inner
            .add_schema(stream_schema_name(stream), "jsonschema", json_schema(stream).as_bytes())
            .map_err(LogError::Write)?;
        let id = self
            .inner
            .add_channel(schema, stream.topic(), "json", &BTreeMap::new())
            .map_err(LogError::Write)?;
        self.channels[stream.index()] = Some(id);
        Ok(id)
    }

    /// Appends one event. Events of one topic must come in non-decreasing time; times must be
    /// non-negative; values must be finite.
    pub fn write(&mut self, ev: &SensorEvent) -> Result<(), LogError> {
        let stream = ev.stream();
        let topic = stream.topic();
        let t = ev.t_ns();
        if t < 0 {
            return Err(LogError::InvalidEvent { topic, reason: format!("negative time {t} ns") });
        }
        if let Some(prev) = self.last_t[stream.index()]
            && t < prev
        {
            return Err(LogError::InvalidEvent {
                topic,
                reason: format!("time {t} ns is before the previous {prev} ns"),
            });
        }
        ev.validate().map_err(|e| LogError::InvalidEvent { topic, reason: e.to_string() })?;
        let data = encode(ev).map_err(|e| LogError::InvalidEvent { topic, reason: e.to_string() })?;
        let channel_id = self.channel(stream)?;
        let sequence = self.sequence[stream.index()];
        self.sequence[stream.index()] = sequence.wrapping_add(1);
        self.last_t[stream.index()] = Some(t);
        self.inner
            .write_to_known_channel(
                &MessageHeader { channel_id, sequence, log_time: t as u64, publish_time: t as u64 },
                &data,
            )
            .map_err(LogError::Write)
    }

    /// Closes the current chunk and flushes it to the output: everything written so far
    /// survives a crash from here on.
    pub fn flush(&mut self) -> Result<(), LogError> {
        self.inner.flush().map_err(LogError::Write)
    }

    /// Writes the summary section and returns the output.
    pub fn finish(mut self) -> Result<W, LogError> {
        self.inner.finish().map_err(LogError::Write)?;
        let mut w = self.inner.into_inner();
        w.flush()?;
        Ok(w)
    }
}

fn stream_schema_name(stream: Stream) -> &'static str {
    match stream {
        Stream::Accel | Stream::Gyro | Stream::Mag => "lodestone.Vec3Sample",
        Stream::AccelUncalibrated | Stream::GyroUncalibrated | Stream::MagUncalibrated => {
            "lodestone.UncalibratedSample"
        }
        Stream::RotationVector => "lodestone.RotationVectorSample",
        Stream::Pressure => "lodestone.PressureSample",
        Stream::Wifi => "lodestone.WifiScan",
        Stream::Ble => "lodestone.BleBeacon",
        Stream::Waypoint => "lodestone.Waypoint",
        Stream::TruthPose => "lodestone.TruthPose",
        Stream::Estimate => "lodestone.PositionEstimate",
    }
}

/// Streaming reader of a log: an iterator of events in file order.
pub struct LogReader<R: Read> {
    src: R,
    reader: LinearReader,
    channels: BTreeMap<u16, Option<Stream>>,
    meta: Option<LogMeta>,
    bytes_read: u64,
    messages: u64,
    /// Message bytes decoded so far, and their limit for an input of known length.
    payload_bytes: u64,
    payload_limit: Option<u64>,
    counts: BTreeMap<String, u64>,
    skipped_foreign: u64,
    done: bool,
}

impl<R: Read> std::fmt::Debug for LogReader<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogReader")
            .field("bytes_read", &self.bytes_read)
            .field("messages", &self.messages)
            .finish()
    }
}

impl LogReader<io::BufReader<File>> {
    /// Opens a log file; its length bounds what reading it may allocate.
    pub fn open(path: &Path) -> Result<Self, LogError> {
        let f = File::open(path)?;
        let len = f.metadata()?.len();
        Ok(LogReader::with_len(io::BufReader::new(f), Some(len)))
    }
}

impl<R: Read> LogReader<R> {
    /// A reader of a stream of unknown length: records and chunks up to [`MAX_RECORD_BYTES`].
    pub fn new(src: R) -> Self {
        LogReader::with_len(src, None)
    }

    /// A reader of `len` bytes: no record or chunk larger than [`MAX_EXPANSION`] times `len`
    /// (at least [`MIN_RECORD_LIMIT`], at most [`MAX_RECORD_BYTES`]), and no more message
    /// bytes than that in all.
    pub fn with_len(src: R, len: Option<u64>) -> Self {
        let limit = record_limit(len);
        let options =
            LinearReaderOptions::default().with_validate_chunk_crcs(true).with_record_length_limit(limit);
        LogReader {
            src,
            reader: LinearReader::new_with_options(options),
            channels: BTreeMap::new(),
            meta: None,
            bytes_read: 0,
            messages: 0,
            payload_bytes: 0,
            payload_limit: len.map(|n| n.saturating_mul(MAX_EXPANSION).max(MIN_RECORD_LIMIT as u64)),
            counts: BTreeMap::new(),
            skipped_foreign: 0,
            done: false,
        }
    }

    /// The metadata record, once it has been read (it is the first record of our logs).
    pub fn meta(&self) -> Option<&LogMeta> {
        self.meta.as_ref()
    }

    /// Messages read so far per topic (ours and foreign ones).
    pub fn topic_counts(&self) -> &BTreeMap<String, u64> {
        &self.counts
    }

    /// Messages on topics this build does not know (skipped).
    pub fn skipped_foreign(&self) -> u64 {
        self.skipped_foreign
    }

    fn next_inner(&mut self) -> Result<Option<SensorEvent>, LogError> {
        loop {
            let offset = self.bytes_read;
            let Some(event) = self.reader.next_event() else { return Ok(None) };
            let event = event.map_err(|e| match e {
                mcap::McapError::UnexpectedEof => LogError::Truncated { offset },
                e => LogError::Corrupt { offset, source: e },
            })?;
            match event {
                LinearReadEvent::ReadRequest(n) => {
                    let buf = self.reader.insert(n.clamp(1, 1 << 20));
                    let k = loop {
                        match self.src.read(buf) {
                            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                            r => break r?,
                        }
                    };
                    self.reader.notify_read(k);
                    self.bytes_read += k as u64;
                }
                LinearReadEvent::Record { opcode, data } => {
                    let record = records::parse(opcode, data)
                        .map_err(|e| LogError::BadRecord { offset, source: e })?;
                    match record {
                        records::Parsed::Channel { id, topic } => {
                            self.channels.insert(id, Stream::from_topic(&topic));
                        }
                        records::Parsed::Metadata { name, entries } if name == METADATA_NAME => {
                            self.meta = Some(LogMeta::from_map(entries).map_err(LogError::Metadata)?);
                        }
                        records::Parsed::Message { channel_id, log_time, data } => {
                            let index = self.messages;
                            self.messages += 1;
                            self.payload_bytes += data.len() as u64;
                            if let Some(limit) = self.payload_limit
                                && self.payload_bytes > limit
                            {
                                return Err(LogError::TooExpanded { limit });
                            }
                            let stream = match self.channels.get(&channel_id) {
                                None => {
                                    return Err(LogError::Malformed {
                                        topic: format!("<channel {channel_id}>"),
                                        index,
                                        offset,
                                        reason: "message on a channel that was never declared".into(),
                                    });
                                }
                                Some(None) => {
                                    self.skipped_foreign += 1;
                                    continue;
                                }
                                Some(Some(s)) => *s,
                            };
                            *self.counts.entry(stream.topic().to_string()).or_default() += 1;
                            let malformed = |reason: String| LogError::Malformed {
                                topic: stream.topic().to_string(),
                                index,
                                offset,
                                reason,
                            };
                            let ev = decode(stream, data).map_err(|e| malformed(e.to_string()))?;
                            if ev.t_ns() as u64 != log_time {
                                return Err(malformed(format!(
                                    "message time {} ns differs from its log time {log_time} ns",
                                    ev.t_ns()
                                )));
                            }
                            return Ok(Some(ev));
                        }
                        _ => {}
                    }
                }
            }
        }
    }
}

impl<R: Read> Iterator for LogReader<R> {
    type Item = Result<SensorEvent, LogError>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        match self.next_inner() {
            Ok(Some(ev)) => Some(Ok(ev)),
            Ok(None) => {
                self.done = true;
                None
            }
            Err(e) => {
                self.done = true;
                Some(Err(e))
            }
        }
    }
}

/// A whole log in memory (for short logs and tests; long runs should stream).
#[derive(Debug, Clone, PartialEq)]
pub struct Log {
    pub meta: Option<LogMeta>,
    pub events: Vec<SensorEvent>,
}

/// Reads every event of a log; fails on the first error.
pub fn read_log(path: &Path) -> Result<Log, LogError> {
    let (log, err) = read_log_recovering(path)?;
    match err {
        Some(e) => Err(e),
        None => Ok(log),
    }
}

/// Reads every event up to the first error and returns them with that error, if any. Only a
/// failure to open the file is an `Err`.
pub fn read_log_recovering(path: &Path) -> Result<(Log, Option<LogError>), LogError> {
    let mut reader = LogReader::open(path)?;
    let mut events = Vec::new();
    let mut err = None;
    for ev in reader.by_ref() {
        match ev {
            Ok(ev) => events.push(ev),
            Err(e) => err = Some(e),
        }
    }
    Ok((Log { meta: reader.meta().cloned(), events }, err))
}

/// Writes `events` (already in time order per topic) to a new log file.
pub fn write_log(path: &Path, meta: &LogMeta, events: &[SensorEvent]) -> Result<(), LogError> {
    let mut w = LogWriter::create_file(path, meta, LogWriterOptions::default())?;
    for ev in events {
        w.write(ev)?;
    }
    w.finish()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::event::*;
    use std::io::Cursor;

    pub(crate) fn sample_events(n: usize) -> Vec<SensorEvent> {
        let mut v = Vec::new();
        for i in 0..n {
            let t = 1_000_000_000 + i as i64 * 20_000_000;
            let f = i as f32 * 0.37;
            v.push(SensorEvent::Accel(Vec3Sample {
                t_ns: t,
                x: f.sin(),
                y: f.cos(),
                z: 9.81 + 0.1 * f,
                accuracy: 3,
            }));
            v.push(SensorEvent::Gyro(Vec3Sample { t_ns: t, x: 0.01 * f, y: -0.02, z: 1e-7, accuracy: 3 }));
            v.push(SensorEvent::MagUncalibrated(UncalibratedSample {
                t_ns: t,
                x: 20.0,
                y: -5.5,
                z: -40.25,
                bias_x: 1.0,
                bias_y: 2.0,
                bias_z: 3.0,
                accuracy: 2,
            }));
            v.push(SensorEvent::RotationVector(RotationVectorSample {
                t_ns: t,
                x: 0.1,
                y: 0.2,
                z: 0.3,
                w: None,
                accuracy: 3,
            }));
            if i % 50 == 0 {
                v.push(SensorEvent::Wifi(WifiScan {
                    t_ns: t,
                    entries: vec![
                        WifiEntry {
                            bssid: MacAddress(0xa80c_ca03_9dd7),
                            ssid: "FMI".into(),
                            rssi_dbm: -49.0,
                            freq_mhz: 2422,
                            last_seen_ns: t - 3_000_000_000,
                        },
                        WifiEntry {
                            bssid: MacAddress(1),
                            ssid: "ünïcødé \"quoted\"".into(),
                            rssi_dbm: -90.0,
                            freq_mhz: 5785,
                            last_seen_ns: t,
                        },
                    ],
                }));
                v.push(SensorEvent::Waypoint(Waypoint {
                    t_ns: t,
                    x_m: 81.317215,
                    y_m: 93.31349,
                    floor: Some(1),
                }));
                v.push(SensorEvent::Ble(BleBeacon {
                    t_ns: t,
                    uuid: "9195B3AD".into(),
                    major: 1,
                    minor: 2,
                    tx_power_dbm: -56.0,
                    rssi_dbm: -93.0,
                    distance_m: Some(45.03),
                    mac: MacAddress(7),
                }));
                v.push(SensorEvent::Pressure(PressureSample { t_ns: t, hpa: 1013.25 }));
                v.push(SensorEvent::TruthPose(TruthPose {
                    t_ns: t,
                    x_m: 1.0,
                    y_m: 2.0,
                    floor: None,
                    heading_world_rad: 0.5,
                    world_from_device_wxyz: Some([1.0, 0.0, 0.0, 0.0]),
                }));
                v.push(SensorEvent::Estimate(PositionEstimate {
                    floor_probability: None,
                    t_ns: t,
                    x_m: 1.5,
                    y_m: 2.5,
                    floor: Some(0),
                    heading_world_rad: Some(-3.0),
                    accuracy_m: 2.0,
                    confidence: 0.7,
                    fixed: false,
                }));
            }
        }
        v
    }

    fn write_to_vec(events: &[SensorEvent], chunk_size: u64) -> Vec<u8> {
        let meta = LogMeta::new("unit-test", "test", TimeBase::Simulation);
        let mut w = LogWriter::new(
            Cursor::new(Vec::new()),
            &meta,
            LogWriterOptions { chunk_size, ..Default::default() },
        )
        .unwrap();
        for e in events {
            w.write(e).unwrap();
        }
        w.finish().unwrap().into_inner()
    }

    #[test]
    fn round_trip_is_identical() {
        let events = sample_events(400);
        let bytes = write_to_vec(&events, 4096);
        let mut r = LogReader::new(Cursor::new(&bytes));
        let back: Vec<SensorEvent> = r.by_ref().collect::<Result<_, _>>().unwrap();
        assert_eq!(back, events);
        let meta = r.meta().unwrap();
        assert_eq!(meta.device, "unit-test");
        assert_eq!(meta.time_base, TimeBase::Simulation);
        assert_eq!(r.topic_counts()["/imu/accel"], 400);
        assert_eq!(r.topic_counts()["/wifi/scan"], 8);
    }

    #[test]
    fn every_serialized_message_fits_its_schema() {
        for ev in sample_events(1) {
            let schema: serde_json::Value = serde_json::from_str(json_schema(ev.stream())).unwrap();
            let msg: serde_json::Value = serde_json::from_slice(&encode(&ev).unwrap()).unwrap();
            let props = schema["properties"].as_object().unwrap();
            for key in msg.as_object().unwrap().keys() {
                assert!(props.contains_key(key), "{}: {key} not in schema", ev.stream().topic());
            }
            for req in schema["required"].as_array().unwrap() {
                assert!(msg.get(req.as_str().unwrap()).is_some(), "{}: missing {req}", ev.stream().topic());
            }
        }
    }

    #[test]
    fn truncation_keeps_every_message_of_complete_chunks() {
        let events = sample_events(2000);
        let bytes = write_to_vec(&events, 8192);
        let mut state = 7u64;
        for _ in 0..40 {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let cut = (state >> 33) as usize % bytes.len();
            let mut r = LogReader::new(Cursor::new(&bytes[..cut]));
            let mut got = Vec::new();
            let mut err = None;
            for ev in r.by_ref() {
                match ev {
                    Ok(e) => got.push(e),
                    Err(e) => err = Some(e),
                }
            }
            // What we got is exactly a prefix of what was written…
            assert_eq!(&events[..got.len()], &got[..], "cut at {cut}");
            // …the cut is reported…
            assert!(err.is_some(), "cut at {cut} of {} not reported", bytes.len());
            // …and nothing of a chunk that ended before the cut is lost.
            let complete = messages_in_chunks_before(&bytes, cut);
            assert!(got.len() >= complete, "cut at {cut}: {} < {complete}", got.len());
        }
    }

    /// Messages in chunks that end before byte `cut`, from the file's chunk index.
    fn messages_in_chunks_before(bytes: &[u8], cut: usize) -> usize {
        let summary = mcap::Summary::read(bytes).unwrap().unwrap();
        summary
            .chunk_indexes
            .iter()
            .filter(|c| (c.chunk_start_offset + c.chunk_length) as usize <= cut)
            .map(|c| summary.read_message_indexes(bytes, c).unwrap().values().map(Vec::len).sum::<usize>())
            .sum()
    }

    #[test]
    fn corrupt_and_garbage_inputs_error_cleanly() {
        let events = sample_events(300);
        let bytes = write_to_vec(&events, 4096);
        // Empty input and random garbage.
        assert!(LogReader::new(Cursor::new(&[][..])).next().unwrap().is_err());
        assert!(LogReader::new(Cursor::new(&b"not an mcap file at all"[..])).next().unwrap().is_err());
        // Flip bytes inside the data section: never a panic, and either an error or the
        // exact events (when the flip hit padding or an unused field).
        let mut state = 3u64;
        for _ in 0..200 {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let pos = (state >> 33) as usize % bytes.len();
            let mut b = bytes.clone();
            b[pos] ^= 0x5a;
            let results: Vec<_> = LogReader::new(Cursor::new(&b)).collect();
            let ok: Vec<_> = results.iter().filter_map(|r| r.as_ref().ok()).cloned().collect();
            if results.iter().all(Result::is_ok) {
                assert_eq!(ok.len(), events.len(), "flip at {pos} silently lost messages");
            }
        }
    }

    #[test]
    fn writer_rejects_bad_events() {
        let meta = LogMeta::new("t", "t", TimeBase::Boot);
        let mut w = LogWriter::new(Cursor::new(Vec::new()), &meta, LogWriterOptions::default()).unwrap();
        let a = |t: i64, x: f32| SensorEvent::Accel(Vec3Sample { t_ns: t, x, y: 0.0, z: 0.0, accuracy: 0 });
        assert!(matches!(w.write(&a(-1, 0.0)), Err(LogError::InvalidEvent { .. })));
        assert!(matches!(w.write(&a(10, f32::NAN)), Err(LogError::InvalidEvent { .. })));
        w.write(&a(10, 1.0)).unwrap();
        assert!(matches!(w.write(&a(9, 1.0)), Err(LogError::InvalidEvent { .. })));
        w.write(&a(10, 2.0)).unwrap(); // equal time on one topic is allowed
    }

    #[test]
    fn malformed_message_names_topic() {
        let meta = LogMeta::new("t", "t", TimeBase::Boot);
        let mut w = mcap::WriteOptions::new().create(Cursor::new(Vec::new())).unwrap();
        w.write_metadata(&Metadata { name: METADATA_NAME.into(), metadata: meta.to_map() }).unwrap();
        let s = w.add_schema("x", "jsonschema", b"{}").unwrap();
        let c = w.add_channel(s, "/imu/gyro", "json", &BTreeMap::new()).unwrap();
        w.write_to_known_channel(
            &MessageHeader { channel_id: c, sequence: 0, log_time: 5, publish_time: 5 },
            br#"{"t_ns":5,"x":"oops"}"#,
        )
        .unwrap();
        w.finish().unwrap();
        let bytes = w.into_inner().into_inner();
        let err = LogReader::new(Cursor::new(&bytes)).next().unwrap().unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("/imu/gyro") && msg.contains("message #0"), "{msg}");
    }
}
