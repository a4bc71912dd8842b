//! lodestone-ffi: the phone-facing SDK over `lodestone-core`.
//!
//! - [`session::PositioningSession`]: push sensor data, get positions (uniffi: Kotlin package
//!   `dev.lodestone`, Python, Swift).
//! - [`builder::MapBuilder`]: a map bundle from survey logs, on the device.
//! - [`recorder::SurveyRecorder`]: record a survey walk with position taps into an MCAP log.
//! - [`replay::RecordedLog`]: the events of a log, for a replay through the session.
//! - [`jni_batch`]: the JNI fast path for high-rate IMU batches (`dev.lodestone.NativeSensors`).
//!
//! Thin by rule: records here mirror core's types so that core never depends on uniffi or JNI;
//! all positioning logic stays in core. Errors: [`error::LodestoneError`]. A Rust panic in an
//! exported call becomes `InternalException` on the foreign side (uniffi catches it).

uniffi::setup_scaffolding!();

pub mod builder;
pub mod error;
#[cfg(feature = "testing")]
pub mod fuzzing;
pub mod jni_batch;
pub mod recorder;
pub mod replay;
pub mod session;
#[cfg(feature = "testing")]
pub mod soak;

pub use builder::MapBuilder;
pub use error::LodestoneError;
pub use recorder::SurveyRecorder;
pub use replay::{LoggedEvent, RecordedLog};
pub use session::{
    BleSighting, Position, PositionListener, PositioningSession, SessionConfig, SessionStats, WifiMode,
    WifiReading,
};

/// The Lodestone version this library was built from.
#[uniffi::export]
pub fn lodestone_version() -> String {
    lodestone_core::VERSION.to_string()
}

/// Test hook (feature `testing` only): panics inside an exported call, so that binding tests
/// can check that a Rust panic arrives as an internal exception and the library keeps
/// working afterwards.
#[cfg(feature = "testing")]
#[uniffi::export]
pub fn lodestone_test_panic(message: String) {
    panic!("{message}");
}

#[cfg(all(test, unix))]
mod crash_tests;
#[cfg(all(test, feature = "testing"))]
mod misuse_tests;
#[cfg(all(test, feature = "testing"))]
mod tests;
