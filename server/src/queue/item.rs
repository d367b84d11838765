//! One item of a request that does many (an exchange's heartbeats, hand-ins and claims), run in
//! the request's transaction without a savepoint of its own (docs/service.md §3.11).
//!
//! Every queue function checks first and writes after, so an item the queue refuses has
//! written nothing and there is nothing to roll back: the item needs no savepoint (two
//! statements an item, a fifth of an exchange's). The rule is checked, not trusted: a refusal
//! that comes after a write fails the whole request, which the writer then rolls back, so no
//! item is ever left half done.

use super::error::QueueError;
use rusqlite::Connection;

/// Runs `f` as one item: `Ok(outcome)` with the item's own result (a refusal is an outcome),
/// `Err` when the whole request must fail (the store failed, or a refusal came after a write).
pub fn item<R>(
    conn: &Connection,
    f: impl FnOnce(&Connection) -> Result<R, QueueError>,
) -> Result<Result<R, QueueError>, QueueError> {
    let before = conn.total_changes();
    match f(conn) {
        Ok(r) => Ok(Ok(r)),
        Err(e) if e.refusal().is_some() && conn.total_changes() == before => Ok(Err(e)),
        Err(e) => {
            if e.refusal().is_some() {
                tracing::error!(error = %e, "a refusal after a write: the whole request is rolled back");
            }
            Err(e)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::memory;

    fn insert(c: &Connection, id: &str) -> Result<(), QueueError> {
        c.execute(
            "INSERT INTO workers (id, first_seen, last_seen) VALUES (?1, 0, 0)",
            [id],
        )
        .map_err(|e| QueueError::Store(e.into()))?;
        Ok(())
    }

    #[test]
    fn a_refusal_before_any_write_is_the_items_outcome_and_one_after_fails_the_request() {
        let conn = memory();
        let written = item(&conn, |c| insert(c, "a")).unwrap();
        assert!(written.is_ok());
        let refused = item(&conn, |_| Err::<(), _>(QueueError::NoBatch(7))).unwrap();
        assert!(matches!(refused, Err(QueueError::NoBatch(7))));
        let after_a_write = item(&conn, |c| {
            insert(c, "b")?;
            Err::<(), _>(QueueError::NoBatch(8))
        });
        assert!(
            matches!(after_a_write, Err(QueueError::NoBatch(8))),
            "the whole request fails, so the writer rolls the write back"
        );
        let failed = item(&conn, |c| insert(c, "a"));
        assert!(
            matches!(failed, Err(QueueError::Store(_))),
            "a store failure fails the request"
        );
    }
}
