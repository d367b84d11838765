//! The batch queue: the SQL of every state change of studies and batches.
//!
//! Each function takes the writer's connection (inside its transaction) and does one request's
//! whole change, so a request is all or nothing. Claims are fair across studies (round-robin
//! over the studies that have queued work, by the order of their last claim) and in order
//! within a study. A lease is fenced by its `attempt`: claiming bumps it, and a heartbeat, a
//! result, a failure or a release is accepted only with the current attempt of a leased batch.

use crate::store::StoreError;
use rusqlite::types::{FromSql, FromSqlError, FromSqlResult, ToSql, ToSqlOutput, ValueRef};
use rusqlite::{params, Connection, OptionalExtension};
use uuid::Uuid;
use vbi_shared::api::{LeaseSecret, StudyState};
use vbi_shared::batch::{BatchOutput, BatchSpec};
use vbi_shared::convergence::PublishedResults;
use vbi_shared::study::AggregationError;
use vbi_shared::validation::ValidationErrors;

/// Where a batch is in its life cycle; stored as its name in `batches.state` (the names the
/// schema's `CHECK` allows).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BatchState {
    /// Waiting to be claimed.
    Queued,
    /// Claimed by a worker; fenced by its attempt until the lease expires.
    Leased,
    /// Its result is committed.
    Done,
    /// Failed `max_attempts` times (its study failed with it).
    Failed,
    /// Dropped by a cancellation or by the failure of another batch of its study.
    Cancelled,
}

impl BatchState {
    /// Every state, in life-cycle order.
    pub const ALL: [BatchState; 5] = [
        BatchState::Queued,
        BatchState::Leased,
        BatchState::Done,
        BatchState::Failed,
        BatchState::Cancelled,
    ];

    /// The state's name in the database.
    pub fn as_str(self) -> &'static str {
        match self {
            BatchState::Queued => "queued",
            BatchState::Leased => "leased",
            BatchState::Done => "done",
            BatchState::Failed => "failed",
            BatchState::Cancelled => "cancelled",
        }
    }

    /// The states of a batch not yet done: while any batch of a study is in one, the study is
    /// not complete.
    pub const OPEN: [BatchState; 4] = [
        BatchState::Queued,
        BatchState::Leased,
        BatchState::Failed,
        BatchState::Cancelled,
    ];

    /// Parses a name written by [`BatchState::as_str`].
    pub fn parse(name: &str) -> Option<BatchState> {
        BatchState::ALL.into_iter().find(|s| s.as_str() == name)
    }
}

impl ToSql for BatchState {
    fn to_sql(&self) -> rusqlite::Result<ToSqlOutput<'_>> {
        Ok(self.as_str().into())
    }
}

impl FromSql for BatchState {
    fn column_result(value: ValueRef<'_>) -> FromSqlResult<Self> {
        let name = value.as_str()?;
        BatchState::parse(name)
            .ok_or_else(|| FromSqlError::Other(format!("unknown batch state {name:?}").into()))
    }
}

/// Why a queue request was refused (each maps to one HTTP status).
#[derive(Debug, thiserror::Error)]
pub enum QueueError {
    /// No such study or batch (404).
    #[error("{0}")]
    NotFound(String),
    /// The request conflicts with the current state: a stale attempt, an expired lease, a
    /// study not in a state that allows it (409).
    #[error("{0}")]
    Conflict(String),
    /// The request is well-formed but wrong: a result of the wrong shape, a different result
    /// for an attempt already committed, an idempotency key reused with another body (422).
    #[error("{0}")]
    Invalid(String),
    /// The request's lease secret is not the one of the batch's lease: the sender does not
    /// hold it (409, naming the `Lease-Secret` header).
    #[error("{0}")]
    NotHolder(String),
    /// The database failed (500).
    #[error(transparent)]
    Store(#[from] StoreError),
}

impl From<rusqlite::Error> for QueueError {
    fn from(e: rusqlite::Error) -> Self {
        QueueError::Store(StoreError::from(e))
    }
}

/// The results document of a study that succeeded, serialised for the store.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredResults(String);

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

/// A batch just claimed by a worker.
#[derive(Debug, Clone, PartialEq)]
pub struct Claimed {
    /// The batch's id.
    pub batch_id: i64,
    /// Its study.
    pub study_id: Uuid,
    /// The new attempt (fencing token).
    pub attempt: u32,
    /// The lease's secret, known only to the claiming worker.
    pub secret: LeaseSecret,
    /// Its rows.
    pub spec: BatchSpec,
    /// The study's definition (JSON text).
    pub definition: String,
}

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

/// Lease settings.
#[derive(Debug, Clone, Copy)]
pub struct Leasing {
    /// How long a claim or heartbeat keeps a batch leased (ms).
    pub lease_ms: i64,
    /// Failed or expired attempts after which a batch, and its study, fail.
    pub max_attempts: u32,
}

/// Encodes outputs as f64 little-endian bytes: exact, and compact.
pub fn encode_values(values: &[f64]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// A fresh lease secret: 128 random bits from the thread's cryptographic generator (seeded by
/// the operating system), as 32 lowercase hex digits.
pub fn new_secret() -> LeaseSecret {
    let bytes: [u8; 16] = rand::random();
    LeaseSecret::new(bytes.iter().map(|b| format!("{b:02x}")).collect::<String>())
}

/// Decodes [`encode_values`]'s bytes.
pub fn decode_values(bytes: &[u8]) -> Vec<f64> {
    bytes
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("chunks of 8 bytes")))
        .collect()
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
            let same = serde_json::from_str::<serde_json::Value>(&definition).ok()
                == serde_json::from_str::<serde_json::Value>(&study.definition).ok();
            return if same {
                Ok(Submitted::Replayed(parse_id(&id)?))
            } else {
                Err(QueueError::Invalid(format!(
                    "Idempotency-Key {key:?} was already used for study {id} with another body"
                )))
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
    let mut insert = conn.prepare_cached(
        "INSERT INTO batches (study_id, seq, phase_set, row_start, row_end, state)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
    )?;
    let id = study.id.to_string();
    for (seq, b) in study.batches.iter().enumerate() {
        insert.execute(params![
            id,
            seq as i64,
            b.phase_set,
            b.row_start,
            b.row_end,
            BatchState::Queued
        ])?;
    }
    Ok(Submitted::Created(study.id))
}

/// Leases the next batch to `worker`: from the study with queued work claimed from least
/// recently, its first queued batch. `None` when there is no work.
pub fn claim(
    conn: &Connection,
    worker: &str,
    now: i64,
    leasing: Leasing,
) -> Result<Option<Claimed>, QueueError> {
    touch_worker(conn, worker, now)?;
    let study: Option<(String, String)> = conn
        .prepare_cached(
            "SELECT s.id, s.definition FROM studies s
             WHERE s.state IN (?1, ?2)
               AND EXISTS (SELECT 1 FROM batches b WHERE b.study_id = s.id AND b.state = ?3)
             ORDER BY s.claim_order, s.id LIMIT 1",
        )?
        .query_row(
            params![
                StudyState::Pending.as_str(),
                StudyState::Running.as_str(),
                BatchState::Queued
            ],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .optional()?;
    let Some((study_id, definition)) = study else {
        return Ok(None);
    };
    let (batch_id, spec, attempt): (i64, BatchSpec, u32) = conn
        .prepare_cached(
            "SELECT id, phase_set, row_start, row_end, attempt FROM batches
             WHERE study_id = ?1 AND state = ?2 ORDER BY seq LIMIT 1",
        )?
        .query_row(params![study_id, BatchState::Queued], |r| {
            Ok((
                r.get(0)?,
                BatchSpec {
                    phase_set: r.get(1)?,
                    row_start: r.get(2)?,
                    row_end: r.get(3)?,
                },
                r.get(4)?,
            ))
        })?;
    let attempt = attempt + 1;
    let secret = new_secret();
    conn.prepare_cached(
        "UPDATE batches SET state = ?5, attempt = ?2, worker = ?3, lease_expires_at = ?4,
                            runs_done = 0, lease_secret = ?6, leased_at = ?7
         WHERE id = ?1",
    )?
    .execute(params![
        batch_id,
        attempt,
        worker,
        now + leasing.lease_ms,
        BatchState::Leased,
        secret.as_str(),
        now
    ])?;
    conn.prepare_cached(
        "UPDATE studies SET claim_order = (SELECT MAX(claim_order) FROM studies) + 1,
                            state = ?3, started_at = COALESCE(started_at, ?2)
         WHERE id = ?1",
    )?
    .execute(params![study_id, now, StudyState::Running.as_str()])?;
    Ok(Some(Claimed {
        batch_id,
        study_id: parse_id(&study_id)?,
        attempt,
        secret,
        spec,
        definition,
    }))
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
}

fn lease_row(conn: &Connection, batch_id: i64) -> Result<LeaseRow, QueueError> {
    conn.prepare_cached(
        "SELECT study_id, seq, phase_set, row_start, row_end, state, attempt, failures, worker,
                lease_expires_at, output, lease_secret
         FROM batches WHERE id = ?1",
    )?
    .query_row([batch_id], |r| {
        Ok(LeaseRow {
            study_id: r.get(0)?,
            seq: r.get(1)?,
            spec: BatchSpec {
                phase_set: r.get(2)?,
                row_start: r.get(3)?,
                row_end: r.get(4)?,
            },
            state: r.get(5)?,
            attempt: r.get(6)?,
            failures: r.get(7)?,
            worker: r.get(8)?,
            expires_at: r.get(9)?,
            output: r.get(10)?,
            secret: r.get(11)?,
        })
    })
    .optional()?
    .ok_or_else(|| QueueError::NotFound(format!("no batch {batch_id}")))
}

/// Checks that `secret` is the secret of the batch's last lease, in constant time.
fn check_secret(stored: Option<&str>, batch_id: i64, secret: &str) -> Result<(), QueueError> {
    if stored.is_some_and(|s| LeaseSecret::new(s).matches(secret)) {
        Ok(())
    } else {
        Err(QueueError::NotHolder(format!(
            "Lease-Secret is not the secret of the lease of batch {batch_id}: only the worker \
             it was leased to may act on it"
        )))
    }
}

/// Checks, before a worker request's body is read, that `secret` is the secret of the batch's
/// current (or last committed) lease: 404 for no such batch, [`QueueError::NotHolder`] for
/// another secret. The fenced operations check it again inside their transaction.
pub fn check_holder(conn: &Connection, batch_id: i64, secret: &str) -> Result<(), QueueError> {
    let stored: Option<Option<String>> = conn
        .prepare_cached("SELECT lease_secret FROM batches WHERE id = ?1")?
        .query_row([batch_id], |r| r.get(0))
        .optional()?;
    let stored = stored.ok_or_else(|| QueueError::NotFound(format!("no batch {batch_id}")))?;
    check_secret(stored.as_deref(), batch_id, secret)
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
        return Err(QueueError::Conflict(format!(
            "batch {batch_id} is {}, not leased",
            row.state.as_str()
        )));
    }
    if attempt != row.attempt {
        return Err(QueueError::Conflict(format!(
            "attempt {attempt} of batch {batch_id} is stale: the current attempt is {}",
            row.attempt
        )));
    }
    check_secret(row.secret.as_deref(), batch_id, secret)?;
    if row.expires_at.is_some_and(|t| t < now) {
        return Err(QueueError::Conflict(format!(
            "the lease of attempt {attempt} of batch {batch_id} has expired"
        )));
    }
    Ok(())
}

fn study_state(conn: &Connection, study_id: &str) -> Result<StudyState, QueueError> {
    let state: String = conn
        .prepare_cached("SELECT state FROM studies WHERE id = ?1")?
        .query_row([study_id], |r| r.get(0))?;
    StudyState::parse(&state).ok_or_else(|| {
        QueueError::Store(StoreError::Corrupt(format!(
            "unknown study state {state:?}"
        )))
    })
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
    let runs_per_row: i64 = conn
        .prepare_cached("SELECT runs_per_row FROM studies WHERE id = ?1")?
        .query_row([&row.study_id], |r| r.get(0))?;
    let runs = i64::from(row.spec.row_end - row.spec.row_start) * runs_per_row;
    if runs_done > runs as u64 {
        return Err(QueueError::Invalid(format!(
            "runs_done is {runs_done}; batch {batch_id} has {runs} runs, so it must be in [0, {runs}]"
        )));
    }
    conn.prepare_cached("UPDATE batches SET lease_expires_at = ?2, runs_done = ?3 WHERE id = ?1")?
        .execute(params![batch_id, now + leasing.lease_ms, runs_done as i64])?;
    if let Some(worker) = &row.worker {
        touch_worker(conn, worker, now)?;
    }
    let state = study_state(conn, &row.study_id)?;
    Ok(Beat {
        cancel_requested: !matches!(state, StudyState::Pending | StudyState::Running),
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
    let row = lease_row(conn, batch_id)?;
    if output.batch != row.spec {
        return Err(QueueError::Invalid(format!(
            "output.batch is {:?} but batch {batch_id} is {:?}",
            output.batch, row.spec
        )));
    }
    let bytes = encode_values(&output.values);
    if row.state == BatchState::Done && attempt == row.attempt {
        check_secret(row.secret.as_deref(), batch_id, secret)?;
        return if row.output.as_deref() == Some(&bytes[..]) {
            Ok(Committed {
                duplicate: true,
                study_complete: false,
            })
        } else {
            Err(QueueError::Invalid(format!(
                "a different result for attempt {attempt} of batch {batch_id} is already committed"
            )))
        };
    }
    check_fence(&row, batch_id, attempt, secret, now)?;
    let (runs_per_row, values_per_row): (i64, i64) = conn
        .prepare_cached("SELECT runs_per_row, values_per_row FROM studies WHERE id = ?1")?
        .query_row([&row.study_id], |r| Ok((r.get(0)?, r.get(1)?)))?;
    let rows = i64::from(row.spec.row_end - row.spec.row_start);
    let expected = rows * values_per_row;
    if output.values.len() as i64 != expected {
        return Err(QueueError::Invalid(format!(
            "output.values has {} numbers; batch {batch_id} ({rows} rows) needs {expected}",
            output.values.len()
        )));
    }
    if let Some(i) = output.values.iter().position(|v| !v.is_finite()) {
        return Err(QueueError::Invalid(format!(
            "output.values[{i}] is {}; every output must be finite",
            output.values[i]
        )));
    }
    conn.prepare_cached(
        "UPDATE batches SET state = ?5, output = ?2, runs_done = ?3, finished_at = ?4,
                            lease_expires_at = NULL
         WHERE id = ?1",
    )?
    .execute(params![
        batch_id,
        bytes,
        rows * runs_per_row,
        now,
        BatchState::Done
    ])?;
    if let Some(worker) = &row.worker {
        conn.prepare_cached(
            "UPDATE workers SET batches_done = batches_done + 1, last_seen = ?2 WHERE id = ?1",
        )?
        .execute(params![worker, now])?;
    }
    let study_complete = match study_state(conn, &row.study_id)? {
        StudyState::Running | StudyState::Pending => {
            // `state IN (...)` rather than `!= 'done'`: index seeks, not a scan of the study.
            let [q, l, f, c] = BatchState::OPEN;
            let open: bool = conn
                .prepare_cached(
                    "SELECT EXISTS (SELECT 1 FROM batches WHERE study_id = ?1
                                    AND state IN (?2, ?3, ?4, ?5))",
                )?
                .query_row(params![row.study_id, q, l, f, c], |r| r.get(0))?;
            !open
        }
        StudyState::Cancelling => {
            settle_cancelling(conn, &row.study_id, now)?;
            false
        }
        _ => false,
    };
    Ok(Committed {
        duplicate: false,
        study_complete,
    })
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
        let message = format!(
            "the lease of worker {} expired (no heartbeat)",
            row.worker.as_deref().unwrap_or("?")
        );
        fail_attempt(conn, batch_id, &row, &message, now, leasing)?;
    }
    Ok(expired)
}

/// Cancels a study: queued batches at once; leased ones are told on their next heartbeat.
pub fn cancel(conn: &Connection, study_id: Uuid, now: i64) -> Result<StudyState, QueueError> {
    let id = study_id.to_string();
    let state = study_state_or_404(conn, &id)?;
    match state {
        StudyState::Cancelling | StudyState::Cancelled => return Ok(state),
        StudyState::Succeeded | StudyState::Failed => {
            return Err(QueueError::Conflict(format!(
                "study {id} has already {} and cannot be cancelled",
                state.as_str()
            )))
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
    let state = study_state_or_404(conn, &id)?;
    if !state.is_finished() {
        return Err(QueueError::Conflict(format!(
            "study {id} is {}; cancel it before deleting it",
            state.as_str()
        )));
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
    ids.iter().map(|id| parse_id(id)).collect()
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

/// Fails a study: its queued batches are dropped, leased ones told on their next heartbeat.
fn fail_study(conn: &Connection, id: &str, error: &str, now: i64) -> Result<(), QueueError> {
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
fn settle_cancelling(conn: &Connection, id: &str, now: i64) -> Result<(), QueueError> {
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

fn study_state_or_404(conn: &Connection, id: &str) -> Result<StudyState, QueueError> {
    let exists: bool = conn
        .prepare_cached("SELECT EXISTS (SELECT 1 FROM studies WHERE id = ?1)")?
        .query_row([id], |r| r.get(0))?;
    if !exists {
        return Err(QueueError::NotFound(format!("no study {id}")));
    }
    study_state(conn, id)
}

fn touch_worker(conn: &Connection, worker: &str, now: i64) -> Result<(), QueueError> {
    conn.prepare_cached(
        "INSERT INTO workers (id, first_seen, last_seen) VALUES (?1, ?2, ?2)
         ON CONFLICT (id) DO UPDATE SET last_seen = excluded.last_seen",
    )?
    .execute(params![worker, now])?;
    Ok(())
}

/// Parses an id the store wrote.
pub fn parse_id(id: &str) -> Result<Uuid, QueueError> {
    Uuid::parse_str(id)
        .map_err(|e| QueueError::Store(StoreError::Corrupt(format!("bad study id {id:?}: {e}"))))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::memory;

    const LEASING: Leasing = Leasing {
        lease_ms: 1_000,
        max_attempts: 3,
    };

    fn study(batches: u32, key: Option<&str>) -> NewStudy {
        NewStudy {
            id: Uuid::now_v7(),
            name: "t".into(),
            definition: r#"{"name":"t"}"#.into(),
            runs_per_row: 5,
            values_per_row: 5,
            runs_total: u64::from(batches) * 2 * 5,
            idempotency_key: key.map(str::to_string),
            batches: (0..batches)
                .map(|i| BatchSpec {
                    phase_set: i / 2,
                    row_start: (i % 2) * 2,
                    row_end: (i % 2) * 2 + 2,
                })
                .collect(),
        }
    }

    fn output(spec: BatchSpec, x: f64) -> BatchOutput {
        BatchOutput {
            batch: spec,
            values: vec![x; 10],
        }
    }

    fn state(conn: &Connection, id: Uuid) -> StudyState {
        study_state(conn, &id.to_string()).unwrap()
    }

    #[test]
    fn claims_alternate_between_studies_and_go_in_order_within_one() {
        let conn = memory();
        let a = study(3, None);
        let b = study(3, None);
        submit(&conn, &a, 0).unwrap();
        submit(&conn, &b, 0).unwrap();
        let claims: Vec<Claimed> = (0..6)
            .map(|_| claim(&conn, "w", 0, LEASING).unwrap().unwrap())
            .collect();
        let order: Vec<(Uuid, BatchSpec)> = claims.iter().map(|c| (c.study_id, c.spec)).collect();
        let expect = [
            (a.id, a.batches[0]),
            (b.id, b.batches[0]),
            (a.id, a.batches[1]),
            (b.id, b.batches[1]),
            (a.id, a.batches[2]),
            (b.id, b.batches[2]),
        ];
        assert_eq!(order, expect);
        assert!(claim(&conn, "w", 0, LEASING).unwrap().is_none());
        assert_eq!(state(&conn, a.id), StudyState::Running);
    }

    #[test]
    fn results_are_fenced_by_attempt_and_expiry() {
        let conn = memory();
        let s = study(1, None);
        submit(&conn, &s, 0).unwrap();
        let first = claim(&conn, "w1", 0, LEASING).unwrap().unwrap();
        // Expired: refused even before the reaper runs.
        let late = commit_result(
            &conn,
            first.batch_id,
            1,
            first.secret.as_str(),
            &output(first.spec, 1.0),
            1_001,
        );
        assert!(matches!(late, Err(QueueError::Conflict(_))), "{late:?}");
        assert_eq!(reap(&conn, 1_001, LEASING).unwrap(), vec![first.batch_id]);
        let second = claim(&conn, "w2", 1_001, LEASING).unwrap().unwrap();
        assert_eq!(second.attempt, 2);
        // The first worker's result is for a stale attempt.
        let stale = commit_result(
            &conn,
            first.batch_id,
            1,
            first.secret.as_str(),
            &output(first.spec, 1.0),
            1_002,
        );
        assert!(matches!(stale, Err(QueueError::Conflict(_))), "{stale:?}");
        let hb = heartbeat(
            &conn,
            first.batch_id,
            1,
            first.secret.as_str(),
            0,
            1_002,
            LEASING,
        );
        assert!(matches!(hb, Err(QueueError::Conflict(_))));
        // Current attempt: committed, then a repeat is a duplicate, another result refused.
        let ok = commit_result(
            &conn,
            second.batch_id,
            2,
            second.secret.as_str(),
            &output(second.spec, 1.0),
            1_003,
        );
        assert_eq!(
            ok.unwrap(),
            Committed {
                duplicate: false,
                study_complete: true
            }
        );
        let again = commit_result(
            &conn,
            second.batch_id,
            2,
            second.secret.as_str(),
            &output(second.spec, 1.0),
            1_004,
        );
        assert!(again.unwrap().duplicate);
        let other = commit_result(
            &conn,
            second.batch_id,
            2,
            second.secret.as_str(),
            &output(second.spec, 2.0),
            1_004,
        );
        assert!(matches!(other, Err(QueueError::Invalid(_))), "{other:?}");
        assert_eq!(awaiting_aggregation(&conn).unwrap(), vec![s.id]);
        finish(&conn, s.id, Ok(StoredResults("{}".into())), 1_005).unwrap();
        assert_eq!(state(&conn, s.id), StudyState::Succeeded);
        assert!(awaiting_aggregation(&conn).unwrap().is_empty());
    }

    #[test]
    fn an_aggregation_failure_fails_the_study_with_its_message() {
        let conn = memory();
        let s = study(1, None);
        submit(&conn, &s, 0).unwrap();
        let c = claim(&conn, "w", 0, LEASING).unwrap().unwrap();
        let secret = c.secret.as_str();
        commit_result(&conn, c.batch_id, 1, secret, &output(c.spec, 1.0), 1).unwrap();
        let failure = AggregationFailure::Panicked("index out of bounds".into());
        finish(&conn, s.id, Err(failure), 2).unwrap();
        assert_eq!(state(&conn, s.id), StudyState::Failed);
        let error: String = conn
            .query_row("SELECT error FROM studies", [], |r| r.get(0))
            .unwrap();
        assert_eq!(error, "aggregation panicked: index out of bounds");
    }

    #[test]
    fn results_of_the_wrong_shape_are_refused() {
        let conn = memory();
        let s = study(1, None);
        submit(&conn, &s, 0).unwrap();
        let c = claim(&conn, "w", 0, LEASING).unwrap().unwrap();
        let mut short = output(c.spec, 1.0);
        short.values.pop();
        assert!(matches!(
            commit_result(&conn, c.batch_id, 1, c.secret.as_str(), &short, 1),
            Err(QueueError::Invalid(_))
        ));
        let mut other_rows = output(c.spec, 1.0);
        other_rows.batch.row_end += 1;
        assert!(matches!(
            commit_result(&conn, c.batch_id, 1, c.secret.as_str(), &other_rows, 1),
            Err(QueueError::Invalid(_))
        ));
        let mut nan = output(c.spec, 1.0);
        nan.values[3] = f64::NAN;
        assert!(matches!(
            commit_result(&conn, c.batch_id, 1, c.secret.as_str(), &nan, 1),
            Err(QueueError::Invalid(_))
        ));
        assert!(commit_result(
            &conn,
            c.batch_id,
            1,
            c.secret.as_str(),
            &output(c.spec, 1.0),
            1
        )
        .is_ok());
    }

    #[test]
    fn only_the_holder_of_the_lease_secret_can_act_on_the_batch() {
        let conn = memory();
        let s = study(1, None);
        submit(&conn, &s, 0).unwrap();
        let c = claim(&conn, "holder", 0, LEASING).unwrap().unwrap();
        assert_eq!(c.secret.as_str().len(), 32);
        let other = new_secret();
        assert_ne!(other, c.secret, "secrets are drawn afresh");
        let wrong = other.as_str();
        let foreign = |r: Result<(), QueueError>| {
            assert!(matches!(r, Err(QueueError::NotHolder(_))), "{r:?}");
        };
        foreign(check_holder(&conn, c.batch_id, wrong));
        foreign(heartbeat(&conn, c.batch_id, c.attempt, wrong, 0, 1, LEASING).map(drop));
        foreign(report_failure(
            &conn, c.batch_id, c.attempt, wrong, "x", 1, LEASING,
        ));
        foreign(release(&conn, c.batch_id, c.attempt, wrong, 1));
        foreign(
            commit_result(&conn, c.batch_id, c.attempt, wrong, &output(c.spec, 1.0), 1).map(drop),
        );
        assert!(matches!(
            check_holder(&conn, c.batch_id + 1, wrong),
            Err(QueueError::NotFound(_))
        ));
        let (failures, state): (u32, BatchState) = conn
            .query_row("SELECT failures, state FROM batches", [], |r| {
                Ok((r.get(0)?, r.get(1)?))
            })
            .unwrap();
        assert_eq!(
            (failures, state),
            (0, BatchState::Leased),
            "nothing changed"
        );
        let right = c.secret.as_str();
        check_holder(&conn, c.batch_id, right).unwrap();
        commit_result(&conn, c.batch_id, c.attempt, right, &output(c.spec, 1.0), 1).unwrap();
        // A retried hand-in is acknowledged only with the same secret.
        let again = commit_result(&conn, c.batch_id, c.attempt, wrong, &output(c.spec, 1.0), 2);
        assert!(matches!(again, Err(QueueError::NotHolder(_))), "{again:?}");
        assert!(
            commit_result(&conn, c.batch_id, c.attempt, right, &output(c.spec, 1.0), 2)
                .unwrap()
                .duplicate
        );
    }

    #[test]
    fn heartbeats_bound_runs_done_by_the_batch() {
        let conn = memory();
        let s = study(1, None);
        submit(&conn, &s, 0).unwrap();
        let c = claim(&conn, "w", 0, LEASING).unwrap().unwrap();
        // 2 rows x 5 runs per row.
        assert!(heartbeat(
            &conn,
            c.batch_id,
            c.attempt,
            c.secret.as_str(),
            10,
            1,
            LEASING
        )
        .is_ok());
        for runs_done in [11, 1_000_000_000, i64::MAX as u64, u64::MAX] {
            let e = heartbeat(
                &conn,
                c.batch_id,
                c.attempt,
                c.secret.as_str(),
                runs_done,
                1,
                LEASING,
            );
            match e {
                Err(QueueError::Invalid(d)) => assert!(d.starts_with("runs_done"), "{d}"),
                other => panic!("{runs_done}: {other:?}"),
            }
        }
        let stored: i64 = conn
            .query_row("SELECT runs_done FROM batches", [], |r| r.get(0))
            .unwrap();
        assert_eq!(stored, 10, "a refused heartbeat changes nothing");
    }

    #[test]
    fn a_batch_that_keeps_failing_fails_its_study_with_the_message() {
        let conn = memory();
        let s = study(2, None);
        submit(&conn, &s, 0).unwrap();
        for attempt in 1..=3 {
            let c = claim(&conn, "w", 0, LEASING).unwrap().unwrap();
            assert_eq!((c.spec, c.attempt), (s.batches[0], attempt));
            report_failure(
                &conn,
                c.batch_id,
                attempt,
                c.secret.as_str(),
                "model diverged",
                0,
                LEASING,
            )
            .unwrap();
        }
        assert_eq!(state(&conn, s.id), StudyState::Failed);
        let error: String = conn
            .query_row("SELECT error FROM studies", [], |r| r.get(0))
            .unwrap();
        assert!(
            error.contains("model diverged") && error.contains("3 times"),
            "{error}"
        );
        assert!(
            claim(&conn, "w", 0, LEASING).unwrap().is_none(),
            "the rest is dropped"
        );
    }

    #[test]
    fn expiries_count_as_failures() {
        let conn = memory();
        let s = study(1, None);
        submit(&conn, &s, 0).unwrap();
        for i in 0..3 {
            claim(&conn, "w", i * 2_000, LEASING).unwrap().unwrap();
            reap(&conn, i * 2_000 + 1_001, LEASING).unwrap();
        }
        assert_eq!(state(&conn, s.id), StudyState::Failed);
    }

    #[test]
    fn cancel_drops_queued_batches_and_tells_leased_ones() {
        let conn = memory();
        let s = study(3, None);
        submit(&conn, &s, 0).unwrap();
        let c = claim(&conn, "w", 0, LEASING).unwrap().unwrap();
        assert_eq!(cancel(&conn, s.id, 1).unwrap(), StudyState::Cancelling);
        assert!(claim(&conn, "w", 1, LEASING).unwrap().is_none());
        let beat = heartbeat(
            &conn,
            c.batch_id,
            c.attempt,
            c.secret.as_str(),
            0,
            2,
            LEASING,
        )
        .unwrap();
        assert!(beat.cancel_requested);
        release(&conn, c.batch_id, c.attempt, c.secret.as_str(), 3).unwrap();
        assert_eq!(state(&conn, s.id), StudyState::Cancelled);
        assert!(matches!(
            cancel(&conn, Uuid::now_v7(), 4),
            Err(QueueError::NotFound(_))
        ));
        delete(&conn, s.id).unwrap();
        let n: i64 = conn
            .query_row("SELECT COUNT(*) FROM batches", [], |r| r.get(0))
            .unwrap();
        assert_eq!(n, 0, "batches are deleted with their study");
    }

    #[test]
    fn release_requeues_without_counting_a_failure() {
        let conn = memory();
        let s = study(1, None);
        submit(&conn, &s, 0).unwrap();
        for attempt in 1..=5 {
            let c = claim(&conn, "w", 0, LEASING).unwrap().unwrap();
            assert_eq!(c.attempt, attempt);
            release(&conn, c.batch_id, attempt, c.secret.as_str(), 0).unwrap();
        }
        assert_eq!(state(&conn, s.id), StudyState::Running);
    }

    #[test]
    fn idempotency_keys_replay_or_refuse() {
        let conn = memory();
        let s = study(1, Some("k"));
        assert_eq!(submit(&conn, &s, 0).unwrap(), Submitted::Created(s.id));
        let mut again = study(1, Some("k"));
        again.definition = r#"{ "name" : "t" }"#.into(); // same JSON, other spacing
        assert_eq!(submit(&conn, &again, 0).unwrap(), Submitted::Replayed(s.id));
        again.definition = r#"{"name":"u"}"#.into();
        assert!(matches!(
            submit(&conn, &again, 0),
            Err(QueueError::Invalid(_))
        ));
        let n: i64 = conn
            .query_row("SELECT COUNT(*) FROM studies", [], |r| r.get(0))
            .unwrap();
        assert_eq!(n, 1);
    }

    #[test]
    fn values_round_trip_bit_for_bit() {
        let v = vec![0.1, -0.0, f64::MIN_POSITIVE, 1e308, 1.0 / 3.0];
        let back = decode_values(&encode_values(&v));
        assert!(v.iter().zip(&back).all(|(a, b)| a.to_bits() == b.to_bits()));
    }
}
