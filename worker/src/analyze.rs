//! `vbi-worker analyze --problem PROBLEM.json --outputs Y.txt`: Sobol' indices of outputs given
//! in SALib's layout (the `SALib analyze sobol` use), printed as JSON.

use anyhow::Context;
use std::path::PathBuf;
use vbi_shared::sensitivity::bootstrap::BootstrapSettings;
use vbi_shared::sensitivity::salib::{analyze, parse_outputs, SalibAnalysis, SalibProblem};

/// Flags of `vbi-worker analyze`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// SALib's problem dictionary as JSON: `num_vars`, `names`, `bounds`, optional `groups`,
    /// `dists`.
    #[arg(long, value_name = "PROBLEM.json")]
    pub problem: PathBuf,
    /// Model outputs, one per line, in SALib's row order (per base row: A, AB_1..AB_G,
    /// [BA_1..BA_G,] B).
    #[arg(long, value_name = "Y.txt")]
    pub outputs: PathBuf,
    /// The rows include the BA_g runs: also estimate second-order indices `S2`.
    #[arg(long)]
    pub second_order: bool,
    /// Bootstrap resamples for the intervals.
    #[arg(long, default_value_t = 100)]
    pub resamples: usize,
    /// Confidence level of the intervals, in (0, 1).
    #[arg(long, default_value_t = 0.95)]
    pub conf: f64,
    /// Seed of the bootstrap's row draws.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// Runs `vbi-worker analyze`.
pub fn execute(args: Args) -> anyhow::Result<()> {
    let analysis = run(&args)?;
    crate::study::print_json(&serde_json::to_string_pretty(&analysis)?)
}

/// Reads the files and analyses them.
fn run(args: &Args) -> anyhow::Result<SalibAnalysis> {
    let text = std::fs::read_to_string(&args.problem)
        .with_context(|| format!("cannot read problem file {}", args.problem.display()))?;
    let value: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{} is not JSON", args.problem.display()))?;
    let problem = SalibProblem::from_value(&value)
        .map_err(|e| anyhow::anyhow!("{}:\n{e}", args.problem.display()))?;
    let text = std::fs::read_to_string(&args.outputs)
        .with_context(|| format!("cannot read outputs file {}", args.outputs.display()))?;
    let y = parse_outputs(&text).map_err(|e| anyhow::anyhow!("{}: {e}", args.outputs.display()))?;
    let settings = BootstrapSettings {
        resamples: args.resamples,
        conf_level: args.conf,
        seed: args.seed,
    };
    analyze(&problem, &y, args.second_order, &settings)
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.outputs.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixture(name: &str) -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../shared/tests/fixtures/salib/ishigami_second_order")
            .join(name)
    }

    #[test]
    fn reads_salib_files_and_matches_salib() {
        let args = Args {
            problem: fixture("problem.json"),
            outputs: fixture("Y.txt"),
            second_order: true,
            resamples: 50,
            conf: 0.95,
            seed: 1,
        };
        let a = run(&args).unwrap();
        let expected: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(fixture("expected.json")).unwrap())
                .unwrap();
        for (g, row) in a.table.groups.iter().enumerate() {
            assert!((row.S1 - expected["S1"][g].as_f64().unwrap()).abs() < 1e-9);
            assert!((row.ST - expected["ST"][g].as_f64().unwrap()).abs() < 1e-9);
        }
        // Printed shape: {"groups": [...], "S2": [[...]], ...}.
        let v = serde_json::to_value(&a).unwrap();
        assert!(v["groups"][0]["S1_conf"].is_number());
        assert!(v["S2"][0][2].is_number());
    }

    #[test]
    fn a_layout_mismatch_is_an_error_naming_the_option() {
        let args = Args {
            problem: fixture("problem.json"),
            outputs: fixture("Y.txt"),
            second_order: false,
            resamples: 10,
            conf: 0.95,
            seed: 0,
        };
        // 2048 outputs = 256 rows of 8 (second order); not a whole number of rows of 5.
        assert!(format!("{:#}", run(&args).unwrap_err()).contains("--second-order"));
    }
}
