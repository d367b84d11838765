//! `vbi-server`: the study queue, REST API and aggregator of vbi, as a library so the binary
//! stays a thin `main` and the application can be run in-process by tests.
//!
//! The public surface is the composition root ([`Application`]) and its configuration
//! ([`config::Config`]); everything else is private to the crate. Its floors, bottom to top
//! (a file imports only from its own floor's files below it and from lower floors;
//! docs/architecture.md §3):
//!
//! 1. Ground: `settings` (configuration, limits, verification, leasing, sizing, storage),
//!    `problem` (the API's problem type, one kind per failure), `time`, `metrics`, `events`.
//! 2. Storage: `store` (SQLite, one writer thread with group commit, pooled readers,
//!    migrations, backups) and `queue` (every SQL statement: studies, batches, workers, the read side).
//! 3. Services: `services` (leases with their spot checks, studies, results, checks, export),
//!    each given narrow handles.
//! 4. Edges: `routes` (the HTTP API, its state and its answers to each domain error) and
//!    `local_workers` (embedded workers over the same lease service).
//! 5. Composition root: `app` with its accept loop (`app::serve`: read deadlines, the
//!    connection bound, the shutdown grace) and the descriptor limit (`app::descriptors`), and
//!    the binary's `main`.

mod app;
mod events;
mod local_workers;
mod metrics;
mod problem;
mod queue;
mod routes;
mod services;
mod settings;
mod store;
mod time;

pub use app::{shutdown_signal, Application};
pub use settings::config;
pub use store::backup;
