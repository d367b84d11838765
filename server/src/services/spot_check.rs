//! Spot checks: every run is reproducible bit for bit, so the server recomputes a few rows of
//! a handed-in batch with the shared core and compares (docs/service.md §4).
//!
//! Each row of a batch is checked with probability `--verify-fraction`, and each of a worker's
//! first `--verify-first-batches` batches gets at least one row checked, so a worker that
//! invents values is caught on its first batch. What a mismatch does (the batch refused, the
//! worker quarantined) is the lease service's.
//!
//! The recomputation costs the server at most `--verify-cpu-share` of one core, whatever the
//! number of workers ([`CpuBudget`](super::cpu_budget::CpuBudget), a token bucket of recompute
//! seconds): a check the budget
//! cannot pay for is not run here, and its batch is sent to the quorum instead (another worker
//! computes it again, docs/service.md §4.1). A worker's first batches come first: they are
//! checked here while the budget is less than one bank in debt, and go to the quorum past it.

use crate::settings::Verification;
use rand::Rng;
use std::ops::ControlFlow;
use vbi_shared::batch::{BatchOutput, BatchSpec};
use vbi_shared::study::{EvaluationError, Study};

/// Where a handed-in result differs from the recomputation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Mismatch {
    /// The row does not compute here.
    #[error("row {row} does not compute here: {error}")]
    Uncomputable {
        /// The base row.
        row: u32,
        /// Why.
        error: EvaluationError,
    },
    /// The evaluation stopped before the row.
    #[error("row {row} was not computed")]
    NotComputed {
        /// The base row.
        row: u32,
    },
    /// The result lacks the row's values.
    #[error("row {row} is missing")]
    Missing {
        /// The base row.
        row: u32,
    },
    /// A value differs (bit for bit).
    #[error("phase set {phase_set}, row {row}, value {index}: handed in {given:e}, recomputed {fresh:e}")]
    Differs {
        /// The phase set.
        phase_set: u32,
        /// The base row.
        row: u32,
        /// The value's index within the row.
        index: usize,
        /// The value handed in.
        given: f64,
        /// The value recomputed.
        fresh: f64,
    },
}

/// The rows (offsets into the batch) to recompute: each with probability `fraction`, at least
/// one when `early`, at most `max_rows`, in increasing order.
pub fn rows_to_check(rows: u32, v: &Verification, early: bool, rng: &mut impl Rng) -> Vec<u32> {
    let mut chosen: Vec<u32> = (0..rows)
        .filter(|_| rng.random::<f64>() < v.verify_fraction)
        .collect();
    if chosen.is_empty() && early && rows > 0 {
        chosen.push(rng.random_range(0..rows));
    }
    while chosen.len() > v.verify_max_rows as usize {
        chosen.remove(rng.random_range(0..chosen.len()));
    }
    chosen
}

/// Recomputes `rows` of `output` and compares them bit for bit; `Err` says where they differ.
/// CPU work: call it on a blocking thread.
pub fn check(study: &Study, output: &BatchOutput, rows: &[u32]) -> Result<(), Mismatch> {
    let per_row = u64::from(study.runs_per_row()) as usize * study.output_names().len();
    for &offset in rows {
        let row = output.batch.row_start + offset;
        let spec = BatchSpec {
            phase_set: output.batch.phase_set,
            row_start: row,
            row_end: row + 1,
        };
        let fresh = study
            .evaluate(&spec, &mut |_| ControlFlow::Continue(()))
            .map_err(|error| Mismatch::Uncomputable { row, error })?
            .ok_or(Mismatch::NotComputed { row })?;
        let start = offset as usize * per_row;
        let given = output
            .values
            .get(start..start + per_row)
            .ok_or(Mismatch::Missing { row })?;
        if let Some(i) = (0..per_row).find(|&i| fresh.values[i].to_bits() != given[i].to_bits()) {
            return Err(Mismatch::Differs {
                phase_set: spec.phase_set,
                row,
                index: i,
                given: given[i],
                fresh: fresh.values[i],
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn v(fraction: f64, max: u32) -> Verification {
        Verification {
            verify_fraction: fraction,
            verify_first_batches: 3,
            verify_max_rows: max,
            verify_concurrency: 1,
            quorum_fraction: 0.0,
            verify_cpu_share: 0.25,
        }
    }

    #[test]
    fn early_batches_get_a_row_and_the_fraction_is_kept_on_average() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for rows in [1, 5, 100] {
            let r = rows_to_check(rows, &v(0.0, 4), true, &mut rng);
            assert_eq!(r.len(), 1);
            assert!(r[0] < rows);
            assert!(rows_to_check(rows, &v(0.0, 4), false, &mut rng).is_empty());
        }
        let all = rows_to_check(10, &v(1.0, 100), false, &mut rng);
        assert_eq!(all, (0..10).collect::<Vec<_>>());
        assert_eq!(rows_to_check(10, &v(1.0, 3), false, &mut rng).len(), 3);
        // 10 000 rows at 5 %: binomial, mean 500, standard deviation 21.8.
        let n = rows_to_check(10_000, &v(0.05, 10_000), false, &mut rng).len();
        assert!((500 - 110..=500 + 110).contains(&n), "{n}");
    }

    #[test]
    fn an_invented_value_is_found_and_a_true_batch_passes() {
        let study = Study::from_value(&serde_json::json!({
            "name": "v", "model": {"kind": "ishigami"}, "samples": 8, "phase_sets": 1,
            "sampler": "sobol", "seed": 1,
        }))
        .unwrap();
        let spec = BatchSpec {
            phase_set: 0,
            row_start: 2,
            row_end: 6,
        };
        let honest = study
            .evaluate(&spec, &mut |_| ControlFlow::Continue(()))
            .unwrap()
            .unwrap();
        assert_eq!(check(&study, &honest, &[0, 1, 2, 3]), Ok(()));
        let mut forged = honest.clone();
        let per_row = forged.values.len() / 4;
        // The smallest possible lie: one unit in the last place of one value of row 4.
        let i = 2 * per_row + 1;
        forged.values[i] = f64::from_bits(forged.values[i].to_bits() + 1);
        assert_eq!(
            check(&study, &forged, &[0, 1, 3]),
            Ok(()),
            "row 4 not checked"
        );
        let e = check(&study, &forged, &[2]).unwrap_err().to_string();
        assert!(e.contains("row 4, value 1"), "{e}");
    }
}
