//! Workers: the record of each worker seen (last contact, batches done), who holds a lease
//! when its result arrives, and the quarantine of a worker whose values differed from the
//! recomputation (docs/service.md §4).

use super::codec::{decode_values, read_spec, BatchState};
use super::error::QueueError;
use super::secrets::check_secret;
use rusqlite::{params, Connection, OptionalExtension};
use vbi_shared::api::StudyState;
use vbi_shared::batch::{BatchOutput, BatchSpec};

/// Records that `worker` was seen at `now`.
pub(super) fn touch_worker(conn: &Connection, worker: &str, now: i64) -> Result<(), QueueError> {
    conn.prepare_cached(
        "INSERT INTO workers (id, first_seen, last_seen) VALUES (?1, ?2, ?2)
         ON CONFLICT (id) DO UPDATE SET last_seen = excluded.last_seen",
    )?
    .execute(params![worker, now])?;
    Ok(())
}

/// Forgets the workers not seen since `now - retention` that hold no lease and are not
/// quarantined (a quarantined worker's record is what refuses it). Returns how many.
pub fn expire_workers(conn: &Connection, now: i64, retention_ms: i64) -> Result<usize, QueueError> {
    Ok(conn
        .prepare_cached(
            "DELETE FROM workers
             WHERE last_seen < ?1 AND quarantined_at IS NULL
               AND NOT EXISTS (SELECT 1 FROM batches b WHERE b.state = ?2 AND b.worker = workers.id)",
        )?
        .execute(params![now - retention_ms, BatchState::Leased])?)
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
    /// The worker's accepted hand-ins since its last one held for the quorum.
    pub unreplicated: u64,
}

/// What a hand-in's checks read of its batch, in one statement: the holder of its live lease
/// and the first hand-in of a batch held for the quorum.
#[derive(Debug, Clone)]
pub struct HandInRead {
    /// The holder of the live lease of the attempt handed in; `None` when there is none (the
    /// result will be refused by the fence anyway).
    pub holder: Option<Holder>,
    /// The first hand-in and its worker, when the batch is held for the quorum.
    pub pending: Option<(BatchOutput, String)>,
}

/// Reads what a hand-in of `attempt` of a batch is checked against (docs/service.md §4):
/// 404 for no such batch; with `secret`, the sender must hold the batch's last lease
/// ([`QueueError::NotHolder`] otherwise) before anything else is read.
pub fn hand_in_read(
    conn: &Connection,
    batch_id: i64,
    attempt: u32,
    secret: Option<&str>,
    now: i64,
) -> Result<HandInRead, QueueError> {
    type Row = (
        Option<String>,
        BatchState,
        u32,
        Option<i64>,
        Option<Holder>,
        Option<Vec<u8>>,
        Option<String>,
    );
    let (stored, state, current, expires, holder, quorum_output, quorum_worker): Row = conn
        .prepare_cached(
            "SELECT b.lease_secret, b.state, b.attempt, b.lease_expires_at,
                    b.study_id, s.definition, b.phase_set, b.row_start, b.row_end, b.worker,
                    COALESCE(w.batches_done, 0), w.quarantine_reason, COALESCE(w.unreplicated, 0),
                    b.quorum_output, b.quorum_worker
             FROM batches b JOIN studies s ON s.id = b.study_id
             LEFT JOIN workers w ON w.id = b.worker
             WHERE b.id = ?1",
        )?
        .query_row([batch_id], |r| {
            let worker: Option<String> = r.get(9)?;
            let holder = match worker {
                Some(worker) => Some(Holder {
                    study_id: r.get(4)?,
                    definition: r.get(5)?,
                    spec: read_spec(r, 6)?,
                    worker,
                    batches_done: r.get::<_, i64>(10)?.max(0) as u64,
                    quarantined: r.get(11)?,
                    unreplicated: r.get::<_, i64>(12)?.max(0) as u64,
                }),
                None => None,
            };
            Ok((
                r.get(0)?,
                r.get(1)?,
                r.get(2)?,
                r.get(3)?,
                holder,
                r.get(13)?,
                r.get(14)?,
            ))
        })
        .optional()?
        .ok_or(QueueError::NoBatch(batch_id))?;
    if let Some(secret) = secret {
        check_secret(stored.as_deref(), batch_id, secret)?;
    }
    let live = state == BatchState::Leased && current == attempt && expires >= Some(now);
    let pending = match (quorum_output, quorum_worker) {
        (Some(bytes), Some(worker)) => holder.as_ref().map(|h| {
            (
                BatchOutput {
                    batch: h.spec,
                    values: decode_values(&bytes),
                },
                worker,
            )
        }),
        _ => None,
    };
    Ok(HandInRead {
        holder: holder.filter(|_| live),
        pending,
    })
}

/// Why `worker` is quarantined, if it is.
pub fn quarantine_reason(conn: &Connection, worker: &str) -> Result<Option<String>, QueueError> {
    Ok(conn
        .prepare_cached("SELECT quarantine_reason FROM workers WHERE id = ?1")?
        .query_row([worker], |r| r.get(0))
        .optional()?
        .flatten())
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
    // A result it handed in and that waits for the quorum is dropped: the batch is computed
    // again, by two other workers.
    conn.prepare_cached(
        "UPDATE batches SET quorum_output = NULL, quorum_worker = NULL WHERE quorum_worker = ?1",
    )?
    .execute([worker])?;
    Ok(requeued)
}
