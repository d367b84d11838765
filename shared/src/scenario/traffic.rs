//! The scenario's traffic (docs/physics.md §9): several vehicles, each with its own model, its
//! approach before the abutment it enters at, its direction and its speed rule. A document
//! gives either `vehicle` (with `approach`) or `traffic`; a traffic of one forward vehicle at
//! the study's speed is the plain `vehicle` scenario, and is parsed into it.

use super::bounds::{APPROACH, SPEED, SPEED_FACTOR, TRAFFIC_VEHICLES};
use super::vehicle::{VehiclePreset, VehicleSpec};
use crate::validation::{from_value, join_path, ValidationErrors};
use serde::Deserialize;

/// Which way a vehicle crosses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// Enters at the left abutment (x = 0) and drives towards +x.
    #[default]
    Forward,
    /// Enters at the far abutment (x = the bridge's length) and drives towards -x.
    Backward,
}

/// How a vehicle's speed follows the run's speed `v` (a simulation's `speed`, a study's
/// sampled speed input).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SpeedRule {
    /// `factor × v` (m/s).
    Factor(f64),
    /// A fixed speed (m/s), whatever `v`.
    Fixed(f64),
}

impl SpeedRule {
    /// The vehicle's speed (m/s) in a run at speed `v` (m/s).
    pub fn at(self, v: f64) -> f64 {
        match self {
            SpeedRule::Factor(f) => f * v,
            SpeedRule::Fixed(s) => s,
        }
    }
}

/// One vehicle of a traffic.
#[derive(Debug, Clone, PartialEq)]
pub struct TrafficVehicle {
    /// Its model, as the scenario's `vehicle` member gives one.
    pub vehicle: VehicleSpec,
    /// Distance of its front axle before the abutment it enters at, at t = 0 (m).
    pub approach: f64,
    /// Which way it crosses.
    pub direction: Direction,
    /// Its speed rule.
    pub speed: SpeedRule,
}

/// A traffic vehicle's speed rule as written: exactly one of `factor` (times the run's speed)
/// and `m_s` (a fixed speed).
#[derive(Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub(super) struct SpeedDoc {
    /// The vehicle's speed as a multiple of the run's speed (-).
    factor: Option<f64>,
    /// The vehicle's fixed speed (m/s).
    m_s: Option<f64>,
}

/// One vehicle of a traffic as written: its vehicle, approach, direction and speed rule.
#[derive(Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub(super) struct TrafficDoc {
    /// The vehicle, as the scenario's `vehicle` member (the `paper_table2` truck when absent).
    #[serde(default)]
    #[cfg_attr(feature = "openapi", schema(value_type = Object))]
    vehicle: Option<serde_json::Value>,
    /// Distance of the front axle before the abutment it enters at, at t = 0 (m).
    approach: Option<f64>,
    /// `forward` (default) or `backward`.
    #[serde(default)]
    direction: Direction,
    /// `{"factor": f}` (f × the run's speed, default `{"factor": 1}`) or `{"m_s": s}`.
    speed: Option<SpeedDoc>,
}

/// Parses the `traffic` member (an array) under `prefix`, recording every problem.
pub(super) fn parse(
    value: &serde_json::Value,
    prefix: &str,
    errors: &mut ValidationErrors,
) -> Option<Vec<TrafficVehicle>> {
    let path = join_path(prefix, "traffic");
    let Some(items) = value.as_array() else {
        errors.push(&path, "must be an array of vehicles");
        return None;
    };
    if !(TRAFFIC_VEHICLES.min..=TRAFFIC_VEHICLES.max).contains(&items.len()) {
        errors.push(
            &path,
            format!(
                "must hold between {} and {} vehicles, got {}",
                TRAFFIC_VEHICLES.min,
                TRAFFIC_VEHICLES.max,
                items.len()
            ),
        );
        return None;
    }
    let mut out = Vec::with_capacity(items.len());
    for (i, item) in items.iter().enumerate() {
        let at = format!("{path}[{i}]");
        let doc: TrafficDoc = match from_value(item, &at) {
            Ok(doc) => doc,
            Err(e) => {
                e.errors
                    .into_iter()
                    .for_each(|e| errors.push(e.field, e.message));
                continue;
            }
        };
        let vehicle_path = join_path(&at, "vehicle");
        let vehicle = match &doc.vehicle {
            None | Some(serde_json::Value::Null) => VehicleSpec::preset(VehiclePreset::PaperTable2)
                .map_err(|e| errors.push(&vehicle_path, e.to_string()))
                .ok(),
            Some(v) => VehicleSpec::parse(v, &vehicle_path, errors),
        };
        let approach = APPROACH.parse(errors, &at, doc.approach);
        let speed = parse_speed(doc.speed, &join_path(&at, "speed"), errors);
        if let (Some(vehicle), Some(speed)) = (vehicle, speed) {
            out.push(TrafficVehicle {
                vehicle,
                approach,
                direction: doc.direction,
                speed,
            });
        }
    }
    Some(out)
}

/// `traffic[i].speed` at `path`: one of `factor` and `m_s`, in range; `{"factor": 1}` when absent.
fn parse_speed(
    doc: Option<SpeedDoc>,
    path: &str,
    errors: &mut ValidationErrors,
) -> Option<SpeedRule> {
    let Some(doc) = doc else {
        return Some(SpeedRule::Factor(1.0));
    };
    match (doc.factor, doc.m_s) {
        (Some(f), None) => {
            let f = SPEED_FACTOR.check_at(errors, join_path(path, "factor"), f);
            Some(SpeedRule::Factor(f))
        }
        (None, Some(s)) => {
            let s = SPEED.check_at(errors, join_path(path, "m_s"), s);
            Some(SpeedRule::Fixed(s))
        }
        _ => {
            errors.push(
                path,
                format!(
                    "must give exactly one of `factor` ({}, times the run's speed) and `m_s` \
                     (a fixed speed, {})",
                    SPEED_FACTOR.describe(),
                    SPEED.describe()
                ),
            );
            None
        }
    }
}
