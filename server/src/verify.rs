//! Verified workers: every run is reproducible bit for bit, so the server recomputes a few rows
//! of a handed-in batch with the shared core and compares (docs/service.md §4).
//!
//! Each row of a batch is checked with probability `--verify-fraction`, and each of a worker's
//! first `--verify-first-batches` batches gets at least one row checked, so a worker that
//! invents values is caught on its first batch. A mismatch refuses the batch and quarantines the
//! worker: its leases are refused, its leased batches requeued, and its accepted batches of
//! unfinished studies requeued too, so no invented value reaches an index.

use crate::limits::log_text;
use crate::problem::ApiError;
use crate::queue::{self, BatchState, QueueError};
use crate::state::AppState;
use crate::time::now_ms;
use axum::http::StatusCode;
use rand::Rng;
use rusqlite::{params, Connection, OptionalExtension};
use std::ops::ControlFlow;
use std::sync::Arc;
use std::time::Instant;
use vbi_shared::api::{LeaseSecret, ResultSubmission, StudyState};
use vbi_shared::batch::{BatchOutput, BatchSpec};
use vbi_shared::study::Study;

/// How often handed-in results are recomputed.
#[derive(Debug, Clone, Copy, clap::Args)]
#[command(next_help_heading = "Verification of workers")]
pub struct Verification {
    /// Fraction of the rows of each handed-in batch recomputed and compared bit for bit
    /// (0 to 1).
    #[arg(long, env = "VBI_VERIFY_FRACTION", default_value_t = 0.01, value_parser = fraction)]
    pub verify_fraction: f64,

    /// Each worker's first this many accepted batches get at least one row recomputed.
    #[arg(long, env = "VBI_VERIFY_FIRST_BATCHES", default_value_t = 3)]
    pub verify_first_batches: u32,

    /// Most rows recomputed per batch.
    #[arg(long, env = "VBI_VERIFY_MAX_ROWS", default_value_t = 4,
          value_parser = clap::value_parser!(u32).range(1..))]
    pub verify_max_rows: u32,

    /// Most spot checks computed at once (each on a blocking thread).
    #[arg(long, env = "VBI_VERIFY_CONCURRENCY", default_value_t = 1,
          value_parser = clap::value_parser!(u32).range(1..))]
    pub verify_concurrency: u32,
}

fn fraction(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(f) if (0.0..=1.0).contains(&f) => Ok(f),
        _ => Err(format!("must be a number in [0, 1], got {text:?}")),
    }
}

/// What the server knows of a leased batch when its result arrives.
#[derive(Debug, Clone)]
pub struct Holder {
    /// The study's id (text, as stored).
    pub study_id: String,
    /// The study's definition (JSON text).
    pub definition: String,
    /// The batch's rows.
    pub spec: BatchSpec,
    /// The worker holding the lease.
    pub worker: String,
    /// Batches the worker had handed in and had accepted.
    pub batches_done: u64,
    /// Why the worker is quarantined, if it is.
    pub quarantined: Option<String>,
}

/// The holder of the live lease `attempt` of a batch; `None` when there is none (the result
/// will be refused by the fence anyway).
pub fn holder(
    conn: &Connection,
    batch_id: i64,
    attempt: u32,
    now: i64,
) -> Result<Option<Holder>, QueueError> {
    Ok(conn
        .prepare_cached(
            "SELECT b.study_id, s.definition, b.phase_set, b.row_start, b.row_end, b.worker,
                    COALESCE(w.batches_done, 0), w.quarantine_reason
             FROM batches b JOIN studies s ON s.id = b.study_id
             LEFT JOIN workers w ON w.id = b.worker
             WHERE b.id = ?1 AND b.state = ?4 AND b.attempt = ?2
               AND b.lease_expires_at >= ?3 AND b.worker IS NOT NULL",
        )?
        .query_row(params![batch_id, attempt, now, BatchState::Leased], |r| {
            Ok(Holder {
                study_id: r.get(0)?,
                definition: r.get(1)?,
                spec: BatchSpec {
                    phase_set: r.get(2)?,
                    row_start: r.get(3)?,
                    row_end: r.get(4)?,
                },
                worker: r.get(5)?,
                batches_done: r.get::<_, i64>(6)?.max(0) as u64,
                quarantined: r.get(7)?,
            })
        })
        .optional()?)
}

/// Why `worker` is quarantined, if it is.
pub fn quarantine_reason(conn: &Connection, worker: &str) -> Result<Option<String>, QueueError> {
    Ok(conn
        .prepare_cached("SELECT quarantine_reason FROM workers WHERE id = ?1")?
        .query_row([worker], |r| r.get(0))
        .optional()?
        .flatten())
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

/// Spot-checks a handed-in result before it is committed: `Ok` to commit it (checked and
/// equal, not chosen for a check, or to be refused by the fence or the shape checks anyway), a
/// 422 after quarantining its worker when the recomputation differs, a 403 when the worker is
/// already quarantined.
pub async fn before_commit(
    state: &AppState,
    batch_id: i64,
    secret: &LeaseSecret,
    submission: &Arc<ResultSubmission>,
) -> Result<(), ApiError> {
    let attempt = submission.attempt;
    let now = now_ms();
    let found = state
        .store
        .readers
        .read(move |c| holder(c, batch_id, attempt, now))
        .await?;
    let Some(holder) = found else {
        return Ok(());
    };
    if let Some(reason) = &holder.quarantined {
        return Err(quarantined(&holder.worker, reason));
    }
    let Ok(study_id) = uuid::Uuid::parse_str(&holder.study_id) else {
        return Ok(());
    };
    let Ok(study) = state.study(study_id, &holder.definition) else {
        return Ok(());
    };
    let output = &submission.output;
    let rows = holder.spec.row_end - holder.spec.row_start;
    let per_row = study.runs_per_row() as usize * study.output_names().len();
    let well_formed = output.batch == holder.spec
        && output.values.len() == rows as usize * per_row
        && output.values.iter().all(|v| v.is_finite());
    if !well_formed {
        return Ok(());
    }
    state
        .metrics
        .add(&state.metrics.result_rows, u64::from(rows));
    let v = state.verification;
    let early = holder.batches_done < u64::from(v.verify_first_batches);
    let chosen = rows_to_check(rows, &v, early, &mut rand::rng());
    if chosen.is_empty() {
        return Ok(());
    }
    // Keep the lease alive while the check runs (fenced, like any heartbeat).
    let (leasing, runs, secret) = (
        state.leasing,
        u64::from(rows) * u64::from(study.runs_per_row()),
        secret.clone(),
    );
    state
        .store
        .writer
        .write(move |c| {
            queue::heartbeat(
                c,
                batch_id,
                attempt,
                secret.as_str(),
                runs,
                now_ms(),
                leasing,
            )
        })
        .await?;
    let permit = state
        .gates
        .spot_checks
        .clone()
        .acquire_owned()
        .await
        .map_err(ApiError::internal)?;
    let (sub, n) = (submission.clone(), chosen.len() as u64);
    let started = Instant::now();
    let verdict = tokio::task::spawn_blocking(move || {
        let _permit = permit;
        check(&study, &sub.output, &chosen)
    })
    .await
    .map_err(ApiError::internal)?;
    let m = &state.metrics;
    m.inc(&m.spot_checks);
    m.add(&m.spot_check_rows, n);
    m.add(&m.spot_check_micros, started.elapsed().as_micros() as u64);
    let Err(mismatch) = verdict else {
        return Ok(());
    };
    m.inc(&m.spot_check_mismatches);
    let reason = format!("batch {batch_id} attempt {attempt}: {mismatch}");
    let (worker, why) = (holder.worker.clone(), reason.clone());
    let requeued = state
        .store
        .writer
        .write(move |c| quarantine(c, &worker, &why, now_ms()))
        .await?;
    state.events.work_available();
    tracing::error!(worker = %log_text(&holder.worker), batch = batch_id, requeued,
                    reason = %reason, "worker quarantined: its values differ from the recomputation");
    Err(ApiError::new(
        StatusCode::UNPROCESSABLE_ENTITY,
        "result-mismatch",
        "Result differs from the recomputation",
        format!(
            "{reason}; worker {:?} is quarantined",
            log_text(&holder.worker)
        ),
    ))
}

/// The answer to a quarantined worker (403).
pub fn quarantined(worker: &str, reason: &str) -> ApiError {
    ApiError::forbidden(format!(
        "worker {:?} is quarantined: {reason}",
        log_text(worker)
    ))
}

/// Recomputes `rows` of `output` and compares them bit for bit; `Err` says where they differ.
/// CPU work: call it on a blocking thread.
pub fn check(study: &Study, output: &BatchOutput, rows: &[u32]) -> Result<(), String> {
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
            .map_err(|e| format!("row {row} does not compute here: {e}"))?
            .ok_or_else(|| format!("row {row} was not computed"))?;
        let start = offset as usize * per_row;
        let given = output
            .values
            .get(start..start + per_row)
            .ok_or_else(|| format!("row {row} is missing"))?;
        if let Some(i) = (0..per_row).find(|&i| fresh.values[i].to_bits() != given[i].to_bits()) {
            return Err(format!(
                "phase set {}, row {row}, value {i}: handed in {:e}, recomputed {:e}",
                spec.phase_set, given[i], fresh.values[i]
            ));
        }
    }
    Ok(())
}

/// Quarantines `worker` for `reason`: its leased batches go back to the queue, and so do the
/// batches it had handed in for studies still pending or running. Returns how many batches
/// were requeued.
pub fn quarantine(
    conn: &Connection,
    worker: &str,
    reason: &str,
    now: i64,
) -> Result<usize, QueueError> {
    conn.prepare_cached(
        "INSERT INTO workers (id, first_seen, last_seen, quarantined_at, quarantine_reason)
         VALUES (?1, ?2, ?2, ?2, ?3)
         ON CONFLICT (id) DO UPDATE SET quarantined_at = excluded.quarantined_at,
                                        quarantine_reason = excluded.quarantine_reason",
    )?
    .execute(params![worker, now, reason])?;
    let requeued = conn
        .prepare_cached(
            "UPDATE batches SET state = ?2, worker = NULL, lease_expires_at = NULL,
                                runs_done = 0, output = NULL, finished_at = NULL
             WHERE worker = ?1 AND state IN (?3, ?4)
               AND study_id IN (SELECT id FROM studies WHERE state IN (?5, ?6))",
        )?
        .execute(params![
            worker,
            BatchState::Queued,
            BatchState::Leased,
            BatchState::Done,
            StudyState::Pending.as_str(),
            StudyState::Running.as_str()
        ])?;
    Ok(requeued)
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
        let e = check(&study, &forged, &[2]).unwrap_err();
        assert!(e.contains("row 4, value 1"), "{e}");
    }
}
