//! Embedded workers: threads of the server that compute batches like any `vbi-worker`, with the
//! same lease runner, through the same lease service as the HTTP routes rather than HTTP, so
//! one command gives a working system on one machine.

use crate::queue::{Claimed, QueueError, Refusal};
use crate::services::leases::{LeaseError, Leases};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tokio::runtime::Handle;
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

/// Starts `count` embedded worker threads over `leases`, whose requests run on `runtime`.
pub(crate) fn start(leases: &Leases, runtime: Handle, count: usize) -> LocalWorkers {
    let threads = (0..count)
        .filter_map(|i| {
            let source = Local {
                leases: leases.clone(),
                runtime: runtime.clone(),
                name: crate::settings::sizing::embedded_worker_name(i),
            };
            std::thread::Builder::new()
                .name(format!("vbi-local-worker-{i}"))
                .spawn(move || source.work())
                .ok()
        })
        .collect();
    LocalWorkers { threads }
}

/// The lease service as a work source for one embedded worker.
struct Local {
    leases: Leases,
    runtime: Handle,
    name: String,
}

impl Local {
    fn work(&self) {
        let ended = lease::run_worker(self, self.leases.studies(), |lease, outcome| {
            if let Err(e) = outcome {
                tracing::warn!(batch = lease.batch_id, study = %lease.study_id, error = %e,
                               "local batch not handed in");
            }
        });
        if let Err(e) = ended {
            tracing::error!(worker = %self.name, error = %e, "embedded worker stopped");
        }
    }
}

impl WorkSource for Local {
    type Error = LeaseError;

    fn lease(&self) -> Result<Option<Assignment>, LeaseError> {
        let events = self.leases.events();
        while !events.stopping() {
            match self.runtime.block_on(self.leases.claim(&self.name)) {
                Ok(Some(batch)) => {
                    return Ok(Some(assignment(batch, self.leases.leasing().lease_ms)));
                }
                Ok(None) => events.wait_for_work(IDLE_POLL),
                Err(e) if e.is_closed() => return Ok(None),
                Err(e) => {
                    tracing::error!(error = %e, "local claim failed");
                    events.wait_for_work(IDLE_POLL);
                }
            }
        }
        Ok(None)
    }

    fn heartbeat(&self, lease: &Assignment, runs_done: u64) -> Result<Beat, LeaseError> {
        let beat = self.runtime.block_on(self.leases.heartbeat(
            lease.batch_id,
            lease.attempt,
            lease.secret.clone(),
            runs_done,
        ));
        match beat {
            Ok(b) if b.cancel_requested => Ok(Beat::Cancelled),
            Ok(_) => Ok(Beat::Extended),
            Err(e) if lost(&e) => Ok(Beat::Lost),
            Err(e) => Err(e.into()),
        }
    }

    fn hand_in(&self, lease: &Assignment, output: BatchOutput) -> Result<(), LeaseError> {
        self.runtime
            .block_on(self.leases.hand_in(
                lease.batch_id,
                lease.attempt,
                lease.secret.clone(),
                Arc::new(output),
                false,
            ))
            .map(drop)
    }

    fn fail(&self, lease: &Assignment, message: &str) -> Result<(), LeaseError> {
        Ok(self.runtime.block_on(self.leases.fail(
            lease.batch_id,
            lease.attempt,
            lease.secret.clone(),
            message.to_string(),
        ))?)
    }

    fn release(&self, lease: &Assignment) -> Result<(), LeaseError> {
        Ok(self.runtime.block_on(self.leases.release(
            lease.batch_id,
            lease.attempt,
            lease.secret.clone(),
        ))?)
    }

    fn stopping(&self) -> bool {
        self.leases.events().stopping()
    }

    fn now(&self) -> Instant {
        Instant::now()
    }
}

/// Whether a heartbeat's refusal means the lease is no longer this worker's.
fn lost(e: &QueueError) -> bool {
    matches!(
        e.refusal(),
        Some(Refusal::Conflict | Refusal::NotFound | Refusal::NotHolder)
    )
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
