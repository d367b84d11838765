//! `vbi-worker plan FILE [--runs B] [--half-width H]`: the best split of a run budget between
//! base rows N and phase sets R (docs/statistics.md §4.2). FILE is a study definition, of which
//! a cheap pilot (`--pilot-samples` rows, `--pilot-phase-sets` sets) runs here first, or the
//! results document of a finished study, used as the pilot. Without `--runs` or
//! `--half-width` the budget is the study's own runs. Prints the plan as JSON.

use anyhow::Context;
use std::path::PathBuf;
use vbi_shared::study::plan::{plan, PlanRequest, DEFAULT_MIN_SAMPLES};
use vbi_shared::study::{BatchSizing, ResultsDocument, Study, StudyResults};
use vbi_shared::validation::parse_json;

/// Flags of `vbi-worker plan`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A study definition (JSON), or the results document of a finished study.
    pub file: PathBuf,
    /// Model runs to spend (default: the study's own, without `--half-width`).
    #[arg(long)]
    pub runs: Option<u64>,
    /// Largest honest half-width wanted for every S1 and ST of every output.
    #[arg(long)]
    pub half_width: Option<f64>,
    /// Fewest base rows per phase set to recommend.
    #[arg(long, default_value_t = DEFAULT_MIN_SAMPLES)]
    pub min_samples: u32,
    /// Base rows per phase set of the pilot run from a definition.
    #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u32).range(2..=4096))]
    pub pilot_samples: u32,
    /// Phase sets of the pilot run from a definition.
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u32).range(2..=100))]
    pub pilot_phase_sets: u32,
    /// Worker threads of the pilot (default: the available cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Runs `vbi-worker plan`.
pub fn execute(args: Args) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.file)
        .with_context(|| format!("cannot read {}", args.file.display()))?;
    let doc =
        parse_json(&text).map_err(|e| anyhow::anyhow!("invalid {}:\n{e}", args.file.display()))?;
    let (pilot, own_runs) = if doc.get("definition").is_some() {
        let results: StudyResults = serde_json::from_value(doc)
            .with_context(|| format!("{} is not a results document", args.file.display()))?;
        let runs = results.total_runs;
        (results, runs)
    } else {
        run_pilot(&args, doc)?
    };
    let request = PlanRequest {
        runs: args
            .runs
            .or_else(|| args.half_width.is_none().then_some(own_runs)),
        half_width: args.half_width,
        min_samples: Some(args.min_samples),
    };
    let plan = plan(&pilot, &request).map_err(|e| anyhow::anyhow!("cannot plan:\n{e}"))?;
    crate::study::print_json(&serde_json::to_string_pretty(&plan)?)
}

/// Runs the pilot of a study definition; returns its results and the study's own runs.
fn run_pilot(args: &Args, mut doc: serde_json::Value) -> anyhow::Result<(StudyResults, u64)> {
    let invalid = |e| anyhow::anyhow!("{} is not a valid study:\n{e}", args.file.display());
    let own = Study::from_value(&doc).map_err(invalid)?;
    if own.speed_sweep().is_some() {
        anyhow::bail!("a speed sweep has no indices to plan");
    }
    doc["samples"] = args.pilot_samples.into();
    doc["phase_sets"] = args.pilot_phase_sets.into();
    let study = Study::from_value(&doc).map_err(invalid)?;
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    eprintln!(
        "pilot: {} phase sets of {} rows, {} runs",
        args.pilot_phase_sets,
        args.pilot_samples,
        study.total_runs()
    );
    let outputs = crate::study::run_batches(&study, &BatchSizing::default(), threads)?;
    match study.aggregate_document(&outputs)? {
        ResultsDocument::Sensitivity(results) => Ok((*results, own.total_runs())),
        ResultsDocument::SpeedSweep(_) => unreachable!("checked above"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pilot_of_a_definition_gives_a_plan_for_the_studys_own_runs() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("g.json");
        std::fs::write(
            &file,
            r#"{"name": "g", "model": {"kind": "g_function", "a": [0, 1, 9]},
                "samples": 1024, "phase_sets": 2, "seed": 3}"#,
        )
        .unwrap();
        let args = Args {
            file: file.clone(),
            runs: None,
            half_width: None,
            min_samples: 64,
            pilot_samples: 32,
            pilot_phase_sets: 4,
            threads: Some(2),
        };
        let text = std::fs::read_to_string(&file).unwrap();
        let (pilot, own) = run_pilot(&args, parse_json(&text).unwrap()).unwrap();
        // 3 inputs: 5 runs per row; the study itself has 2 x 1024 rows.
        assert_eq!(own, 2 * 1024 * 5);
        assert_eq!(
            (pilot.samples, pilot.outputs["y"].per_phase_set.len()),
            (32, 4)
        );
        let request = PlanRequest {
            runs: Some(own),
            half_width: None,
            min_samples: Some(64),
        };
        let p = plan(&pilot, &request).unwrap();
        assert_eq!((p.recommended.samples, p.recommended.phase_sets), (64, 32));
        assert_eq!(p.recommended.runs, own);
    }
}
