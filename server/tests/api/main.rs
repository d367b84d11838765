//! In-process tests of the HTTP API: each test starts the whole application in this process
//! (`helpers::spawn_app`) and talks HTTP to it. The behaviour that needs real processes
//! (kills, signals, remote workers) is tested end to end in `tests/e2e`.

mod auth;
mod connections;
mod convergence;
mod exchanges;
mod export;
mod extend;
mod guard;
mod helpers;
mod holders;
mod leases;
mod lifecycle;
mod limits;
mod long_poll;
mod observability;
mod openapi;
mod ops;
mod plans;
mod quorum;
mod results;
mod simulations;
mod sizing;
mod storage;
mod strict;
mod sweep;
mod target;
mod validation;
mod verify;
mod verify_budget;
mod workers;
