//! A failure of the database itself, as every floor above sees it.

use std::path::PathBuf;

/// A failure of the database itself (not of a request).
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// SQLite refused a statement or the file could not be used.
    #[error("database error: {0}")]
    Sqlite(rusqlite::Error),
    /// The schema could not be brought to the current version.
    #[error("database migration failed: {0}")]
    Migration(#[from] rusqlite_migration::Error),
    /// The transaction that held the request could not begin or commit.
    #[error("database error: {message}")]
    Group {
        /// What failed.
        message: String,
        /// Whether it failed because the database cannot take writes now
        /// ([`StoreError::is_unwritable`]).
        unwritable: bool,
    },
    /// The database file is no longer the one the server opened: it was moved, deleted or
    /// replaced while the server ran, so a write would go to a file nobody will open again
    /// (docs/service.md §3.8).
    #[error(
        "the database file {} was moved, deleted or replaced while the server ran: writes are \
         refused; put the file back (or restart the server on its new path)",
        path.display()
    )]
    Moved {
        /// The path the server opened.
        path: PathBuf,
    },
    /// At start, the database file is missing but its write-ahead log is there: the file was
    /// moved or deleted, and starting would create an empty database beside (and then delete)
    /// a log of committed work.
    #[error(
        "the database file {} does not exist but its write-ahead log {} does: the database \
         was moved or deleted; put it back (or, to start an empty database, remove the -wal \
         and -shm files)",
        path.display(),
        wal.display()
    )]
    LostWal {
        /// The database's path.
        path: PathBuf,
        /// The log found beside it.
        wal: PathBuf,
    },
    /// The database fails SQLite's integrity check, or a stored output fails its checksum:
    /// the file was damaged (docs/service.md §3.8).
    #[error("the database is damaged: {0}")]
    Damaged(String),
    /// A stored row holds what the server never writes (an unknown state, a malformed id or
    /// value): the database was changed by hand or damaged.
    #[error("corrupt database row: {0}")]
    Corrupt(String),
    /// The writer thread has stopped (the server is shutting down).
    #[error("the database writer has stopped")]
    Closed,
}

impl StoreError {
    /// The failure of a group's transaction, as each of its requests sees it.
    pub(crate) fn group(e: &StoreError) -> StoreError {
        StoreError::Group {
            message: e.to_string(),
            unwritable: e.is_unwritable(),
        }
    }

    /// Whether the database cannot take writes now, though the server works: a full disk, a
    /// read-only or moved file, an I/O error of the disk. The server then answers 503
    /// `not-ready` with `Retry-After` rather than 500 (docs/service.md §2).
    pub fn is_unwritable(&self) -> bool {
        use rusqlite::ErrorCode;
        match self {
            StoreError::Sqlite(e) => matches!(
                e.sqlite_error_code(),
                Some(
                    ErrorCode::DiskFull
                        | ErrorCode::ReadOnly
                        | ErrorCode::CannotOpen
                        | ErrorCode::SystemIoFailure
                        | ErrorCode::DatabaseBusy
                        | ErrorCode::DatabaseLocked
                )
            ),
            StoreError::Group { unwritable, .. } => *unwritable,
            StoreError::Moved { .. } => true,
            _ => false,
        }
    }
}

impl From<rusqlite::Error> for StoreError {
    /// Sorts SQLite's errors: a value that cannot be read as its column's type is a corrupt row,
    /// a damaged file is damage, anything else a failure of the database.
    fn from(e: rusqlite::Error) -> Self {
        match e {
            rusqlite::Error::FromSqlConversionFailure(..)
            | rusqlite::Error::InvalidColumnType(..)
            | rusqlite::Error::IntegralValueOutOfRange(..) => StoreError::Corrupt(e.to_string()),
            e if matches!(
                e.sqlite_error_code(),
                Some(rusqlite::ErrorCode::DatabaseCorrupt | rusqlite::ErrorCode::NotADatabase)
            ) =>
            {
                StoreError::Damaged(e.to_string())
            }
            e => StoreError::Sqlite(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rusqlite::Connection;

    #[test]
    fn a_full_or_read_only_database_is_unwritable_and_a_bad_statement_is_not() {
        let conn = Connection::open_in_memory().unwrap();
        conn.execute_batch("CREATE TABLE t (x BLOB)").unwrap();
        let bad = StoreError::from(conn.execute_batch("SELECT nothing FROM t").unwrap_err());
        assert!(!bad.is_unwritable(), "{bad}");
        // A disk that is full: the file may grow no further.
        let pages: i64 = conn
            .query_row("PRAGMA page_count", [], |r| r.get(0))
            .unwrap();
        conn.execute_batch(&format!("PRAGMA max_page_count = {pages}"))
            .unwrap();
        let full = StoreError::from(
            conn.execute("INSERT INTO t VALUES (zeroblob(100000))", [])
                .unwrap_err(),
        );
        assert!(full.is_unwritable(), "{full}");
        assert!(StoreError::group(&full).is_unwritable());
        conn.execute_batch("PRAGMA query_only = ON").unwrap();
        let read_only = StoreError::from(conn.execute("INSERT INTO t VALUES (1)", []).unwrap_err());
        assert!(read_only.is_unwritable(), "{read_only}");
    }
}
