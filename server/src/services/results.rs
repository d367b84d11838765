//! The results service: the aggregator, which combines the outputs of a complete study into its
//! results document and stores it (the study succeeded, or failed if they do not combine), and
//! the results as served: the stored document, or while the study runs its partial results,
//! cached per version of its done batches (docs/service.md §3.5).

use super::checks;
use super::results_cache::ResultsCache;
use crate::events::Events;
use crate::metrics::Metrics;
use crate::queue::{self, views, AggregationFailure, QueueError, StoredResults};
use crate::store::Store;
use crate::time;
use std::sync::Arc;
use std::time::Duration;
use uuid::Uuid;
use vbi_shared::convergence::{PublishedResults, StudyConvergence};
use vbi_shared::lease::StudyCache;
use vbi_shared::study::{AggregationError, Study};
use vbi_shared::validation::ValidationErrors;

/// Why the results (or the export) of a stored study cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum ResultsError {
    /// The stored definition no longer parses (it was stored by another version).
    #[error("{0}")]
    Definition(ValidationErrors),
    /// The stored outputs do not combine.
    #[error(transparent)]
    Aggregation(#[from] AggregationError),
    /// No such study, or the database failed.
    #[error(transparent)]
    Queue(#[from] QueueError),
    /// The document could not be made (a task panicked, or it does not serialise).
    #[error("{0}")]
    Internal(String),
}

/// What the results service is given: the store, the parsed studies, the partial results,
/// the events and the counters.
#[derive(Clone)]
pub struct Results {
    store: Store,
    studies: Arc<StudyCache>,
    cache: Arc<ResultsCache>,
    events: Arc<Events>,
    metrics: Arc<Metrics>,
}

impl Results {
    /// The service over these handles.
    pub fn new(
        store: Store,
        studies: Arc<StudyCache>,
        cache: Arc<ResultsCache>,
        events: Arc<Events>,
        metrics: Arc<Metrics>,
    ) -> Results {
        Results {
            store,
            studies,
            cache,
            events,
            metrics,
        }
    }

    /// The parsed study of a stored definition (cached).
    pub fn study(&self, id: Uuid, definition: &str) -> Result<Arc<Study>, ResultsError> {
        self.studies
            .get_or_parse(id, || Study::from_json_str(definition))
            .map_err(ResultsError::Definition)
    }

    /// A study's results document as served (JSON text): the stored one once it succeeded,
    /// else its partial results. Partial results are computed once per version of the done
    /// batches, off the async threads; concurrent readers of one version wait for the same
    /// computation.
    pub async fn text(&self, id: Uuid) -> Result<Arc<String>, ResultsError> {
        let head = self
            .store
            .readers
            .read(move |c| views::results_head(c, id))
            .await?;
        if let Some(text) = head.results {
            return Ok(Arc::new(text));
        }
        let slot = self.cache.slot(id, head.version);
        let text = slot
            .get_or_try_init(|| async {
                let outputs = self
                    .store
                    .readers
                    .read(move |c| views::outputs(c, id))
                    .await?;
                let convergence = match &head.convergence {
                    Some(text) => queue::parse_check(text).map_err(QueueError::from)?,
                    None => StudyConvergence::Pending,
                };
                let (this, definition) = (self.clone(), head.definition);
                tokio::task::spawn_blocking(move || {
                    this.metrics.inc(&this.metrics.partial_aggregations);
                    let partial = this.study(id, &definition)?.aggregate_document(&outputs)?;
                    serde_json::to_string(&PublishedResults {
                        results: &partial,
                        convergence: &convergence,
                    })
                    .map(Arc::new)
                    .map_err(|e| ResultsError::Internal(e.to_string()))
                })
                .await
                .map_err(|e| ResultsError::Internal(e.to_string()))?
            })
            .await?;
        Ok(text.clone())
    }

    /// Aggregates complete studies as they are reported, and every few seconds in case a
    /// notification was lost (e.g. a study completed just before a restart); returns at
    /// shutdown.
    pub async fn aggregate(self) {
        while self.events.wait_for_complete(Duration::from_secs(2)).await {
            let ids = match self.store.readers.read(queue::awaiting_aggregation).await {
                Ok(ids) => ids,
                Err(e) => {
                    tracing::error!(error = %e, "listing complete studies failed");
                    continue;
                }
            };
            for id in ids {
                if let Err(e) = self.finish(id).await {
                    tracing::error!(study = %id, error = %e, "aggregation failed");
                }
            }
        }
    }

    /// Aggregates one complete study and stores its results, or its failure.
    async fn finish(&self, id: Uuid) -> Result<(), QueueError> {
        let ((definition, outputs), stored) = self
            .store
            .readers
            .read(move |c| {
                Ok::<_, QueueError>((views::design(c, id)?, queue::stored_check(c, id)?))
            })
            .await?;
        let studies = self.studies.clone();
        let outcome = tokio::task::spawn_blocking(move || {
            let study = studies
                .get_or_parse(id, || Study::from_json_str(&definition))
                .map_err(AggregationFailure::Definition)?;
            let results = study.aggregate_document(&outputs)?;
            // The checker normally ran long before; if not (a study that finished within
            // seconds of a restart), check here: the check is deterministic, so the report is
            // the same.
            let convergence = stored.unwrap_or_else(|| checks::check(&definition));
            StoredResults::new(&PublishedResults {
                results: &results,
                convergence: &convergence,
            })
        })
        .await
        .unwrap_or_else(|e| Err(AggregationFailure::Panicked(e.to_string())));
        let ok = outcome.is_ok();
        self.store
            .writer
            .write(move |c| queue::finish(c, id, outcome, time::now_ms()))
            .await?;
        self.studies.forget(id);
        self.cache.forget(id);
        tracing::info!(study = %id, succeeded = ok, "study finished");
        Ok(())
    }
}
