//! Embedded workers: threads of the server that compute batches like any `vbi-worker`, through
//! the same queue operations (claim, heartbeat, result, release) but without HTTP, so one
//! command gives a working system on one machine.

use crate::app::AppState;
use crate::queue::{self, Claimed, QueueError};
use crate::time::now_ms;
use std::ops::ControlFlow;
use std::sync::atomic::Ordering;
use std::sync::{Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Longest an idle embedded worker sleeps before looking for work again.
const IDLE_POLL: Duration = Duration::from_millis(500);

/// Wakes idle embedded workers when work may have appeared.
#[derive(Debug, Default)]
pub struct Doorbell {
    rings: Mutex<u64>,
    bell: Condvar,
}

impl Doorbell {
    /// Wakes every waiting worker.
    pub fn ring(&self) {
        if let Ok(mut n) = self.rings.lock() {
            *n += 1;
        }
        self.bell.notify_all();
    }

    /// Waits for a ring, or `timeout`.
    fn wait(&self, timeout: Duration) {
        if let Ok(n) = self.rings.lock() {
            let seen = *n;
            let _ = self.bell.wait_timeout_while(n, timeout, |n| *n == seen);
        }
    }
}

/// The running embedded workers.
pub struct LocalWorkers {
    threads: Vec<JoinHandle<()>>,
}

impl LocalWorkers {
    /// Waits for every thread to release or finish its batch and stop.
    pub fn join(self) {
        for t in self.threads {
            let _ = t.join();
        }
    }
}

/// Starts `count` embedded worker threads.
pub fn start(state: AppState, count: usize) -> LocalWorkers {
    let threads = (0..count)
        .filter_map(|i| {
            let state = state.clone();
            std::thread::Builder::new()
                .name(format!("vbi-local-worker-{i}"))
                .spawn(move || work(state, format!("local-{}-{i}", std::process::id())))
                .ok()
        })
        .collect();
    LocalWorkers { threads }
}

fn work(state: AppState, name: String) {
    while !state.stopping.load(Ordering::SeqCst) {
        let leasing = state.leasing;
        let worker = name.clone();
        let claimed = state
            .store
            .writer
            .write_blocking(move |c| queue::claim(c, &worker, now_ms(), leasing));
        match claimed {
            Ok(Some(batch)) => {
                state.metrics.inc(&state.metrics.leases);
                if let Err(e) = compute(&state, &batch) {
                    tracing::warn!(batch = batch.batch_id, study = %batch.study_id, error = %e,
                                   "local batch not handed in");
                }
            }
            Ok(None) => state.work_available.wait(IDLE_POLL),
            Err(QueueError::Store(crate::store::StoreError::Closed)) => return,
            Err(e) => {
                tracing::error!(error = %e, "local claim failed");
                state.work_available.wait(IDLE_POLL);
            }
        }
    }
}

/// Computes one leased batch and hands in its result, a failure or a release.
fn compute(state: &AppState, batch: &Claimed) -> Result<(), QueueError> {
    let (id, attempt) = (batch.batch_id, batch.attempt);
    let study = match state.study(batch.study_id, &batch.definition) {
        Ok(study) => study,
        Err(e) => {
            let message = format!("the study definition does not parse: {e}");
            let leasing = state.leasing;
            return state.store.writer.write_blocking(move |c| {
                queue::report_failure(c, id, attempt, &message, now_ms(), leasing)
            });
        }
    };
    let beat_every = Duration::from_millis((state.leasing.lease_ms / 3).max(1) as u64);
    let mut last_beat = Instant::now();
    let mut stop = false;
    let mut observer = |runs_done: u64| {
        if state.stopping.load(Ordering::SeqCst) {
            stop = true;
            return ControlFlow::Break(());
        }
        if last_beat.elapsed() >= beat_every {
            last_beat = Instant::now();
            let leasing = state.leasing;
            let beat = state.store.writer.write_blocking(move |c| {
                queue::heartbeat(c, id, attempt, runs_done, now_ms(), leasing)
            });
            match beat {
                Ok(b) if !b.cancel_requested => state.metrics.inc(&state.metrics.heartbeats),
                Ok(_) => {
                    stop = true;
                    return ControlFlow::Break(());
                }
                // The lease is lost (expired and reclaimed): stop wasting work on it.
                Err(_) => return ControlFlow::Break(()),
            }
        }
        ControlFlow::Continue(())
    };
    match study.evaluate(&batch.spec, &mut observer) {
        Ok(Some(output)) => {
            let committed = state
                .store
                .writer
                .write_blocking(move |c| queue::commit_result(c, id, attempt, &output, now_ms()))?;
            state.metrics.inc(&state.metrics.results);
            if committed.study_complete {
                state.aggregate_now.notify_one();
            }
            Ok(())
        }
        Ok(None) if stop => {
            let released = state
                .store
                .writer
                .write_blocking(move |c| queue::release(c, id, attempt, now_ms()));
            state.work_available.ring();
            released
        }
        Ok(None) => Ok(()),
        Err(e) => {
            let message = e.to_string();
            let leasing = state.leasing;
            state.metrics.inc(&state.metrics.failures);
            state.work_available.ring();
            state.store.writer.write_blocking(move |c| {
                queue::report_failure(c, id, attempt, &message, now_ms(), leasing)
            })
        }
    }
}
