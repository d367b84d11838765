//! `vbi-worker run`: joins a vbi-server from anywhere and computes its batches.
//!
//! Each worker thread loops: lease a batch, rebuild its inputs from the study definition and
//! the batch's rows alone, evaluate it while heartbeating (the heartbeat answer says when the
//! study was cancelled), hand the result in, repeat. The threads' leases, heartbeats and
//! hand-ins travel together, one exchange per round trip (`run/exchange.rs`, docs/service.md
//! §3.11), or on their single routes to a server without exchanges. While the server is away
//! it retries with exponential backoff and jitter. On SIGTERM or SIGINT it stops claiming,
//! gives its batches back, and exits cleanly.

mod backoff;
mod client;
mod exchange;
mod source;

use crate::connection::{Endpoint, Role};
use anyhow::Context;
use client::{Client, Refusal};
use exchange::Exchanges;
use source::{Remote, Shared};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use vbi_shared::lease::{self, StudyCache};

/// Longest long poll a worker asks for (s): the connection's whole-request timeout is 300 s.
const MAX_LEASE_WAIT_SECONDS: f64 = 240.0;

/// Parsed studies a worker keeps (the least recently used is parsed again when needed).
const CACHED_STUDIES: usize = 64;

/// Flags of `vbi-worker run` (also the default command).
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// Worker threads, one batch each [default: the number of cores].
    #[arg(long, env = "VBI_WORKER_THREADS", value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub threads: Option<u32>,

    /// Name of this worker in the server's records [default: HOST-PID].
    #[arg(long, env = "VBI_WORKER_NAME")]
    pub name: Option<String>,

    /// Longest wait between retries while the server is unreachable (s).
    #[arg(long, env = "VBI_MAX_BACKOFF_SECONDS", default_value_t = 30.0)]
    pub max_backoff_seconds: f64,

    /// Longest the server may hold a lease request while it has no work (s): a long poll,
    /// answered as soon as a batch is leasable, so an idle worker starts new work at once. An
    /// idle worker stops within this long of SIGTERM. 0 polls instead (--idle-poll-seconds).
    #[arg(long, env = "VBI_LEASE_WAIT_SECONDS", default_value_t = 5.0)]
    pub lease_wait_seconds: f64,

    /// Wait between lease requests when the server has no work and did not hold the request
    /// (--lease-wait-seconds 0, or a server without long polls) (s).
    #[arg(long, env = "VBI_IDLE_POLL_SECONDS", default_value_t = 1.0)]
    pub idle_poll_seconds: f64,

    /// Exit after this long without work (s), e.g. for a cluster job [default: never].
    #[arg(long, env = "VBI_EXIT_WHEN_IDLE_SECONDS")]
    pub exit_when_idle_seconds: Option<f64>,
}

/// Runs `vbi-worker run` against `remote` until SIGTERM or SIGINT (or idle, if asked).
pub fn execute(args: Args, remote: &Endpoint) -> anyhow::Result<()> {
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
    let wait = args.lease_wait_seconds;
    anyhow::ensure!(
        wait.is_finite() && (0.0..=MAX_LEASE_WAIT_SECONDS).contains(&wait),
        "--lease-wait-seconds must be a number of seconds in [0, {MAX_LEASE_WAIT_SECONDS}], got {wait}"
    );
    let client = Arc::new(Client::new(&remote.server, remote.token(Role::Worker)?)?);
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
        remote.server
    );
    let exchanges = Exchanges::start(client.clone()).context("starting the exchange lanes")?;
    let shared = Arc::new(Shared {
        client,
        exchanges,
        args,
        stop,
    });
    let studies = Arc::new(StudyCache::new(CACHED_STUDIES));
    let handles: Vec<_> = (0..threads)
        .map(|i| {
            let source = Remote::new(shared.clone(), format!("{name}-{i}"), i as u64);
            let studies = studies.clone();
            std::thread::Builder::new()
                .name(source.name().to_string())
                .spawn(move || work(&source, &studies))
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
    shared.exchanges.close();
    eprintln!("vbi-worker {name}: stopped");
    outcome
}

/// One worker thread: leases and computes batches until told to stop.
fn work(source: &Remote, studies: &StudyCache) -> anyhow::Result<()> {
    let ended = lease::run_worker(source, studies, |lease, outcome| {
        if let Err(e) = outcome {
            eprintln!(
                "{}: batch {} not handed back: {e}",
                source.name(),
                lease.batch_id
            );
        }
    });
    match ended {
        Ok(()) => Ok(()),
        Err(Refusal::Auth(message)) => {
            anyhow::bail!("the server refused this worker's token: {message}")
        }
        Err(e) => Err(e.into()),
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
