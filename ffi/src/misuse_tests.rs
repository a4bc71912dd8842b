//! SDK misuse: calls after stop, stop racing pushes, a million events never read,
//! the clock going back, sensors that stop and resume, a map of another floor. Each has a
//! defined behaviour: a typed error or a counted rejection, never a panic or unbounded memory.

use super::tests::{office, replay, session, small};
use super::*;
use lodestone_core::event::SensorEvent;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

fn first_waypoint(events: &[SensorEvent]) -> lodestone_core::event::Waypoint {
    events.iter().find_map(|e| if let SensorEvent::Waypoint(w) = e { Some(*w) } else { None }).unwrap()
}

/// Distance of a position from the walk's truth at (about) its time.
fn error_at(events: &[SensorEvent], p: &Position, shift_ns: i64) -> f64 {
    let truth = events
        .iter()
        .filter_map(|e| if let SensorEvent::TruthPose(t) = e { Some(t) } else { None })
        .min_by_key(|t| (t.t_ns - shift_ns - p.t_ns).abs())
        .unwrap();
    (truth.x_m - p.x_m).hypot(truth.y_m - p.y_m)
}

#[test]
fn after_stop_every_call_is_defined() {
    let (_, walk) = office();
    let s = session(small());
    let h = s.native_handle();
    replay(&s, &walk[..walk.len() / 2]);
    assert!(s.estimate().is_some());
    s.stop();
    assert!(matches!(s.push_accelerometer(i64::MAX / 4, 0.0, 0.0, 9.8), Err(LodestoneError::Stopped)));
    assert!(matches!(s.push_wifi_scan(i64::MAX / 4, vec![]), Err(LodestoneError::Stopped)));
    assert!(matches!(s.set_position(i64::MAX / 4, 1.0, 1.0, 1.0), Err(LodestoneError::Stopped)));
    assert!(matches!(s.push_imu_batch(1, vec![1], vec![0.0, 0.0, 9.8]), Err(LodestoneError::Stopped)));
    assert!(matches!(session::resolve(h), Err(LodestoneError::StaleHandle { .. })));
    assert_eq!(s.estimate(), None);
    s.flush();
    s.reset();
    s.stop();
    assert!(matches!(s.push_accelerometer(1, 0.0, 0.0, 9.8), Err(LodestoneError::Stopped)));
    // The counters stay readable: what was accepted before the stop.
    assert!(s.stats().events_accepted > 100);
}

#[test]
fn stop_racing_pushes_from_other_threads() {
    let s = session(small());
    let stopped = AtomicBool::new(false);
    let (ok, after) = (AtomicU64::new(0), AtomicU64::new(0));
    std::thread::scope(|sc| {
        for sensor in 0..3i64 {
            let (s, stopped, ok, after) = (&s, &stopped, &ok, &after);
            sc.spawn(move || {
                // Until this thread has been refused 50 times (or 10⁶ pushes).
                let mut refused = 0;
                for k in 0..1_000_000i64 {
                    let t = 1_000_000 + k * 10_000_000;
                    let was_stopped = stopped.load(Ordering::SeqCst);
                    let r = match sensor {
                        0 => s.push_accelerometer(t, 0.1, 0.2, 9.8),
                        1 => s.push_gyroscope(t, 0.0, 0.0, 0.01),
                        _ => s.push_imu_batch(3, vec![t], vec![20.0, 0.0, -40.0]).map(|_| ()),
                    };
                    match r {
                        Ok(()) => {
                            assert!(!was_stopped, "a push after stop() returned was accepted");
                            ok.fetch_add(1, Ordering::Relaxed);
                        }
                        Err(LodestoneError::Stopped) => {
                            after.fetch_add(1, Ordering::Relaxed);
                            refused += 1;
                            if refused >= 50 {
                                break;
                            }
                        }
                        Err(e) => panic!("{e:?}"),
                    }
                }
            });
        }
        let (s, stopped) = (&s, &stopped);
        sc.spawn(move || {
            while s.stats().events_accepted < 5_000 {
                std::thread::yield_now();
            }
            s.stop();
            stopped.store(true, Ordering::SeqCst);
        });
    });
    let (ok, after) = (ok.into_inner(), after.into_inner());
    assert!(ok >= 5_000 && after == 150, "{ok} accepted, {after} refused");
    assert_eq!(s.stats().events_accepted, ok);
}

/// 10⁶ samples pushed and no position ever read: the held samples stay bounded, every sample
/// is accepted, and the session still answers.
#[test]
fn a_million_events_without_reading_stay_bounded() {
    let s = session(small());
    s.set_position(0, 5.0, 5.0, 1.0).unwrap();
    let mut max_held = 0;
    let batch = 1000;
    for b in 0..1000i64 {
        let ts: Vec<i64> = (0..batch).map(|k| 1_000_000 + (b * batch + k) * 5_000_000).collect();
        let mut v = Vec::with_capacity(3 * batch as usize);
        for k in 0..batch {
            // Standing still, the sensor's noise on top of gravity.
            v.extend([0.01 * ((k % 7) as f32 - 3.0), 0.02, 9.81]);
        }
        assert_eq!(s.push_imu_batch(1, ts, v).unwrap(), batch as u32);
        max_held = max_held.max(s.stats().buffered);
    }
    let st = s.stats();
    assert_eq!(st.events_accepted, 1_000_000);
    assert!(max_held <= 16_384, "{max_held}");
    // A stalled gyroscope (one sample, then nothing) holds nothing back past the hold time.
    s.push_gyroscope(5_000_000_000_000, 0.0, 0.0, 0.0).unwrap();
    assert!(s.stats().buffered <= 16_384);
    let p = s.estimate().unwrap();
    assert!(p.x_m.is_finite() && p.y_m.is_finite());
}

/// The phone reboots mid-walk: every stream's clock starts again near zero. The session counts
/// one clock reset and goes on as if the clock had not moved (positions on the new clock);
/// jitter (a sample 1 ms back) is still a refused sample.
#[test]
fn the_clock_going_back_restarts_at_the_last_position() {
    let (_, walk) = office();
    let s = session(small());
    let half = walk.len() / 2;
    let before = replay(&s, &walk[..half]);
    let last = before.last().unwrap().clone();
    let last_accel = walk[..half]
        .iter()
        .rev()
        .find_map(|e| if let SensorEvent::Accel(a) = e { Some(a.t_ns) } else { None });
    let jitter_t = last_accel.unwrap() - 1_000_000;
    let refused = s.stats().rejected_out_of_order;
    let _ = s.push_accelerometer(jitter_t, 0.0, 0.0, 9.8);
    assert_eq!(s.stats().rejected_out_of_order, refused + 1);
    // A Wi-Fi scan delivered 30 s late is refused too, not taken for a reboot.
    let last_scan = walk[..half]
        .iter()
        .rev()
        .find_map(|e| if let SensorEvent::Wifi(w) = e { Some(w.t_ns) } else { None });
    assert!(matches!(
        s.push_wifi_scan(last_scan.unwrap() - 30_000_000_000, vec![]),
        Err(LodestoneError::InvalidInput { .. })
    ));
    assert_eq!((s.stats().rejected_out_of_order, s.stats().clock_resets), (refused + 2, 0));
    // The second half on a clock that starts at 1 s.
    let shift = walk[half].t_ns() - 1_000_000_000;
    let rest: Vec<SensorEvent> = walk[half..]
        .iter()
        .filter(|e| !matches!(e, SensorEvent::Waypoint(_)))
        .map(|e| {
            let mut e = e.clone();
            e.shift_time(-shift);
            e
        })
        .collect();
    let after = replay(&s, &rest);
    s.flush();
    assert_eq!(s.stats().clock_resets, 1, "{:?}", s.stats());
    let first = after.iter().find(|p| p.t_ns < 100_000_000_000).unwrap();
    assert!((first.x_m - last.x_m).hypot(first.y_m - last.y_m) < 3.0, "{first:?} vs {last:?}");
    let end = s.estimate().unwrap();
    assert!(end.x_m.is_finite() && end.t_ns < 100_000_000_000);
    let e = error_at(walk, &end, shift);
    // Against the same walk without the reboot.
    let plain = session(small());
    replay(&plain, walk);
    plain.flush();
    let e0 = error_at(walk, &plain.estimate().unwrap(), 0);
    assert!(e < e0 + 3.0, "error at the end {e:.1} m after the reboot, {e0:.1} m without");
}

/// The IMU stops for 10 s (the app in the background, Wi-Fi still arriving) and resumes.
#[test]
fn sensors_that_stop_and_resume() {
    let (_, walk) = office();
    let s = session(small());
    let t0 = walk[0].t_ns();
    let gap = (t0 + 15_000_000_000, t0 + 25_000_000_000);
    let with_gap: Vec<SensorEvent> = walk
        .iter()
        .filter(|e| {
            let imu = matches!(e, SensorEvent::Accel(_) | SensorEvent::Gyro(_) | SensorEvent::Mag(_));
            !(imu && e.t_ns() >= gap.0 && e.t_ns() < gap.1)
        })
        .cloned()
        .collect();
    let ps = replay(&s, &with_gap);
    s.flush();
    assert!(ps.iter().all(|p| p.x_m.is_finite() && p.y_m.is_finite() && p.accuracy_m.is_finite()));
    assert!(ps.iter().any(|p| p.t_ns > gap.1), "positions resume after the gap");
    let end = s.estimate().unwrap();
    let e = error_at(walk, &end, 0);
    assert!(e < 8.0, "error after the gap {e:.1} m");
}

/// Scans of another building: counted, the map is flagged after five in a row, positions go
/// on; one scan the map knows clears the flag.
#[test]
fn a_map_of_another_floor_is_flagged() {
    let (_, walk) = office();
    let s = session(small());
    let w = first_waypoint(walk);
    s.set_position(w.t_ns, w.x_m, w.y_m, 0.5).unwrap();
    let foreign = |k: u64| WifiReading {
        bssid: format!("de:ad:be:ef:{:02x}:{:02x}", k / 256, k % 256),
        ssid: "elsewhere".into(),
        rssi_dbm: -55.0,
        frequency_mhz: 2437,
        last_seen_ns: w.t_ns,
    };
    for k in 0..6u64 {
        let t = w.t_ns + k as i64 * 1_000_000_000;
        s.push_wifi_scan(t, (0..10).map(|j| foreign(k * 10 + j)).collect()).unwrap();
        assert_eq!(s.stats().wrong_map_suspected, k >= 4, "after {} scans", k + 1);
    }
    let st = s.stats();
    assert_eq!(st.scans_without_mapped_bssid, 6);
    s.flush();
    assert!(s.stats().unknown_bssids >= 10, "{:?}", s.stats());
    let mapped =
        walk.iter().find_map(|e| if let SensorEvent::Wifi(w) = e { Some(w.clone()) } else { None }).unwrap();
    s.push_wifi_scan(w.t_ns + 7_000_000_000, mapped.entries.iter().map(WifiReading::from).collect()).unwrap();
    assert!(!s.stats().wrong_map_suspected);
    assert!(s.estimate().is_some_and(|p| p.x_m.is_finite()));
}

/// Listener dropped at stop: nothing is heard after it.
#[test]
fn no_position_is_heard_after_stop() {
    struct Count(AtomicU64);
    impl PositionListener for Count {
        fn on_position(&self, _: Position) {
            self.0.fetch_add(1, Ordering::Relaxed);
        }
    }
    let (_, walk) = office();
    let s = session(small());
    let l = Arc::new(Count(AtomicU64::new(0)));
    s.set_listener(Some(l.clone()));
    replay(&s, &walk[..walk.len() / 3]);
    s.stop();
    let heard = l.0.load(Ordering::Relaxed);
    s.set_listener(Some(l.clone()));
    s.flush();
    let _ = s.push_accelerometer(i64::MAX / 2, 0.0, 0.0, 9.8);
    assert_eq!(l.0.load(Ordering::Relaxed), heard);
}

/// The soak's 10-minute version (the 24-hour one is `cargo run --release -p lodestone-ffi
/// --example soak -- --hours 24`): two 5-minute walks spliced on one clock, no NaN position,
/// nothing refused, positions through both, the ordering stage bounded.
#[test]
fn a_ten_minute_soak_stays_sane() {
    use crate::soak::{SoakConfig, run_soak};
    let cfg = SoakConfig { hours: 10.0 / 60.0, seed: 1, particles: 300, chunk_s: 300.0 };
    let s = run_soak(&cfg, &office().0, |_| {}).unwrap();
    assert_eq!(s.len(), 2);
    let (a, b) = (s[0], s[1]);
    assert_eq!((a.non_finite_positions, b.non_finite_positions, b.refused), (0, 0, 0));
    assert!(a.positions > 100 && b.positions > 2 * a.positions - 50, "{a:?} {b:?}");
    assert!(b.events > 2 * a.events - 1000 && b.buffered <= 16_384, "{b:?}");
}

/// Found by the fuzz pass (`ffi/tests/fuzz_regressions.rs`): timestamps at the ends of the
/// i64 range overflowed the gait's tick arithmetic and the Wi-Fi clock check, and a start
/// position 10³⁰⁰ m away overflowed the estimate's grid. Now: counted, refused or survived.
#[test]
fn extreme_timestamps_and_positions_are_survived() {
    let s = session(small());
    s.set_position(1_000_000_000, 5.0, 5.0, 1.0).unwrap();
    for t in [i64::MAX - 3, i64::MAX, i64::MIN, i64::MIN + 1, 0, i64::MAX / 2] {
        let _ = s.push_accelerometer(t, 0.0, 0.0, 9.8);
        let _ = s.push_gyroscope(t, 0.0, 0.0, 0.0);
        let _ =
            s.push_imu_batch(1, vec![t, t.saturating_add(20_000_000)], vec![0.0, 0.0, 9.8, 0.1, 0.0, 9.8]);
        let _ = s.push_wifi_scan(
            t,
            vec![WifiReading {
                bssid: "00:11:22:33:44:55".into(),
                ssid: String::new(),
                rssi_dbm: -60.0,
                frequency_mhz: 2412,
                last_seen_ns: i64::MIN,
            }],
        );
    }
    s.flush();
    assert!(s.estimate().is_none_or(|p| p.x_m.is_finite()));
    // A start far outside the plan (wrong units) is refused; a huge accuracy too.
    assert!(matches!(
        s.set_position(2_000_000_000, 1e300, 5.0, 1.0),
        Err(LodestoneError::InvalidInput { .. })
    ));
    assert!(matches!(
        s.set_position(2_000_000_000, 5.0, 5.0, 1e300),
        Err(LodestoneError::InvalidInput { .. })
    ));
    assert!(matches!(
        s.set_position(2_000_000_000, 45_123.0, -7_000.0, 1.0),
        Err(LodestoneError::InvalidInput { .. })
    ));
}
