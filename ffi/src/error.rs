//! The public error family. Few variants, each one an action the app can take: fix its input,
//! fetch another map, check storage, or report a bug (`Internal`). Every core error is mapped
//! here, in one place.

/// What went wrong, as the app sees it (Kotlin: `LodestoneException.*`).
#[derive(Debug, Clone, PartialEq, thiserror::Error, uniffi::Error)]
pub enum LodestoneError {
    /// A sample or argument the SDK cannot use: NaN or infinite values, timestamps before the
    /// stream's previous one, wrong array lengths, an unknown sensor id. Nothing else of the
    /// call was lost: valid samples of a batch are used.
    #[error("invalid input: {reason}")]
    InvalidInput { reason: String },
    /// The map bundle is corrupt, truncated, of an unknown version, or empty.
    #[error("invalid map: {reason}")]
    InvalidMap { reason: String },
    /// Reading or writing a file failed.
    #[error("i/o: {reason}")]
    Io { reason: String },
    /// A native handle that names no live session (closed, or never issued).
    #[error("stale or unknown session handle {handle}")]
    StaleHandle { handle: i64 },
    /// The session was stopped ([`stop`](crate::PositioningSession::stop)): it takes no more
    /// input.
    #[error("the session is stopped")]
    Stopped,
    /// A bug in Lodestone: please report it with the message.
    #[error("internal error: {reason}")]
    Internal { reason: String },
}

impl LodestoneError {
    pub(crate) fn input(reason: impl Into<String>) -> Self {
        LodestoneError::InvalidInput { reason: reason.into() }
    }
}

impl From<lodestone_core::bundle::BundleError> for LodestoneError {
    fn from(e: lodestone_core::bundle::BundleError) -> Self {
        LodestoneError::InvalidMap { reason: e.to_string() }
    }
}

impl From<lodestone_core::log::LogError> for LodestoneError {
    fn from(e: lodestone_core::log::LogError) -> Self {
        LodestoneError::Io { reason: e.to_string() }
    }
}

impl From<lodestone_core::event::EventError> for LodestoneError {
    fn from(e: lodestone_core::event::EventError) -> Self {
        LodestoneError::InvalidInput { reason: e.to_string() }
    }
}

impl From<std::io::Error> for LodestoneError {
    fn from(e: std::io::Error) -> Self {
        LodestoneError::Io { reason: e.to_string() }
    }
}
