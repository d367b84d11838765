//! `vbi-worker eigen FILE`: the undamped modes of a scenario's vehicle (frequency and dominant
//! DOF of each) and the bridge's natural frequencies, as JSON.

use anyhow::Context;
use std::io::Write;
use std::path::PathBuf;
use vbi_shared::physics::eigen;
use vbi_shared::scenario::ScenarioDocument;

/// Flags of `vbi-worker eigen`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario file (JSON); only its `vehicle` and `bridge` matter.
    pub file: PathBuf,
}

/// Runs `vbi-worker eigen`.
pub fn execute(args: Args) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.file)
        .with_context(|| format!("cannot read scenario {}", args.file.display()))?;
    let doc = ScenarioDocument::from_json_str(&text)
        .map_err(|e| anyhow::anyhow!("invalid scenario {}:\n{e}", args.file.display()))?;
    let report = eigen::report(&doc.scenario);
    writeln!(
        std::io::stdout().lock(),
        "{}",
        serde_json::to_string_pretty(&report)?
    )?;
    Ok(())
}
