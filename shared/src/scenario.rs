//! CONTRACT SKELETON (physics helper replaces the bodies, keeps these names and signatures).
//! The scenario document: one simulation's bridge, vehicle, road, speed, approach and solver.

use crate::validation::ValidationErrors;

/// A validated scenario document (physics.md; every field in SI units).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Scenario {
    /// Vehicle speed (m/s); absent in the scenario of a study, whose speed is an input.
    pub speed: Option<f64>,
}

impl Scenario {
    /// Parses and validates a scenario from JSON, naming bad fields under `prefix`
    /// (`model.scenario` inside a study).
    pub fn from_value(_value: &serde_json::Value, _prefix: &str) -> Result<Self, ValidationErrors> {
        todo!("physics")
    }

    /// Parses and validates a scenario from JSON text.
    pub fn from_json_str(_text: &str) -> Result<Self, ValidationErrors> {
        todo!("physics")
    }
}
