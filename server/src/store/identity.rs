//! The database file's identity (device and inode), taken when the server opens it and checked
//! before every write transaction: a file moved, deleted or replaced under a running server
//! keeps taking writes through the open descriptor, into a file nobody will open again, so the
//! writer refuses them instead and `/healthz` turns 503 (docs/service.md §3.8).

use super::error::StoreError;
use std::path::{Path, PathBuf};

/// What names one file on one file system, whatever its path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Inode {
    device: u64,
    inode: u64,
}

/// The file the server opened at its path.
#[derive(Debug, Clone)]
pub struct FileIdentity {
    path: PathBuf,
    opened: Inode,
}

impl FileIdentity {
    /// The identity of the file now at `path`.
    pub fn of(path: &Path) -> std::io::Result<FileIdentity> {
        Ok(FileIdentity {
            path: path.to_path_buf(),
            opened: inode(path)?,
        })
    }

    /// `Ok` while the file at the path is still the one opened; [`StoreError::Moved`] when it
    /// was moved or deleted (no file there) or replaced (another file there).
    pub fn check(&self) -> Result<(), StoreError> {
        match inode(&self.path) {
            Ok(now) if now == self.opened => Ok(()),
            _ => Err(StoreError::Moved {
                path: self.path.clone(),
            }),
        }
    }
}

#[cfg(unix)]
fn inode(path: &Path) -> std::io::Result<Inode> {
    use std::os::unix::fs::MetadataExt;
    let m = std::fs::metadata(path)?;
    Ok(Inode {
        device: m.dev(),
        inode: m.ino(),
    })
}

#[cfg(not(unix))]
fn inode(path: &Path) -> std::io::Result<Inode> {
    // Without inodes the path's existence is what can be checked.
    std::fs::metadata(path).map(|_| Inode {
        device: 0,
        inode: 0,
    })
}

/// Refuses to open `path` when the file is missing but its write-ahead log is there: the
/// database was moved or deleted, and opening would create an empty one beside the log of its
/// committed work (and delete the log when closed).
pub fn refuse_lost_wal(path: &Path) -> Result<(), StoreError> {
    let mut wal = path.as_os_str().to_owned();
    wal.push("-wal");
    let wal = PathBuf::from(wal);
    if !path.exists() && wal.exists() {
        return Err(StoreError::LostWal {
            path: path.to_path_buf(),
            wal,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_moved_deleted_or_replaced_file_is_not_the_one_opened() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("db");
        std::fs::write(&path, b"x").unwrap();
        let id = FileIdentity::of(&path).unwrap();
        assert!(id.check().is_ok());
        std::fs::rename(&path, dir.path().join("moved")).unwrap();
        assert!(matches!(id.check(), Err(StoreError::Moved { .. })));
        std::fs::write(&path, b"x").unwrap(); // another file at the same path
        assert!(id.check().is_err());
        std::fs::remove_file(&path).unwrap();
        assert!(id.check().is_err());
    }

    #[test]
    fn a_log_without_its_database_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("vbi.sqlite");
        assert!(refuse_lost_wal(&path).is_ok(), "a new database");
        std::fs::write(dir.path().join("vbi.sqlite-wal"), b"log").unwrap();
        let e = refuse_lost_wal(&path).unwrap_err();
        assert!(e.to_string().contains("vbi.sqlite-wal"), "{e}");
        std::fs::write(&path, b"").unwrap();
        assert!(refuse_lost_wal(&path).is_ok(), "the database is there");
    }
}
