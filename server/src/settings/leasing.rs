//! Lease settings: how long a lease lasts, how long it may be kept in all, how many one
//! worker may hold, how many attempts a batch gets, and how long an idle worker's record is
//! kept (docs/service.md §3.3).

/// Lease settings.
#[derive(Debug, Clone, Copy)]
pub struct Leasing {
    /// How long a claim or heartbeat keeps a batch leased (ms).
    pub lease_ms: i64,
    /// Failed or expired attempts after which a batch, and its study, fail.
    pub max_attempts: u32,
    /// The longest one lease may be kept by heartbeats, from its claim (ms): past it the lease
    /// expires whatever the heartbeats, so no worker holds a batch for ever.
    pub max_lifetime_ms: i64,
    /// The most batches one worker (one name) may hold leased at once.
    pub max_leases_per_worker: u32,
    /// How long the record of a worker not seen is kept (ms); a quarantined worker's is kept.
    pub worker_retention_ms: i64,
}

impl Leasing {
    /// Settings with these lease length and attempts and the defaults of the rest (for tests).
    #[cfg(test)]
    pub const fn with(lease_ms: i64, max_attempts: u32) -> Leasing {
        Leasing {
            lease_ms,
            max_attempts,
            max_lifetime_ms: 3_600_000,
            max_leases_per_worker: 4,
            worker_retention_ms: 7 * 86_400_000,
        }
    }

    /// The lease length as the wire shows it (s).
    pub fn lease_seconds(self) -> f64 {
        self.lease_ms as f64 / 1000.0
    }

    /// When a lease claimed at `leased_at` and renewed at `now` expires: a lease length after
    /// `now`, but never past its lifetime.
    pub fn expiry(self, leased_at: i64, now: i64) -> i64 {
        (now + self.lease_ms).min(leased_at.saturating_add(self.max_lifetime_ms))
    }
}
