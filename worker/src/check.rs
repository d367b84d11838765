//! `vbi-worker check FILE`: is the discretisation of a scenario or a study fine enough? Each
//! output recomputed with twice the modes, half the time step and twice the road harmonics, and
//! a warning for every change above the threshold (docs/physics.md §8), as JSON.

use anyhow::Context;
use std::io::Write;
use std::path::PathBuf;
use vbi_shared::convergence::{
    check_scenario, check_study, CheckSettings, DEFAULT_PILOT_ROWS, DEFAULT_THRESHOLD,
};
use vbi_shared::validation::parse_json;

/// Flags of `vbi-worker check`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A scenario file (with `speed`) or a study file (with `model`), JSON.
    pub file: PathBuf,
    /// Relative change above which an output is flagged, in (0, 1).
    #[arg(long, default_value_t = DEFAULT_THRESHOLD, value_parser = threshold)]
    pub threshold: f64,
    /// For a study: base rows of its first phase set run as pilots, 1 to 64.
    #[arg(long, default_value_t = DEFAULT_PILOT_ROWS,
          value_parser = clap::value_parser!(u32).range(1..=64))]
    pub pilot_rows: u32,
    /// Exit with status 2 when some output did not converge.
    #[arg(long)]
    pub strict: bool,
}

/// Parses `--threshold`: a number in (0, 1).
fn threshold(text: &str) -> Result<f64, String> {
    let t: f64 = text
        .parse()
        .map_err(|_| format!("`{text}` is not a number"))?;
    if t > 0.0 && t < 1.0 {
        Ok(t)
    } else {
        Err(format!("must lie in (0, 1), got {t}"))
    }
}

/// Runs `vbi-worker check`; `Ok(false)` when `--strict` and some output did not converge.
pub fn execute(args: Args) -> anyhow::Result<bool> {
    let text = std::fs::read_to_string(&args.file)
        .with_context(|| format!("cannot read {}", args.file.display()))?;
    let doc =
        parse_json(&text).map_err(|e| anyhow::anyhow!("invalid {}:\n{e}", args.file.display()))?;
    let settings = CheckSettings {
        threshold: args.threshold,
        pilot_rows: args.pilot_rows,
    };
    let report = if doc.get("model").is_some() {
        check_study(&doc, settings)
    } else {
        check_scenario(&doc, settings)
    }
    .map_err(|e| anyhow::anyhow!("cannot check {}:\n{e}", args.file.display()))?;
    writeln!(
        std::io::stdout().lock(),
        "{}",
        serde_json::to_string_pretty(&report)?
    )?;
    Ok(report.converged || !args.strict)
}
