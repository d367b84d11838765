//! TEMPORARY placeholder for `vbi-worker run`; replaced by its implementation.

/// Flags of `vbi-worker run`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `vbi-worker run`.
pub fn execute(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`run` is not implemented yet")
}
