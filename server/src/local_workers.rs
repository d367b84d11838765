//! Embedded workers: threads of the server that compute batches like any `vbi-worker`, with the
//! same lease runner, through the queue operations directly rather than HTTP, so one command
//! gives a working system on one machine.

use crate::queue::{self, Claimed, QueueError};
use crate::state::AppState;
use crate::store::StoreError;
use crate::time::now_ms;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use vbi_shared::batch::BatchOutput;
use vbi_shared::lease::{self, Assignment, Beat, Definition, WorkSource};

/// Longest an idle embedded worker sleeps before looking for work again.
const IDLE_POLL: Duration = Duration::from_millis(500);

/// The running embedded workers.
pub(crate) struct LocalWorkers {
    threads: Vec<JoinHandle<()>>,
}

impl LocalWorkers {
    /// Waits for every thread to release or finish its batch and stop.
    pub(crate) fn join(self) {
        for t in self.threads {
            let _ = t.join();
        }
    }
}

/// Starts `count` embedded worker threads.
pub(crate) fn start(state: AppState, count: usize) -> LocalWorkers {
    let threads = (0..count)
        .filter_map(|i| {
            let source = Queue {
                state: state.clone(),
                name: format!("local-{}-{i}", std::process::id()),
            };
            std::thread::Builder::new()
                .name(format!("vbi-local-worker-{i}"))
                .spawn(move || source.work())
                .ok()
        })
        .collect();
    LocalWorkers { threads }
}

/// The queue as a work source for one embedded worker.
struct Queue {
    state: AppState,
    name: String,
}

impl Queue {
    fn work(&self) {
        let ended = lease::run_worker(self, &self.state.studies, |lease, outcome| {
            if let Err(e) = outcome {
                tracing::warn!(batch = lease.batch_id, study = %lease.study_id, error = %e,
                               "local batch not handed in");
            }
        });
        if let Err(e) = ended {
            tracing::error!(worker = %self.name, error = %e, "embedded worker stopped");
        }
    }

    fn write<R: Send + 'static>(
        &self,
        f: impl FnOnce(&rusqlite::Connection) -> Result<R, QueueError> + Send + 'static,
    ) -> Result<R, QueueError> {
        self.state.store.writer.write_blocking(f)
    }
}

impl WorkSource for Queue {
    type Error = QueueError;

    fn lease(&self) -> Result<Option<Assignment>, QueueError> {
        let events = &self.state.events;
        while !events.stopping() {
            let (leasing, worker) = (self.state.leasing, self.name.clone());
            match self.write(move |c| queue::claim(c, &worker, now_ms(), leasing)) {
                Ok(Some(batch)) => {
                    self.state.metrics.inc(&self.state.metrics.leases);
                    return Ok(Some(assignment(batch, leasing.lease_ms)));
                }
                Ok(None) => events.wait_for_work(IDLE_POLL),
                Err(QueueError::Store(StoreError::Closed)) => return Ok(None),
                Err(e) => {
                    tracing::error!(error = %e, "local claim failed");
                    events.wait_for_work(IDLE_POLL);
                }
            }
        }
        Ok(None)
    }

    fn heartbeat(&self, lease: &Assignment, runs_done: u64) -> Result<Beat, QueueError> {
        let (id, attempt, leasing) = (lease.batch_id, lease.attempt, self.state.leasing);
        let secret = lease.secret.clone();
        let beat = self.write(move |c| {
            queue::heartbeat(
                c,
                id,
                attempt,
                secret.as_str(),
                runs_done,
                now_ms(),
                leasing,
            )
        });
        match beat {
            Ok(b) if b.cancel_requested => Ok(Beat::Cancelled),
            Ok(_) => {
                self.state.metrics.inc(&self.state.metrics.heartbeats);
                Ok(Beat::Extended)
            }
            Err(QueueError::Conflict(_) | QueueError::NotFound(_) | QueueError::NotHolder(_)) => {
                Ok(Beat::Lost)
            }
            Err(e) => Err(e),
        }
    }

    fn hand_in(&self, lease: &Assignment, output: BatchOutput) -> Result<(), QueueError> {
        let (id, attempt, secret) = (lease.batch_id, lease.attempt, lease.secret.clone());
        let committed = self.write(move |c| {
            queue::commit_result(c, id, attempt, secret.as_str(), &output, now_ms())
        })?;
        self.state.metrics.inc(&self.state.metrics.results);
        if committed.study_complete {
            self.state.events.study_complete();
        }
        Ok(())
    }

    fn fail(&self, lease: &Assignment, message: &str) -> Result<(), QueueError> {
        let (id, attempt, leasing) = (lease.batch_id, lease.attempt, self.state.leasing);
        let (message, secret) = (message.to_string(), lease.secret.clone());
        self.state.metrics.inc(&self.state.metrics.failures);
        let failed = self.write(move |c| {
            queue::report_failure(c, id, attempt, secret.as_str(), &message, now_ms(), leasing)
        });
        self.state.events.work_available();
        failed
    }

    fn release(&self, lease: &Assignment) -> Result<(), QueueError> {
        let (id, attempt, secret) = (lease.batch_id, lease.attempt, lease.secret.clone());
        let released =
            self.write(move |c| queue::release(c, id, attempt, secret.as_str(), now_ms()));
        self.state.events.work_available();
        released
    }

    fn stopping(&self) -> bool {
        self.state.events.stopping()
    }

    fn now(&self) -> Instant {
        Instant::now()
    }
}

/// A claimed batch as the lease runner sees it.
fn assignment(batch: Claimed, lease_ms: i64) -> Assignment {
    Assignment {
        batch_id: batch.batch_id,
        study_id: batch.study_id,
        attempt: batch.attempt,
        secret: batch.secret,
        spec: batch.spec,
        lease: Duration::from_millis(lease_ms.max(0) as u64),
        definition: Definition::Text(batch.definition),
    }
}
