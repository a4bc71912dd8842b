use super::*;
use crate::field::grid::{GridSpec, QuantGrid};
use crate::field::wifi::{CoarseGrids, FieldHead};
use crate::geometry::{Polygon, Vec2, WallKind};
use alloc::vec;

/// The square of side `s` (m) with its south-west corner at (x0, y0).
pub(crate) fn square(x0: f64, y0: f64, s: f64) -> Polygon {
    Polygon {
        exterior: vec![
            Vec2::new(x0, y0),
            Vec2::new(x0 + s, y0),
            Vec2::new(x0 + s, y0 + s),
            Vec2::new(x0, y0 + s),
        ],
        holes: vec![],
    }
}

fn plan() -> FloorPlan {
    let sq = square;
    FloorPlan::new(
        "test/F1".into(),
        vec![sq(0.0, 0.0, 20.0)],
        vec![Area { name: "shop".into(), kind: WallKind::Soft, polygon: sq(5.0, 5.0, 3.0) }],
        vec![],
    )
    .unwrap()
}

fn grid<T: Quant>(nx: u32, ny: u32, cell: f64, f: impl Fn(usize) -> f64) -> QuantGrid<T> {
    let spec = GridSpec { origin: [1.0, 2.0], cell_m: cell, nx, ny };
    let vals: Vec<f64> = (0..spec.cells()).map(f).collect();
    QuantGrid::quantise_range(spec, &vals)
}

pub(crate) fn sample_bundle() -> MapBundle {
    let fields = (0..3u64)
        .map(|i| {
            let fine = GridSpec { origin: [1.0, 2.0], cell_m: 2.0, nx: 6, ny: 5 };
            let coarse = GridSpec { origin: [1.0, 2.0], cell_m: 4.0, nx: 3, ny: 3 };
            WifiField::from_parts(
                FieldHead {
                    bssid: MacAddress(0x0011_2233_4400 + i),
                    hyper: SeHyper { signal_var: 40.0 + i as f64, length_scale_m: 6.0, noise_var: 9.0 },
                    mean_dbm: -75.0,
                    observations: 100 + i as u32,
                    p_detect_outside: 0.01,
                },
                fine,
                (0..30).map(|c| 60 + c as u8).collect(),
                CoarseGrids {
                    spec: coarse,
                    std: (0..9).map(|c| 10 + c).collect(),
                    detect: (0..9).map(|c| 28 * c).collect(),
                },
            )
        })
        .collect();
    let comp = |m: f64| MagComponent {
        hyper: SeHyper { signal_var: 20.0, length_scale_m: 1.2, noise_var: 0.5 },
        mean_ut: m,
        mean: grid(40, 40, 0.5, |c| m + (c % 7) as f64),
        std: grid(40, 40, 0.5, |c| 0.5 + (c % 3) as f64 * 0.2),
    };
    MapBundle {
        plan: plan(),
        wifi: WifiMap::new(fields),
        magnetic: Some(MagneticMap {
            components: [comp(2.0), comp(25.0), comp(-40.0), comp(47.0)],
            samples: 1234,
        }),
        walkable: Some(crate::field::walkable::WalkableGrid {
            spec: GridSpec { origin: [0.0, 0.0], cell_m: 1.0, nx: 20, ny: 20 },
            cells: (0..400).map(|c| (c % 3 == 0) as u8).collect(),
        }),
        provenance: Provenance {
            surveys: vec!["a.mcap".into()],
            created_unix_s: 1,
            tool: "test".into(),
            step_model: Some(crate::gait::track::StepModel {
                cadence_weight: 0.5,
                stride_scale: 1.02,
                heading_offset_rad: 0.05,
                pairs: 12,
                rms_residual_m: 0.8,
                os_heading_guard_rad: Some(0.5),
                amplitude_exponent: 0.25,
            }),
            wifi_scan_correlation: Some(0.18),
        },
    }
}

#[test]
fn round_trip_is_exact() {
    let b = sample_bundle();
    let bytes = b.encode();
    let d = MapBundle::decode(&bytes).unwrap();
    assert_eq!(d.wifi, b.wifi);
    assert_eq!(d.magnetic, b.magnetic);
    assert_eq!(d.walkable, b.walkable);
    assert_eq!(d.provenance, b.provenance);
    assert_eq!(d.plan.floor_id, "test/F1");
    assert_eq!(d.plan.walls().len(), b.plan.walls().len());
    assert_eq!(d.encode(), bytes, "encoding is deterministic");
}

#[test]
fn bad_headers_are_named() {
    let bytes = sample_bundle().encode();
    assert_eq!(MapBundle::decode(b"hello").unwrap_err(), BundleError::Truncated("header"));
    assert_eq!(MapBundle::decode(b"GIF89a....................").unwrap_err(), BundleError::BadMagic);
    let mut v = bytes.clone();
    v[8] = 9;
    assert_eq!(MapBundle::decode(&v).unwrap_err(), BundleError::UnsupportedVersion(9));
    let mut v = bytes.clone();
    v[20..28].copy_from_slice(&(MAX_PAYLOAD + 1).to_le_bytes());
    assert_eq!(MapBundle::decode(&v).unwrap_err(), BundleError::TooLarge("payload"));
    // A payload that claims to inflate 64 times more than stored: refused before inflating.
    let mut v = bytes.clone();
    let stored = u64::from_le_bytes(v[12..20].try_into().unwrap());
    v[20..28].copy_from_slice(&(stored * MAX_INFLATION + MIN_INFLATED_LIMIT).to_le_bytes());
    assert!(matches!(MapBundle::decode(&v).unwrap_err(), BundleError::TooLarge(m) if m.contains("64 times")));
    // A payload that inflates to more than the header says: refused, not allocated.
    let mut v = bytes.clone();
    v[20..28].copy_from_slice(&100u64.to_le_bytes());
    assert_eq!(MapBundle::decode(&v).unwrap_err(), BundleError::Corrupt("compressed payload"));
    let mut v = bytes.clone();
    v[10] = 0x80;
    assert_eq!(MapBundle::decode(&v).unwrap_err(), BundleError::Corrupt("unknown header flags"));
    let mut v = bytes.clone();
    let last = v.len() - 1;
    v[last] ^= 0x40;
    assert_eq!(MapBundle::decode(&v).unwrap_err(), BundleError::Checksum);
    for cut in [HEADER_LEN, HEADER_LEN + 6, bytes.len() / 2, bytes.len() - 1] {
        assert_eq!(
            MapBundle::decode(&bytes[..cut]).unwrap_err(),
            BundleError::Truncated("payload"),
            "cut {cut}"
        );
    }
}

/// A valid header (compressed, checksummed) around a raw payload, so that the decoder gets
/// past the checksum to the section parser.
fn seal(payload: &[u8]) -> Vec<u8> {
    frame(FORMAT_VERSION, payload)
}

/// The raw payload of an encoded bundle.
fn unseal(bytes: &[u8]) -> Vec<u8> {
    miniz_oxide::inflate::decompress_to_vec(&bytes[HEADER_LEN..]).unwrap()
}

#[test]
fn oversized_and_inconsistent_sections_are_refused() {
    // A Wi-Fi section claiming four billion fields in a few bytes.
    let mut w = Writer(Vec::new());
    let raw = unseal(&sample_bundle().encode());
    // Keep PROV and PLAN from a real bundle, then a lying WIFI section.
    let mut r = Reader { b: &raw, what: "" };
    for _ in 0..2 {
        let tag = r.take(4).unwrap().to_vec();
        let n = r.u32().unwrap();
        let body = r.take(n as usize).unwrap().to_vec();
        w.section(&tag.try_into().unwrap(), &body);
    }
    let mut lie = Writer(Vec::new());
    lie.u32(u32::MAX);
    lie.u64(1);
    w.section(b"WIFI", &lie.0);
    assert!(matches!(MapBundle::decode(&seal(&w.0)).unwrap_err(), BundleError::Corrupt(_)));
    // A grid claiming 2^32 cells.
    let mut v = raw.clone();
    // The first Wi-Fi field's mean grid: its nx and ny (after the fixed part).
    let wifi_at = find_section(&v, b"WIFI").unwrap();
    let grid_at = wifi_at + 4 + 8 + 8 + 24 + 4 + 8;
    v[grid_at + 24..grid_at + 28].copy_from_slice(&u32::MAX.to_le_bytes());
    v[grid_at + 28..grid_at + 32].copy_from_slice(&u32::MAX.to_le_bytes());
    assert_eq!(MapBundle::decode(&seal(&v)).unwrap_err(), BundleError::TooLarge("grid cells"));
    // Missing sections.
    let mut w = Writer(Vec::new());
    w.section(b"PROV", b"{}");
    assert_eq!(MapBundle::decode(&seal(&w.0)).unwrap_err(), BundleError::Missing("PLAN"));
    // An uncompressed payload (flag clear) is read as well.
    let mut v = seal(&raw);
    v[10] = 0;
    let crc = crc32(&raw);
    let mut plain = v[..HEADER_LEN].to_vec();
    plain[12..20].copy_from_slice(&(raw.len() as u64).to_le_bytes());
    plain[28..32].copy_from_slice(&crc.to_le_bytes());
    plain.extend_from_slice(&raw);
    assert!(MapBundle::decode(&plain).is_ok());
}

fn find_section(v: &[u8], tag: &[u8; 4]) -> Option<usize> {
    let mut at = 0;
    while at + 8 <= v.len() {
        let n = u32::from_le_bytes(v[at + 4..at + 8].try_into().ok()?) as usize;
        if &v[at..at + 4] == tag {
            return Some(at + 8);
        }
        at += 8 + n;
    }
    None
}

/// Random byte mutations, of the file (reaching header, checksum and inflate) and of the raw
/// payload re-sealed (reaching the section parser): decoding never panics, and whatever it
/// accepts is internally consistent.
#[test]
fn random_mutations_never_panic() {
    use rand::{RngExt, SeedableRng};
    let bytes = sample_bundle().encode();
    let raw = unseal(&bytes);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for round in 0..3000 {
        let mut v = if round % 2 == 0 { raw.clone() } else { bytes.clone() };
        for _ in 0..rng.random_range(1..6) {
            let i = rng.random_range(0..v.len());
            match rng.random_range(0..3) {
                0 => v[i] = rng.random(),
                1 => v[i] ^= 1 << rng.random_range(0..8),
                _ => {
                    let n = rng.random_range(0..v.len());
                    v.truncate(n.max(1));
                }
            }
        }
        let v = if round % 2 == 0 { seal(&v) } else { v };
        if let Ok(b) = MapBundle::decode(&v) {
            for f in b.wifi.fields() {
                assert!(f.grid.is_consistent());
                let _ = f.predict(Vec2::new(3.0, 4.0));
            }
            if let Some(m) = &b.magnetic {
                let _ = m.predict(Vec2::new(3.0, 4.0));
            }
        }
    }
}

#[test]
fn crc32_matches_the_standard_check_value() {
    assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
}
