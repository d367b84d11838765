//! Batches and their leases: every fenced request after a claim (`claims.rs`): heartbeat,
//! result, failure, release; plus the reaper's requeue of expired leases. A lease is fenced by
//! its `attempt`: claiming bumps it, and a request is accepted only with the current attempt of
//! a leased batch and its secret.

use super::codec::{checksum, encode_values, parse_study_state, read_spec, BatchState};
use super::error::QueueError;
use super::secrets::check_secret;
use super::studies::{fail_study, settle_cancelling, study_state};
use super::workers::touch_worker;
use crate::settings::Leasing;
use rusqlite::types::Type;
use rusqlite::{params, Connection, OptionalExtension};
use vbi_shared::api::StudyState;
use vbi_shared::batch::{BatchOutput, BatchSpec};

/// The answer to a heartbeat.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Beat {
    /// The study was cancelled or failed: the worker should give the batch up.
    pub cancel_requested: bool,
}

/// What committing a result did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Committed {
    /// The identical result had been committed before.
    pub duplicate: bool,
    /// This result completed its study: it is ready to be aggregated.
    pub study_complete: bool,
}

/// The lease of a batch as a fenced request sees it.
struct LeaseRow {
    study_id: String,
    seq: i64,
    spec: BatchSpec,
    state: BatchState,
    attempt: u32,
    failures: u32,
    worker: Option<String>,
    expires_at: Option<i64>,
    output: Option<Vec<u8>>,
    secret: Option<String>,
    leased_at: Option<i64>,
    /// Its study's state, runs per row and values per row, read in the same statement (one
    /// seek instead of three on the hand-in path, docs/service.md §6).
    study_state: StudyState,
    runs_per_row: i64,
    values_per_row: i64,
}

fn lease_row(conn: &Connection, batch_id: i64) -> Result<LeaseRow, QueueError> {
    conn.prepare_cached(
        "SELECT b.study_id, b.seq, b.phase_set, b.row_start, b.row_end, b.state, b.attempt,
                b.failures, b.worker, b.lease_expires_at, b.output, b.lease_secret, b.leased_at,
                s.state, s.runs_per_row, s.values_per_row
         FROM batches b JOIN studies s ON s.id = b.study_id WHERE b.id = ?1",
    )?
    .query_row([batch_id], |r| {
        Ok(LeaseRow {
            study_id: r.get(0)?,
            seq: r.get(1)?,
            spec: read_spec(r, 2)?,
            state: r.get(5)?,
            attempt: r.get(6)?,
            failures: r.get(7)?,
            worker: r.get(8)?,
            expires_at: r.get(9)?,
            output: r.get(10)?,
            secret: r.get(11)?,
            leased_at: r.get(12)?,
            study_state: parse_study_state(&r.get::<_, String>(13)?).map_err(|e| {
                rusqlite::Error::FromSqlConversionFailure(13, Type::Text, Box::new(e))
            })?,
            runs_per_row: r.get(14)?,
            values_per_row: r.get(15)?,
        })
    })
    .optional()?
    .ok_or(QueueError::NoBatch(batch_id))
}

/// Checks, before a worker request's body is read, that `secret` is the secret of the batch's
/// current (or last committed) lease: 404 for no such batch, [`QueueError::NotHolder`] for
/// another secret. The fenced operations check it again inside their transaction. Returns the
/// number of values the batch's result holds (rows x values per row), which bounds the body a
/// hand-in may send.
pub fn check_holder(conn: &Connection, batch_id: i64, secret: &str) -> Result<u64, QueueError> {
    let stored: Option<(Option<String>, i64)> = conn
        .prepare_cached(
            "SELECT b.lease_secret, (b.row_end - b.row_start) * s.values_per_row
             FROM batches b JOIN studies s ON s.id = b.study_id WHERE b.id = ?1",
        )?
        .query_row([batch_id], |r| Ok((r.get(0)?, r.get(1)?)))
        .optional()?;
    let (stored, values) = stored.ok_or(QueueError::NoBatch(batch_id))?;
    check_secret(stored.as_deref(), batch_id, secret)?;
    Ok(values.max(0) as u64)
}

/// Checks that `attempt` and `secret` hold the live lease of the batch.
fn check_fence(
    row: &LeaseRow,
    batch_id: i64,
    attempt: u32,
    secret: &str,
    now: i64,
) -> Result<(), QueueError> {
    if row.state != BatchState::Leased {
        return Err(QueueError::NotLeased {
            batch: batch_id,
            state: row.state,
        });
    }
    if attempt != row.attempt {
        return Err(QueueError::StaleAttempt {
            batch: batch_id,
            attempt,
            current: row.attempt,
        });
    }
    check_secret(row.secret.as_deref(), batch_id, secret)?;
    if row.expires_at.is_some_and(|t| t < now) {
        return Err(QueueError::Expired {
            batch: batch_id,
            attempt,
        });
    }
    Ok(())
}

/// Extends the lease of the current attempt, and says whether the study wants it stopped.
pub fn heartbeat(
    conn: &Connection,
    batch_id: i64,
    attempt: u32,
    secret: &str,
    runs_done: u64,
    now: i64,
    leasing: Leasing,
) -> Result<Beat, QueueError> {
    let row = lease_row(conn, batch_id)?;
    check_fence(&row, batch_id, attempt, secret, now)?;
    let runs = i64::from(row.spec.row_end - row.spec.row_start) * row.runs_per_row;
    if runs_done > runs as u64 {
        return Err(QueueError::RunsDone {
            batch: batch_id,
            runs_done,
            runs,
        });
    }
    // The lease is renewed up to its lifetime, no further; and a batch's progress never goes
    // back (a lower count than reported before keeps the higher one).
    let expiry = leasing.expiry(row.leased_at.unwrap_or(now), now);
    conn.prepare_cached(
        "UPDATE batches SET lease_expires_at = ?2, runs_done = MAX(runs_done, ?3) WHERE id = ?1",
    )?
    .execute(params![batch_id, expiry, runs_done as i64])?;
    if let Some(worker) = &row.worker {
        touch_worker(conn, worker, now)?;
    }
    // The study's state as read with the lease: nothing above changes it.
    Ok(Beat {
        cancel_requested: !matches!(row.study_state, StudyState::Pending | StudyState::Running),
    })
}

/// Commits the result of the current attempt of a leased batch. A repeat of the committed
/// result is acknowledged; another result for that attempt is refused.
pub fn commit_result(
    conn: &Connection,
    batch_id: i64,
    attempt: u32,
    secret: &str,
    output: &BatchOutput,
    now: i64,
) -> Result<Committed, QueueError> {
    Ok(
        match record_result(conn, batch_id, attempt, secret, output, now)? {
            Recorded::Repeated => Committed {
                duplicate: true,
                study_complete: false,
            },
            Recorded::New(study) => Committed {
                duplicate: false,
                study_complete: settle_study(conn, &study, now)?,
            },
        },
    )
}

/// What recording a result did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Recorded {
    /// The identical result had been committed before.
    Repeated,
    /// The batch is done: its study (to settle once its hand-ins of one request are in).
    New(OpenStudy),
}

/// A study a result was just recorded for, with its state as read with the lease.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct OpenStudy {
    id: String,
    state: StudyState,
}

/// Records the result of the current attempt of a leased batch (fenced, checked), without
/// looking at its study's completion: [`settle_study`] does that, once per study of a request
/// that records many.
pub fn record_result(
    conn: &Connection,
    batch_id: i64,
    attempt: u32,
    secret: &str,
    output: &BatchOutput,
    now: i64,
) -> Result<Recorded, QueueError> {
    let row = lease_row(conn, batch_id)?;
    if output.batch != row.spec {
        return Err(QueueError::OtherRows {
            batch: batch_id,
            given: output.batch,
            spec: row.spec,
        });
    }
    let bytes = encode_values(&output.values);
    if row.state == BatchState::Done && attempt == row.attempt {
        check_secret(row.secret.as_deref(), batch_id, secret)?;
        return if row.output.as_deref() == Some(&bytes[..]) {
            Ok(Recorded::Repeated)
        } else {
            Err(QueueError::DifferentResult {
                batch: batch_id,
                attempt,
            })
        };
    }
    check_fence(&row, batch_id, attempt, secret, now)?;
    let (rows, runs_per_row) = check_shape(&row, batch_id, output)?;
    conn.prepare_cached(
        "UPDATE batches SET state = ?5, output = ?2, runs_done = ?3, finished_at = ?4,
                            lease_expires_at = NULL, output_checksum = ?6,
                            quorum_output = NULL, quorum_worker = NULL
         WHERE id = ?1",
    )?
    .execute(params![
        batch_id,
        bytes,
        rows * runs_per_row,
        now,
        BatchState::Done,
        checksum(&bytes)
    ])?;
    if let Some(worker) = &row.worker {
        conn.prepare_cached(
            "UPDATE workers SET batches_done = batches_done + 1, last_seen = ?2,
                                unreplicated = unreplicated + 1
             WHERE id = ?1",
        )?
        .execute(params![worker, now])?;
    }
    Ok(Recorded::New(OpenStudy {
        id: row.study_id,
        state: row.study_state,
    }))
}

/// After results were recorded for `study`: whether they completed it (it is ready to be
/// aggregated); a cancelling study whose last leases came in is settled.
pub fn settle_study(conn: &Connection, study: &OpenStudy, now: i64) -> Result<bool, QueueError> {
    Ok(match study.state {
        StudyState::Running | StudyState::Pending => {
            // One index seek per open state rather than `!= 'done'` (a scan of the study) or
            // `IN (...)` (a temporary b-tree built on every hand-in).
            let [q, l, f, c] = BatchState::OPEN;
            let open: bool = conn
                .prepare_cached(
                    "SELECT EXISTS (SELECT 1 FROM batches WHERE study_id = ?1 AND state = ?2)
                         OR EXISTS (SELECT 1 FROM batches WHERE study_id = ?1 AND state = ?3)
                         OR EXISTS (SELECT 1 FROM batches WHERE study_id = ?1 AND state = ?4)
                         OR EXISTS (SELECT 1 FROM batches WHERE study_id = ?1 AND state = ?5)",
                )?
                .query_row(params![study.id, q, l, f, c], |r| r.get(0))?;
            !open
        }
        StudyState::Cancelling => {
            settle_cancelling(conn, &study.id, now)?;
            false
        }
        _ => false,
    })
}

/// Checks a result's values against its batch: as many as the batch owes, all finite.
/// Returns the batch's rows and its study's runs per row.
fn check_shape(
    row: &LeaseRow,
    batch_id: i64,
    output: &BatchOutput,
) -> Result<(i64, i64), QueueError> {
    let (runs_per_row, values_per_row) = (row.runs_per_row, row.values_per_row);
    let rows = i64::from(row.spec.row_end - row.spec.row_start);
    let expected = rows * values_per_row;
    if output.values.len() as i64 != expected {
        return Err(QueueError::WrongLength {
            batch: batch_id,
            rows,
            given: output.values.len(),
            expected,
        });
    }
    if let Some(i) = output.values.iter().position(|v| !v.is_finite()) {
        return Err(QueueError::NotFinite {
            index: i,
            value: output.values[i],
        });
    }
    Ok((rows, runs_per_row))
}

/// Holds the result of the current attempt for the quorum (docs/service.md §4.1): the batch
/// goes back to the queue for any worker but this one, and is committed once a second
/// hand-in agrees with this one bit for bit. Fenced and checked like a commit.
pub fn hold_for_quorum(
    conn: &Connection,
    batch_id: i64,
    attempt: u32,
    secret: &str,
    output: &BatchOutput,
    now: i64,
) -> Result<(), QueueError> {
    let row = lease_row(conn, batch_id)?;
    if output.batch != row.spec {
        return Err(QueueError::OtherRows {
            batch: batch_id,
            given: output.batch,
            spec: row.spec,
        });
    }
    check_fence(&row, batch_id, attempt, secret, now)?;
    check_shape(&row, batch_id, output)?;
    conn.prepare_cached(
        "UPDATE batches SET state = ?2, worker = NULL, lease_expires_at = NULL,
                            lease_secret = NULL, runs_done = 0,
                            quorum_output = ?3, quorum_worker = ?4
         WHERE id = ?1",
    )?
    .execute(params![
        batch_id,
        BatchState::Queued,
        encode_values(&output.values),
        row.worker
    ])?;
    if let Some(worker) = &row.worker {
        conn.prepare_cached("UPDATE workers SET unreplicated = 0, last_seen = ?2 WHERE id = ?1")?
            .execute(params![worker, now])?;
    }
    Ok(())
}

/// A worker could not compute the batch: requeue it, or fail it and its study after
/// `max_attempts`.
pub fn report_failure(
    conn: &Connection,
    batch_id: i64,
    attempt: u32,
    secret: &str,
    message: &str,
    now: i64,
    leasing: Leasing,
) -> Result<(), QueueError> {
    let row = lease_row(conn, batch_id)?;
    check_fence(&row, batch_id, attempt, secret, now)?;
    fail_attempt(conn, batch_id, &row, message, now, leasing)
}

/// Counts one failed attempt of a leased batch.
fn fail_attempt(
    conn: &Connection,
    batch_id: i64,
    row: &LeaseRow,
    message: &str,
    now: i64,
    leasing: Leasing,
) -> Result<(), QueueError> {
    let failures = row.failures + 1;
    let state = study_state(conn, &row.study_id)?;
    let next = if !matches!(state, StudyState::Pending | StudyState::Running) {
        BatchState::Cancelled
    } else if failures >= leasing.max_attempts {
        BatchState::Failed
    } else {
        BatchState::Queued
    };
    // A batch cancelled mid-way keeps the runs it had done: progress counts them as cancelled
    // work, so the study's runs never go backwards on a cancel.
    conn.prepare_cached(
        "UPDATE batches SET state = ?2, failures = ?3, last_error = ?4, worker = NULL,
                            lease_expires_at = NULL, lease_secret = NULL,
                            runs_done = CASE WHEN ?2 = ?5 THEN runs_done ELSE 0 END
         WHERE id = ?1",
    )?
    .execute(params![
        batch_id,
        next,
        failures,
        message,
        BatchState::Cancelled
    ])?;
    match next {
        BatchState::Failed => {
            let error = format!(
                "batch {} (phase set {}, rows {}..{}) failed {failures} times; last error: {message}",
                row.seq, row.spec.phase_set, row.spec.row_start, row.spec.row_end
            );
            fail_study(conn, &row.study_id, &error, now)
        }
        BatchState::Cancelled => settle_cancelling(conn, &row.study_id, now),
        _ => Ok(()),
    }
}

/// A worker gives the batch back without a failure (SIGTERM, or told to cancel).
pub fn release(
    conn: &Connection,
    batch_id: i64,
    attempt: u32,
    secret: &str,
    now: i64,
) -> Result<(), QueueError> {
    let row = lease_row(conn, batch_id)?;
    check_fence(&row, batch_id, attempt, secret, now)?;
    let active = matches!(
        study_state(conn, &row.study_id)?,
        StudyState::Pending | StudyState::Running
    );
    // Requeued, the batch starts again from 0; cancelled, it keeps its runs as cancelled work.
    conn.prepare_cached(
        "UPDATE batches SET state = ?2, worker = NULL, lease_expires_at = NULL,
                            lease_secret = NULL,
                            runs_done = CASE WHEN ?2 = ?3 THEN runs_done ELSE 0 END
         WHERE id = ?1",
    )?
    .execute(params![
        batch_id,
        if active {
            BatchState::Queued
        } else {
            BatchState::Cancelled
        },
        BatchState::Cancelled
    ])?;
    if !active {
        settle_cancelling(conn, &row.study_id, now)?;
    }
    Ok(())
}

/// Puts batches whose lease expired before `now` back in the queue (or fails them after
/// `max_attempts`). Returns the ids of the batches reaped.
pub fn reap(conn: &Connection, now: i64, leasing: Leasing) -> Result<Vec<i64>, QueueError> {
    let expired: Vec<i64> = conn
        .prepare_cached(
            "SELECT id FROM batches WHERE state = ?2 AND lease_expires_at < ?1 ORDER BY id",
        )?
        .query_map(params![now, BatchState::Leased], |r| r.get(0))?
        .collect::<Result<_, _>>()?;
    for &batch_id in &expired {
        let row = lease_row(conn, batch_id)?;
        let worker = row.worker.as_deref().unwrap_or("?");
        let lived_out = row
            .leased_at
            .zip(row.expires_at)
            .is_some_and(|(at, expiry)| expiry >= at.saturating_add(leasing.max_lifetime_ms));
        let message = if lived_out {
            format!(
                "the lease of worker {worker} reached the longest a lease may be kept \
                 (--max-lease-lifetime-seconds, {} s)",
                leasing.max_lifetime_ms / 1000
            )
        } else {
            format!("the lease of worker {worker} expired (no heartbeat)")
        };
        fail_attempt(conn, batch_id, &row, &message, now, leasing)?;
    }
    Ok(expired)
}
