//! A speed study's definition (docs/physics.md §6.1): the `model` of a `speed_sweep` study
//! document, as the study definition reads it and the sweep validates it.

use serde::{Deserialize, Serialize};

/// A speed study (docs/physics.md §6.1): every speed of `speed` on every bridge of
/// `bridge_frequency`, the bridge's first frequency set through its `flexural_rigidity` at the
/// scenario's mass and span.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct SpeedSweepDefinition {
    /// A scenario document without `speed` and without `bridge.flexural_rigidity`
    /// (docs/physics.md); its road is the road of every run when `realisations` is 0.
    #[cfg_attr(feature = "openapi", schema(schema_with = crate::scenario::schema::sweep_ref))]
    pub scenario: serde_json::Value,
    /// The speeds, evenly spaced.
    pub speed: SpeedGrid,
    /// The bridges' first natural frequencies, evenly spaced.
    pub bridge_frequency: FrequencyGrid,
    /// Random roads per grid point, drawn from the scenario's road spectrum; 0 runs each point
    /// once on the scenario's road as given.
    #[serde(default)]
    pub realisations: u32,
}

/// Evenly spaced speeds `min, ..., max` (m/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct SpeedGrid {
    /// Lowest speed (m/s).
    pub min: f64,
    /// Highest speed (m/s); also the design speed that fixes each bridge's time step.
    pub max: f64,
    /// Number of speeds (`min` alone when 1).
    pub count: u32,
}

/// Evenly spaced first bridge frequencies `min_hz, ..., max_hz` (Hz).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct FrequencyGrid {
    /// Lowest first frequency (Hz).
    pub min_hz: f64,
    /// Highest first frequency (Hz).
    pub max_hz: f64,
    /// Number of bridges (`min_hz` alone when 1).
    pub count: u32,
}
