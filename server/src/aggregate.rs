//! The aggregator: when every batch of a study is done, combines their outputs into the
//! results document and stores it, marking the study succeeded (or failed, if the outputs do
//! not combine). Also the partial results of a running study.

use crate::queue::{self, AggregationFailure, QueueError, StoredResults};
use crate::state::AppState;
use crate::{checks, time, views};
use std::time::Duration;
use uuid::Uuid;
use vbi_shared::batch::BatchOutput;
use vbi_shared::convergence::PublishedResults;
use vbi_shared::study::{AggregationError, ResultsDocument};
use vbi_shared::validation::ValidationErrors;

/// Aggregates complete studies as they are reported, and every few seconds in case a
/// notification was lost (e.g. a study completed just before a restart); returns at shutdown.
pub(crate) async fn run(state: AppState) {
    while state.events.wait_for_complete(Duration::from_secs(2)).await {
        let ids = match state.store.readers.read(queue::awaiting_aggregation).await {
            Ok(ids) => ids,
            Err(e) => {
                tracing::error!(error = %e, "listing complete studies failed");
                continue;
            }
        };
        for id in ids {
            if let Err(e) = finish(&state, id).await {
                tracing::error!(study = %id, error = %e, "aggregation failed");
            }
        }
    }
}

async fn finish(state: &AppState, id: Uuid) -> Result<(), QueueError> {
    let ((definition, outputs), stored) = state
        .store
        .readers
        .read(move |c| Ok::<_, QueueError>((views::design(c, id)?, checks::stored(c, id)?)))
        .await?;
    let st = state.clone();
    let outcome = tokio::task::spawn_blocking(move || {
        let study = st
            .study(id, &definition)
            .map_err(AggregationFailure::Definition)?;
        let results = study.aggregate_document(&outputs)?;
        // The checker normally ran long before; if not (a study that finished within seconds
        // of a restart), check here: the check is deterministic, so the report is the same.
        let convergence = stored.unwrap_or_else(|| checks::check(&definition));
        StoredResults::new(&PublishedResults {
            results: &results,
            convergence: &convergence,
        })
    })
    .await
    .unwrap_or_else(|e| Err(AggregationFailure::Panicked(e.to_string())));
    let ok = outcome.is_ok();
    state
        .store
        .writer
        .write(move |c| queue::finish(c, id, outcome, time::now_ms()))
        .await?;
    state.studies.forget(id);
    state.results.forget(id);
    tracing::info!(study = %id, succeeded = ok, "study finished");
    Ok(())
}

/// Why the results (or the export) of a stored study cannot be made: answered as 409, since
/// the study's data do not allow it (yet).
#[derive(Debug, thiserror::Error)]
pub(crate) enum ResultsError {
    /// The stored definition no longer parses (it was stored by another version).
    #[error("{0}")]
    Definition(ValidationErrors),
    /// The stored outputs do not combine.
    #[error(transparent)]
    Aggregation(#[from] AggregationError),
}

/// Results of a study that has not succeeded (yet): the phase sets complete so far.
pub(crate) fn partial(
    state: &AppState,
    id: Uuid,
    definition: &str,
    outputs: &[BatchOutput],
) -> Result<ResultsDocument, ResultsError> {
    let study = state
        .study(id, definition)
        .map_err(ResultsError::Definition)?;
    Ok(study.aggregate_document(outputs)?)
}
