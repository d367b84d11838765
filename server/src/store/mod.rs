//! The SQLite store: one writer thread owns the read-write connection and commits requests in
//! groups; readers use connections of their own, so polling never waits behind a commit.
//!
//! WAL journal, `busy_timeout`, foreign keys, and `synchronous = FULL` by default: a write is
//! answered only after its group is committed, so nothing acknowledged is lost even on power loss.

pub mod backup;
mod error;
mod identity;
mod readers;
mod writer;

pub use error::StoreError;

pub use readers::Readers;
pub use writer::Writer;

use crate::settings::Synchronous;
use rusqlite::Connection;
use rusqlite_migration::{Migrations, M};
use std::path::{Path, PathBuf};

/// The schema, as numbered migrations applied in order; a database of an older version is
/// migrated forward, never recreated.
fn all_migrations() -> Vec<M<'static>> {
    vec![
        M::up(include_str!("../../../migrations/0001_queue.sql")),
        M::up(include_str!("../../../migrations/0002_health.sql")),
        M::up(include_str!("../../../migrations/0003_verification.sql")),
        M::up(include_str!("../../../migrations/0004_lease_secret.sql")),
        M::up(include_str!("../../../migrations/0005_convergence.sql")),
        M::up(include_str!("../../../migrations/0006_leased_at.sql")),
        M::up(include_str!("../../../migrations/0007_output_checksum.sql")),
        M::up(include_str!("../../../migrations/0008_quorum.sql")),
        M::up(include_str!("../../../migrations/0010_target.sql")),
        M::up(include_str!("../../../migrations/0011_claim_order.sql")),
        // It edits the schema's text in place, so every connection must parse it again: a
        // new schema version makes them.
        M::up_with_hook(
            include_str!("../../../migrations/0012_state_checks.sql"),
            |tx: &rusqlite::Transaction| {
                let version: i64 = tx.pragma_query_value(None, "schema_version", |r| r.get(0))?;
                tx.pragma_update(None, "schema_version", version + 1)?;
                Ok(())
            },
        ),
        M::up(include_str!("../../../migrations/0013_held_for_quorum.sql")),
        M::up(include_str!("../../../migrations/0014_progress_index.sql")),
    ]
}

/// The migrations, to apply or validate.
fn migrations() -> Migrations<'static> {
    Migrations::new(all_migrations())
}

/// The database: its writer and its readers.
#[derive(Clone)]
pub struct Store {
    /// Serialised writes, committed in groups.
    pub writer: Writer,
    /// Read-only connections.
    pub readers: Readers,
}

impl Store {
    /// Opens (creating if absent) and migrates the database at `path`, checks it whole, and
    /// starts its writer, which refuses writes once the file is no longer the one opened.
    /// Refuses a missing file beside its write-ahead log, and a damaged file.
    pub fn open(path: &Path, synchronous: Synchronous) -> Result<Store, StoreError> {
        identity::refuse_lost_wal(path)?;
        let mut conn = Connection::open(path)?;
        configure(&conn, synchronous)?;
        check_integrity(&conn)?;
        migrations().to_latest(&mut conn)?;
        let identity = identity::FileIdentity::of(path)
            .map_err(|e| StoreError::Damaged(format!("cannot read {}: {e}", path.display())))?;
        let readers = Readers::new(PathBuf::from(path));
        Ok(Store {
            writer: Writer::start(conn, Some(identity)),
            readers,
        })
    }
}

/// SQLite's check of the file's structure (`PRAGMA quick_check`: every page, every b-tree,
/// linear in the file's size), at start: a damaged database is refused with what SQLite found,
/// rather than served.
fn check_integrity(conn: &Connection) -> Result<(), StoreError> {
    let found: Vec<String> = conn
        .prepare("PRAGMA quick_check(10)")?
        .query_map([], |r| r.get(0))?
        .collect::<Result<_, _>>()?;
    match found.as_slice() {
        [ok] if ok == "ok" => Ok(()),
        _ => Err(StoreError::Damaged(format!(
            "SQLite's integrity check found: {}; restore the database from a backup \
             (vbi-server backup)",
            found.join("; ")
        ))),
    }
}

/// Statements each connection keeps parsed (`prepare_cached`). More than the queue's distinct
/// statements: with fewer, the lease path's statements evict each other and SQLite parses them
/// again on every request (a quarter of the server's CPU per batch, docs/service.md §6).
pub(crate) const STATEMENT_CACHE: usize = 256;

/// Applies the connection settings every connection of the store shares.
fn configure(conn: &Connection, synchronous: Synchronous) -> Result<(), rusqlite::Error> {
    conn.set_prepared_statement_cache_capacity(STATEMENT_CACHE);
    conn.busy_timeout(readers::BUSY_TIMEOUT)?;
    conn.pragma_update(None, "journal_mode", "WAL")?;
    conn.pragma_update(
        None,
        "synchronous",
        match synchronous {
            Synchronous::Full => "FULL",
            Synchronous::Normal => "NORMAL",
        },
    )?;
    conn.pragma_update(None, "foreign_keys", "ON")?;
    // Every request runs in a savepoint, whose journal of the pages it changes would
    // otherwise be a temporary file written page by page (two `pwrite`s a page) past 64 KiB:
    // most of the server's system time per batch (docs/service.md §6).
    conn.pragma_update(None, "temp_store", "MEMORY")?;
    Ok(())
}

/// A migrated in-memory database, for unit tests of the queue's SQL.
#[cfg(test)]
pub fn memory() -> Connection {
    let mut conn = Connection::open_in_memory().unwrap();
    conn.pragma_update(None, "foreign_keys", "ON").unwrap();
    migrations().to_latest(&mut conn).unwrap();
    conn
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_damaged_file_is_refused_at_start() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("vbi.sqlite");
        drop(Store::open(&path, Synchronous::Full).unwrap());
        // Let the writer thread close and checkpoint.
        std::thread::sleep(std::time::Duration::from_millis(300));
        let mut bytes = std::fs::read(&path).unwrap();
        let page = u16::from_be_bytes([bytes[16], bytes[17]]) as usize;
        // 2 KiB overwritten at the start of the second page (a b-tree's root).
        bytes[page..page + 2048].fill(0xA5);
        std::fs::write(&path, &bytes).unwrap();
        let e = Store::open(&path, Synchronous::Full)
            .err()
            .expect("a damaged database is refused");
        assert!(matches!(e, StoreError::Damaged(_)), "{e}");
        assert!(e.to_string().contains("damaged"), "{e}");
    }

    /// The opcodes SQLite compiles `sql` (of one parameter) to.
    fn opcodes(conn: &Connection, sql: &str) -> Vec<String> {
        conn.prepare(&format!("EXPLAIN {sql}"))
            .unwrap()
            .query_map([rusqlite::types::Null], |r| r.get(1))
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap()
    }

    #[test]
    fn the_state_checks_allow_the_same_states_without_a_temporary_b_tree() {
        // A database of the schema before the checks were rewritten, with a study and a batch.
        let mut conn = Connection::open_in_memory().unwrap();
        let before: Vec<M> = all_migrations().into_iter().take(10).collect();
        Migrations::new(before).to_latest(&mut conn).unwrap();
        conn.execute_batch(
            "INSERT INTO studies (id, name, definition, state, runs_per_row, values_per_row,
                                  runs_total, created_at)
             VALUES ('s', 'n', '{}', 'running', 1, 1, 1, 0);
             INSERT INTO batches (study_id, seq, phase_set, row_start, row_end, state)
             VALUES ('s', 0, 0, 0, 1, 'queued');",
        )
        .unwrap();
        let set_batch = "UPDATE batches SET state = ?1 WHERE id = 1";
        let set_study = "UPDATE studies SET state = ?1 WHERE id = 's'";
        assert!(opcodes(&conn, set_batch).contains(&"OpenEphemeral".to_string()));
        migrations().to_latest(&mut conn).unwrap();
        // The same connection's next statement sees the new schema version, parses the new
        // text, and compiles it without a b-tree of constants.
        conn.execute(set_batch, ["queued"]).unwrap();
        for sql in [set_batch, set_study] {
            let ops = opcodes(&conn, sql);
            assert!(
                !ops.contains(&"OpenEphemeral".to_string()),
                "{sql}: {ops:?}"
            );
        }
        // The rows are kept, every state is still allowed and any other refused.
        let n: i64 = conn
            .query_row("SELECT COUNT(*) FROM batches", [], |r| r.get(0))
            .unwrap();
        assert_eq!(n, 1);
        for state in ["queued", "leased", "done", "failed", "cancelled"] {
            conn.execute(set_batch, [state]).unwrap();
        }
        for state in [
            "pending",
            "running",
            "cancelling",
            "succeeded",
            "failed",
            "cancelled",
        ] {
            conn.execute(set_study, [state]).unwrap();
        }
        for sql in [set_batch, set_study] {
            let e = conn.execute(sql, ["lost"]).unwrap_err();
            assert!(e.to_string().contains("CHECK constraint failed"), "{e}");
        }
        let check: String = conn
            .query_row("PRAGMA integrity_check", [], |r| r.get(0))
            .unwrap();
        assert_eq!(check, "ok");
    }

    #[test]
    fn migrations_are_valid() {
        migrations().validate().unwrap();
    }

    #[tokio::test]
    async fn reopening_keeps_the_data_and_the_schema_version() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("vbi.sqlite");
        {
            let store = Store::open(&path, Synchronous::Full).unwrap();
            store
                .writer
                .write(|c| {
                    c.execute(
                        "INSERT INTO workers (id, first_seen, last_seen) VALUES ('w', 1, 2)",
                        [],
                    )
                    .map_err(StoreError::from)
                })
                .await
                .unwrap();
        }
        let store = Store::open(&path, Synchronous::Full).unwrap();
        let n: i64 = store
            .readers
            .read(|c| {
                c.query_row("SELECT COUNT(*) FROM workers", [], |r| r.get(0))
                    .map_err(StoreError::from)
            })
            .await
            .unwrap();
        assert_eq!(n, 1);
        let version: i64 = store
            .readers
            .read(|c| {
                c.query_row("PRAGMA user_version", [], |r| r.get(0))
                    .map_err(StoreError::from)
            })
            .await
            .unwrap();
        assert_eq!(version, all_migrations().len() as i64);
    }
}
