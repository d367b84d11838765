//! Studies: a validated study definition prepared to evaluate batches and aggregate their
//! outputs — into grouped Sobol' indices for a sensitivity study (docs/statistics.md §2, §4), or
//! into the grid, maxima and critical ratios of a speed sweep (docs/physics.md §6.1).
//!
//! The flow: [`Study::from_value`] validates a definition and builds its model, groups and
//! design (or its sweep's bridges); [`Study::plan`] cuts it into batches; [`Study::evaluate`]
//! runs one batch anywhere from its [`BatchSpec`] alone; [`Study::aggregate_document`] turns
//! batch outputs, in any order, into the results document — bit-identical whatever the split,
//! because it sorts the rows and computes in one fixed order.

mod bands;
mod batches;
mod definition;
mod error;
mod export;
mod extend;
mod mode_speeds;
mod parts;
pub mod plan;
mod prepare;
mod results;
mod road_grid;
mod sensitivity;
mod sizing;
mod speed_map;
mod speed_sweep;
mod target;
mod variants;

pub use definition::*;
pub use error::{AggregationError, BatchLabel, BatchRangeError, EvaluationError, RunPlace};
pub use export::{SalibExport, SalibPhaseSet};
pub use results::*;
pub use sizing::{BatchSizing, Crowd};
pub use speed_map::{
    single_speed_definition, SpeedMapResults, SpeedMapRow, SpeedPoint, MAX_MAP_SPEEDS,
};
pub use target::{IndexWidth, TargetProgress, TargetState, DEFAULT_CHECKPOINT_EVERY};

use crate::batch::{BatchOutput, BatchSpec};
use crate::sweep::results::SweepResults;
use crate::sweep::SpeedSweep;
use crate::validation::ValidationErrors;
pub(crate) use sensitivity::SensitivityStudy;
use serde::Serialize;
use speed_map::SpeedMapStudy;
use speed_sweep::SweepStudy;
use std::ops::ControlFlow;
use variants::VariantStudy;

/// A validated study, prepared to evaluate batches.
#[derive(Debug)]
pub struct Study {
    kind: Kind,
}

/// What a study computes.
#[derive(Debug)]
enum Kind {
    /// Grouped Sobol' indices.
    Sensitivity(Box<SensitivityStudy>),
    /// A speed sweep.
    SpeedSweep(Box<SweepStudy>),
    /// Grouped Sobol' indices of several variants of one scenario field.
    Variants(Box<VariantStudy>),
    /// Grouped Sobol' indices over the speed range and at fixed speeds.
    SpeedMap(Box<SpeedMapStudy>),
}

/// The results document of either kind of study, as it is printed and served.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum ResultsDocument {
    /// A sensitivity study's indices.
    Sensitivity(Box<StudyResults>),
    /// A speed sweep's grid, maxima and critical ratios.
    SpeedSweep(Box<SweepResults>),
}

impl Study {
    /// Parses and validates a study definition, reporting every bad field at once.
    pub fn from_value(value: &serde_json::Value) -> Result<Self, ValidationErrors> {
        Self::new(StudyDefinition::from_value(value)?)
    }

    /// Parses and validates a study definition from JSON text, refusing duplicate keys.
    pub fn from_json_str(text: &str) -> Result<Self, ValidationErrors> {
        Self::from_value(&crate::validation::parse_json(text)?)
    }

    /// Parses and validates a study definition from JSON bytes, refusing duplicate keys.
    pub fn from_json_slice(bytes: &[u8]) -> Result<Self, ValidationErrors> {
        Self::from_value(&crate::validation::parse_json_slice(bytes)?)
    }

    /// Validates an already parsed definition and prepares the study.
    pub fn new(definition: StudyDefinition) -> Result<Self, ValidationErrors> {
        let plain = match &definition.model {
            ModelDefinition::SpeedSweep(_) => false,
            ModelDefinition::Vbi(v) => v.variants.is_none() && v.speed_map.is_none(),
            _ => true,
        };
        if definition.target.is_some() && !plain {
            return Err(ValidationErrors::single(
                "target",
                "a target study is a plain sensitivity study: not a speed_sweep, and without \
                 model.variants or model.speed_map (docs/statistics.md §4.3)",
            ));
        }
        let kind = match definition.model {
            ModelDefinition::SpeedSweep(_) => {
                Kind::SpeedSweep(Box::new(SweepStudy::new(definition)?))
            }
            ModelDefinition::Vbi(VbiDefinition {
                speed_map: Some(_), ..
            }) => Kind::SpeedMap(Box::new(SpeedMapStudy::new(definition)?)),
            ModelDefinition::Vbi(VbiDefinition {
                variants: Some(_), ..
            }) => Kind::Variants(Box::new(VariantStudy::new(definition)?)),
            _ => Kind::Sensitivity(Box::new(SensitivityStudy::new(definition)?)),
        };
        Ok(Self { kind })
    }

    /// The definition this study was built from.
    pub fn definition(&self) -> &StudyDefinition {
        match &self.kind {
            Kind::Sensitivity(s) => s.definition(),
            Kind::SpeedSweep(s) => &s.definition,
            Kind::Variants(s) => &s.definition,
            Kind::SpeedMap(s) => &s.definition,
        }
    }

    /// The prepared sweep of a speed study; `None` for a sensitivity study.
    pub fn speed_sweep(&self) -> Option<&SpeedSweep> {
        match &self.kind {
            Kind::Sensitivity(_) | Kind::Variants(_) | Kind::SpeedMap(_) => None,
            Kind::SpeedSweep(s) => Some(&s.sweep),
        }
    }

    /// Names of the groups, in the order of every index table (`speed`, bands, `rest`, ...);
    /// none for a speed sweep.
    pub fn group_names(&self) -> Vec<String> {
        match &self.kind {
            Kind::Sensitivity(s) => s.group_names(),
            Kind::SpeedSweep(_) => Vec::new(),
            Kind::Variants(s) => s.first().group_names(),
            Kind::SpeedMap(s) => s.main.group_names(),
        }
    }

    /// Names of the analysed outputs, in the order of a batch's values.
    pub fn output_names(&self) -> &[String] {
        match &self.kind {
            Kind::Sensitivity(s) => s.output_names(),
            Kind::SpeedSweep(s) => s.sweep.output_names(),
            Kind::Variants(s) => s.first().output_names(),
            Kind::SpeedMap(s) => s.main.output_names(),
        }
    }

    /// Model runs per row: G + 2, or 2G + 2 with second-order indices, per base row; a speed
    /// sweep's realisations (at least 1) per grid point.
    pub fn runs_per_row(&self) -> u32 {
        match &self.kind {
            Kind::Sensitivity(s) => s.runs_per_row(),
            Kind::SpeedSweep(s) => s.shape().runs_per_row,
            Kind::Variants(s) => s.first().runs_per_row(),
            Kind::SpeedMap(s) => s.main.runs_per_row(),
        }
    }

    /// Total model runs of the study.
    pub fn total_runs(&self) -> u64 {
        match &self.kind {
            Kind::Sensitivity(s) => s.total_runs(),
            Kind::Variants(s) => s.total_runs(),
            Kind::SpeedMap(s) => s.total_runs(),
            Kind::SpeedSweep(s) => {
                let shape = s.shape();
                u64::from(shape.rows) * u64::from(shape.runs_per_row)
            }
        }
    }

    /// Work units of one run, at most: for the simulator `steps × modes × harmonics` of a
    /// crossing at the lowest speed (the longest) with the study's time step (see
    /// [`crate::physics::cost::work`]; a sweep takes its stiffest bridge, whose
    /// step is the shortest); for an analytic model its number of inputs.
    pub fn work_per_run(&self) -> u64 {
        match &self.kind {
            Kind::Sensitivity(s) => s.work_per_run(),
            Kind::SpeedSweep(s) => s.sweep.work_per_run(),
            Kind::Variants(s) => s.first().work_per_run(),
            Kind::SpeedMap(s) => s.work_per_run(),
        }
    }

    /// Most model runs the study may take: [`Study::total_runs`], or a target study's at its
    /// cap (docs/statistics.md §4.3).
    pub fn most_runs(&self) -> u64 {
        match &self.kind {
            Kind::Sensitivity(s) => s.most_runs(),
            _ => self.total_runs(),
        }
    }

    /// Work units of the whole study, at most: [`Study::work_per_run`] × [`Study::most_runs`],
    /// saturating.
    pub fn work(&self) -> u64 {
        self.work_per_run().saturating_mul(self.most_runs())
    }

    /// The definition's precision target, for a study that stops when precise enough.
    pub fn target(&self) -> Option<&Target> {
        self.definition().target.as_ref()
    }

    /// A target study's progress from its batch outputs in any order: the decision at each
    /// checkpoint whose phase sets are all complete (docs/statistics.md §4.3); `None` for a
    /// fixed study.
    pub fn target_progress(
        &self,
        outputs: &[BatchOutput],
    ) -> Result<Option<TargetProgress>, AggregationError> {
        match &self.kind {
            Kind::Sensitivity(s) => s.target_progress(outputs),
            _ => Ok(None),
        }
    }

    /// The batches that extend a study of definition `old` to this one, which differs from it
    /// by more `phase_sets` and/or `samples` only: the new rows of the old phase sets, then
    /// the new sets (docs/statistics.md §4.4). Refused, naming the field, for anything but a
    /// plain fixed sensitivity study that grows.
    pub fn extension_plan(
        &self,
        old: &StudyDefinition,
        rows_per_batch: u32,
    ) -> Result<Vec<BatchSpec>, ValidationErrors> {
        extend::plan(old, self.definition(), rows_per_batch)
    }

    /// The batches of the phase sets `sets` (a target study's next checkpoint), in order;
    /// only a plain sensitivity study plans a range, the others plan all or nothing.
    pub fn plan_range(&self, rows_per_batch: u32, sets: std::ops::Range<u32>) -> Vec<BatchSpec> {
        match &self.kind {
            Kind::Sensitivity(s) => s.plan_range(rows_per_batch, sets),
            _ => {
                let mut batches = self.plan(rows_per_batch);
                batches.retain(|b| sets.contains(&b.phase_set));
                batches
            }
        }
    }

    /// Rows of each phase set of the plan: the base rows N of a sensitivity study, the grid
    /// points of a speed sweep.
    fn rows_per_phase_set(&self) -> u32 {
        match &self.kind {
            Kind::Sensitivity(s) => s.definition().samples,
            Kind::Variants(s) => s.definition.samples,
            Kind::SpeedMap(s) => s.definition.samples,
            Kind::SpeedSweep(s) => s.shape().rows,
        }
    }

    /// Whether the study's runs are the simulator's, whose cost is their work units, rather
    /// than an analytic model's, which cost nanoseconds.
    fn simulates(&self) -> bool {
        matches!(
            self.definition().model,
            ModelDefinition::Vbi(_) | ModelDefinition::SpeedSweep(_)
        )
    }

    /// Every batch of the study, in order (phase set, then rows); a target study's up to its
    /// first checkpoint (docs/statistics.md §4.3).
    pub fn plan(&self, rows_per_batch: u32) -> Vec<BatchSpec> {
        match &self.kind {
            Kind::Sensitivity(s) => s.plan(rows_per_batch),
            Kind::SpeedSweep(s) => batches::plan(s.shape(), rows_per_batch),
            Kind::Variants(s) => s.plan(rows_per_batch),
            Kind::SpeedMap(s) => s.plan(rows_per_batch),
        }
    }

    /// Runs one batch. `observer` is called after each row with the runs done so far in this
    /// batch; `ControlFlow::Break` stops early and returns `Ok(None)`.
    pub fn evaluate(
        &self,
        batch: &BatchSpec,
        observer: &mut dyn FnMut(u64) -> ControlFlow<()>,
    ) -> Result<Option<BatchOutput>, EvaluationError> {
        match &self.kind {
            Kind::Sensitivity(s) => s.evaluate(batch, observer),
            Kind::SpeedSweep(s) => s.evaluate(batch, observer),
            Kind::Variants(s) => s.evaluate(batch, observer),
            Kind::SpeedMap(s) => s.evaluate(batch, observer),
        }
    }

    /// A sensitivity study's results from batch outputs given in any order; phase sets whose
    /// batches are not all present are left out and the results marked partial. A speed sweep
    /// has another document: see [`Study::aggregate_document`].
    pub fn aggregate(&self, outputs: &[BatchOutput]) -> Result<StudyResults, AggregationError> {
        match &self.kind {
            Kind::Sensitivity(s) => s.aggregate(outputs),
            Kind::Variants(s) => s.aggregate(outputs),
            Kind::SpeedMap(s) => s.aggregate(outputs),
            Kind::SpeedSweep(_) => Err(AggregationError::NotSensitivity),
        }
    }

    /// The results document of either kind from batch outputs given in any order.
    pub fn aggregate_document(
        &self,
        outputs: &[BatchOutput],
    ) -> Result<ResultsDocument, AggregationError> {
        Ok(match &self.kind {
            Kind::Sensitivity(s) => ResultsDocument::Sensitivity(Box::new(s.aggregate(outputs)?)),
            Kind::SpeedSweep(s) => ResultsDocument::SpeedSweep(Box::new(s.aggregate(outputs)?)),
            Kind::Variants(s) => ResultsDocument::Sensitivity(Box::new(s.aggregate(outputs)?)),
            Kind::SpeedMap(s) => ResultsDocument::Sensitivity(Box::new(s.aggregate(outputs)?)),
        })
    }

    /// Phase sets in the plan: `phase_sets`, times the number of variants for a study of
    /// variants (whose variant `v` has the phase sets `v R .. (v + 1) R`); 1 for a speed sweep.
    pub fn plan_phase_sets(&self) -> u32 {
        match &self.kind {
            Kind::Sensitivity(s) => s.definition().phase_sets,
            Kind::SpeedSweep(_) => 1,
            Kind::Variants(s) => s.definition.phase_sets * s.studies.len() as u32,
            Kind::SpeedMap(s) => s.plan_phase_sets(),
        }
    }

    /// The sensitivity study behind this study (a study of variants: its first variant, whose
    /// inputs every variant shares), or the error for a sweep.
    pub(crate) fn sensitivity(&self) -> Result<&SensitivityStudy, AggregationError> {
        match &self.kind {
            Kind::Sensitivity(s) => Ok(s),
            Kind::Variants(s) => Ok(s.first()),
            Kind::SpeedMap(s) => Ok(&s.main),
            Kind::SpeedSweep(_) => Err(AggregationError::NotSensitivity),
        }
    }
}
