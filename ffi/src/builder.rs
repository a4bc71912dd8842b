//! `MapBuilder`: a floor's map bundle from survey logs, on the device — the same code as
//! `lodestone map build` (`lodestone_core::bundle::build::build_bundle`).

use crate::error::LodestoneError;
use std::path::PathBuf;
use std::sync::Mutex;

/// Collects survey logs (written by [`crate::SurveyRecorder`]) and builds the bundle that a
/// [`crate::PositioningSession`] opens. Building takes seconds per survey-hour: call it off the
/// UI thread.
#[derive(Debug, uniffi::Object)]
pub struct MapBuilder {
    plan: lodestone_core::geometry::FloorPlan,
    logs: Mutex<Vec<PathBuf>>,
}

#[uniffi::export]
impl MapBuilder {
    /// A builder for the floor described by `floorplan_geojson` (the floor plan format of
    /// docs/design.md: outline and walls in metres).
    #[uniffi::constructor]
    pub fn new(floorplan_geojson: String) -> Result<std::sync::Arc<Self>, LodestoneError> {
        let plan = lodestone_core::geojson::floorplan_from_geojson(&floorplan_geojson)
            .map_err(|e| LodestoneError::InvalidInput { reason: format!("floor plan: {e}") })?;
        Ok(std::sync::Arc::new(MapBuilder { plan, logs: Mutex::new(Vec::new()) }))
    }

    /// Adds a survey log (its file must exist; it is read by `build`).
    pub fn add_survey(&self, path: String) -> Result<(), LodestoneError> {
        let p = PathBuf::from(&path);
        if !p.is_file() {
            return Err(LodestoneError::Io { reason: format!("{path}: no such file") });
        }
        self.logs.lock().unwrap_or_else(|e| e.into_inner()).push(p);
        Ok(())
    }

    /// The bundle's bytes (`.lsmap`).
    pub fn build(&self) -> Result<Vec<u8>, LodestoneError> {
        use lodestone_core::bundle::build::{Origin, build_bundle};
        let logs = self.logs.lock().unwrap_or_else(|e| e.into_inner()).clone();
        let mut events = Vec::with_capacity(logs.len());
        for p in &logs {
            // A truncated survey gives what precedes the cut; a corrupt one is refused.
            let (log, _) = lodestone_core::log::read_log_recovering(p)
                .map_err(|e| LodestoneError::InvalidInput { reason: format!("{}: {e}", p.display()) })?;
            events.push(log.events);
        }
        let refs: Vec<&[lodestone_core::event::SensorEvent]> = events.iter().map(|e| e.as_slice()).collect();
        let (bundle, _) = build_bundle(
            self.plan.clone(),
            &refs,
            Origin::of_files(&logs),
            &Default::default(),
            &lodestone_core::exec::Threads::all_cores(),
            &lodestone_core::exec::Silent,
        )
        .map_err(|e| LodestoneError::InvalidInput { reason: e.to_string() })?;
        Ok(bundle.encode())
    }
}
