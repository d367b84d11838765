//! Variants (docs/statistics.md §1.2): one sensitivity sub-study per value of one scenario
//! field (`{"road.class": ["A", "B", "C"]}`), all in one plan. Variant `v`'s phase set `r` is
//! the study's phase set `v R + r`, so a batch stays a phase set and a row range and the queue
//! needs nothing new; every variant has the same seed, hence the same design and phases (common
//! random numbers: the variants differ by their field alone). The results put the sub-studies'
//! documents side by side.

use super::sensitivity::SensitivityStudy;
use super::*;
use crate::batch::{BatchOutput, BatchSpec};
use crate::limits::MAX_TOTAL_RUNS;
use crate::scenario::RoadClass;
use crate::validation::ValidationErrors;
use std::ops::ControlFlow;

/// The scenario fields a study may vary.
pub const VARIABLE_FIELDS: [&str; 1] = ["road.class"];

/// A study of several variants, prepared to evaluate batches.
#[derive(Debug)]
pub struct VariantStudy {
    pub(super) definition: StudyDefinition,
    field: String,
    values: Vec<serde_json::Value>,
    pub(super) studies: Vec<SensitivityStudy>,
}

impl VariantStudy {
    /// Validates a simulator study with `model.variants` and prepares one sub-study per value.
    pub fn new(definition: StudyDefinition) -> Result<Self, ValidationErrors> {
        let ModelDefinition::Vbi(model) = &definition.model else {
            return Err(ValidationErrors::single(
                "model.variants",
                "only a vbi study has variants",
            ));
        };
        let variants = model.variants.clone().unwrap_or_default();
        let (field, values) = check(&variants)?;
        let mut studies = Vec::with_capacity(values.len());
        for value in &values {
            let mut sub = definition.clone();
            if let ModelDefinition::Vbi(m) = &mut sub.model {
                m.variants = None;
                set_class(&mut m.scenario, value);
            }
            let study = SensitivityStudy::new(sub).map_err(|e| {
                let mut out = ValidationErrors::new();
                for err in e.errors {
                    out.push(
                        err.field,
                        format!("{} (variant {field} = {value})", err.message),
                    );
                }
                out
            })?;
            studies.push(study);
        }
        let runs: u64 = studies.iter().map(|s| s.total_runs()).sum();
        if runs > MAX_TOTAL_RUNS {
            return Err(ValidationErrors::single(
                "samples",
                format!(
                    "the {} variants need {runs} runs together; at most {MAX_TOTAL_RUNS} are \
                     allowed: lower samples, phase_sets or the number of variants",
                    studies.len()
                ),
            ));
        }
        Ok(Self {
            definition,
            field,
            values,
            studies,
        })
    }

    /// The first variant, whose groups, outputs and layout every variant shares.
    pub fn first(&self) -> &SensitivityStudy {
        &self.studies[0]
    }

    /// Phase sets of one variant.
    fn per_variant(&self) -> u32 {
        self.definition.phase_sets
    }

    /// Total model runs of every variant.
    pub fn total_runs(&self) -> u64 {
        self.studies.iter().map(|s| s.total_runs()).sum()
    }

    /// Every batch of every variant, variant by variant.
    pub fn plan(&self, rows_per_batch: u32) -> Vec<BatchSpec> {
        let r = self.per_variant();
        (0..self.studies.len() as u32)
            .flat_map(|v| {
                self.studies[v as usize]
                    .plan(rows_per_batch)
                    .into_iter()
                    .map(move |b| BatchSpec {
                        phase_set: v * r + b.phase_set,
                        ..b
                    })
            })
            .collect()
    }

    /// The variant of a study's batch and the batch as that variant numbers it.
    fn local(&self, b: &BatchSpec) -> (usize, BatchSpec) {
        parts::local(b, self.per_variant(), self.studies.len())
    }

    /// The outputs of variant `v` among `outputs`, renumbered as that variant numbers them.
    fn outputs_of(&self, v: usize, outputs: &[BatchOutput]) -> Vec<BatchOutput> {
        parts::outputs_of(v, outputs, self.per_variant(), self.studies.len())
    }

    /// Runs one batch of the variant it belongs to.
    pub fn evaluate(
        &self,
        batch: &BatchSpec,
        observer: &mut dyn FnMut(u64) -> ControlFlow<()>,
    ) -> Result<Option<BatchOutput>, EvaluationError> {
        let (v, local) = self.local(batch);
        let out = self.studies[v].evaluate(&local, observer)?;
        Ok(out.map(|o| BatchOutput {
            batch: *batch,
            values: o.values,
        }))
    }

    /// The results document: the first variant's groups, and every variant's own results side
    /// by side under `variants`.
    pub fn aggregate(&self, outputs: &[BatchOutput]) -> Result<StudyResults, AggregationError> {
        let r = self.per_variant();
        let mut variants = Vec::with_capacity(self.studies.len());
        for (v, study) in self.studies.iter().enumerate() {
            let results = study.aggregate(&self.outputs_of(v, outputs))?;
            variants.push(VariantResults {
                field: self.field.clone(),
                value: self.values[v].clone(),
                results,
            });
        }
        // Every batch belongs to some variant's range, or the variant's check refused it.
        let first = &variants[0].results;
        let mut notes = first.notes.clone();
        notes.push(format!(
            "One sub-study per value of {} under `variants`, each with the same seed, hence the \
             same design and phases: they differ by that field alone. Phase set r of variant v \
             is the study's phase set v x {r} + r.",
            self.field
        ));
        Ok(StudyResults {
            name: self.definition.name.clone(),
            partial: variants.iter().any(|v| v.results.partial),
            phase_sets: self.definition.phase_sets,
            phase_sets_complete: variants
                .iter()
                .enumerate()
                .flat_map(|(v, x)| {
                    x.results
                        .phase_sets_complete
                        .iter()
                        .map(move |p| v as u32 * r + p)
                })
                .collect(),
            samples: self.definition.samples,
            runs_per_row: first.runs_per_row,
            runs_completed: variants.iter().map(|v| v.results.runs_completed).sum(),
            total_runs: self.total_runs(),
            conf_level: self.definition.conf_level,
            resamples: self.definition.resamples,
            groups: first.groups.clone(),
            notes,
            intervals: first.intervals.clone(),
            outputs: Default::default(),
            variants: Some(variants),
            speed_map: None,
            target: None,
            definition: self.definition.clone(),
        })
    }

    /// Every variant's SALib design, phase sets numbered as the study numbers them (the problem
    /// is the same for every value of a road class).
    pub fn salib_export(&self, outputs: &[BatchOutput]) -> Result<SalibExport, AggregationError> {
        let r = self.per_variant();
        let mut export: Option<SalibExport> = None;
        for (v, study) in self.studies.iter().enumerate() {
            let mut part = study.salib_export(&self.outputs_of(v, outputs))?;
            for set in &mut part.phase_sets {
                set.phase_set += v as u32 * r;
            }
            match &mut export {
                None => export = Some(part),
                Some(e) => e.phase_sets.extend(part.phase_sets),
            }
        }
        Ok(export.expect("a variant study has at least one variant"))
    }
}

/// The one field and its values, each checked.
fn check(
    variants: &std::collections::BTreeMap<String, Vec<serde_json::Value>>,
) -> Result<(String, Vec<serde_json::Value>), ValidationErrors> {
    let allowed = VARIABLE_FIELDS.join(", ");
    let mut fields = variants.iter();
    let (Some((field, values)), None) = (fields.next(), fields.next()) else {
        return Err(ValidationErrors::single(
            "model.variants",
            format!(
                "must name exactly one scenario field with its values, e.g. \
                 {{\"road.class\": [\"A\", \"B\", \"C\"]}}; got {} fields",
                variants.len()
            ),
        ));
    };
    let path = format!("model.variants.{field}");
    if !VARIABLE_FIELDS.contains(&field.as_str()) {
        return Err(ValidationErrors::single(
            path,
            format!("`{field}` cannot be varied; allowed: {allowed}"),
        ));
    }
    if !(1..=MAX_VARIANTS).contains(&values.len()) {
        return Err(ValidationErrors::single(
            path,
            format!(
                "must list between 1 and {MAX_VARIANTS} values, got {}",
                values.len()
            ),
        ));
    }
    let mut errors = ValidationErrors::new();
    for (i, value) in values.iter().enumerate() {
        let at = format!("{path}[{i}]");
        if serde_json::from_value::<RoadClass>(value.clone()).is_err() {
            errors.push(
                at,
                format!("must be a road class \"A\" to \"H\" (ISO 8608), got {value}"),
            );
        } else if let Some(j) = values[..i].iter().position(|w| w == value) {
            errors.push(at, format!("{value} is given twice ({path}[{j}] too)"));
        }
    }
    errors.into_result((field.clone(), values.clone()))
}

/// The scenario with its road's class set to `value` (and any `gd_n0` removed, which the class
/// replaces); a road that is not an object is left for the sub-study to refuse.
fn set_class(scenario: &mut serde_json::Value, value: &serde_json::Value) {
    if let Some(road) = scenario.get_mut("road").and_then(|r| r.as_object_mut()) {
        road.remove("gd_n0");
        road.insert("class".to_string(), value.clone());
    }
}
