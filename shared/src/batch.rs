//! Batches: the unit of distributed work. A batch is described by its phase set and row range
//! alone; a worker regenerates its inputs from the study definition (docs/statistics.md §2).

use serde::{Deserialize, Serialize};

/// A contiguous range `[row_start, row_end)` of base rows of one phase set; all the runs of a
/// row (A, B, every AB_g and BA_g) belong to the same batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct BatchSpec {
    /// Phase set index, `0..phase_sets`.
    pub phase_set: u32,
    /// First base row (inclusive).
    pub row_start: u32,
    /// Last base row (exclusive).
    pub row_end: u32,
}

/// The outputs of every run of one batch; finite numbers only, so JSON carries them exactly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct BatchOutput {
    /// The batch these outputs belong to.
    pub batch: BatchSpec,
    /// Outputs, row-major: per base row, per run of the row, per analysed output.
    pub values: Vec<f64>,
}
