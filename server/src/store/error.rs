//! A failure of the database itself, as every floor above sees it.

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
    #[error("database error: {0}")]
    Group(String),
    /// A stored row holds what the server never writes (an unknown state, a malformed id or
    /// value): the database was changed by hand or damaged.
    #[error("corrupt database row: {0}")]
    Corrupt(String),
    /// The writer thread has stopped (the server is shutting down).
    #[error("the database writer has stopped")]
    Closed,
}

impl From<rusqlite::Error> for StoreError {
    /// Sorts SQLite's errors: a value that cannot be read as its column's type is a corrupt row,
    /// anything else a failure of the database.
    fn from(e: rusqlite::Error) -> Self {
        match e {
            rusqlite::Error::FromSqlConversionFailure(..)
            | rusqlite::Error::InvalidColumnType(..)
            | rusqlite::Error::IntegralValueOutOfRange(..) => StoreError::Corrupt(e.to_string()),
            e => StoreError::Sqlite(e),
        }
    }
}
