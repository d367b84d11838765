//! How a study's batches follow the crowd (docs/service.md §6.1): the shared crate's one
//! model (`BatchSizing`, `Crowd`), given the server's embedded workers and its ceiling of
//! hand-ins a second; the services add the HTTP workers seen lately.

use vbi_shared::study::{BatchSizing, Crowd};

/// The window in which a worker counts as active for sizing: seen (claim, heartbeat or
/// hand-in, in the store) or asking for work and given none (in memory:
/// `services::pollers`) within the last five minutes (ms).
pub const ACTIVE_WINDOW_MS: i64 = 300_000;

/// How the server sizes a study's batches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sizing {
    /// The batch model with the operator's `--batch-seconds`, `--work-unit-nanoseconds` and
    /// `--rows-per-batch`.
    pub batches: BatchSizing,
    /// The embedded worker threads (`--local-workers`).
    pub embedded_workers: u32,
    /// Lease-and-hand-in pairs a second the server sustains (`--hand-in-ceiling`).
    pub hand_in_ceiling: f64,
}

impl Sizing {
    /// The crowd a study is sized for when `http_workers` other workers were active lately:
    /// those and the embedded ones, at least one.
    pub fn crowd(&self, http_workers: u32) -> Crowd {
        Crowd {
            workers: self.embedded_workers.saturating_add(http_workers).max(1),
            ceiling_per_second: self.hand_in_ceiling,
        }
    }
}

/// The name of embedded worker `i` of this process (`local-PID-i`), so that the count of
/// active workers can leave them out (they are counted as `embedded_workers`).
pub fn embedded_worker_name(i: usize) -> String {
    format!("{}{i}", embedded_worker_prefix())
}

/// What every embedded worker's name of this process starts with.
pub fn embedded_worker_prefix() -> String {
    format!("local-{}-", std::process::id())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_crowd_counts_embedded_and_http_workers_and_at_least_one() {
        let s = Sizing {
            batches: BatchSizing::DEFAULT,
            embedded_workers: 2,
            hand_in_ceiling: 700.0,
        };
        assert_eq!(s.crowd(998).workers, 1000);
        assert_eq!(s.crowd(998).shortest_batch_seconds(), 2000.0 / 700.0);
        let none = Sizing {
            embedded_workers: 0,
            ..s
        };
        assert_eq!(none.crowd(0).workers, 1);
        assert!(embedded_worker_name(3).starts_with(&embedded_worker_prefix()));
        assert!(embedded_worker_name(3).ends_with("-3"));
    }
}
