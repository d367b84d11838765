//! The capacity simulation (docs/service.md §6): N simulated workers as async tasks speaking
//! the real protocol to a real `vbi-server` (long-poll leases, heartbeats, lease secrets,
//! hand-ins), each computing its batches for real with the shared core and then sleeping the
//! emulated compute time of the batch's runs at a stated cost per run, while a client reads the
//! study's status and results. It reports the rates, the latencies, the workers' busy
//! fraction, the server's CPU and memory and its commits, and runs until the server has every
//! batch done (a batch held for the quorum is handed in twice, by two workers).
//!
//! With one thread a machine each simulated worker speaks the single routes (a lease, its
//! heartbeats and a hand-in, one request each); with T threads a machine the workers are
//! grouped into machines whose threads send everything through one `POST /v1/exchanges` sender
//! a machine (`machine`), as `vbi-worker run` with many threads does.

pub mod http;
mod machine;

use http::Pool;
use serde_json::Value;
use std::future::Future;
use std::net::SocketAddr;
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::Notify;
use vbi_shared::api::{Heartbeat, Lease, ResultAck, ResultSubmission, LEASE_SECRET_HEADER};
use vbi_shared::batch::BatchOutput;
use vbi_shared::study::Study;

/// What to simulate.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Simulated workers (async tasks).
    pub workers: usize,
    /// Emulated compute time of one run (ms): a batch sleeps its runs times this.
    pub run_ms: f64,
    /// Most connections the workers share for their leases (long polls hold one while they
    /// wait), and as many again for heartbeats and hand-ins.
    pub connections: usize,
    /// The long poll's `wait` (s).
    pub wait_seconds: f64,
    /// Time between two client reads (status, then results).
    pub read_every: Duration,
    /// Worker threads a machine: 1 for workers that each speak the single routes, more for
    /// machines that send their threads' items in one exchange per round trip (the last
    /// machine has the remainder of `workers`).
    pub threads_per_machine: usize,
}

/// Latencies of one kind of request (s), in the order answered.
#[derive(Debug, Default)]
pub struct Latencies(Mutex<Vec<f64>>);

impl Latencies {
    fn push(&self, since: Instant) {
        if let Ok(mut l) = self.0.lock() {
            l.push(since.elapsed().as_secs_f64());
        }
    }

    /// The `q` quantile (0 to 1) in seconds, 0 when empty.
    pub fn quantile(&self, q: f64) -> f64 {
        let mut l = self.0.lock().map(|l| l.clone()).unwrap_or_default();
        if l.is_empty() {
            return 0.0;
        }
        l.sort_by(f64::total_cmp);
        l[((l.len() - 1) as f64 * q).round() as usize]
    }

    /// How many were recorded.
    pub fn count(&self) -> usize {
        self.0.lock().map(|l| l.len()).unwrap_or(0)
    }
}

/// What a simulation measured.
#[derive(Debug, Default)]
pub struct Report {
    /// Seconds from the submission to the last hand-in.
    pub seconds: f64,
    /// Leases granted.
    pub leases: u64,
    /// Hand-ins accepted as new (not duplicates): one a batch, and one more for each batch the
    /// server held for the quorum (its first hand-in is answered as new, and the batch is
    /// leased again to a second worker, docs/service.md §4.1).
    pub hand_ins: u64,
    /// Hand-ins acknowledged as duplicates (there should be none).
    pub duplicates: u64,
    /// Requests that failed (transport errors or unexpected statuses).
    pub errors: u64,
    /// Heartbeats sent.
    pub heartbeats: u64,
    /// Latencies of granted leases.
    pub lease_latency: Latencies,
    /// Latencies of hand-ins.
    pub hand_in_latency: Latencies,
    /// Latencies of the client's reads (status and results) during the load.
    pub read_latency: Latencies,
    /// Seconds the workers spent computing or sleeping a batch, summed.
    pub busy_seconds: f64,
    /// HTTP requests the workers sent: leases, heartbeats and hand-ins, or exchanges.
    pub requests: u64,
    /// Exchanges sent (`POST /v1/exchanges`), 0 with one thread a machine.
    pub exchanges: u64,
    /// Items the exchanges carried: results, heartbeats and lease requests.
    pub exchange_items: u64,
}

impl Report {
    /// The workers' busy fraction: their busy time over workers × the load's wall time.
    pub fn busy_fraction(&self, workers: usize) -> f64 {
        self.busy_seconds / (workers as f64 * self.seconds).max(f64::MIN_POSITIVE)
    }
}

#[derive(Default)]
struct Counts {
    leases: AtomicU64,
    hand_ins: AtomicU64,
    duplicates: AtomicU64,
    errors: AtomicU64,
    heartbeats: AtomicU64,
    busy_ns: AtomicU64,
    last_hand_in_ns: AtomicU64,
    requests: AtomicU64,
    exchanges: AtomicU64,
    exchange_items: AtomicU64,
}

impl Counts {
    /// Counts a hand-in the server acknowledged.
    fn handed_in(&self, duplicate: bool, start: Instant) {
        if duplicate {
            self.duplicates.fetch_add(1, Ordering::Relaxed);
            return;
        }
        self.hand_ins.fetch_add(1, Ordering::Relaxed);
        let at = start.elapsed().as_nanos() as u64;
        self.last_hand_in_ns.fetch_max(at, Ordering::Relaxed);
    }
}

/// Submits `definition` to the server at `address` and runs `plan` against it until every
/// one of its `batches` batches is handed in; returns the study's id and what was measured.
pub async fn simulate(
    address: SocketAddr,
    definition: &Value,
    batches: u64,
    plan: &Plan,
) -> Result<(String, Report), String> {
    let study = Arc::new(Study::from_value(definition).map_err(|e| e.to_string())?);
    let pool = Pool::new(address, plan.connections);
    let fenced = Pool::new(address, plan.connections);
    let reads = Pool::new(address, 2);
    let submitted = pool
        .send(
            "POST",
            "/v1/studies",
            &[],
            definition.to_string().as_bytes(),
        )
        .await
        .map_err(|e| e.to_string())?;
    if submitted.status != 201 {
        return Err(format!(
            "submission answered {}: {}",
            submitted.status,
            String::from_utf8_lossy(&submitted.body)
        ));
    }
    let id = serde_json::from_slice::<Value>(&submitted.body)
        .ok()
        .and_then(|v| v["id"].as_str().map(String::from))
        .ok_or("no study id")?;
    let start = Instant::now();
    let counts = Arc::new(Counts::default());
    let report = Arc::new(Report::default());
    let done = Arc::new(AtomicBool::new(false));
    let mut tasks = Vec::with_capacity(plan.workers);
    let threads = plan.threads_per_machine.max(1);
    if threads == 1 {
        for i in 0..plan.workers {
            let worker = Worker {
                name: format!("load-{i}"),
                pool: pool.clone(),
                fenced: fenced.clone(),
                study: study.clone(),
                counts: counts.clone(),
                report: report.clone(),
                done: done.clone(),
                plan: plan.clone(),
                start,
            };
            tasks.push(tokio::spawn(worker.run()));
        }
    } else {
        for m in 0..plan.workers.div_ceil(threads) {
            let machine = machine::Machine::new(
                m,
                threads.min(plan.workers - m * threads),
                machine::Crowd {
                    polls: pool.clone(),
                    rounds: fenced.clone(),
                    study: study.clone(),
                    counts: counts.clone(),
                    report: report.clone(),
                    done: done.clone(),
                    plan: plan.clone(),
                    start,
                },
            );
            tasks.extend(machine.spawn());
        }
    }
    // The load ends once the server has every batch done, not at the count of hand-ins: a
    // batch held for the quorum is handed in twice (docs/service.md §4.1), and its second
    // hand-in is still to come when the count first reaches the batches.
    let finished = Arc::new(Notify::new());
    let finisher = {
        let (counts, done, finished) = (counts.clone(), done.clone(), finished.clone());
        let (reads, path) = (reads.clone(), format!("/v1/studies/{id}"));
        tokio::spawn(async move {
            loop {
                tokio::time::sleep(Duration::from_millis(20)).await;
                if counts.hand_ins.load(Ordering::Relaxed) < batches {
                    continue;
                }
                let Ok(answer) = reads.send("GET", &path, &[], &[]).await else {
                    continue;
                };
                let status: Value = serde_json::from_slice(&answer.body).unwrap_or_default();
                let all_done = status["progress"]["batches"]["done"].as_u64() >= Some(batches);
                // A study that can no longer finish ends the load too (the caller's check
                // of the results says so).
                if all_done || matches!(status["state"].as_str(), Some("failed" | "cancelled")) {
                    break;
                }
            }
            done.store(true, Ordering::Relaxed);
            finished.notify_one();
        })
    };
    let reader = {
        let (report, done, id, every) = (report.clone(), done.clone(), id.clone(), plan.read_every);
        tokio::spawn(async move {
            while !done.load(Ordering::Relaxed) {
                for path in [
                    format!("/v1/studies/{id}"),
                    format!("/v1/studies/{id}/results"),
                ] {
                    let t = Instant::now();
                    if reads.send("GET", &path, &[], &[]).await.is_ok() {
                        report.read_latency.push(t);
                    }
                }
                tokio::select! {
                    _ = tokio::time::sleep(every) => {}
                    _ = finished.notified() => {}
                }
            }
        })
    };
    for task in tasks {
        task.await.map_err(|e| e.to_string())?;
    }
    let _ = finisher.await;
    let _ = reader.await;
    let mut report = Arc::try_unwrap(report).map_err(|_| "the report is still shared")?;
    let c = &counts;
    report.seconds = c.last_hand_in_ns.load(Ordering::Relaxed) as f64 * 1e-9;
    report.leases = c.leases.load(Ordering::Relaxed);
    report.hand_ins = c.hand_ins.load(Ordering::Relaxed);
    report.duplicates = c.duplicates.load(Ordering::Relaxed);
    report.errors = c.errors.load(Ordering::Relaxed);
    report.heartbeats = c.heartbeats.load(Ordering::Relaxed);
    report.busy_seconds = c.busy_ns.load(Ordering::Relaxed) as f64 * 1e-9;
    report.requests = c.requests.load(Ordering::Relaxed);
    report.exchanges = c.exchanges.load(Ordering::Relaxed);
    report.exchange_items = c.exchange_items.load(Ordering::Relaxed);
    Ok((id, report))
}

/// One simulated worker.
struct Worker {
    name: String,
    pool: Pool,
    fenced: Pool,
    study: Arc<Study>,
    counts: Arc<Counts>,
    report: Arc<Report>,
    done: Arc<AtomicBool>,
    plan: Plan,
    start: Instant,
}

impl Worker {
    /// Leases, computes, sleeps and hands in until every batch is in.
    async fn run(self) {
        let lease_path = format!("/v1/leases?wait={}", self.plan.wait_seconds);
        let body = serde_json::json!({ "worker": self.name }).to_string();
        while !self.done.load(Ordering::Relaxed) {
            let t = Instant::now();
            self.counts.requests.fetch_add(1, Ordering::Relaxed);
            let answer = match self
                .pool
                .send("POST", &lease_path, &[], body.as_bytes())
                .await
            {
                Ok(a) => a,
                Err(_) => {
                    self.counts.errors.fetch_add(1, Ordering::Relaxed);
                    tokio::time::sleep(Duration::from_millis(100)).await;
                    continue;
                }
            };
            match answer.status {
                200 => {}
                // No work within the wait (or the server's waiters are all taken): a pause
                // before asking again, as `vbi-worker` makes.
                204 => {
                    if t.elapsed().as_secs_f64() < self.plan.wait_seconds / 2.0 {
                        tokio::time::sleep(Duration::from_millis(200)).await;
                    }
                    continue;
                }
                _ => {
                    self.counts.errors.fetch_add(1, Ordering::Relaxed);
                    tokio::time::sleep(Duration::from_millis(100)).await;
                    continue;
                }
            }
            self.report.lease_latency.push(t);
            self.counts.leases.fetch_add(1, Ordering::Relaxed);
            let Ok(lease) = serde_json::from_slice::<Lease>(&answer.body) else {
                self.counts.errors.fetch_add(1, Ordering::Relaxed);
                continue;
            };
            self.compute(lease).await;
        }
    }

    /// Computes the batch for real, sleeps its emulated time with heartbeats, hands it in.
    async fn compute(&self, lease: Lease) {
        let secret = lease.secret.as_str().to_string();
        let headers = [(LEASE_SECRET_HEADER, secret.as_str())];
        let path = format!("/v1/batches/{}/heartbeat", lease.batch_id);
        let (this, fence, beat_path, attempt) = (self, &headers, &path, lease.attempt);
        let beat = move |runs_done| async move {
            let heartbeat = Heartbeat { attempt, runs_done };
            let body = serde_json::to_vec(&heartbeat).unwrap_or_default();
            this.counts.heartbeats.fetch_add(1, Ordering::Relaxed);
            this.counts.requests.fetch_add(1, Ordering::Relaxed);
            let ok = this.fenced.send("POST", beat_path, fence, &body).await;
            if !ok.is_ok_and(|a| a.status == 200) {
                this.counts.errors.fetch_add(1, Ordering::Relaxed);
            }
        };
        let Some(output) = work(&self.study, &lease, self.plan.run_ms, &self.counts, beat).await
        else {
            return;
        };
        let submission = ResultSubmission {
            attempt: lease.attempt,
            output,
        };
        let body = serde_json::to_vec(&submission).unwrap_or_default();
        let path = format!("/v1/batches/{}/result", lease.batch_id);
        let t = Instant::now();
        self.counts.requests.fetch_add(1, Ordering::Relaxed);
        match self.fenced.send("POST", &path, &headers, &body).await {
            Ok(a) if a.status == 200 => {
                self.report.hand_in_latency.push(t);
                let ack: Option<ResultAck> = serde_json::from_slice(&a.body).ok();
                let duplicate = ack.is_some_and(|a| a.duplicate);
                self.counts.handed_in(duplicate, self.start);
            }
            _ => {
                self.counts.errors.fetch_add(1, Ordering::Relaxed);
            }
        }
    }
}

/// One simulated thread's work on `lease`: computes the batch for real with the shared core,
/// then sleeps the emulated compute of its runs (`run_ms` each), calling `beat(runs_done)`
/// every third of the lease and awaiting it; adds the time to the busy total. `None` (counted as an error)
/// when the core refused the batch.
async fn work<B: Future<Output = ()>>(
    study: &Study,
    lease: &Lease,
    run_ms: f64,
    counts: &Counts,
    mut beat: impl FnMut(u64) -> B,
) -> Option<BatchOutput> {
    let busy = Instant::now();
    let output = match study.evaluate(&lease.spec, &mut |_| ControlFlow::Continue(())) {
        Ok(Some(output)) => output,
        _ => {
            counts.errors.fetch_add(1, Ordering::Relaxed);
            return None;
        }
    };
    let rows = u64::from(lease.spec.row_end - lease.spec.row_start);
    let runs = rows * u64::from(study.runs_per_row());
    let emulated = Duration::from_secs_f64(runs as f64 * run_ms * 1e-3);
    let every = Duration::from_secs_f64(lease.lease_seconds / 3.0);
    let until = busy + emulated;
    loop {
        let now = Instant::now();
        if now >= until {
            break;
        }
        tokio::time::sleep((until - now).min(every)).await;
        if Instant::now() < until {
            beat(runs / 2).await;
        }
    }
    counts
        .busy_ns
        .fetch_add(busy.elapsed().as_nanos() as u64, Ordering::Relaxed);
    Some(output)
}

/// A process's user + system CPU time (s), from `/proc/PID/stat` (clock ticks of 10 ms).
pub fn cpu_seconds(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let fields: Vec<&str> = stat
        .rsplit(')')
        .next()
        .unwrap_or("")
        .split_whitespace()
        .collect();
    let ticks = |i: usize| {
        fields
            .get(i)
            .and_then(|f| f.parse::<f64>().ok())
            .unwrap_or(0.0)
    };
    (ticks(11) + ticks(12)) / 100.0
}

/// A process's peak resident set (MB), `VmHWM` of `/proc/PID/status`.
pub fn peak_rss_mb(pid: u32) -> f64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .unwrap_or_default()
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(0.0, |kb| kb / 1024.0)
}

/// A counter of the server's `/metrics` text, 0 when absent.
pub fn metric(text: &str, name: &str) -> f64 {
    text.lines()
        .find_map(|l| l.strip_prefix(name)?.strip_prefix(' '))
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(0.0)
}
