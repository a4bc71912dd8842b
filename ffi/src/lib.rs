//! lodestone-ffi: the phone-facing SDK.
//!
//! At this stage it exports only the version; the positioning session, survey recorder, map
//! builder and the JNI batch path are built over `lodestone-core` in the SDK issue. Exported
//! items are thin wrappers: all logic stays in core.

uniffi::setup_scaffolding!();

/// The Lodestone version this library was built from.
#[uniffi::export]
pub fn lodestone_version() -> String {
    lodestone_core::VERSION.to_string()
}

#[cfg(test)]
mod tests {
    #[test]
    fn version_matches_core() {
        assert_eq!(super::lodestone_version(), lodestone_core::VERSION);
        assert!(!super::lodestone_version().is_empty());
    }
}
