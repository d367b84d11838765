//! The state every request handler shares: the services and the handles the routes read,
//! built once from the configuration.

use super::auth::Tokens;
use super::guard::Guard;
use crate::events::Events;
use crate::metrics::Metrics;
use crate::services::leases::Leases;
use crate::services::pollers::{Pollers, MOST_POLLERS};
use crate::services::results::Results;
use crate::services::results_cache::ResultsCache;
use crate::services::studies::Studies;
use crate::services::Shared;
use crate::settings::config::Config;
use crate::settings::sizing::ACTIVE_WINDOW_MS;
use crate::settings::{BatchSizing, Gates, Leasing, Limits, Sizing};
use crate::store::Store;
use std::net::SocketAddr;
use std::sync::Arc;
use vbi_shared::lease::StudyCache;

/// Parsed studies kept per process (the least recently used is parsed again when needed).
const CACHED_STUDIES: usize = 256;

/// Running studies whose partial results are kept (one document per study).
const CACHED_RESULTS: usize = 32;

/// Everything a request handler needs; cheap to clone.
#[derive(Clone)]
pub(crate) struct AppState {
    /// The database, for the read side.
    pub(crate) store: Store,
    /// Client, worker and read tokens.
    pub(crate) tokens: Arc<Tokens>,
    /// Body limit of client requests (bytes).
    pub(crate) max_body_bytes: usize,
    /// Body limit of worker results (bytes).
    pub(crate) max_result_bytes: usize,
    /// Body limit of worker exchanges (bytes).
    pub(crate) max_exchange_bytes: usize,
    /// What one request may ask.
    pub(crate) limits: Limits,
    /// Allowed hosts and origins.
    pub(crate) guard: Arc<Guard>,
    /// Permits of the work that runs on blocking threads for one request.
    pub(crate) gates: Arc<Gates>,
    /// Claims, heartbeats, results, failures and releases.
    pub(crate) leases: Leases,
    /// Submission, cancel and delete of studies.
    pub(crate) studies: Studies,
    /// Results, partial results, the aggregator.
    pub(crate) results: Results,
    /// What background tasks wait for.
    pub(crate) events: Arc<Events>,
    /// Counters for `/metrics`.
    pub(crate) metrics: Arc<Metrics>,
}

impl AppState {
    /// The state of a server on `store` listening on `address`: tokens read and checked, limits
    /// and browser guard from `config`, the services over fresh caches, events and counters.
    pub(crate) fn new(
        config: &Config,
        store: Store,
        address: SocketAddr,
    ) -> anyhow::Result<AppState> {
        let tokens = Tokens::from_config(config)?;
        if !config.listen.ip().is_loopback() && !tokens.complete() {
            anyhow::bail!(
                "refusing to listen on {} without tokens: beyond loopback both --client-token \
                 and --worker-token (or their files or VBI_CLIENT_TOKEN / VBI_WORKER_TOKEN) are \
                 required",
                config.listen
            );
        }
        let ms = |seconds: f64| (seconds * 1000.0).round() as i64;
        let leasing = Leasing {
            lease_ms: ms(config.lease_seconds),
            max_attempts: config.max_attempts,
            max_lifetime_ms: ms(config.max_lease_lifetime_seconds),
            max_leases_per_worker: config.max_leases_per_worker,
            worker_retention_ms: ms(config.worker_retention_seconds),
        };
        let sizing = Sizing {
            batches: BatchSizing {
                batch_seconds: config.batch_seconds,
                work_unit_ns: config.work_unit_nanoseconds,
                rows_per_batch: config.rows_per_batch,
            },
            embedded_workers: u32::try_from(config.embedded_workers()).unwrap_or(u32::MAX),
            hand_in_ceiling: config.hand_in_ceiling,
        };
        let gates = Arc::new(Gates::new(&config.limits, &config.verification));
        let studies = Arc::new(StudyCache::new(CACHED_STUDIES));
        let results = Arc::new(ResultsCache::new(
            CACHED_RESULTS,
            config.limits.partial_results_cpu_share,
        ));
        let events = Arc::<Events>::default();
        let metrics = Arc::<Metrics>::default();
        let shared = Shared {
            studies,
            pollers: Arc::new(Pollers::new(MOST_POLLERS, ACTIVE_WINDOW_MS)),
            events: events.clone(),
            metrics: metrics.clone(),
        };
        Ok(AppState {
            leases: Leases::new(
                store.clone(),
                leasing,
                config.verification,
                gates.spot_checks.clone(),
                shared.clone(),
            ),
            studies: Studies::new(
                store.clone(),
                sizing,
                &config.limits,
                results.clone(),
                shared.clone(),
            ),
            results: Results::new(store.clone(), sizing, results, shared),
            store,
            tokens: Arc::new(tokens),
            max_body_bytes: config.max_body_bytes,
            max_result_bytes: config.max_result_bytes,
            max_exchange_bytes: config.max_exchange_bytes,
            limits: config.limits,
            guard: Arc::new(Guard::new(
                &config.allowed_hosts,
                &config.allowed_origins,
                address,
            )),
            gates,
            events,
            metrics,
        })
    }
}
