//! TEMPORARY placeholder for `vbi-worker eigen`; replaced by its implementation.

/// Flags of `vbi-worker eigen`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `vbi-worker eigen`.
pub fn execute(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`eigen` is not implemented yet")
}
