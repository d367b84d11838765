//! The vehicle of a scenario (docs/physics.md §2): a named preset or an explicit parameter set,
//! parsed into the vehicle's model. A parameter set whose stiffness matrix is singular, or whose
//! axles would not all carry load, is refused here, naming the field.

use super::bounds::{
    AXLE_LOAD, AXLE_MASS, AXLE_OFFSET, AXLE_POSITION, BODY_MASS, DAMPING,
    FIFTH_WHEEL_AHEAD_OF_TRAILER, FIFTH_WHEEL_BEHIND_TRACTOR, MOVING_FORCE_AXLES, PITCH_INERTIA,
    STIFFNESS,
};
use crate::validation::{from_value, join_path, ValidationErrors};
use crate::vehicle::{
    MovingForces, QuarterCar, SprungMass, TractorSemitrailer, Vehicle, VehicleError, VehicleModel,
};
use serde::Deserialize;

/// Named vehicles (docs/physics.md §2.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum VehiclePreset {
    /// The 5-axle tractor–semitrailer with the trailer pitch inertia refitted to 31 730 kg m² so
    /// that all eight modes match the paper's Table II (a fit, not a published number).
    PaperTable2,
    /// The published 5-axle tractor–semitrailer parameter set (trailer pitch inertia 16 302 kg m²).
    #[serde(rename = "tractor_semitrailer_5axle")]
    TractorSemitrailer5axle,
}

#[derive(Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub(super) struct PresetDoc {
    preset: VehiclePreset,
}

#[derive(Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub(super) struct MovingForcesDoc {
    axles: Vec<AxleLoadDoc>,
}

#[derive(Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
struct AxleLoadDoc {
    load: f64,
    offset: f64,
}

#[derive(Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub(super) struct SprungMassDoc {
    mass: f64,
    stiffness: f64,
    damping: Option<f64>,
}

#[derive(Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub(super) struct QuarterCarDoc {
    sprung_mass: f64,
    unsprung_mass: f64,
    suspension_stiffness: f64,
    suspension_damping: f64,
    tyre_stiffness: f64,
    tyre_damping: f64,
}

#[derive(Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub(super) struct TractorSemitrailerDoc {
    tractor_mass: f64,
    trailer_mass: f64,
    tractor_pitch_inertia: f64,
    trailer_pitch_inertia: f64,
    axle_masses: [f64; 5],
    suspension_stiffness: [f64; 5],
    suspension_damping: [f64; 5],
    tyre_stiffness: [f64; 5],
    tyre_damping: [f64; 5],
    axle_positions: [f64; 5],
    fifth_wheel_behind_tractor: f64,
    fifth_wheel_ahead_of_trailer: f64,
}

/// A parsed vehicle: its model (matrices, axles, static loads) and any caveat about it.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleSpec {
    model: VehicleModel,
    note: Option<&'static str>,
}

const PAPER_TABLE2_NOTE: &str = "paper_table2: the trailer pitch inertia 31 730 kg m^2 is a fit \
     that reproduces the paper's Table II eigenfrequencies, not a published number (the \
     published set tractor_semitrailer_5axle has 16 302 kg m^2)";

impl VehicleSpec {
    /// A named preset.
    pub fn preset(preset: VehiclePreset) -> Result<Self, VehicleError> {
        let (truck, note) = match preset {
            VehiclePreset::PaperTable2 => {
                (TractorSemitrailer::paper_table2(), Some(PAPER_TABLE2_NOTE))
            }
            VehiclePreset::TractorSemitrailer5axle => (TractorSemitrailer::published(), None),
        };
        Ok(Self {
            model: truck.model()?,
            note,
        })
    }

    /// The vehicle's model.
    pub fn model(&self) -> &VehicleModel {
        &self.model
    }

    /// A caveat to show with this vehicle's results, if any.
    pub fn note(&self) -> Option<&'static str> {
        self.note
    }

    /// Parses the `vehicle` member at `path`, recording every problem.
    pub(super) fn parse(
        v: &serde_json::Value,
        path: &str,
        errors: &mut ValidationErrors,
    ) -> Option<Self> {
        let Some(obj) = v.as_object() else {
            errors.push(
                path,
                "must be an object: {\"preset\": ...} or {\"kind\": ..., ...}",
            );
            return None;
        };
        if obj.contains_key("preset") {
            return match from_value::<PresetDoc>(v, path) {
                Ok(p) => Self::preset(p.preset)
                    .map_err(|e| errors.push(join_path(path, "preset"), e.to_string()))
                    .ok(),
                Err(e) => {
                    errors.extend_prefixed("", e);
                    None
                }
            };
        }
        let kind = obj.get("kind").and_then(|k| k.as_str());
        let mut rest = obj.clone();
        rest.remove("kind");
        let rest = serde_json::Value::Object(rest);
        let mut local = ValidationErrors::new();
        let built = match kind {
            Some("moving_forces") => {
                from_value(&rest, path).map(|d| moving_forces(d, path, &mut local))
            }
            Some("sprung_mass") => {
                from_value(&rest, path).map(|d| sprung_mass(d, path, &mut local))
            }
            Some("quarter_car") => {
                from_value(&rest, path).map(|d| quarter_car(d, path, &mut local))
            }
            Some("tractor_semitrailer") => {
                from_value(&rest, path).map(|d| tractor_semitrailer(d, path, &mut local))
            }
            _ => Err(ValidationErrors::single(
                join_path(path, "kind"),
                "must be one of \"moving_forces\", \"sprung_mass\", \"quarter_car\", \
                 \"tractor_semitrailer\" (or give {\"preset\": \"paper_table2\" | \
                 \"tractor_semitrailer_5axle\"})",
            )),
        };
        let model = match built {
            Ok(m) => m,
            Err(e) => {
                errors.extend_prefixed("", e);
                return None;
            }
        };
        let failed = !local.is_empty();
        errors.extend_prefixed("", local);
        match model {
            // Range errors first: a model built from out-of-range values is not examined.
            _ if failed => None,
            Built::Model(model) => Some(Self { model, note: None }),
            Built::Degenerate(field, e) => {
                errors.push(join_path(path, field), e.to_string());
                None
            }
        }
    }
}

/// A model, or why the parameters do not make one and which field to change.
enum Built {
    Model(VehicleModel),
    Degenerate(&'static str, VehicleError),
}

fn build(vehicle: &impl Vehicle, field: &'static str) -> Built {
    match vehicle.model() {
        Ok(m) => Built::Model(m),
        Err(e) => Built::Degenerate(field, e),
    }
}

fn moving_forces(d: MovingForcesDoc, path: &str, e: &mut ValidationErrors) -> Built {
    let p = |f: &str| join_path(path, f);
    let n = d.axles.len();
    e.check(
        (MOVING_FORCE_AXLES.min..=MOVING_FORCE_AXLES.max).contains(&n),
        p("axles"),
        format!(
            "must list {} to {} axles, got {n}",
            MOVING_FORCE_AXLES.min, MOVING_FORCE_AXLES.max
        ),
    );
    for (i, a) in d.axles.iter().enumerate() {
        AXLE_LOAD.check_at(e, p(&format!("axles[{i}].load")), a.load);
        AXLE_OFFSET.check_at(e, p(&format!("axles[{i}].offset")), a.offset);
    }
    let axles = d.axles.iter().map(|a| (a.load, a.offset)).collect();
    build(&MovingForces { axles }, "axles")
}

fn sprung_mass(d: SprungMassDoc, path: &str, e: &mut ValidationErrors) -> Built {
    let p = |f: &str| join_path(path, f);
    let s = SprungMass {
        mass: BODY_MASS.check_at(e, p("mass"), d.mass),
        stiffness: STIFFNESS.check_at(e, p("stiffness"), d.stiffness),
        damping: DAMPING.check_at(
            e,
            p("damping"),
            d.damping.or(DAMPING.default).unwrap_or(0.0),
        ),
    };
    build(&s, "stiffness")
}

fn quarter_car(d: QuarterCarDoc, path: &str, e: &mut ValidationErrors) -> Built {
    let p = |f: &str| join_path(path, f);
    let q = QuarterCar {
        sprung_mass: BODY_MASS.check_at(e, p("sprung_mass"), d.sprung_mass),
        unsprung_mass: BODY_MASS.check_at(e, p("unsprung_mass"), d.unsprung_mass),
        suspension_stiffness: STIFFNESS.check_at(
            e,
            p("suspension_stiffness"),
            d.suspension_stiffness,
        ),
        suspension_damping: DAMPING.check_at(e, p("suspension_damping"), d.suspension_damping),
        tyre_stiffness: STIFFNESS.check_at(e, p("tyre_stiffness"), d.tyre_stiffness),
        tyre_damping: DAMPING.check_at(e, p("tyre_damping"), d.tyre_damping),
    };
    build(&q, "suspension_stiffness")
}

fn tractor_semitrailer(d: TractorSemitrailerDoc, path: &str, e: &mut ValidationErrors) -> Built {
    let p = |f: &str| join_path(path, f);
    let each = |e: &mut ValidationErrors, bound: &super::bounds::Bound, name: &str, v: [f64; 5]| {
        for (i, x) in v.iter().enumerate() {
            bound.check_at(e, p(&format!("{name}[{i}]")), *x);
        }
        v
    };
    let t = TractorSemitrailer {
        tractor_mass: BODY_MASS.check_at(e, p("tractor_mass"), d.tractor_mass),
        trailer_mass: BODY_MASS.check_at(e, p("trailer_mass"), d.trailer_mass),
        tractor_pitch_inertia: PITCH_INERTIA.check_at(
            e,
            p("tractor_pitch_inertia"),
            d.tractor_pitch_inertia,
        ),
        trailer_pitch_inertia: PITCH_INERTIA.check_at(
            e,
            p("trailer_pitch_inertia"),
            d.trailer_pitch_inertia,
        ),
        axle_masses: each(e, &AXLE_MASS, "axle_masses", d.axle_masses),
        suspension_stiffness: each(
            e,
            &STIFFNESS,
            "suspension_stiffness",
            d.suspension_stiffness,
        ),
        suspension_damping: each(e, &DAMPING, "suspension_damping", d.suspension_damping),
        tyre_stiffness: each(e, &STIFFNESS, "tyre_stiffness", d.tyre_stiffness),
        tyre_damping: each(e, &DAMPING, "tyre_damping", d.tyre_damping),
        axle_positions: each(e, &AXLE_POSITION, "axle_positions", d.axle_positions),
        fifth_wheel_behind_tractor: FIFTH_WHEEL_BEHIND_TRACTOR.check_at(
            e,
            p("fifth_wheel_behind_tractor"),
            d.fifth_wheel_behind_tractor,
        ),
        fifth_wheel_ahead_of_trailer: FIFTH_WHEEL_AHEAD_OF_TRAILER.check_at(
            e,
            p("fifth_wheel_ahead_of_trailer"),
            d.fifth_wheel_ahead_of_trailer,
        ),
    };
    let x = t.positions_behind_tractor_cg();
    e.check(
        x.windows(2).all(|w| w[1] >= w[0]),
        p("axle_positions"),
        format!(
            "must put the axles in order front to rear; they sit at {x:?} m behind the tractor CG"
        ),
    );
    build(&t, "axle_positions")
}
