//! Read-only connections, pooled, used from blocking tasks so a slow read never stalls the
//! async runtime nor waits behind the writer (WAL lets readers see the last commit).

use super::error::StoreError;
use rusqlite::{Connection, OpenFlags};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// How long a connection waits for a lock held by another before giving up.
pub(super) const BUSY_TIMEOUT: Duration = Duration::from_secs(10);

/// Connections kept for reuse; more are opened when all are busy.
const KEPT: usize = 8;

/// A pool of read-only connections to the database file.
#[derive(Clone)]
pub struct Readers {
    path: Arc<PathBuf>,
    idle: Arc<Mutex<Vec<Connection>>>,
}

impl Readers {
    /// Readers of the database at `path` (opened lazily).
    pub fn new(path: PathBuf) -> Readers {
        Readers {
            path: Arc::new(path),
            idle: Arc::new(Mutex::new(Vec::new())),
        }
    }

    /// Runs `f` on a read-only connection in a blocking task.
    pub async fn read<R, E>(
        &self,
        f: impl FnOnce(&Connection) -> Result<R, E> + Send + 'static,
    ) -> Result<R, E>
    where
        R: Send + 'static,
        E: From<StoreError> + Send + 'static,
    {
        let this = self.clone();
        match tokio::task::spawn_blocking(move || this.read_blocking(f)).await {
            Ok(result) => result,
            Err(_) => Err(E::from(StoreError::Closed)),
        }
    }

    /// Runs `f` on a read-only connection on the calling thread.
    pub fn read_blocking<R, E>(&self, f: impl FnOnce(&Connection) -> Result<R, E>) -> Result<R, E>
    where
        E: From<StoreError>,
    {
        let conn = match self.idle.lock().map(|mut idle| idle.pop()) {
            Ok(Some(conn)) => conn,
            _ => self.open().map_err(E::from)?,
        };
        // A read transaction gives every statement of `f` the same snapshot; its two
        // statements are parsed once per connection.
        let sql = |text: &str| conn.prepare_cached(text).and_then(|mut s| s.execute([]));
        let result = match sql("BEGIN") {
            Ok(_) => {
                let r = f(&conn);
                let _ = sql("COMMIT");
                r
            }
            Err(e) => Err(E::from(StoreError::from(e))),
        };
        if let Ok(mut idle) = self.idle.lock() {
            if idle.len() < KEPT {
                idle.push(conn);
            }
        }
        result
    }

    fn open(&self) -> Result<Connection, StoreError> {
        let conn = Connection::open_with_flags(
            self.path.as_ref(),
            OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )?;
        conn.set_prepared_statement_cache_capacity(super::STATEMENT_CACHE);
        conn.busy_timeout(BUSY_TIMEOUT)?;
        conn.pragma_update(None, "foreign_keys", "ON")?;
        Ok(conn)
    }
}
