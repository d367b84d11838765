//! TEMPORARY placeholder for `vbi-worker simulate`; replaced by its implementation.

/// Flags of `vbi-worker simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `vbi-worker simulate`.
pub fn execute(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`simulate` is not implemented yet")
}
