//! The scenario document: one simulation's bridge, vehicle, road, speed, approach and solver
//! (docs/physics.md). Its fields are a contract.
//!
//! Parse, don't validate: the JSON is read into private document types (serde, with
//! `deny_unknown_fields`, catches unknown fields and wrong types and names their path), then
//! parsed into domain types whose values are known to be in range. Every bound and default comes
//! from the one table in [`bounds`]. The `vehicle` and `road` members are sum types whose
//! variant is picked by a key (`preset`, `kind`, `profile`, or neither), so they are dispatched
//! by hand rather than through serde's buffered enums, which would lose the field path.
//!
//! A simulation's document carries its speed ([`SimulationScenario`]); a study's does not, its
//! speed being an input (the study parses its scenario as a [`ScenarioDocument`] and checks it).

mod beam;
pub mod bounds;
mod bridge;
mod road;
#[cfg(feature = "openapi")]
pub mod schema;
mod solver;
mod traffic;
mod vehicle;

pub use beam::{BeamSpec, Damage, Section, Segment, Support};
pub use bridge::BridgeSpec;
pub use road::{
    Amplitudes, EventKind, EventRoad, Formulation, MeasuredRoad, RandomRoad, RoadClass, RoadEvent,
    RoadSpec,
};
pub use solver::{Scheme, SolverSpec};
pub use traffic::{Direction, SpeedRule, TrafficVehicle};
pub use vehicle::{VehiclePreset, VehicleSpec};

use crate::validation::{from_value, join_path, parse_json, ValidationErrors};
use bounds::{APPROACH, SPEED};
use serde::Deserialize;

/// A vehicle speed within [`bounds::SPEED`] (m/s).
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
pub struct Speed(f64);

impl Speed {
    /// `value` (m/s), or the error naming `field` and the allowed range.
    pub fn new(value: f64, field: &str) -> Result<Self, ValidationErrors> {
        let mut errors = ValidationErrors::new();
        SPEED.check_at(&mut errors, field.to_string(), value);
        errors.into_result(Self(value))
    }

    /// The speed (m/s).
    pub fn get(self) -> f64 {
        self.0
    }
}

/// The document as serde sees it, before dispatching the sum-typed members.
#[derive(Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
struct ScenarioDoc {
    #[serde(default)]
    bridge: Option<bridge::BridgeDoc>,
    #[serde(default)]
    vehicle: Option<serde_json::Value>,
    #[serde(default)]
    road: Option<serde_json::Value>,
    #[serde(default)]
    speed: Option<f64>,
    #[serde(default)]
    approach: Option<f64>,
    #[serde(default)]
    solver: Option<solver::SolverDoc>,
    #[serde(default)]
    traffic: Option<serde_json::Value>,
}

/// What a simulation and a study share: bridge, vehicle, road, approach and solver, all parsed.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    bridge: BridgeSpec,
    vehicle: VehicleSpec,
    road: RoadSpec,
    approach: f64,
    solver: SolverSpec,
    traffic: Vec<TrafficVehicle>,
}

impl Scenario {
    /// The bridge; the Pirton Lane bridge when omitted.
    pub fn bridge(&self) -> &BridgeSpec {
        &self.bridge
    }
    /// The vehicle; the `paper_table2` truck when omitted; with a traffic, its first vehicle.
    pub fn vehicle(&self) -> &VehicleSpec {
        &self.vehicle
    }
    /// The traffic of several vehicles (docs/physics.md §9); empty when the scenario has one
    /// vehicle, forward at the run's speed (`vehicle`, or a traffic of one such).
    pub fn traffic(&self) -> &[TrafficVehicle] {
        &self.traffic
    }
    /// The road surface; smooth when omitted or `null`.
    pub fn road(&self) -> &RoadSpec {
        &self.road
    }
    /// Distance of the front axle before the bridge at t = 0 (m); the approach road is rigid.
    /// With a traffic, its first vehicle's approach, the origin of a random road's phases.
    pub fn approach(&self) -> f64 {
        self.approach
    }
    /// Integration scheme and time step.
    pub fn solver(&self) -> &SolverSpec {
        &self.solver
    }
}

/// A parsed scenario document: the scenario, and the speed it gives if any.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioDocument {
    /// Bridge, vehicle, road, approach and solver.
    pub scenario: Scenario,
    /// The document's `speed`, when given.
    pub speed: Option<Speed>,
}

impl ScenarioDocument {
    /// Parses a scenario document, naming bad fields under `prefix` (`model.scenario` inside a
    /// study) and reporting every problem at once.
    pub fn from_value(value: &serde_json::Value, prefix: &str) -> Result<Self, ValidationErrors> {
        let doc: ScenarioDoc = from_value(value, prefix)?;
        let mut errors = ValidationErrors::new();
        let bridge = BridgeSpec::parse(doc.bridge.unwrap_or_default(), prefix, &mut errors);
        let speed = doc
            .speed
            .map(|v| SPEED.check_at(&mut errors, join_path(prefix, SPEED.field), v));
        let mut approach = APPROACH.parse(&mut errors, prefix, doc.approach);
        let solver = solver::SolverSpec::parse(doc.solver.unwrap_or_default(), prefix, &mut errors);
        let vehicle_path = join_path(prefix, "vehicle");
        let mut vehicle = match &doc.vehicle {
            None | Some(serde_json::Value::Null) => VehicleSpec::preset(VehiclePreset::PaperTable2)
                .map_err(|e| errors.push(&vehicle_path, e.to_string()))
                .ok(),
            Some(v) => VehicleSpec::parse(v, &vehicle_path, &mut errors),
        };
        let mut traffic = Vec::new();
        if let Some(value) = doc.traffic.as_ref().filter(|v| !v.is_null()) {
            let alone = "must not be given with `traffic`, whose vehicles give their own";
            if doc.vehicle.is_some() {
                errors.push(&vehicle_path, alone);
            }
            if doc.approach.is_some() {
                errors.push(join_path(prefix, APPROACH.field), alone);
            }
            if let Some(mut parsed) = traffic::parse(value, prefix, &mut errors) {
                if let Some(first) = parsed.first() {
                    (vehicle, approach) = (Some(first.vehicle.clone()), first.approach);
                }
                // A traffic of one forward vehicle at the run's speed is the plain scenario.
                let plain = |t: &TrafficVehicle| {
                    t.direction == Direction::Forward && t.speed == SpeedRule::Factor(1.0)
                };
                if parsed.len() == 1 && plain(&parsed[0]) {
                    parsed.clear();
                }
                traffic = parsed;
            }
        }
        let road = match &doc.road {
            None | Some(serde_json::Value::Null) => Some(RoadSpec::Smooth),
            Some(v) => RoadSpec::parse(v, prefix, &mut errors),
        };
        match (vehicle, road) {
            (Some(vehicle), Some(road)) if errors.is_empty() => Ok(Self {
                scenario: Scenario {
                    bridge,
                    vehicle,
                    road,
                    approach,
                    solver,
                    traffic,
                },
                speed: speed.map(Speed),
            }),
            _ => Err(errors),
        }
    }

    /// Parses a scenario document from JSON text, refusing duplicate keys.
    pub fn from_json_str(text: &str) -> Result<Self, ValidationErrors> {
        Self::from_value(&parse_json(text)?, "")
    }
}

/// The scenario of one simulation, with its speed.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationScenario {
    scenario: Scenario,
    speed: Speed,
}

impl SimulationScenario {
    /// A simulation of `scenario` at `speed`.
    pub fn new(scenario: Scenario, speed: Speed) -> Self {
        Self { scenario, speed }
    }

    /// Parses a simulation's scenario document, whose `speed` is required.
    pub fn from_value(value: &serde_json::Value, prefix: &str) -> Result<Self, ValidationErrors> {
        let doc = ScenarioDocument::from_value(value, prefix)?;
        match doc.speed {
            Some(speed) => Ok(Self::new(doc.scenario, speed)),
            None => Err(ValidationErrors::single(
                join_path(prefix, SPEED.field),
                format!("is required: the vehicle speed, {}", SPEED.describe()),
            )),
        }
    }

    /// Parses a simulation's scenario document from JSON text, refusing duplicate keys.
    pub fn from_json_str(text: &str) -> Result<Self, ValidationErrors> {
        Self::from_value(&parse_json(text)?, "")
    }

    /// Bridge, vehicle, road, approach and solver.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The vehicle speed.
    pub fn speed(&self) -> Speed {
        self.speed
    }
}

#[cfg(test)]
mod tests;
