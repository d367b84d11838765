//! End-to-end tests of the service: the real `vbi-server` and `vbi-worker` binaries on random
//! loopback ports, each server with its own temporary database; and of its deployment recipes
//! on real software (a Slurm cluster, network namespaces, the container and Kubernetes files).

mod auth;
mod container;
mod deploy_kit;
mod distributed;
mod failures;
mod leases;
mod manifests;
mod netns;
mod simulations;
mod slurm;
mod validation;
