//! The running server: shared state, the background tasks (reaper, aggregator, embedded
//! workers) and the HTTP listener, with a graceful shutdown.

use crate::auth::Tokens;
use crate::config::Config;
use crate::guard::Guard;
use crate::limits::{Gates, Limits};
use crate::metrics::Metrics;
use crate::queue::{Leasing, QueueError};
use crate::store::Store;
use crate::verify::Verification;
use crate::{aggregate, local_workers, queue, routes, time};
use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::Notify;
use uuid::Uuid;
use vbi_shared::study::Study;
use vbi_shared::validation::ValidationErrors;

/// Everything a request handler or background task needs; cheap to clone.
#[derive(Clone)]
pub struct AppState {
    /// The database.
    pub store: Store,
    /// Lease length and attempts.
    pub leasing: Leasing,
    /// Client and worker tokens.
    pub tokens: Arc<Tokens>,
    /// Base rows per batch, when the operator fixed it.
    pub rows_per_batch: Option<u32>,
    /// Body limit of client requests (bytes).
    pub max_body_bytes: usize,
    /// Body limit of worker results (bytes).
    pub max_result_bytes: usize,
    /// What one request may ask.
    pub limits: Limits,
    /// Allowed hosts and origins.
    pub guard: Arc<Guard>,
    /// How often handed-in results are recomputed.
    pub verification: Verification,
    /// Permits of the work that runs on blocking threads for one request.
    pub gates: Arc<Gates>,
    /// Parsed studies, by id, so a definition is validated once per process.
    pub studies: Arc<Mutex<HashMap<Uuid, Arc<Study>>>>,
    /// Rung when a study may be complete, so the aggregator looks now rather than later.
    pub aggregate_now: Arc<Notify>,
    /// Rung when work is submitted or released, to wake idle embedded workers.
    pub work_available: Arc<local_workers::Doorbell>,
    /// Counters for `/metrics`.
    pub metrics: Arc<Metrics>,
    /// Set once shutdown begins: embedded workers release their batches and stop.
    pub stopping: Arc<AtomicBool>,
}

impl AppState {
    /// The state of a server on `store` listening on `addr`: tokens read and checked, limits
    /// and browser guard from `config`.
    pub fn new(config: &Config, store: Store, addr: SocketAddr) -> anyhow::Result<AppState> {
        let tokens = Tokens::from_config(config)?;
        if !config.listen.ip().is_loopback() && !tokens.complete() {
            anyhow::bail!(
                "refusing to listen on {} without tokens: beyond loopback both --client-token and \
                 --worker-token (or their files or VBI_CLIENT_TOKEN / VBI_WORKER_TOKEN) are required",
                config.listen
            );
        }
        Ok(AppState {
            store,
            leasing: Leasing {
                lease_ms: (config.lease_seconds * 1000.0).round() as i64,
                max_attempts: config.max_attempts,
            },
            tokens: Arc::new(tokens),
            rows_per_batch: config.rows_per_batch,
            max_body_bytes: config.max_body_bytes,
            max_result_bytes: config.max_result_bytes,
            limits: config.limits,
            guard: Arc::new(Guard::new(
                &config.allowed_hosts,
                &config.allowed_origins,
                addr,
            )),
            verification: config.verification,
            gates: Arc::new(Gates::new(&config.limits, &config.verification)),
            studies: Arc::default(),
            aggregate_now: Arc::new(Notify::new()),
            work_available: Arc::default(),
            metrics: Arc::default(),
            stopping: Arc::default(),
        })
    }

    /// The parsed study of a stored definition (cached).
    pub fn study(&self, id: Uuid, definition: &str) -> Result<Arc<Study>, ValidationErrors> {
        if let Some(s) = self.studies.lock().ok().and_then(|m| m.get(&id).cloned()) {
            return Ok(s);
        }
        let study = Arc::new(Study::from_json_str(definition)?);
        if let Ok(mut m) = self.studies.lock() {
            m.insert(id, study.clone());
        }
        Ok(study)
    }

    /// Forgets a deleted or finished study's parsed form.
    pub fn forget(&self, id: Uuid) {
        if let Ok(mut m) = self.studies.lock() {
            m.remove(&id);
        }
    }
}

/// Runs the server until SIGTERM or SIGINT.
pub async fn run(config: Config) -> anyhow::Result<()> {
    let store = Store::open(&config.database, config.synchronous)?;
    let listener = tokio::net::TcpListener::bind(config.listen).await?;
    let addr: SocketAddr = listener.local_addr()?;
    let state = AppState::new(&config, store, addr)?;
    if let Err(e) = crate::health::probe_write(&state.store).await {
        tracing::error!(error = %e, database = %config.database.display(),
                        "the database cannot be written: /healthz answers 503 and every change \
                         is refused until it can");
    }
    tokio::spawn(reaper(state.clone()));
    tokio::spawn(aggregate::run(state.clone()));
    let workers = config.local_workers.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let local = local_workers::start(state.clone(), workers);
    tracing::info!(%addr, database = %config.database.display(), local_workers = workers,
                   "vbi-server listening");
    // The test harness and scripts read the bound address from this line.
    println!("listening on http://{addr}");
    // Small request/answer pairs: without TCP_NODELAY, Nagle's algorithm meets delayed ACKs
    // and every round trip waits milliseconds for nothing.
    let listener = axum::serve::ListenerExt::tap_io(listener, |tcp| {
        let _ = tcp.set_nodelay(true);
    });
    axum::serve(listener, routes::router(state.clone()))
        .with_graceful_shutdown(shutdown_signal())
        .await?;
    tracing::info!("shutting down: releasing local batches and checkpointing");
    state.stopping.store(true, Ordering::SeqCst);
    state.work_available.ring();
    tokio::task::spawn_blocking(move || local.join()).await?;
    state.store.writer.checkpoint().await?;
    Ok(())
}

/// Puts expired leases back in the queue, and looks for complete studies left unaggregated.
async fn reaper(state: AppState) {
    let period = Duration::from_millis((state.leasing.lease_ms / 4).clamp(50, 1_000) as u64);
    let mut tick = tokio::time::interval(period);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tick.tick().await;
        let leasing = state.leasing;
        let reaped = state
            .store
            .writer
            .write(move |c| queue::reap(c, time::now_ms(), leasing))
            .await;
        match reaped {
            Ok(ids) if !ids.is_empty() => {
                tracing::warn!(batches = ?ids, "leases expired; batches requeued");
                state
                    .metrics
                    .add(&state.metrics.leases_expired, ids.len() as u64);
                state.work_available.ring();
                state.aggregate_now.notify_one();
            }
            Ok(_) => {}
            Err(QueueError::Store(crate::store::StoreError::Closed)) => return,
            Err(e) => tracing::error!(error = %e, "reaper failed"),
        }
    }
}

async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {},
        _ = term => {},
    }
}
