//! `PositioningSession`: a map bundle, the phone's sensor streams in, positions out.
//!
//! Thin over `lodestone_core::phone::venue::VenueLocalizer`: this module validates what the app
//! pushes (finite values, per-stream time order), counts what it refuses, and serialises
//! access from the sensor thread, the Wi-Fi receiver and the UI behind one mutex. Listeners are
//! called after the lock is released, so a listener may call back into the session.

use crate::error::LodestoneError;
use lodestone_core::event::{
    MacAddress, PositionEstimate, PressureSample, RotationVectorSample, SensorEvent, UncalibratedSample,
    Vec3Sample, WifiEntry, WifiScan,
};
use lodestone_core::geometry::Vec2;
use lodestone_core::phone::PhoneConfig;
use lodestone_core::phone::clock::SensorClock;
use lodestone_core::phone::ordered::OrderedLocalizer;
use lodestone_core::phone::venue::{VenueLocalizer, VenueMaps};
use lodestone_core::venue::Venue;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicI64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, OnceLock, Weak};

pub use lodestone_core::phone::WifiMode;

/// Which Wi-Fi scans the session uses (core's [`WifiMode`], mirrored for the bindings).
#[uniffi::remote(Enum)]
pub enum WifiMode {
    /// Every scan.
    All,
    /// At most 4 scans per 2 minutes, as Android 9+ allows a foreground app, each used only
    /// 10 s after the last one used (so the four spread over the walk).
    Throttled,
    /// Ignore Wi-Fi (odometry, walls and the magnetic map only).
    Off,
}

/// Settings of a session. `SessionConfig.default()` in Kotlin is [`session_config_default`].
#[derive(Debug, Clone, Copy, PartialEq, uniffi::Record)]
pub struct SessionConfig {
    /// Particles of the filter (1000 is the tested setting; cost is linear in it).
    pub particles: u32,
    /// Seed of every random draw: the same sensor data and seed give the same positions.
    pub seed: u64,
    pub wifi: WifiMode,
    /// Start without a known position: the first informative Wi-Fi scan seeds the filter.
    /// When false, positions start with [`PositioningSession::set_position`].
    pub global_start: bool,
}

/// The default settings: 1000 particles, seed 0, every Wi-Fi scan, start from `setPosition`.
#[uniffi::export]
pub fn session_config_default() -> SessionConfig {
    let d = PhoneConfig::default();
    SessionConfig { particles: d.particles as u32, seed: d.seed, wifi: WifiMode::All, global_start: false }
}

impl SessionConfig {
    fn to_core(self) -> Result<PhoneConfig, LodestoneError> {
        if self.particles == 0 || self.particles > 100_000 {
            return Err(LodestoneError::input(format!(
                "particles must be 1..=100000, not {}",
                self.particles
            )));
        }
        Ok(PhoneConfig {
            particles: self.particles as usize,
            seed: self.seed,
            wifi: self.wifi,
            global: self.global_start,
            ..PhoneConfig::default()
        })
    }
}

/// One access point of a Wi-Fi scan, as Android's `ScanResult` gives it.
#[derive(Debug, Clone, PartialEq, uniffi::Record)]
pub struct WifiReading {
    /// `aa:bb:cc:dd:ee:ff`.
    pub bssid: String,
    pub ssid: String,
    pub rssi_dbm: f32,
    pub frequency_mhz: u32,
    /// When the OS last saw the AP (ns, the sensors' clock): Android returns cached entries
    /// seconds old, and the RSSI belongs to this time.
    pub last_seen_ns: i64,
}

impl From<&WifiEntry> for WifiReading {
    fn from(e: &WifiEntry) -> Self {
        WifiReading {
            bssid: e.bssid.to_string(),
            ssid: e.ssid.clone(),
            rssi_dbm: e.rssi_dbm,
            frequency_mhz: e.freq_mhz,
            last_seen_ns: e.last_seen_ns,
        }
    }
}

/// One BLE beacon sighting (iBeacon fields, as Android's scan callback gives them).
#[derive(Debug, Clone, PartialEq, uniffi::Record)]
pub struct BleSighting {
    pub uuid: String,
    pub major: u16,
    pub minor: u16,
    pub tx_power_dbm: f32,
    pub rssi_dbm: f32,
    /// `aa:bb:cc:dd:ee:ff`.
    pub mac: String,
}

impl BleSighting {
    pub(crate) fn to_core(&self, t_ns: i64) -> Result<lodestone_core::event::BleBeacon, LodestoneError> {
        let mac = self
            .mac
            .parse::<MacAddress>()
            .map_err(|_| LodestoneError::input(format!("bad MAC {:?}", self.mac)))?;
        Ok(lodestone_core::event::BleBeacon {
            t_ns,
            uuid: self.uuid.clone(),
            major: self.major,
            minor: self.minor,
            tx_power_dbm: self.tx_power_dbm,
            rssi_dbm: self.rssi_dbm,
            distance_m: None,
            mac,
        })
    }
}

/// A position on the floor plan.
#[derive(Debug, Clone, PartialEq, uniffi::Record)]
pub struct Position {
    /// Time of the estimate (ns, the sensors' clock).
    pub t_ns: i64,
    /// Metres east / north in the frame of the floor's plan.
    pub x_m: f64,
    pub y_m: f64,
    /// The floor's ordinal (0 the ground floor, negative below; IMDF's `level.ordinal`) and
    /// name, and the probability that it is the floor.
    pub floor: Option<i32>,
    pub floor_name: Option<String>,
    pub floor_probability: Option<f64>,
    /// WGS84 latitude and longitude (degrees) of (x, y), when the map is georeferenced.
    pub latitude_deg: Option<f64>,
    pub longitude_deg: Option<f64>,
    /// Walking heading, radians counter-clockwise from east; `null` until known.
    pub heading_rad: Option<f64>,
    /// Radius (m) of the likely area around (x, y).
    pub accuracy_m: f64,
    /// 0..1: the share of the filter's belief behind this position.
    pub confidence: f64,
    /// The localizer has a fix: the position was set, or the filter has gathered on one place
    /// since a start without one. Before that the position is only the likeliest place so
    /// far; an app shows it as searching.
    pub fixed: bool,
}

impl From<PositionEstimate> for Position {
    /// An estimate as logged: its floor's ordinal, no name or WGS84 position.
    fn from(e: PositionEstimate) -> Self {
        Position {
            t_ns: e.t_ns,
            x_m: e.x_m,
            y_m: e.y_m,
            floor: e.floor,
            floor_name: None,
            floor_probability: e.floor_probability,
            latitude_deg: None,
            longitude_deg: None,
            heading_rad: e.heading_world_rad,
            accuracy_m: e.accuracy_m,
            confidence: e.confidence,
            fixed: e.fixed,
        }
    }
}

impl Position {
    /// The app's view of an estimate on `venue`: the floor's name and the WGS84 position.
    pub(crate) fn of(e: PositionEstimate, venue: &VenueMaps) -> Self {
        let floor = e.floor.and_then(|o| venue.floor_index(o)).map(|i| &venue.floors[i].info);
        let ll = floor.and_then(|f| f.georeference).map(|g| g.to_wgs84(Vec2::new(e.x_m, e.y_m)));
        Position {
            t_ns: e.t_ns,
            x_m: e.x_m,
            y_m: e.y_m,
            floor: e.floor,
            floor_name: floor.map(|f| f.name.clone()),
            floor_probability: e.floor_probability,
            latitude_deg: ll.map(|l| l.lat_deg),
            longitude_deg: ll.map(|l| l.lon_deg),
            heading_rad: e.heading_world_rad,
            accuracy_m: e.accuracy_m,
            confidence: e.confidence,
            fixed: e.fixed,
        }
    }
}

/// A floor of the session's map.
#[derive(Debug, Clone, PartialEq, uniffi::Record)]
pub struct Floor {
    /// 0 the ground floor, negative below it (IMDF's `level.ordinal`).
    pub ordinal: i32,
    pub name: String,
    /// Height above the venue's reference (m), when the map knows it.
    pub elevation_m: Option<f64>,
}

/// What the session accepted and refused, and what its filter did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, uniffi::Record)]
pub struct SessionStats {
    pub events_accepted: u64,
    /// NaN or infinite values.
    pub rejected_non_finite: u64,
    /// A timestamp before the previous one of the same stream.
    pub rejected_out_of_order: u64,
    /// Wi-Fi entries with an unreadable BSSID.
    pub rejected_bad_bssid: u64,
    pub steps: u64,
    pub wifi_scans_used: u64,
    /// Entries of BSSIDs the map does not know.
    pub unknown_bssids: u64,
    /// Times every particle died (walls) and the filter restarted around its last estimate.
    pub recoveries: u64,
    /// Times a sensor stream's clock (IMU or barometer) jumped back by more than 5 s (a reboot,
    /// a clock reset): the session continues where it was (particles, heading), on the new
    /// clock; positions are reported on the new clock. A Wi-Fi scan or beacon older than the
    /// previous one is refused instead.
    pub clock_resets: u64,
    /// Non-empty Wi-Fi scans with no BSSID the map knows.
    pub scans_without_mapped_bssid: u64,
    /// The last 5 or more non-empty scans had no BSSID the map knows: the map is probably of
    /// another floor or building. Positions continue from odometry, walls and the magnetic map.
    pub wrong_map_suspected: bool,
    /// Samples held by the time-ordering stage now (bounded: at most 16384).
    pub buffered: u64,
}

/// Receives each new position (implemented in Kotlin / Swift / Python).
#[uniffi::export(with_foreign)]
pub trait PositionListener: Send + Sync {
    fn on_position(&self, position: Position);
}

/// Sensor ids of [`PositioningSession::push_imu_batch`] and of the JNI batch path, with the
/// floats per sample.
pub(crate) mod sensor {
    pub const ACCELEROMETER: i32 = 1;
    pub const GYROSCOPE: i32 = 2;
    pub const MAGNETOMETER: i32 = 3;
    pub const MAGNETOMETER_UNCALIBRATED: i32 = 4;
    pub const GYROSCOPE_UNCALIBRATED: i32 = 5;
    pub const PRESSURE: i32 = 6;
    /// Android's rotation vector: x, y, z, w (NaN when the device gives no w).
    pub const ROTATION_VECTOR: i32 = 7;

    /// Values per sample, `None` for an unknown id.
    pub fn stride(id: i32) -> Option<usize> {
        match id {
            ACCELEROMETER | GYROSCOPE | MAGNETOMETER => Some(3),
            MAGNETOMETER_UNCALIBRATED | GYROSCOPE_UNCALIBRATED => Some(6),
            PRESSURE => Some(1),
            ROTATION_VECTOR => Some(4),
            _ => None,
        }
    }
}

/// Floats per sample of a sensor id (`None`: unknown id).
pub(crate) fn sensor_stride(id: i32) -> Option<usize> {
    sensor::stride(id)
}

/// Consecutive scans without a mapped BSSID that make the map suspect.
const WRONG_MAP_SCANS: u64 = 5;

struct State {
    loc: OrderedLocalizer,
    venue: Arc<VenueMaps>,
    cfg: PhoneConfig,
    /// Per-stream time order and clock resets: the app's clock to the filter's.
    clock: SensorClock,
    stats: SessionStats,
    /// Consecutive non-empty scans without a mapped BSSID.
    unmapped_run: u64,
    stopped: bool,
}

impl State {
    fn fresh(&mut self) {
        self.loc = ordered(VenueLocalizer::new(Arc::clone(&self.venue), self.cfg));
        self.clock = SensorClock::default();
        self.unmapped_run = 0;
    }

    /// Feeds one event after the session's own checks; returns the positions it let through
    /// (the ordering stage releases samples in time order across sensors).
    fn push(&mut self, ev: SensorEvent) -> Result<Vec<Position>, LodestoneError> {
        if self.stopped {
            return Err(LodestoneError::Stopped);
        }
        if let Err(e) = ev.validate() {
            self.stats.rejected_non_finite += 1;
            return Err(e.into());
        }
        // The app's clock → the filter's (continuous across clock resets).
        let mut ev = ev;
        let resets = self.clock.resets();
        if let Err(e) = self.clock.admit(&mut ev) {
            self.stats.rejected_out_of_order += 1;
            return Err(LodestoneError::input(e.to_string()));
        }
        self.stats.clock_resets += self.clock.resets() - resets;
        if let SensorEvent::Wifi(scan) = &ev {
            self.check_map(scan);
        }
        self.stats.events_accepted += 1;
        let out = self.loc.push(ev);
        Ok(self.to_app(out))
    }

    /// The filter's estimates on the app's clock (each by the clock epoch it falls in).
    fn to_app(&self, es: Vec<PositionEstimate>) -> Vec<Position> {
        es.into_iter().map(|e| self.position(e)).collect()
    }

    fn position(&self, e: PositionEstimate) -> Position {
        Position::of(self.clock.to_caller(e), &self.venue)
    }

    /// Counts scans that share no BSSID with the map; five in a row make the map suspect.
    fn check_map(&mut self, scan: &WifiScan) {
        let floors = &self.venue.floors;
        if scan.entries.is_empty() || floors.iter().all(|f| f.maps.wifi.fields().is_empty()) {
            return;
        }
        if scan.entries.iter().any(|e| floors.iter().any(|f| f.maps.wifi.index_of(e.bssid).is_some())) {
            self.unmapped_run = 0;
        } else {
            self.unmapped_run += 1;
            self.stats.scans_without_mapped_bssid += 1;
        }
        self.stats.wrong_map_suspected = self.unmapped_run >= WRONG_MAP_SCANS;
    }
}

impl State {
    /// The index of the floor with `ordinal`, or a typed error naming the floors.
    fn floor_index(&self, ordinal: i32) -> Result<usize, LodestoneError> {
        self.venue.floor_index(ordinal).ok_or_else(|| {
            let have: Vec<String> =
                self.venue.floors.iter().map(|f| format!("{} ({})", f.info.ordinal, f.info.name)).collect();
            LodestoneError::input(format!("the map has no floor {ordinal}; it has {}", have.join(", ")))
        })
    }
}

impl PositioningSession {
    /// A start at (x, y) on floor `floor` (ordinal; `None`: the likeliest floor's frame, the
    /// floor unknown when there are several).
    fn start(
        &self,
        t_ns: i64,
        floor: Option<i32>,
        x_m: f64,
        y_m: f64,
        accuracy_m: f64,
    ) -> Result<Vec<Position>, LodestoneError> {
        let (index, known) = {
            let st = self.core.lock();
            match floor {
                Some(o) => (st.floor_index(o)?, true),
                None => (st.loc.localizer().floor().unwrap_or(0), st.venue.floors.len() == 1),
            }
        };
        self.start_at(t_ns, index, known, x_m, y_m, accuracy_m)
    }

    /// A start at (x, y) in the frame of floor `index`, on it when `known`.
    fn start_at(
        &self,
        t_ns: i64,
        index: usize,
        known: bool,
        x_m: f64,
        y_m: f64,
        accuracy_m: f64,
    ) -> Result<Vec<Position>, LodestoneError> {
        if !(x_m.is_finite() && y_m.is_finite() && accuracy_m.is_finite() && accuracy_m > 0.0) {
            return Err(LodestoneError::input("position and a positive accuracy must be finite"));
        }
        let mut st = self.core.lock();
        if st.stopped {
            return Err(LodestoneError::Stopped);
        }
        // Metres of this floor plan: far outside it is another frame or unit (degrees,
        // millimetres, another floor's origin).
        let b = st.venue.floors[index].maps.plan.bounds();
        let size = (b.max.x - b.min.x).max(b.max.y - b.min.y);
        let margin = size.max(50.0);
        let outside = x_m < b.min.x - margin
            || x_m > b.max.x + margin
            || y_m < b.min.y - margin
            || y_m > b.max.y + margin;
        if outside || accuracy_m > 2.0 * margin + size {
            return Err(LodestoneError::input(format!(
                "position ({x_m}, {y_m}) ± {accuracy_m} m is far outside the floor plan \
                 ({:.0}..{:.0}, {:.0}..{:.0} m): wrong units or another plan's frame?",
                b.min.x, b.max.x, b.min.y, b.max.y
            )));
        }
        let t = st.clock.to_filter(t_ns);
        let es = st.loc.set_position(t, index, Vec2::new(x_m, y_m), accuracy_m, known);
        Ok(st.to_app(es))
    }
}

fn ordered(loc: VenueLocalizer) -> OrderedLocalizer {
    OrderedLocalizer::new(loc, OrderedLocalizer::DEFAULT_HOLD_NS)
}

/// Shared by the session object and the native-handle registry.
pub(crate) struct SessionCore {
    state: Mutex<State>,
    listener: Mutex<Option<Arc<dyn PositionListener>>>,
}

impl SessionCore {
    fn lock(&self) -> MutexGuard<'_, State> {
        // A panic inside a push (a bug) poisons the mutex; the state is still consistent
        // enough to read and the next push proceeds, rather than every later call failing.
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn notify(&self, ps: Vec<Position>) {
        if ps.is_empty() {
            return;
        }
        let l = self.listener.lock().unwrap_or_else(|e| e.into_inner()).clone();
        if let Some(l) = l {
            for p in ps {
                l.on_position(p);
            }
        }
    }

    /// One batch of one sensor: `timestamps_ns[i]` and `values[i*stride..]`. Valid samples are
    /// used even when others are refused; the first refusal is returned after the batch.
    pub(crate) fn push_batch(&self, sensor: i32, ts: &[i64], values: &[f32]) -> Result<u32, LodestoneError> {
        let stride = sensor::stride(sensor)
            .ok_or_else(|| LodestoneError::input(format!("unknown sensor id {sensor}")))?;
        if values.len() != ts.len() * stride {
            return Err(LodestoneError::input(format!(
                "{} timestamps need {} values for sensor {sensor}, got {}",
                ts.len(),
                ts.len() * stride,
                values.len()
            )));
        }
        let mut released = Vec::new();
        let mut first_err = None;
        let mut accepted = 0u32;
        {
            let mut st = self.lock();
            for (i, &t) in ts.iter().enumerate() {
                let v = &values[i * stride..(i + 1) * stride];
                match st.push(batch_event(sensor, t, v)) {
                    Ok(p) => {
                        accepted += 1;
                        released.extend(p);
                    }
                    Err(e) => {
                        first_err.get_or_insert(e);
                    }
                }
            }
        }
        self.notify(released);
        match first_err {
            Some(LodestoneError::InvalidInput { reason }) => Err(LodestoneError::InvalidInput {
                reason: format!(
                    "{} of {} samples refused; first: {reason}",
                    ts.len() - accepted as usize,
                    ts.len()
                ),
            }),
            Some(e) => Err(e),
            None => Ok(accepted),
        }
    }

    fn push_one(&self, ev: SensorEvent) -> Result<(), LodestoneError> {
        let p = self.lock().push(ev)?;
        self.notify(p);
        Ok(())
    }
}

fn v3(t: i64, v: &[f32]) -> Vec3Sample {
    Vec3Sample { t_ns: t, x: v[0], y: v[1], z: v[2], accuracy: 3 }
}

fn unc(t: i64, v: &[f32]) -> UncalibratedSample {
    UncalibratedSample {
        t_ns: t,
        x: v[0],
        y: v[1],
        z: v[2],
        bias_x: v[3],
        bias_y: v[4],
        bias_z: v[5],
        accuracy: 3,
    }
}

/// A rotation vector sample (w `None` when the device gives none).
pub(crate) fn rotation_vector(t: i64, x: f32, y: f32, z: f32, w: Option<f32>) -> SensorEvent {
    SensorEvent::RotationVector(RotationVectorSample { t_ns: t, x, y, z, w, accuracy: 3 })
}

/// The event of one batch sample (`v` has the sensor's stride).
fn batch_event(sensor: i32, t: i64, v: &[f32]) -> SensorEvent {
    match sensor {
        // A batch sample's w is NaN when the device gives none.
        sensor::ROTATION_VECTOR => rotation_vector(t, v[0], v[1], v[2], Some(v[3]).filter(|w| !w.is_nan())),
        sensor::ACCELEROMETER => SensorEvent::Accel(v3(t, v)),
        sensor::GYROSCOPE => SensorEvent::Gyro(v3(t, v)),
        sensor::MAGNETOMETER => SensorEvent::Mag(v3(t, v)),
        sensor::MAGNETOMETER_UNCALIBRATED => SensorEvent::MagUncalibrated(unc(t, v)),
        sensor::GYROSCOPE_UNCALIBRATED => SensorEvent::GyroUncalibrated(unc(t, v)),
        _ => SensorEvent::Pressure(PressureSample { t_ns: t, hpa: v[0] }),
    }
}

/// Live sessions by native handle: weak, so a handle never keeps a closed session alive and a
/// stale or forged one resolves to nothing.
fn registry() -> &'static Mutex<BTreeMap<i64, Weak<SessionCore>>> {
    static R: OnceLock<Mutex<BTreeMap<i64, Weak<SessionCore>>>> = OnceLock::new();
    R.get_or_init(|| Mutex::new(BTreeMap::new()))
}

static NEXT_HANDLE: AtomicI64 = AtomicI64::new(1);

/// The live session behind `handle`.
pub(crate) fn resolve(handle: i64) -> Result<Arc<SessionCore>, LodestoneError> {
    registry()
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .get(&handle)
        .and_then(Weak::upgrade)
        .ok_or(LodestoneError::StaleHandle { handle })
}

/// A positioning session on a map: one floor's or a venue's. Thread-safe: push from the sensor thread while
/// the UI thread reads [`estimate`](Self::estimate).
#[derive(uniffi::Object)]
pub struct PositioningSession {
    core: Arc<SessionCore>,
    handle: i64,
}

impl std::fmt::Debug for PositioningSession {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PositioningSession").field("handle", &self.handle).finish_non_exhaustive()
    }
}

#[uniffi::export]
impl PositioningSession {
    /// Opens a session on a map bundle (`.lsmap` bytes, as `lodestone map build` writes them).
    #[uniffi::constructor]
    pub fn new(map_bundle: Vec<u8>, config: SessionConfig) -> Result<Arc<Self>, LodestoneError> {
        let cfg = config.to_core()?;
        let venue = Arc::new(VenueMaps::from_venue(Venue::decode(&map_bundle)?));
        let loc = ordered(VenueLocalizer::new(Arc::clone(&venue), cfg));
        let state = State {
            loc,
            venue,
            cfg,
            clock: SensorClock::default(),
            stats: SessionStats::default(),
            unmapped_run: 0,
            stopped: false,
        };
        let core = Arc::new(SessionCore { state: Mutex::new(state), listener: Mutex::new(None) });
        let handle = NEXT_HANDLE.fetch_add(1, Ordering::Relaxed);
        registry().lock().unwrap_or_else(|p| p.into_inner()).insert(handle, Arc::downgrade(&core));
        Ok(Arc::new(PositioningSession { core, handle }))
    }

    /// Accelerometer sample (m/s², device frame, gravity included), `TYPE_ACCELEROMETER`.
    pub fn push_accelerometer(&self, t_ns: i64, x: f32, y: f32, z: f32) -> Result<(), LodestoneError> {
        self.core.push_one(SensorEvent::Accel(v3(t_ns, &[x, y, z])))
    }

    /// Gyroscope sample (rad/s), `TYPE_GYROSCOPE`.
    pub fn push_gyroscope(&self, t_ns: i64, x: f32, y: f32, z: f32) -> Result<(), LodestoneError> {
        self.core.push_one(SensorEvent::Gyro(v3(t_ns, &[x, y, z])))
    }

    /// Calibrated magnetometer sample (µT), `TYPE_MAGNETIC_FIELD`.
    pub fn push_magnetometer(&self, t_ns: i64, x: f32, y: f32, z: f32) -> Result<(), LodestoneError> {
        self.core.push_one(SensorEvent::Mag(v3(t_ns, &[x, y, z])))
    }

    /// Uncalibrated magnetometer sample with the OS's hard-iron estimate (µT),
    /// `TYPE_MAGNETIC_FIELD_UNCALIBRATED`.
    #[allow(clippy::too_many_arguments)]
    pub fn push_magnetometer_uncalibrated(
        &self,
        t_ns: i64,
        x: f32,
        y: f32,
        z: f32,
        bias_x: f32,
        bias_y: f32,
        bias_z: f32,
    ) -> Result<(), LodestoneError> {
        self.core.push_one(SensorEvent::MagUncalibrated(unc(t_ns, &[x, y, z, bias_x, bias_y, bias_z])))
    }

    /// Android's rotation vector (`TYPE_ROTATION_VECTOR`: x, y, z, and w when the device gives
    /// it): the OS heading the odometry checks its own heading against.
    pub fn push_rotation_vector(
        &self,
        t_ns: i64,
        x: f32,
        y: f32,
        z: f32,
        w: Option<f32>,
    ) -> Result<(), LodestoneError> {
        self.core.push_one(rotation_vector(t_ns, x, y, z, w))
    }

    /// Barometer sample (hPa), `TYPE_PRESSURE`: on a venue with connectors, the height change
    /// through stairs, escalators and lifts decides the floor (relative pressure only).
    pub fn push_pressure(&self, t_ns: i64, hpa: f32) -> Result<(), LodestoneError> {
        self.core.push_one(SensorEvent::Pressure(PressureSample { t_ns, hpa }))
    }

    /// A BLE beacon sighting. Accepted, validated and recorded in order; the maps do not
    /// use beacons yet, so it does not move the position.
    pub fn push_ble(&self, t_ns: i64, sighting: BleSighting) -> Result<(), LodestoneError> {
        self.core.push_one(SensorEvent::Ble(sighting.to_core(t_ns)?))
    }

    /// A batch of one sensor's samples (see `NativeSensors` for the ids): the same code as the
    /// JNI fast path, for bindings without it (Python, Swift). Returns the samples used.
    pub fn push_imu_batch(
        &self,
        sensor: i32,
        timestamps_ns: Vec<i64>,
        values: Vec<f32>,
    ) -> Result<u32, LodestoneError> {
        self.core.push_batch(sensor, &timestamps_ns, &values)
    }

    /// A completed Wi-Fi scan at `t_ns`. Entries with an unreadable BSSID are skipped (counted);
    /// the rest is used.
    pub fn push_wifi_scan(&self, t_ns: i64, entries: Vec<WifiReading>) -> Result<(), LodestoneError> {
        let mut bad = 0u64;
        let entries: Vec<WifiEntry> = entries
            .into_iter()
            .filter_map(|e| match e.bssid.parse::<MacAddress>() {
                Ok(bssid) => Some(WifiEntry {
                    bssid,
                    ssid: e.ssid,
                    rssi_dbm: e.rssi_dbm,
                    freq_mhz: e.frequency_mhz,
                    last_seen_ns: e.last_seen_ns,
                }),
                Err(_) => {
                    bad += 1;
                    None
                }
            })
            .collect();
        self.core.lock().stats.rejected_bad_bssid += bad;
        self.core.push_one(SensorEvent::Wifi(WifiScan { t_ns, entries }))
    }

    /// Starts (or restarts) tracking at a known position: a user's tap on the map or an
    /// external fix, `accuracy_m` its radius, in metres of the plan of the likeliest floor (the
    /// only one of a single-floor map). With one floor the floor is known; with several, the
    /// walker may be on any floor whose plan holds that place (the same longitude and
    /// latitude) and the Wi-Fi scans decide. Applied in time order with the samples: the first
    /// position follows once the sensors have reached `t_ns` (or [`flush`](Self::flush)).
    pub fn set_position(&self, t_ns: i64, x_m: f64, y_m: f64, accuracy_m: f64) -> Result<(), LodestoneError> {
        let ps = self.start(t_ns, None, x_m, y_m, accuracy_m)?;
        self.core.notify(ps);
        Ok(())
    }

    /// [`set_position`](Self::set_position) on a known floor (`floor`: its ordinal), in metres
    /// of that floor's plan.
    pub fn set_position_on_floor(
        &self,
        t_ns: i64,
        floor: i32,
        x_m: f64,
        y_m: f64,
        accuracy_m: f64,
    ) -> Result<(), LodestoneError> {
        let ps = self.start(t_ns, Some(floor), x_m, y_m, accuracy_m)?;
        self.core.notify(ps);
        Ok(())
    }

    /// [`set_position`](Self::set_position) at a WGS84 place (degrees; a GNSS fix at the
    /// entrance), on floor `floor` (its ordinal) or, with `null`, on any floor whose plan holds
    /// it. Needs a georeferenced map.
    pub fn set_position_wgs84(
        &self,
        t_ns: i64,
        latitude_deg: f64,
        longitude_deg: f64,
        accuracy_m: f64,
        floor: Option<i32>,
    ) -> Result<(), LodestoneError> {
        if !((-90.0..=90.0).contains(&latitude_deg) && (-180.0..=180.0).contains(&longitude_deg)) {
            return Err(LodestoneError::input(format!(
                "latitude {latitude_deg}° / longitude {longitude_deg}° are not on the globe"
            )));
        }
        let (index, p) = {
            let st = self.core.lock();
            let index = match floor {
                Some(o) => st.floor_index(o)?,
                None => 0,
            };
            let g = st.venue.floors[index].info.georeference.ok_or_else(|| {
                LodestoneError::input("the map has no georeference: give the position in the plan's metres")
            })?;
            let ll = lodestone_core::venue::LonLat { lon_deg: longitude_deg, lat_deg: latitude_deg };
            let p = g
                .to_floor(ll)
                .ok_or_else(|| LodestoneError::input("the map's georeference is degenerate"))?;
            (index, p)
        };
        let ps = self.start_at(t_ns, index, floor.is_some(), p.x, p.y, accuracy_m)?;
        self.core.notify(ps);
        Ok(())
    }
    /// Processes every sample still held by the time-ordering stage (samples of different
    /// sensors are held until all have reached the same time, at most 2 s of sensor time):
    /// call it when the data stops, e.g. at the end of a replay or when the app pauses.
    pub fn flush(&self) {
        let ps: Vec<Position> = {
            let mut st = self.core.lock();
            let es = st.loc.flush();
            st.to_app(es)
        };
        self.core.notify(ps);
    }

    /// The latest position, `null` before the first.
    pub fn estimate(&self) -> Option<Position> {
        let st = self.core.lock();
        st.loc.localizer().estimate().map(|e| st.position(e))
    }

    /// Receives every new position from now on (on the thread that pushed the data); `null`
    /// removes it. Ignored once stopped.
    pub fn set_listener(&self, listener: Option<Arc<dyn PositionListener>>) {
        // Under the state lock, so that a concurrent `stop` cannot be overtaken.
        let st = self.core.lock();
        if !st.stopped {
            *self.core.listener.lock().unwrap_or_else(|e| e.into_inner()) = listener;
        }
    }

    /// Forgets everything pushed: the session is as new (same map and settings). No effect
    /// once stopped.
    pub fn reset(&self) {
        let mut st = self.core.lock();
        if !st.stopped {
            st.fresh();
        }
    }

    /// Stops the session for good: the filter's memory is freed, every later push or
    /// `setPosition` is a `Stopped` error, `estimate` is `null`, `flush` and `reset` do nothing,
    /// the listener is dropped and the native handle stops resolving. Safe to call from any
    /// thread, concurrently with pushes, and more than once. (Kotlin's `close()` frees the
    /// object itself; calls after that throw `IllegalStateException` in the bindings.)
    pub fn stop(&self) {
        registry().lock().unwrap_or_else(|p| p.into_inner()).remove(&self.handle);
        let mut st = self.core.lock();
        if !st.stopped {
            st.fresh();
            st.stopped = true;
        }
        *self.core.listener.lock().unwrap_or_else(|e| e.into_inner()) = None;
    }

    /// Counters of accepted and refused input and of the filter's work.
    pub fn stats(&self) -> SessionStats {
        let st = self.core.lock();
        let p = st.loc.localizer().stats();
        SessionStats {
            steps: p.steps,
            wifi_scans_used: p.scans_used,
            unknown_bssids: p.unknown_bssids,
            recoveries: p.recoveries,
            buffered: st.loc.buffered() as u64,
            ..st.stats
        }
    }

    /// The map's floors, in ascending ordinal (one for a single-floor map).
    pub fn floors(&self) -> Vec<Floor> {
        let st = self.core.lock();
        st.venue
            .floors
            .iter()
            .map(|f| Floor {
                ordinal: f.info.ordinal,
                name: f.info.name.clone(),
                elevation_m: f.info.elevation_m,
            })
            .collect()
    }

    /// The venue's id and map version, as the map bundle carries them.
    pub fn venue_id(&self) -> String {
        self.core.lock().venue.id.clone()
    }

    pub fn map_version(&self) -> u64 {
        self.core.lock().venue.map_version
    }

    /// Opaque id of this session for `NativeSensors.pushImuBatch` (the JNI fast path). It stops
    /// resolving when the session is closed.
    pub fn native_handle(&self) -> i64 {
        self.handle
    }
}

impl Drop for PositioningSession {
    fn drop(&mut self) {
        registry().lock().unwrap_or_else(|p| p.into_inner()).remove(&self.handle);
    }
}
