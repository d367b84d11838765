//! `vbi-worker study FILE [--threads N] [--plot DIR] [--format json|table|csv]`: runs a whole
//! study (sensitivity or speed sweep) on this machine and prints its results JSON — the same
//! document the server returns, with the convergence check of its pilot runs
//! (docs/physics.md §8) — or the table or CSV `vbi-worker results` prints of it.
//! Batches are spread over threads; the results do not depend on how many.

use crate::format::{render, Format};
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::{IsTerminal, Write};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;
use vbi_shared::batch::{BatchOutput, BatchSpec};
use vbi_shared::convergence::{PublishedResults, StudyConvergence};
use vbi_shared::plot;
use vbi_shared::sensitivity::salib::{column_text, matrix_text};
use vbi_shared::study::{BatchSizing, Crowd, ResultsDocument, Study, TargetState};
use vbi_shared::validation::parse_json;

/// Flags of `vbi-worker study`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Study definition (JSON; see examples/ishigami.json, examples/paper-table-iv.json,
    /// examples/paper-fig5.json).
    pub file: PathBuf,
    /// Worker threads (default: the available cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Base rows per batch (default: the server's sizing, `BatchSizing::default()`: a
    /// simulator batch holds at most 0.3 s of one core by the study's work per run, the last
    /// ones cut smaller so the threads finish together; an analytic one at most 50 000 output
    /// values).
    #[arg(long)]
    pub rows_per_batch: Option<u32>,
    /// Also write the design in SALib's layout to this directory: `problem.json`, and per phase
    /// set `phase_set_<r>/X.txt`, `Y_<output>.txt` (and `phases.txt`, rad).
    #[arg(long, value_name = "DIR")]
    pub salib_dir: Option<PathBuf>,
    /// Also write the study's pictures to this directory: for a speed sweep the paper's Fig. 5
    /// of each output, `<output>.svg` (docs/physics.md §6.1); for a sensitivity study the S1/ST
    /// bars of each output, `indices_<output>.svg`, and their convergence over phase sets,
    /// `convergence_<output>.svg` (docs/statistics.md §4, §4.1).
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
    /// How the results are printed: the JSON document (default), an aligned table of the
    /// indices (4 decimals), or CSV with every number in its shortest exact form.
    #[arg(long, value_enum, default_value_t = Format::Json)]
    pub format: Format,
}

/// Runs `vbi-worker study`.
pub fn execute(args: Args) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.file)
        .with_context(|| format!("cannot read study file {}", args.file.display()))?;
    let invalid = |e| anyhow::anyhow!("{} is not a valid study:\n{e}", args.file.display());
    let document = parse_json(&text).map_err(invalid)?;
    let study = Study::from_value(&document).map_err(invalid)?;
    if args.salib_dir.is_some() && study.speed_sweep().is_some() {
        anyhow::bail!("--salib-dir exports a sensitivity design; a speed_sweep study has none");
    }
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let sizing = BatchSizing {
        rows_per_batch: args.rows_per_batch,
        ..BatchSizing::default()
    };
    let convergence = StudyConvergence::of_study(&document);
    report_convergence(&convergence);
    let started = Instant::now();
    let outputs = run_to_target(&study, &sizing, threads)?;
    let seconds = started.elapsed().as_secs_f64();
    let results = study.aggregate_document(&outputs)?;
    let runs: u64 = outputs
        .iter()
        .map(|b| u64::from(b.batch.row_end - b.batch.row_start))
        .sum::<u64>()
        * u64::from(study.runs_per_row());
    eprintln!(
        "{runs} runs in {seconds:.2} s on {threads} thread(s): {:.0} runs/s ({:.0} runs/s per thread)",
        runs as f64 / seconds,
        runs as f64 / seconds / threads as f64
    );
    if let Some(dir) = &args.salib_dir {
        write_salib(&study, &outputs, dir)?;
    }
    if let Some(dir) = &args.plot {
        write_plots(&results, dir)?;
    }
    print(
        &PublishedResults {
            results: &results,
            convergence: &convergence,
        },
        args.format,
    )
}

/// Tells the user on stderr what the convergence check of the pilot runs found.
fn report_convergence(convergence: &StudyConvergence) {
    match convergence {
        StudyConvergence::Checked(report) if report.converged => eprintln!(
            "convergence check: every output converged within {} % ({} pilot runs)",
            100.0 * report.threshold,
            report.runs
        ),
        StudyConvergence::Checked(report) => {
            for w in &report.warnings {
                eprintln!("convergence warning: {}", w.advice);
            }
        }
        StudyConvergence::NotChecked { reason } => {
            eprintln!("convergence check not run: {reason}")
        }
        StudyConvergence::Pending => {}
    }
}

/// Writes every picture of a study's results under `dir`: a sweep's Fig. 5 of each output,
/// `<output>.svg`; a sensitivity study's indices of each output, `indices_<output>.svg`, and
/// (without variants) their convergence over phase sets, `convergence_<output>.svg`, and with a
/// speed map its heat map of each output, `speed_map_<output>.svg`.
fn write_plots(results: &ResultsDocument, dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let names = match results {
        ResultsDocument::SpeedSweep(sweep) => plot::names(sweep),
        ResultsDocument::Sensitivity(study) => [
            plot::index_plot_names(study),
            plot::convergence_plot_names(study),
            plot::heat_map_names(study),
        ]
        .concat(),
    };
    for name in names {
        let svg = match results {
            ResultsDocument::SpeedSweep(sweep) => plot::fig5_svg(sweep, &name),
            ResultsDocument::Sensitivity(study) if name.starts_with("convergence_") => {
                plot::convergence_svg(study, &name)
            }
            ResultsDocument::Sensitivity(study) => {
                plot::indices_svg(study, &name).or_else(|| plot::heat_map_svg(study, &name))
            }
        };
        let Some(svg) = svg else {
            continue;
        };
        let path = dir.join(format!("{name}.svg"));
        std::fs::write(&path, svg?).with_context(|| format!("cannot write {}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

/// Prints the results document in `format` (JSON: the document itself, pretty-printed).
fn print(results: &PublishedResults, format: Format) -> anyhow::Result<()> {
    match format {
        Format::Json => print_json(&serde_json::to_string_pretty(results)?),
        _ => print_json(render(&serde_json::to_value(results)?, format)?.trim_end()),
    }
}

/// Writes a document to stdout; a reader that went away (`| head`) is not an error.
pub(crate) fn print_json(text: &str) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{text}").and_then(|()| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        result => result.context("cannot write to stdout"),
    }
}

/// Evaluates the batches of `study` on `threads` threads, cut by `sizing` for those threads
/// as the server cuts them for its crowd (`Crowd::local`: no ceiling, a shrinking tail;
/// docs/service.md §6.1): a fixed study's, or a target study's checkpoint by checkpoint until
/// it stops, as the server does (docs/statistics.md §4.3); stops all at the first failure.
pub(crate) fn run_to_target(
    study: &Study,
    sizing: &BatchSizing,
    threads: usize,
) -> anyhow::Result<Vec<BatchOutput>> {
    let crowd = Crowd::local(u32::try_from(threads).unwrap_or(u32::MAX));
    let rows = sizing.rows_for(study, &crowd);
    let mut outputs = run_batches(study, sizing, threads)?;
    let mut planned = study.definition().phase_sets;
    while let Some(progress) = study.target_progress(&outputs)? {
        let widest = progress
            .indices
            .iter()
            .max_by(|a, b| a.half_width.total_cmp(&b.half_width));
        if let (Some(checkpoint), Some(w)) = (progress.checkpoint, widest) {
            let projected = progress
                .projected_runs
                .map(|runs| format!("; projected to the target: {runs} runs"))
                .unwrap_or_default();
            eprintln!(
                "checkpoint {checkpoint} phase sets: widest named index {} {:?} of {} at ±{:.4} \
                 (target ±{}){projected}",
                w.group, w.index, w.output, w.half_width, progress.half_width
            );
        }
        if progress.state != TargetState::Running {
            eprintln!(
                "target study stopped at {} phase sets: {:?}",
                progress.phase_sets, progress.state
            );
            break;
        }
        let plan = sizing.checkpoint_plan(study, rows, planned..progress.phase_sets, &crowd);
        outputs.extend(run_plan(study, &plan, threads)?);
        planned = progress.phase_sets;
    }
    Ok(outputs)
}

/// Evaluates every batch of `study` (a target study's up to its first checkpoint), cut by
/// `sizing` for `threads` threads, on those threads; stops all at the first failure.
pub(crate) fn run_batches(
    study: &Study,
    sizing: &BatchSizing,
    threads: usize,
) -> anyhow::Result<Vec<BatchOutput>> {
    let crowd = Crowd::local(u32::try_from(threads).unwrap_or(u32::MAX));
    run_plan(study, &sizing.plan(study, &crowd), threads)
}

/// Evaluates the batches `plan` of `study` on `threads` threads; stops all at the first
/// failure.
fn run_plan(study: &Study, plan: &[BatchSpec], threads: usize) -> anyhow::Result<Vec<BatchOutput>> {
    let runs: u64 = plan
        .iter()
        .map(|b| u64::from(b.row_end - b.row_start))
        .sum::<u64>()
        * u64::from(study.runs_per_row());
    let bar = progress_bar(runs);
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let done: Mutex<Vec<BatchOutput>> = Mutex::new(Vec::with_capacity(plan.len()));
    let first_error: Mutex<Option<anyhow::Error>> = Mutex::new(None);
    std::thread::scope(|scope| {
        for _ in 0..threads.min(plan.len()) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= plan.len() || failed.load(Ordering::Relaxed) {
                    return;
                }
                let mut reported = 0;
                let mut observer = |runs: u64| {
                    bar.inc(runs - reported);
                    reported = runs;
                    if failed.load(Ordering::Relaxed) {
                        ControlFlow::Break(())
                    } else {
                        ControlFlow::Continue(())
                    }
                };
                match study.evaluate(&plan[i], &mut observer) {
                    Ok(Some(out)) => done.lock().expect("no panics hold it").push(out),
                    Ok(None) => return,
                    Err(e) => {
                        failed.store(true, Ordering::Relaxed);
                        first_error
                            .lock()
                            .expect("no panics hold it")
                            .get_or_insert(e.into());
                        return;
                    }
                }
            });
        }
    });
    bar.finish_and_clear();
    if let Some(e) = first_error.into_inner().expect("threads joined") {
        return Err(e.context("the study stopped"));
    }
    Ok(done.into_inner().expect("threads joined"))
}

/// A bar of runs done, rate and ETA on stderr when it is a terminal; hidden otherwise.
fn progress_bar(total: u64) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total);
    if let Ok(style) = ProgressStyle::with_template(
        "{wide_bar} {human_pos}/{human_len} runs  {per_sec}  ETA {eta}",
    ) {
        bar.set_style(style);
    }
    bar
}

/// Writes the design and outputs in SALib's layout under `dir`.
fn write_salib(study: &Study, outputs: &[BatchOutput], dir: &Path) -> anyhow::Result<()> {
    let export = study.salib_export(outputs)?;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let write = |path: PathBuf, text: String| {
        std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))
    };
    write(
        dir.join("problem.json"),
        serde_json::to_string_pretty(&export.problem)?,
    )?;
    for set in &export.phase_sets {
        let sub = dir.join(format!("phase_set_{}", set.phase_set));
        std::fs::create_dir_all(&sub)
            .with_context(|| format!("cannot create {}", sub.display()))?;
        write(sub.join("X.txt"), matrix_text(&set.x))?;
        for (name, y) in &set.y {
            write(sub.join(format!("Y_{name}.txt")), column_text(y))?;
        }
        if !set.phases.is_empty() {
            write(sub.join("phases.txt"), column_text(&set.phases))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use vbi_shared::sensitivity::bootstrap::BootstrapSettings;
    use vbi_shared::sensitivity::salib::{analyze, parse_outputs, SalibProblem};

    /// The default sizing with `rows` base rows a batch forced.
    fn forced(rows: u32) -> BatchSizing {
        BatchSizing {
            rows_per_batch: Some(rows),
            ..BatchSizing::default()
        }
    }

    fn study() -> Study {
        Study::from_value(
            &serde_json::json!({"name": "t", "model": {"kind": "ishigami"},
            "samples": 50, "phase_sets": 2, "second_order": true, "seed": 8}),
        )
        .unwrap()
    }

    #[test]
    fn threads_do_not_change_the_results() {
        let s = study();
        let one = s
            .aggregate(&run_batches(&s, &forced(7), 1).unwrap())
            .unwrap();
        let three = s
            .aggregate(&run_batches(&s, &forced(7), 3).unwrap())
            .unwrap();
        assert_eq!(
            serde_json::to_string(&one).unwrap(),
            serde_json::to_string(&three).unwrap()
        );
    }

    #[test]
    fn a_target_study_runs_checkpoint_by_checkpoint_to_the_fixed_studys_results() {
        let definition = serde_json::json!({"name": "t", "model": {"kind": "ishigami"},
            "samples": 32, "phase_sets": 2, "sampler": "random", "seed": 3, "resamples": 20,
            "target": {"half_width": 0.08, "checkpoint_every": 2}});
        let s = Study::from_value(&definition).unwrap();
        let one = s
            .aggregate(&run_to_target(&s, &forced(32), 1).unwrap())
            .unwrap();
        let three = s
            .aggregate(&run_to_target(&s, &forced(5), 3).unwrap())
            .unwrap();
        assert_eq!(
            serde_json::to_string(&one).unwrap(),
            serde_json::to_string(&three).unwrap()
        );
        let target = one.target.as_ref().unwrap();
        assert_eq!(target.state, TargetState::TargetMet);
        assert!(target.phase_sets > 2);
        // The fixed study of that many sets.
        let mut fixed = definition.clone();
        fixed.as_object_mut().unwrap().remove("target");
        fixed["phase_sets"] = target.phase_sets.into();
        let f = Study::from_value(&fixed).unwrap();
        let reference = f
            .aggregate(&run_batches(&f, &forced(32), 2).unwrap())
            .unwrap();
        assert_eq!(
            serde_json::to_string(&one.outputs).unwrap(),
            serde_json::to_string(&reference.outputs).unwrap()
        );
    }

    #[test]
    fn threads_do_not_change_a_sweeps_results() {
        let s = Study::from_value(&serde_json::json!({"name": "t", "model": {
            "kind": "speed_sweep",
            "scenario": {"bridge": {"span": 20.0, "modes": 3},
                         "vehicle": {"kind": "quarter_car", "sprung_mass": 4000.0,
                                     "suspension_stiffness": 4.0e5, "suspension_damping": 1.0e4,
                                     "unsprung_mass": 500.0, "tyre_stiffness": 2.0e6,
                                     "tyre_damping": 0.0},
                         "road": {"class": "B", "frequencies": 30}},
            "speed": {"min": 12.0, "max": 20.0, "count": 5},
            "bridge_frequency": {"min_hz": 3.0, "max_hz": 4.0, "count": 2},
            "realisations": 2}, "seed": 5}))
        .unwrap();
        let text = |rows, threads| {
            let outputs = run_batches(&s, &forced(rows), threads).unwrap();
            serde_json::to_string(&s.aggregate_document(&outputs).unwrap()).unwrap()
        };
        let one = text(1, 1);
        assert_eq!(one, text(3, 2));
        assert_eq!(one, text(7, 3));
        // Cut by the crowd model for 3 threads: a body and a shrinking tail, the same results.
        let crowd = Crowd::local(3);
        let sized = BatchSizing::default().plan(&s, &crowd);
        let sizes: Vec<u32> = sized.iter().map(|b| b.row_end - b.row_start).collect();
        assert!(sizes.windows(2).any(|w| w[1] < w[0]), "a tail: {sizes:?}");
        let outputs = run_batches(&s, &BatchSizing::default(), 3).unwrap();
        assert_eq!(outputs.len(), sized.len());
        assert_eq!(
            one,
            serde_json::to_string(&s.aggregate_document(&outputs).unwrap()).unwrap()
        );
    }

    #[test]
    fn a_sensitivity_study_writes_its_indices_pictures() {
        let s = study();
        let results = s
            .aggregate_document(&run_batches(&s, &forced(50), 1).unwrap())
            .unwrap();
        let dir = std::env::temp_dir().join(format!("vbi-plots-{}", std::process::id()));
        write_plots(&results, &dir).unwrap();
        let svg = std::fs::read_to_string(dir.join("indices_y.svg")).unwrap();
        let convergence = std::fs::read_to_string(dir.join("convergence_y.svg")).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(svg.starts_with("<svg"));
        // 3 groups x (S1, ST) x 2 phase sets.
        assert_eq!(svg.matches("<circle").count(), 12);
        assert!(convergence.starts_with("<svg") && convergence.contains("phase sets r"));
    }

    #[test]
    fn salib_files_read_back_give_the_studys_indices() {
        let s = study();
        let outputs = run_batches(&s, &forced(50), 2).unwrap();
        let results = s.aggregate(&outputs).unwrap();
        let dir = std::env::temp_dir().join(format!("vbi-salib-{}", std::process::id()));
        write_salib(&s, &outputs, &dir).unwrap();
        let problem = SalibProblem::from_value(
            &serde_json::from_str(&std::fs::read_to_string(dir.join("problem.json")).unwrap())
                .unwrap(),
        )
        .unwrap();
        let y = parse_outputs(
            &std::fs::read_to_string(dir.join("phase_set_1").join("Y_y.txt")).unwrap(),
        )
        .unwrap();
        let x = std::fs::read_to_string(dir.join("phase_set_1").join("X.txt")).unwrap();
        assert_eq!(x.lines().count(), 50 * 8);
        assert_eq!(x.lines().next().unwrap().split(' ').count(), 3);
        std::fs::remove_dir_all(&dir).unwrap();
        let settings = BootstrapSettings {
            resamples: 10,
            conf_level: 0.95,
            seed: 0,
        };
        let a = analyze(&problem, &y, true, &settings).unwrap();
        let own = &results.outputs["y"].per_phase_set[1].indices;
        for (x, o) in a.table.groups.iter().zip(&own.groups) {
            assert_eq!((x.S1, x.ST), (o.S1, o.ST));
        }
    }
}
