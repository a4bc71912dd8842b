//! # lodestone-core
//!
//! The portable heart of Lodestone, an indoor positioning SDK. This crate is `no_std` + `alloc`
//! by default-features-off; the `std` feature (on by default) adds desktop extras: MCAP sensor
//! logs, GeoJSON floor plans and the importer for the public ILC 2.0 phone traces.
//!
//! Modules:
//! - [`event`]: the sensor event model (time in `i64` nanoseconds, SI units).
//! - [`geometry`]: 2-D points, segments, polygons and the [`geometry::FloorPlan`] with its wall index.
//! - [`bundle`]: the `.lsmap` map bundle (floor plan, Wi-Fi and magnetic maps), safe to decode.
//! - [`venue`]: a building's floors, connectors and georeference (WGS84).
//! - [`eval`]: scoring of position estimates against ground truth (percentiles, time to fix).
//! - [`field`]: Gaussian-process Wi-Fi and magnetic maps learned from survey walks.
//! - [`filter`]: the shared filter toolbox (particle filter).
//! - [`phone`]: the pedestrian localizer (particle filter with walls, Wi-Fi and magnetic maps).
//! - [`pdr`]: the placeholder dead-reckoning baseline (OS rotation vector + fixed stride).
//! - `log` (std): MCAP log writer and streaming reader.
//! - `ilc` (std): importer for Indoor Location Competition 2.0 traces and floors.
//! - `geojson` (std): floor plan GeoJSON read/write.
//!
//! Conventions: world frame of a floor is x east, y north, metres, origin at the plan's south-west
//! corner, z up. Headings (`heading_world_rad`) are measured counter-clockwise from +x (east).
#![cfg_attr(not(feature = "std"), no_std)]
#![forbid(unsafe_code)]

extern crate alloc;

pub mod bundle;
#[cfg(feature = "conveyor")]
pub mod conveyor;
pub mod eval;
pub mod event;
pub mod exec;
pub mod field;
pub mod filter;
pub mod gait;
pub mod geometry;
#[cfg(feature = "humanoid")]
pub mod humanoid;
pub mod math;
pub mod orientation;
pub mod pdr;
pub mod phone;
pub mod random;
#[cfg(feature = "sim")]
pub mod sim;
pub mod venue;

#[cfg(feature = "std")]
pub mod geojson;
#[cfg(feature = "std")]
pub mod ilc;
#[cfg(feature = "std")]
pub mod log;

/// The crate version, as exported to the SDK.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
