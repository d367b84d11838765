//! The solver settings of a scenario (docs/physics.md §4): the coupling scheme, the time step and
//! the free-vibration tail.

use super::bounds::{FREE_VIBRATION, ITERATIONS, TIME_STEP, TOLERANCE};
use crate::validation::{join_path, ValidationErrors};
use serde::Deserialize;

/// The scheme's name as written.
#[derive(Debug, Clone, Copy, Default, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
enum SchemeName {
    #[default]
    Coupled,
    Staggered,
}

/// `solver` as written (bounds and defaults in [`super::bounds`]).
#[derive(Debug, Default, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub(super) struct SolverDoc {
    #[serde(default)]
    scheme: SchemeName,
    time_step: Option<f64>,
    iterations: Option<usize>,
    tolerance: Option<f64>,
    free_vibration: Option<f64>,
}

/// Coupling scheme of the time integration (docs/physics.md §4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Scheme {
    /// Vehicle and bridge solved as one system per step (default).
    Coupled,
    /// The paper's staggered scheme: deck motion of the last step drives the vehicle.
    Staggered {
        /// Passes per step (1 = the non-iterative scheme).
        iterations: usize,
        /// Stop iterating when tyre forces change by less than this fraction of the largest
        /// static axle load (-).
        tolerance: f64,
    },
}

/// Parsed solver settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SolverSpec {
    scheme: Scheme,
    time_step: Option<f64>,
    free_vibration: f64,
}

impl SolverSpec {
    /// Parses `solver` under `prefix`, recording every range error.
    pub(super) fn parse(doc: SolverDoc, prefix: &str, e: &mut ValidationErrors) -> Self {
        let time_step = doc
            .time_step
            .map(|dt| TIME_STEP.check_at(e, join_path(prefix, TIME_STEP.field), dt));
        let iterations = ITERATIONS.parse(e, prefix, doc.iterations);
        let tolerance = TOLERANCE.parse(e, prefix, doc.tolerance);
        let free_vibration = FREE_VIBRATION.parse(e, prefix, doc.free_vibration);
        let scheme = match doc.scheme {
            SchemeName::Coupled => Scheme::Coupled,
            SchemeName::Staggered => Scheme::Staggered {
                iterations,
                tolerance,
            },
        };
        Self {
            scheme,
            time_step,
            free_vibration,
        }
    }

    /// The coupling scheme.
    pub fn scheme(&self) -> Scheme {
        self.scheme
    }
    /// The time step given (s), or `None` for the automatic one.
    pub fn time_step(&self) -> Option<f64> {
        self.time_step
    }
    /// Free-vibration time after the last axle leaves the deck (s).
    pub fn free_vibration(&self) -> f64 {
        self.free_vibration
    }
}
