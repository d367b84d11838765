//! End-to-end tests of what needs real processes (kills, signals, remote workers, tokens beyond
//! loopback) and of the deployment recipes on real software (a Slurm cluster, network
//! namespaces, the container and Kubernetes files); the rest of the HTTP behaviour is tested in
//! process (`server/tests/api`). The real `vbi-server` and `vbi-worker` binaries run on random
//! loopback ports, each server with its own temporary database.

mod architecture;
mod auth;
mod bridges;
mod browser;
mod capacity;
mod client;
mod container;
mod deploy_kit;
mod distributed;
mod exchanges;
mod failures;
mod fuzz;
mod hardening;
mod manifests;
mod netns;
mod python;
mod readme;
mod simulations;
mod slurm;
mod wavelengths;
