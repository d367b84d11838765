//! `vbi-worker eigen FILE`: the undamped modes of a scenario's vehicle (frequency and dominant
//! DOF of each) and the bridge's natural frequencies, with a beam bridge's mode shapes, as JSON.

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
    // A beam bridge's modes with their shapes beside its frequencies (docs/physics.md §1.1).
    let text = match eigen::beam_modes(&doc.scenario) {
        None => serde_json::to_string_pretty(&report)?,
        Some(modes) => {
            let mut value = serde_json::to_value(report)?;
            value["bridge"]["modes"] = serde_json::to_value(modes)?;
            serde_json::to_string_pretty(&value)?
        }
    };
    writeln!(std::io::stdout().lock(), "{text}")?;
    Ok(())
}
