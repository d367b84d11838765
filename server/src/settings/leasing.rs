//! Lease settings: how long a lease lasts and how many attempts a batch gets
//! (docs/service.md §3.3).

/// Lease settings.
#[derive(Debug, Clone, Copy)]
pub struct Leasing {
    /// How long a claim or heartbeat keeps a batch leased (ms).
    pub lease_ms: i64,
    /// Failed or expired attempts after which a batch, and its study, fail.
    pub max_attempts: u32,
}

impl Leasing {
    /// The lease length as the wire shows it (s).
    pub fn lease_seconds(self) -> f64 {
        self.lease_ms as f64 / 1000.0
    }
}
