//! The HTTP API as a work source for one worker thread: leases with backoff while the server is
//! away and long polls while it has no work; results handed in with retries while the lease
//! may still be alive. Leases, heartbeats and hand-ins travel in the process's exchanges
//! (`exchange.rs`), failures and releases on their single routes.

use super::backoff::Backoff;
use super::client::{Client, Refusal};
use super::exchange::Exchanges;
use super::Args;
use std::cell::{Cell, RefCell};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use vbi_shared::api::{HandIn, Heartbeat, Lease};
use vbi_shared::batch::BatchOutput;
use vbi_shared::lease::{Assignment, Beat, Definition, WorkSource};

/// What the worker threads share.
pub(super) struct Shared {
    pub(super) client: Arc<Client>,
    /// The exchanges every thread's leases, heartbeats and hand-ins go through.
    pub(super) exchanges: Exchanges,
    pub(super) args: Args,
    /// Set by SIGTERM/SIGINT (or a fatal error): stop claiming, give batches back.
    pub(super) stop: Arc<AtomicBool>,
}

/// One worker thread's view of the server.
pub(super) struct Remote {
    shared: Arc<Shared>,
    name: String,
    backoff: RefCell<Backoff>,
    away: Cell<bool>,
    /// The long poll asked of the server; zero once the server refused it (polling instead).
    wait: Cell<Duration>,
    /// The batch granted with the last hand-in, for the next lease.
    next: RefCell<Option<Lease>>,
}

impl Remote {
    /// The source of thread `name`; `seed` decorrelates its retry jitter from other threads'.
    pub(super) fn new(shared: Arc<Shared>, name: String, seed: u64) -> Remote {
        let backoff = Backoff::new(shared.args.max_backoff_seconds, seed);
        let wait = Duration::from_secs_f64(shared.args.lease_wait_seconds);
        Remote {
            shared,
            name,
            backoff: RefCell::new(backoff),
            away: Cell::new(false),
            wait: Cell::new(wait),
            next: RefCell::new(None),
        }
    }

    /// This thread's name (its worker name on the server).
    pub(super) fn name(&self) -> &str {
        &self.name
    }

    /// Sleeps up to `d`, waking early when asked to stop.
    fn sleep(&self, d: Duration) {
        let end = Instant::now() + d;
        while !self.stopping() {
            let now = Instant::now();
            if now >= end {
                return;
            }
            std::thread::sleep((end - now).min(Duration::from_millis(50)));
        }
    }

    fn reachable(&self) {
        if self.away.replace(false) {
            eprintln!("{}: server reachable again", self.name);
        }
        self.backoff.borrow_mut().reset();
    }
}

impl WorkSource for Remote {
    type Error = Refusal;

    fn lease(&self) -> Result<Option<Assignment>, Refusal> {
        if let Some(next) = self.next.take() {
            if !self.stopping() {
                return Ok(Some(assignment(next)));
            }
            // Stopping: give back the batch granted with the last hand-in.
            let client = &self.shared.client;
            if let Err(e) = client.release(next.batch_id, &next.secret, next.attempt) {
                eprintln!("{}: batch {} not released: {e}", self.name, next.batch_id);
            }
        }
        let idle_since = Instant::now();
        let exit_after = self
            .shared
            .args
            .exit_when_idle_seconds
            .map(Duration::from_secs_f64);
        while !self.stopping() {
            // A long poll, never past the time to exit when idle.
            let wait = match exit_after {
                Some(limit) => self
                    .wait
                    .get()
                    .min(limit.saturating_sub(idle_since.elapsed())),
                None => self.wait.get(),
            };
            let asked = Instant::now();
            match self.shared.exchanges.lease(&self.name, wait) {
                Ok(Some(lease)) => {
                    self.reachable();
                    return Ok(Some(assignment(lease)));
                }
                Ok(None) => {
                    self.reachable();
                    if exit_after.is_some_and(|limit| idle_since.elapsed() >= limit) {
                        return Ok(None);
                    }
                    // A server that held the request has waited already: ask again at once.
                    // One that answered early (no long polls, none left, or stopping) is
                    // polled.
                    if asked.elapsed() < wait / 2 || wait.is_zero() {
                        let poll = self.shared.args.idle_poll_seconds;
                        let jitter = 0.75 + 0.5 * self.backoff.borrow_mut().unit();
                        self.sleep(Duration::from_secs_f64(poll * jitter));
                    }
                }
                Err(refusal @ Refusal::Auth(_)) => {
                    self.shared.stop.store(true, Ordering::SeqCst);
                    return Err(refusal);
                }
                Err(Refusal::Rejected(e)) if !self.wait.get().is_zero() => {
                    // E.g. a `wait` over the server's bound: poll instead.
                    eprintln!(
                        "{}: the server refused a long poll ({e}); polling every \
                         --idle-poll-seconds instead",
                        self.name
                    );
                    self.wait.set(Duration::ZERO);
                }
                Err(e) => {
                    if !self.away.replace(true) {
                        eprintln!(
                            "{}: cannot lease from the server ({e}); retrying",
                            self.name
                        );
                    }
                    let delay = self.backoff.borrow_mut().next_delay();
                    self.sleep(delay);
                }
            }
        }
        Ok(None)
    }

    fn heartbeat(&self, lease: &Assignment, runs_done: u64) -> Result<Beat, Refusal> {
        let beat = Heartbeat {
            attempt: lease.attempt,
            runs_done,
        };
        // Heartbeats go every lease/3: wait for an answer no longer than that, so a dead
        // connection costs one missed beat, not the lease.
        let timeout = (lease.lease / 3).clamp(Duration::from_millis(500), Duration::from_secs(60));
        let exchanges = &self.shared.exchanges;
        match exchanges.heartbeat(lease.batch_id, &lease.secret, &beat, timeout) {
            Ok(answer) if answer.cancel_requested => Ok(Beat::Cancelled),
            Ok(_) => Ok(Beat::Extended),
            Err(Refusal::Conflict(_) | Refusal::NotFound(_)) => Ok(Beat::Lost),
            Err(e) => Err(e),
        }
    }

    /// Submits the outputs, retrying while the server is away and the lease may still be alive;
    /// asks for the thread's next batch in the same exchange unless it is stopping.
    fn hand_in(&self, lease: &Assignment, output: BatchOutput) -> Result<(), Refusal> {
        let id = lease.batch_id;
        let hand_in = HandIn {
            batch_id: id,
            secret: lease.secret.clone(),
            attempt: lease.attempt,
            output,
        };
        // A third of the lease, as a heartbeat: a dead connection costs one try, not the lease.
        let timeout = (lease.lease / 3).clamp(Duration::from_millis(500), Duration::from_secs(60));
        // Past the lease (plus slack for a server that was down), the result would be refused.
        let give_up = Instant::now() + lease.lease * 2 + Duration::from_secs(5);
        loop {
            let ask_next = !self.stopping() && self.next.borrow().is_none();
            let name = ask_next.then_some(self.name.as_str());
            let (ack, next) = self.shared.exchanges.hand_in(&hand_in, name, timeout);
            if next.is_some() {
                self.reachable();
                self.next.replace(next);
            }
            match ack {
                Ok(_) => return Ok(()),
                Err(Refusal::Transport(e) | Refusal::Server(e)) if Instant::now() < give_up => {
                    eprintln!(
                        "{}: handing in batch {id} failed ({e}); retrying",
                        self.name
                    );
                    let delay = self.backoff.borrow_mut().next_delay();
                    std::thread::sleep(delay);
                }
                Err(e) => return Err(e),
            }
        }
    }

    fn fail(&self, lease: &Assignment, message: &str) -> Result<(), Refusal> {
        eprintln!("{}: batch {} failed: {message}", self.name, lease.batch_id);
        self.shared
            .client
            .failure(lease.batch_id, &lease.secret, lease.attempt, message)
    }

    fn release(&self, lease: &Assignment) -> Result<(), Refusal> {
        self.shared
            .client
            .release(lease.batch_id, &lease.secret, lease.attempt)
    }

    fn stopping(&self) -> bool {
        self.shared.stop.load(Ordering::SeqCst)
    }

    fn now(&self) -> Instant {
        Instant::now()
    }
}

/// A lease as the lease runner sees it; a lease length that is not a duration counts as zero
/// (the runner then heartbeats as often as it may).
fn assignment(lease: Lease) -> Assignment {
    Assignment {
        batch_id: lease.batch_id,
        study_id: lease.study_id,
        attempt: lease.attempt,
        secret: lease.secret,
        spec: lease.spec,
        lease: Duration::try_from_secs_f64(lease.lease_seconds).unwrap_or(Duration::ZERO),
        definition: Definition::Json(lease.definition),
    }
}
