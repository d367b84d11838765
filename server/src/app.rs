//! The composition root: builds the state from the configuration, binds the listener, and runs
//! the HTTP server with its background tasks (reaper, aggregator, convergence checker, embedded
//! workers) until shutdown, joining every one of them before it returns. `serve` holds the
//! accept loop and its bounds on slow clients, `descriptors` the descriptor limit they are
//! fitted under.

mod descriptors;
mod serve;

use crate::routes::state::AppState;
use crate::services::checks;
use crate::settings::config::Config;
use crate::settings::Connections;
use crate::store::Store;
use crate::{local_workers, queue, routes};
use std::future::Future;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;
use tokio::net::TcpListener;

/// A server ready to run: its database open and migrated, its port bound.
pub struct Application {
    state: AppState,
    listener: TcpListener,
    address: SocketAddr,
    database: PathBuf,
    local_workers: usize,
    connections: Connections,
    max_connections: usize,
}

impl Application {
    /// Raises the descriptor limit, checks the tokens, opens the database and binds the
    /// listener of `config`.
    pub async fn build(config: Config) -> anyhow::Result<Application> {
        let descriptors = descriptors::raise_to_hard_limit();
        let max_connections =
            descriptors::connections_within(config.connections.max_connections, descriptors);
        if max_connections < config.connections.max_connections as usize {
            tracing::warn!(
                max_connections,
                descriptors,
                "fewer connections than --max-connections: the descriptor limit is low"
            );
        }
        let store = Store::open(&config.database, config.synchronous)?;
        let listener = TcpListener::bind(config.listen).await?;
        let address = listener.local_addr()?;
        let state = AppState::new(&config, store, address)?;
        let _ = state
            .metrics
            .store_commits
            .set(state.store.writer.commits());
        if let Err(e) = queue::probe_write(&state.store).await {
            tracing::error!(error = %e, database = %config.database.display(),
                            "the database cannot be written: /healthz answers 503 and every \
                             change is refused until it can");
        }
        let local_workers = config.embedded_workers();
        Ok(Application {
            state,
            listener,
            address,
            database: config.database,
            local_workers,
            connections: config.connections,
            max_connections,
        })
    }

    /// The bound address (the port is the one the OS chose for `:0`).
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// The bound port.
    pub fn port(&self) -> u16 {
        self.address.port()
    }

    /// Serves until `shutdown` resolves; then stops claiming, lets in-flight requests finish
    /// (for at most the shutdown grace, then closes them), has the embedded workers release their batches, joins every background task and
    /// checkpoints the database.
    pub async fn run_until(
        self,
        shutdown: impl Future<Output = ()> + Send + 'static,
    ) -> anyhow::Result<()> {
        let Application {
            state,
            listener,
            address,
            database,
            local_workers,
            connections,
            max_connections,
        } = self;
        let reaper = tokio::spawn(reaper(state.clone()));
        let aggregator = tokio::spawn(state.results.clone().aggregate());
        let checker = tokio::spawn(checks::run(state.store.clone(), state.events.clone()));
        let runtime = tokio::runtime::Handle::current();
        let local = local_workers::start(&state.leases, runtime, local_workers);
        tracing::info!(%address, database = %database.display(), local_workers,
                       max_connections, "vbi-server listening");
        let events = state.events.clone();
        serve::serve(
            listener,
            routes::router(state.clone()),
            connections,
            max_connections,
            async move {
                tokio::select! {
                    _ = shutdown => {},
                    _ = events.stopped() => {},
                }
                // Lease requests held waiting for work answer now, not at their bound.
                events.drain();
            },
        )
        .await;
        tracing::info!("shutting down: releasing local batches and checkpointing");
        state.events.shut_down();
        tokio::task::spawn_blocking(move || local.join()).await?;
        reaper.await?;
        aggregator.await?;
        checker.await?;
        state.store.writer.checkpoint().await?;
        Ok(())
    }
}

/// Resolves on SIGTERM or SIGINT.
pub async fn shutdown_signal() {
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

/// Puts expired leases back in the queue, and about once a minute forgets the workers past
/// their retention, until shutdown.
async fn reaper(state: AppState) {
    let lease_ms = state.leases.leasing().lease_ms;
    let period = Duration::from_millis((lease_ms / 4).clamp(50, 1_000) as u64);
    let mut tick = tokio::time::interval(period);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut last_expiry: Option<tokio::time::Instant> = None;
    loop {
        tokio::select! {
            _ = state.events.stopped() => return,
            _ = tick.tick() => {},
        }
        match state.leases.reap().await {
            Ok(_) => {}
            Err(e) if e.is_closed() => return,
            Err(e) => tracing::error!(error = %e, "reaper failed"),
        }
        if last_expiry.is_none_or(|t| t.elapsed() >= WORKER_EXPIRY_PERIOD) {
            last_expiry = Some(tokio::time::Instant::now());
            match state.leases.expire_workers().await {
                Ok(0) => {}
                Ok(n) => tracing::info!(
                    workers = n,
                    "records of workers past their retention removed"
                ),
                Err(e) if e.is_closed() => return,
                Err(e) => tracing::error!(error = %e, "expiring workers failed"),
            }
        }
    }
}

/// How often the reaper forgets the workers past their retention.
const WORKER_EXPIRY_PERIOD: Duration = Duration::from_secs(60);
