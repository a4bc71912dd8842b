//! Crash-safe recording: a child process records a survey and is SIGKILLed at a
//! random point; the log must read back with every message up to the last flush the child
//! reported, each exactly as written.
//!
//! The child is this test binary itself, re-run on the ignored test `recorder_child` with the
//! log path in `LODESTONE_KILL_CHILD`.

use crate::recorder::SurveyRecorder;
use lodestone_core::event::{SensorEvent, Vec3Sample};
use rand::{RngExt, SeedableRng};
use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};

/// The k-th event the child writes.
fn expected(k: u64) -> SensorEvent {
    let t = 1_000_000_000 + k as i64 * 10_000_000;
    SensorEvent::Accel(Vec3Sample { t_ns: t, x: k as f32, y: -(k as f32) * 0.5, z: 9.81, accuracy: 3 })
}

#[test]
#[ignore = "the child process of the recorder kill test; runs only when it sets LODESTONE_KILL_CHILD"]
fn recorder_child() {
    let Ok(path) = std::env::var("LODESTONE_KILL_CHILD") else { return };
    let seed: u64 = std::env::var("LODESTONE_KILL_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(0);
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let r = SurveyRecorder::new(path, "kill test".into()).unwrap();
    let mut out = std::io::stdout();
    let mut next_flush = rng.random_range(50..3000u64);
    for k in 0..10_000_000u64 {
        let SensorEvent::Accel(a) = expected(k) else { unreachable!() };
        r.record_accelerometer(a.t_ns, a.x, a.y, a.z).unwrap();
        if k + 1 == next_flush {
            r.flush().unwrap();
            // Only after the flush returned: this many messages are on disk.
            writeln!(out, "flushed {}", k + 1).unwrap();
            out.flush().unwrap();
            next_flush += rng.random_range(50..3000u64);
        }
    }
}

fn kill_once(seed: u64, dir: &std::path::Path) {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed ^ 0xC0FFEE);
    let path = dir.join(format!("kill{seed}.mcap"));
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "crash_tests::recorder_child", "--ignored", "--nocapture", "--test-threads=1"])
        .env("LODESTONE_KILL_CHILD", &path)
        .env("LODESTONE_KILL_SEED", seed.to_string())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let flushed = |l: &str| l.strip_prefix("flushed ").and_then(|n| n.parse::<u64>().ok());
    // Kill after 0–5 reported flushes and a random 0–15 ms more.
    let wait_for = rng.random_range(0..6u32);
    let mut last = 0u64;
    let mut seen = 0;
    while seen < wait_for {
        match lines.next() {
            Some(Ok(l)) => {
                if let Some(n) = flushed(&l) {
                    last = n;
                    seen += 1;
                }
            }
            _ => break,
        }
    }
    std::thread::sleep(std::time::Duration::from_micros(rng.random_range(0..15_000)));
    child.kill().unwrap(); // SIGKILL
    let _ = child.wait();
    // Flushes the child reported before it died are on disk too.
    for l in lines.map_while(Result::ok) {
        if let Some(n) = flushed(&l) {
            last = n;
        }
    }
    match lodestone_core::log::read_log_recovering(&path) {
        Ok((log, _)) => {
            let n = log.events.len() as u64;
            assert!(n >= last, "seed {seed}: {n} messages read back, {last} were flushed");
            for (k, e) in log.events.iter().enumerate() {
                assert_eq!(e, &expected(k as u64), "seed {seed}: message {k}");
            }
        }
        // Killed before the first flush: the file may hold nothing readable yet.
        Err(e) => assert_eq!(last, 0, "seed {seed}: {e} after {last} flushed messages"),
    }
    let _ = std::fs::remove_file(&path);
}

/// 100 random kill points in a row.
#[test]
fn the_recorder_survives_sigkill_at_100_random_points() {
    let dir = tempfile::tempdir().unwrap();
    for seed in 0..100 {
        kill_once(seed, dir.path());
    }
}
