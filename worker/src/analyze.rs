//! TEMPORARY placeholder for `vbi-worker analyze`; replaced by its implementation.

/// Flags of `vbi-worker analyze`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `vbi-worker analyze`.
pub fn execute(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`analyze` is not implemented yet")
}
