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
pub use writer::{apart, Writer};

use crate::settings::Synchronous;
use rusqlite::Connection;
use rusqlite_migration::{Migrations, M};
use std::path::{Path, PathBuf};

/// The schema, as numbered migrations applied in order; a database of an older version is
/// migrated forward, never recreated.
const MIGRATIONS: &[M<'static>] = &[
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
];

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
        Migrations::from_slice(MIGRATIONS).to_latest(&mut conn)?;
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
    Migrations::from_slice(MIGRATIONS)
        .to_latest(&mut conn)
        .unwrap();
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

    #[test]
    fn migrations_are_valid() {
        Migrations::from_slice(MIGRATIONS).validate().unwrap();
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
        assert_eq!(version, MIGRATIONS.len() as i64);
    }
}
