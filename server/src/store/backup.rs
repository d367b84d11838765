//! `vbi-server backup PATH`: a consistent copy of a live database, taken while the server runs.
//!
//! `VACUUM INTO` reads one snapshot (the main file and its `-wal` together, as any reader
//! does) and writes it as a new, compact database: the copy holds every committed write up to
//! that snapshot and nothing half-written. Copying the files by hand is not a backup: the main
//! file alone lacks the commits still in `-wal`, and deleting `-wal` loses them.

use anyhow::Context;
use rusqlite::{Connection, OpenFlags};
use std::path::Path;
use std::time::Duration;

/// Copies the database at `database` into a new file at `target` and checks the copy.
/// Refuses to overwrite an existing file.
pub fn backup(database: &Path, target: &Path) -> anyhow::Result<()> {
    if target.exists() {
        anyhow::bail!(
            "{} already exists; a backup is written to a new file only",
            target.display()
        );
    }
    if !database.exists() {
        anyhow::bail!("no database at {}", database.display());
    }
    let source = Connection::open_with_flags(
        database,
        OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
    )
    .with_context(|| format!("opening {}", database.display()))?;
    source.busy_timeout(Duration::from_secs(30))?;
    let target_text = target
        .to_str()
        .context("the backup path must be valid UTF-8")?;
    source
        .execute("VACUUM INTO ?1", [target_text])
        .with_context(|| format!("copying {} into {}", database.display(), target.display()))?;
    let copy = Connection::open_with_flags(target, OpenFlags::SQLITE_OPEN_READ_ONLY)?;
    let check: String = copy.query_row("PRAGMA integrity_check", [], |r| r.get(0))?;
    if check != "ok" {
        anyhow::bail!(
            "the copy at {} fails its integrity check: {check}",
            target.display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn copies_committed_rows_still_in_the_wal_and_refuses_to_overwrite() {
        let dir = tempfile::tempdir().unwrap();
        let db = dir.path().join("live.sqlite");
        let live = Connection::open(&db).unwrap();
        live.pragma_update(None, "journal_mode", "WAL").unwrap();
        // Never checkpointed: the rows exist only in the -wal file while `live` is open.
        live.pragma_update(None, "wal_autocheckpoint", 0).unwrap();
        live.execute_batch("CREATE TABLE t (x INTEGER); INSERT INTO t VALUES (1), (2), (3);")
            .unwrap();
        let wal = std::fs::metadata(dir.path().join("live.sqlite-wal")).unwrap();
        assert!(wal.len() > 0, "the rows are in the WAL");
        let copy = dir.path().join("copy.sqlite");
        backup(&db, &copy).unwrap();
        let sum: i64 = Connection::open(&copy)
            .unwrap()
            .query_row("SELECT SUM(x) FROM t", [], |r| r.get(0))
            .unwrap();
        assert_eq!(sum, 6);
        let again = backup(&db, &copy).unwrap_err();
        assert!(again.to_string().contains("already exists"), "{again}");
    }
}
