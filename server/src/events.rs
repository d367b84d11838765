//! The server's events: work may be available, a study may be complete or want its
//! convergence check, shutdown has begun. A narrow handle every floor above may hold.

use std::pin::Pin;
use std::sync::{Condvar, Mutex, PoisonError};
use std::time::Duration;
use tokio::sync::futures::Notified;
use tokio::sync::Notify;
use tokio_util::sync::CancellationToken;

/// The server's events, one place for everything a background task or a waiting request waits
/// for: embedded workers and long polls of `POST /v1/leases` wait for work (or shutdown), the
/// aggregator for complete studies (or shutdown), and every task for shutdown.
#[derive(Debug, Default)]
pub struct Events {
    /// Counts the times work may have appeared; embedded worker threads wait for it to change.
    work: Mutex<u64>,
    work_bell: Condvar,
    /// Rung with `work_bell`, for the requests that wait for work (docs/service.md §3.3).
    work_notify: Notify,
    /// Cancelled once the listener stops accepting: waiting lease requests answer at once, so
    /// that they do not hold up the graceful shutdown.
    draining: CancellationToken,
    /// Rung when a study may be complete.
    complete: Notify,
    /// Rung when a study was accepted and waits for its convergence check.
    check: Notify,
    /// Cancelled once shutdown begins.
    shutdown: CancellationToken,
}

impl Events {
    /// Work was submitted, released or requeued: wakes idle embedded workers and waiting lease
    /// requests.
    pub fn work_available(&self) {
        *self.work.lock().unwrap_or_else(PoisonError::into_inner) += 1;
        self.work_bell.notify_all();
        self.work_notify.notify_waiters();
    }

    /// A ticket for the next ring of [`Events::work_available`], for a request that looks for
    /// work and waits if there is none: taken (and enabled) *before* looking, it completes on
    /// any ring after it was taken, so work that appears between the look and the wait is not
    /// missed.
    pub fn next_work(&self) -> Pin<Box<Notified<'_>>> {
        let mut ticket = Box::pin(self.work_notify.notified());
        ticket.as_mut().enable();
        ticket
    }

    /// The listener has stopped accepting: waiting lease requests answer now.
    pub fn drain(&self) {
        self.draining.cancel();
    }

    /// Resolves once the listener has stopped accepting, or shutdown has begun.
    pub async fn draining(&self) {
        tokio::select! {
            _ = self.draining.cancelled() => {},
            _ = self.shutdown.cancelled() => {},
        }
    }

    /// Waits (blocking the thread) until work may be available, shutdown begins, or `timeout`.
    pub fn wait_for_work(&self, timeout: Duration) {
        let rings = self.work.lock().unwrap_or_else(PoisonError::into_inner);
        let seen = *rings;
        let _ = self.work_bell.wait_timeout_while(rings, timeout, |n| {
            *n == seen && !self.shutdown.is_cancelled()
        });
    }

    /// A study may be complete: wakes the aggregator.
    pub fn study_complete(&self) {
        self.complete.notify_one();
    }

    /// Waits until a study may be complete, or `timeout`; `false` once shutdown has begun.
    pub async fn wait_for_complete(&self, timeout: Duration) -> bool {
        tokio::select! {
            _ = self.shutdown.cancelled() => false,
            _ = tokio::time::timeout(timeout, self.complete.notified()) => true,
        }
    }

    /// A study was accepted: wakes the convergence checker.
    pub fn check_wanted(&self) {
        self.check.notify_one();
    }

    /// Waits until a study may want its check, or `timeout`; `false` once shutdown has begun.
    pub async fn wait_for_check(&self, timeout: Duration) -> bool {
        tokio::select! {
            _ = self.shutdown.cancelled() => false,
            _ = tokio::time::timeout(timeout, self.check.notified()) => true,
        }
    }

    /// Begins shutdown: every waiting task wakes and stops.
    pub fn shut_down(&self) {
        self.shutdown.cancel();
        self.work_available();
    }

    /// Whether shutdown has begun.
    pub fn stopping(&self) -> bool {
        self.shutdown.is_cancelled()
    }

    /// Resolves once shutdown has begun.
    pub async fn stopped(&self) {
        self.shutdown.cancelled().await
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use std::time::Instant;

    #[test]
    fn waiting_for_work_ends_on_a_ring_or_on_shutdown() {
        let events = Arc::new(Events::default());
        let e = events.clone();
        let waiter = std::thread::spawn(move || {
            let start = Instant::now();
            e.wait_for_work(Duration::from_secs(30));
            start.elapsed()
        });
        std::thread::sleep(Duration::from_millis(50));
        events.work_available();
        assert!(waiter.join().unwrap() < Duration::from_secs(10));
        events.shut_down();
        let start = Instant::now();
        events.wait_for_work(Duration::from_secs(30));
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "shutdown ends waits"
        );
        assert!(events.stopping());
    }

    #[tokio::test]
    async fn a_work_ticket_taken_before_a_ring_completes_and_draining_ends_waits() {
        let events = Events::default();
        let ticket = events.next_work();
        // Rung after the ticket was taken, before anyone awaits it: not missed.
        events.work_available();
        let rung = tokio::time::timeout(Duration::from_secs(30), ticket).await;
        assert!(rung.is_ok(), "the ring was missed");
        // A ticket taken after the ring waits for the next one.
        let later = events.next_work();
        let waited = tokio::time::timeout(Duration::from_millis(50), later).await;
        assert!(waited.is_err(), "completed without a ring");
        events.drain();
        let drained = tokio::time::timeout(Duration::from_secs(30), events.draining()).await;
        assert!(drained.is_ok());
        assert!(!events.stopping(), "draining is not shutdown");
    }

    #[tokio::test]
    async fn the_aggregator_wait_ends_on_completion_or_shutdown() {
        let events = Events::default();
        events.study_complete();
        assert!(events.wait_for_complete(Duration::from_secs(30)).await);
        events.shut_down();
        assert!(!events.wait_for_complete(Duration::from_secs(30)).await);
    }
}
