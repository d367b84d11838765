//! Batches of any study kind checked against the study and put in row order: a sensitivity
//! study's rows are base rows of a phase set, a speed sweep's are its grid points (one phase
//! set).

use super::{AggregationError, BatchLabel, BatchRangeError};
use crate::batch::{BatchOutput, BatchSpec};
use std::collections::BTreeMap;

/// What batches of a study must fit.
#[derive(Debug, Clone, Copy)]
pub struct Shape {
    /// Phase sets (1 for a sweep).
    pub phase_sets: u32,
    /// Rows per phase set (a sweep's grid points).
    pub rows: u32,
    /// Runs per row.
    pub runs_per_row: u32,
    /// Outputs per run.
    pub outputs: usize,
}

/// Checks that a batch lies within the study.
pub fn check_spec(b: &BatchSpec, shape: Shape) -> Result<(), BatchRangeError> {
    let (r, n) = (shape.phase_sets, shape.rows);
    if b.phase_set >= r {
        return Err(BatchRangeError::PhaseSet {
            batch: BatchLabel(*b),
            phase_sets: r,
        });
    }
    if b.row_start >= b.row_end || b.row_end > n {
        return Err(BatchRangeError::Rows {
            batch: BatchLabel(*b),
            samples: n,
        });
    }
    Ok(())
}

/// Every batch of a study, in order (phase set, then rows).
pub fn plan(shape: Shape, rows_per_batch: u32) -> Vec<BatchSpec> {
    let n = shape.rows;
    let step = rows_per_batch.max(1);
    (0..shape.phase_sets)
        .flat_map(|phase_set| {
            (0..n)
                .step_by(step as usize)
                .map(move |row_start| BatchSpec {
                    phase_set,
                    row_start,
                    row_end: (row_start + step).min(n),
                })
        })
        .collect()
}

/// The rows of one phase set that done batches cover.
#[derive(Debug, Clone, PartialEq)]
pub struct DoneRows {
    /// Base rows covered (the phase set is complete when they are all of its rows).
    pub rows: u32,
    /// Their values, rows in order (runs, then outputs, within a row).
    pub values: Vec<f64>,
}

/// The rows done of every phase set that has any, rows in order; checks every batch output
/// (range, length, finite values, overlaps). A phase set's rows need not be contiguous: the
/// estimators take any set of base rows (docs/statistics.md §4).
pub fn done_rows(
    outputs: &[BatchOutput],
    shape: Shape,
) -> Result<BTreeMap<u32, DoneRows>, AggregationError> {
    let per_row = shape.runs_per_row as usize * shape.outputs;
    let mut sorted: Vec<&BatchOutput> = outputs.iter().collect();
    for b in &sorted {
        check_spec(&b.batch, shape)?;
        let rows = (b.batch.row_end - b.batch.row_start) as usize;
        if b.values.len() != rows * per_row {
            return Err(AggregationError::WrongLength {
                batch: BatchLabel(b.batch),
                values: b.values.len(),
                expected: rows * per_row,
                rows,
                runs: shape.runs_per_row,
                outputs: shape.outputs,
            });
        }
        if let Some(index) = b.values.iter().position(|v| !v.is_finite()) {
            return Err(AggregationError::NonFiniteValue {
                batch: BatchLabel(b.batch),
                index,
            });
        }
    }
    sorted.sort_by_key(|b| (b.batch.phase_set, b.batch.row_start));
    let mut done: BTreeMap<u32, DoneRows> = BTreeMap::new();
    let mut last: Option<(u32, u32)> = None;
    for b in sorted {
        let r = b.batch.phase_set;
        if matches!(last, Some((p, end)) if p == r && b.batch.row_start < end) {
            return Err(AggregationError::Overlap {
                batch: BatchLabel(b.batch),
            });
        }
        last = Some((r, b.batch.row_end));
        let set = done.entry(r).or_insert(DoneRows {
            rows: 0,
            values: Vec::new(),
        });
        set.rows += b.batch.row_end - b.batch.row_start;
        set.values.extend_from_slice(&b.values);
    }
    Ok(done)
}

/// The values of every complete phase set, rows in order; checks every batch output as
/// [`done_rows`] does.
pub fn complete_phase_sets(
    outputs: &[BatchOutput],
    shape: Shape,
) -> Result<BTreeMap<u32, Vec<f64>>, AggregationError> {
    Ok(done_rows(outputs, shape)?
        .into_iter()
        .filter(|(_, set)| set.rows == shape.rows)
        .map(|(r, set)| (r, set.values))
        .collect())
}
