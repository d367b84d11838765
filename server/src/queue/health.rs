//! Readiness: the server is ready only while its database takes writes. A file that became
//! read-only (SQLite then opens it read-only without a word) or a full disk leaves reads
//! working and every write failing, so the probe writes for real, in the writer's own
//! transaction, and waits for the commit.

use crate::store::{Store, StoreError};
use crate::time::now_ms;

/// Rewrites the probe row and waits until the commit that holds it is on disk.
pub async fn probe_write(store: &Store) -> Result<(), StoreError> {
    let now = now_ms();
    store
        .writer
        .write(move |c| {
            c.execute(
                "INSERT INTO health (id, probed_at) VALUES (1, ?1)
                 ON CONFLICT (id) DO UPDATE SET probed_at = excluded.probed_at",
                [now],
            )
            .map(|_| ())
            .map_err(StoreError::from)
        })
        .await
}
