//! The aggregator: when every batch of a study is done, combines their outputs into the
//! results document and stores it, marking the study succeeded (or failed, if the outputs do
//! not combine). Also the partial results of a running study.

use crate::app::AppState;
use crate::queue::{self, QueueError};
use crate::{time, views};
use std::time::Duration;
use uuid::Uuid;
use vbi_shared::study::StudyResults;

/// Aggregates complete studies as they are reported, and every few seconds in case a
/// notification was lost (e.g. a study completed just before a restart).
pub async fn run(state: AppState) {
    loop {
        let _ = tokio::time::timeout(Duration::from_secs(2), state.aggregate_now.notified()).await;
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
    let source = state
        .store
        .readers
        .read(move |c| views::results_source(c, id))
        .await?;
    let st = state.clone();
    let outcome = tokio::task::spawn_blocking(move || -> Result<String, String> {
        let study = st
            .study(id, &source.definition)
            .map_err(|e| e.to_string())?;
        let results = study
            .aggregate(&source.outputs)
            .map_err(|e| format!("aggregation failed: {e}"))?;
        serde_json::to_string(&results).map_err(|e| e.to_string())
    })
    .await
    .unwrap_or_else(|e| Err(format!("aggregation panicked: {e}")));
    let ok = outcome.is_ok();
    state
        .store
        .writer
        .write(move |c| queue::finish(c, id, outcome, time::now_ms()))
        .await?;
    state.forget(id);
    tracing::info!(study = %id, succeeded = ok, "study finished");
    Ok(())
}

/// Results of a study that has not succeeded (yet): the phase sets complete so far.
pub fn partial(
    state: &AppState,
    id: Uuid,
    source: &views::ResultsSource,
) -> Result<StudyResults, String> {
    let study = state
        .study(id, &source.definition)
        .map_err(|e| e.to_string())?;
    study.aggregate(&source.outputs).map_err(|e| e.to_string())
}
