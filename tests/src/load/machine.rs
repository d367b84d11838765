//! One simulated machine of the capacity simulation (docs/service.md §6): T worker threads
//! behind one coalescing sender, as `vbi-worker run` with many threads speaks
//! `POST /v1/exchanges` (docs/service.md §3.11). While an exchange is in flight the sender
//! gathers its threads' hand-ins, heartbeats and lease requests and sends them together in the
//! next. A long poll (`wait`) goes out only when nothing but lease requests is pending, and it
//! never holds a hand-in back: while it waits, hand-ins and heartbeats go in an exchange of
//! their own (answered at once).

use super::http::{Answer, Pool};
use super::{work, Counts, Plan, Report};
use std::future::Future;
use std::io;
use std::pin::Pin;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};
use tokio::sync::{oneshot, Notify};
use tokio::task::JoinHandle;
use vbi_shared::api::{
    Exchange, ExchangeAnswer, ExchangeHeartbeat, HandIn, Lease, MAX_EXCHANGE_ITEMS,
};
use vbi_shared::study::Study;

/// What every machine of a simulation shares: the server's connections, the study, the
/// counters and the plan.
pub(super) struct Crowd {
    /// Connections for the long polls.
    pub(super) polls: Pool,
    /// Connections for the exchanges answered at once (with results or heartbeats).
    pub(super) rounds: Pool,
    /// The study, to compute the batches.
    pub(super) study: Arc<Study>,
    /// The simulation's counters.
    pub(super) counts: Arc<Counts>,
    /// The simulation's latencies.
    pub(super) report: Arc<Report>,
    /// Set once every batch is in.
    pub(super) done: Arc<AtomicBool>,
    /// What to simulate.
    pub(super) plan: Plan,
    /// When the study was submitted.
    pub(super) start: Instant,
}

/// A thread's request for a batch, waiting for the next exchange.
struct Asked {
    worker: String,
    since: Instant,
    reply: oneshot::Sender<Lease>,
}

/// The items of one exchange (or waiting for the next one), each with when it was queued.
#[derive(Default)]
struct Items {
    results: Vec<(HandIn, Instant)>,
    heartbeats: Vec<ExchangeHeartbeat>,
    leases: Vec<Asked>,
}

/// What the threads have queued for the sender; `closed` once the sender has stopped.
#[derive(Default)]
struct Pending {
    items: Items,
    closed: bool,
}

/// An exchange in flight: its items back, the answer, and when it left.
type Round = Pin<Box<dyn Future<Output = (Items, io::Result<Answer>, Instant)> + Send>>;

/// One machine: its threads' names and the queue its sender empties.
pub(super) struct Machine {
    index: usize,
    threads: usize,
    crowd: Crowd,
    pending: Mutex<Pending>,
    wake: Notify,
}

impl Machine {
    /// Machine `index` of `threads` worker threads.
    pub(super) fn new(index: usize, threads: usize, crowd: Crowd) -> Arc<Machine> {
        Arc::new(Machine {
            index,
            threads,
            crowd,
            pending: Mutex::new(Pending::default()),
            wake: Notify::new(),
        })
    }

    /// Starts the sender and the threads (`m{machine}-t{thread}`); they end once every batch
    /// is in.
    pub(super) fn spawn(self: Arc<Machine>) -> Vec<JoinHandle<()>> {
        let mut tasks = vec![tokio::spawn(self.clone().send())];
        for t in 0..self.threads {
            let name = format!("m{}-t{t}", self.index);
            tasks.push(tokio::spawn(self.clone().thread(name)));
        }
        tasks
    }

    fn lock(&self) -> MutexGuard<'_, Pending> {
        self.pending.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// One thread: asks for a batch (with the result of the last one), computes it, again.
    async fn thread(self: Arc<Machine>, name: String) {
        let mut result = None;
        loop {
            let Some(lease) = self.ask(&name, result.take()).await else {
                return;
            };
            result = self.compute(lease).await;
        }
    }

    /// Queues `result` and a request for a batch for the same exchange; waits for the lease.
    /// `None` once the load is over.
    async fn ask(&self, name: &str, result: Option<HandIn>) -> Option<Lease> {
        let (reply, answer) = oneshot::channel();
        {
            let mut pending = self.lock();
            if pending.closed || self.crowd.done.load(Ordering::Relaxed) {
                return None;
            }
            let now = Instant::now();
            pending.items.results.extend(result.map(|r| (r, now)));
            pending.items.leases.push(Asked {
                worker: name.to_string(),
                since: now,
                reply,
            });
        }
        self.wake.notify_one();
        answer.await.ok()
    }

    /// Computes the batch and sleeps its emulated time, queueing its heartbeats; the result.
    async fn compute(&self, lease: Lease) -> Option<HandIn> {
        let c = &self.crowd;
        let beat = |runs_done| {
            c.counts.heartbeats.fetch_add(1, Ordering::Relaxed);
            self.lock().items.heartbeats.push(ExchangeHeartbeat {
                batch_id: lease.batch_id,
                secret: lease.secret.clone(),
                attempt: lease.attempt,
                runs_done,
            });
            self.wake.notify_one();
            std::future::ready(())
        };
        let output = work(&c.study, &lease, c.plan.run_ms, &c.counts, beat).await?;
        Some(HandIn {
            batch_id: lease.batch_id,
            secret: lease.secret,
            attempt: lease.attempt,
            output,
        })
    }

    /// The coalescing sender: at most one exchange answered at once and one long poll in
    /// flight, each taking everything its kind may carry from the queue when it leaves.
    async fn send(self: Arc<Machine>) {
        let wait = self.crowd.plan.wait_seconds;
        let (mut round, mut poll): (Option<Round>, Option<Round>) = (None, None);
        // A long poll answered early with no batch pauses the next one (as `vbi-worker`
        // pauses); a failed exchange pauses both kinds.
        let (mut poll_after, mut retry_after) = (Instant::now(), Instant::now());
        while !self.crowd.done.load(Ordering::Relaxed) {
            let now = Instant::now();
            if now >= retry_after {
                let mut pending = self.lock();
                let items = &mut pending.items;
                if round.is_none() && !(items.results.is_empty() && items.heartbeats.is_empty()) {
                    round = Some(self.round(take(items, true), 0.0));
                } else if round.is_none()
                    && poll.is_none()
                    && now >= poll_after
                    && !items.leases.is_empty()
                {
                    poll = Some(self.round(take(items, false), wait));
                }
            }
            let pause = retry_after.max(poll_after);
            let event = tokio::select! {
                out = flight(&mut round) => Some((out, false)),
                out = flight(&mut poll) => Some((out, true)),
                () = self.wake.notified() => None,
                () = tokio::time::sleep_until(pause.into()), if pause > now => None,
            };
            let Some(((items, answer, sent), polled)) = event else {
                continue;
            };
            *(if polled { &mut poll } else { &mut round }) = None;
            match self.settle(items, answer) {
                Settled::Failed => retry_after = Instant::now() + Duration::from_millis(100),
                Settled::Granted(0) if polled && sent.elapsed().as_secs_f64() < wait / 2.0 => {
                    poll_after = Instant::now() + Duration::from_millis(200)
                }
                Settled::Granted(_) => {}
            }
        }
        // The threads still waiting for a batch stop (their replies are dropped).
        let mut pending = self.lock();
        pending.closed = true;
        pending.items = Items::default();
    }

    /// Sends `items` as one exchange (a long poll of `wait` seconds when it carries only
    /// lease requests); the future gives the items back with the answer and when it left.
    fn round(&self, items: Items, wait: f64) -> Round {
        let c = &self.crowd;
        let exchange = Exchange {
            results: items.results.iter().map(|(r, _)| r.clone()).collect(),
            heartbeats: items.heartbeats.clone(),
            leases: items.leases.iter().map(|a| a.worker.clone()).collect(),
        };
        let count = exchange.results.len() + exchange.heartbeats.len() + exchange.leases.len();
        c.counts.requests.fetch_add(1, Ordering::Relaxed);
        c.counts.exchanges.fetch_add(1, Ordering::Relaxed);
        c.counts
            .exchange_items
            .fetch_add(count as u64, Ordering::Relaxed);
        let body = serde_json::to_vec(&exchange).unwrap_or_default();
        let pool = if wait > 0.0 { &c.polls } else { &c.rounds }.clone();
        let path = format!("/v1/exchanges?wait={wait}");
        Box::pin(async move {
            let sent = Instant::now();
            let answer = pool.send("POST", &path, &[], &body).await;
            (items, answer, sent)
        })
    }

    /// Hands the answer's outcomes to the counters and the threads; lease requests not
    /// granted go back in the queue (as do the results and lease requests of a failed
    /// exchange).
    fn settle(&self, items: Items, answer: io::Result<Answer>) -> Settled {
        let c = &self.crowd;
        let answer = answer
            .ok()
            .filter(|a| a.status == 200)
            .and_then(|a| serde_json::from_slice::<ExchangeAnswer>(&a.body).ok())
            .filter(|a| {
                (a.results.len(), a.heartbeats.len(), a.leases.len())
                    == (
                        items.results.len(),
                        items.heartbeats.len(),
                        items.leases.len(),
                    )
            });
        let Some(answer) = answer else {
            c.counts.errors.fetch_add(1, Ordering::Relaxed);
            let mut pending = self.lock();
            pending.items.results.extend(items.results);
            pending.items.leases.extend(items.leases);
            return Settled::Failed;
        };
        let mut refused = 0;
        for ((_, since), outcome) in items.results.iter().zip(&answer.results) {
            match &outcome.ack {
                Some(ack) => {
                    c.report.hand_in_latency.push(*since);
                    c.counts.handed_in(ack.duplicate, c.start);
                }
                None => refused += 1,
            }
        }
        refused += answer
            .heartbeats
            .iter()
            .filter(|h| h.answer.is_none())
            .count();
        let (mut granted, mut again) = (0, Vec::new());
        for (asked, outcome) in items.leases.into_iter().zip(answer.leases) {
            match outcome.lease {
                Some(lease) => {
                    c.report.lease_latency.push(asked.since);
                    c.counts.leases.fetch_add(1, Ordering::Relaxed);
                    granted += 1;
                    // A thread gone (the load over) leaves its batch to expire.
                    let _ = asked.reply.send(lease);
                }
                None => {
                    refused += usize::from(outcome.problem.is_some());
                    // Asked again, timed from now (as a worker's next long poll is).
                    again.push(Asked {
                        since: Instant::now(),
                        ..asked
                    });
                }
            }
        }
        c.counts.errors.fetch_add(refused as u64, Ordering::Relaxed);
        if !again.is_empty() {
            self.lock().items.leases.extend(again);
            self.wake.notify_one();
        }
        Settled::Granted(granted)
    }
}

/// What an exchange came to.
enum Settled {
    /// No usable answer: its items were queued again.
    Failed,
    /// Answered, with this many batches leased.
    Granted(usize),
}

/// Takes from `items` what the next exchange carries, at most [`MAX_EXCHANGE_ITEMS`] of each
/// kind: everything when `all`, else only the lease requests (a long poll).
fn take(items: &mut Items, all: bool) -> Items {
    let first = |n: usize| n.min(MAX_EXCHANGE_ITEMS);
    let mut taken = Items {
        leases: items.leases.drain(..first(items.leases.len())).collect(),
        ..Items::default()
    };
    if all {
        taken.results = items.results.drain(..first(items.results.len())).collect();
        taken.heartbeats = items
            .heartbeats
            .drain(..first(items.heartbeats.len()))
            .collect();
    }
    taken
}

/// The answer of the exchange in `slot`, never when there is none.
async fn flight(slot: &mut Option<Round>) -> (Items, io::Result<Answer>, Instant) {
    match slot {
        Some(round) => round.await,
        None => std::future::pending().await,
    }
}
