//! Claims: leasing the next batch to a worker, fair across studies (a round robin) and in
//! order within one; and the claims of a request for many worker names (an exchange), which
//! reuse what the first one learnt when a crowd shares one study (docs/service.md §6).

use super::codec::{parse_id, read_spec, BatchState};
use super::error::QueueError;
use super::item::item;
use super::secrets::new_secret;
use super::workers::{quarantine_reason, touch_worker};
use crate::settings::Leasing;
use rusqlite::{params, Connection, OptionalExtension};
use std::collections::VecDeque;
use uuid::Uuid;
use vbi_shared::api::{LeaseSecret, StudyState};
use vbi_shared::batch::BatchSpec;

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

/// The study a claim chose.
#[derive(Debug, Clone)]
struct Chosen {
    id: String,
    definition: String,
    /// Already where the round robin would put it: running, started, and last alone (no
    /// other study at or after its place). Then it was the only study with work for anyone
    /// who may take any queued batch (any other would come before it).
    in_place: bool,
}

/// A queued batch as a claim takes it: its id, rows and last attempt.
type Queued = (i64, BatchSpec, u32);

/// Leases the next batch to `worker`: from the study with queued work claimed from least
/// recently, its first queued batch. `None` when there is no work.
pub fn claim(
    conn: &Connection,
    worker: &str,
    now: i64,
    leasing: Leasing,
) -> Result<Option<Claimed>, QueueError> {
    Ok(claim_choosing(conn, worker, now, leasing)?.map(|(claimed, _)| claimed))
}

/// [`claim`], also returning the study it chose.
fn claim_choosing(
    conn: &Connection,
    worker: &str,
    now: i64,
    leasing: Leasing,
) -> Result<Option<(Claimed, Chosen)>, QueueError> {
    let Some(study) = choose_study(conn, worker)? else {
        return Ok(None);
    };
    check_held(conn, worker, leasing)?;
    touch_worker(conn, worker, now)?;
    let next: Queued = conn
        .prepare_cached(
            "SELECT id, phase_set, row_start, row_end, attempt FROM batches
             WHERE study_id = ?1 AND state = ?2
               AND (quorum_worker IS NULL OR quorum_worker != ?3)
             ORDER BY seq LIMIT 1",
        )?
        .query_row(params![study.id, BatchState::Queued, worker], |r| {
            Ok((r.get(0)?, read_spec(r, 1)?, r.get(4)?))
        })?;
    let claimed = lease(conn, worker, &study, next, now, leasing)?;
    Ok(Some((claimed, study)))
}

/// The study a claim by `worker` takes from: of the pending and running studies with a queued
/// batch `worker` may take (not one it handed in for the quorum), the first in round-robin
/// order.
fn choose_study(conn: &Connection, worker: &str) -> Result<Option<Chosen>, QueueError> {
    // One index-ordered seek per claimable state, the earlier in round-robin order winning:
    // neither an `IN` list nor an `ORDER BY` sort, which SQLite builds in a temporary b-tree
    // on every lease (docs/service.md §6).
    let mut study: Option<(i64, Chosen)> = None;
    for state in [StudyState::Pending, StudyState::Running] {
        let found: Option<(i64, Chosen)> = conn
            .prepare_cached(
                "SELECT s.claim_order, s.id, s.definition,
                        s.state = ?4 AND s.started_at IS NOT NULL
                        AND NOT EXISTS (SELECT 1 FROM studies o
                                        WHERE o.claim_order >= s.claim_order AND o.id != s.id)
                 FROM studies s
                 WHERE s.state = ?1
                   AND EXISTS (SELECT 1 FROM batches b WHERE b.study_id = s.id AND b.state = ?2
                               AND (b.quorum_worker IS NULL OR b.quorum_worker != ?3))
                 ORDER BY s.claim_order, s.id LIMIT 1",
            )?
            .query_row(
                params![
                    state.as_str(),
                    BatchState::Queued,
                    worker,
                    StudyState::Running.as_str()
                ],
                |r| {
                    Ok((
                        r.get(0)?,
                        Chosen {
                            id: r.get(1)?,
                            definition: r.get(2)?,
                            in_place: r.get(3)?,
                        },
                    ))
                },
            )
            .optional()?;
        study = match (study, found) {
            (Some(a), Some(b)) => Some(if (b.0, &b.1.id) < (a.0, &a.1.id) {
                b
            } else {
                a
            }),
            (a, b) => a.or(b),
        };
    }
    Ok(study.map(|(_, chosen)| chosen))
}

/// Refuses a claim by a worker that holds its most leases already.
fn check_held(conn: &Connection, worker: &str, leasing: Leasing) -> Result<(), QueueError> {
    let held: i64 = conn
        .prepare_cached("SELECT COUNT(*) FROM batches WHERE state = ?2 AND worker = ?1")?
        .query_row(params![worker, BatchState::Leased], |r| r.get(0))?;
    if held >= i64::from(leasing.max_leases_per_worker) {
        return Err(QueueError::TooManyLeases {
            worker: worker.to_string(),
            most: leasing.max_leases_per_worker,
        });
    }
    Ok(())
}

/// Leases `next` of `study` to `worker` (whose record is touched already): a new attempt and
/// secret, and the study moved last in the round robin.
fn lease(
    conn: &Connection,
    worker: &str,
    study: &Chosen,
    next: Queued,
    now: i64,
    leasing: Leasing,
) -> Result<Claimed, QueueError> {
    let (batch_id, spec, attempt) = next;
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
        leasing.expiry(now, now),
        BatchState::Leased,
        secret.as_str(),
        now
    ])?;
    // Round robin: the study goes last. Left as it is when it already is last alone, running
    // and started (a crowd on one study): the order is the same, and neither the study's row
    // (with its definition) is rewritten nor an UPDATE run on every lease (docs/service.md §6).
    if !study.in_place {
        conn.prepare_cached(
            "UPDATE studies SET claim_order = (SELECT MAX(claim_order) FROM studies) + 1,
                                state = ?3, started_at = COALESCE(started_at, ?2)
             WHERE id = ?1",
        )?
        .execute(params![study.id, now, StudyState::Running.as_str()])?;
    }
    Ok(Claimed {
        batch_id,
        study_id: parse_id(&study.id)?,
        attempt,
        secret,
        spec,
        definition: study.definition.clone(),
    })
}

/// Leases the next batch to `worker` as [`claim`] does, unless the worker is quarantined:
/// `Err(reason)` then, with nothing written. The quarantine is read in the claim's own
/// transaction, so a lease request costs one request to the store.
pub fn claim_unless_quarantined(
    conn: &Connection,
    worker: &str,
    now: i64,
    leasing: Leasing,
) -> Result<Result<Option<Claimed>, String>, QueueError> {
    match quarantine_reason(conn, worker)? {
        Some(reason) => Ok(Err(reason)),
        None => claim(conn, worker, now, leasing).map(Ok),
    }
}

/// The claims of a request for many names, each name's claim and its refusal (a quarantine's
/// reason, or the queue's).
pub type Claims = Vec<(String, Result<Result<Option<Claimed>, String>, QueueError>)>;

/// What the claims of one request learnt: the study that alone has work for any name that
/// holds no batch for the quorum, and its next queued batches in order.
struct Crowd {
    study: Chosen,
    queued: VecDeque<Queued>,
}

/// Claims for each of `names` in turn (distinct names), each an item of the request
/// (`queue::item`) and each exactly what [`claim_unless_quarantined`] would give it in that
/// order, in fewer statements when a crowd shares one study: once a claim finds its study in
/// place (running, last alone), that study is the only one with work for a name that has no
/// queued batch held for the quorum (nothing else changes the queue during the request), so
/// such names take its next queued batches, read once for all of them, without choosing a
/// study or seeking a batch each (docs/service.md §6).
pub fn claim_many(
    conn: &Connection,
    names: Vec<String>,
    now: i64,
    leasing: Leasing,
) -> Result<Claims, QueueError> {
    let mut crowd: Option<Crowd> = None;
    // No batch is queued anywhere: a claim by a name with no batch of its own held for the
    // quorum (which may take any queued batch) found none. Then no later name finds one,
    // and the long polls a requeued batch wakes cost a seek or two a name, not a claim each.
    let mut dry = false;
    let mut claims = Vec::with_capacity(names.len());
    for (i, name) in names.iter().enumerate() {
        let left = names.len() - i;
        let claim = item(conn, |c| {
            if let Some(reason) = quarantine_reason(c, name)? {
                return Ok(Err(reason));
            }
            if dry {
                return Ok(Ok(None));
            }
            let holds = holds_for_quorum(c, name)?;
            if let (Some(crowd), false) = (crowd.as_mut(), holds) {
                let claimed = claim_in(c, crowd, name, left, now, leasing)?;
                dry = claimed.is_none();
                return Ok(Ok(claimed));
            }
            // Any other claim may take a batch from the middle of the queue: what the crowd
            // read is read again.
            crowd = None;
            let Some((claimed, study)) = claim_choosing(c, name, now, leasing)? else {
                dry = !holds;
                return Ok(Ok(None));
            };
            if study.in_place && !holds {
                crowd = Some(Crowd {
                    study,
                    queued: VecDeque::new(),
                });
            }
            Ok(Ok(Some(claimed)))
        })?;
        claims.push((name.clone(), claim));
    }
    Ok(claims)
}

/// A claim by `name` (no quorum batch of its own queued) from the crowd's study: its next
/// queued batch, the next `left` read when none is left. `None` when the study has no queued
/// batch: then no study has work for the name.
fn claim_in(
    conn: &Connection,
    crowd: &mut Crowd,
    name: &str,
    left: usize,
    now: i64,
    leasing: Leasing,
) -> Result<Option<Claimed>, QueueError> {
    if crowd.queued.is_empty() {
        let queued = conn
            .prepare_cached(
                "SELECT id, phase_set, row_start, row_end, attempt FROM batches
                 WHERE study_id = ?1 AND state = ?2 ORDER BY seq LIMIT ?3",
            )?
            .query_map(
                params![crowd.study.id, BatchState::Queued, left as i64],
                |r| Ok((r.get(0)?, read_spec(r, 1)?, r.get(4)?)),
            )?
            .collect::<Result<VecDeque<Queued>, _>>()?;
        crowd.queued = queued;
    }
    let Some(&next) = crowd.queued.front() else {
        return Ok(None);
    };
    check_held(conn, name, leasing)?;
    touch_worker(conn, name, now)?;
    crowd.queued.pop_front();
    lease(conn, name, &crowd.study, next, now, leasing).map(Some)
}

/// Whether a batch `name` handed in for the quorum is queued: such a batch is not the name's
/// to take, so its claims see another queue than everyone's.
fn holds_for_quorum(conn: &Connection, name: &str) -> Result<bool, QueueError> {
    Ok(conn
        .prepare_cached(
            "SELECT EXISTS (SELECT 1 FROM batches WHERE quorum_worker = ?1 AND state = ?2)",
        )?
        .query_row(params![name, BatchState::Queued], |r| r.get(0))?)
}
