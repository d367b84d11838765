//! `vbi-server`: the study queue, REST API and aggregator of vbi, as a library so the binary
//! stays a thin `main` and the parts are testable alone.

pub mod queue;
pub mod store;
pub mod time;
