//! End-to-end tests of the service: the real `vbi-server` and `vbi-worker` binaries on random
//! loopback ports, each server with its own temporary database.

mod auth;
mod distributed;
mod failures;
mod fuzz;
mod hardening;
mod leases;
mod simulations;
mod validation;
