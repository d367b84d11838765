//! Studies: submission (with its admission check and idempotency keys), cancel, delete, the
//! end of a study (its results stored, or its failure), and the convergence check stored for
//! each.

use super::codec::{parse_id, parse_study_state, BatchState};
use super::error::QueueError;
use crate::store::StoreError;
use rusqlite::{params, Connection, OptionalExtension};
use uuid::Uuid;
use vbi_shared::api::StudyState;
use vbi_shared::batch::BatchSpec;
use vbi_shared::convergence::{PublishedResults, StudyConvergence};
use vbi_shared::study::AggregationError;
use vbi_shared::validation::ValidationErrors;

/// The results document of a study that succeeded, serialised for the store.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredResults(pub(super) String);

impl StoredResults {
    /// Serialises the results of a study (sensitivity indices or a speed sweep, with their
    /// convergence check).
    pub fn new(results: &PublishedResults) -> Result<StoredResults, AggregationFailure> {
        serde_json::to_string(results)
            .map(StoredResults)
            .map_err(AggregationFailure::Serialise)
    }
}

/// Why a complete study could not be aggregated: it fails with this message.
#[derive(Debug, thiserror::Error)]
pub enum AggregationFailure {
    /// The stored definition no longer parses.
    #[error("{0}")]
    Definition(ValidationErrors),
    /// The stored outputs do not combine.
    #[error("aggregation failed: {0}")]
    Aggregation(#[from] AggregationError),
    /// The results could not be serialised.
    #[error("the results do not serialise: {0}")]
    Serialise(serde_json::Error),
    /// The aggregation task panicked.
    #[error("aggregation panicked: {0}")]
    Panicked(String),
}

/// A validated study ready to be queued.
#[derive(Debug, Clone)]
pub struct NewStudy {
    /// The id to give it.
    pub id: Uuid,
    /// Its name.
    pub name: String,
    /// The definition as submitted (JSON text).
    pub definition: String,
    /// Model runs per base row.
    pub runs_per_row: u32,
    /// Numbers in a batch's output per base row (runs per row x outputs analysed).
    pub values_per_row: u64,
    /// Model runs of the whole study.
    pub runs_total: u64,
    /// The client's `Idempotency-Key`, if any.
    pub idempotency_key: Option<String>,
    /// The batches, in order.
    pub batches: Vec<BatchSpec>,
}

/// What a submission did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Submitted {
    /// A new study was queued.
    Created(Uuid),
    /// The same idempotency key and body were seen before: the first study.
    Replayed(Uuid),
}

/// Queues a study and all its batches, or replays the answer to a repeated idempotency key.
pub fn submit(conn: &Connection, study: &NewStudy, now: i64) -> Result<Submitted, QueueError> {
    if let Some(key) = &study.idempotency_key {
        let seen: Option<(String, String)> = conn
            .query_row(
                "SELECT id, definition FROM studies WHERE idempotency_key = ?1",
                [key],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )
            .optional()?;
        if let Some((id, definition)) = seen {
            let same = canonical_json(&definition).is_some()
                && canonical_json(&definition) == canonical_json(&study.definition);
            return if same {
                Ok(Submitted::Replayed(parse_id(&id)?))
            } else {
                Err(QueueError::KeyReused {
                    key: key.clone(),
                    study: id,
                })
            };
        }
    }
    conn.execute(
        "INSERT INTO studies (id, name, definition, state, runs_per_row, values_per_row,
                              runs_total, idempotency_key, created_at)
         VALUES (?1, ?2, ?3, ?9, ?4, ?5, ?6, ?7, ?8)",
        params![
            study.id.to_string(),
            study.name,
            study.definition,
            study.runs_per_row,
            study.values_per_row as i64,
            study.runs_total as i64,
            study.idempotency_key,
            now,
            StudyState::Pending.as_str()
        ],
    )?;
    queue_batches(conn, &study.id.to_string(), 0, &study.batches)?;
    Ok(Submitted::Created(study.id))
}

/// Queues `batches` of the study `id`, numbered in claim order from `first_seq`.
fn queue_batches(
    conn: &Connection,
    id: &str,
    first_seq: i64,
    batches: &[BatchSpec],
) -> Result<(), QueueError> {
    let mut insert = conn.prepare_cached(
        "INSERT INTO batches (study_id, seq, phase_set, row_start, row_end, state)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
    )?;
    for (k, b) in batches.iter().enumerate() {
        insert.execute(params![
            id,
            first_seq + k as i64,
            b.phase_set,
            b.row_start,
            b.row_end,
            BatchState::Queued
        ])?;
    }
    Ok(())
}

/// JSON text as the value an idempotency key compares (docs/service.md §3.7): keys in any
/// order, and a number the same whichever way it is written (`7`, `7.0` and `7e0` are one
/// integer); `None` when the text is not JSON.
fn canonical_json(text: &str) -> Option<serde_json::Value> {
    fn canonical(v: serde_json::Value) -> serde_json::Value {
        use serde_json::Value;
        match v {
            Value::Number(n) => match n.as_f64() {
                // An integral float within the integers' exact range is that integer.
                Some(f) if n.is_f64() && f.fract() == 0.0 && f.abs() < 9.0e15 => {
                    Value::from(f as i64)
                }
                _ => Value::Number(n),
            },
            Value::Array(items) => Value::Array(items.into_iter().map(canonical).collect()),
            Value::Object(map) => {
                Value::Object(map.into_iter().map(|(k, v)| (k, canonical(v))).collect())
            }
            other => other,
        }
    }
    serde_json::from_str(text).ok().map(canonical)
}

/// The state of a stored study.
pub(super) fn study_state(conn: &Connection, study_id: &str) -> Result<StudyState, QueueError> {
    let state: String = conn
        .prepare_cached("SELECT state FROM studies WHERE id = ?1")?
        .query_row([study_id], |r| r.get(0))?;
    Ok(parse_study_state(&state)?)
}

/// Cancels a study: queued batches at once; leased ones are told on their next heartbeat.
pub fn cancel(conn: &Connection, study_id: Uuid, now: i64) -> Result<StudyState, QueueError> {
    let id = study_id.to_string();
    let state = study_state_or_404(conn, study_id)?;
    match state {
        StudyState::Cancelling | StudyState::Cancelled => return Ok(state),
        StudyState::Succeeded | StudyState::Failed => {
            return Err(QueueError::AlreadyFinished {
                study: study_id,
                state,
            })
        }
        StudyState::Pending | StudyState::Running => {}
    }
    drop_queued(conn, &id)?;
    conn.execute(
        "UPDATE studies SET state = ?2 WHERE id = ?1",
        params![id, StudyState::Cancelling.as_str()],
    )?;
    settle_cancelling(conn, &id, now)?;
    study_state(conn, &id)
}

/// Deletes a finished study and everything it holds.
pub fn delete(conn: &Connection, study_id: Uuid) -> Result<(), QueueError> {
    let id = study_id.to_string();
    let state = study_state_or_404(conn, study_id)?;
    if !state.is_finished() {
        return Err(QueueError::NotFinished {
            study: study_id,
            state,
        });
    }
    conn.execute("DELETE FROM studies WHERE id = ?1", [&id])?;
    Ok(())
}

/// Studies whose batches are all done but whose results are not yet stored (just completed,
/// or completed before a restart).
pub fn awaiting_aggregation(conn: &Connection) -> Result<Vec<Uuid>, QueueError> {
    let [q, l, f, c] = BatchState::OPEN;
    let ids: Vec<String> = conn
        .prepare_cached(
            "SELECT s.id FROM studies s
             WHERE s.state = ?1
               AND NOT EXISTS (SELECT 1 FROM batches b WHERE b.study_id = s.id
                               AND b.state IN (?2, ?3, ?4, ?5))
             ORDER BY s.id",
        )?
        .query_map(params![StudyState::Running.as_str(), q, l, f, c], |r| {
            r.get(0)
        })?
        .collect::<Result<_, _>>()?;
    Ok(ids
        .iter()
        .map(|id| parse_id(id))
        .collect::<Result<_, _>>()?)
}

/// Stores a running study's final results (succeeded) or its aggregation error (failed).
pub fn finish(
    conn: &Connection,
    study_id: Uuid,
    outcome: Result<StoredResults, AggregationFailure>,
    now: i64,
) -> Result<(), QueueError> {
    let id = study_id.to_string();
    match outcome {
        Ok(StoredResults(results)) => {
            conn.execute(
                "UPDATE studies SET state = ?4, results = ?2, finished_at = ?3
                 WHERE id = ?1 AND state = ?5",
                params![
                    id,
                    results,
                    now,
                    StudyState::Succeeded.as_str(),
                    StudyState::Running.as_str()
                ],
            )?;
            Ok(())
        }
        Err(error) => fail_study(conn, &id, &error.to_string(), now),
    }
}

/// Queues a running target study's next checkpoint (docs/statistics.md §4.3): `batches`, the
/// phase sets from the first one not yet planned, after every batch planned so far; its runs
/// total becomes `runs_total` and its progress `progress` (a `TargetProgress` document).
/// Does nothing unless the study is running with every batch done and none of those phase sets
/// planned yet, so a repeated decision (after a restart) queues nothing twice. Returns whether
/// it queued them.
pub fn queue_checkpoint(
    conn: &Connection,
    study_id: Uuid,
    batches: &[BatchSpec],
    runs_total: u64,
    progress: &str,
) -> Result<bool, QueueError> {
    let id = study_id.to_string();
    let Some(first) = batches.first() else {
        return Ok(false);
    };
    let [q, l, f, c] = BatchState::OPEN;
    let (state, open, planned, next_seq): (String, i64, i64, i64) = conn
        .prepare_cached(
            "SELECT s.state,
                    (SELECT COUNT(*) FROM batches b WHERE b.study_id = s.id
                     AND b.state IN (?2, ?3, ?4, ?5)),
                    (SELECT COUNT(*) FROM batches b WHERE b.study_id = s.id
                     AND b.phase_set >= ?6),
                    (SELECT COALESCE(MAX(b.seq), -1) + 1 FROM batches b WHERE b.study_id = s.id)
             FROM studies s WHERE s.id = ?1",
        )?
        .query_row(params![id, q, l, f, c, first.phase_set], |r| {
            Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?))
        })
        .optional()?
        .ok_or(QueueError::NoStudy(study_id))?;
    if parse_study_state(&state)? != StudyState::Running || open > 0 || planned > 0 {
        return Ok(false);
    }
    queue_batches(conn, &id, next_seq, batches)?;
    conn.execute(
        "UPDATE studies SET runs_total = ?2, target = ?3 WHERE id = ?1",
        params![id, runs_total as i64, progress],
    )?;
    Ok(true)
}

/// Queues `new`, the extension of the study `old_id` (docs/statistics.md §4.4), in one
/// transaction: the new study, a copy of every done batch of the old one with its output (the
/// runs reused), the old study's batches not done yet, and `new.batches` (the new rows and
/// sets) after them. An old study still pending or running is cancelled, as a client's cancel
/// would: its queued batches dropped, leased ones told on their next heartbeat; its done runs
/// live on in the new study. Refused (`Ok(Err(state))`) unless the old study is pending,
/// running or succeeded.
pub fn extend(
    conn: &Connection,
    old_id: Uuid,
    new: &NewStudy,
    now: i64,
) -> Result<Result<Uuid, StudyState>, QueueError> {
    let state = study_state_or_404(conn, old_id)?;
    if !matches!(
        state,
        StudyState::Pending | StudyState::Running | StudyState::Succeeded
    ) {
        return Ok(Err(state));
    }
    let (old, id) = (old_id.to_string(), new.id.to_string());
    let fresh = NewStudy {
        batches: Vec::new(),
        idempotency_key: None,
        ..new.clone()
    };
    submit(conn, &fresh, now)?;
    conn.execute(
        "INSERT INTO batches (study_id, seq, phase_set, row_start, row_end, state, attempt,
                              worker, runs_done, output, output_checksum, finished_at, leased_at)
         SELECT ?2, seq, phase_set, row_start, row_end, state, attempt, worker, runs_done,
                output, output_checksum, finished_at, leased_at
         FROM batches WHERE study_id = ?1 AND state = ?3",
        params![old, id, BatchState::Done],
    )?;
    conn.execute(
        "INSERT INTO batches (study_id, seq, phase_set, row_start, row_end, state)
         SELECT ?2, seq, phase_set, row_start, row_end, ?4
         FROM batches WHERE study_id = ?1 AND state != ?3",
        params![old, id, BatchState::Done, BatchState::Queued],
    )?;
    let next_seq: i64 = conn
        .prepare_cached("SELECT COALESCE(MAX(seq), -1) + 1 FROM batches WHERE study_id = ?1")?
        .query_row([&id], |r| r.get(0))?;
    queue_batches(conn, &id, next_seq, &new.batches)?;
    if state != StudyState::Succeeded {
        cancel(conn, old_id, now)?;
    }
    Ok(Ok(new.id))
}

/// Stores a target study's progress (a `TargetProgress` document), which its status shows.
pub fn store_target(conn: &Connection, study_id: Uuid, progress: &str) -> Result<(), QueueError> {
    conn.execute(
        "UPDATE studies SET target = ?2 WHERE id = ?1",
        params![study_id.to_string(), progress],
    )?;
    Ok(())
}

/// Fails a study: its queued batches are dropped, leased ones told on their next heartbeat.
pub(super) fn fail_study(
    conn: &Connection,
    id: &str,
    error: &str,
    now: i64,
) -> Result<(), QueueError> {
    drop_queued(conn, id)?;
    conn.execute(
        "UPDATE studies SET state = ?4, error = ?2, finished_at = ?3
         WHERE id = ?1 AND state IN (?5, ?6)",
        params![
            id,
            error,
            now,
            StudyState::Failed.as_str(),
            StudyState::Pending.as_str(),
            StudyState::Running.as_str()
        ],
    )?;
    Ok(())
}

/// Cancels the queued batches of a study that will not run them.
fn drop_queued(conn: &Connection, id: &str) -> Result<(), QueueError> {
    conn.execute(
        "UPDATE batches SET state = ?2 WHERE study_id = ?1 AND state = ?3",
        params![id, BatchState::Cancelled, BatchState::Queued],
    )?;
    Ok(())
}

/// A cancelling study with no lease left is cancelled.
pub(super) fn settle_cancelling(conn: &Connection, id: &str, now: i64) -> Result<(), QueueError> {
    conn.execute(
        "UPDATE studies SET state = ?3, finished_at = ?2
         WHERE id = ?1 AND state = ?4
           AND NOT EXISTS (SELECT 1 FROM batches WHERE study_id = ?1 AND state = ?5)",
        params![
            id,
            now,
            StudyState::Cancelled.as_str(),
            StudyState::Cancelling.as_str(),
            BatchState::Leased
        ],
    )?;
    Ok(())
}

/// The state of a study; [`QueueError::NoStudy`] when there is none.
fn study_state_or_404(conn: &Connection, study_id: Uuid) -> Result<StudyState, QueueError> {
    let id = study_id.to_string();
    let exists: bool = conn
        .prepare_cached("SELECT EXISTS (SELECT 1 FROM studies WHERE id = ?1)")?
        .query_row([&id], |r| r.get(0))?;
    if !exists {
        return Err(QueueError::NoStudy(study_id));
    }
    study_state(conn, &id)
}

/// Whether a new study may be queued: refused when `most` studies are unfinished already,
/// unless its idempotency key replays one submitted before (docs/service.md §3.7).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Admission {
    /// It may be submitted.
    Admitted,
    /// Refused: this many studies are unfinished.
    Full(i64),
}

/// Checks whether `study` may be queued with at most `most` unfinished studies at once.
pub fn admit(conn: &Connection, study: &NewStudy, most: i64) -> Result<Admission, QueueError> {
    let replay = match &study.idempotency_key {
        Some(key) => conn
            .prepare_cached("SELECT EXISTS (SELECT 1 FROM studies WHERE idempotency_key = ?1)")?
            .query_row([key], |r| r.get(0))?,
        None => false,
    };
    let [a, b, d] = StudyState::UNFINISHED.map(StudyState::as_str);
    let open: i64 = conn
        .prepare_cached("SELECT COUNT(*) FROM studies WHERE state IN (?1, ?2, ?3)")?
        .query_row([a, b, d], |r| r.get(0))?;
    Ok(if open >= most && !replay {
        Admission::Full(open)
    } else {
        Admission::Admitted
    })
}

/// Unfinished studies without a convergence check, oldest first, at most `limit`: their ids
/// and definitions.
pub fn unchecked(conn: &Connection, limit: usize) -> Result<Vec<(Uuid, String)>, QueueError> {
    let rows: Vec<(String, String)> = conn
        .prepare_cached(
            "SELECT id, definition FROM studies
             WHERE convergence IS NULL AND state IN (?1, ?2) ORDER BY id LIMIT ?3",
        )?
        .query_map(
            params![
                StudyState::Pending.as_str(),
                StudyState::Running.as_str(),
                limit as i64
            ],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )?
        .collect::<Result<_, _>>()?;
    Ok(rows
        .into_iter()
        .map(|(id, d)| Ok((parse_id(&id)?, d)))
        .collect::<Result<_, StoreError>>()?)
}

/// Stores a study's check unless one is stored already (the first one stays: it is
/// deterministic, so a second would be equal).
pub fn store_check(conn: &Connection, id: Uuid, text: &str) -> Result<(), QueueError> {
    conn.execute(
        "UPDATE studies SET convergence = ?2 WHERE id = ?1 AND convergence IS NULL",
        params![id.to_string(), text],
    )?;
    Ok(())
}

/// A study's stored check; `None` while it has not run ([`QueueError::NoStudy`] for no such
/// study).
pub fn stored_check(conn: &Connection, id: Uuid) -> Result<Option<StudyConvergence>, QueueError> {
    let text: Option<String> = conn
        .prepare_cached("SELECT convergence FROM studies WHERE id = ?1")?
        .query_row([id.to_string()], |r| r.get(0))
        .optional()?
        .ok_or(QueueError::NoStudy(id))?;
    Ok(text.map(|t| parse_check(&t)).transpose()?)
}

/// Reads a stored check.
pub fn parse_check(text: &str) -> Result<StudyConvergence, StoreError> {
    serde_json::from_str(text)
        .map_err(|e| StoreError::Corrupt(format!("unreadable convergence check: {e}")))
}
