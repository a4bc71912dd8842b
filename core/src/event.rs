//! The sensor event model shared by the importer, the logs, the simulators and the filters.
//!
//! Time is `i64` nanoseconds in the log's time base (see `log::TimeBase`), values are SI units
//! (m/s², rad/s, µT, hPa, dBm, MHz, metres). Raw phone samples keep the `f32` precision the
//! phone delivers; positions are `f64`.

use alloc::string::String;
use alloc::vec::Vec;
use core::fmt;
use core::str::FromStr;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Nanoseconds in the log's time base.
pub type TimeNs = i64;

/// A calibrated three-axis sample in the device frame (accelerometer m/s², gyroscope rad/s,
/// magnetometer µT). `accuracy` is Android's status (0 unreliable … 3 high), `-1` if unknown.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Vec3Sample {
    pub t_ns: TimeNs,
    pub x: f32,
    pub y: f32,
    pub z: f32,
    pub accuracy: i8,
}

/// An uncalibrated three-axis sample with the OS's bias estimate, as Android's
/// `*_UNCALIBRATED` sensors report it: calibrated value = raw − bias.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UncalibratedSample {
    pub t_ns: TimeNs,
    pub x: f32,
    pub y: f32,
    pub z: f32,
    pub bias_x: f32,
    pub bias_y: f32,
    pub bias_z: f32,
    pub accuracy: i8,
}

/// Android's `TYPE_ROTATION_VECTOR`: the unit quaternion `world_from_device` (world = east,
/// north, up) as x, y, z and optionally w (older phones omit w; it is then
/// `sqrt(1 − x² − y² − z²)`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RotationVectorSample {
    pub t_ns: TimeNs,
    pub x: f32,
    pub y: f32,
    pub z: f32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub w: Option<f32>,
    pub accuracy: i8,
}

impl RotationVectorSample {
    /// A sample carrying the unit quaternion `world_from_device` given as (w, x, y, z).
    pub fn from_wxyz(t_ns: TimeNs, q: [f64; 4], accuracy: i8) -> Self {
        let [w, x, y, z] = q;
        RotationVectorSample { t_ns, x: x as f32, y: y as f32, z: z as f32, w: Some(w as f32), accuracy }
    }

    /// The quaternion as (w, x, y, z), w reconstructed when absent.
    pub fn quaternion_wxyz(&self) -> [f64; 4] {
        let (x, y, z) = (self.x as f64, self.y as f64, self.z as f64);
        let w = match self.w {
            Some(w) => w as f64,
            None => crate::math::sqrt((1.0 - x * x - y * y - z * z).max(0.0)),
        };
        [w, x, y, z]
    }
}

/// Barometric pressure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PressureSample {
    pub t_ns: TimeNs,
    pub hpa: f32,
}

/// A 48-bit IEEE MAC address (Wi-Fi BSSID or BLE address), written `aa:bb:cc:dd:ee:ff`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct MacAddress(pub u64);

/// A Wi-Fi access point identifier.
pub type Bssid = MacAddress;

impl MacAddress {
    /// The largest valid value (48 bits).
    pub const MAX: u64 = (1 << 48) - 1;
}

impl fmt::Display for MacAddress {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let b = self.0.to_be_bytes();
        write!(f, "{:02x}:{:02x}:{:02x}:{:02x}:{:02x}:{:02x}", b[2], b[3], b[4], b[5], b[6], b[7])
    }
}

/// Why a MAC address string did not parse.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MacParseError;

impl fmt::Display for MacParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("not a MAC address of six hex bytes separated by ':' or '-'")
    }
}

impl FromStr for MacAddress {
    type Err = MacParseError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let mut value: u64 = 0;
        let mut parts = 0;
        for part in s.split([':', '-']) {
            if part.len() != 2 {
                return Err(MacParseError);
            }
            let byte = u8::from_str_radix(part, 16).map_err(|_| MacParseError)?;
            value = (value << 8) | byte as u64;
            parts += 1;
        }
        if parts != 6 {
            return Err(MacParseError);
        }
        Ok(MacAddress(value))
    }
}

impl Serialize for MacAddress {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for MacAddress {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = <alloc::borrow::Cow<'de, str>>::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// One access point in a Wi-Fi scan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WifiEntry {
    pub bssid: Bssid,
    pub ssid: String,
    pub rssi_dbm: f32,
    pub freq_mhz: u32,
    /// When the OS last saw this AP. Android returns cached entries: this can be seconds
    /// before the scan time, and it is the time the RSSI belongs to.
    pub last_seen_ns: TimeNs,
}

/// One Wi-Fi scan result (all entries the OS returned at `t_ns`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WifiScan {
    pub t_ns: TimeNs,
    pub entries: Vec<WifiEntry>,
}

/// One BLE beacon (iBeacon) sighting.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BleBeacon {
    pub t_ns: TimeNs,
    pub uuid: String,
    pub major: u16,
    pub minor: u16,
    pub tx_power_dbm: f32,
    pub rssi_dbm: f32,
    /// The phone's own distance guess, if it gave one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distance_m: Option<f32>,
    pub mac: MacAddress,
}

/// A ground-truth position tapped by the surveyor (or placed by a simulator).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Waypoint {
    pub t_ns: TimeNs,
    pub x_m: f64,
    pub y_m: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub floor: Option<i32>,
}

/// The `/truth/waypoint` events of a log, in log order.
pub fn waypoints_of(events: &[SensorEvent]) -> Vec<Waypoint> {
    events.iter().filter_map(|e| if let SensorEvent::Waypoint(w) = e { Some(*w) } else { None }).collect()
}

/// The `/truth/pose` events of a log, in log order.
pub fn truth_poses_of(events: &[SensorEvent]) -> Vec<TruthPose> {
    events.iter().filter_map(|e| if let SensorEvent::TruthPose(p) = e { Some(*p) } else { None }).collect()
}

/// Dense ground truth from a simulator: torso position and walking heading, and optionally
/// the device orientation `world_from_device` as (w, x, y, z).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TruthPose {
    pub t_ns: TimeNs,
    pub x_m: f64,
    pub y_m: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub floor: Option<i32>,
    pub heading_world_rad: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world_from_device_wxyz: Option<[f64; 4]>,
}

/// A position estimate, as `locate` writes it and the SDK reports it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PositionEstimate {
    pub t_ns: TimeNs,
    pub x_m: f64,
    pub y_m: f64,
    /// The floor's ordinal ([`crate::venue`]), when the localizer knows a venue's floors.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub floor: Option<i32>,
    /// The probability (0 to 1) that `floor` is right.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub floor_probability: Option<f64>,
    /// Walking heading, counter-clockwise from east; NaN-free: `None` when unknown.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heading_world_rad: Option<f64>,
    /// Radius (m) around the position that holds the true position 68 % of the time (the
    /// meaning of Android's `Location.getAccuracy`).
    pub accuracy_m: f64,
    /// Confidence in [0, 1].
    pub confidence: f64,
    /// Whether the localizer has declared a fix: its position is known (a known start) or
    /// the cloud has gathered on one place ([`crate::phone::PhoneConfig::fix_confidence`]).
    /// Before that the estimate is only the likeliest place so far. Logs written before the
    /// field existed read as fixed.
    #[serde(default = "fixed_by_default")]
    pub fixed: bool,
}

fn fixed_by_default() -> bool {
    true
}

/// Any event a log, an importer or a simulator can produce.
#[derive(Debug, Clone, PartialEq)]
pub enum SensorEvent {
    Accel(Vec3Sample),
    Gyro(Vec3Sample),
    Mag(Vec3Sample),
    AccelUncalibrated(UncalibratedSample),
    GyroUncalibrated(UncalibratedSample),
    MagUncalibrated(UncalibratedSample),
    RotationVector(RotationVectorSample),
    Pressure(PressureSample),
    Wifi(WifiScan),
    Ble(BleBeacon),
    Waypoint(Waypoint),
    TruthPose(TruthPose),
    Estimate(PositionEstimate),
}

/// The stream an event belongs to; each stream is one log topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Stream {
    Accel,
    Gyro,
    Mag,
    AccelUncalibrated,
    GyroUncalibrated,
    MagUncalibrated,
    RotationVector,
    Pressure,
    Wifi,
    Ble,
    Waypoint,
    TruthPose,
    Estimate,
}

impl Stream {
    /// Every stream, in topic order.
    pub const ALL: [Stream; 13] = [
        Stream::Accel,
        Stream::Gyro,
        Stream::Mag,
        Stream::AccelUncalibrated,
        Stream::GyroUncalibrated,
        Stream::MagUncalibrated,
        Stream::RotationVector,
        Stream::Pressure,
        Stream::Wifi,
        Stream::Ble,
        Stream::Waypoint,
        Stream::TruthPose,
        Stream::Estimate,
    ];

    /// The log topic of this stream.
    pub const fn topic(self) -> &'static str {
        match self {
            Stream::Accel => "/imu/accel",
            Stream::Gyro => "/imu/gyro",
            Stream::Mag => "/imu/mag",
            Stream::AccelUncalibrated => "/imu/accel_uncalibrated",
            Stream::GyroUncalibrated => "/imu/gyro_uncalibrated",
            Stream::MagUncalibrated => "/imu/mag_uncalibrated",
            Stream::RotationVector => "/imu/rotation_vector",
            Stream::Pressure => "/pressure",
            Stream::Wifi => "/wifi/scan",
            Stream::Ble => "/ble/beacon",
            Stream::Waypoint => "/truth/waypoint",
            Stream::TruthPose => "/truth/pose",
            Stream::Estimate => "/estimate/pose",
        }
    }

    /// The stream of a topic name.
    pub fn from_topic(topic: &str) -> Option<Stream> {
        Stream::ALL.into_iter().find(|s| s.topic() == topic)
    }

    /// Position in [`Stream::ALL`].
    pub const fn index(self) -> usize {
        self as usize
    }

    /// How many streams a phone delivers continuously, at a rate: the IMU family and the
    /// barometer, `Stream::ALL[..CONTINUOUS]`.
    pub const CONTINUOUS: usize = Stream::Pressure as usize + 1;

    /// A stream a phone delivers continuously (see [`Stream::CONTINUOUS`]), as opposed to
    /// scans, sightings and annotations that come when they come.
    pub const fn is_continuous(self) -> bool {
        (self as usize) < Stream::CONTINUOUS
    }
}

/// Why an event is not acceptable to a filter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventError {
    /// A value is NaN or infinite.
    NonFinite,
    /// A value is outside the physically possible range for its unit (e.g. RSSI > 0 dBm).
    OutOfRange,
}

impl fmt::Display for EventError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EventError::NonFinite => f.write_str("value is NaN or infinite"),
            EventError::OutOfRange => f.write_str("value is outside its physical range"),
        }
    }
}

impl core::error::Error for EventError {}

fn finite(values: &[f32]) -> Result<(), EventError> {
    if values.iter().all(|v| v.is_finite()) { Ok(()) } else { Err(EventError::NonFinite) }
}

fn finite64(values: &[f64]) -> Result<(), EventError> {
    if values.iter().all(|v| v.is_finite()) { Ok(()) } else { Err(EventError::NonFinite) }
}

/// Seconds from `earlier` to `later`, without overflow for any pair of timestamps (a corrupt
/// log's i64::MIN and i64::MAX included).
#[inline]
pub fn dt_s(later: TimeNs, earlier: TimeNs) -> f64 {
    (later as i128 - earlier as i128) as f64 * 1e-9
}

impl SensorEvent {
    /// Event time.
    pub fn t_ns(&self) -> TimeNs {
        match self {
            SensorEvent::Accel(s) | SensorEvent::Gyro(s) | SensorEvent::Mag(s) => s.t_ns,
            SensorEvent::AccelUncalibrated(s)
            | SensorEvent::GyroUncalibrated(s)
            | SensorEvent::MagUncalibrated(s) => s.t_ns,
            SensorEvent::RotationVector(s) => s.t_ns,
            SensorEvent::Pressure(s) => s.t_ns,
            SensorEvent::Wifi(s) => s.t_ns,
            SensorEvent::Ble(s) => s.t_ns,
            SensorEvent::Waypoint(s) => s.t_ns,
            SensorEvent::TruthPose(s) => s.t_ns,
            SensorEvent::Estimate(s) => s.t_ns,
        }
    }

    /// Moves the event by `dt` ns (saturating), with its Wi-Fi entries' `last_seen` times:
    /// logs spliced one after another, a clock that restarted.
    pub fn shift_time(&mut self, dt: TimeNs) {
        let sh = |t: &mut TimeNs| *t = t.saturating_add(dt);
        match self {
            SensorEvent::Accel(s) | SensorEvent::Gyro(s) | SensorEvent::Mag(s) => sh(&mut s.t_ns),
            SensorEvent::AccelUncalibrated(s)
            | SensorEvent::GyroUncalibrated(s)
            | SensorEvent::MagUncalibrated(s) => sh(&mut s.t_ns),
            SensorEvent::RotationVector(s) => sh(&mut s.t_ns),
            SensorEvent::Pressure(s) => sh(&mut s.t_ns),
            SensorEvent::Wifi(s) => {
                sh(&mut s.t_ns);
                for e in &mut s.entries {
                    sh(&mut e.last_seen_ns);
                }
            }
            SensorEvent::Ble(s) => sh(&mut s.t_ns),
            SensorEvent::Waypoint(s) => sh(&mut s.t_ns),
            SensorEvent::TruthPose(s) => sh(&mut s.t_ns),
            SensorEvent::Estimate(s) => sh(&mut s.t_ns),
        }
    }

    /// The stream (topic) the event belongs to.
    pub fn stream(&self) -> Stream {
        match self {
            SensorEvent::Accel(_) => Stream::Accel,
            SensorEvent::Gyro(_) => Stream::Gyro,
            SensorEvent::Mag(_) => Stream::Mag,
            SensorEvent::AccelUncalibrated(_) => Stream::AccelUncalibrated,
            SensorEvent::GyroUncalibrated(_) => Stream::GyroUncalibrated,
            SensorEvent::MagUncalibrated(_) => Stream::MagUncalibrated,
            SensorEvent::RotationVector(_) => Stream::RotationVector,
            SensorEvent::Pressure(_) => Stream::Pressure,
            SensorEvent::Wifi(_) => Stream::Wifi,
            SensorEvent::Ble(_) => Stream::Ble,
            SensorEvent::Waypoint(_) => Stream::Waypoint,
            SensorEvent::TruthPose(_) => Stream::TruthPose,
            SensorEvent::Estimate(_) => Stream::Estimate,
        }
    }

    /// Checks that every value is finite and physically plausible. Filters call this before
    /// touching their state, so a bad sample is rejected without corrupting anything.
    pub fn validate(&self) -> Result<(), EventError> {
        match self {
            SensorEvent::Accel(s) | SensorEvent::Gyro(s) | SensorEvent::Mag(s) => finite(&[s.x, s.y, s.z]),
            SensorEvent::AccelUncalibrated(s)
            | SensorEvent::GyroUncalibrated(s)
            | SensorEvent::MagUncalibrated(s) => finite(&[s.x, s.y, s.z, s.bias_x, s.bias_y, s.bias_z]),
            SensorEvent::RotationVector(s) => {
                finite(&[s.x, s.y, s.z, s.w.unwrap_or(0.0)])?;
                let n2 = s.x * s.x + s.y * s.y + s.z * s.z + s.w.map_or(0.0, |w| w * w);
                // A unit quaternion (small rounding allowed).
                if n2 > 1.01 || (s.w.is_some() && n2 < 0.99) {
                    return Err(EventError::OutOfRange);
                }
                Ok(())
            }
            SensorEvent::Pressure(s) => {
                finite(&[s.hpa])?;
                if !(100.0..=1200.0).contains(&s.hpa) {
                    return Err(EventError::OutOfRange);
                }
                Ok(())
            }
            SensorEvent::Wifi(scan) => {
                for e in &scan.entries {
                    finite(&[e.rssi_dbm])?;
                    if !(-150.0..=20.0).contains(&e.rssi_dbm) || e.bssid.0 > MacAddress::MAX {
                        return Err(EventError::OutOfRange);
                    }
                }
                Ok(())
            }
            SensorEvent::Ble(b) => finite(&[b.rssi_dbm, b.tx_power_dbm, b.distance_m.unwrap_or(0.0)]),
            SensorEvent::Waypoint(w) => finite64(&[w.x_m, w.y_m]),
            SensorEvent::TruthPose(p) => {
                finite64(&[p.x_m, p.y_m, p.heading_world_rad])?;
                finite64(&p.world_from_device_wxyz.unwrap_or([0.0; 4]))
            }
            SensorEvent::Estimate(e) => {
                finite64(&[e.x_m, e.y_m, e.accuracy_m, e.confidence])?;
                finite64(&[e.heading_world_rad.unwrap_or(0.0)])
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mac_round_trips_and_rejects_garbage() {
        let m: MacAddress = "a8:0c:ca:03:9d:d7".parse().unwrap();
        assert_eq!(m.0, 0xa80c_ca03_9dd7);
        assert_eq!(alloc::format!("{m}"), "a8:0c:ca:03:9d:d7");
        assert_eq!("E0-78-A3-3D-B5-D6".parse::<MacAddress>().unwrap().0, 0xe078_a33d_b5d6);
        for bad in ["", "a8:0c:ca:03:9d", "a8:0c:ca:03:9d:d7:00", "zz:0c:ca:03:9d:d7", "a80:c:ca:03:9d:d7"] {
            assert!(bad.parse::<MacAddress>().is_err(), "{bad}");
        }
    }

    #[test]
    fn topics_are_unique_and_invertible() {
        for (i, s) in Stream::ALL.iter().enumerate() {
            assert_eq!(s.index(), i);
            assert_eq!(Stream::from_topic(s.topic()), Some(*s));
        }
        assert_eq!(Stream::from_topic("/nope"), None);
    }

    #[test]
    fn validate_rejects_non_finite_and_out_of_range() {
        let mut s = Vec3Sample { t_ns: 0, x: 0.0, y: 0.0, z: 9.81, accuracy: 3 };
        assert!(SensorEvent::Accel(s).validate().is_ok());
        s.y = f32::NAN;
        assert_eq!(SensorEvent::Accel(s).validate(), Err(EventError::NonFinite));
        s.y = f32::INFINITY;
        assert_eq!(SensorEvent::Gyro(s).validate(), Err(EventError::NonFinite));
        let scan = WifiScan {
            t_ns: 0,
            entries: alloc::vec![WifiEntry {
                bssid: MacAddress(1),
                ssid: String::new(),
                rssi_dbm: 30.0,
                freq_mhz: 2412,
                last_seen_ns: 0
            }],
        };
        assert_eq!(SensorEvent::Wifi(scan).validate(), Err(EventError::OutOfRange));
    }

    #[test]
    fn rotation_vector_reconstructs_w() {
        let r = RotationVectorSample { t_ns: 0, x: 0.0, y: 0.0, z: 0.6, w: None, accuracy: 3 };
        let q = r.quaternion_wxyz();
        assert!((q[0] - 0.8).abs() < 1e-6);
    }
}
