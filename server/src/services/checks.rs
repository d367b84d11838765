//! The convergence checker: the check of every accepted study (docs/physics.md §8), run off the
//! request path: a background task takes the unfinished studies not yet checked, oldest first,
//! checks each one's pilot runs on one blocking thread and stores the report, which the study's
//! status shows at once and its results carry.
//!
//! The cost is bounded and reported: one check at a time (at most one core, whatever is
//! submitted), each at most the pilot rows of the study times the refinements (its `runs`),
//! every run within the document's own bounds. The report is the one `vbi-worker study` prints,
//! because both call [`StudyConvergence::of_study`] on the same document.

use crate::events::Events;
use crate::queue;
use crate::store::Store;
use std::sync::Arc;
use std::time::{Duration, Instant};
use uuid::Uuid;
use vbi_shared::convergence::StudyConvergence;

/// Studies read per round (the rest wait for the next round).
const ROUND: usize = 16;

/// Checks studies as they are submitted, and every few seconds in case a notification was lost
/// (e.g. studies accepted before a restart); returns at shutdown.
pub async fn run(store: Store, events: Arc<Events>) {
    while events.wait_for_check(Duration::from_secs(5)).await {
        let waiting = match store.readers.read(|c| queue::unchecked(c, ROUND)).await {
            Ok(waiting) => waiting,
            Err(e) => {
                tracing::error!(error = %e, "listing studies to check failed");
                continue;
            }
        };
        for (id, definition) in waiting {
            if events.stopping() {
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
            match store
                .writer
                .write(move |c| queue::store_check(c, id, &text))
                .await
            {
                Ok(()) => {}
                Err(e) if e.is_closed() => return,
                Err(e) => tracing::error!(study = %id, error = %e, "storing the check failed"),
            }
        }
    }
}

/// The check of a stored definition (JSON text).
pub fn check(definition: &str) -> StudyConvergence {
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
