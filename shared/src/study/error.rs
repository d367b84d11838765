//! Why a batch could not be evaluated, or batch outputs could not be aggregated.

use crate::batch::BatchSpec;
use crate::sensitivity::models::ModelError;
use std::fmt;

/// `(phase set r, rows a..b)` in messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BatchLabel(pub BatchSpec);

impl fmt::Display for BatchLabel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let b = &self.0;
        write!(
            f,
            "(phase set {}, rows {}..{})",
            b.phase_set, b.row_start, b.row_end
        )
    }
}

/// A batch that does not lie within its study.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BatchRangeError {
    /// Its phase set is not one of the study's `0..phase_sets`.
    #[error("batch {batch}: phase set {} outside 0..{phase_sets}", batch.0.phase_set)]
    PhaseSet {
        /// The batch.
        batch: BatchLabel,
        /// Phase sets of the study.
        phase_sets: u32,
    },
    /// Its rows are empty or reach past the study's `samples`.
    #[error("batch {batch}: rows must be a non-empty range within 0..{samples}")]
    Rows {
        /// The batch.
        batch: BatchLabel,
        /// Base rows of the study.
        samples: u32,
    },
}

/// Where in a batch a run sits, for messages: `phase set 0, row 3, run AB[speed]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunPlace {
    /// Phase set.
    pub phase_set: u32,
    /// Base row.
    pub row: u32,
    /// The run's matrix: `A`, `B`, `AB[group]` or `BA[group]`.
    pub run: String,
}

impl fmt::Display for RunPlace {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "phase set {}, row {}, run {}",
            self.phase_set, self.row, self.run
        )
    }
}

/// A run of a batch failed, or the batch does not belong to the study.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EvaluationError {
    /// The batch lies outside the study.
    #[error(transparent)]
    Batch(#[from] BatchRangeError),
    /// The model failed on one run.
    #[error("{place}: {source}")]
    Model {
        /// Which run.
        place: RunPlace,
        /// Why.
        source: ModelError,
    },
    /// The model returned a value that is not a finite number.
    #[error("{place}: output `{output}` is {value}, not a finite number")]
    NonFiniteOutput {
        /// Which run.
        place: RunPlace,
        /// The output's name.
        output: String,
        /// Its value.
        value: f64,
    },
}

impl EvaluationError {
    /// Path in the study document of the field a person would change, when there is one.
    pub fn field(&self) -> Option<String> {
        match self {
            EvaluationError::Model { source, .. } => source.field(),
            EvaluationError::Batch(_) | EvaluationError::NonFiniteOutput { .. } => None,
        }
    }
}

/// Batch outputs that do not belong to the study (wrong range, wrong length, overlap).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AggregationError {
    /// A batch lies outside the study.
    #[error(transparent)]
    Batch(#[from] BatchRangeError),
    /// A batch holds the wrong number of values.
    #[error(
        "batch {batch}: {values} values, expected {expected} ({rows} rows x {runs} runs x \
         {outputs} outputs)"
    )]
    WrongLength {
        /// The batch.
        batch: BatchLabel,
        /// Values given.
        values: usize,
        /// Values expected.
        expected: usize,
        /// Its rows.
        rows: usize,
        /// Runs per row.
        runs: u32,
        /// Outputs per run.
        outputs: usize,
    },
    /// A value is not a finite number.
    #[error("batch {batch}: value {index} is not a finite number")]
    NonFiniteValue {
        /// The batch.
        batch: BatchLabel,
        /// Index of the value in the batch.
        index: usize,
    },
    /// A speed sweep's outputs were asked for as sensitivity indices (or a SALib export).
    #[error(
        "a speed_sweep study has no Sobol' indices nor SALib design: its results are the grid, \
         maxima and critical ratios (Study::aggregate_document)"
    )]
    NotSensitivity,
    /// Two batches give the same rows.
    #[error("batch {batch} overlaps rows already given for phase set {}", batch.0.phase_set)]
    Overlap {
        /// The later batch.
        batch: BatchLabel,
    },
}
