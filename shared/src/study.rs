//! CONTRACT SKELETON (sensitivity helper replaces the bodies; keep these names and signatures).

use crate::batch::{BatchOutput, BatchSpec};
use crate::validation::ValidationErrors;
use std::ops::ControlFlow;

/// The study definition document, as submitted (sensitivity.md; issue 3 lists its fields).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StudyDefinition {
    /// Name a person gave the study.
    pub name: String,
}

/// The results document of a study (what `vbi-worker study` prints and the server returns).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StudyResults {
    /// True while some phase sets are still missing.
    pub partial: bool,
}

/// A run of a batch failed (non-finite output, model error); the message is for a person.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct EvaluationError(pub String);

/// Batch outputs that do not belong to the study (wrong range, wrong length, overlap).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct AggregationError(pub String);

/// A validated study, prepared to evaluate batches.
#[derive(Debug)]
pub struct Study {}

impl Study {
    /// Parses and validates a study definition, reporting every bad field at once.
    pub fn from_value(_value: &serde_json::Value) -> Result<Self, ValidationErrors> {
        todo!("sensitivity")
    }
    /// Parses and validates a study definition from JSON text.
    pub fn from_json_str(_text: &str) -> Result<Self, ValidationErrors> {
        todo!("sensitivity")
    }
    /// The definition this study was built from.
    pub fn definition(&self) -> &StudyDefinition {
        todo!("sensitivity")
    }
    /// Model runs per base row (G + 2, or 2G + 2 with second-order indices).
    pub fn runs_per_row(&self) -> u32 {
        todo!("sensitivity")
    }
    /// Total model runs of the study.
    pub fn total_runs(&self) -> u64 {
        todo!("sensitivity")
    }
    /// Base rows per batch that make a batch seconds to a minute of work on one core.
    pub fn default_rows_per_batch(&self) -> u32 {
        todo!("sensitivity")
    }
    /// Every batch of the study, in order (phase set, then rows).
    pub fn plan(&self, _rows_per_batch: u32) -> Vec<BatchSpec> {
        todo!("sensitivity")
    }
    /// Runs one batch. `observer` is called after each base row with the runs done so far in
    /// this batch; `ControlFlow::Break` stops early and returns `Ok(None)`.
    pub fn evaluate(
        &self,
        _batch: &BatchSpec,
        _observer: &mut dyn FnMut(u64) -> ControlFlow<()>,
    ) -> Result<Option<BatchOutput>, EvaluationError> {
        todo!("sensitivity")
    }
    /// Combines batch outputs given in any order into the results document; phase sets whose
    /// batches are not all present are left out and the results marked partial.
    pub fn aggregate(&self, _outputs: &[BatchOutput]) -> Result<StudyResults, AggregationError> {
        todo!("sensitivity")
    }
}
