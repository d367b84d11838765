//! The convergence check of every accepted study (docs/physics.md §8), run by the server off the
//! request path: a background task takes the unfinished studies not yet checked, oldest first,
//! checks each one's pilot runs on one blocking thread and stores the report, which the study's
//! status shows at once and its results carry.
//!
//! The cost is bounded and reported: one check at a time (at most one core, whatever is
//! submitted), each at most the pilot rows of the study times the refinements (its `runs`),
//! every run within the document's own bounds. The report is the one `vbi-worker study` prints,
//! because both call [`StudyConvergence::of_study`] on the same document.

use crate::queue::QueueError;
use crate::state::AppState;
use crate::store::StoreError;
use rusqlite::{params, Connection, OptionalExtension};
use std::time::{Duration, Instant};
use uuid::Uuid;
use vbi_shared::api::StudyState;
use vbi_shared::convergence::StudyConvergence;

/// Studies read per round (the rest wait for the next round).
const ROUND: usize = 16;

/// Checks studies as they are submitted, and every few seconds in case a notification was lost
/// (e.g. studies accepted before a restart); returns at shutdown.
pub(crate) async fn run(state: AppState) {
    while state.events.wait_for_check(Duration::from_secs(5)).await {
        let waiting = match state.store.readers.read(unchecked).await {
            Ok(waiting) => waiting,
            Err(e) => {
                tracing::error!(error = %e, "listing studies to check failed");
                continue;
            }
        };
        for (id, definition) in waiting {
            if state.events.stopping() {
                return;
            }
            let started = Instant::now();
            // A panic is a bug, but stored as such: the study is not checked again and again.
            let convergence = tokio::task::spawn_blocking(move || check(&definition))
                .await
                .unwrap_or_else(|e| StudyConvergence::NotChecked {
                    reason: format!("the check failed: {e}"),
                });
            log(id, &convergence, started.elapsed());
            let text = match serde_json::to_string(&convergence) {
                Ok(text) => text,
                Err(e) => {
                    tracing::error!(study = %id, error = %e, "the check does not serialise");
                    continue;
                }
            };
            match state.store.writer.write(move |c| store(c, id, &text)).await {
                Ok(()) => {}
                Err(QueueError::Store(StoreError::Closed)) => return,
                Err(e) => tracing::error!(study = %id, error = %e, "storing the check failed"),
            }
        }
    }
}

/// The check of a stored definition (JSON text).
pub(crate) fn check(definition: &str) -> StudyConvergence {
    match vbi_shared::validation::parse_json(definition) {
        Ok(document) => StudyConvergence::of_study(&document),
        Err(e) => StudyConvergence::NotChecked {
            reason: e.to_string(),
        },
    }
}

fn log(id: Uuid, convergence: &StudyConvergence, took: Duration) {
    let seconds = took.as_secs_f64();
    match convergence {
        StudyConvergence::Checked(r) if r.converged => {
            tracing::info!(study = %id, runs = r.runs, seconds, "every output converged")
        }
        StudyConvergence::Checked(r) => {
            for w in &r.warnings {
                tracing::warn!(study = %id, runs = r.runs, seconds, "{}", w.advice);
            }
        }
        StudyConvergence::NotChecked { reason } => {
            tracing::warn!(study = %id, seconds, %reason, "convergence not checked")
        }
        StudyConvergence::Pending => {}
    }
}

/// Unfinished studies without a check, oldest first: their ids and definitions.
fn unchecked(conn: &Connection) -> Result<Vec<(Uuid, String)>, QueueError> {
    let rows: Vec<(String, String)> = conn
        .prepare_cached(
            "SELECT id, definition FROM studies
             WHERE convergence IS NULL AND state IN (?1, ?2) ORDER BY id LIMIT ?3",
        )?
        .query_map(
            params![
                StudyState::Pending.as_str(),
                StudyState::Running.as_str(),
                ROUND as i64
            ],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )?
        .collect::<Result<_, _>>()?;
    rows.into_iter()
        .map(|(id, d)| Ok((crate::queue::parse_id(&id)?, d)))
        .collect()
}

/// Stores a study's check unless one is stored already (the first one stays: it is
/// deterministic, so a second would be equal).
pub(crate) fn store(conn: &Connection, id: Uuid, text: &str) -> Result<(), QueueError> {
    conn.execute(
        "UPDATE studies SET convergence = ?2 WHERE id = ?1 AND convergence IS NULL",
        params![id.to_string(), text],
    )?;
    Ok(())
}

/// A study's stored check; `None` while it has not run (404 for no such study).
pub(crate) fn stored(conn: &Connection, id: Uuid) -> Result<Option<StudyConvergence>, QueueError> {
    let text: Option<String> = conn
        .prepare_cached("SELECT convergence FROM studies WHERE id = ?1")?
        .query_row([id.to_string()], |r| r.get(0))
        .optional()?
        .ok_or_else(|| QueueError::NotFound(format!("no study {id}")))?;
    text.map(|t| parse(&t)).transpose()
}

/// Reads a stored check.
pub(crate) fn parse(text: &str) -> Result<StudyConvergence, QueueError> {
    serde_json::from_str(text).map_err(|e| {
        QueueError::Store(StoreError::Corrupt(format!(
            "unreadable convergence check: {e}"
        )))
    })
}
