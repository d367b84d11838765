//! The study definition document (docs/statistics.md §2.1) and its validation.
//!
//! `{"name", "model": {"kind": "vbi" | "ishigami" | "g_function", ...}, "samples", "phase_sets",
//! "outputs", "sampler", "second_order", "seed", "resamples", "conf_level", "target"}`, or a
//! speed study `{"name", "model": {"kind": "speed_sweep", ...}, "outputs", "seed"}`
//! (docs/physics.md §6.1), which has no sampling fields. Parsing is strict (unknown fields are errors); the checks that
//! follow report every bad field at once.

pub use super::speed_map::SpeedMapDefinition;
pub use super::target::{IndexKind, Target, TargetIndex};
use crate::sensitivity::design::SamplerKind;
pub use crate::sweep::definition::{FrequencyGrid, SpeedGrid, SpeedSweepDefinition};
use crate::validation::{from_value, join_path, ValidationErrors};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Fewest base rows N (the bootstrap needs two).
pub const MIN_SAMPLES: u32 = 2;
/// Most base rows N (2^24; the Sobol' points have 32 bits).
pub const MAX_SAMPLES: u32 = 1 << 24;
/// Most phase sets R.
pub const MAX_PHASE_SETS: u32 = 1000;
/// Most inputs of a G-function.
pub const MAX_G_INPUTS: usize = 1000;
/// Most groups (bands, G-function groups) of a study.
pub const MAX_GROUPS: usize = 64;
/// Most variants of a study (one sub-study per value of its variant field).
pub const MAX_VARIANTS: usize = 8;
/// Most bands per octave of a band scan.
pub const MAX_PER_OCTAVE: u32 = 12;
/// Most characters of a study's name.
pub const MAX_NAME_CHARS: usize = 200;
/// Most characters of a band's name.
pub const MAX_BAND_NAME_CHARS: usize = 64;
/// Bootstrap resamples allowed.
pub const MIN_RESAMPLES: u32 = 2;
/// Bootstrap resamples allowed.
pub const MAX_RESAMPLES: u32 = 10_000;

/// The study definition document, as submitted (docs/statistics.md §2.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct StudyDefinition {
    /// Name a person gave the study.
    #[cfg_attr(feature = "openapi", schema(min_length = 1, max_length = 200))]
    pub name: String,
    /// What is run: the simulator or an analytic benchmark.
    pub model: ModelDefinition,
    /// Base rows N per phase set; 0 (and absent from the document) for a speed sweep, whose
    /// rows are its grid points.
    #[serde(default, skip_serializing_if = "is_zero")]
    #[cfg_attr(feature = "openapi", schema(minimum = 2, maximum = 16777216))]
    pub samples: u32,
    /// Number of phase sets R (independent replicates for the analytic models).
    #[serde(default = "default_phase_sets")]
    #[cfg_attr(feature = "openapi", schema(minimum = 1, maximum = 1000, default = default_phase_sets))]
    pub phase_sets: u32,
    /// Outputs to analyse; absent: all of the model's (`y` for the analytic models).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outputs: Option<Vec<String>>,
    /// How base rows are drawn.
    #[serde(default)]
    pub sampler: SamplerKind,
    /// Whether to run the BA_g matrices and estimate second-order indices.
    #[serde(default)]
    pub second_order: bool,
    /// Seed of every random number of the study.
    #[serde(default)]
    pub seed: u64,
    /// Bootstrap resamples for the intervals.
    #[serde(default = "default_resamples")]
    #[cfg_attr(feature = "openapi", schema(minimum = 2, maximum = 10000, default = default_resamples))]
    pub resamples: u32,
    /// Confidence level of the intervals, in (0, 1).
    #[serde(default = "default_conf_level")]
    #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0, exclusive_maximum = 1.0, default = default_conf_level))]
    pub conf_level: f64,
    /// A study that stops when precise enough (docs/statistics.md §4.3): `phase_sets` is then
    /// its first checkpoint, and it adds phase sets checkpoint by checkpoint until the named
    /// indices' honest half-widths meet `target.half_width` or the budget is spent; absent: a
    /// fixed study of `phase_sets` sets.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target: Option<Target>,
}

/// The top level as serde reads it, with the model kept as a value so that the model's own
/// errors keep their full path (an internally tagged enum would buffer it and report `model`).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DefinitionDoc {
    name: String,
    model: serde_json::Value,
    #[serde(default)]
    samples: Option<u32>,
    #[serde(default)]
    phase_sets: Option<u32>,
    #[serde(default)]
    outputs: Option<Vec<String>>,
    #[serde(default)]
    sampler: Option<SamplerKind>,
    #[serde(default)]
    second_order: Option<bool>,
    #[serde(default)]
    seed: u64,
    #[serde(default)]
    resamples: Option<u32>,
    #[serde(default)]
    conf_level: Option<f64>,
    #[serde(default)]
    target: Option<serde_json::Value>,
}

impl DefinitionDoc {
    /// The sampling fields a speed sweep does not have, by name, when given.
    fn sampling_fields(&self) -> Vec<&'static str> {
        [
            ("samples", self.samples.is_some()),
            ("phase_sets", self.phase_sets.is_some()),
            ("sampler", self.sampler.is_some()),
            ("second_order", self.second_order.is_some()),
            ("resamples", self.resamples.is_some()),
            ("conf_level", self.conf_level.is_some()),
            ("target", self.target.is_some()),
        ]
        .into_iter()
        .filter_map(|(name, given)| given.then_some(name))
        .collect()
    }
}

impl StudyDefinition {
    /// Reads a definition from JSON, naming the path of any unknown field, wrong type or missing
    /// field (`model.speed.min`); ranges are checked when the study is prepared.
    pub fn from_value(value: &serde_json::Value) -> Result<Self, ValidationErrors> {
        let doc: DefinitionDoc = match from_value(value, "") {
            Ok(doc) => doc,
            Err(mut errors) => {
                // The model is read even so, to report every bad field of both levels at once.
                if let Some(Err(more)) = value
                    .get("model")
                    .map(|m| ModelDefinition::from_value(m, "model"))
                {
                    errors.extend_prefixed("", more);
                }
                return Err(errors);
            }
        };
        let model = ModelDefinition::from_value(&doc.model, "model")?;
        let target = doc
            .target
            .as_ref()
            .map(|t| from_value::<Target>(t, "target"))
            .transpose()?;
        let samples = if matches!(model, ModelDefinition::SpeedSweep(_)) {
            let given = doc.sampling_fields();
            if !given.is_empty() {
                let mut errors = ValidationErrors::new();
                for field in given {
                    errors.push(
                        field,
                        "is not a field of a speed_sweep study: its runs are the grid of \
                         model.speed x model.bridge_frequency (x model.realisations)",
                    );
                }
                return Err(errors);
            }
            0
        } else {
            doc.samples
                .ok_or_else(|| ValidationErrors::single("samples", "missing field `samples`"))?
        };
        Ok(Self {
            name: doc.name,
            model,
            samples,
            phase_sets: doc.phase_sets.unwrap_or_else(default_phase_sets),
            outputs: doc.outputs,
            sampler: doc.sampler.unwrap_or_default(),
            second_order: doc.second_order.unwrap_or_default(),
            seed: doc.seed,
            resamples: doc.resamples.unwrap_or_else(default_resamples),
            conf_level: doc.conf_level.unwrap_or_else(default_conf_level),
            target,
        })
    }
}

impl ModelDefinition {
    /// Reads a model by its `kind`, naming fields under `path`.
    fn from_value(value: &serde_json::Value, path: &str) -> Result<Self, ValidationErrors> {
        let Some(obj) = value.as_object() else {
            return Err(ValidationErrors::single(
                path,
                "must be an object {\"kind\": \"vbi\" | \"speed_sweep\" | \"ishigami\" | \
                 \"g_function\", ...}",
            ));
        };
        let mut rest = obj.clone();
        let kind = rest.remove("kind");
        let rest = serde_json::Value::Object(rest);
        match kind.as_ref().and_then(|k| k.as_str()) {
            Some("vbi") => vbi_from_value(rest, path).map(ModelDefinition::Vbi),
            Some("ishigami") => from_value(&rest, path).map(ModelDefinition::Ishigami),
            Some("g_function") => from_value(&rest, path).map(ModelDefinition::GFunction),
            Some("speed_sweep") => from_value(&rest, path).map(ModelDefinition::SpeedSweep),
            _ => Err(ValidationErrors::single(
                join_path(path, "kind"),
                "must be one of \"vbi\", \"speed_sweep\", \"ishigami\", \"g_function\"",
            )),
        }
    }
}

/// Reads a simulator model; its `bands` are read apart, as a list or a scan by their JSON type,
/// so that a bad band names its own path (`model.bands[1].min_hz`, `model.bands.scan.unit`).
fn vbi_from_value(
    mut rest: serde_json::Value,
    path: &str,
) -> Result<VbiDefinition, ValidationErrors> {
    let bands = rest.as_object_mut().and_then(|o| o.remove("bands"));
    let mut def: VbiDefinition = from_value(&rest, path)?;
    let at = join_path(path, "bands");
    def.bands = match bands {
        None => Bands::default(),
        Some(v @ serde_json::Value::Array(_)) => Bands::List(from_value(&v, &at)?),
        Some(v @ serde_json::Value::Object(_)) => Bands::Scan(from_value(&v, &at)?),
        Some(_) => {
            return Err(ValidationErrors::single(
                at,
                "must be a list of bands [{\"name\", \"min_hz\", \"max_hz\"}, ...] or a scan \
                 {\"scan\": {\"unit\": \"wavelength\" | \"hz\", \"min\", \"max\", \"per_octave\"}}",
            ))
        }
    };
    Ok(def)
}

fn is_zero(n: &u32) -> bool {
    *n == 0
}
fn default_phase_sets() -> u32 {
    1
}
fn default_resamples() -> u32 {
    100
}
fn default_conf_level() -> f64 {
    0.95
}

/// The model a study runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ModelDefinition {
    /// The vehicle–bridge simulator over a random harmonic road.
    Vbi(VbiDefinition),
    /// The Ishigami function.
    Ishigami(IshigamiDefinition),
    /// Sobol's G-function.
    GFunction(GFunctionDefinition),
    /// A speed study: the simulator over a grid of speeds and bridge frequencies
    /// (docs/physics.md §6.1).
    SpeedSweep(SpeedSweepDefinition),
}

/// The simulator as a study model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct VbiDefinition {
    /// A scenario document without `speed` (docs/physics.md), whose road is a random road on a
    /// temporal or a spatial grid.
    #[cfg_attr(feature = "openapi", schema(schema_with = crate::scenario::schema::study_ref))]
    pub scenario: serde_json::Value,
    /// The speed's range; the speed is uniform on it (a single speed when `min = max`).
    pub speed: SpeedRange,
    /// Bands of the road's harmonics, each a group; harmonics no band covers form the group
    /// `rest`. A list of bands, or a scan that cuts a range into octave bands
    /// (docs/statistics.md §1.1).
    #[serde(default)]
    pub bands: Bands,
    /// Beyond the paper: draw the phases per run, as a group `phases` of their own, instead of
    /// fixing one phase set per design.
    #[serde(default)]
    pub phases_as_group: bool,
    /// Values of one scenario field, one sub-study per value run through the same plan
    /// (`{"road.class": ["A", "B", "C"]}`; docs/statistics.md §1.2); absent: one study.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variants: Option<BTreeMap<String, Vec<serde_json::Value>>>,
    /// Beyond the speed-averaged indices, every band's indices at fixed speeds, each a study of
    /// that speed alone (docs/statistics.md §1.4); absent: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_map: Option<SpeedMapDefinition>,
}

/// The bands of a simulator study: a list, or a scan (docs/statistics.md §1.1).
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Bands {
    /// Bands as given, in report order.
    List(Vec<Band>),
    /// A range cut into bands of a fraction of an octave each.
    Scan(BandScanDocument),
}

impl Default for Bands {
    fn default() -> Self {
        Bands::List(Vec::new())
    }
}

/// `{"scan": {...}}`: the bands of a scan.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BandScanDocument {
    /// The range and its division.
    pub scan: BandScan,
}

/// A range of wavelengths (m) or temporal frequencies (Hz) cut into `per_octave` bands per
/// octave, from `min` up; the last band ends at `max` (docs/statistics.md §1.1).
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BandScan {
    /// The unit of `min` and `max`.
    pub unit: ScanUnit,
    /// Lower end of the range (m or Hz).
    pub min: f64,
    /// Upper end of the range (m or Hz).
    pub max: f64,
    /// Bands per octave (default 1).
    #[serde(default = "default_per_octave")]
    pub per_octave: u32,
}

fn default_per_octave() -> u32 {
    1
}

/// The unit of a band scan.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScanUnit {
    /// Road wavelengths (m), for a spatial road.
    Wavelength,
    /// Temporal frequencies (Hz), for a temporal road.
    Hz,
}

/// Range of the speed (m/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct SpeedRange {
    /// Lowest speed (m/s).
    pub min: f64,
    /// Highest speed (m/s); also the design speed that fixes the time step of every run.
    pub max: f64,
}

/// A band of road harmonics, given by one pair of edges: temporal frequencies `[min_hz, max_hz)`
/// for a temporal road; wavelengths `[min_wavelength_m, max_wavelength_m)` or spatial
/// frequencies `[min_cycles_per_m, max_cycles_per_m)` for a spatial road (docs/statistics.md §1).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Band {
    /// Group name.
    pub name: String,
    /// Lower edge (Hz), inclusive.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_hz: Option<f64>,
    /// Upper edge (Hz), exclusive.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_hz: Option<f64>,
    /// Shortest wavelength (m), inclusive.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_wavelength_m: Option<f64>,
    /// Longest wavelength (m), exclusive.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_wavelength_m: Option<f64>,
    /// Lower spatial frequency (cycles/m), inclusive.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_cycles_per_m: Option<f64>,
    /// Upper spatial frequency (cycles/m), exclusive.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_cycles_per_m: Option<f64>,
}

/// The Ishigami function's coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct IshigamiDefinition {
    /// Coefficient `a` (default 7).
    #[serde(default = "default_ishigami_a")]
    pub a: f64,
    /// Coefficient `b` (default 0.1).
    #[serde(default = "default_ishigami_b")]
    pub b: f64,
}

fn default_ishigami_a() -> f64 {
    7.0
}
fn default_ishigami_b() -> f64 {
    0.1
}

/// The G-function's coefficients and optional groups.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct GFunctionDefinition {
    /// One coefficient `a_i >= 0` per input.
    pub a: Vec<f64>,
    /// Groups of 0-based input indices (`x1` is 0), named `g1`, `g2`, ...; inputs in no group
    /// form the group `rest`. Absent: every input is its own group `x1`, `x2`, ...
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub groups: Option<Vec<Vec<usize>>>,
}
