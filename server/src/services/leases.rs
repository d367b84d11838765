//! The lease service: claim, heartbeat, hand in (with its spot check), fail, release and the
//! reaper's requeue, each with its metrics and events, for both the HTTP routes and the
//! embedded workers (docs/service.md §3.3, §4).

use super::cpu_budget::{CpuBudget, Priority};
use super::spot_check::{check, rows_to_check, Mismatch};
use super::Shared;
use crate::events::Events;
use crate::queue::{self, Beat, Claimed, Committed, QueueError, Refusal};
use crate::settings::{log_text, Leasing, Verification};
use crate::store::Store;
use crate::time::now_ms;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::sync::Semaphore;
use vbi_shared::api::LeaseSecret;
use vbi_shared::batch::BatchOutput;
use vbi_shared::lease::StudyCache;

mod exchange;

pub use exchange::Traded;

/// Why a lease request was refused beyond the queue's own refusals.
#[derive(Debug, thiserror::Error)]
pub enum LeaseError {
    /// The queue refused it, or the database failed.
    #[error(transparent)]
    Queue(#[from] QueueError),
    /// The worker is quarantined: its leases and results are refused.
    #[error("worker {:?} is quarantined: {reason}", log_text(worker))]
    Quarantined {
        /// The worker.
        worker: String,
        /// Why (the stored reason).
        reason: String,
    },
    /// The handed-in values differ from the recomputation: the worker was just quarantined.
    #[error(
        "batch {batch} attempt {attempt}: {mismatch}; worker {:?} is quarantined",
        log_text(worker)
    )]
    Mismatch {
        /// The batch.
        batch: i64,
        /// The attempt.
        attempt: u32,
        /// The worker.
        worker: String,
        /// Where the values differ.
        mismatch: Mismatch,
    },
    /// The spot check could not run (its task panicked, or its permits were closed).
    #[error("the spot check failed: {0}")]
    SpotCheck(String),
}

/// The lease service: the store, the lease and verification settings, the spot checks'
/// permits, the parsed studies, the names that asked for work and found none, the events and
/// the counters.
#[derive(Clone)]
pub struct Leases {
    store: Store,
    leasing: Leasing,
    verification: Verification,
    spot_checks: Arc<Semaphore>,
    budget: Arc<CpuBudget>,
    shared: Shared,
}

impl Leases {
    /// The service over these handles.
    pub fn new(
        store: Store,
        leasing: Leasing,
        verification: Verification,
        spot_checks: Arc<Semaphore>,
        shared: Shared,
    ) -> Leases {
        Leases {
            store,
            leasing,
            verification,
            spot_checks,
            budget: Arc::new(CpuBudget::new(verification.verify_cpu_share)),
            shared,
        }
    }

    /// The lease settings.
    pub fn leasing(&self) -> Leasing {
        self.leasing
    }

    /// The events the service rings (and a waiting claim waits for).
    pub fn events(&self) -> &Arc<Events> {
        &self.shared.events
    }

    /// The parsed studies, shared with the embedded workers' lease runner.
    pub fn studies(&self) -> &Arc<StudyCache> {
        &self.shared.studies
    }

    /// Leases the next batch to `worker` unless it is quarantined; `None` when there is no
    /// work. The quarantine is read in the claim's own transaction, so a lease costs one
    /// request to the store.
    pub async fn claim_for(&self, worker: &str) -> Result<Option<Claimed>, LeaseError> {
        let (name, leasing) = (worker.to_string(), self.leasing);
        let claimed = self
            .store
            .writer
            .write(move |c| queue::claim_unless_quarantined(c, &name, now_ms(), leasing))
            .await?;
        self.count_claim_for(worker.to_string(), claimed)
    }

    /// Leases the next batch to `worker`; `None` when there is no work.
    pub async fn claim(&self, worker: &str) -> Result<Option<Claimed>, QueueError> {
        let (worker, leasing) = (worker.to_string(), self.leasing);
        let claimed = self
            .store
            .writer
            .write(move |c| queue::claim(c, &worker, now_ms(), leasing))
            .await?;
        self.count_claim(&claimed);
        Ok(claimed)
    }

    /// Counts a claim of [`queue::claim_unless_quarantined`] for `worker` over HTTP, its
    /// refusal made the lease error; a worker given no batch is recorded among the pollers
    /// (the store records it only once it is given one).
    fn count_claim_for(
        &self,
        worker: String,
        claimed: Result<Option<Claimed>, String>,
    ) -> Result<Option<Claimed>, LeaseError> {
        match claimed {
            Ok(None) => {
                self.shared.pollers.asked(&worker, now_ms());
                Ok(None)
            }
            Ok(claimed) => {
                self.count_claim(&claimed);
                Ok(claimed)
            }
            Err(reason) => Err(LeaseError::Quarantined { worker, reason }),
        }
    }

    /// Counts a claim that leased a batch.
    fn count_claim(&self, claimed: &Option<Claimed>) {
        if let Some(c) = claimed {
            let m = &self.shared.metrics;
            m.inc(&m.leases);
            tracing::debug!(study = %c.study_id, batch = c.batch_id, attempt = c.attempt, "leased");
        }
    }

    /// Checks, before a request's body is read, that `secret` is the secret of the batch's
    /// lease; a hand-in refused so counts as a refused result all the same. Returns the number
    /// of values the batch's result holds.
    pub async fn check_holder(
        &self,
        batch: i64,
        secret: &LeaseSecret,
        hand_in: bool,
    ) -> Result<u64, QueueError> {
        let given = secret.clone();
        let checked = self
            .store
            .readers
            .read(move |c| queue::check_holder(c, batch, given.as_str()))
            .await;
        if let Err(e) = &checked {
            if hand_in && e.refusal() == Some(Refusal::NotHolder) {
                let m = &self.shared.metrics;
                m.inc(&m.results_refused);
                tracing::warn!(batch, "result refused: not the lease's secret");
            }
        }
        checked
    }

    /// Extends a lease; the answer says whether the study wants the batch stopped.
    pub async fn heartbeat(
        &self,
        batch: i64,
        attempt: u32,
        secret: LeaseSecret,
        runs_done: u64,
    ) -> Result<Beat, QueueError> {
        let leasing = self.leasing;
        let beat = self
            .store
            .writer
            .write(move |c| {
                queue::heartbeat(
                    c,
                    batch,
                    attempt,
                    secret.as_str(),
                    runs_done,
                    now_ms(),
                    leasing,
                )
            })
            .await?;
        let m = &self.shared.metrics;
        m.inc(&m.heartbeats);
        Ok(beat)
    }

    /// Hands in a batch's outputs, spot-checked first when `verify` (a worker over HTTP);
    /// answered once committed.
    pub async fn hand_in(
        &self,
        batch: i64,
        attempt: u32,
        secret: LeaseSecret,
        output: Arc<BatchOutput>,
        verify: bool,
    ) -> Result<Committed, LeaseError> {
        // One read serves the spot check and the quorum: who holds the lease, and the first
        // hand-in of a batch held for the quorum.
        let now = now_ms();
        let checks = self
            .store
            .readers
            .read(move |c| queue::hand_in_read(c, batch, attempt, None, now))
            .await?;
        let verdict = self
            .verdict(batch, attempt, &secret, &output, verify, checks)
            .await?;
        let written = self
            .store
            .writer
            .write(move |c| write_hand_in(c, batch, attempt, secret.as_str(), &output, verdict))
            .await;
        self.count_hand_in(batch, verdict, written)
    }

    /// What to do with a checked hand-in: commit it, or hold it for the quorum. Runs the spot
    /// check (when `verify`) and settles a quorum whose first hand-in came from another worker.
    pub(crate) async fn verdict(
        &self,
        batch: i64,
        attempt: u32,
        secret: &LeaseSecret,
        output: &Arc<BatchOutput>,
        verify: bool,
        checks: queue::HandInRead,
    ) -> Result<Verdict, LeaseError> {
        let queue::HandInRead { holder, pending } = checks;
        // No live lease: the fence refuses the result, unchecked.
        let Some(holder) = holder else {
            return Ok(Verdict::Commit);
        };
        // A check past the spot checks' CPU budget goes to the quorum instead.
        let deferred = verify
            && self
                .spot_check(batch, attempt, secret, output, &holder)
                .await?;
        self.quorum(batch, attempt, output, verify, deferred, holder, pending)
            .await
    }

    /// Counts what a hand-in's write did (committed, repeated, held or refused) and rings its
    /// events.
    pub(crate) fn count_hand_in(
        &self,
        batch: i64,
        verdict: Verdict,
        written: Result<Committed, QueueError>,
    ) -> Result<Committed, LeaseError> {
        let committed = match written {
            Ok(c) => c,
            Err(e) => {
                if e.refusal().is_some_and(|r| r != Refusal::NotFound) {
                    let m = &self.shared.metrics;
                    m.inc(&m.results_refused);
                    tracing::warn!(batch, error = %e, "result refused");
                }
                return Err(e.into());
            }
        };
        let m = &self.shared.metrics;
        if let Verdict::Hold { deferred } = verdict {
            m.inc(&m.quorum_held);
            if deferred {
                m.inc(&m.spot_checks_deferred);
            }
            self.shared.events.work_available();
            tracing::debug!(batch, "result held for the quorum");
            return Ok(committed);
        }
        if committed.duplicate {
            m.inc(&m.results_duplicate);
        } else {
            m.inc(&m.results);
        }
        if committed.study_complete {
            self.shared.events.study_complete();
        }
        Ok(committed)
    }

    /// Reports that a batch could not be computed: retried, or its study failed after the
    /// last attempt.
    pub async fn fail(
        &self,
        batch: i64,
        attempt: u32,
        secret: LeaseSecret,
        message: String,
    ) -> Result<(), QueueError> {
        let leasing = self.leasing;
        let logged = log_text(&message);
        self.store
            .writer
            .write(move |c| {
                queue::report_failure(
                    c,
                    batch,
                    attempt,
                    secret.as_str(),
                    &message,
                    now_ms(),
                    leasing,
                )
            })
            .await?;
        // Logged only once the fence accepted it, bounded and escaped.
        tracing::warn!(batch, attempt, error = %logged, "batch failed");
        let m = &self.shared.metrics;
        m.inc(&m.failures);
        self.shared.events.work_available();
        Ok(())
    }

    /// Gives a leased batch back without counting a failure.
    pub async fn release(
        &self,
        batch: i64,
        attempt: u32,
        secret: LeaseSecret,
    ) -> Result<(), QueueError> {
        self.store
            .writer
            .write(move |c| queue::release(c, batch, attempt, secret.as_str(), now_ms()))
            .await?;
        self.shared.events.work_available();
        Ok(())
    }

    /// Forgets the records of workers not seen for the retention period.
    pub async fn expire_workers(&self) -> Result<usize, QueueError> {
        let retention = self.leasing.worker_retention_ms;
        self.store
            .writer
            .write(move |c| queue::expire_workers(c, now_ms(), retention))
            .await
    }

    /// Puts expired leases back in the queue; returns the batches requeued.
    pub async fn reap(&self) -> Result<Vec<i64>, QueueError> {
        let leasing = self.leasing;
        let ids = self
            .store
            .writer
            .write(move |c| queue::reap(c, now_ms(), leasing))
            .await?;
        if !ids.is_empty() {
            tracing::warn!(batches = ?ids, "leases expired; batches requeued");
            let m = &self.shared.metrics;
            m.add(&m.leases_expired, ids.len() as u64);
            self.shared.events.work_available();
            self.shared.events.study_complete();
        }
        Ok(ids)
    }

    /// The quorum (docs/service.md §4.1), before a result is committed: [`Verdict::Hold`] when
    /// the result is to be held for a second worker's (a batch handed in over HTTP, chosen at
    /// `--quorum-fraction`, or the worker's first in ceil(1 / fraction), or `deferred` by the
    /// spot checks' CPU budget); [`Verdict::Commit`] to commit it (no quorum, or a second
    /// hand-in that agrees with the first bit for bit, or one found right where the two
    /// differ). Where they differ, the server recomputes the rows that differ and quarantines
    /// each worker whose values are not the recomputation's; [`LeaseError::Mismatch`] when
    /// that is this worker.
    #[allow(clippy::too_many_arguments)]
    async fn quorum(
        &self,
        batch: i64,
        attempt: u32,
        output: &Arc<BatchOutput>,
        verify: bool,
        deferred: bool,
        holder: queue::Holder,
        pending: Option<(BatchOutput, String)>,
    ) -> Result<Verdict, LeaseError> {
        match pending {
            Some((first, first_worker)) if first_worker != holder.worker => {
                self.settle_quorum(batch, attempt, &holder, first, first_worker, output)
                    .await?;
                Ok(Verdict::Commit)
            }
            Some(_) => Ok(Verdict::Commit),
            None => {
                let q = self.verification.quorum_fraction;
                // At least one of every ceil(1/q) batches of each worker, and each batch at q.
                let every = (1.0 / q).ceil() as u64;
                let chosen = verify
                    && (deferred
                        || q > 0.0
                            && (holder.unreplicated + 1 >= every || rand::random::<f64>() < q));
                Ok(if chosen {
                    Verdict::Hold { deferred }
                } else {
                    Verdict::Commit
                })
            }
        }
    }

    /// Compares a second hand-in with the first of a batch held for the quorum; where they
    /// differ, recomputes those rows and quarantines each worker that is wrong.
    async fn settle_quorum(
        &self,
        batch: i64,
        attempt: u32,
        holder: &queue::Holder,
        first: BatchOutput,
        first_worker: String,
        output: &Arc<BatchOutput>,
    ) -> Result<(), LeaseError> {
        let rows = holder.spec.row_end - holder.spec.row_start;
        let differ = differing_rows(&first, output, rows);
        if differ.is_empty() {
            return Ok(());
        }
        let m = &self.shared.metrics;
        m.inc(&m.quorum_mismatches);
        let Ok(study_id) = uuid::Uuid::parse_str(&holder.study_id) else {
            return Ok(());
        };
        let definition = holder.definition.clone();
        let study = self
            .shared
            .studies
            .get_or_parse(study_id, || {
                vbi_shared::study::Study::from_json_str(&definition)
            })
            .map_err(|e| LeaseError::SpotCheck(e.to_string()))?;
        let given = output.clone();
        let (this, other) = tokio::task::spawn_blocking(move || {
            (
                check(&study, &given, &differ),
                check(&study, &first, &differ),
            )
        })
        .await
        .map_err(|e| LeaseError::SpotCheck(e.to_string()))?;
        if let Err(mismatch) = &other {
            self.quarantine(
                &first_worker,
                &format!("batch {batch} (quorum): {mismatch}"),
            )
            .await?;
        }
        match this {
            Ok(()) => Ok(()),
            Err(mismatch) => {
                self.quarantine(
                    &holder.worker,
                    &format!("batch {batch} attempt {attempt} (quorum): {mismatch}"),
                )
                .await?;
                Err(LeaseError::Mismatch {
                    batch,
                    attempt,
                    worker: holder.worker.clone(),
                    mismatch,
                })
            }
        }
    }

    /// Quarantines `worker` for `reason`: its leased batches and held results are dropped.
    async fn quarantine(&self, worker: &str, reason: &str) -> Result<(), QueueError> {
        let (name, why) = (worker.to_string(), reason.to_string());
        let requeued = self
            .store
            .writer
            .write(move |c| queue::quarantine(c, &name, &why, now_ms()))
            .await?;
        self.shared.events.work_available();
        tracing::error!(worker = %log_text(worker), requeued, reason = %reason,
                        "worker quarantined: its values differ from the recomputation");
        Ok(())
    }

    /// Spot-checks a handed-in result before it is committed: `Ok(false)` to commit it (checked
    /// and equal, not chosen for a check, or to be refused by the fence or the shape checks
    /// anyway), `Ok(true)` when the check was chosen but is past the CPU budget (the quorum
    /// takes the batch), [`LeaseError::Mismatch`] after quarantining its worker when the
    /// recomputation differs, [`LeaseError::Quarantined`] when the worker is already
    /// quarantined.
    async fn spot_check(
        &self,
        batch: i64,
        attempt: u32,
        secret: &LeaseSecret,
        output: &Arc<BatchOutput>,
        holder: &queue::Holder,
    ) -> Result<bool, LeaseError> {
        if let Some(reason) = &holder.quarantined {
            return Err(LeaseError::Quarantined {
                worker: holder.worker.clone(),
                reason: reason.clone(),
            });
        }
        let Ok(study_id) = uuid::Uuid::parse_str(&holder.study_id) else {
            return Ok(false);
        };
        let definition = &holder.definition;
        let Ok(study) = self.shared.studies.get_or_parse(study_id, || {
            vbi_shared::study::Study::from_json_str(definition)
        }) else {
            return Ok(false);
        };
        let rows = holder.spec.row_end - holder.spec.row_start;
        let per_row = study.runs_per_row() as usize * study.output_names().len();
        let well_formed = output.batch == holder.spec
            && output.values.len() == rows as usize * per_row
            && output.values.iter().all(|v| v.is_finite());
        if !well_formed {
            return Ok(false);
        }
        let m = &self.shared.metrics;
        m.add(&m.result_rows, u64::from(rows));
        let v = self.verification;
        let early = holder.batches_done < u64::from(v.verify_first_batches);
        let chosen = rows_to_check(rows, &v, early, &mut rand::rng());
        if chosen.is_empty() {
            return Ok(false);
        }
        let n = chosen.len() as u64;
        let priority = if early {
            Priority::First
        } else {
            Priority::Sampled
        };
        let Some(estimate) = self.budget.admit(n as u32, priority) else {
            return Ok(true);
        };
        // Keep the lease alive while the check runs (fenced, like any heartbeat).
        let runs = u64::from(rows) * u64::from(study.runs_per_row());
        let (leasing, held, given) = (self.leasing, secret.clone(), output.clone());
        let ran = async {
            self.store
                .writer
                .write(move |c| {
                    queue::heartbeat(c, batch, attempt, held.as_str(), runs, now_ms(), leasing)
                })
                .await?;
            let permit = self
                .spot_checks
                .clone()
                .acquire_owned()
                .await
                .map_err(|e| LeaseError::SpotCheck(e.to_string()))?;
            tokio::task::spawn_blocking(move || {
                let _permit = permit;
                let started = Instant::now();
                let verdict = check(&study, &given, &chosen);
                (verdict, started.elapsed())
            })
            .await
            .map_err(|e| LeaseError::SpotCheck(e.to_string()))
        }
        .await;
        // The budget pays what the recomputation took (nothing, and learns nothing, when it
        // did not run).
        match &ran {
            Ok((_, took)) => self.budget.settle(estimate, *took, n as u32),
            Err(_) => self.budget.settle(estimate, Duration::ZERO, 0),
        }
        let (verdict, took) = ran?;
        m.inc(&m.spot_checks);
        m.add(&m.spot_check_rows, n);
        m.add(&m.spot_check_micros, took.as_micros() as u64);
        let Err(mismatch) = verdict else {
            return Ok(false);
        };
        m.inc(&m.spot_check_mismatches);
        let reason = format!("batch {batch} attempt {attempt}: {mismatch}");
        let (worker, why) = (holder.worker.clone(), reason.clone());
        let requeued = self
            .store
            .writer
            .write(move |c| queue::quarantine(c, &worker, &why, now_ms()))
            .await?;
        self.shared.events.work_available();
        tracing::error!(worker = %log_text(&holder.worker), batch, requeued,
                        reason = %reason, "worker quarantined: its values differ from the recomputation");
        Err(LeaseError::Mismatch {
            batch,
            attempt,
            worker: holder.worker.clone(),
            mismatch,
        })
    }
}

/// What becomes of a checked hand-in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Verdict {
    /// Committed (fenced): the batch is done.
    Commit,
    /// Held for the quorum: the batch goes back to the queue for another worker; `deferred`
    /// when the spot checks' CPU budget sent it there.
    Hold {
        /// Sent by the CPU budget rather than chosen by the quorum.
        deferred: bool,
    },
}

/// Writes a checked hand-in in the writer's transaction, fenced: its commit, or its hold for
/// the quorum (answered as a new result, neither duplicate nor completing).
pub(crate) fn write_hand_in(
    c: &rusqlite::Connection,
    batch: i64,
    attempt: u32,
    secret: &str,
    output: &BatchOutput,
    verdict: Verdict,
) -> Result<Committed, QueueError> {
    match verdict {
        Verdict::Commit => queue::commit_result(c, batch, attempt, secret, output, now_ms()),
        Verdict::Hold { .. } => {
            queue::hold_for_quorum(c, batch, attempt, secret, output, now_ms())?;
            Ok(Committed {
                duplicate: false,
                study_complete: false,
            })
        }
    }
}

/// The rows (offsets into the batch) where two hand-ins of one batch differ in any bit.
fn differing_rows(a: &BatchOutput, b: &BatchOutput, rows: u32) -> Vec<u32> {
    let per_row = a.values.len() / rows.max(1) as usize;
    (0..rows)
        .filter(|&r| {
            let at = r as usize * per_row..(r as usize + 1) * per_row;
            match (a.values.get(at.clone()), b.values.get(at)) {
                (Some(x), Some(y)) => x.iter().zip(y).any(|(x, y)| x.to_bits() != y.to_bits()),
                _ => true,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use vbi_shared::batch::BatchSpec;

    #[test]
    fn rows_differ_where_any_bit_differs() {
        let batch = BatchSpec {
            phase_set: 0,
            row_start: 0,
            row_end: 3,
        };
        let a = BatchOutput {
            batch,
            values: vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
        };
        let mut b = a.clone();
        assert!(differing_rows(&a, &b, 3).is_empty());
        b.values[3] = f64::from_bits(4.0f64.to_bits() + 1);
        b.values[4] = -5.0;
        assert_eq!(differing_rows(&a, &b, 3), [1, 2]);
        let mut zero = a.clone();
        zero.values[0] = -0.0;
        let mut plus = a.clone();
        plus.values[0] = 0.0;
        assert_eq!(
            differing_rows(&zero, &plus, 3),
            [0],
            "-0 and +0 differ in a bit"
        );
    }
}
