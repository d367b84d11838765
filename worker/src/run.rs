//! `vbi-worker run`: joins a vbi-server from anywhere and computes its batches.
//!
//! Each worker thread loops: lease a batch, rebuild its inputs from the study definition and
//! the batch's rows alone, evaluate it while heartbeating (the heartbeat answer says when the
//! study was cancelled), hand the result in, repeat. While the server is away it retries with
//! exponential backoff and jitter. On SIGTERM or SIGINT it stops claiming, gives its batches
//! back, and exits cleanly.

mod client;

use anyhow::Context;
use client::{Client, Refusal};
use std::collections::HashMap;
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use uuid::Uuid;
use vbi_shared::api::{Heartbeat, Lease, ResultSubmission};
use vbi_shared::batch::BatchOutput;
use vbi_shared::study::Study;

/// Flags of `vbi-worker run` (also the default command).
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// URL of the vbi-server (http or https).
    #[arg(long, env = "VBI_SERVER", default_value = "http://127.0.0.1:8080")]
    pub server: String,

    /// Worker threads, one batch each [default: the number of cores].
    #[arg(long, env = "VBI_WORKER_THREADS", value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub threads: Option<u32>,

    /// The server's worker token (sent as `Authorization: Bearer ...`).
    #[arg(long, env = "VBI_WORKER_TOKEN", hide_env_values = true)]
    pub token: Option<String>,

    /// File holding the worker token (first line), instead of --token.
    #[arg(long, env = "VBI_WORKER_TOKEN_FILE", conflicts_with = "token")]
    pub token_file: Option<PathBuf>,

    /// Name of this worker in the server's records [default: HOST-PID].
    #[arg(long, env = "VBI_WORKER_NAME")]
    pub name: Option<String>,

    /// Longest wait between retries while the server is unreachable (s).
    #[arg(long, env = "VBI_MAX_BACKOFF_SECONDS", default_value_t = 30.0)]
    pub max_backoff_seconds: f64,

    /// Wait between lease requests when the server has no work (s).
    #[arg(long, env = "VBI_IDLE_POLL_SECONDS", default_value_t = 1.0)]
    pub idle_poll_seconds: f64,

    /// Exit after this long without work (s), e.g. for a cluster job [default: never].
    #[arg(long, env = "VBI_EXIT_WHEN_IDLE_SECONDS")]
    pub exit_when_idle_seconds: Option<f64>,
}

/// Runs `vbi-worker run` until SIGTERM or SIGINT (or idle, if asked).
pub fn execute(args: Args) -> anyhow::Result<()> {
    for (flag, value) in [
        ("--max-backoff-seconds", args.max_backoff_seconds),
        ("--idle-poll-seconds", args.idle_poll_seconds),
        (
            "--exit-when-idle-seconds",
            args.exit_when_idle_seconds.unwrap_or(1.0),
        ),
    ] {
        anyhow::ensure!(
            value.is_finite() && (0.001..=86_400.0).contains(&value),
            "{flag} must be a number of seconds in [0.001, 86400], got {value}"
        );
    }
    let token = match (&args.token, &args.token_file) {
        (Some(t), _) => Some(t.trim().to_string()),
        (None, Some(path)) => Some(
            std::fs::read_to_string(path)
                .with_context(|| format!("reading --token-file {}", path.display()))?
                .lines()
                .next()
                .unwrap_or("")
                .trim()
                .to_string(),
        ),
        (None, None) => None,
    }
    .filter(|t| !t.is_empty());
    let client = Client::new(&args.server, token)?;
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(signal, stop.clone()).context("installing signal handlers")?;
    }
    let threads = args.threads.map(|n| n as usize).unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let name = args.name.clone().unwrap_or_else(default_name);
    eprintln!(
        "vbi-worker {name}: {threads} thread(s) pulling from {}",
        args.server
    );
    let shared = Arc::new(Shared {
        client,
        args,
        stop,
        studies: Mutex::default(),
    });
    let handles: Vec<_> = (0..threads)
        .map(|i| {
            let shared = shared.clone();
            let name = format!("{name}-{i}");
            std::thread::Builder::new()
                .name(name.clone())
                .spawn(move || shared.work(&name, i as u64))
        })
        .collect::<Result<_, _>>()?;
    let mut outcome = Ok(());
    for h in handles {
        match h.join() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => outcome = Err(e),
            Err(_) => outcome = Err(anyhow::anyhow!("a worker thread panicked")),
        }
    }
    eprintln!("vbi-worker {name}: stopped");
    outcome
}

/// What the worker threads share.
struct Shared {
    client: Client,
    args: Args,
    /// Set by SIGTERM/SIGINT (or a fatal error): stop claiming, give batches back.
    stop: Arc<AtomicBool>,
    /// Parsed study definitions by study id, so each is validated once.
    studies: Mutex<HashMap<Uuid, Arc<Study>>>,
}

impl Shared {
    fn stopping(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }

    /// One worker thread's loop.
    fn work(&self, name: &str, seed: u64) -> anyhow::Result<()> {
        let mut backoff = Backoff::new(self.args.max_backoff_seconds, seed);
        let mut idle_since = Instant::now();
        let mut away = false;
        while !self.stopping() {
            match self.client.lease(name) {
                Ok(Some(lease)) => {
                    if away {
                        eprintln!("{name}: server reachable again");
                        away = false;
                    }
                    backoff.reset();
                    self.run_batch(name, lease, &mut backoff);
                    idle_since = Instant::now();
                }
                Ok(None) => {
                    backoff.reset();
                    if let Some(limit) = self.args.exit_when_idle_seconds {
                        if idle_since.elapsed().as_secs_f64() >= limit {
                            return Ok(());
                        }
                    }
                    let poll = self.args.idle_poll_seconds;
                    self.sleep(Duration::from_secs_f64(
                        poll * (0.75 + 0.5 * backoff.unit()),
                    ));
                }
                Err(Refusal::Auth(message)) => {
                    self.stop.store(true, Ordering::SeqCst);
                    anyhow::bail!("the server refused this worker's token: {message}");
                }
                Err(e) => {
                    if !away {
                        eprintln!("{name}: cannot lease from the server ({e}); retrying");
                        away = true;
                    }
                    self.sleep(backoff.next_delay());
                }
            }
        }
        Ok(())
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

    fn study(&self, lease: &Lease) -> Result<Arc<Study>, String> {
        if let Some(s) = self
            .studies
            .lock()
            .ok()
            .and_then(|m| m.get(&lease.study_id).cloned())
        {
            return Ok(s);
        }
        let study = Arc::new(Study::from_value(&lease.definition).map_err(|e| e.to_string())?);
        if let Ok(mut m) = self.studies.lock() {
            if m.len() > 64 {
                m.clear(); // old studies: forget them rather than grow without bound
            }
            m.insert(lease.study_id, study.clone());
        }
        Ok(study)
    }

    /// Computes one leased batch and hands in its result, a failure, or a release.
    fn run_batch(&self, name: &str, lease: Lease, backoff: &mut Backoff) {
        let (id, attempt) = (lease.batch_id, lease.attempt);
        let study = match self.study(&lease) {
            Ok(s) => s,
            Err(e) => {
                let message = format!("the worker cannot use the study definition: {e}");
                let _ = self.client.failure(id, attempt, &message);
                return;
            }
        };
        let beat_every = Duration::from_secs_f64((lease.lease_seconds / 3.0).max(0.01));
        let mut last_beat = Instant::now();
        let mut give_back = false;
        let mut observer = |runs_done: u64| {
            if self.stopping() {
                give_back = true;
                return ControlFlow::Break(());
            }
            if last_beat.elapsed() >= beat_every {
                last_beat = Instant::now();
                match self.client.heartbeat(id, &Heartbeat { attempt, runs_done }) {
                    Ok(answer) if answer.cancel_requested => {
                        give_back = true;
                        return ControlFlow::Break(());
                    }
                    Ok(_) => {}
                    // The lease is gone (expired and reclaimed): the work would be refused.
                    Err(Refusal::Conflict(_)) | Err(Refusal::NotFound(_)) => {
                        return ControlFlow::Break(())
                    }
                    // A missed heartbeat is not fatal; the next one may get through.
                    Err(_) => {}
                }
            }
            ControlFlow::Continue(())
        };
        match study.evaluate(&lease.spec, &mut observer) {
            Ok(Some(output)) => {
                self.hand_in(name, id, attempt, output, lease.lease_seconds, backoff)
            }
            Ok(None) if give_back => {
                let _ = self.client.release(id, attempt);
            }
            Ok(None) => {}
            Err(e) => {
                eprintln!("{name}: batch {id} failed: {e}");
                let _ = self.client.failure(id, attempt, &e.to_string());
            }
        }
    }

    /// Submits a result, retrying while the server is away and the lease may still be alive.
    fn hand_in(
        &self,
        name: &str,
        id: i64,
        attempt: u32,
        output: BatchOutput,
        lease_seconds: f64,
        backoff: &mut Backoff,
    ) {
        let submission = ResultSubmission { attempt, output };
        // Past the lease (plus slack for a server that was down), the result would be refused.
        let give_up = Instant::now() + Duration::from_secs_f64(lease_seconds * 2.0 + 5.0);
        loop {
            match self.client.result(id, &submission) {
                Ok(_) => return,
                Err(Refusal::Transport(e)) | Err(Refusal::Server(e))
                    if Instant::now() < give_up =>
                {
                    eprintln!("{name}: handing in batch {id} failed ({e}); retrying");
                    std::thread::sleep(backoff.next_delay());
                }
                Err(e) => {
                    eprintln!("{name}: result of batch {id} not accepted: {e}");
                    return;
                }
            }
        }
    }
}

fn default_name() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "worker".into());
    format!("{host}-{}", std::process::id())
}

/// Exponential backoff with full jitter: delays grow 0.1 s, 0.2 s, 0.4 s ... up to the cap,
/// each drawn uniformly below its bound so many workers do not retry in step.
struct Backoff {
    attempt: u32,
    cap: f64,
    state: u64,
}

impl Backoff {
    fn new(cap_seconds: f64, seed: u64) -> Backoff {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0);
        Backoff {
            attempt: 0,
            cap: cap_seconds,
            state: (nanos ^ (seed.wrapping_add(1)).wrapping_mul(0x9E37_79B9_7F4A_7C15)) | 1,
        }
    }

    fn reset(&mut self) {
        self.attempt = 0;
    }

    /// A uniform number in [0, 1) (xorshift64*; quality is ample for jitter).
    fn unit(&mut self) -> f64 {
        self.state ^= self.state >> 12;
        self.state ^= self.state << 25;
        self.state ^= self.state >> 27;
        (self.state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// The bound of the current attempt (s), before jitter.
    fn bound(&self) -> f64 {
        (0.1 * 2f64.powi(self.attempt.min(30) as i32)).min(self.cap)
    }

    fn next_delay(&mut self) -> Duration {
        let bound = self.bound();
        self.attempt += 1;
        Duration::from_secs_f64(bound * (0.5 + 0.5 * self.unit()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backoff_grows_to_the_cap_with_jitter_and_resets() {
        let mut b = Backoff::new(2.0, 7);
        let delays: Vec<f64> = (0..10).map(|_| b.next_delay().as_secs_f64()).collect();
        // Each delay lies in [bound/2, bound] with bound = min(0.1 * 2^k, 2).
        for (k, d) in delays.iter().enumerate() {
            let bound = (0.1 * 2f64.powi(k as i32)).min(2.0);
            assert!(*d >= bound / 2.0 && *d <= bound, "delay {k} = {d}");
        }
        assert!(delays[9] >= 1.0, "capped delays stay near the cap");
        b.reset();
        assert!(b.next_delay().as_secs_f64() <= 0.1);
    }

    #[test]
    fn jitter_is_uniform_enough() {
        let mut b = Backoff::new(1.0, 3);
        let n = 10_000;
        let mean = (0..n).map(|_| b.unit()).sum::<f64>() / n as f64;
        // The mean of n uniforms has standard deviation 1 / sqrt(12 n) = 0.0029.
        assert!((mean - 0.5).abs() < 0.015, "mean {mean}");
    }
}
