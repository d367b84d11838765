//! The one table of bounds and defaults of the scenario document: the parser checks against it,
//! applies its defaults, and the documentation renders it ([`TABLE`]); no bound is written
//! anywhere else.
//!
//! Paths are relative to the scenario document (`bridge.span`); inside a study they sit under
//! `model.scenario`. Array paths take their element index (`vehicle.axle_masses[2]`).

use crate::validation::ValidationErrors;

/// Whether the lower end of a range is allowed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lower {
    /// `[min, max]`.
    Closed,
    /// `(min, max]`.
    Open,
}

/// The allowed range of one numeric field, and its default.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// Path of the field in the scenario document.
    pub field: &'static str,
    /// Smallest value (allowed unless `lower` is [`Lower::Open`]).
    pub min: f64,
    /// Largest value allowed.
    pub max: f64,
    /// Whether `min` itself is allowed.
    pub lower: Lower,
    /// Unit of the value, as written in messages (empty for a ratio).
    pub unit: &'static str,
    /// Value taken when the field is absent; `None` when the field is required.
    pub default: Option<f64>,
}

impl Bound {
    const fn new(
        field: &'static str,
        lower: Lower,
        min: f64,
        max: f64,
        unit: &'static str,
    ) -> Self {
        Self {
            field,
            min,
            max,
            lower,
            unit,
            default: None,
        }
    }

    /// `[min, max]`.
    pub const fn closed(field: &'static str, min: f64, max: f64, unit: &'static str) -> Self {
        Self::new(field, Lower::Closed, min, max, unit)
    }

    /// `(0, max]`.
    pub const fn positive(field: &'static str, max: f64, unit: &'static str) -> Self {
        Self::new(field, Lower::Open, 0.0, max, unit)
    }

    /// The same bound with a default.
    pub const fn or(self, default: f64) -> Self {
        Self {
            default: Some(default),
            ..self
        }
    }

    /// The range as written in messages and docs: `[1, 500]`, `(0, 150]`.
    pub fn range_text(&self) -> String {
        let open = match self.lower {
            Lower::Closed => '[',
            Lower::Open => '(',
        };
        format!("{open}{}, {}]", self.min, self.max)
    }

    /// True when `value` lies in the range (NaN never does).
    pub fn contains(&self, value: f64) -> bool {
        let above = match self.lower {
            Lower::Closed => value >= self.min,
            Lower::Open => value > self.min,
        };
        value.is_finite() && above && value <= self.max
    }

    /// The message for a value out of range.
    pub fn message(&self, value: f64) -> String {
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        format!(
            "must be a finite number in {}{unit}, got {value}",
            self.range_text()
        )
    }

    /// Checks `value` at `path`, recording an error when it is out of range.
    pub fn check_at(&self, errors: &mut ValidationErrors, path: String, value: f64) -> f64 {
        if !self.contains(value) {
            errors.push(path, self.message(value));
        }
        value
    }

    /// `value`, or the default when absent, checked at this bound's field under `prefix`.
    pub fn parse(&self, errors: &mut ValidationErrors, prefix: &str, value: Option<f64>) -> f64 {
        let path = crate::validation::join_path(prefix, self.field);
        match value.or(self.default) {
            Some(v) => self.check_at(errors, path, v),
            None => {
                errors.push(path, format!("is required: {}", self.describe()));
                f64::NAN
            }
        }
    }

    /// Element `i` of an array field under `prefix`.
    pub fn check_element(
        &self,
        errors: &mut ValidationErrors,
        prefix: &str,
        i: usize,
        value: f64,
    ) -> f64 {
        let path = format!("{}[{i}]", crate::validation::join_path(prefix, self.field));
        self.check_at(errors, path, value)
    }

    /// `a finite number in (0, 150] m/s` for help texts.
    pub fn describe(&self) -> String {
        format!("a finite number in {} {}", self.range_text(), self.unit)
            .trim_end()
            .to_string()
    }
}

/// The allowed range of one integer field, and its default.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Count {
    /// Path of the field in the scenario document.
    pub field: &'static str,
    /// Smallest value allowed.
    pub min: usize,
    /// Largest value allowed.
    pub max: usize,
    /// Value taken when the field is absent.
    pub default: usize,
}

impl Count {
    /// `value`, or the default when absent, checked at this bound's field under `prefix`.
    pub fn parse(
        &self,
        errors: &mut ValidationErrors,
        prefix: &str,
        value: Option<usize>,
    ) -> usize {
        let v = value.unwrap_or(self.default);
        if !(self.min..=self.max).contains(&v) {
            errors.push(
                crate::validation::join_path(prefix, self.field),
                format!(
                    "must be an integer in [{}, {}], got {v}",
                    self.min, self.max
                ),
            );
        }
        v
    }
}

/// Vehicle speed (m/s): one bound for a simulation's `speed` and a study's `model.speed`.
pub const SPEED: Bound = Bound::positive("speed", 150.0, "m/s");
/// Distance of the front axle before the bridge at t = 0 (m).
pub const APPROACH: Bound = Bound::closed("approach", 0.0, 1000.0, "m").or(10.0);

/// A traffic vehicle's speed as a multiple of the run's speed (docs/physics.md §9).
pub const SPEED_FACTOR: Bound = Bound::positive("traffic.speed.factor", 4.0, "");
/// Vehicles of a traffic (docs/physics.md §9).
pub const TRAFFIC_VEHICLES: Count = Count {
    field: "traffic",
    min: 1,
    max: 8,
    default: 1,
};

/// Span `L` (m); the Pirton Lane bridge's by default.
pub const SPAN: Bound = Bound::closed("bridge.span", 1.0, 500.0, "m").or(40.0);
/// Mass per unit length `mu` (kg/m).
pub const MASS_PER_LENGTH: Bound =
    Bound::closed("bridge.mass_per_length", 10.0, 1e6, "kg/m").or(12_000.0);
/// Bending stiffness `EI` (N m²).
pub const FLEXURAL_RIGIDITY: Bound =
    Bound::closed("bridge.flexural_rigidity", 1e6, 1e14, "N m^2").or(1.26e11);
/// Modal damping ratio, one for every mode or one per mode (-).
pub const DAMPING_RATIO: Bound = Bound::closed("bridge.damping_ratio", 0.0, 0.5, "").or(0.02);
/// Number of modes `n`. The default, 10, converges every output of the default scenario (the
/// paper's truck on Pirton Lane, 10-36 m/s) within 1 %: with the static correction deflection
/// and strain converge from 5 modes, the acceleration needs 10 (docs/physics.md §5.1).
pub const MODES: Count = Count {
    field: "bridge.modes",
    min: 1,
    max: 200,
    default: 10,
};
/// Distance from the neutral axis to the extreme (bottom) fibre `c` (m).
pub const EXTREME_FIBRE_DISTANCE: Bound =
    Bound::positive("bridge.extreme_fibre_distance", 10.0, "m").or(1.0);

/// A beam bridge's spans (m), each (docs/physics.md §1.1).
pub const BEAM_SPAN: Bound = Bound::closed("bridge.spans", 1.0, 500.0, "m");
/// A beam bridge's number of spans.
pub const BEAM_SPANS: Count = Count {
    field: "bridge.spans",
    min: 1,
    max: 10,
    default: 1,
};
/// A beam bridge's finite elements per span: even, so that every mid-span is a node.
pub const ELEMENTS_PER_SPAN: Count = Count {
    field: "bridge.elements_per_span",
    min: 2,
    max: 200,
    default: 20,
};
/// Most finite elements of a beam bridge, over all its spans: bounds the dense eigenproblem
/// solved when a scenario is prepared (2 DOFs a node).
pub const MAX_BEAM_ELEMENTS: usize = 400;
/// Most output sections of a beam bridge (docs/physics.md §5.2).
pub const MAX_SECTIONS: usize = 50;
/// Longest name of a beam bridge's output section (bytes, of `a-z`, `0-9` and `_`).
pub const MAX_SECTION_NAME: usize = 32;
/// The fraction of EI a damaged interval loses (-).
pub const STIFFNESS_LOSS: Bound = Bound::closed("bridge.damage.stiffness_loss", 0.0, 0.95, "");

/// Most axles of a moving-forces vehicle.
pub const MOVING_FORCE_AXLES: Count = Count {
    field: "vehicle.axles",
    min: 1,
    max: 50,
    default: 0,
};
/// A moving force's load (N).
pub const AXLE_LOAD: Bound = Bound::positive("load", 1e7, "N");
/// A moving force's distance behind the front of the vehicle (m).
pub const AXLE_OFFSET: Bound = Bound::closed("offset", 0.0, 100.0, "m");
/// A body mass (kg): sprung mass, quarter car masses, tractor and trailer bodies.
pub const BODY_MASS: Bound = Bound::positive("mass", 1e6, "kg");
/// A spring stiffness (N/m): suspensions and tyres.
pub const STIFFNESS: Bound = Bound::positive("stiffness", 1e10, "N/m");
/// A damper's coefficient (N s/m); 0 when absent where a default applies.
pub const DAMPING: Bound = Bound::closed("damping", 0.0, 1e8, "N s/m").or(0.0);
/// A pitch inertia about a body's CG (kg m²).
pub const PITCH_INERTIA: Bound = Bound::positive("pitch_inertia", 1e8, "kg m^2");
/// An unsprung (axle) mass of the tractor–semitrailer (kg).
pub const AXLE_MASS: Bound = Bound::positive("axle_masses", 1e5, "kg");
/// An axle position from the CG of its body, positive rearward (m).
pub const AXLE_POSITION: Bound = Bound::closed("axle_positions", -20.0, 20.0, "m");
/// Fifth wheel behind the tractor CG `b_T` (m).
pub const FIFTH_WHEEL_BEHIND_TRACTOR: Bound =
    Bound::closed("fifth_wheel_behind_tractor", -20.0, 20.0, "m");
/// Fifth wheel ahead of the trailer CG `a_S` (m).
pub const FIFTH_WHEEL_AHEAD_OF_TRAILER: Bound =
    Bound::positive("fifth_wheel_ahead_of_trailer", 30.0, "m");

/// `G_d(n_0)` of a random road (m³).
pub const GD_N0: Bound = Bound::positive("road.gd_n0", 1.0, "m^3");
/// Waviness `w` (-).
pub const WAVINESS: Bound = Bound::closed("road.waviness", 0.5, 4.0, "").or(2.0);
/// Lower cut-off `omega_l` of the temporal grid (rad/s).
pub const OMEGA_MIN: Bound = Bound::positive("road.omega_min", 1e4, "rad/s").or(1.74);
/// Upper cut-off `omega_u` of the temporal grid (rad/s), above `omega_min`.
pub const OMEGA_MAX: Bound = Bound::positive("road.omega_max", 1e4, "rad/s").or(75.54);
/// Lower spatial frequency of the spatial grid (cycles/m).
pub const SPATIAL_FREQUENCY_MIN: Bound =
    Bound::positive("road.spatial_frequency_min", 100.0, "cycles/m").or(0.01);
/// Upper spatial frequency of the spatial grid (cycles/m), above the lower one.
pub const SPATIAL_FREQUENCY_MAX: Bound =
    Bound::positive("road.spatial_frequency_max", 100.0, "cycles/m").or(0.5);
/// Number of harmonics `N_d`.
pub const FREQUENCIES: Count = Count {
    field: "road.frequencies",
    min: 1,
    max: 100_000,
    default: 710,
};
/// Length of the tyre's moving-average window `a` over a random road (m; 0 disables it).
pub const ENVELOPE_LENGTH: Bound = Bound::closed("road.envelope_length", 0.0, 2.0, "m").or(0.24);
/// The same window over a measured road, usually already filtered (m).
pub const PROFILE_ENVELOPE_LENGTH: Bound =
    Bound::closed("road.envelope_length", 0.0, 2.0, "m").or(0.0);
/// A measured road's positions (m, from the bridge's left support).
pub const PROFILE_X: Bound = Bound::closed("road.profile.x", -1e5, 1e5, "m");
/// A measured road's heights (m, positive upward).
pub const PROFILE_R: Bound = Bound::closed("road.profile.r", -1.0, 1.0, "m");
/// Most events (steps, ramps, bumps) on one road (docs/physics.md §3).
pub const ROAD_EVENTS: Count = Count {
    field: "road.events",
    min: 0,
    max: 100,
    default: 0,
};
/// Where a road event starts (m, from the bridge's left support).
pub const EVENT_X: Bound = Bound::closed("road.events.x", -1e5, 1e5, "m");
/// A ramp's or bump's length along the road (m).
pub const EVENT_LENGTH: Bound = Bound::closed("road.events.length", 0.05, 1000.0, "m");
/// A road event's height (m, positive upward): a step's or ramp's change of level, a bump's
/// crest (a dip when negative).
pub const EVENT_HEIGHT: Bound = Bound::closed("road.events.height", -0.5, 0.5, "m");

/// Time step (s); automatic (docs/physics.md §4) when absent.
pub const TIME_STEP: Bound = Bound::closed("solver.time_step", 1e-6, 0.1, "s");
/// Staggered scheme: passes per step (1 = the non-iterative scheme).
pub const ITERATIONS: Count = Count {
    field: "solver.iterations",
    min: 1,
    max: 100,
    default: 1,
};
/// Staggered scheme: stop iterating when tyre forces change by less than this fraction of the
/// largest static axle load (-).
pub const TOLERANCE: Bound = Bound::closed("solver.tolerance", 1e-14, 1.0, "").or(1e-9);
/// Free-vibration time after the last axle leaves the deck (s).
pub const FREE_VIBRATION: Bound = Bound::closed("solver.free_vibration", 0.0, 60.0, "s").or(0.0);

/// Every numeric bound of the document, in document order, for the documentation.
pub const TABLE: &[Bound] = &[
    SPEED,
    APPROACH,
    SPEED_FACTOR,
    SPAN,
    MASS_PER_LENGTH,
    FLEXURAL_RIGIDITY,
    DAMPING_RATIO,
    EXTREME_FIBRE_DISTANCE,
    BEAM_SPAN,
    STIFFNESS_LOSS,
    AXLE_LOAD,
    AXLE_OFFSET,
    BODY_MASS,
    STIFFNESS,
    DAMPING,
    PITCH_INERTIA,
    AXLE_MASS,
    AXLE_POSITION,
    FIFTH_WHEEL_BEHIND_TRACTOR,
    FIFTH_WHEEL_AHEAD_OF_TRAILER,
    GD_N0,
    WAVINESS,
    OMEGA_MIN,
    OMEGA_MAX,
    SPATIAL_FREQUENCY_MIN,
    SPATIAL_FREQUENCY_MAX,
    ENVELOPE_LENGTH,
    PROFILE_ENVELOPE_LENGTH,
    PROFILE_X,
    PROFILE_R,
    EVENT_X,
    EVENT_LENGTH,
    EVENT_HEIGHT,
    TIME_STEP,
    TOLERANCE,
    FREE_VIBRATION,
];

/// Every integer bound of the document, for the documentation.
pub const COUNTS: &[Count] = &[
    MODES,
    BEAM_SPANS,
    ELEMENTS_PER_SPAN,
    MOVING_FORCE_AXLES,
    TRAFFIC_VEHICLES,
    FREQUENCIES,
    ROAD_EVENTS,
    ITERATIONS,
];

/// The bounds as a Markdown table (`| field | range | unit | default |`).
pub fn markdown() -> String {
    let mut out = String::from("| field | range | unit | default |\n|---|---|---|---|\n");
    for b in TABLE {
        let default = b.default.map_or("required".to_string(), |d| d.to_string());
        out.push_str(&format!(
            "| `{}` | {} | {} | {default} |\n",
            b.field,
            b.range_text(),
            b.unit
        ));
    }
    for c in COUNTS {
        out.push_str(&format!(
            "| `{}` | [{}, {}] | - | {} |\n",
            c.field, c.min, c.max, c.default
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_read_as_intervals_and_reject_nan() {
        assert_eq!(SPEED.range_text(), "(0, 150]");
        assert_eq!(SPAN.range_text(), "[1, 500]");
        assert!(!SPEED.contains(0.0) && SPEED.contains(150.0) && !SPEED.contains(150.1));
        assert!(SPAN.contains(1.0) && !SPAN.contains(f64::NAN) && !SPAN.contains(f64::INFINITY));
        assert_eq!(
            SPEED.message(180.0),
            "must be a finite number in (0, 150] m/s, got 180"
        );
    }

    #[test]
    fn every_default_lies_within_its_own_range() {
        for b in TABLE {
            if let Some(d) = b.default {
                assert!(b.contains(d) || (d == 0.0 && b.min == 0.0), "{}", b.field);
            }
        }
        for c in COUNTS.iter().filter(|c| c.default != 0) {
            assert!((c.min..=c.max).contains(&c.default), "{}", c.field);
        }
        assert!(markdown().contains("| `bridge.span` | [1, 500] | m | 40 |"));
    }
}
