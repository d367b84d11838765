//! How the database syncs its commits, a setting of the store.

/// How hard SQLite syncs a commit to disk.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Synchronous {
    /// Every commit reaches the disk before it is acknowledged (survives power loss).
    Full,
    /// Commits survive a crash of the process but maybe not a power loss (faster).
    Normal,
}
