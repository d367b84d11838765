//! The read side: studies, their progress and their outputs as the API shows them, the workers
//! seen and the counts of `/metrics`, read on a reader connection (one snapshot per request).

use super::codec::{checksum, decode_values, parse_id, parse_study_state, read_spec, BatchState};
use super::error::QueueError;
use super::studies::parse_check;
use crate::metrics::{Gauges, Scrape};
use crate::store::StoreError;
use crate::time::rfc3339;
use rusqlite::{params, Connection, OptionalExtension, Row};
use uuid::Uuid;
use vbi_shared::api::{
    BatchCounts, Progress, StudyList, StudyState, StudyStatus, WorkerList, WorkerStatus,
};
use vbi_shared::batch::BatchOutput;
use vbi_shared::convergence::StudyConvergence;

/// The window over which rates are measured (ms).
const RATE_WINDOW_MS: i64 = 60_000;

const STUDY_COLUMNS: &str = "id, name, state, error, definition, runs_total, created_at, \
                             started_at, finished_at, convergence, target";

/// One study's status.
pub fn study(conn: &Connection, id: Uuid, now: i64) -> Result<StudyStatus, QueueError> {
    let sql = format!("SELECT {STUDY_COLUMNS} FROM studies WHERE id = ?1");
    let status = conn
        .prepare_cached(&sql)?
        .query_row([id.to_string()], |r| Ok(study_row(r)))
        .optional()?
        .ok_or(QueueError::NoStudy(id))??;
    Ok(with_progress(conn, status, now)?.status)
}

/// A page of studies, newest first, optionally of one state, after the id `after`.
pub fn list(
    conn: &Connection,
    state: Option<StudyState>,
    after: Option<Uuid>,
    limit: usize,
    now: i64,
) -> Result<StudyList, QueueError> {
    let sql = format!(
        "SELECT {STUDY_COLUMNS} FROM studies
         WHERE (?1 IS NULL OR state = ?1) AND (?2 IS NULL OR id < ?2)
         ORDER BY id DESC LIMIT ?3"
    );
    let rows: Vec<Result<Partial, QueueError>> = conn
        .prepare_cached(&sql)?
        .query_map(
            params![
                state.map(StudyState::as_str),
                after.map(|a| a.to_string()),
                limit as i64 + 1
            ],
            |r| Ok(study_row(r)),
        )?
        .collect::<Result<_, _>>()?;
    let mut studies = Vec::new();
    for row in rows.into_iter().take(limit) {
        studies.push(with_progress(conn, row?, now)?);
    }
    let more: i64 = conn
        .prepare_cached(
            "SELECT COUNT(*) FROM studies WHERE (?1 IS NULL OR state = ?1) AND id < ?2",
        )?
        .query_row(
            params![
                state.map(StudyState::as_str),
                studies.last().map(|s| s.status.id.to_string())
            ],
            |r| r.get(0),
        )?;
    let next_page_token = match studies.last() {
        Some(last) if more > 0 && studies.len() == limit => Some(last.status.id.to_string()),
        _ => None,
    };
    Ok(StudyList {
        studies: studies.into_iter().map(|s| s.status).collect(),
        next_page_token,
    })
}

/// A study row before its progress is counted.
struct Partial {
    status: StudyStatus,
    started_at: Option<i64>,
}

fn study_row(r: &Row<'_>) -> Result<Partial, QueueError> {
    let id: String = r.get(0)?;
    let state: String = r.get(2)?;
    let definition: String = r.get(4)?;
    let runs_total: i64 = r.get(5)?;
    let created_at: i64 = r.get(6)?;
    let started_at: Option<i64> = r.get(7)?;
    let finished_at: Option<i64> = r.get(8)?;
    let convergence: Option<String> = r.get(9)?;
    let target: Option<String> = r.get(10)?;
    Ok(Partial {
        status: StudyStatus {
            id: parse_id(&id)?,
            name: r.get(1)?,
            state: parse_study_state(&state)?,
            progress: Progress {
                batches: BatchCounts::default(),
                runs_done: 0,
                runs_cancelled: 0,
                runs_total: runs_total as u64,
                percent: 0.0,
                runs_per_second: 0.0,
                eta_seconds: None,
                active_workers: 0,
            },
            created_at: rfc3339(created_at),
            started_at: started_at.map(rfc3339),
            finished_at: finished_at.map(rfc3339),
            error: r.get(3)?,
            convergence: match convergence {
                Some(text) => parse_check(&text)?,
                None => StudyConvergence::Pending,
            },
            target: target
                .map(|t| serde_json::from_str(&t))
                .transpose()
                .map_err(|e| StoreError::Corrupt(format!("unreadable target progress: {e}")))?,
            definition: serde_json::from_str(&definition).unwrap_or(serde_json::Value::Null),
        },
        started_at,
    })
}

/// A study's batches and runs by state. TOTAL, not SUM: a float that cannot overflow, whatever
/// the rows hold. Read from the index `batches_queued` alone, not every batch's row
/// (docs/service.md §6).
const PROGRESS: &str =
    "SELECT state, COUNT(*), TOTAL(runs_done) FROM batches WHERE study_id = ?1 GROUP BY state";

/// A study's definition, stored results and check, and the version of its done batches (their
/// count and latest commit, both read from the index `batches_queued` alone).
const RESULTS_HEAD: &str = "SELECT s.definition, s.results, s.convergence,
        (SELECT COUNT(*) FROM batches b WHERE b.study_id = s.id AND b.state = ?2),
        (SELECT COALESCE(MAX(b.finished_at), 0) FROM batches b
         WHERE b.study_id = s.id AND b.state = ?2)
 FROM studies s WHERE s.id = ?1";

fn with_progress(conn: &Connection, mut p: Partial, now: i64) -> Result<Partial, QueueError> {
    let id = p.status.id.to_string();
    let progress = &mut p.status.progress;
    let mut counts = conn.prepare_cached(PROGRESS)?;
    let mut rows = counts.query([&id])?;
    while let Some(r) = rows.next()? {
        let state: BatchState = r.get(0)?;
        let n: i64 = r.get(1)?;
        // Saturating casts: negative or huge stored counts cannot wrap.
        let runs = r.get::<_, f64>(2)?.max(0.0) as u64;
        let n = n as u64;
        let batches = &mut progress.batches;
        match state {
            BatchState::Queued => batches.queued = n,
            BatchState::Leased => batches.leased = n,
            BatchState::Done => batches.done = n,
            BatchState::Failed => batches.failed = n,
            BatchState::Cancelled => batches.cancelled = n,
        }
        if matches!(
            state,
            BatchState::Done | BatchState::Leased | BatchState::Cancelled
        ) {
            progress.runs_done = progress.runs_done.saturating_add(runs);
        }
        if state == BatchState::Cancelled {
            progress.runs_cancelled = runs;
        }
    }
    progress.runs_done = progress.runs_done.min(progress.runs_total);
    progress.runs_cancelled = progress.runs_cancelled.min(progress.runs_done);
    let workers: i64 = conn
        .prepare_cached(
            "SELECT COUNT(DISTINCT worker) FROM batches WHERE study_id = ?1 AND state = ?2",
        )?
        .query_row(params![id, BatchState::Leased], |r| r.get(0))?;
    progress.active_workers = workers as u64;
    if progress.runs_total > 0 {
        let percent = 100.0 * progress.runs_done as f64 / progress.runs_total as f64;
        progress.percent = (percent * 10.0).round() / 10.0;
    }
    let since = match p.started_at {
        Some(start) => (now - RATE_WINDOW_MS).max(start),
        None => now,
    };
    let rate = recent_rate(conn, &id, since, now)?;
    progress.runs_per_second = (rate * 10.0).round() / 10.0;
    let open = matches!(p.status.state, StudyState::Pending | StudyState::Running);
    if rate > 0.0 && open {
        let left = progress.runs_total.saturating_sub(progress.runs_done) as f64;
        progress.eta_seconds = Some((left / rate).round());
    }
    Ok(p)
}

/// Runs per second of a study over `[since, now]` (Unix ms): each done batch's runs spread
/// evenly over its lease (claim to commit), each leased batch's reported runs over its lease so
/// far, and the part of each inside the window counted. The rate thus moves smoothly from the
/// first heartbeat, instead of jumping by a whole batch at each commit.
fn recent_rate(conn: &Connection, id: &str, since: i64, now: i64) -> Result<f64, QueueError> {
    if now <= since {
        return Ok(0.0);
    }
    let mut runs = 0.0;
    let mut statement = conn.prepare_cached(
        "SELECT b.leased_at, COALESCE(b.finished_at, ?4), b.runs_done,
                (b.row_end - b.row_start) * s.runs_per_row, b.state
         FROM batches b JOIN studies s ON s.id = b.study_id
         WHERE b.study_id = ?1 AND b.leased_at IS NOT NULL
           AND (b.state = ?3 OR (b.state = ?2 AND b.finished_at >= ?5))",
    )?;
    let mut rows = statement.query(params![
        id,
        BatchState::Done,
        BatchState::Leased,
        now,
        since
    ])?;
    while let Some(r) = rows.next()? {
        let (start, end): (i64, i64) = (r.get(0)?, r.get(1)?);
        let state: BatchState = r.get(4)?;
        let done = if state == BatchState::Done {
            r.get::<_, i64>(3)?
        } else {
            r.get::<_, i64>(2)?
        };
        let overlap = (end.min(now) - start.max(since)).max(0) as f64;
        let length = (end - start).max(1) as f64;
        runs += done.max(0) as f64 * (overlap / length).min(1.0);
    }
    Ok(runs * 1000.0 / (now - since) as f64)
}

/// What the done batches of a study look like: their number and the latest commit (Unix ms),
/// and whether its convergence check has run; partial results are cached per version
/// (docs/service.md §3.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Version {
    /// Done batches.
    pub done: i64,
    /// When the last of them was committed (Unix ms; 0 when none is).
    pub last_commit: i64,
    /// Whether the study's convergence check has run (the document carries it).
    pub checked: bool,
}

/// What `GET …/results` reads first: the definition, the stored results (once succeeded) and
/// the version of the done batches, without their outputs.
#[derive(Debug, Clone)]
pub struct ResultsHead {
    /// The definition as submitted (JSON text).
    pub definition: String,
    /// The stored final results (JSON text), once succeeded.
    pub results: Option<String>,
    /// The stored convergence check (JSON text), once it has run.
    pub convergence: Option<String>,
    /// The done batches' count and latest commit.
    pub version: Version,
}

/// Reads a study's [`ResultsHead`] (404 for no such study).
pub fn results_head(conn: &Connection, id: Uuid) -> Result<ResultsHead, QueueError> {
    conn.prepare_cached(RESULTS_HEAD)?
        .query_row(params![id.to_string(), BatchState::Done], |r| {
            Ok(ResultsHead {
                definition: r.get(0)?,
                results: r.get(1)?,
                convergence: r.get(2)?,
                version: Version {
                    done: r.get(3)?,
                    last_commit: r.get(4)?,
                    checked: r.get::<_, Option<String>>(2)?.is_some(),
                },
            })
        })
        .optional()?
        .ok_or(QueueError::NoStudy(id))
}

/// The outputs of every done batch of a study, in plan order.
pub fn outputs(conn: &Connection, id: Uuid) -> Result<Vec<BatchOutput>, QueueError> {
    done_outputs(conn, id, None)
}

/// The outputs of the done batches of a study, of phase set `phase_set` only when given, in
/// plan order.
fn done_outputs(
    conn: &Connection,
    id: Uuid,
    phase_set: Option<u32>,
) -> Result<Vec<BatchOutput>, QueueError> {
    let outputs = conn
        .prepare_cached(
            "SELECT phase_set, row_start, row_end, output, output_checksum, id FROM batches
             WHERE study_id = ?1 AND state = ?2 AND (?3 IS NULL OR phase_set = ?3) ORDER BY seq",
        )?
        .query_map(params![id.to_string(), BatchState::Done, phase_set], |r| {
            let bytes: Vec<u8> = r.get(3)?;
            let sum: Option<i64> = r.get(4)?;
            let batch: i64 = r.get(5)?;
            Ok((read_spec(r, 0)?, bytes, sum, batch))
        })?
        .map(|row| {
            let (spec, bytes, sum, batch) = row?;
            // Every read of an output checks it against the checksum stored with it
            // (docs/service.md §3.8): a damaged page is refused, never served or aggregated.
            if bytes.len() % 8 != 0 || sum.is_some_and(|s| s != checksum(&bytes)) {
                return Err(QueueError::Store(StoreError::Damaged(format!(
                    "the stored output of batch {batch} (phase set {}, rows {}..{}) fails its \
                     checksum; restore the database from a backup",
                    spec.phase_set, spec.row_start, spec.row_end
                ))));
            }
            Ok(BatchOutput {
                batch: spec,
                values: decode_values(&bytes),
            })
        })
        .collect::<Result<_, QueueError>>()?;
    Ok(outputs)
}

/// Where a page of workers starts: after the worker last seen at `last_seen` named `id` (the
/// last of the previous page), in the listing's order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WorkerCursor {
    /// Its last contact (Unix ms).
    pub last_seen: i64,
    /// Its name.
    pub id: String,
}

impl WorkerCursor {
    /// The cursor a `next_page_token` names; `None` when it names none.
    pub fn parse(token: &str) -> Option<WorkerCursor> {
        let (seen, id) = token.split_once(':')?;
        Some(WorkerCursor {
            last_seen: seen.parse().ok()?,
            id: id.to_string(),
        })
    }

    /// Its `next_page_token`.
    fn token(&self) -> String {
        format!("{}:{}", self.last_seen, self.id)
    }
}

/// A page of the workers seen, most recently seen first (ties by name), at most `limit`,
/// after `after`; with the token of the next page when there is one.
pub fn workers(
    conn: &Connection,
    now: i64,
    after: Option<&WorkerCursor>,
    limit: usize,
) -> Result<WorkerList, QueueError> {
    let (seen, id) = after.map_or((None, None), |c| (Some(c.last_seen), Some(c.id.as_str())));
    let mut rows: Vec<(i64, WorkerStatus)> = conn
        .prepare_cached(
            "SELECT w.id, w.last_seen, w.batches_done, w.quarantine_reason,
                    (SELECT COALESCE(SUM((b.row_end - b.row_start) * s.runs_per_row), 0)
                     FROM batches b JOIN studies s ON s.id = b.study_id
                     WHERE b.worker = w.id AND b.state = ?2 AND b.finished_at >= ?1)
             FROM workers w
             WHERE ?3 IS NULL OR w.last_seen < ?3 OR (w.last_seen = ?3 AND w.id > ?4)
             ORDER BY w.last_seen DESC, w.id LIMIT ?5",
        )?
        .query_map(
            params![
                now - RATE_WINDOW_MS,
                BatchState::Done,
                seen,
                id,
                limit as i64 + 1
            ],
            |r| {
                let last_seen: i64 = r.get(1)?;
                let batches_done: i64 = r.get(2)?;
                let quarantined: Option<String> = r.get(3)?;
                let recent_runs: i64 = r.get(4)?;
                Ok((
                    last_seen,
                    WorkerStatus {
                        worker: r.get(0)?,
                        last_seen: rfc3339(last_seen),
                        batches_done: batches_done as u64,
                        runs_per_second: recent_runs as f64 * 1000.0 / RATE_WINDOW_MS as f64,
                        quarantined,
                    },
                ))
            },
        )?
        .collect::<Result<_, _>>()?;
    let next_page_token = (rows.len() > limit).then(|| {
        rows.truncate(limit);
        let (last_seen, last) = rows.last().expect("a page of at least one worker");
        WorkerCursor {
            last_seen: *last_seen,
            id: last.worker.clone(),
        }
        .token()
    });
    Ok(WorkerList {
        workers: rows.into_iter().map(|(_, w)| w).collect(),
        next_page_token,
    })
}

/// What `/metrics` reads from the database: the gauges, the quarantined workers and the runs
/// committed.
pub fn scrape(conn: &Connection, now: i64) -> Result<Scrape, QueueError> {
    let quarantined: i64 = conn.query_row(
        "SELECT COUNT(*) FROM workers WHERE quarantined_at IS NOT NULL",
        [],
        |r| r.get(0),
    )?;
    // TOTAL, a float that cannot overflow; the cast saturates.
    let runs_done = conn
        .prepare_cached("SELECT TOTAL(runs_done) FROM batches WHERE state = ?1")?
        .query_row([BatchState::Done], |r| r.get::<_, f64>(0))?
        .max(0.0) as i64;
    Ok(Scrape {
        gauges: gauges(conn, now)?,
        quarantined,
        runs_done,
    })
}

/// Counts for `/metrics`: studies by state, batches by state, workers seen in the window.
fn gauges(conn: &Connection, now: i64) -> Result<Gauges, QueueError> {
    let by_state = |sql: &str| -> Result<Vec<(String, i64)>, QueueError> {
        Ok(conn
            .prepare_cached(sql)?
            .query_map([], |r| Ok((r.get(0)?, r.get(1)?)))?
            .collect::<Result<_, _>>()?)
    };
    Ok(Gauges {
        studies: by_state("SELECT state, COUNT(*) FROM studies GROUP BY state")?,
        batches: by_state("SELECT state, COUNT(*) FROM batches GROUP BY state")?,
        workers_recent: conn
            .prepare_cached("SELECT COUNT(*) FROM workers WHERE last_seen >= ?1")?
            .query_row([now - RATE_WINDOW_MS], |r| r.get(0))?,
    })
}

/// How many workers not quarantined, other than this process's embedded ones (named
/// `embedded_prefix…`), were seen at `since` or later: the HTTP part of the crowd a study is
/// sized for (docs/service.md §6.1).
pub fn active_workers(
    conn: &Connection,
    since: i64,
    embedded_prefix: &str,
) -> Result<u32, QueueError> {
    let count: i64 = conn
        .prepare_cached(
            "SELECT COUNT(*) FROM workers
             WHERE last_seen >= ?1 AND quarantined_at IS NULL AND substr(id, 1, ?3) != ?2",
        )?
        .query_row(
            params![since, embedded_prefix, embedded_prefix.len() as i64],
            |r| r.get(0),
        )?;
    Ok(u32::try_from(count).unwrap_or(u32::MAX))
}

/// The outputs of the done batches of phase set `r` of a study, in plan order.
pub fn phase_set_outputs(
    conn: &Connection,
    id: Uuid,
    r: u32,
) -> Result<Vec<BatchOutput>, QueueError> {
    done_outputs(conn, id, Some(r))
}

/// How many phase sets of study `id` have a done batch, and the first of them: what an
/// export's size is estimated from, without reading the others' outputs.
pub fn phase_sets_done(conn: &Connection, id: Uuid) -> Result<(u64, Option<u32>), QueueError> {
    Ok(conn
        .prepare_cached(
            "SELECT COUNT(DISTINCT phase_set), MIN(phase_set) FROM batches
             WHERE study_id = ?1 AND state = ?2",
        )?
        .query_row(params![id.to_string(), BatchState::Done], |r| {
            Ok((r.get::<_, i64>(0)? as u64, r.get(1)?))
        })?)
}

/// A study's definition (JSON text) (404 for no such study).
pub fn definition(conn: &Connection, id: Uuid) -> Result<String, QueueError> {
    conn.prepare_cached("SELECT definition FROM studies WHERE id = ?1")?
        .query_row([id.to_string()], |r| r.get(0))
        .optional()?
        .ok_or(QueueError::NoStudy(id))
}

/// A study's definition (JSON text) and the outputs of its done batches.
pub fn design(conn: &Connection, id: Uuid) -> Result<(String, Vec<BatchOutput>), QueueError> {
    let definition: String = conn
        .prepare_cached("SELECT definition FROM studies WHERE id = ?1")?
        .query_row([id.to_string()], |r| r.get(0))
        .optional()?
        .ok_or(QueueError::NoStudy(id))?;
    Ok((definition, outputs(conn, id)?))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::queue::{cancel, claim, commit_result, heartbeat, release, submit, NewStudy};
    use crate::settings::Leasing;
    use crate::store::memory;
    use vbi_shared::batch::BatchSpec;

    const LEASING: Leasing = Leasing::with(60_000, 3);

    /// SQLite's plan for `sql` (of `params` parameters), one line a step.
    fn plan(conn: &Connection, sql: &str, params: usize) -> Vec<String> {
        let nulls = vec![rusqlite::types::Null; params];
        conn.prepare(&format!("EXPLAIN QUERY PLAN {sql}"))
            .unwrap()
            .query_map(rusqlite::params_from_iter(nulls), |r| r.get(3))
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap()
    }

    #[test]
    fn a_reads_progress_and_version_come_from_the_index_alone() {
        let conn = memory();
        let progress = plan(&conn, PROGRESS, 1);
        assert_eq!(
            progress,
            ["SEARCH batches USING COVERING INDEX batches_queued (study_id=?)"]
        );
        let head = plan(&conn, RESULTS_HEAD, 2);
        let batches: Vec<&String> = head.iter().filter(|s| s.contains(" b ")).collect();
        assert_eq!(batches.len(), 2, "{head:?}");
        for step in batches {
            assert_eq!(
                step,
                "SEARCH b USING COVERING INDEX batches_queued (study_id=? AND state=?)"
            );
        }
    }

    /// Four batches of 2 rows of 5 runs: 40 runs.
    fn four_batches() -> NewStudy {
        NewStudy {
            id: Uuid::now_v7(),
            name: "t".into(),
            definition: r#"{"name":"t"}"#.into(),
            runs_per_row: 5,
            values_per_row: 5,
            runs_total: 40,
            idempotency_key: None,
            batches: (0..4)
                .map(|i| BatchSpec {
                    phase_set: 0,
                    row_start: 2 * i,
                    row_end: 2 * i + 2,
                })
                .collect(),
        }
    }

    #[test]
    fn the_rate_spreads_each_batch_over_its_lease_and_a_cancel_keeps_the_runs_done() {
        let conn = memory();
        let s = four_batches();
        submit(&conn, &s, 0).unwrap();
        let first = claim(&conn, "w", 0, LEASING).unwrap().unwrap();
        let secret = first.secret.as_str().to_string();
        heartbeat(
            &conn,
            first.batch_id,
            first.attempt,
            &secret,
            4,
            1_000,
            LEASING,
        )
        .unwrap();
        // 4 runs in the first second: 4 runs/s, 36 left, 9 s to go, from the first heartbeat.
        let p = study(&conn, s.id, 1_000).unwrap().progress;
        assert_eq!(
            (p.runs_done, p.runs_per_second, p.eta_seconds),
            (4, 4.0, Some(9.0))
        );
        assert_eq!(p.percent, 10.0);
        let out = BatchOutput {
            batch: first.spec,
            values: vec![1.0; 10],
        };
        commit_result(&conn, first.batch_id, first.attempt, &secret, &out, 2_000).unwrap();
        let second = claim(&conn, "w", 2_000, LEASING).unwrap().unwrap();
        let secret = second.secret.as_str().to_string();
        heartbeat(
            &conn,
            second.batch_id,
            second.attempt,
            &secret,
            5,
            3_000,
            LEASING,
        )
        .unwrap();
        // 10 runs over [0, 2] s and 5 over [2, 3] s: 15 runs in 3 s.
        let p = study(&conn, s.id, 3_000).unwrap().progress;
        assert_eq!((p.runs_done, p.runs_per_second), (15, 5.0));
        assert_eq!((p.percent, p.eta_seconds), (37.5, Some(5.0)));
        cancel(&conn, s.id, 3_000).unwrap();
        release(&conn, second.batch_id, second.attempt, &secret, 3_500).unwrap();
        let status = study(&conn, s.id, 3_500).unwrap();
        assert_eq!(status.state, StudyState::Cancelled);
        let p = status.progress;
        // The runs done before the cancel stay counted, as cancelled work; no ETA any more.
        assert_eq!(
            (p.runs_done, p.runs_cancelled, p.eta_seconds),
            (15, 5, None)
        );
    }
}
