//! The map bundle (`.lsmap`): what a phone downloads for one floor — the floor plan, the Wi-Fi
//! maps of every kept BSSID, the magnetic map, hyper-parameters and provenance.
//!
//! Layout (little-endian):
//!
//! ```text
//! 0   magic     8 bytes  "LSMAP\0\r\n"   (the CR LF catches text-mode mangling)
//! 8   version   u16      FORMAT_VERSION
//! 10  flags     u16      bit 0: the payload is DEFLATE-compressed (raw deflate)
//! 12  stored    u64      payload bytes in the file
//! 20  length    u64      payload bytes once inflated (≤ MAX_PAYLOAD)
//! 28  crc32     u32      CRC-32 (IEEE) of the stored payload
//! 32  payload   sections: tag [u8; 4], length u32, body
//!     "PROV" JSON  {surveys, created_unix_s, tool, step_model, wifi_scan_correlation}
//!     "PLAN" JSON  {floor_id, outline, areas, lines} (the plan's own serde form)
//!     "WIFI" u32 count, then per BSSID: bssid u64, mean f64, σf² f64, ℓ f64, σn² f64,
//!            observations u32, p_detect_outside f64, mean spec, nx·ny u8 RSSI levels,
//!            coarse spec, nx·ny u8 latent-std levels, nx·ny u8 detection levels
//!            (spec: origin x f64, y f64, cell f64, nx u32, ny u32; planes row delta-coded)
//!     "WALK" spec, nx·ny u8 (1: within 2 m of a survey path), optional
//!     "MAGN" samples u64, then east, north, up, magnitude: σf² f64, ℓ f64, σn² f64, mean f64,
//!            mean grid (u16), std grid (u8)
//! grid: origin x f64, y f64, cell f64, nx u32, ny u32, offset f32, step f32, nx·ny values,
//!       each row delta-coded (value − left neighbour, wrapping), u16 grids as a low-byte plane
//!       then a high-byte plane — smooth fields become runs of small numbers that DEFLATE
//!       packs tightly (the PNG "Sub" filter).
//! ```
//!
//! Decoding untrusted bytes never panics and never allocates more than the input justifies:
//! every count and grid size is checked against the bytes actually present (and against
//! fixed limits) before anything is allocated; unknown sections are skipped (forward
//! compatibility within a version); a wrong version is refused.

pub mod build;
mod venue;

use crate::event::MacAddress;
use crate::field::gp::SeHyper;
use crate::field::grid::{GridSpec, Quant, QuantGrid};
use crate::field::magnetic::{MagComponent, MagneticMap};
use crate::field::walkable::WalkableGrid;
use crate::field::wifi::{CoarseGrids, FieldHead, WifiField, WifiMap};
use crate::geometry::{Area, FloorPlan, Polygon, Wall};
use alloc::string::{String, ToString};
use alloc::vec::Vec;
use serde::{Deserialize, Serialize};

pub const MAGIC: [u8; 8] = *b"LSMAP\0\r\n";
/// The format of a single-floor bundle.
pub const FORMAT_VERSION: u16 = 1;
/// The format of a venue (floors, connectors, georeference; [`crate::venue`]).
pub const VENUE_FORMAT_VERSION: u16 = 2;
const HEADER_LEN: usize = 32;
const FLAG_DEFLATE: u16 = 1;
/// Largest payload accepted (bytes).
pub const MAX_PAYLOAD: u64 = 256 << 20;
/// A compressed payload may inflate to at most this many times its stored size (or
/// [`MIN_INFLATED_LIMIT`]); real bundles inflate 3 to 6 times.
pub const MAX_INFLATION: u64 = 64;
/// The inflation limit of a small payload (bytes).
pub const MIN_INFLATED_LIMIT: u64 = 1 << 20;
/// Largest grid accepted (cells).
pub const MAX_GRID_CELLS: u64 = 16 << 20;

/// Why a bundle was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BundleError {
    #[error("not a map bundle (bad magic)")]
    BadMagic,
    #[error("map bundle format version {0} is not supported (this build reads version {FORMAT_VERSION})")]
    UnsupportedVersion(u16),
    #[error("map bundle is truncated: {0}")]
    Truncated(&'static str),
    #[error("map bundle checksum mismatch: the file is corrupt")]
    Checksum,
    #[error("map bundle is too large: {0}")]
    TooLarge(&'static str),
    #[error("map bundle is corrupt: {0}")]
    Corrupt(&'static str),
    #[error("map bundle has a bad floor plan: {0}")]
    Plan(String),
    #[error("map bundle lacks the {0} section")]
    Missing(&'static str),
    #[error("this map bundle holds a venue of several floors: open it as a venue")]
    Venue,
    #[error("map bundle has a bad venue: {0}")]
    BadVenue(String),
}

/// Where a bundle came from.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Provenance {
    pub surveys: Vec<String>,
    pub created_unix_s: u64,
    pub tool: String,
    /// The step-length model and calibration fitted on the survey taps (cadence weight,
    /// stride scale, heading offset of the floor against magnetic north), for localizers that
    /// have no survey of their own.
    pub step_model: Option<crate::gait::track::StepModel>,
    /// The equicorrelation of one scan's RSSI residuals measured on the surveys
    /// (`field::wifi::scan_correlation`): the localizer's scan weight.
    pub wifi_scan_correlation: Option<f64>,
}

/// A decoded bundle.
#[derive(Debug, Clone)]
pub struct MapBundle {
    pub plan: FloorPlan,
    pub wifi: WifiMap,
    pub magnetic: Option<MagneticMap>,
    /// Where the surveys walked (the particle filter's path prior).
    pub walkable: Option<WalkableGrid>,
    pub provenance: Provenance,
}

#[derive(Serialize, Deserialize)]
struct PlanRecord {
    floor_id: String,
    outline: Vec<Polygon>,
    areas: Vec<Area>,
    lines: Vec<Wall>,
}

const fn crc_table() -> [u32; 256] {
    let mut t = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
            k += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
}

static CRC_TABLE: [u32; 256] = crc_table();

/// CRC-32 (IEEE 802.3, as zlib and PNG).
pub fn crc32(data: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in data {
        c = CRC_TABLE[((c ^ b as u32) & 0xFF) as usize] ^ (c >> 8);
    }
    c ^ 0xFFFF_FFFF
}

struct Writer(Vec<u8>);

impl Writer {
    fn u16(&mut self, v: u16) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f32(&mut self, v: f32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn section(&mut self, tag: &[u8; 4], body: &[u8]) {
        self.0.extend_from_slice(tag);
        self.u32(body.len() as u32);
        self.0.extend_from_slice(body);
    }
    fn spec(&mut self, s: &GridSpec) {
        self.f64(s.origin[0]);
        self.f64(s.origin[1]);
        self.f64(s.cell_m);
        self.u32(s.nx);
        self.u32(s.ny);
    }
    fn grid<T: Quant + Bytes>(&mut self, g: &QuantGrid<T>) {
        self.spec(&g.spec);
        self.f32(g.offset);
        self.f32(g.step);
        T::put_rows(&g.data, g.spec.nx as usize, &mut self.0);
    }
    fn hyper(&mut self, h: &SeHyper) {
        self.f64(h.signal_var);
        self.f64(h.length_scale_m);
        self.f64(h.noise_var);
    }
}

/// Row-delta encoding of grid values (see the module docs).
pub trait Bytes: Sized + Copy {
    const SIZE: usize;
    fn put_rows(v: &[Self], nx: usize, out: &mut Vec<u8>);
    /// Decodes `raw` (exactly `cells · SIZE` bytes).
    fn get_rows(raw: &[u8], nx: usize) -> Vec<Self>;
}

impl Bytes for u8 {
    const SIZE: usize = 1;
    fn put_rows(v: &[u8], nx: usize, out: &mut Vec<u8>) {
        for row in v.chunks(nx.max(1)) {
            let mut prev = 0u8;
            for &x in row {
                out.push(x.wrapping_sub(prev));
                prev = x;
            }
        }
    }
    fn get_rows(raw: &[u8], nx: usize) -> Vec<u8> {
        let mut out = Vec::with_capacity(raw.len());
        for row in raw.chunks(nx.max(1)) {
            let mut prev = 0u8;
            for &d in row {
                prev = prev.wrapping_add(d);
                out.push(prev);
            }
        }
        out
    }
}

impl Bytes for u16 {
    const SIZE: usize = 2;
    fn put_rows(v: &[u16], nx: usize, out: &mut Vec<u8>) {
        let mut deltas = Vec::with_capacity(v.len());
        for row in v.chunks(nx.max(1)) {
            let mut prev = 0u16;
            for &x in row {
                deltas.push(x.wrapping_sub(prev));
                prev = x;
            }
        }
        out.extend(deltas.iter().map(|d| (d & 0xFF) as u8));
        out.extend(deltas.iter().map(|d| (d >> 8) as u8));
    }
    fn get_rows(raw: &[u8], nx: usize) -> Vec<u16> {
        let n = raw.len() / 2;
        let (lo, hi) = raw.split_at(n);
        let mut out = Vec::with_capacity(n);
        for r in 0..n.div_ceil(nx.max(1)) {
            let mut prev = 0u16;
            for i in r * nx..((r + 1) * nx).min(n) {
                prev = prev.wrapping_add(lo[i] as u16 | (hi[i] as u16) << 8);
                out.push(prev);
            }
        }
        out
    }
}

/// A section's tag and body.
type Section<'a> = (&'a [u8], &'a [u8]);

struct Reader<'a> {
    b: &'a [u8],
    what: &'static str,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], BundleError> {
        if self.b.len() < n {
            return Err(BundleError::Truncated(self.what));
        }
        let (h, t) = self.b.split_at(n);
        self.b = t;
        Ok(h)
    }
    /// The next section (tag and body), `None` at the end.
    fn section(&mut self) -> Result<Option<Section<'a>>, BundleError> {
        if self.b.is_empty() {
            return Ok(None);
        }
        let tag = self.take(4)?;
        let n = self.u32()? as usize;
        Ok(Some((tag, self.take(n)?)))
    }
    fn u32(&mut self) -> Result<u32, BundleError> {
        let s = self.take(4)?;
        Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }
    fn u64(&mut self) -> Result<u64, BundleError> {
        let s = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(s);
        Ok(u64::from_le_bytes(a))
    }
    fn f32(&mut self) -> Result<f32, BundleError> {
        Ok(f32::from_bits(self.u32()?))
    }
    fn f64(&mut self) -> Result<f64, BundleError> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn finite(&mut self) -> Result<f64, BundleError> {
        let v = self.f64()?;
        if v.is_finite() { Ok(v) } else { Err(BundleError::Corrupt("non-finite number")) }
    }
    fn positive(&mut self) -> Result<f64, BundleError> {
        let v = self.finite()?;
        if v > 0.0 { Ok(v) } else { Err(BundleError::Corrupt("non-positive parameter")) }
    }
    fn hyper(&mut self) -> Result<SeHyper, BundleError> {
        Ok(SeHyper {
            signal_var: self.positive()?,
            length_scale_m: self.positive()?,
            noise_var: self.positive()?,
        })
    }
    /// A grid spec and its cell count, checked against the limits.
    fn spec(&mut self) -> Result<(GridSpec, u64), BundleError> {
        let spec = GridSpec {
            origin: [self.finite()?, self.finite()?],
            cell_m: self.positive()?,
            nx: self.u32()?,
            ny: self.u32()?,
        };
        let cells = spec.nx as u64 * spec.ny as u64;
        if cells == 0 {
            return Err(BundleError::Corrupt("empty grid"));
        }
        if cells > MAX_GRID_CELLS {
            return Err(BundleError::TooLarge("grid cells"));
        }
        Ok((spec, cells))
    }
    fn grid<T: Quant + Bytes>(&mut self) -> Result<QuantGrid<T>, BundleError> {
        let (spec, cells) = self.spec()?;
        let (offset, step) = (self.f32()?, self.f32()?);
        // The bytes must be present before anything is allocated.
        let raw = self.take(cells as usize * T::SIZE)?;
        let data: Vec<T> = T::get_rows(raw, spec.nx as usize);
        let g = QuantGrid { spec, offset, step, data };
        if !g.is_consistent() {
            return Err(BundleError::Corrupt("grid"));
        }
        Ok(g)
    }
}

/// A file around `payload`: header (version, DEFLATE, lengths, CRC-32) and the compressed
/// payload.
pub(crate) fn frame(version: u16, payload: &[u8]) -> Vec<u8> {
    let stored = miniz_oxide::deflate::compress_to_vec(payload, 6);
    let mut out = Writer(Vec::with_capacity(HEADER_LEN + stored.len()));
    out.0.extend_from_slice(&MAGIC);
    out.u16(version);
    out.u16(FLAG_DEFLATE);
    out.u64(stored.len() as u64);
    out.u64(payload.len() as u64);
    out.u32(crc32(&stored));
    out.0.extend_from_slice(&stored);
    out.0
}

impl MapBundle {
    /// The bundle's sections (the payload of a version-1 file, or one floor of a venue).
    pub(crate) fn encode_payload(&self) -> Vec<u8> {
        let mut payload = Writer(Vec::new());
        let prov = serde_json::to_vec(&self.provenance).unwrap_or_default();
        payload.section(b"PROV", &prov);
        let rec = PlanRecord {
            floor_id: self.plan.floor_id.clone(),
            outline: self.plan.outline.clone(),
            areas: self.plan.areas.clone(),
            lines: self.plan.lines.clone(),
        };
        payload.section(b"PLAN", &serde_json::to_vec(&rec).unwrap_or_default());
        let mut w = Writer(Vec::new());
        w.u32(self.wifi.fields().len() as u32);
        for f in self.wifi.fields() {
            w.u64(f.bssid.0);
            w.f64(f.mean_dbm);
            w.hyper(&f.hyper);
            w.u32(f.observations);
            w.f64(f.p_detect_outside);
            w.spec(&f.grid.spec);
            let mean: Vec<u8> = f.grid.cells.iter().map(|c| c[0]).collect();
            u8::put_rows(&mean, f.grid.spec.nx as usize, &mut w.0);
            w.spec(&f.coarse.spec);
            u8::put_rows(&f.coarse.std, f.coarse.spec.nx as usize, &mut w.0);
            u8::put_rows(&f.coarse.detect, f.coarse.spec.nx as usize, &mut w.0);
        }
        payload.section(b"WIFI", &w.0);
        if let Some(g) = &self.walkable {
            let mut w = Writer(Vec::new());
            w.spec(&g.spec);
            u8::put_rows(&g.cells, g.spec.nx as usize, &mut w.0);
            payload.section(b"WALK", &w.0);
        }
        if let Some(m) = &self.magnetic {
            let mut w = Writer(Vec::new());
            w.u64(m.samples);
            for c in &m.components {
                w.hyper(&c.hyper);
                w.f64(c.mean_ut);
                w.grid(&c.mean);
                w.grid(&c.std);
            }
            payload.section(b"MAGN", &w.0);
        }
        payload.0
    }

    /// Encodes the bundle.
    pub fn encode(&self) -> Vec<u8> {
        frame(FORMAT_VERSION, &self.encode_payload())
    }

    /// A bundle file around an uncompressed `payload` (its sections), with a valid header and
    /// checksum — for fuzzing the section decoders behind the checksum.
    #[doc(hidden)]
    pub fn frame_uncompressed(version: u16, payload: &[u8]) -> Vec<u8> {
        let mut out = Writer(Vec::with_capacity(HEADER_LEN + payload.len()));
        out.0.extend_from_slice(&MAGIC);
        out.u16(version);
        out.u16(0);
        out.u64(payload.len() as u64);
        out.u64(payload.len() as u64);
        out.u32(crc32(payload));
        out.0.extend_from_slice(payload);
        out.0
    }

    /// The uncompressed payload (sections) of a valid bundle file — the inverse of
    /// [`MapBundle::frame_uncompressed`], for seeding fuzz corpora.
    #[doc(hidden)]
    pub fn payload_of(bytes: &[u8]) -> Result<(u16, Vec<u8>), BundleError> {
        let (version, payload) = unframe(bytes)?;
        Ok((version, payload.into_owned()))
    }

    /// Decodes and validates a single-floor bundle (format version 1). A venue file is
    /// refused with [`BundleError::Venue`]: open it with [`crate::venue::Venue::decode`].
    pub fn decode(bytes: &[u8]) -> Result<MapBundle, BundleError> {
        let (version, payload) = unframe(bytes)?;
        if version != FORMAT_VERSION {
            return Err(BundleError::Venue);
        }
        MapBundle::decode_payload(&payload)
    }

    /// A bundle from its sections.
    pub(crate) fn decode_payload(payload: &[u8]) -> Result<MapBundle, BundleError> {
        let mut r = Reader { b: payload, what: "section" };
        let (mut prov, mut plan, mut wifi, mut magnetic, mut walkable) = (None, None, None, None, None);
        while let Some((tag, body)) = r.section()? {
            match tag {
                b"PROV" => {
                    prov = Some(
                        serde_json::from_slice::<Provenance>(body)
                            .map_err(|_| BundleError::Corrupt("provenance"))?,
                    )
                }
                b"PLAN" => {
                    let rec: PlanRecord =
                        serde_json::from_slice(body).map_err(|_| BundleError::Corrupt("floor plan JSON"))?;
                    plan = Some(
                        FloorPlan::new(rec.floor_id, rec.outline, rec.areas, rec.lines)
                            .map_err(|e| BundleError::Plan(e.to_string()))?,
                    );
                }
                b"WIFI" => wifi = Some(decode_wifi(body)?),
                b"MAGN" => magnetic = Some(decode_magnetic(body)?),
                b"WALK" => {
                    let mut r = Reader { b: body, what: "WALK section" };
                    let (spec, n) = r.spec()?;
                    let cells = u8::get_rows(r.take(n as usize)?, spec.nx as usize);
                    walkable = Some(WalkableGrid { spec, cells });
                }
                _ => {} // a newer writer's optional section
            }
        }
        Ok(MapBundle {
            plan: plan.ok_or(BundleError::Missing("PLAN"))?,
            wifi: wifi.ok_or(BundleError::Missing("WIFI"))?,
            magnetic,
            walkable,
            provenance: prov.unwrap_or_default(),
        })
    }
}

/// The format version and the (inflated) payload of a bundle file, after every check of the
/// header: magic, a known version, flags, lengths within the limits, the checksum.
pub(crate) fn unframe(bytes: &[u8]) -> Result<(u16, alloc::borrow::Cow<'_, [u8]>), BundleError> {
    use alloc::borrow::Cow;
    if bytes.len() < HEADER_LEN {
        return Err(if bytes.len() >= 8 && bytes[..8] != MAGIC {
            BundleError::BadMagic
        } else {
            BundleError::Truncated("header")
        });
    }
    if bytes[..8] != MAGIC {
        return Err(BundleError::BadMagic);
    }
    let mut h = Reader { b: &bytes[8..HEADER_LEN], what: "header" };
    let vf = h.u32()?;
    let (version, flags) = ((vf & 0xFFFF) as u16, (vf >> 16) as u16);
    if version != FORMAT_VERSION && version != VENUE_FORMAT_VERSION {
        return Err(BundleError::UnsupportedVersion(version));
    }
    if flags & !FLAG_DEFLATE != 0 {
        return Err(BundleError::Corrupt("unknown header flags"));
    }
    let (stored_len, len) = (h.u64()?, h.u64()?);
    let crc = h.u32()?;
    if len > MAX_PAYLOAD || stored_len > MAX_PAYLOAD {
        return Err(BundleError::TooLarge("payload"));
    }
    if flags & FLAG_DEFLATE != 0 && len > stored_len.saturating_mul(MAX_INFLATION).max(MIN_INFLATED_LIMIT) {
        return Err(BundleError::TooLarge("payload would inflate to more than 64 times its stored size"));
    }
    let stored = &bytes[HEADER_LEN..];
    if (stored.len() as u64) < stored_len {
        return Err(BundleError::Truncated("payload"));
    }
    let stored = &stored[..stored_len as usize];
    if crc32(stored) != crc {
        return Err(BundleError::Checksum);
    }
    let payload: Cow<'_, [u8]> = if flags & FLAG_DEFLATE != 0 {
        // Never inflate past the length the header promised.
        Cow::Owned(
            miniz_oxide::inflate::decompress_to_vec_with_limit(stored, len as usize)
                .map_err(|_| BundleError::Corrupt("compressed payload"))?,
        )
    } else {
        Cow::Borrowed(stored)
    };
    if payload.len() as u64 != len {
        return Err(BundleError::Corrupt("payload length differs from the header"));
    }
    Ok((version, payload))
}

fn decode_wifi(body: &[u8]) -> Result<WifiMap, BundleError> {
    let mut r = Reader { b: body, what: "WIFI section" };
    let count = r.u32()? as usize;
    // Each field takes at least its fixed part plus three one-cell grids.
    const MIN_FIELD: usize = 8 + 8 + 24 + 4 + 8 + 2 * 32 + 3;
    if count > body.len() / MIN_FIELD {
        return Err(BundleError::Corrupt("Wi-Fi field count exceeds the section"));
    }
    let mut fields = Vec::with_capacity(count);
    for _ in 0..count {
        let bssid = r.u64()?;
        if bssid > MacAddress::MAX {
            return Err(BundleError::Corrupt("BSSID"));
        }
        let mean_dbm = r.finite()?;
        let hyper = r.hyper()?;
        let observations = r.u32()?;
        let p = r.finite()?;
        if !(0.0..=1.0).contains(&p) {
            return Err(BundleError::Corrupt("detection probability"));
        }
        // Every plane must be present before anything is allocated for it.
        let (fine, n) = r.spec()?;
        let mean = u8::get_rows(r.take(n as usize)?, fine.nx as usize);
        let (cspec, m) = r.spec()?;
        let std = u8::get_rows(r.take(m as usize)?, cspec.nx as usize);
        let detect = u8::get_rows(r.take(m as usize)?, cspec.nx as usize);
        let coarse = CoarseGrids { spec: cspec, std, detect };
        let head = FieldHead { bssid: MacAddress(bssid), hyper, mean_dbm, observations, p_detect_outside: p };
        fields.push(WifiField::from_parts(head, fine, mean, coarse));
    }
    Ok(WifiMap::new(fields))
}

fn decode_magnetic(body: &[u8]) -> Result<MagneticMap, BundleError> {
    let mut r = Reader { b: body, what: "MAGN section" };
    let samples = r.u64()?;
    let mut comp = || -> Result<MagComponent, BundleError> {
        let hyper = r.hyper()?;
        let mean_ut = r.finite()?;
        Ok(MagComponent { hyper, mean_ut, mean: r.grid::<u16>()?, std: r.grid::<u8>()? })
    };
    let (e, n, u, m) = (comp()?, comp()?, comp()?, comp()?);
    let map = MagneticMap { components: [e, n, u, m], samples };
    if !map.is_consistent() {
        return Err(BundleError::Corrupt("magnetic grids differ in extent"));
    }
    Ok(map)
}

#[cfg(test)]
pub(crate) mod tests;
