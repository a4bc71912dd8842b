//! The SDK surface from Rust: the same calls the bindings make. What the core's own tests prove
//! (accuracy, filters) is not repeated; these check the wrapper: validation, counting, handles,
//! threads, listeners, recording.

use super::*;
use lodestone_core::event::SensorEvent;
use lodestone_core::sim::office::office_plan;
use lodestone_core::sim::{SimConfig, simulate};
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, OnceLock};

/// A bundle of the simulated office, built once, and a walk in it.
pub(crate) fn office() -> &'static (Vec<u8>, Vec<SensorEvent>) {
    static O: OnceLock<(Vec<u8>, Vec<SensorEvent>)> = OnceLock::new();
    O.get_or_init(|| {
        let plan = office_plan();
        let walk = simulate(
            &plan,
            &SimConfig { seconds: 40.0, seed: 11, world_seed: Some(3), ..SimConfig::default() },
        )
        .unwrap();
        (crate::soak::office_bundle().unwrap(), walk.events)
    })
}

pub(crate) fn session(cfg: SessionConfig) -> Arc<PositioningSession> {
    PositioningSession::new(office().0.clone(), cfg).unwrap()
}

pub(crate) fn small() -> SessionConfig {
    SessionConfig { particles: 200, ..session::session_config_default() }
}

/// Pushes a simulated log through the per-sample API, starting at its first waypoint.
pub(crate) fn replay(s: &PositioningSession, events: &[SensorEvent]) -> Vec<Position> {
    let mut out = Vec::new();
    let mut started = false;
    for ev in events {
        match ev {
            SensorEvent::Waypoint(w) if !started => {
                s.set_position(w.t_ns, w.x_m, w.y_m, 0.5).unwrap();
                started = true;
            }
            SensorEvent::Accel(a) => s.push_accelerometer(a.t_ns, a.x, a.y, a.z).unwrap(),
            SensorEvent::Gyro(a) => s.push_gyroscope(a.t_ns, a.x, a.y, a.z).unwrap(),
            SensorEvent::Mag(a) => s.push_magnetometer(a.t_ns, a.x, a.y, a.z).unwrap(),
            SensorEvent::Wifi(w) => {
                s.push_wifi_scan(w.t_ns, w.entries.iter().map(WifiReading::from).collect()).unwrap()
            }
            _ => {}
        }
        if let Some(p) = s.estimate()
            && out.last() != Some(&p)
        {
            out.push(p);
        }
    }
    out
}

#[test]
fn a_walk_gives_positions_and_the_same_seed_gives_the_same_ones() {
    let (_, walk) = office();
    let a = replay(&session(small()), walk);
    let b = replay(&session(small()), walk);
    assert!(a.len() > 20, "{} positions", a.len());
    assert_eq!(a, b);
    let s = session(small());
    replay(&s, walk);
    let st = s.stats();
    assert!(st.steps > 20 && st.wifi_scans_used > 5 && st.events_accepted > 1000, "{st:?}");
    assert_eq!(st.rejected_non_finite + st.rejected_out_of_order, 0);
}

#[test]
fn the_batch_path_equals_per_sample_pushes() {
    let (_, walk) = office();
    let imu: Vec<&SensorEvent> =
        walk.iter().filter(|e| matches!(e, SensorEvent::Accel(_))).take(500).collect();
    let (ts, vals): (Vec<i64>, Vec<[f32; 3]>) = imu
        .iter()
        .map(|e| match e {
            SensorEvent::Accel(a) => (a.t_ns, [a.x, a.y, a.z]),
            _ => unreachable!(),
        })
        .unzip();
    let flat: Vec<f32> = vals.iter().flatten().copied().collect();
    let a = session(small());
    assert_eq!(a.push_imu_batch(session::sensor::ACCELEROMETER, ts.clone(), flat).unwrap(), 500);
    let b = session(small());
    for (t, v) in ts.iter().zip(&vals) {
        b.push_accelerometer(*t, v[0], v[1], v[2]).unwrap();
    }
    assert_eq!(a.stats(), b.stats());
}

#[test]
fn bad_input_is_a_typed_error_and_loses_nothing_else() {
    let s = session(small());
    assert!(matches!(s.push_accelerometer(10, f32::NAN, 0.0, 9.8), Err(LodestoneError::InvalidInput { .. })));
    s.push_accelerometer(20, 0.0, 0.0, 9.8).unwrap();
    assert!(matches!(s.push_accelerometer(15, 0.0, 0.0, 9.8), Err(LodestoneError::InvalidInput { .. })));
    // Equal timestamps are allowed (some drivers repeat them); earlier ones are not.
    s.push_accelerometer(20, 0.0, 0.0, 9.8).unwrap();
    // A batch with one NaN: the other samples are used, the error says how many were refused.
    let e =
        s.push_imu_batch(1, vec![30, 40, 50], vec![0.0, 0.0, 9.8, f32::INFINITY, 0.0, 9.8, 0.0, 0.0, 9.8]);
    match e {
        Err(LodestoneError::InvalidInput { reason }) => assert!(reason.contains("1 of 3"), "{reason}"),
        other => panic!("{other:?}"),
    }
    let st = s.stats();
    assert_eq!((st.events_accepted, st.rejected_non_finite, st.rejected_out_of_order), (4, 2, 1));
    // Wrong lengths, unknown sensor.
    assert!(matches!(
        s.push_imu_batch(1, vec![60, 70], vec![0.0; 5]),
        Err(LodestoneError::InvalidInput { .. })
    ));
    assert!(matches!(s.push_imu_batch(99, vec![60], vec![0.0; 3]), Err(LodestoneError::InvalidInput { .. })));
    // A scan with an unreadable BSSID and an empty scan.
    let bad = WifiReading {
        bssid: "not-a-mac".into(),
        ssid: "x".into(),
        rssi_dbm: -60.0,
        frequency_mhz: 2412,
        last_seen_ns: 80,
    };
    s.push_wifi_scan(80, vec![bad]).unwrap();
    s.push_wifi_scan(90, vec![]).unwrap();
    assert_eq!(s.stats().rejected_bad_bssid, 1);
    let beacon = |mac: &str, rssi: f32| BleSighting {
        uuid: "f7826da6-4fa2-4e98-8024-bc5b71e0893e".into(),
        major: 1,
        minor: 2,
        tx_power_dbm: -59.0,
        rssi_dbm: rssi,
        mac: mac.into(),
    };
    s.push_ble(95, beacon("aa:bb:cc:dd:ee:ff", -70.0)).unwrap();
    assert!(matches!(s.push_ble(96, beacon("nope", -70.0)), Err(LodestoneError::InvalidInput { .. })));
    assert!(matches!(
        s.push_ble(97, beacon("aa:bb:cc:dd:ee:ff", f32::NAN)),
        Err(LodestoneError::InvalidInput { .. })
    ));
    assert!(matches!(s.set_position(0, f64::NAN, 1.0, 1.0), Err(LodestoneError::InvalidInput { .. })));
    assert!(matches!(
        PositioningSession::new(small_bundle_corrupt(), small()),
        Err(LodestoneError::InvalidMap { .. })
    ));
    assert!(matches!(
        PositioningSession::new(office().0.clone(), SessionConfig { particles: 0, ..small() }),
        Err(LodestoneError::InvalidInput { .. })
    ));
}

fn small_bundle_corrupt() -> Vec<u8> {
    let mut b = office().0.clone();
    let n = b.len();
    b[n / 2] ^= 0x5a;
    b
}

#[test]
fn handles_resolve_only_while_the_session_lives() {
    let s = session(small());
    let h = s.native_handle();
    assert!(session::resolve(h).is_ok());
    drop(s);
    assert!(matches!(session::resolve(h), Err(LodestoneError::StaleHandle { .. })));
    assert!(matches!(session::resolve(-7), Err(LodestoneError::StaleHandle { .. })));
}

#[test]
fn two_threads_push_while_a_third_reads() {
    let (_, walk) = office();
    let s = session(small());
    let w = walk.iter().find_map(|e| if let SensorEvent::Waypoint(w) = e { Some(*w) } else { None }).unwrap();
    s.set_position(w.t_ns, w.x_m, w.y_m, 0.5).unwrap();
    std::thread::scope(|sc| {
        let imu = sc.spawn(|| {
            for e in walk {
                match e {
                    SensorEvent::Accel(a) => s.push_accelerometer(a.t_ns, a.x, a.y, a.z).unwrap(),
                    SensorEvent::Gyro(a) => s.push_gyroscope(a.t_ns, a.x, a.y, a.z).unwrap(),
                    SensorEvent::Mag(a) => s.push_magnetometer(a.t_ns, a.x, a.y, a.z).unwrap(),
                    _ => {}
                }
            }
        });
        let wifi = sc.spawn(|| {
            for e in walk {
                if let SensorEvent::Wifi(w) = e {
                    s.push_wifi_scan(w.t_ns, vec![]).unwrap();
                }
            }
        });
        let mut reads = 0;
        while !(imu.is_finished() && wifi.is_finished()) {
            if let Some(p) = s.estimate() {
                assert!(p.x_m.is_finite() && p.y_m.is_finite());
            }
            let _ = s.stats();
            reads += 1;
        }
        assert!(reads > 0);
    });
    assert!(s.stats().steps > 20);
}

#[test]
fn the_listener_hears_every_position_and_may_call_back() {
    struct Collect(Mutex<Vec<Position>>, OnceLock<Arc<PositioningSession>>);
    impl PositionListener for Collect {
        fn on_position(&self, p: Position) {
            // Calling back into the session from the listener must not deadlock.
            let _ = self.1.get().map(|s| s.estimate());
            self.0.lock().unwrap().push(p);
        }
    }
    let (_, walk) = office();
    let s = session(small());
    let l = Arc::new(Collect(Mutex::new(Vec::new()), OnceLock::new()));
    let _ = l.1.set(Arc::clone(&s));
    s.set_listener(Some(l.clone()));
    replay(&s, walk);
    let heard = l.0.lock().unwrap().len();
    assert!(heard > 20, "{heard}");
    s.set_listener(None);
    s.reset();
    assert_eq!(s.estimate(), None);
    let _ = l.1.get();
}

#[test]
fn the_recorder_survives_a_kill_up_to_its_last_flush() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("survey.mcap");
    let (_, walk) = office();
    let r = SurveyRecorder::new(path.to_string_lossy().into(), "test phone".into()).unwrap();
    let mut written = 0;
    for e in walk.iter().take(4000) {
        match e {
            SensorEvent::Accel(a) => r.record_accelerometer(a.t_ns, a.x, a.y, a.z).unwrap(),
            SensorEvent::Gyro(a) => r.record_gyroscope(a.t_ns, a.x, a.y, a.z).unwrap(),
            SensorEvent::Waypoint(w) => r.add_waypoint(w.t_ns, w.x_m, w.y_m).unwrap(),
            _ => continue,
        }
        written += 1;
    }
    assert_eq!(r.events(), written);
    // Killed: no finish(), the writer's buffers never dropped properly.
    std::mem::forget(r);
    let (log, err) = lodestone_core::log::read_log_recovering(&path).unwrap();
    assert!(err.is_some(), "an unfinished file reads as truncated");
    let got = log.events.len() as u64;
    assert!(got > 0 && got <= written && got + 2500 >= written, "recovered {got} of {written}");
    assert!(log.events.iter().any(|e| matches!(e, SensorEvent::Waypoint(_))));

    // Finished: everything, readable without complaint; afterwards calls are errors.
    let path2 = dir.path().join("done.mcap");
    let r = SurveyRecorder::new(path2.to_string_lossy().into(), "test phone".into()).unwrap();
    r.record_accelerometer(1, 0.0, 0.0, 9.8).unwrap();
    r.add_waypoint(2, 1.0, 2.0).unwrap();
    assert!(matches!(
        r.record_accelerometer(3, f32::NAN, 0.0, 9.8),
        Err(LodestoneError::InvalidInput { .. })
    ));
    r.finish().unwrap();
    assert!(matches!(r.record_accelerometer(4, 0.0, 0.0, 9.8), Err(LodestoneError::Io { .. })));
    let log = lodestone_core::log::read_log(&path2).unwrap();
    assert_eq!(log.events.len(), 2);
}

#[test]
fn version_matches_core() {
    assert_eq!(lodestone_version(), lodestone_core::VERSION);
}

/// Replay parity: a log pushed as a phone delivers it — per-sensor batches of 64 through the
/// batch path, Wi-Fi scans one by one as they complete, the start as a tap — gives exactly the
/// estimates of `lodestone locate`'s code path (`run_pf`) on the same log, map and seed.
#[test]
fn a_batched_replay_equals_locate_bit_for_bit() {
    struct Collect(Mutex<Vec<Position>>);
    impl PositionListener for Collect {
        fn on_position(&self, p: Position) {
            self.0.lock().unwrap().push(p);
        }
    }
    let (bundle, walk) = office();
    let cfg = small();
    let s = session(cfg);
    let heard = Arc::new(Collect(Mutex::new(Vec::new())));
    s.set_listener(Some(heard.clone()));
    let start =
        walk.iter().find_map(|e| if let SensorEvent::Waypoint(w) = e { Some(*w) } else { None }).unwrap();
    s.set_position(
        start.t_ns,
        start.x_m,
        start.y_m,
        lodestone_core::phone::PhoneConfig::default().start_sigma_m,
    )
    .unwrap();
    let mut batches: BTreeMap<i32, (Vec<i64>, Vec<f32>)> = BTreeMap::new();
    for e in walk {
        let (id, t, v): (i32, i64, [f32; 3]) = match e {
            SensorEvent::Accel(a) => (session::sensor::ACCELEROMETER, a.t_ns, [a.x, a.y, a.z]),
            SensorEvent::Gyro(a) => (session::sensor::GYROSCOPE, a.t_ns, [a.x, a.y, a.z]),
            SensorEvent::Mag(a) => (session::sensor::MAGNETOMETER, a.t_ns, [a.x, a.y, a.z]),
            SensorEvent::Wifi(w) => {
                let entries = w.entries.iter().map(WifiReading::from).collect();
                s.push_wifi_scan(w.t_ns, entries).unwrap();
                continue;
            }
            _ => continue,
        };
        let b = batches.entry(id).or_default();
        b.0.push(t);
        b.1.extend(v);
        if b.0.len() == 64 {
            let (ts, vs) = std::mem::take(b);
            s.push_imu_batch(id, ts, vs).unwrap();
        }
    }
    for (id, (ts, vs)) in batches {
        if !ts.is_empty() {
            s.push_imu_batch(id, ts, vs).unwrap();
        }
    }
    s.flush();
    let got = heard.0.lock().unwrap().clone();

    let b = lodestone_core::bundle::MapBundle::decode(bundle).unwrap();
    assert!(b.provenance.wifi_scan_correlation.is_some(), "the bundle carries its surveys' scan correlation");
    let venue = Arc::new(lodestone_core::phone::venue::VenueMaps::from_venue(
        lodestone_core::venue::Venue::decode(bundle).unwrap(),
    ));
    let pcfg = lodestone_core::phone::PhoneConfig {
        particles: cfg.particles as usize,
        seed: cfg.seed,
        ..Default::default()
    };
    let want =
        lodestone_core::phone::replay::replay_venue(walk, Some(&start), 0, true, &venue, pcfg, &[]).estimates;
    let want: Vec<Position> = want.into_iter().map(|e| Position::of(e, &venue)).collect();
    assert!(want.len() > 50, "{} estimates", want.len());
    assert_eq!(got.len(), want.len());
    assert_eq!(got, want);
    assert_eq!(s.stats().rejected_out_of_order, 0);
}

#[test]
fn a_map_built_on_the_device_opens_a_session() {
    let dir = tempfile::tempdir().unwrap();
    let plan = office_plan();
    let survey = simulate(&plan, &SimConfig { seconds: 120.0, seed: 5, ..SimConfig::default() }).unwrap();
    let path = dir.path().join("survey.mcap");
    let meta = lodestone_core::log::LogMeta::new("sim", "test", lodestone_core::log::TimeBase::Simulation);
    lodestone_core::log::write_log(&path, &meta, &survey.events).unwrap();
    let geojson = lodestone_core::geojson::floorplan_to_geojson(&plan).to_string();
    assert!(matches!(MapBuilder::new("{".into()), Err(LodestoneError::InvalidInput { .. })));
    let b = MapBuilder::new(geojson).unwrap();
    assert!(matches!(b.build(), Err(LodestoneError::InvalidInput { .. })), "no surveys yet");
    assert!(matches!(b.add_survey("/nonexistent.mcap".into()), Err(LodestoneError::Io { .. })));
    b.add_survey(path.to_string_lossy().into()).unwrap();
    let bytes = b.build().unwrap();
    let bundle = lodestone_core::bundle::MapBundle::decode(&bytes).unwrap();
    assert!(!bundle.wifi.fields().is_empty() && bundle.provenance.step_model.is_some());
    // The scan correlation measured on the survey travels with the bundle.
    assert!(bundle.provenance.wifi_scan_correlation.is_some_and(|r| (0.0..1.0).contains(&r)));
    let s = PositioningSession::new(bytes, small()).unwrap();
    s.set_position(0, 20.0, 11.5, 1.0).unwrap();
    s.flush();
    assert!(s.estimate().is_some());
}
