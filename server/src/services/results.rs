//! The results service: the aggregator, which combines the outputs of a complete study into its
//! results document and stores it (the study succeeded, or failed if they do not combine), and
//! the results as served: the stored document, or while the study runs its partial results,
//! cached per version of its done batches (docs/service.md §3.5).

use super::checks;
use super::results_cache::{Document, Read, ResultsCache};
use super::Shared;
use crate::queue::{self, views, AggregationFailure, QueueError, StoredResults};
use crate::settings::Sizing;
use crate::store::Store;
use crate::time;
use std::sync::Arc;
use std::time::{Duration, Instant};
use uuid::Uuid;
use vbi_shared::batch::{BatchOutput, BatchSpec};
use vbi_shared::convergence::{PublishedResults, StudyConvergence};
use vbi_shared::study::{
    AggregationError, BatchSizing, Crowd, ResultsDocument, Study, TargetProgress, TargetState,
};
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

/// A results document as served: its JSON text, and for partial results how long ago it was
/// computed (it may be older than the queue: docs/service.md §3.5).
#[derive(Debug, Clone)]
pub struct Served {
    /// The JSON text.
    pub text: Arc<String>,
    /// The time since a partial document was computed; `None` for stored results.
    pub age: Option<Duration>,
}

impl Served {
    /// A partial results document as served now.
    fn partial(document: &Document) -> Served {
        Served {
            text: document.text.clone(),
            age: Some(document.computed.elapsed()),
        }
    }
}

/// What the results service is given: the store, the batch sizing (a target study's
/// checkpoints are cut for the crowd active then), the parsed studies, the partial results,
/// the names that asked for work (part of that crowd), the events and the counters.
#[derive(Clone)]
pub struct Results {
    store: Store,
    sizing: Sizing,
    cache: Arc<ResultsCache>,
    shared: Shared,
}

impl Results {
    /// The service over these handles.
    pub fn new(store: Store, sizing: Sizing, cache: Arc<ResultsCache>, shared: Shared) -> Results {
        Results {
            store,
            sizing,
            cache,
            shared,
        }
    }

    /// The parsed study of a stored definition (cached).
    pub fn study(&self, id: Uuid, definition: &str) -> Result<Arc<Study>, ResultsError> {
        self.shared
            .studies
            .get_or_parse(id, || Study::from_json_str(definition))
            .map_err(ResultsError::Definition)
    }

    /// A study's results document as served: the stored one once it succeeded, else its
    /// partial results. Partial results are computed once per version of the done batches, off
    /// the async threads, within the CPU budget (docs/service.md §3.5): concurrent readers of
    /// one version wait for the same computation, and a read the budget refuses is served the
    /// last document computed, older (counted as stale).
    pub async fn text(&self, id: Uuid) -> Result<Served, ResultsError> {
        let head = self
            .store
            .readers
            .read(move |c| views::results_head(c, id))
            .await?;
        if let Some(text) = head.results {
            return Ok(Served {
                text: Arc::new(text),
                age: None,
            });
        }
        let slot = match self.cache.read(id, head.version) {
            Read::Compute(slot) => slot,
            Read::Stale(document) => {
                let m = &self.shared.metrics;
                m.inc(&m.partial_results_stale);
                return Ok(Served::partial(&document));
            }
        };
        // On a task of its own, so that a reader who goes away does not cancel a computation
        // already paid for: it ends, is charged and is cached for the next reader.
        let this = self.clone();
        let document = tokio::spawn(async move {
            slot.document
                .get_or_try_init(|| async {
                    let mut took = Duration::ZERO;
                    let document = this.partial(id, head, &mut took).await;
                    this.cache.settle(&slot, took);
                    document
                })
                .await
                .cloned()
        })
        .await
        .map_err(|e| ResultsError::Internal(e.to_string()))??;
        Ok(Served::partial(&document))
    }

    /// Computes a running study's partial results document from its done batches' outputs,
    /// adding to `took` the time the outputs' read and the aggregation took on their threads.
    async fn partial(
        &self,
        id: Uuid,
        head: views::ResultsHead,
        took: &mut Duration,
    ) -> Result<Arc<Document>, ResultsError> {
        let (outputs, read) = self
            .store
            .readers
            .read(move |c| {
                let start = Instant::now();
                views::outputs(c, id).map(|outputs| (outputs, start.elapsed()))
            })
            .await?;
        *took += read;
        let convergence = match &head.convergence {
            Some(text) => queue::parse_check(text).map_err(QueueError::from)?,
            None => StudyConvergence::Pending,
        };
        let (this, definition) = (self.clone(), head.definition);
        let (text, aggregated) = tokio::task::spawn_blocking(move || {
            let start = Instant::now();
            let m = &this.shared.metrics;
            m.inc(&m.partial_aggregations);
            let text = this
                .study(id, &definition)
                .and_then(|study| Ok(study.aggregate_document(&outputs)?))
                .and_then(|partial| {
                    serde_json::to_string(&PublishedResults {
                        results: &partial,
                        convergence: &convergence,
                    })
                    .map_err(|e| ResultsError::Internal(e.to_string()))
                });
            (text, start.elapsed())
        })
        .await
        .map_err(|e| ResultsError::Internal(e.to_string()))?;
        *took += aggregated;
        Ok(Arc::new(Document {
            text: Arc::new(text?),
            computed: Instant::now(),
        }))
    }

    /// Aggregates complete studies as they are reported, and every few seconds in case a
    /// notification was lost (e.g. a study completed just before a restart); returns at
    /// shutdown.
    pub async fn aggregate(self) {
        while self
            .shared
            .events
            .wait_for_complete(Duration::from_secs(2))
            .await
        {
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

    /// Aggregates one complete study and stores its results, or its failure; a target study
    /// that has not stopped at the checkpoint just completed gets its next checkpoint's
    /// batches instead (docs/statistics.md §4.3).
    async fn finish(&self, id: Uuid) -> Result<(), QueueError> {
        let ((definition, outputs), stored) = self
            .store
            .readers
            .read(move |c| {
                Ok::<_, QueueError>((views::design(c, id)?, queue::stored_check(c, id)?))
            })
            .await?;
        let studies = self.shared.studies.clone();
        let (sizing, crowd) = (
            self.sizing.batches,
            super::studies::crowd(&self.store, self.sizing, &self.shared.pollers).await?,
        );
        let step = tokio::task::spawn_blocking(move || {
            let study = studies
                .get_or_parse(id, || Study::from_json_str(&definition))
                .map_err(AggregationFailure::Definition)?;
            if let Some(next) = next_checkpoint(&study, &outputs, &sizing, &crowd)? {
                return Ok(Step::Next(next));
            }
            let results = study.aggregate_document(&outputs)?;
            let target = match &results {
                ResultsDocument::Sensitivity(r) => r.target.as_ref().map(progress_text),
                ResultsDocument::SpeedSweep(_) => None,
            };
            // The checker normally ran long before; if not (a study that finished within
            // seconds of a restart), check here: the check is deterministic, so the report is
            // the same.
            let convergence = stored.unwrap_or_else(|| checks::check(&definition));
            let stored = StoredResults::new(&PublishedResults {
                results: &results,
                convergence: &convergence,
            })?;
            Ok(Step::Finished(stored, target))
        })
        .await
        .unwrap_or_else(|e| Err(AggregationFailure::Panicked(e.to_string())));
        match step {
            Ok(Step::Next(next)) => {
                let phase_sets = next.phase_sets;
                let queued = self
                    .store
                    .writer
                    .write(move |c| {
                        queue::queue_checkpoint(
                            c,
                            id,
                            &next.batches,
                            next.runs_total,
                            &next.progress,
                        )
                    })
                    .await?;
                if queued {
                    self.shared.events.work_available();
                    tracing::info!(study = %id, phase_sets, "target not met: next checkpoint queued");
                }
                Ok(())
            }
            Ok(Step::Finished(stored, target)) => {
                self.store
                    .writer
                    .write(move |c| {
                        if let Some(text) = &target {
                            queue::store_target(c, id, text)?;
                        }
                        queue::finish(c, id, Ok(stored), time::now_ms())
                    })
                    .await?;
                self.forget(id, true);
                Ok(())
            }
            Err(failure) => {
                self.store
                    .writer
                    .write(move |c| queue::finish(c, id, Err(failure), time::now_ms()))
                    .await?;
                self.forget(id, false);
                Ok(())
            }
        }
    }

    /// Drops a finished study's cached parse and partial results.
    fn forget(&self, id: Uuid, succeeded: bool) {
        self.shared.studies.forget(id);
        self.cache.forget(id);
        tracing::info!(study = %id, succeeded, "study finished");
    }
}

/// What the aggregator does with a study whose batches are all done.
enum Step {
    /// Store its results (and a target study's final progress).
    Finished(StoredResults, Option<String>),
    /// Queue a target study's next checkpoint.
    Next(Checkpoint),
}

/// A target study's next checkpoint: its batches, its runs total and the progress so far.
struct Checkpoint {
    phase_sets: u32,
    batches: Vec<BatchSpec>,
    runs_total: u64,
    progress: String,
}

/// The next checkpoint of a target study that has not stopped, planned after the phase sets
/// of `outputs` with the rows per batch its first batches had and a tail shrunk for `crowd`;
/// `None` for a fixed study or one that stopped (docs/statistics.md §4.3, docs/service.md
/// §6.1).
fn next_checkpoint(
    study: &Study,
    outputs: &[BatchOutput],
    sizing: &BatchSizing,
    crowd: &Crowd,
) -> Result<Option<Checkpoint>, AggregationError> {
    let Some(progress) = study.target_progress(outputs)? else {
        return Ok(None);
    };
    if progress.state != TargetState::Running {
        return Ok(None);
    }
    let planned = outputs
        .iter()
        .map(|b| b.batch.phase_set + 1)
        .max()
        .unwrap_or(0);
    let rows = outputs
        .iter()
        .map(|b| b.batch.row_end - b.batch.row_start)
        .max()
        .unwrap_or(1);
    let batches = sizing.checkpoint_plan(study, rows, planned..progress.phase_sets, crowd);
    let runs_total = u64::from(progress.phase_sets)
        * u64::from(study.definition().samples)
        * u64::from(study.runs_per_row());
    Ok(Some(Checkpoint {
        phase_sets: progress.phase_sets,
        batches,
        runs_total,
        progress: progress_text(&progress),
    }))
}

/// A target study's progress as stored.
fn progress_text(progress: &TargetProgress) -> String {
    serde_json::to_string(progress).expect("a progress document serialises")
}
