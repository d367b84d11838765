//! Exchanges: the lease requests, heartbeats and hand-ins of every worker thread of this
//! process, sent together, one `POST /v1/exchanges` per round trip (docs/service.md §3.11).
//!
//! A worker thread hands its item to [`Exchanges`] and blocks on its own answer. Two lanes, each
//! one sender thread with at most one exchange in flight, take the pending items, so the items
//! that come while an exchange is in flight all go in the lane's next one:
//!
//! - the **prompt lane** sends as soon as a hand-in or a heartbeat is pending: every pending
//!   hand-in and heartbeat and every pending lease request (at most
//!   [`MAX_EXCHANGE_ITEMS`] of each, and hand-ins of at most 8 MiB of output; a larger one
//!   goes alone on its own route), without `wait`, so the server answers at once;
//! - the **poll lane** sends the lease requests alone, only while no hand-in or heartbeat is
//!   pending, as a long poll of the shortest wait its requests have left.
//!
//! So a hand-in or a heartbeat never waits behind a long poll: it goes on the prompt lane (its
//! own connection) while the poll is held. A lease request the server could not grant goes back
//! to the queue until its own wait is over, and is then answered "no work", as a `204` at the
//! bound would be; it is answered so at once when the server answered a long poll early without
//! granting anything (a server that does not hold requests, or is stopping), as an early `204`
//! is. A hand-in also asks for its thread's next batch in the same exchange (the server commits
//! results before it grants leases), so a busy thread costs one round trip per batch, not two.
//!
//! A failed exchange (transport error, `5xx`, token refused, `wait` refused) gives each of its
//! items that refusal, and each thread goes on as after its single route's (backoff, retries,
//! stopping). A server without the route (`404` to the whole exchange, an older server) is
//! spoken to through the single routes for the rest of the run, said once on stderr.

use super::client::{Client, Refusal};
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{sync_channel, RecvTimeoutError, SyncSender};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use vbi_shared::api::{
    Exchange, ExchangeAnswer, ExchangeHeartbeat, HandIn, Heartbeat, HeartbeatAnswer, Lease,
    LeaseSecret, ResultAck, ResultSubmission, MAX_EXCHANGE_ITEMS,
};

/// How much of its wait a lease request may have left and still count as done waiting: a
/// server's timer may answer a poll a little before the wait asked.
const WAIT_SLACK: Duration = Duration::from_millis(20);

/// How long beyond its wait a long poll's answer may take (as for `POST /v1/leases`).
const POLL_SLACK: Duration = Duration::from_secs(30);

/// The shortest time a prompt exchange that carries hand-ins waits for its answer: a large
/// result must have time to travel.
const MIN_HAND_IN_TIMEOUT: Duration = Duration::from_secs(5);

/// Most output a prompt exchange carries (bytes of JSON), well under the server's default
/// `--max-exchange-bytes` (64 MiB); a hand-in larger alone goes on its own route.
const HAND_IN_BYTES: usize = 8 << 20;

/// The longest JSON of one output value with its comma (`-1.2345678901234567e-308,`).
const BYTES_PER_VALUE: usize = 25;

/// What an item's thread hears back: the server's answer, or that it has no exchanges.
enum Reply<T> {
    Answered(Result<T, Refusal>),
    Unsupported,
}

/// A thread that wants a batch, waiting until `deadline` at most.
struct LeaseAsk {
    worker: String,
    deadline: Instant,
    reply: SyncSender<Reply<Option<Lease>>>,
}

/// A heartbeat whose thread waits `timeout` for the answer.
struct BeatAsk {
    beat: ExchangeHeartbeat,
    timeout: Duration,
    reply: SyncSender<Reply<HeartbeatAnswer>>,
}

/// A hand-in, with the thread's name when it wants its next batch in the same exchange.
struct HandInAsk {
    hand_in: HandIn,
    next: Option<String>,
    timeout: Duration,
    reply: SyncSender<HandInReply>,
}

/// The answer to a hand-in, and the next batch of its thread if one was granted.
struct HandInReply {
    ack: Reply<ResultAck>,
    next: Option<Lease>,
}

/// The items waiting for a lane.
#[derive(Default)]
struct Queue {
    hand_ins: VecDeque<HandInAsk>,
    beats: VecDeque<BeatAsk>,
    leases: VecDeque<LeaseAsk>,
    closed: bool,
}

impl Queue {
    /// Whether the prompt lane has something to send.
    fn prompt(&self) -> bool {
        !self.hand_ins.is_empty() || !self.beats.is_empty()
    }
}

/// What the threads and the lanes share.
struct Inner {
    client: Arc<Client>,
    queue: Mutex<Queue>,
    wake: Condvar,
    /// The server answered `404` to an exchange: single routes from then on.
    unsupported: AtomicBool,
}

/// The exchanges of one worker process: its threads' items coalesced by two sender lanes.
pub(super) struct Exchanges {
    inner: Arc<Inner>,
    lanes: Mutex<Vec<JoinHandle<()>>>,
}

impl Exchanges {
    /// Starts the two lanes sending to `client`'s server.
    pub(super) fn start(client: Arc<Client>) -> std::io::Result<Exchanges> {
        let inner = Arc::new(Inner {
            client,
            queue: Mutex::default(),
            wake: Condvar::new(),
            unsupported: AtomicBool::new(false),
        });
        let mut lanes = Vec::new();
        for (name, lane) in [
            ("exchange-prompt", prompt_lane as fn(&Inner)),
            ("exchange-poll", poll_lane),
        ] {
            let inner = inner.clone();
            let spawned = std::thread::Builder::new().name(name.into());
            lanes.push(spawned.spawn(move || lane(&inner))?);
        }
        Ok(Exchanges {
            inner,
            lanes: Mutex::new(lanes),
        })
    }

    /// Stops the lanes once every thread's item has been answered, and waits for them.
    pub(super) fn close(&self) {
        self.inner.lock().closed = true;
        self.inner.wake.notify_all();
        let lanes = std::mem::take(&mut *self.lanes.lock().unwrap_or_else(|e| e.into_inner()));
        for lane in lanes {
            let _ = lane.join();
        }
    }

    /// Asks for a batch for `worker`, waiting up to `wait` while the server has none; `None`
    /// when it had no work (as `Client::lease`).
    pub(super) fn lease(&self, worker: &str, wait: Duration) -> Result<Option<Lease>, Refusal> {
        if !self.unsupported() {
            let (reply, answer) = sync_channel(1);
            self.inner.push(|q| {
                q.leases.push_back(LeaseAsk {
                    worker: worker.to_string(),
                    deadline: Instant::now() + wait,
                    reply,
                })
            });
            match answer.recv() {
                Ok(Reply::Answered(answer)) => return answer,
                Ok(Reply::Unsupported) => {}
                Err(_) => return Err(lanes_gone()),
            }
        }
        self.inner.client.lease(worker, wait)
    }

    /// Extends a lease, waiting at most `timeout` for the answer (as `Client::heartbeat`).
    pub(super) fn heartbeat(
        &self,
        batch: i64,
        secret: &LeaseSecret,
        beat: &Heartbeat,
        timeout: Duration,
    ) -> Result<HeartbeatAnswer, Refusal> {
        if !self.unsupported() {
            let (reply, answer) = sync_channel(1);
            let beat = ExchangeHeartbeat {
                batch_id: batch,
                secret: secret.clone(),
                attempt: beat.attempt,
                runs_done: beat.runs_done,
            };
            self.inner.push(|q| {
                q.beats.push_back(BeatAsk {
                    beat,
                    timeout,
                    reply,
                })
            });
            match answer.recv_timeout(timeout) {
                Ok(Reply::Answered(answer)) => return answer,
                Ok(Reply::Unsupported) => {}
                Err(RecvTimeoutError::Timeout) => {
                    return Err(Refusal::Transport(format!(
                        "no answer to the heartbeat within {} s",
                        timeout.as_secs_f64()
                    )))
                }
                Err(RecvTimeoutError::Disconnected) => return Err(lanes_gone()),
            }
        }
        self.inner.client.heartbeat(batch, secret, beat, timeout)
    }

    /// Hands in a result, waiting at most `timeout` for the answer of its exchange; with
    /// `next`, the name of its thread, also asks for that thread's next batch. Gives the answer
    /// and the next batch, if one was granted. A result over [`HAND_IN_BYTES`] goes on its own
    /// route (bounded by the server's `--max-result-bytes`).
    pub(super) fn hand_in(
        &self,
        hand_in: &HandIn,
        next: Option<&str>,
        timeout: Duration,
    ) -> (Result<ResultAck, Refusal>, Option<Lease>) {
        if !self.unsupported() && json_bytes(hand_in) <= HAND_IN_BYTES {
            let (reply, answer) = sync_channel(1);
            self.inner.push(|q| {
                q.hand_ins.push_back(HandInAsk {
                    hand_in: hand_in.clone(),
                    next: next.map(str::to_string),
                    timeout,
                    reply,
                })
            });
            match answer.recv() {
                Ok(HandInReply {
                    ack: Reply::Answered(ack),
                    next,
                }) => return (ack, next),
                Ok(HandInReply {
                    ack: Reply::Unsupported,
                    ..
                }) => {}
                Err(_) => return (Err(lanes_gone()), None),
            }
        }
        let submission = ResultSubmission {
            attempt: hand_in.attempt,
            output: hand_in.output.clone(),
        };
        let client = &self.inner.client;
        (
            client.result(hand_in.batch_id, &hand_in.secret, &submission),
            None,
        )
    }

    fn unsupported(&self) -> bool {
        self.inner.unsupported.load(Ordering::SeqCst)
    }
}

impl Inner {
    fn lock(&self) -> MutexGuard<'_, Queue> {
        self.queue.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Adds an item to the queue and wakes the lanes.
    fn push(&self, add: impl FnOnce(&mut Queue)) {
        add(&mut self.lock());
        self.wake.notify_all();
    }

    /// Waits until `ready` holds of the queue, then takes from it; `None` once the queue is
    /// closed and `ready` does not hold.
    fn take<T>(&self, ready: fn(&Queue) -> bool, take: impl FnOnce(&mut Queue) -> T) -> Option<T> {
        let mut queue = self.lock();
        while !ready(&queue) {
            if queue.closed {
                return None;
            }
            queue = self.wake.wait(queue).unwrap_or_else(|e| e.into_inner());
        }
        let taken = take(&mut queue);
        drop(queue);
        self.wake.notify_all();
        Some(taken)
    }

    /// Sends one exchange of these items and answers each of them.
    fn send(&self, hand_ins: Vec<HandInAsk>, beats: Vec<BeatAsk>, leases: Vec<LeaseAsk>) {
        let now = Instant::now();
        let wait = if hand_ins.is_empty() && beats.is_empty() {
            let left = leases
                .iter()
                .map(|a| a.deadline.saturating_duration_since(now));
            left.min().unwrap_or_default()
        } else {
            Duration::ZERO
        };
        let timeout = if wait.is_zero() {
            prompt_timeout(
                hand_ins.iter().map(|a| a.timeout),
                beats.iter().map(|a| a.timeout),
            )
        } else {
            POLL_SLACK
        };
        let mut exchange = Exchange::default();
        let mut tickets = Vec::with_capacity(hand_ins.len());
        for ask in hand_ins {
            if let Some(name) = &ask.next {
                exchange.leases.push(name.clone());
            }
            exchange.results.push(ask.hand_in);
            tickets.push((ask.next.is_some(), ask.reply));
        }
        exchange
            .leases
            .extend(leases.iter().map(|a| a.worker.clone()));
        let beats: Vec<_> = beats
            .into_iter()
            .map(|a| {
                exchange.heartbeats.push(a.beat);
                a.reply
            })
            .collect();
        let answer = match self.unsupported.load(Ordering::SeqCst) {
            // Items queued before their threads learnt it: to the single routes too.
            true => Err(Refusal::NotFound("no exchanges".into())),
            false => (self.client.exchange(&exchange, wait, timeout))
                .and_then(|answer| matches(&exchange, answer)),
        };
        let answer = match answer {
            Ok(answer) => answer,
            Err(refusal) => {
                let refusal = match refusal {
                    Refusal::NotFound(detail) => {
                        if !self.unsupported.swap(true, Ordering::SeqCst) {
                            eprintln!(
                                "vbi-worker: the server has no POST /v1/exchanges ({detail}); \
                                 using the single routes for the rest of the run"
                            );
                        }
                        None
                    }
                    other => Some(other),
                };
                for (_, ticket) in tickets {
                    let ack = failed(&refusal);
                    let _ = ticket.send(HandInReply { ack, next: None });
                }
                for ticket in beats {
                    let _ = ticket.send(failed(&refusal));
                }
                for ask in leases {
                    let _ = ask.reply.send(failed(&refusal));
                }
                return;
            }
        };
        let granted = answer.leases.iter().any(|o| o.lease.is_some());
        let mut lease_outcomes = answer.leases.into_iter();
        for ((asked_next, ticket), outcome) in tickets.into_iter().zip(answer.results) {
            let ack = match (outcome.ack, outcome.problem) {
                (Some(ack), _) => Ok(ack),
                (None, Some(problem)) => Err(Refusal::of_problem(&problem)),
                (None, None) => Err(Refusal::Server(
                    "a result answered with neither ack nor problem".into(),
                )),
            };
            let next = match asked_next {
                true => lease_outcomes.next().and_then(|o| o.lease),
                false => None,
            };
            let _ = ticket.send(HandInReply {
                ack: Reply::Answered(ack),
                next,
            });
        }
        for (ticket, outcome) in beats.into_iter().zip(answer.heartbeats) {
            let beat = match (outcome.answer, outcome.problem) {
                (Some(answer), _) => Ok(answer),
                (None, Some(problem)) => Err(Refusal::of_problem(&problem)),
                (None, None) => Err(Refusal::Server(
                    "a heartbeat answered with neither answer nor problem".into(),
                )),
            };
            let _ = ticket.send(Reply::Answered(beat));
        }
        let early = !wait.is_zero() && !granted && now.elapsed() < wait / 2;
        let mut again = Vec::new();
        for (ask, outcome) in leases.into_iter().zip(lease_outcomes) {
            let answer = match (outcome.lease, outcome.problem) {
                (Some(lease), _) => Ok(Some(lease)),
                (None, Some(problem)) => Err(Refusal::of_problem(&problem)),
                (None, None) if early || waited(ask.deadline, Instant::now()) => Ok(None),
                (None, None) => {
                    again.push(ask);
                    continue;
                }
            };
            let _ = ask.reply.send(Reply::Answered(answer));
        }
        if !again.is_empty() {
            self.push(|q| {
                for ask in again.into_iter().rev() {
                    q.leases.push_front(ask);
                }
            });
        }
    }
}

/// The prompt lane: sends every pending item whenever a hand-in or a heartbeat is pending.
fn prompt_lane(inner: &Inner) {
    while let Some((hand_ins, beats, leases)) = inner.take(Queue::prompt, |q| {
        let hand_ins = take_hand_ins(&mut q.hand_ins);
        let beats = take(&mut q.beats, MAX_EXCHANGE_ITEMS);
        let prefetched = hand_ins.iter().filter(|a| a.next.is_some()).count();
        let leases = take(&mut q.leases, MAX_EXCHANGE_ITEMS - prefetched);
        (hand_ins, beats, leases)
    }) {
        inner.send(hand_ins, beats, leases);
    }
}

/// The poll lane: long polls the pending lease requests while nothing else is pending.
fn poll_lane(inner: &Inner) {
    let ready = |q: &Queue| !q.prompt() && !q.leases.is_empty();
    while let Some(leases) = inner.take(ready, |q| take(&mut q.leases, MAX_EXCHANGE_ITEMS)) {
        inner.send(Vec::new(), Vec::new(), leases);
    }
}

/// The first hand-ins of `queue`, at most [`MAX_EXCHANGE_ITEMS`] and no more than
/// [`HAND_IN_BYTES`] of output between them (each one queued is within it, so one always goes).
fn take_hand_ins(queue: &mut VecDeque<HandInAsk>) -> Vec<HandInAsk> {
    let mut bytes = 0;
    let mut n = 0;
    for ask in queue.iter().take(MAX_EXCHANGE_ITEMS) {
        bytes += json_bytes(&ask.hand_in);
        if bytes > HAND_IN_BYTES {
            break;
        }
        n += 1;
    }
    take(queue, n)
}

/// An upper bound of the JSON of a hand-in's output values (bytes).
fn json_bytes(hand_in: &HandIn) -> usize {
    BYTES_PER_VALUE * hand_in.output.values.len()
}

/// The first `n` items of `queue` at most.
fn take<T>(queue: &mut VecDeque<T>, n: usize) -> Vec<T> {
    let n = n.min(queue.len());
    queue.drain(..n).collect()
}

/// Whether a lease request waiting until `deadline` has waited enough at `now`.
fn waited(deadline: Instant, now: Instant) -> bool {
    deadline.saturating_duration_since(now) <= WAIT_SLACK
}

/// How long a prompt exchange waits for its answer: as long as the most hurried of its items
/// would wait on its single route, and at least [`MIN_HAND_IN_TIMEOUT`] when it carries a
/// hand-in.
fn prompt_timeout(
    hand_ins: impl Iterator<Item = Duration>,
    beats: impl Iterator<Item = Duration>,
) -> Duration {
    let mut hand_ins = hand_ins.peekable();
    let floor = match hand_ins.peek() {
        Some(_) => MIN_HAND_IN_TIMEOUT,
        None => Duration::ZERO,
    };
    hand_ins
        .chain(beats)
        .min()
        .unwrap_or(MIN_HAND_IN_TIMEOUT)
        .max(floor)
}

/// The answer checked against its exchange: one outcome per item, in the order asked.
fn matches(exchange: &Exchange, answer: ExchangeAnswer) -> Result<ExchangeAnswer, Refusal> {
    let names = answer.leases.iter().map(|o| o.worker.as_str());
    let batches = |ids: &mut dyn Iterator<Item = i64>| ids.collect::<Vec<_>>();
    let in_order = answer.results.len() == exchange.results.len()
        && answer.heartbeats.len() == exchange.heartbeats.len()
        && names.eq(exchange.leases.iter().map(String::as_str))
        && batches(&mut answer.results.iter().map(|o| o.batch_id))
            == batches(&mut exchange.results.iter().map(|h| h.batch_id))
        && batches(&mut answer.heartbeats.iter().map(|o| o.batch_id))
            == batches(&mut exchange.heartbeats.iter().map(|b| b.batch_id));
    match in_order {
        true => Ok(answer),
        false => Err(Refusal::Server(
            "the exchange's answer does not list its items in the order asked".into(),
        )),
    }
}

/// The reply to every item of an exchange that failed with `refusal`; `None` when the server
/// has no exchanges (the thread then takes the single route).
fn failed<T>(refusal: &Option<Refusal>) -> Reply<T> {
    match refusal {
        Some(refusal) => Reply::Answered(Err(refusal.clone())),
        None => Reply::Unsupported,
    }
}

/// What a thread hears when the lanes are gone (they stop only after every thread).
fn lanes_gone() -> Refusal {
    Refusal::Transport("the exchange lanes have stopped".into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{BufRead, BufReader, Read, Write};
    use std::net::TcpListener;
    use vbi_shared::api::{HandInOutcome, HeartbeatOutcome, LeaseOutcome, Problem};
    use vbi_shared::batch::{BatchOutput, BatchSpec};

    /// A request the stub server got: its path (with the query) and its JSON body.
    type Seen = Arc<Mutex<Vec<(String, serde_json::Value)>>>;

    /// A stub server on loopback: each request is answered by `answer(path, body)` with a
    /// status and a JSON body (none for 204); the requests are kept in order.
    fn stub(
        answer: impl Fn(&str, &serde_json::Value) -> (u16, String) + Send + Sync + 'static,
    ) -> (Exchanges, Seen) {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let url = format!("http://{}", listener.local_addr().unwrap());
        let seen = Seen::default();
        let (answer, kept) = (Arc::new(answer), seen.clone());
        std::thread::spawn(move || {
            for stream in listener.incoming() {
                let (answer, seen) = (answer.clone(), kept.clone());
                let mut stream = stream.unwrap();
                std::thread::spawn(move || {
                    let mut reader = BufReader::new(stream.try_clone().unwrap());
                    loop {
                        let mut line = String::new();
                        if reader.read_line(&mut line).unwrap_or(0) == 0 {
                            return;
                        }
                        let path = line.split(' ').nth(1).unwrap().to_string();
                        let mut length = 0;
                        loop {
                            let mut header = String::new();
                            reader.read_line(&mut header).unwrap();
                            if header.trim().is_empty() {
                                break;
                            }
                            let lower = header.to_ascii_lowercase();
                            if let Some(n) = lower.strip_prefix("content-length:") {
                                length = n.trim().parse().unwrap();
                            }
                        }
                        let mut body = vec![0; length];
                        reader.read_exact(&mut body).unwrap();
                        let body = serde_json::from_slice(&body).unwrap();
                        seen.lock().unwrap().push((path.clone(), body));
                        let body = seen.lock().unwrap().last().unwrap().1.clone();
                        let (status, text) = answer(&path, &body);
                        let head = format!(
                            "HTTP/1.1 {status} X\r\nContent-Type: application/json\r\n\
                             Content-Length: {}\r\n\r\n",
                            text.len()
                        );
                        let _ = stream.write_all(format!("{head}{text}").as_bytes());
                    }
                });
            }
        });
        let client = Arc::new(Client::new(&url, None).unwrap());
        (Exchanges::start(client).unwrap(), seen)
    }

    fn lease_of(worker: &str) -> Lease {
        Lease {
            batch_id: worker.len() as i64,
            study_id: uuid::Uuid::from_u128(1),
            attempt: 1,
            secret: LeaseSecret::new("s"),
            spec: BatchSpec {
                phase_set: 0,
                row_start: 0,
                row_end: 1,
            },
            lease_seconds: 60.0,
            definition: serde_json::json!({}),
        }
    }

    fn problem(status: u16, detail: &str) -> Option<Problem> {
        Some(Problem {
            kind: "/problems/x".into(),
            title: "x".into(),
            status,
            detail: detail.into(),
            errors: Vec::new(),
        })
    }

    /// The answer of a server that grants `grant(name)` to each lease request, acknowledges
    /// every result and extends every heartbeat.
    fn answer(body: &serde_json::Value, grant: impl Fn(&str) -> LeaseOutcome) -> String {
        let exchange: Exchange = serde_json::from_value(body.clone()).unwrap();
        let answer = ExchangeAnswer {
            results: (exchange.results.iter())
                .map(|h| HandInOutcome {
                    batch_id: h.batch_id,
                    ack: Some(ResultAck { duplicate: false }),
                    problem: None,
                })
                .collect(),
            heartbeats: (exchange.heartbeats.iter())
                .map(|b| HeartbeatOutcome {
                    batch_id: b.batch_id,
                    answer: Some(HeartbeatAnswer {
                        cancel_requested: false,
                        lease_seconds: 60.0,
                    }),
                    problem: None,
                })
                .collect(),
            leases: exchange.leases.iter().map(|n| grant(n)).collect(),
        };
        serde_json::to_string(&answer).unwrap()
    }

    fn none(worker: &str) -> LeaseOutcome {
        LeaseOutcome {
            worker: worker.into(),
            lease: None,
            problem: None,
        }
    }

    fn hand_in(batch_id: i64) -> HandIn {
        HandIn {
            batch_id,
            secret: LeaseSecret::new("s"),
            attempt: 1,
            output: BatchOutput {
                batch: BatchSpec {
                    phase_set: 0,
                    row_start: 0,
                    row_end: 1,
                },
                values: vec![1.5],
            },
        }
    }

    /// The lease names of each exchange the stub got.
    fn names(seen: &Seen) -> Vec<Vec<String>> {
        let seen = seen.lock().unwrap();
        let names = |body: &serde_json::Value| {
            let leases = body["leases"].as_array().cloned().unwrap_or_default();
            leases
                .iter()
                .map(|n| n.as_str().unwrap().to_string())
                .collect()
        };
        seen.iter().map(|(_, body)| names(body)).collect()
    }

    #[test]
    fn the_threads_lease_requests_gather_while_an_exchange_is_in_flight() {
        // Each exchange is held 300 ms: the requests of the threads that came meanwhile all
        // go in the next one.
        let (exchanges, seen) = stub(|_, body| {
            std::thread::sleep(Duration::from_millis(300));
            (
                200,
                answer(body, |n| LeaseOutcome {
                    lease: Some(lease_of(n)),
                    ..none(n)
                }),
            )
        });
        let names_asked: Vec<String> = (0..8).map(|i| format!("w-{i}")).collect();
        let leases: Vec<_> = std::thread::scope(|s| {
            let asks: Vec<_> = (names_asked.iter())
                .map(|n| s.spawn(|| exchanges.lease(n, Duration::from_secs(5))))
                .collect();
            asks.into_iter().map(|h| h.join().unwrap()).collect()
        });
        exchanges.close();
        for (name, lease) in names_asked.iter().zip(leases) {
            assert_eq!(
                lease.unwrap(),
                Some(lease_of(name)),
                "each thread its own answer"
            );
        }
        let mut sent = names(&seen);
        assert!(
            sent.len() <= 2,
            "8 requests in {} exchanges: {sent:?}",
            sent.len()
        );
        let mut all: Vec<String> = sent.concat();
        all.sort();
        assert_eq!(all, names_asked, "each name asked once");
        sent.retain(|names| names.len() > 1);
        assert!(!sent.is_empty(), "requests shared an exchange");
    }

    #[test]
    fn a_hand_in_travels_while_a_long_poll_is_held_and_asks_for_the_next_batch() {
        // The long poll is held until the hand-in has arrived (10 s at most): had the hand-in
        // waited behind it, the poll would be answered after 10 s with nothing seen.
        let arrived = Arc::new((Mutex::new(false), Condvar::new()));
        let flag = arrived.clone();
        let (exchanges, seen) = stub(move |path, body| {
            let (seen, rang) = &*flag;
            if path.contains("wait=") {
                let seen = seen.lock().unwrap();
                let held = rang.wait_timeout_while(seen, Duration::from_secs(10), |s| !*s);
                assert!(*held.unwrap().0, "the hand-in came during the poll");
                return (200, answer(body, none));
            }
            *seen.lock().unwrap() = true;
            rang.notify_all();
            (
                200,
                answer(body, |n| LeaseOutcome {
                    lease: Some(lease_of(n)),
                    ..none(n)
                }),
            )
        });
        std::thread::scope(|s| {
            let poll = s.spawn(|| exchanges.lease("idle", Duration::from_secs(2)));
            while seen.lock().unwrap().is_empty() {
                std::thread::sleep(Duration::from_millis(5));
            }
            let (ack, next) = exchanges.hand_in(&hand_in(3), Some("busy"), Duration::from_secs(5));
            assert_eq!(ack.unwrap(), ResultAck { duplicate: false });
            assert_eq!(
                next,
                Some(lease_of("busy")),
                "the next batch came with the ack"
            );
            poll.join().unwrap().unwrap();
        });
        exchanges.close();
        let seen = seen.lock().unwrap();
        assert!(seen[0].0.starts_with("/v1/exchanges?wait="), "{seen:?}");
        assert_eq!(seen[1].0, "/v1/exchanges", "the prompt lane asks no wait");
        assert_eq!(seen[1].1["results"][0]["batch_id"], 3);
        assert_eq!(seen[1].1["leases"], serde_json::json!(["busy"]));
    }

    #[test]
    fn a_name_without_work_is_asked_for_again_until_its_own_wait_is_over() {
        // The stub holds each poll for its whole wait and has no work.
        let (exchanges, seen) = stub(|path, body| {
            let wait: f64 = path
                .split("wait=")
                .nth(1)
                .map_or(0.0, |w| w.parse().unwrap());
            std::thread::sleep(Duration::from_secs_f64(wait));
            (200, answer(body, none))
        });
        std::thread::scope(|s| {
            let short = s.spawn(|| exchanges.lease("short", Duration::from_millis(300)));
            while seen.lock().unwrap().is_empty() {
                std::thread::sleep(Duration::from_millis(1));
            }
            let long = s.spawn(|| exchanges.lease("long", Duration::from_millis(1500)));
            assert_eq!(short.join().unwrap().unwrap(), None);
            assert_eq!(long.join().unwrap().unwrap(), None);
        });
        exchanges.close();
        let sent = names(&seen);
        // "long" came while the first poll was held: it waited for the next one, and was
        // asked for again until its 1.5 s were over.
        assert_eq!(sent[0], ["short"]);
        assert!(sent[1..].iter().all(|n| n == &["long"]), "{sent:?}");
        let waits: Vec<f64> = (seen.lock().unwrap().iter())
            .map(|(path, _)| path.split("wait=").nth(1).unwrap().parse().unwrap())
            .collect();
        assert!(
            waits[0] <= 0.3,
            "the first poll waits as long as its request: {waits:?}"
        );
        assert!(waits[1] <= 1.5 && waits[1] > 0.5, "{waits:?}");
    }

    #[test]
    fn a_poll_answered_early_with_nothing_is_no_work_at_once() {
        // A server that does not hold polls: answered at once, so the thread pauses
        // --idle-poll-seconds itself instead of the lane asking again and again.
        let (exchanges, seen) = stub(|_, body| (200, answer(body, none)));
        assert_eq!(exchanges.lease("w", Duration::from_secs(30)).unwrap(), None);
        exchanges.close();
        assert_eq!(seen.lock().unwrap().len(), 1);
    }

    #[test]
    fn items_refused_get_the_refusals_of_their_single_routes() {
        let (exchanges, _) = stub(|_, body| {
            let exchange: Exchange = serde_json::from_value(body.clone()).unwrap();
            let answer = ExchangeAnswer {
                results: (exchange.results.iter())
                    .map(|h| HandInOutcome {
                        batch_id: h.batch_id,
                        ack: None,
                        problem: problem(409, "stale attempt"),
                    })
                    .collect(),
                heartbeats: (exchange.heartbeats.iter())
                    .map(|b| HeartbeatOutcome {
                        batch_id: b.batch_id,
                        answer: None,
                        problem: problem(404, "no batch"),
                    })
                    .collect(),
                leases: (exchange.leases.iter())
                    .map(|n| LeaseOutcome {
                        problem: problem(403, "quarantined"),
                        ..none(n)
                    })
                    .collect(),
            };
            (200, serde_json::to_string(&answer).unwrap())
        });
        let (ack, next) = exchanges.hand_in(&hand_in(1), None, Duration::from_secs(5));
        assert!(matches!(ack, Err(Refusal::Conflict(d)) if d == "stale attempt"));
        assert_eq!(next, None);
        let beat = Heartbeat {
            attempt: 1,
            runs_done: 4,
        };
        let secret = LeaseSecret::new("s");
        let refused = exchanges.heartbeat(1, &secret, &beat, Duration::from_secs(5));
        assert!(matches!(refused, Err(Refusal::NotFound(d)) if d == "no batch"));
        let lease = exchanges.lease("w", Duration::ZERO);
        assert!(matches!(lease, Err(Refusal::Auth(d)) if d == "quarantined"));
        exchanges.close();
    }

    #[test]
    fn a_server_without_exchanges_is_spoken_to_through_the_single_routes() {
        let (exchanges, seen) = stub(|path, _| match path {
            "/v1/leases" => (204, String::new()),
            _ => (404, r#"{"detail": "no route"}"#.into()),
        });
        assert_eq!(exchanges.lease("w", Duration::ZERO).unwrap(), None);
        assert_eq!(exchanges.lease("w", Duration::ZERO).unwrap(), None);
        exchanges.close();
        let paths: Vec<String> = seen.lock().unwrap().iter().map(|s| s.0.clone()).collect();
        assert_eq!(paths, ["/v1/exchanges", "/v1/leases", "/v1/leases"]);
    }

    #[test]
    fn hand_ins_are_taken_up_to_the_byte_budget() {
        let ask = |values: usize| {
            let mut item = hand_in(1);
            item.output.values = vec![-1.234_567_890_123_456_7e-308; values];
            let text = serde_json::to_string(&item.output.values).unwrap();
            assert!(
                text.len() <= BYTES_PER_VALUE * values + 1,
                "the bound holds"
            );
            HandInAsk {
                hand_in: item,
                next: None,
                timeout: Duration::ZERO,
                reply: sync_channel(1).0,
            }
        };
        let third = HAND_IN_BYTES / BYTES_PER_VALUE / 3;
        let mut queue: VecDeque<_> = (0..5).map(|_| ask(third)).collect();
        assert_eq!(take_hand_ins(&mut queue).len(), 3, "three thirds fit");
        assert_eq!(queue.len(), 2);
        let mut queue: VecDeque<_> = [ask(3 * third), ask(1)].into();
        assert_eq!(
            take_hand_ins(&mut queue).len(),
            1,
            "one past the budget waits"
        );
        let mut queue: VecDeque<_> = (0..300).map(|_| ask(1)).collect();
        assert_eq!(take_hand_ins(&mut queue).len(), MAX_EXCHANGE_ITEMS);
    }

    #[test]
    fn a_prompt_exchange_waits_as_long_as_its_most_hurried_item() {
        let s = Duration::from_secs;
        let ms = Duration::from_millis;
        assert_eq!(
            prompt_timeout([].into_iter(), [ms(500), s(20)].into_iter()),
            ms(500)
        );
        assert_eq!(
            prompt_timeout([s(20)].into_iter(), [s(9)].into_iter()),
            s(9)
        );
        // A hand-in has at least 5 s, however short the leases.
        assert_eq!(
            prompt_timeout([ms(500)].into_iter(), [ms(500)].into_iter()),
            s(5)
        );
        assert!(waited(Instant::now() + ms(10), Instant::now()));
        assert!(!waited(Instant::now() + s(1), Instant::now()));
    }
}
