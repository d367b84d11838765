//! Spot checks: every run is reproducible bit for bit, so the server recomputes a few rows of
//! a handed-in batch with the shared core and compares (docs/service.md §4).
//!
//! Each row of a batch is checked with probability `--verify-fraction`, and each of a worker's
//! first `--verify-first-batches` batches gets at least one row checked, so a worker that
//! invents values is caught on its first batch. What a mismatch does (the batch refused, the
//! worker quarantined) is the lease service's.
//!
//! The recomputation costs the server at most `--verify-cpu-share` of one core, whatever the
//! number of workers ([`CpuBudget`], a token bucket of recompute seconds): a check the budget
//! cannot pay for is not run here, and its batch is sent to the quorum instead (another worker
//! computes it again, docs/service.md §4.1). A worker's first batches are always checked here,
//! and charged to the budget.

use crate::settings::Verification;
use rand::Rng;
use std::ops::ControlFlow;
use std::sync::Mutex;
use std::time::{Duration, Instant};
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

/// The seconds of recompute the budget may bank when idle, per unit of share: a share of
/// 0.25 banks at most 2.5 s, so a burst of checks after a quiet spell is paid for, and over
/// any window of T seconds the checks cost at most `share × (T + 10 s)` plus the checks in
/// flight.
const BURST_SECONDS: f64 = 10.0;

/// A token bucket of recompute time, on an explicit clock (s) so it is tested without one:
/// it fills at `share` seconds a second up to `share × BURST_SECONDS`; a check is admitted
/// while the bucket holds more than nothing, paying the cost the last checks measured per row
/// in advance and the rest (or the refund) when it ends. Before any check has been measured,
/// one runs at a time.
#[derive(Debug, Clone)]
pub struct Bucket {
    share: f64,
    balance: f64,
    at: f64,
    per_row: Option<f64>,
    in_flight: u32,
}

impl Bucket {
    /// A full bucket for `share` of one core at time 0.
    pub fn new(share: f64) -> Bucket {
        Bucket {
            share,
            balance: share * BURST_SECONDS,
            at: 0.0,
            per_row: None,
            in_flight: 0,
        }
    }

    /// Whether a check of `rows` rows may run at `now` (s): always when `always` (a worker's
    /// first batches), else when the bucket holds more than nothing. An admitted check pays
    /// its estimate at once; it returns the estimate, to be given to [`Bucket::settle`].
    pub fn admit(&mut self, now: f64, rows: u32, always: bool) -> Option<f64> {
        self.balance =
            (self.balance + self.share * (now - self.at).max(0.0)).min(self.share * BURST_SECONDS);
        self.at = self.at.max(now);
        let estimate = self.per_row.map(|c| c * f64::from(rows));
        let open = match estimate {
            Some(_) => self.balance > 0.0,
            None => self.balance > 0.0 && self.in_flight == 0,
        };
        if !(always || open) {
            return None;
        }
        let estimate = estimate.unwrap_or(0.0);
        self.balance -= estimate;
        self.in_flight += 1;
        Some(estimate)
    }

    /// A check admitted with `estimate` took `seconds` for `rows` rows: the difference is
    /// paid (or refunded), and the cost per row is learnt.
    pub fn settle(&mut self, estimate: f64, seconds: f64, rows: u32) {
        self.balance += estimate - seconds;
        self.in_flight = self.in_flight.saturating_sub(1);
        if rows > 0 {
            self.per_row = Some(seconds / f64::from(rows));
        }
    }
}

/// The spot checks' budget on the server's clock: a [`Bucket`] of `--verify-cpu-share`.
#[derive(Debug)]
pub struct CpuBudget {
    origin: Instant,
    bucket: Mutex<Bucket>,
}

impl CpuBudget {
    /// A full budget of `share` of one core.
    pub fn new(share: f64) -> CpuBudget {
        CpuBudget {
            origin: Instant::now(),
            bucket: Mutex::new(Bucket::new(share)),
        }
    }

    /// See [`Bucket::admit`], now.
    pub fn admit(&self, rows: u32, always: bool) -> Option<f64> {
        let now = self.origin.elapsed().as_secs_f64();
        self.bucket
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .admit(now, rows, always)
    }

    /// See [`Bucket::settle`].
    pub fn settle(&self, estimate: f64, took: Duration, rows: u32) {
        self.bucket
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .settle(estimate, took.as_secs_f64(), rows);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// A flood of `rate` hand-ins a second for `seconds`, each with `rows` rows chosen that
    /// cost `cost` s a row to recompute, `burst` of them arriving at once before any ends, on
    /// a bucket of `share`: the recompute time spent in every window of `window` s at most,
    /// and the hand-ins checked and deferred.
    fn flood(share: f64, rate: u32, seconds: u32, cost: f64, burst: u32) -> (f64, f64, u64, u64) {
        let mut b = Bucket::new(share);
        let (mut spent, mut checked, mut deferred) = (Vec::new(), 0u64, 0u64);
        let step = f64::from(burst) / f64::from(rate);
        let mut t = 0.0;
        while t < f64::from(seconds) {
            let admitted: Vec<f64> = (0..burst)
                .filter_map(|_| match b.admit(t, 1, false) {
                    Some(e) => Some(e),
                    None => {
                        deferred += 1;
                        None
                    }
                })
                .collect();
            for e in admitted {
                // The cost varies ±50 % around its mean, deterministically.
                let took = cost * (0.5 + (checked as f64 * 0.618_034).fract());
                b.settle(e, took, 1);
                spent.push((t, took));
                checked += 1;
            }
            t += step;
        }
        let total: f64 = spent.iter().map(|(_, c)| c).sum();
        // The most spent in any window of 10 s.
        let mut most: f64 = 0.0;
        for (i, &(start, _)) in spent.iter().enumerate() {
            let w: f64 = spent[i..]
                .iter()
                .take_while(|(t, _)| *t < start + 10.0)
                .map(|(_, c)| c)
                .sum();
            most = most.max(w);
        }
        (total, most, checked, deferred)
    }

    #[test]
    fn a_flood_of_hand_ins_costs_at_most_the_share_and_the_rest_is_deferred() {
        // 10 000 workers on 1 s batches: 10 000 checks a second of 2 ms each would take 20
        // cores; a quarter of one is 0.25 s a second, plus the bank of 2.5 s, plus at most one
        // check's overshoot (3 ms at +50 %) per burst in flight.
        for burst in [1, 50] {
            let (total, most, checked, deferred) = flood(0.25, 10_000, 60, 0.002, burst);
            let overshoot = f64::from(burst) * 0.003;
            assert!(
                total <= 0.25 * (60.0 + BURST_SECONDS) + overshoot,
                "burst {burst}: {total:.3} s over 60 s"
            );
            assert!(
                most <= 0.25 * (10.0 + BURST_SECONDS) + overshoot,
                "burst {burst}: {most:.3} s in a 10 s window"
            );
            // The budget is spent, not wasted: at least 90 % of it went on checks.
            assert!(total >= 0.9 * 0.25 * 60.0, "burst {burst}: {total:.3} s");
            // Every hand-in is either checked or deferred (to the quorum).
            assert_eq!(checked + deferred, 600_000);
            assert!(deferred > 590_000, "{deferred} deferred");
        }
        // Under the share, nothing is deferred: 10 checks a second of 2 ms is 2 % of a core.
        let (_, _, checked, deferred) = flood(0.25, 10, 60, 0.002, 1);
        assert_eq!((checked, deferred), (600, 0));
    }

    #[test]
    fn a_workers_first_batches_are_checked_whatever_the_budget() {
        let mut b = Bucket::new(0.0);
        assert_eq!(b.admit(0.0, 1, false), None, "no budget, no check");
        let e = b
            .admit(0.0, 3, true)
            .expect("a first batch is always checked");
        b.settle(e, 0.003, 3);
        // Learnt: 1 ms a row, paid in advance next time.
        assert_eq!(b.admit(1.0, 2, true), Some(0.002));
        assert_eq!(b.admit(1.0, 2, false), None);
    }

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
