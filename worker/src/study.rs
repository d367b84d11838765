//! TEMPORARY placeholder for `vbi-worker study`; replaced by its implementation.

/// Flags of `vbi-worker study`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `vbi-worker study`.
pub fn execute(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`study` is not implemented yet")
}
