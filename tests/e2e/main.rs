//! End-to-end tests of what needs real processes (kills, signals, remote workers, tokens beyond
//! loopback); the rest of the HTTP behaviour is tested in process (`server/tests/api`). The real
//! `vbi-server` and `vbi-worker` binaries run on random
//! loopback ports, each server with its own temporary database.

mod auth;
mod distributed;
mod failures;
mod simulations;
