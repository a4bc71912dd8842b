//! The bodies of the `fuzz/` targets (cargo-fuzz, nightly; `scripts/fuzz.sh`), here so that the
//! normal test suite replays every input that ever crashed one (`fuzz/regressions/<target>/`,
//! `ffi/tests/fuzz_regressions.rs`). Each takes arbitrary bytes and must not panic; the
//! assertions inside are properties of accepted input.

use crate::session::{PositioningSession, SessionConfig, WifiReading, session_config_default};
use std::sync::OnceLock;

/// The ILC text trace parser.
pub fn ilc_trace(data: &[u8]) {
    if let Ok(trace) = lodestone_core::ilc::parse_trace(std::io::Cursor::new(data), "fuzz", "fuzz.txt") {
        let _ = trace.stats.problems();
        let _ = trace.waypoints();
        let _ = trace.log_meta();
    }
}

/// The ILC floor reader: `floor_info.json`, a NUL byte, `geojson_map.json`.
pub fn ilc_floor(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let (info, map) = text.split_once('\0').unwrap_or((&text, ""));
    let _ = lodestone_core::ilc::parse_floor(info, map, "fuzz".into(), std::path::Path::new("fuzz"));
}

/// The MCAP log reader: every message up to the damage, then a typed error.
pub fn mcap_log(data: &[u8]) {
    let mut r = lodestone_core::log::LogReader::with_len(std::io::Cursor::new(data), Some(data.len() as u64));
    for ev in r.by_ref().take(100_000).flatten() {
        let _ = ev.validate();
    }
    let _ = r.meta();
}

/// The GeoJSON floor-plan reader; a plan it accepts answers wall queries and reads back from
/// what it writes.
pub fn geojson_plan(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(plan) = lodestone_core::geojson::floorplan_from_geojson(text) {
        let b = plan.bounds();
        let _ = plan.check_move(b.min, b.max);
        let _ = plan.is_inside(b.min);
        let _ = plan.nearest_wall(b.max, None);
        let again = lodestone_core::geojson::floorplan_to_geojson(&plan).to_string();
        assert!(
            lodestone_core::geojson::floorplan_from_geojson(&again).is_ok(),
            "a written plan must read back"
        );
    }
}

/// The map-bundle decoder, single floors and venues; a bundle it accepts opens a session that
/// runs, a venue it accepts moves points between its floors finitely. A first byte of 1 (2)
/// frames the rest as an uncompressed single-floor (venue) payload with a valid checksum, so
/// that the section decoders behind the checksum get fuzzed too; anything else is a bundle
/// file as is.
pub fn map_bundle(data: &[u8]) {
    use lodestone_core::bundle::MapBundle;
    use lodestone_core::venue::Venue;
    let framed;
    let data = match data.split_first() {
        Some((&v @ (1 | 2), payload)) => {
            framed = MapBundle::frame_uncompressed(v as u16, payload);
            &framed[..]
        }
        _ => data,
    };
    if MapBundle::decode(data).is_ok() {
        let cfg = SessionConfig { particles: 50, ..session_config_default() };
        let s = PositioningSession::new(data.to_vec(), cfg).expect("a decodable bundle opens a session");
        let _ = s.set_position(1_000_000_000, 1.0, 1.0, 1.0);
        let _ = s.push_accelerometer(1_010_000_000, 0.0, 0.0, 9.8);
        s.flush();
        finite(s.estimate());
    }
    if let Ok(v) = Venue::decode(data) {
        let b = v.floors[0].map.plan.bounds();
        for i in 0..v.floors.len() {
            for j in 0..v.floors.len() {
                if let Some(p) = v.transfer(i, j, b.max) {
                    assert!(p.is_finite(), "a venue moved a point to {p:?}");
                }
            }
        }
    }
}

fn finite(p: Option<crate::Position>) {
    if let Some(p) = p {
        assert!(p.x_m.is_finite() && p.y_m.is_finite() && p.accuracy_m.is_finite(), "{p:?}");
    }
}

/// Reads fields off the fuzzer's bytes (zeros once they run out).
struct Bytes<'a>(&'a [u8]);

impl Bytes<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut b = [0u8; N];
        let n = N.min(self.0.len());
        b[..n].copy_from_slice(&self.0[..n]);
        self.0 = &self.0[n..];
        b
    }
    fn u8(&mut self) -> u8 {
        self.take::<1>()[0]
    }
    fn i64(&mut self) -> i64 {
        i64::from_le_bytes(self.take())
    }
    fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.take())
    }
    fn f64(&mut self) -> f64 {
        f64::from_le_bytes(self.take())
    }
    /// A time near the previous one most of the time (so the filter gets to work), anything
    /// otherwise.
    fn time(&mut self, clock: &mut i64) -> i64 {
        match self.u8() % 4 {
            0 => self.i64(),
            _ => {
                *clock = clock.saturating_add(self.u8() as i64 * 2_000_000);
                *clock
            }
        }
    }
    fn empty(&self) -> bool {
        self.0.is_empty()
    }
}

fn office() -> &'static (Vec<u8>, Vec<String>) {
    static B: OnceLock<(Vec<u8>, Vec<String>)> = OnceLock::new();
    B.get_or_init(|| {
        let b = crate::soak::office_bundle().expect("office map");
        let m = lodestone_core::bundle::MapBundle::decode(&b).expect("office map decodes");
        let bssids = m.wifi.fields().iter().map(|f| f.bssid.to_string()).collect();
        (b, bssids)
    })
}

/// The SDK push API under an arbitrary sequence of calls decoded from the bytes (any
/// timestamps, values, BSSIDs, batch shapes, stops, resets) on a session over the simulated
/// office: no call may panic, every position is finite.
pub fn sdk_push(data: &[u8]) {
    let (bundle, bssids) = office();
    let s =
        PositioningSession::new(bundle.clone(), SessionConfig { particles: 64, ..session_config_default() })
            .expect("office session");
    let mut b = Bytes(data);
    let mut clock = 1_000_000_000i64;
    let mut ops = 0;
    while !b.empty() && ops < 512 {
        ops += 1;
        let _ = match b.u8() % 14 {
            0 => s.push_accelerometer(b.time(&mut clock), b.f32(), b.f32(), b.f32()),
            1 => s.push_gyroscope(b.time(&mut clock), b.f32(), b.f32(), b.f32()),
            2 => s.push_magnetometer(b.time(&mut clock), b.f32(), b.f32(), b.f32()),
            3 => s.push_magnetometer_uncalibrated(
                b.time(&mut clock),
                b.f32(),
                b.f32(),
                b.f32(),
                b.f32(),
                b.f32(),
                b.f32(),
            ),
            4 => s.push_pressure(b.time(&mut clock), b.f32()),
            5 => {
                // A batch of any shape: sensor id, counts of timestamps and values.
                let id = b.u8() as i32 % 8;
                let (nt, nv) = (b.u8() as usize % 40, b.u8() as usize % 130);
                let ts: Vec<i64> = (0..nt).map(|_| b.time(&mut clock)).collect();
                let vs: Vec<f32> = (0..nv).map(|_| b.f32()).collect();
                s.push_imu_batch(id, ts, vs).map(|_| ())
            }
            6 => {
                // A regular walking-like batch of one IMU sensor.
                let id = 1 + (b.u8() % 3) as i32;
                let n = b.u8() as usize % 100;
                let ts: Vec<i64> = (0..n)
                    .map(|_| {
                        clock = clock.saturating_add(20_000_000);
                        clock
                    })
                    .collect();
                let phase = b.f32();
                let vs: Vec<f32> = (0..n * 3)
                    .map(|k| if k % 3 == 2 { 9.8 + (k as f32 * 0.4 + phase).sin() * 2.0 } else { 0.1 })
                    .collect();
                s.push_imu_batch(id, ts, vs).map(|_| ())
            }
            7 => {
                let t = b.time(&mut clock);
                let n = b.u8() as usize % 20;
                let es = (0..n)
                    .map(|_| WifiReading {
                        bssid: match b.u8() % 3 {
                            0 => String::from_utf8_lossy(&b.take::<17>()).into_owned(),
                            _ if !bssids.is_empty() => bssids[b.u8() as usize % bssids.len()].clone(),
                            _ => "00:11:22:33:44:55".into(),
                        },
                        ssid: String::new(),
                        rssi_dbm: b.f32(),
                        frequency_mhz: b.u8() as u32 * 30,
                        last_seen_ns: if b.u8() % 2 == 0 { t } else { b.i64() },
                    })
                    .collect();
                s.push_wifi_scan(t, es)
            }
            8 => s.set_position(b.time(&mut clock), b.f64(), b.f64(), b.f64()),
            9 => s.set_position(b.time(&mut clock), (b.u8() % 40) as f64, (b.u8() % 25) as f64, 1.0),
            10 => {
                s.flush();
                Ok(())
            }
            11 => {
                if b.u8() % 8 == 0 {
                    s.reset();
                }
                Ok(())
            }
            12 => {
                if b.u8() % 16 == 0 {
                    s.stop();
                }
                Ok(())
            }
            _ => {
                finite(s.estimate());
                let _ = s.stats();
                Ok(())
            }
        };
    }
    s.flush();
    finite(s.estimate());
}
