//! Every input that ever crashed a fuzz target (`fuzz/regressions/<target>/`), replayed through
//! the target's body (`lodestone_ffi::fuzzing`), plus each body on the fixtures, on cut and
//! bit-flipped fixtures, and on seeded random bytes — a small deterministic fuzz pass in the
//! normal test suite. The long runs are `scripts/fuzz.sh`.
//!
//! The binary's allocator records the largest single allocation of each thread, so that every
//! input is also checked for what reading it may allocate: a log no more than its record limit
//! (tied to its length), anything else no more than [`MAX_ALLOCATION`].
// A global allocator is an `unsafe impl`: this one only forwards to the system allocator.
#![allow(unsafe_code)]

use lodestone_ffi::fuzzing;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::{Path, PathBuf};

/// The largest single allocation any input may cause (bytes).
const MAX_ALLOCATION: usize = 64 << 20;

thread_local! {
    static LARGEST: Cell<usize> = const { Cell::new(0) };
}

fn note(size: usize) {
    // `try_with`: the thread-local is gone while a thread exits.
    let _ = LARGEST.try_with(|l| l.set(l.get().max(size)));
}

struct Recording;

// SAFETY: every call forwards to `System` with the caller's arguments unchanged.
unsafe impl GlobalAlloc for Recording {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note(layout.size());
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note(layout.size());
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note(new_size);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Recording = Recording;

/// The largest single allocation `f` makes on this thread.
fn largest_allocation(f: impl FnOnce()) -> usize {
    LARGEST.with(|l| l.set(0));
    f();
    LARGEST.with(Cell::get)
}

/// What reading `len` bytes of `target`'s input may allocate at once: a log's record limit,
/// twice (a buffer grows by doubling) and a read buffer; for the others the overall bound.
fn allocation_bound(target: &str, len: usize) -> usize {
    match target {
        "mcap_log" => 2 * lodestone_core::log::record_limit(Some(len as u64)) + (1 << 20),
        _ => MAX_ALLOCATION,
    }
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn regressions(target: &str) -> Vec<Vec<u8>> {
    let dir = root().join("fuzz/regressions").join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_file()).collect())
        .unwrap_or_default();
    files.sort();
    files
        .iter()
        .filter(|p| p.file_name().is_some_and(|n| n != ".gitkeep"))
        .map(|p| std::fs::read(p).unwrap())
        .collect()
}

/// A small xorshift: the same bytes on every run.
fn noise(seed: u64, n: usize) -> Vec<u8> {
    let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x as u8
        })
        .collect()
}

/// The input, cut at several places and with bytes flipped.
fn mutants(base: &[u8]) -> Vec<Vec<u8>> {
    let mut out = vec![base.to_vec()];
    for k in 1..8 {
        out.push(base[..base.len() * k / 8].to_vec());
        let mut m = base.to_vec();
        for (i, r) in noise(k as u64, 16).into_iter().enumerate() {
            if !m.is_empty() {
                let at = (i * 7919 + k * 104_729) % m.len();
                m[at] ^= r | 1;
            }
        }
        out.push(m);
    }
    out
}

/// Runs a target's body on every saved crash input of the target, then on `more`.
fn replay(target: &str, body: fn(&[u8]), more: impl IntoIterator<Item = Vec<u8>>) {
    for (i, input) in regressions(target).into_iter().chain(more).enumerate() {
        let largest = largest_allocation(|| body(&input));
        let bound = allocation_bound(target, input.len());
        assert!(
            largest <= bound,
            "{target} input #{i} ({} bytes) allocated {largest} bytes at once (bound {bound})",
            input.len()
        );
    }
}

fn fixture(p: &str) -> Vec<u8> {
    std::fs::read(root().join(p)).unwrap()
}

#[test]
fn ilc_trace_regressions_and_mutants() {
    replay(
        "ilc_trace",
        fuzzing::ilc_trace,
        mutants(&fixture("fixtures/ilc-mini/site0/F0/path_data_files/mini_a.txt")),
    );
}

#[test]
fn ilc_floor_regressions_and_mutants() {
    let mut base = fixture("fixtures/ilc-mini/site0/F0/floor_info.json");
    base.push(0);
    base.extend(fixture("fixtures/ilc-mini/site0/F0/geojson_map.json"));
    replay("ilc_floor", fuzzing::ilc_floor, mutants(&base));
}

#[test]
fn mcap_log_regressions_and_mutants() {
    replay("mcap_log", fuzzing::mcap_log, mutants(&fixture("fixtures/sim/office-hand-16hz-20s.mcap")));
}

#[test]
fn geojson_plan_regressions_and_mutants() {
    let plan = lodestone_core::sim::office::office_plan();
    let text = lodestone_core::geojson::floorplan_to_geojson(&plan).to_string();
    replay("geojson_plan", fuzzing::geojson_plan, mutants(text.as_bytes()));
}

#[test]
fn map_bundle_regressions_and_mutants() {
    let bundle = lodestone_ffi::soak::office_bundle().unwrap();
    let framed = |bytes: &[u8]| {
        let (version, payload) = lodestone_core::bundle::MapBundle::payload_of(bytes).unwrap();
        let mut framed = vec![version as u8];
        framed.extend(payload);
        framed
    };
    let venue = lodestone_ffi::soak::office_venue().unwrap();
    let inputs = [mutants(&bundle), mutants(&framed(&bundle)), mutants(&venue), mutants(&framed(&venue))];
    replay("map_bundle", fuzzing::map_bundle, inputs.into_iter().flatten());
}

#[test]
fn sdk_push_regressions_and_random_call_sequences() {
    replay("sdk_push", fuzzing::sdk_push, (0..256).map(|s| noise(s, 2048)));
}
