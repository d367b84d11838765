//! `vbi-server`: the study queue, REST API and aggregator of vbi, as a library so the binary
//! stays a thin `main` and the parts are testable alone.
//!
//! - [`store`]: SQLite, one writer thread with group commit, pooled readers, migrations.
//! - [`queue`]: every state change of studies and batches (claims, fenced leases, results).
//! - [`views`]: the read side (status, progress, outputs).
//! - [`routes`]: the HTTP API; [`problem`]: its errors; [`auth`]: its tokens.
//! - [`aggregate`], [`local_workers`], [`metrics`]: background work and observability.
//! - [`app`]: wires them together and runs until SIGTERM.

pub mod aggregate;
pub mod app;
pub mod auth;
pub mod backup;
pub mod config;
pub mod guard;
pub mod health;
pub mod limits;
pub mod local_workers;
pub mod metrics;
pub mod problem;
pub mod queue;
pub mod routes;
pub mod store;
pub mod time;
pub mod verify;
pub mod views;
