//! The scenario document: one simulation's bridge, vehicle, road, speed, approach and solver
//! (physics.md; issue 2 §2 names the fields, which are a contract).
//!
//! Parsing is two-staged so that every error names its field: serde (with
//! `deny_unknown_fields`) catches unknown fields and wrong types, then range checks report every
//! out-of-range value at once. The `vehicle` and `road` members are sum types whose variant is
//! picked by a key (`preset`, `kind`, `profile`, or neither), so they are dispatched by hand
//! rather than through serde's buffered enums, which would lose the field path.

use crate::validation::{from_value, join_path, ValidationErrors};
use serde::{Deserialize, Serialize};

/// A validated scenario document (every field in SI units).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scenario {
    /// The bridge; the Pirton Lane bridge when omitted.
    pub bridge: BridgeSpec,
    /// The vehicle; the `paper_table2` truck when omitted.
    pub vehicle: VehicleSpec,
    /// The road surface; smooth when omitted or `null`.
    pub road: RoadSpec,
    /// Vehicle speed (m/s, in (0, 150]); absent in the scenario of a study, whose speed is an input.
    pub speed: Option<f64>,
    /// Distance of the front axle before the bridge at t = 0 (m, in [0, 1000]; default 10). The
    /// approach road is rigid.
    pub approach: f64,
    /// Integration scheme and time step.
    pub solver: SolverSpec,
}

/// Simply supported Euler–Bernoulli beam (physics.md §1). Every field defaults to the Pirton
/// Lane bridge of the paper.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BridgeSpec {
    /// Span `L` (m, in [1, 500]; default 40).
    #[serde(default = "default_span")]
    pub span: f64,
    /// Mass per unit length `mu` (kg/m, in [10, 1e6]; default 12 000).
    #[serde(default = "default_mass_per_length")]
    pub mass_per_length: f64,
    /// Bending stiffness `EI` (N m², in [1e6, 1e14]; default 1.26e11).
    #[serde(default = "default_flexural_rigidity")]
    pub flexural_rigidity: f64,
    /// Modal damping ratio (-, each in [0, 0.5]): one number for every mode, or one per mode
    /// (default 0.02).
    #[serde(default = "default_damping")]
    pub damping_ratio: DampingRatio,
    /// Number of modes `n` in the superposition (in [1, 200]; default 5).
    #[serde(default = "default_modes")]
    pub modes: usize,
    /// Distance from the neutral axis to the extreme (bottom) fibre `c` (m, in (0, 10]; default 1):
    /// scales the absolute strain only, not its DIF.
    #[serde(default = "default_fibre")]
    pub extreme_fibre_distance: f64,
}

impl Default for BridgeSpec {
    fn default() -> Self {
        Self {
            span: default_span(),
            mass_per_length: default_mass_per_length(),
            flexural_rigidity: default_flexural_rigidity(),
            damping_ratio: default_damping(),
            modes: default_modes(),
            extreme_fibre_distance: default_fibre(),
        }
    }
}

fn default_span() -> f64 {
    40.0
}
fn default_mass_per_length() -> f64 {
    12_000.0
}
fn default_flexural_rigidity() -> f64 {
    1.26e11
}
fn default_damping() -> DampingRatio {
    DampingRatio::Uniform(0.02)
}
fn default_modes() -> usize {
    5
}
fn default_fibre() -> f64 {
    1.0
}

/// Modal damping ratios (-): one for all modes, or one per mode (the list must have `modes`
/// entries).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum DampingRatio {
    /// The same ratio for every mode.
    Uniform(f64),
    /// One ratio per mode, first mode first.
    PerMode(Vec<f64>),
}

impl DampingRatio {
    /// Damping ratio of mode `j` (0-based).
    pub fn of_mode(&self, j: usize) -> f64 {
        match self {
            DampingRatio::Uniform(z) => *z,
            DampingRatio::PerMode(z) => z[j],
        }
    }
}

/// The vehicle of a scenario: a named preset or an explicit parameter set.
// Parsed once per scenario and never stored in bulk: boxing the larger variant buys nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum VehicleSpec {
    /// `{"preset": ...}`.
    Preset(PresetSpec),
    /// `{"kind": ..., ...parameters}`.
    Custom(CustomVehicle),
}

/// `{"preset": "paper_table2" | "tractor_semitrailer_5axle"}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PresetSpec {
    /// Which preset.
    pub preset: VehiclePreset,
}

/// Named vehicles (physics.md §2.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VehiclePreset {
    /// The 5-axle tractor–semitrailer with the trailer pitch inertia refitted to 31 730 kg m² so
    /// that all eight modes match the paper's Table II (a fit, not a published number).
    PaperTable2,
    /// The published 5-axle tractor–semitrailer parameter set (trailer pitch inertia 16 302 kg m²).
    #[serde(rename = "tractor_semitrailer_5axle")]
    TractorSemitrailer5axle,
}

/// An explicit vehicle parameter set, tagged by `kind`.
// Parsed once per scenario and never stored in bulk: boxing the larger variant buys nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum CustomVehicle {
    /// Constant axle loads, no dynamics (the paper's moving weight solution).
    MovingForces(MovingForcesSpec),
    /// One mass on a spring and damper that touch the deck.
    SprungMass(SprungMassSpec),
    /// Sprung and unsprung mass (the paper's 2-DOF vehicle).
    QuarterCar(QuarterCarSpec),
    /// The 8-DOF, 5-axle tractor–semitrailer with every parameter given.
    TractorSemitrailer(TractorSemitrailerSpec),
}

/// `{"kind": "moving_forces", "axles": [...]}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MovingForcesSpec {
    /// The axles (1 to 50).
    pub axles: Vec<AxleLoadSpec>,
}

/// One constant axle load.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxleLoadSpec {
    /// Downward load (N, in (0, 1e7]).
    pub load: f64,
    /// Distance behind the front of the vehicle (m, in [0, 100]).
    pub offset: f64,
}

/// `{"kind": "sprung_mass", "mass", "stiffness", "damping"}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SprungMassSpec {
    /// Mass (kg, in (0, 1e6]).
    pub mass: f64,
    /// Spring stiffness between mass and deck (N/m, in (0, 1e10]).
    pub stiffness: f64,
    /// Damping between mass and deck (N s/m, in [0, 1e8]; default 0).
    #[serde(default)]
    pub damping: f64,
}

/// `{"kind": "quarter_car", ...}`: sprung mass on a suspension over an unsprung mass on a tyre.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuarterCarSpec {
    /// Sprung (body) mass (kg, in (0, 1e6]).
    pub sprung_mass: f64,
    /// Unsprung (axle) mass (kg, in (0, 1e6]).
    pub unsprung_mass: f64,
    /// Suspension stiffness (N/m, in (0, 1e10]).
    pub suspension_stiffness: f64,
    /// Suspension damping (N s/m, in [0, 1e8]).
    pub suspension_damping: f64,
    /// Tyre stiffness (N/m, in (0, 1e10]).
    pub tyre_stiffness: f64,
    /// Tyre damping (N s/m, in [0, 1e8]).
    pub tyre_damping: f64,
}

/// `{"kind": "tractor_semitrailer", ...}`: every parameter of the 8-DOF truck (physics.md §2.1).
/// Arrays run over axles 1–5 (1–2 tractor, 3–5 trailer).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TractorSemitrailerSpec {
    /// Tractor body mass `m_T` (kg, in (0, 1e6]).
    pub tractor_mass: f64,
    /// Trailer body mass `m_S` (kg, in (0, 1e6]).
    pub trailer_mass: f64,
    /// Tractor pitch inertia about its CG `I_T` (kg m², in (0, 1e8]).
    pub tractor_pitch_inertia: f64,
    /// Trailer pitch inertia about its CG `I_S` (kg m², in (0, 1e8]).
    pub trailer_pitch_inertia: f64,
    /// Unsprung masses `m_1..m_5` (kg, each in (0, 1e5]).
    pub axle_masses: [f64; 5],
    /// Suspension stiffnesses (N/m, each in (0, 1e10]).
    pub suspension_stiffness: [f64; 5],
    /// Suspension dampings (N s/m, each in [0, 1e8]).
    pub suspension_damping: [f64; 5],
    /// Tyre stiffnesses (N/m, each in (0, 1e10]).
    pub tyre_stiffness: [f64; 5],
    /// Tyre dampings (N s/m, each in [0, 1e8]).
    pub tyre_damping: [f64; 5],
    /// Axle positions `d_1..d_5` from the CG of their body, positive rearward (m, each in
    /// [-20, 20]; axles 1–2 on the tractor, 3–5 on the trailer). Together with the fifth wheel
    /// they must put the axles in order, front to rear.
    pub axle_positions: [f64; 5],
    /// Fifth wheel behind the tractor CG `b_T` (m, in [-20, 20]).
    pub fifth_wheel_behind_tractor: f64,
    /// Fifth wheel ahead of the trailer CG `a_S` (m, in (0, 30]).
    pub fifth_wheel_ahead_of_trailer: f64,
}

/// The road surface.
// Parsed once per scenario and never stored in bulk: boxing the larger variant buys nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum RoadSpec {
    /// A perfectly smooth road (`null`).
    Smooth,
    /// A random road from an ISO 8608 PSD, as a sum of harmonics.
    Random(RandomRoadSpec),
    /// A measured profile.
    Profile(ProfileRoadSpec),
}

/// ISO 8608 road classes by their geometric-mean `G_d(n_0)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum RoadClass {
    /// 16e-6 m³.
    A,
    /// 64e-6 m³.
    B,
    /// 256e-6 m³.
    C,
    /// 1024e-6 m³.
    D,
    /// 4096e-6 m³.
    E,
    /// 16384e-6 m³.
    F,
    /// 65536e-6 m³.
    G,
    /// 262144e-6 m³.
    H,
}

impl RoadClass {
    /// The class's `G_d(n_0)` at `n_0` = 0.1 cycles/m (m³).
    pub fn gd_n0(self) -> f64 {
        let k = self as i32;
        16e-6 * 4f64.powi(k)
    }
}

/// How the harmonics are laid out (physics.md §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Formulation {
    /// The paper's: a temporal grid `omega_k` (rad/s), whose wavelengths move with speed.
    #[default]
    Temporal,
    /// A spatial grid of spatial frequencies `n_k` (cycles/m) that does not move with speed.
    Spatial,
}

/// How the amplitudes of a scenario's own random road are drawn (a study supplies its own).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Amplitudes {
    /// `C_k = beta_k U_k` with `U_k` standard Rayleigh (paper eq. 15).
    #[default]
    Rayleigh,
    /// `C_k = sqrt(2) beta_k`, the mean-square amplitude: random phases only.
    MeanSquare,
}

/// A random road (ISO 8608 PSD `G_d(n) = G_d(n_0) (n / n_0)^(-w)`, `n_0` = 0.1 cycles/m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomRoadSpec {
    /// ISO 8608 class A–H; give either this or `gd_n0`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub class: Option<RoadClass>,
    /// `G_d(n_0)` (m³, in (0, 1]); give either this or `class`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gd_n0: Option<f64>,
    /// Waviness `w` (-, in [0.5, 4]; default 2).
    #[serde(default = "default_waviness")]
    pub waviness: f64,
    /// Temporal or spatial grid (default temporal, the paper's).
    #[serde(default)]
    pub formulation: Formulation,
    /// Lower cut-off `omega_l` of the temporal grid (rad/s, in (0, 1e4); default 1.74).
    #[serde(default = "default_omega_min")]
    pub omega_min: f64,
    /// Upper cut-off `omega_u` of the temporal grid (rad/s, > `omega_min`, ≤ 1e4; default 75.54).
    #[serde(default = "default_omega_max")]
    pub omega_max: f64,
    /// Lower spatial frequency of the spatial grid (cycles/m, in (0, 100); default 0.01).
    #[serde(default = "default_n_min")]
    pub spatial_frequency_min: f64,
    /// Upper spatial frequency of the spatial grid (cycles/m, > min, ≤ 100; default 0.5).
    #[serde(default = "default_n_max")]
    pub spatial_frequency_max: f64,
    /// Number of harmonics `N_d` (in [1, 100 000]; default 710).
    #[serde(default = "default_frequencies")]
    pub frequencies: usize,
    /// Length of the tyre's moving-average window `a` (m, in [0, 2]; default 0.24; 0 disables it).
    #[serde(default = "default_envelope")]
    pub envelope_length: f64,
    /// Seed of the phases and amplitudes of a single simulation (default 0). Ignored inside a
    /// study, whose phases and amplitudes come from the study design.
    #[serde(default)]
    pub seed: u64,
    /// Rayleigh amplitudes (default) or mean-square amplitudes for a single simulation.
    #[serde(default)]
    pub amplitudes: Amplitudes,
}

fn default_waviness() -> f64 {
    2.0
}
fn default_omega_min() -> f64 {
    1.74
}
fn default_omega_max() -> f64 {
    75.54
}
fn default_n_min() -> f64 {
    0.01
}
fn default_n_max() -> f64 {
    0.5
}
fn default_frequencies() -> usize {
    710
}
fn default_envelope() -> f64 {
    0.24
}

impl RandomRoadSpec {
    /// `G_d(n_0)` of this road (m³), from the class or given.
    pub fn gd_n0(&self) -> f64 {
        match (self.class, self.gd_n0) {
            (Some(c), _) => c.gd_n0(),
            (None, Some(g)) => g,
            (None, None) => unreachable!("validated: class or gd_n0 is present"),
        }
    }
}

/// `{"profile": {"x": [...], "r": [...]}, "envelope_length"}`: a measured road.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProfileRoadSpec {
    /// The samples.
    pub profile: ProfileSamples,
    /// Length of the tyre's moving-average window (m, in [0, 2]; default 0 for measured roads,
    /// which are usually already filtered).
    #[serde(default)]
    pub envelope_length: f64,
}

/// Road heights `r` (m, positive upward, |r| ≤ 1) at positions `x` (m, from the bridge's left
/// support, strictly increasing, at least 2 samples), interpolated linearly. Outside the samples
/// the road continues level at the end heights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProfileSamples {
    /// Positions (m).
    pub x: Vec<f64>,
    /// Heights (m).
    pub r: Vec<f64>,
}

/// Coupling scheme of the time integration (physics.md §4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scheme {
    /// Vehicle and bridge solved as one system per step (default).
    #[default]
    Coupled,
    /// The paper's staggered scheme: deck motion of the last step drives the vehicle.
    Staggered,
}

/// Solver settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverSpec {
    /// Coupled (default) or staggered.
    #[serde(default)]
    pub scheme: Scheme,
    /// Time step (s, in [1e-6, 0.1]); automatic (physics.md §4) when omitted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_step: Option<f64>,
    /// Staggered scheme: passes per step (in [1, 100]; default 1 = the non-iterative scheme).
    #[serde(default = "default_iterations")]
    pub iterations: usize,
    /// Staggered scheme: stop iterating when tyre forces change by less than this fraction of
    /// the largest static axle load (-, in [1e-14, 1]; default 1e-9).
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
    /// Free-vibration time after the last axle leaves the deck (s, in [0, 60]; default 0).
    #[serde(default)]
    pub free_vibration: f64,
}

impl Default for SolverSpec {
    fn default() -> Self {
        Self {
            scheme: Scheme::Coupled,
            time_step: None,
            iterations: default_iterations(),
            tolerance: default_tolerance(),
            free_vibration: 0.0,
        }
    }
}

fn default_iterations() -> usize {
    1
}
fn default_tolerance() -> f64 {
    1e-9
}

/// The document as serde sees it, before dispatching the sum-typed members.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioDoc {
    #[serde(default)]
    bridge: Option<BridgeSpec>,
    #[serde(default)]
    vehicle: Option<serde_json::Value>,
    #[serde(default)]
    road: Option<serde_json::Value>,
    #[serde(default)]
    speed: Option<f64>,
    #[serde(default)]
    approach: Option<f64>,
    #[serde(default)]
    solver: Option<SolverSpec>,
}

impl Scenario {
    /// Parses and validates a scenario from JSON, naming bad fields under `prefix`
    /// (`model.scenario` inside a study).
    pub fn from_value(value: &serde_json::Value, prefix: &str) -> Result<Self, ValidationErrors> {
        let doc: ScenarioDoc = from_value(value, prefix)?;
        let mut errors = ValidationErrors::new();
        let vehicle = match &doc.vehicle {
            None | Some(serde_json::Value::Null) => Some(VehicleSpec::Preset(PresetSpec {
                preset: VehiclePreset::PaperTable2,
            })),
            Some(v) => parse_vehicle(v, &join_path(prefix, "vehicle"), &mut errors),
        };
        let road = match &doc.road {
            None | Some(serde_json::Value::Null) => Some(RoadSpec::Smooth),
            Some(v) => parse_road(v, &join_path(prefix, "road"), &mut errors),
        };
        let (Some(vehicle), Some(road)) = (vehicle, road) else {
            return Err(errors);
        };
        let scenario = Scenario {
            bridge: doc.bridge.unwrap_or_default(),
            vehicle,
            road,
            speed: doc.speed,
            approach: doc.approach.unwrap_or(10.0),
            solver: doc.solver.unwrap_or_default(),
        };
        scenario.check(prefix, &mut errors);
        errors.into_result(scenario)
    }

    /// Parses and validates a scenario from JSON text.
    pub fn from_json_str(text: &str) -> Result<Self, ValidationErrors> {
        let value: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| ValidationErrors::single("", format!("malformed JSON: {e}")))?;
        Self::from_value(&value, "")
    }

    /// Range checks of every field, all reported at once.
    fn check(&self, prefix: &str, e: &mut ValidationErrors) {
        let p = |f: &str| join_path(prefix, f);
        let b = &self.bridge;
        e.range(p("bridge.span"), b.span, 1.0, 500.0);
        e.range(p("bridge.mass_per_length"), b.mass_per_length, 10.0, 1e6);
        e.range(
            p("bridge.flexural_rigidity"),
            b.flexural_rigidity,
            1e6,
            1e14,
        );
        e.check(
            (1..=200).contains(&b.modes),
            p("bridge.modes"),
            format!("must be an integer in [1, 200], got {}", b.modes),
        );
        match &b.damping_ratio {
            DampingRatio::Uniform(z) => e.range(p("bridge.damping_ratio"), *z, 0.0, 0.5),
            DampingRatio::PerMode(z) => {
                e.check(
                    z.len() == b.modes,
                    p("bridge.damping_ratio"),
                    format!(
                        "must list one ratio per mode ({} modes), got {}",
                        b.modes,
                        z.len()
                    ),
                );
                for (i, z) in z.iter().enumerate() {
                    e.range(p(&format!("bridge.damping_ratio[{i}]")), *z, 0.0, 0.5);
                }
            }
        }
        positive(
            e,
            p("bridge.extreme_fibre_distance"),
            b.extreme_fibre_distance,
            10.0,
        );
        if let Some(v) = self.speed {
            positive(e, p("speed"), v, 150.0);
        }
        e.range(p("approach"), self.approach, 0.0, 1000.0);
        let s = &self.solver;
        if let Some(dt) = s.time_step {
            e.range(p("solver.time_step"), dt, 1e-6, 0.1);
        }
        e.check(
            (1..=100).contains(&s.iterations),
            p("solver.iterations"),
            format!("must be an integer in [1, 100], got {}", s.iterations),
        );
        e.range(p("solver.tolerance"), s.tolerance, 1e-14, 1.0);
        e.range(p("solver.free_vibration"), s.free_vibration, 0.0, 60.0);
        check_vehicle(&self.vehicle, &p("vehicle"), e);
        check_road(&self.road, &p("road"), e);
    }
}

/// `value` in (0, max].
fn positive(e: &mut ValidationErrors, field: String, value: f64, max: f64) {
    if !(value.is_finite() && value > 0.0 && value <= max) {
        e.push(
            field,
            format!("must be a finite number in (0, {max}], got {value}"),
        );
    }
}

fn parse_vehicle(
    v: &serde_json::Value,
    path: &str,
    errors: &mut ValidationErrors,
) -> Option<VehicleSpec> {
    let Some(obj) = v.as_object() else {
        errors.push(
            path,
            "must be an object: {\"preset\": ...} or {\"kind\": ..., ...}",
        );
        return None;
    };
    let result = if obj.contains_key("preset") {
        from_value::<PresetSpec>(v, path).map(VehicleSpec::Preset)
    } else {
        let kind = obj.get("kind").and_then(|k| k.as_str());
        let mut rest = obj.clone();
        rest.remove("kind");
        let rest = serde_json::Value::Object(rest);
        let custom = match kind {
            Some("moving_forces") => from_value(&rest, path).map(CustomVehicle::MovingForces),
            Some("sprung_mass") => from_value(&rest, path).map(CustomVehicle::SprungMass),
            Some("quarter_car") => from_value(&rest, path).map(CustomVehicle::QuarterCar),
            Some("tractor_semitrailer") => {
                from_value(&rest, path).map(CustomVehicle::TractorSemitrailer)
            }
            _ => Err(ValidationErrors::single(
                join_path(path, "kind"),
                "must be one of \"moving_forces\", \"sprung_mass\", \"quarter_car\", \
                 \"tractor_semitrailer\" (or give {\"preset\": \"paper_table2\" | \
                 \"tractor_semitrailer_5axle\"})",
            )),
        };
        custom.map(VehicleSpec::Custom)
    };
    result.map_err(|e| errors.extend_prefixed("", e)).ok()
}

fn parse_road(
    v: &serde_json::Value,
    path: &str,
    errors: &mut ValidationErrors,
) -> Option<RoadSpec> {
    let Some(obj) = v.as_object() else {
        errors.push(
            path,
            "must be null (smooth), {\"class\": \"A\"..\"H\", ...}, {\"gd_n0\", \"waviness\", ...} \
             or {\"profile\": {\"x\": [...], \"r\": [...]}}",
        );
        return None;
    };
    let result = if obj.contains_key("profile") {
        from_value::<ProfileRoadSpec>(v, path).map(RoadSpec::Profile)
    } else {
        from_value::<RandomRoadSpec>(v, path).map(RoadSpec::Random)
    };
    result.map_err(|e| errors.extend_prefixed("", e)).ok()
}

fn check_vehicle(v: &VehicleSpec, path: &str, e: &mut ValidationErrors) {
    let p = |f: &str| join_path(path, f);
    let VehicleSpec::Custom(custom) = v else {
        return;
    };
    match custom {
        CustomVehicle::MovingForces(m) => {
            e.check(
                (1..=50).contains(&m.axles.len()),
                p("axles"),
                format!("must list 1 to 50 axles, got {}", m.axles.len()),
            );
            for (i, a) in m.axles.iter().enumerate() {
                positive(e, p(&format!("axles[{i}].load")), a.load, 1e7);
                e.range(p(&format!("axles[{i}].offset")), a.offset, 0.0, 100.0);
            }
        }
        CustomVehicle::SprungMass(s) => {
            positive(e, p("mass"), s.mass, 1e6);
            positive(e, p("stiffness"), s.stiffness, 1e10);
            e.range(p("damping"), s.damping, 0.0, 1e8);
        }
        CustomVehicle::QuarterCar(q) => {
            positive(e, p("sprung_mass"), q.sprung_mass, 1e6);
            positive(e, p("unsprung_mass"), q.unsprung_mass, 1e6);
            positive(e, p("suspension_stiffness"), q.suspension_stiffness, 1e10);
            e.range(p("suspension_damping"), q.suspension_damping, 0.0, 1e8);
            positive(e, p("tyre_stiffness"), q.tyre_stiffness, 1e10);
            e.range(p("tyre_damping"), q.tyre_damping, 0.0, 1e8);
        }
        CustomVehicle::TractorSemitrailer(t) => {
            positive(e, p("tractor_mass"), t.tractor_mass, 1e6);
            positive(e, p("trailer_mass"), t.trailer_mass, 1e6);
            positive(e, p("tractor_pitch_inertia"), t.tractor_pitch_inertia, 1e8);
            positive(e, p("trailer_pitch_inertia"), t.trailer_pitch_inertia, 1e8);
            for i in 0..5 {
                positive(e, p(&format!("axle_masses[{i}]")), t.axle_masses[i], 1e5);
                let ks = t.suspension_stiffness[i];
                positive(e, p(&format!("suspension_stiffness[{i}]")), ks, 1e10);
                let cs = t.suspension_damping[i];
                e.range(p(&format!("suspension_damping[{i}]")), cs, 0.0, 1e8);
                positive(
                    e,
                    p(&format!("tyre_stiffness[{i}]")),
                    t.tyre_stiffness[i],
                    1e10,
                );
                e.range(
                    p(&format!("tyre_damping[{i}]")),
                    t.tyre_damping[i],
                    0.0,
                    1e8,
                );
                e.range(
                    p(&format!("axle_positions[{i}]")),
                    t.axle_positions[i],
                    -20.0,
                    20.0,
                );
            }
            e.range(
                p("fifth_wheel_behind_tractor"),
                t.fifth_wheel_behind_tractor,
                -20.0,
                20.0,
            );
            positive(
                e,
                p("fifth_wheel_ahead_of_trailer"),
                t.fifth_wheel_ahead_of_trailer,
                30.0,
            );
            let d = t.axle_positions;
            let trailer = t.fifth_wheel_behind_tractor + t.fifth_wheel_ahead_of_trailer;
            let x = [d[0], d[1], trailer + d[2], trailer + d[3], trailer + d[4]];
            e.check(
                x.windows(2).all(|w| w[1] >= w[0]),
                p("axle_positions"),
                format!(
                    "must put the axles in order front to rear; they sit at {x:?} m behind the \
                     tractor CG"
                ),
            );
        }
    }
}

fn check_road(r: &RoadSpec, path: &str, e: &mut ValidationErrors) {
    let p = |f: &str| join_path(path, f);
    match r {
        RoadSpec::Smooth => {}
        RoadSpec::Random(r) => {
            match (r.class, r.gd_n0) {
                (Some(_), Some(_)) => {
                    e.push(p("gd_n0"), "give either `class` or `gd_n0`, not both")
                }
                (None, None) => e.push(
                    path,
                    "a random road needs `class` (\"A\"..\"H\") or `gd_n0` (m³); use null for a \
                     smooth road",
                ),
                (None, Some(g)) => positive(e, p("gd_n0"), g, 1.0),
                (Some(_), None) => {}
            }
            e.range(p("waviness"), r.waviness, 0.5, 4.0);
            positive(e, p("omega_min"), r.omega_min, 1e4);
            positive(e, p("omega_max"), r.omega_max, 1e4);
            e.check(
                // NaN is reported by the range checks above.
                r.omega_max > r.omega_min || r.omega_max.is_nan() || r.omega_min.is_nan(),
                p("omega_max"),
                format!(
                    "must exceed omega_min ({}), got {}",
                    r.omega_min, r.omega_max
                ),
            );
            positive(
                e,
                p("spatial_frequency_min"),
                r.spatial_frequency_min,
                100.0,
            );
            positive(
                e,
                p("spatial_frequency_max"),
                r.spatial_frequency_max,
                100.0,
            );
            e.check(
                r.spatial_frequency_max > r.spatial_frequency_min
                    || r.spatial_frequency_max.is_nan()
                    || r.spatial_frequency_min.is_nan(),
                p("spatial_frequency_max"),
                format!(
                    "must exceed spatial_frequency_min ({}), got {}",
                    r.spatial_frequency_min, r.spatial_frequency_max
                ),
            );
            e.check(
                (1..=100_000).contains(&r.frequencies),
                p("frequencies"),
                format!("must be an integer in [1, 100000], got {}", r.frequencies),
            );
            e.range(p("envelope_length"), r.envelope_length, 0.0, 2.0);
        }
        RoadSpec::Profile(m) => {
            let (x, h) = (&m.profile.x, &m.profile.r);
            e.check(
                x.len() >= 2,
                p("profile.x"),
                format!("must hold at least 2 positions, got {}", x.len()),
            );
            e.check(
                x.len() == h.len(),
                p("profile.r"),
                format!(
                    "must hold one height per position ({}), got {}",
                    x.len(),
                    h.len()
                ),
            );
            if let Some(i) = x.iter().position(|v| !v.is_finite() || v.abs() > 1e5) {
                e.push(
                    p(&format!("profile.x[{i}]")),
                    format!("must be a finite position in [-1e5, 1e5] m, got {}", x[i]),
                );
            } else if let Some(i) = x.windows(2).position(|w| w[1] <= w[0]) {
                e.push(
                    p(&format!("profile.x[{}]", i + 1)),
                    format!(
                        "positions must increase strictly; {} follows {}",
                        x[i + 1],
                        x[i]
                    ),
                );
            }
            if let Some(i) = h.iter().position(|v| !(v.is_finite() && v.abs() <= 1.0)) {
                e.push(
                    p(&format!("profile.r[{i}]")),
                    format!("must be a finite height in [-1, 1] m, got {}", h[i]),
                );
            }
            e.range(p("envelope_length"), m.envelope_length, 0.0, 2.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn empty_document_is_the_papers_example() {
        let s = Scenario::from_json_str("{}").unwrap();
        assert_eq!(s.bridge, BridgeSpec::default());
        assert_eq!(s.bridge.span, 40.0);
        assert_eq!(
            s.vehicle,
            VehicleSpec::Preset(PresetSpec {
                preset: VehiclePreset::PaperTable2
            })
        );
        assert_eq!(s.road, RoadSpec::Smooth);
        assert_eq!(s.speed, None);
        assert_eq!(s.approach, 10.0);
    }

    #[test]
    fn unknown_field_is_named() {
        let e =
            Scenario::from_value(&json!({"bridge": {"spann": 40}}), "model.scenario").unwrap_err();
        assert_eq!(e.errors[0].field, "model.scenario.bridge.spann");
        assert!(e.errors[0].message.contains("unknown field"), "{e}");
        let e = Scenario::from_value(
            &json!({"vehicle": {"kind": "sprung_mass", "mass": 1.0, "stiffnes": 1.0}}),
            "",
        )
        .unwrap_err();
        assert_eq!(e.errors[0].field, "vehicle.stiffnes");
    }

    #[test]
    fn wrong_type_is_named() {
        let e = Scenario::from_value(&json!({"road": {"class": "A", "frequencies": "many"}}), "")
            .unwrap_err();
        assert_eq!(e.errors[0].field, "road.frequencies");
        let e = Scenario::from_value(
            &json!({"vehicle": {"kind": "moving_forces", "axles": [{"load": 1e5, "offset": "x"}]}}),
            "",
        )
        .unwrap_err();
        assert_eq!(e.errors[0].field, "vehicle.axles[0].offset");
        let e = Scenario::from_value(&json!({"road": {"class": "Z"}}), "").unwrap_err();
        assert_eq!(e.errors[0].field, "road.class");
    }

    #[test]
    fn every_out_of_range_value_is_reported_with_its_range() {
        let e = Scenario::from_value(
            &json!({
                "bridge": {"span": -1.0, "modes": 0},
                "speed": 0.0,
                "road": {"class": "A", "omega_min": 10.0, "omega_max": 5.0},
                "solver": {"time_step": 1.0}
            }),
            "model.scenario",
        )
        .unwrap_err();
        let fields: Vec<&str> = e.errors.iter().map(|e| e.field.as_str()).collect();
        for f in [
            "model.scenario.bridge.span",
            "model.scenario.bridge.modes",
            "model.scenario.speed",
            "model.scenario.road.omega_max",
            "model.scenario.solver.time_step",
        ] {
            assert!(fields.contains(&f), "{f} missing from {fields:?}");
        }
        assert!(e.to_string().contains("[1, 500]"), "{e}");
    }

    #[test]
    fn vehicle_kind_and_road_choice_are_checked() {
        let e = Scenario::from_value(&json!({"vehicle": {"kind": "bicycle"}}), "").unwrap_err();
        assert_eq!(e.errors[0].field, "vehicle.kind");
        let e = Scenario::from_value(&json!({"road": {"waviness": 2}}), "").unwrap_err();
        assert_eq!(e.errors[0].field, "road");
        let e = Scenario::from_value(
            &json!({"road": {"profile": {"x": [0.0, 1.0, 1.0], "r": [0.0, 0.0]}}}),
            "",
        )
        .unwrap_err();
        let fields: Vec<&str> = e.errors.iter().map(|e| e.field.as_str()).collect();
        assert_eq!(fields, ["road.profile.r", "road.profile.x[2]"]);
    }

    #[test]
    fn a_studys_road_accepts_a_seed_and_the_scenario_round_trips() {
        let v = json!({
            "vehicle": {"preset": "tractor_semitrailer_5axle"},
            "road": {"class": "C", "seed": 7},
            "speed": 20.0,
            "solver": {"scheme": "staggered", "time_step": 0.001}
        });
        let s = Scenario::from_value(&v, "").unwrap();
        let again = Scenario::from_value(&serde_json::to_value(&s).unwrap(), "").unwrap();
        assert_eq!(s, again);
        assert_eq!(RoadClass::C.gd_n0(), 256e-6);
        assert_eq!(RoadClass::H.gd_n0(), 262144e-6);
    }
}
