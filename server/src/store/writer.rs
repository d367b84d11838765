//! The one writer: a thread that owns the read-write connection and commits queued requests
//! together (group commit), answering each only after the commit that holds it.
//!
//! Each request runs inside its own savepoint, so one that fails is rolled back alone while the
//! others of its group commit. One fsync then serves a whole group, which is what lets many
//! workers report at once without each paying for a sync of its own.

use super::error::StoreError;
use super::identity::FileIdentity;
use rusqlite::Connection;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{mpsc, Arc};
use tokio::sync::oneshot;

/// Most requests committed in one transaction.
const MAX_GROUP: usize = 256;

/// Runs a request on the connection and returns how to answer it once the group's commit
/// outcome is known (`None` = committed).
type Job = Box<dyn FnOnce(Result<&Connection, &StoreError>) -> Reply + Send>;
/// Answers a request with the outcome of its group's commit.
type Reply = Box<dyn FnOnce(Option<&StoreError>) + Send>;

enum Message {
    Job(Job),
    /// Copies the WAL into the database file (at shutdown), outside any transaction.
    Checkpoint(oneshot::Sender<Result<(), StoreError>>),
}

/// A handle to the writer thread; clones share it. The thread ends when every handle is gone.
#[derive(Clone)]
pub struct Writer {
    sender: mpsc::Sender<Message>,
    commits: Arc<AtomicU64>,
}

impl Writer {
    /// Starts the writer thread on `conn`; with `identity`, every group is refused while the
    /// database file is not the one opened (moved, deleted or replaced).
    pub fn start(conn: Connection, identity: Option<FileIdentity>) -> Writer {
        let (sender, receiver) = mpsc::channel();
        let commits = Arc::new(AtomicU64::new(0));
        let counted = commits.clone();
        std::thread::Builder::new()
            .name("vbi-db-writer".into())
            .spawn(move || run(conn, identity, receiver, &counted))
            .expect("spawning the database writer thread");
        Writer { sender, commits }
    }

    /// The transactions committed so far (each one group of requests, one sync of the log),
    /// shared with `/metrics`.
    pub fn commits(&self) -> Arc<AtomicU64> {
        self.commits.clone()
    }

    /// Runs `f` in the writer's next transaction and returns its value once committed. If `f`
    /// fails, its changes are rolled back and the error returned.
    pub async fn write<R, E>(
        &self,
        f: impl FnOnce(&Connection) -> Result<R, E> + Send + 'static,
    ) -> Result<R, E>
    where
        R: Send + 'static,
        E: From<StoreError> + Send + 'static,
    {
        let receiver = self.submit(f)?;
        receiver.await.unwrap_or(Err(E::from(StoreError::Closed)))
    }

    /// Checkpoints the WAL into the main database file.
    pub async fn checkpoint(&self) -> Result<(), StoreError> {
        let (tx, rx) = oneshot::channel();
        self.sender
            .send(Message::Checkpoint(tx))
            .map_err(|_| StoreError::Closed)?;
        rx.await.unwrap_or(Err(StoreError::Closed))
    }

    fn submit<R, E>(
        &self,
        f: impl FnOnce(&Connection) -> Result<R, E> + Send + 'static,
    ) -> Result<oneshot::Receiver<Result<R, E>>, E>
    where
        R: Send + 'static,
        E: From<StoreError> + Send + 'static,
    {
        let (tx, rx) = oneshot::channel();
        let job: Job = Box::new(move |conn| {
            let outcome: Result<R, E> = match conn {
                Ok(conn) => in_savepoint(conn, f),
                Err(e) => Err(E::from(StoreError::group(e))),
            };
            Box::new(move |commit: Option<&StoreError>| {
                let answer = match commit {
                    None => outcome,
                    Some(e) => Err(E::from(StoreError::group(e))),
                };
                let _ = tx.send(answer);
            })
        });
        self.sender
            .send(Message::Job(job))
            .map_err(|_| E::from(StoreError::Closed))?;
        Ok(rx)
    }
}

/// Runs `f` inside a savepoint, rolling back its changes alone when it fails.
fn in_savepoint<R, E: From<StoreError>>(
    conn: &Connection,
    f: impl FnOnce(&Connection) -> Result<R, E>,
) -> Result<R, E> {
    savepoint(
        conn,
        [
            "SAVEPOINT request",
            "ROLLBACK TO request",
            "RELEASE request",
        ],
        f,
    )
}

/// Runs `f` inside a savepoint nested in a request's own: one item of a request that does
/// many (an exchange's hand-ins and claims), rolled back alone when it fails while the rest
/// of the request commits.
pub fn apart<R, E: From<StoreError>>(
    conn: &Connection,
    f: impl FnOnce(&Connection) -> Result<R, E>,
) -> Result<R, E> {
    savepoint(
        conn,
        ["SAVEPOINT item", "ROLLBACK TO item", "RELEASE item"],
        f,
    )
}

/// Runs `f` between the opening and the release of a savepoint, rolling back to it on error.
fn savepoint<R, E: From<StoreError>>(
    conn: &Connection,
    [open, rollback, release]: [&str; 3],
    f: impl FnOnce(&Connection) -> Result<R, E>,
) -> Result<R, E> {
    let sql = |text: &str| -> Result<(), E> {
        // Cached: the statements are parsed once per connection, not once per request.
        conn.prepare_cached(text)
            .and_then(|mut s| s.execute([]))
            .map(drop)
            .map_err(|e| E::from(e.into()))
    };
    sql(open)?;
    let outcome = f(conn);
    if outcome.is_err() {
        sql(rollback)?;
    }
    sql(release)?;
    outcome
}

fn run(
    conn: Connection,
    identity: Option<FileIdentity>,
    receiver: mpsc::Receiver<Message>,
    commits: &AtomicU64,
) {
    let mut pending = None;
    loop {
        let first = match pending.take() {
            Some(message) => message,
            None => match receiver.recv() {
                Ok(message) => message,
                Err(_) => break,
            },
        };
        let mut jobs = match first {
            Message::Job(job) => vec![job],
            Message::Checkpoint(reply) => {
                let result = match identity.as_ref().map(FileIdentity::check) {
                    Some(Err(e)) => Err(e),
                    _ => conn
                        .execute_batch("PRAGMA wal_checkpoint(TRUNCATE)")
                        .map_err(StoreError::from),
                };
                let _ = reply.send(result);
                continue;
            }
        };
        while jobs.len() < MAX_GROUP {
            match receiver.try_recv() {
                Ok(Message::Job(job)) => jobs.push(job),
                Ok(checkpoint) => {
                    pending = Some(checkpoint);
                    break;
                }
                Err(_) => break,
            }
        }
        match identity.as_ref().map(FileIdentity::check) {
            Some(Err(e)) => {
                tracing::error!(error = %e, "writes refused");
                refuse(jobs, &e);
            }
            _ => {
                if commit_group(&conn, jobs) {
                    commits.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
    }
    // Last handle gone: leave a compact database behind. A moved file keeps its log where it
    // was, unclosed (closing would delete it), so a restart refuses to start empty beside it
    // and moving the file back replays it.
    match identity.as_ref().map(FileIdentity::check) {
        Some(Err(e)) => {
            tracing::error!(error = %e, "the write-ahead log is left in place");
            std::mem::forget(conn);
        }
        _ => {
            let _ = conn.execute_batch("PRAGMA wal_checkpoint(TRUNCATE)");
        }
    }
}

/// Answers every request of a group with `e`, running none.
fn refuse(jobs: Vec<Job>, e: &StoreError) {
    for job in jobs {
        job(Err(e))(Some(e));
    }
}

/// Runs a group in one transaction and answers each of its requests; `true` when committed.
fn commit_group(conn: &Connection, jobs: Vec<Job>) -> bool {
    let sql = |text: &str| conn.prepare_cached(text).and_then(|mut s| s.execute([]));
    if let Err(e) = sql("BEGIN IMMEDIATE") {
        refuse(jobs, &StoreError::from(e));
        return false;
    }
    let replies: Vec<Reply> = jobs.into_iter().map(|job| job(Ok(conn))).collect();
    if conn.is_autocommit() {
        // SQLite rolled the whole transaction back itself (a full disk, an I/O error): no
        // request of the group was committed, and the database cannot take writes now.
        let e = StoreError::Group {
            message: "the transaction was rolled back by SQLite (a full disk or an I/O error)"
                .into(),
            unwritable: true,
        };
        tracing::error!(error = %e, "the group's requests are refused");
        replies.into_iter().for_each(|reply| reply(Some(&e)));
        return false;
    }
    match sql("COMMIT") {
        Ok(_) => {
            replies.into_iter().for_each(|reply| reply(None));
            true
        }
        Err(e) => {
            tracing::error!(error = %e, "commit failed; the group's requests are refused");
            let _ = conn.execute_batch("ROLLBACK");
            let e = StoreError::from(e);
            replies.into_iter().for_each(|reply| reply(Some(&e)));
            false
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn writer() -> Writer {
        let conn = Connection::open_in_memory().unwrap();
        conn.execute_batch("CREATE TABLE t (x INTEGER PRIMARY KEY)")
            .unwrap();
        Writer::start(conn, None)
    }

    #[tokio::test]
    async fn a_failing_request_rolls_back_alone() {
        let w = writer();
        let ok = w.write(|c| {
            c.execute("INSERT INTO t VALUES (1)", [])
                .map_err(StoreError::from)
        });
        let bad = w.write(|c| -> Result<(), StoreError> {
            c.execute("INSERT INTO t VALUES (2)", [])?;
            c.execute("INSERT INTO t VALUES (1)", [])?; // duplicate key: the request fails
            Ok(())
        });
        let (ok, bad) = tokio::join!(ok, bad);
        assert!(ok.is_ok());
        assert!(bad.is_err());
        let rows: Vec<i64> = w
            .write(|c| -> Result<Vec<i64>, StoreError> {
                let mut s = c.prepare("SELECT x FROM t ORDER BY x")?;
                let rows = s.query_map([], |r| r.get(0))?;
                Ok(rows.collect::<Result<_, _>>()?)
            })
            .await
            .unwrap();
        assert_eq!(
            rows,
            vec![1],
            "row 2 of the failed request must be rolled back"
        );
    }

    #[test]
    fn concurrent_requests_all_commit() {
        let w = writer();
        // Eight threads outside the runtime, each waiting on its own writes.
        let runtime = tokio::runtime::Runtime::new().unwrap();
        let threads: Vec<_> = (0..8)
            .map(|i| {
                let (w, handle) = (w.clone(), runtime.handle().clone());
                std::thread::spawn(move || {
                    for j in 0..50 {
                        handle
                            .block_on(w.write(move |c| {
                                c.execute("INSERT INTO t VALUES (?1)", [i * 1000 + j])
                                    .map_err(StoreError::from)
                            }))
                            .unwrap();
                    }
                })
            })
            .collect();
        threads.into_iter().for_each(|t| t.join().unwrap());
        let n: i64 = runtime
            .block_on(w.write(|c| {
                c.query_row("SELECT COUNT(*) FROM t", [], |r| r.get(0))
                    .map_err(StoreError::from)
            }))
            .unwrap();
        assert_eq!(n, 400);
    }
}
