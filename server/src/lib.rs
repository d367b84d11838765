//! `vbi-server`: the study queue, REST API and aggregator of vbi, as a library so the binary
//! stays a thin `main` and the application can be run in-process by tests.
//!
//! The public surface is the composition root ([`Application`]) and its configuration
//! ([`config::Config`]); everything else is private to the crate:
//!
//! - `store`: SQLite, one writer thread with group commit, pooled readers, migrations.
//! - `queue`: every state change of studies and batches (claims, fenced leases, results).
//! - `views`: the read side (status, progress, outputs).
//! - `routes`: the HTTP API; `problem`: its errors; `auth`: its tokens.
//! - `aggregate`, `checks`, `local_workers`, `metrics`: background work and observability.
//! - `state`: what handlers and background tasks share; `app`: wires it all together.

mod aggregate;
mod app;
mod auth;
pub mod backup;
mod checks;
pub mod config;
mod export;
mod guard;
mod health;
mod limits;
mod local_workers;
mod metrics;
mod problem;
mod queue;
mod results_cache;
mod routes;
mod sizing;
mod state;
mod store;
mod time;
mod verify;
mod views;

pub use app::{shutdown_signal, Application};
