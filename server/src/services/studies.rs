//! The study service: a submitted definition parsed, validated, bounded and planned into
//! batches off the async threads, admitted (at most `--max-pending-studies` unfinished) and
//! queued in one transaction; cancel and delete (docs/service.md §3.1, §3.7).

use super::pollers::Pollers;
use super::results_cache::ResultsCache;
use super::Shared;
use crate::queue::{self, Admission, NewStudy, QueueError, Submitted};
use crate::settings::sizing::{embedded_worker_prefix, ACTIVE_WINDOW_MS};
use crate::settings::{Limits, Sizing};
use crate::store::Store;
use crate::time::now_ms;
use std::sync::Arc;
use uuid::Uuid;
use vbi_shared::api::StudyExtension;
use vbi_shared::batch::BatchSpec;
use vbi_shared::study::{BatchSizing, Crowd, Study, StudyDefinition};
use vbi_shared::validation::{from_value, read_json_slice, JsonError, ValidationErrors};

/// Why a submission was refused.
#[derive(Debug, thiserror::Error)]
pub enum SubmitError {
    /// The body is not JSON, or JSON no value can hold (`1e309`, nesting over 128, a lone
    /// surrogate), the field named.
    #[error("the body is not valid JSON: {0}")]
    Malformed(ValidationErrors),
    /// The definition is JSON but some fields are wrong (or it asks too much work).
    #[error("{0}")]
    Invalid(ValidationErrors),
    /// Too many unfinished studies.
    #[error(
        "{open} studies are unfinished, the most allowed at once is {most} \
         (--max-pending-studies): wait for some to finish, or cancel some"
    )]
    TooMany {
        /// Unfinished studies.
        open: i64,
        /// The most allowed.
        most: i64,
    },
    /// The queue refused it (an idempotency key reused with another body), or the database
    /// failed.
    #[error(transparent)]
    Queue(#[from] QueueError),
    /// Validation panicked.
    #[error("validating the study failed: {0}")]
    Panicked(String),
}

/// What the study service is given: the store, the batch sizing for the crowd, the bounds on a study's
/// work and on unfinished studies, the caches it fills and empties (parsed studies, partial
/// results), the names that asked for work (part of the crowd), events and counters.
#[derive(Clone)]
pub struct Studies {
    store: Store,
    sizing: Sizing,
    max_study_work: f64,
    max_pending: u32,
    results: Arc<ResultsCache>,
    shared: Shared,
}

impl Studies {
    /// The service over these handles.
    pub fn new(
        store: Store,
        sizing: Sizing,
        limits: &Limits,
        results: Arc<ResultsCache>,
        shared: Shared,
    ) -> Studies {
        Studies {
            store,
            sizing,
            max_study_work: limits.max_study_work,
            max_pending: limits.max_pending_studies,
            results,
            shared,
        }
    }

    /// Parses, validates, plans (for the crowd active now) and queues the definition `text`,
    /// or replays the study first submitted under `key`.
    pub async fn submit(&self, text: String, key: Option<String>) -> Result<Uuid, SubmitError> {
        let (sizing, max_work) = (self.sizing.batches, self.max_study_work);
        let crowd = self.crowd().await?;
        // Validation and planning are CPU work: keep them off the async threads.
        let (new, study) =
            tokio::task::spawn_blocking(move || prepare(&text, key, sizing, &crowd, max_work))
                .await
                .map_err(|e| SubmitError::Panicked(e.to_string()))??;
        let (now, most) = (now_ms(), i64::from(self.max_pending));
        let submitted = self
            .store
            .writer
            .write(move |c| match queue::admit(c, &new, most)? {
                Admission::Full(open) => Ok(Err(open)),
                Admission::Admitted => queue::submit(c, &new, now).map(Ok),
            })
            .await?;
        match submitted {
            Err(open) => Err(SubmitError::TooMany { open, most }),
            Ok(Submitted::Created(id)) => {
                self.shared.studies.insert(id, study.into());
                let m = &self.shared.metrics;
                m.inc(&m.studies_submitted);
                self.shared.events.work_available();
                self.shared.events.check_wanted();
                tracing::info!(study = %id, "study queued");
                Ok(id)
            }
            Ok(Submitted::Replayed(id)) => Ok(id),
        }
    }

    /// Extends the study `id` by the body `text`, `{"phase_sets": R2, "samples": N2}` (either
    /// or both): queues a new study of the bigger definition that reuses every run done
    /// (docs/statistics.md §4.4) and cancels the old one if it still runs. Returns the new
    /// study's id.
    pub async fn extend(&self, id: Uuid, text: String) -> Result<Uuid, SubmitError> {
        let old = self
            .store
            .readers
            .read(move |c| queue::views::definition(c, id))
            .await?;
        let (sizing, max_work) = (self.sizing.batches, self.max_study_work);
        let crowd = self.crowd().await?;
        let (new, study) = tokio::task::spawn_blocking(move || {
            prepare_extension(&old, &text, sizing, &crowd, max_work)
        })
        .await
        .map_err(|e| SubmitError::Panicked(e.to_string()))??;
        let now = now_ms();
        let extended = self
            .store
            .writer
            .write(move |c| queue::extend(c, id, &new, now))
            .await?;
        match extended {
            Err(state) => Err(SubmitError::Invalid(ValidationErrors::single(
                "study",
                format!(
                    "study {id} is {}: only a pending, running or succeeded study can be \
                     extended",
                    state.as_str()
                ),
            ))),
            Ok(new_id) => {
                self.shared.studies.insert(new_id, study.into());
                self.shared.studies.forget(id);
                self.results.forget(id);
                let m = &self.shared.metrics;
                m.inc(&m.studies_submitted);
                self.shared.events.work_available();
                self.shared.events.check_wanted();
                tracing::info!(study = %new_id, extends = %id, "study extended");
                Ok(new_id)
            }
        }
    }

    /// The crowd a study submitted now is cut for: the embedded workers and the HTTP workers
    /// seen in the last [`ACTIVE_WINDOW_MS`] (docs/service.md §6.1).
    async fn crowd(&self) -> Result<Crowd, QueueError> {
        crowd(&self.store, self.sizing, &self.shared.pollers).await
    }

    /// Cancels a study: queued batches at once, leased ones on their next heartbeat.
    pub async fn cancel(&self, id: Uuid) -> Result<(), QueueError> {
        self.store
            .writer
            .write(move |c| queue::cancel(c, id, now_ms()))
            .await?;
        tracing::info!(study = %id, "study cancelled");
        Ok(())
    }

    /// Deletes a finished study with its batches and results.
    pub async fn delete(&self, id: Uuid) -> Result<(), QueueError> {
        self.store
            .writer
            .write(move |c| queue::delete(c, id))
            .await?;
        self.shared.studies.forget(id);
        self.results.forget(id);
        Ok(())
    }
}

/// A request body as JSON: malformed JSON is a 400; valid JSON with a duplicate key is a 422,
/// as a bad field is.
fn read_body(text: &str) -> Result<serde_json::Value, SubmitError> {
    read_json_slice(text.as_bytes()).map_err(|e| match e {
        JsonError::Malformed(e) => SubmitError::Malformed(e),
        JsonError::Duplicate(e) => SubmitError::Invalid(e),
    })
}

/// The crowd a study is cut for now under `sizing`: its embedded workers and the HTTP workers
/// seen in the last [`ACTIVE_WINDOW_MS`]: those the store saw (a claim, heartbeat or hand-in)
/// or, if more, the names that asked for work and found none (`pollers`: a farm idle between
/// studies). The larger of the two, not their sum, since a worker may be in both
/// (docs/service.md §6.1).
pub(crate) async fn crowd(
    store: &Store,
    sizing: Sizing,
    pollers: &Pollers,
) -> Result<Crowd, QueueError> {
    let since = now_ms() - ACTIVE_WINDOW_MS;
    let seen = store
        .readers
        .read(move |c| queue::views::active_workers(c, since, &embedded_worker_prefix()))
        .await?;
    Ok(sizing.crowd(seen.max(pollers.since(since))))
}

/// Parses, validates, bounds and plans a submitted definition for `crowd`.
fn prepare(
    text: &str,
    idempotency_key: Option<String>,
    sizing: BatchSizing,
    crowd: &Crowd,
    max_work: f64,
) -> Result<(NewStudy, Study), SubmitError> {
    let value = read_body(text)?;
    let study = Study::from_value(&value).map_err(SubmitError::Invalid)?;
    check_work(&study, max_work)?;
    let batches = sizing.plan(&study, crowd);
    Ok((
        new_study(&study, text.to_string(), idempotency_key, batches),
        study,
    ))
}

/// The queue's record of `study`, submitted as `definition`, with its `batches` to queue.
fn new_study(
    study: &Study,
    definition: String,
    idempotency_key: Option<String>,
    batches: Vec<BatchSpec>,
) -> NewStudy {
    NewStudy {
        id: Uuid::now_v7(),
        name: study.definition().name.clone(),
        definition,
        runs_per_row: study.runs_per_row(),
        values_per_row: u64::from(study.runs_per_row()) * study.output_names().len() as u64,
        runs_total: study.total_runs(),
        idempotency_key,
        batches,
    }
}

/// Parses an extension `text` of the stored definition `old`, validates the bigger study and
/// plans the batches it adds, for `crowd`.
fn prepare_extension(
    old: &str,
    text: &str,
    sizing: BatchSizing,
    crowd: &Crowd,
    max_work: f64,
) -> Result<(NewStudy, Study), SubmitError> {
    let value = read_body(text)?;
    let ask: StudyExtension = from_value(&value, "").map_err(SubmitError::Invalid)?;
    if ask.phase_sets.is_none() && ask.samples.is_none() {
        return Err(SubmitError::Invalid(ValidationErrors::single(
            "phase_sets",
            "give the study's new phase_sets, samples or both",
        )));
    }
    let mut definition: serde_json::Value = serde_json::from_str(old).map_err(|e| {
        SubmitError::Invalid(ValidationErrors::single(
            "",
            format!("the stored definition does not parse: {e}"),
        ))
    })?;
    let old = StudyDefinition::from_value(&definition).map_err(SubmitError::Invalid)?;
    if let Some(r) = ask.phase_sets {
        definition["phase_sets"] = r.into();
    }
    if let Some(n) = ask.samples {
        definition["samples"] = n.into();
    }
    let study = Study::from_value(&definition).map_err(SubmitError::Invalid)?;
    let batches = sizing
        .extension_plan(&study, &old, crowd)
        .map_err(SubmitError::Invalid)?;
    check_work(&study, max_work)?;
    Ok((
        new_study(&study, definition.to_string(), None, batches),
        study,
    ))
}

/// Refuses a study whose work is over the server's `--max-study-work`, naming the field that
/// sets its number of runs.
fn check_work(study: &Study, max_work: f64) -> Result<(), SubmitError> {
    let work = study.work() as f64;
    if work > max_work {
        return Err(SubmitError::Invalid(ValidationErrors::single(
            // The field that sets the number of runs, by the study's kind.
            if study.speed_sweep().is_some() {
                "model.speed.count"
            } else if study.target().is_some() {
                "target.max_runs"
            } else {
                "samples"
            },
            format!(
                "the study takes {} runs x {:.3e} work units per run = {work:.3e}, over the \
                 server's limit of {max_work:.3e} (--max-study-work: runs x time steps x \
                 modes x road harmonics): lower samples or phase_sets (a speed sweep: \
                 model.speed.count, model.bridge_frequency.count or model.realisations; a \
                 target study: target.max_runs or target.max_phase_sets), bridge.modes or \
                 road.frequencies, or split it into several studies",
                study.most_runs(),
                study.work_per_run() as f64
            ),
        )));
    }
    Ok(())
}
