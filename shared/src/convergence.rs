//! Convergence checks (docs/physics.md §8): each output of a scenario, or of a few pilot runs of
//! a study, recomputed with twice the modes, half the time step and (for random roads) twice the
//! harmonics, and the relative change of each. A change above the threshold is a warning that
//! names the output, the setting that moved it and the setting that would converge it.
//!
//! Modes and time step are checked on the very same road, run for run. Doubling the harmonics
//! draws a different road (a harmonic road's realisation depends on its grid), so that check
//! compares the *mean* of each output over independent roads, each grid on roads of its own, and
//! warns only when the change exceeds both the threshold and three standard errors of the
//! difference: a shift that sampling noise cannot explain. A study's roads run at its pilot
//! runs' speeds (the refined design's would differ: its B matrix takes other Sobol'
//! coordinates), at least [`STUDY_ROADS`] of them, since the pilot runs themselves share one
//! phase set's road and are not independent.

use crate::batch::BatchSpec;
use crate::physics::road::seeded_variates;
use crate::physics::{time_step_of, RoadInput, RunSummary, SimulationError, Simulator};
use crate::scenario::{RoadSpec, ScenarioDocument, SimulationScenario};
use crate::sensitivity::models::ModelError;
use crate::study::ResultsDocument;
use crate::study::{EvaluationError, SensitivityStudy, Study};
use crate::validation::ValidationErrors;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::ops::ControlFlow;

/// Relative change above which an output counts as not converged, unless a check says otherwise.
pub const DEFAULT_THRESHOLD: f64 = 0.01;
/// Base rows of a study's first phase set run as pilots, unless a check says otherwise.
pub const DEFAULT_PILOT_ROWS: u32 = 2;
/// Road realisations of a scenario's harmonics check.
pub(crate) const SCENARIO_REALISATIONS: u64 = 32;
/// Independent roads, at least, of a sensitivity study's harmonics check at each grid.
pub const STUDY_ROADS: usize = 32;
/// Most modes a refinement asks for (the scenario's bound).
const MAX_MODES: usize = crate::scenario::bounds::MODES.max;

/// How far and where a check looks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckSettings {
    /// Relative change above which an output is flagged (-), in (0, 1).
    pub threshold: f64,
    /// Base rows of phase set 0 a study check runs (each row is one run per design matrix).
    pub pilot_rows: u32,
}

impl Default for CheckSettings {
    fn default() -> Self {
        Self {
            threshold: DEFAULT_THRESHOLD,
            pilot_rows: DEFAULT_PILOT_ROWS,
        }
    }
}

/// A refinement of the discretisation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub enum Refinement {
    /// Twice the bridge modes (`bridge.modes`), capped at the scenario's bound.
    Modes,
    /// Half the time step (`solver.time_step`).
    TimeStep,
    /// Twice the road harmonics (`road.frequencies`); random harmonic roads only.
    Harmonics,
}

/// How one output moved under one refinement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Change {
    /// The output's name (`dif_strain`).
    pub output: String,
    /// The refinement.
    pub refinement: Refinement,
    /// The setting before and after (modes, time step in s, or harmonics).
    pub from: f64,
    /// The refined setting.
    pub to: f64,
    /// Largest relative change over the pilot runs (modes, time step), or relative change of the
    /// mean over the realisations (harmonics) (-).
    pub relative_change: f64,
    /// For the harmonics: standard error of that change of the mean (-); absent otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub standard_error: Option<f64>,
    /// Whether the change stays within the threshold (or, for the harmonics, within noise).
    pub converged: bool,
}

/// A flagged change, in words.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Warning {
    /// The output's name.
    pub output: String,
    /// The setting that moved it.
    pub refinement: Refinement,
    /// The relative change (-).
    pub relative_change: f64,
    /// What to set to converge it.
    pub advice: String,
}

/// The outcome of a check.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ConvergenceReport {
    /// The threshold applied (-).
    pub threshold: f64,
    /// True when no change was flagged.
    pub converged: bool,
    /// Runs the check made (its cost).
    pub runs: u64,
    /// Every output under every refinement that applies.
    pub changes: Vec<Change>,
    /// The flagged changes.
    pub warnings: Vec<Warning>,
}

/// Why a check could not run.
#[derive(Debug, thiserror::Error)]
pub enum CheckError {
    /// The document, or a refined copy of it, is not valid.
    #[error("{0}")]
    Invalid(#[from] ValidationErrors),
    /// A run failed.
    #[error("{0}")]
    Simulation(#[from] SimulationError),
    /// A pilot batch failed.
    #[error("{0}")]
    Evaluation(#[from] EvaluationError),
}

/// The outputs a check compares, by name, from a run's summary.
fn scenario_outputs(s: &RunSummary) -> [(&'static str, f64); 3] {
    [
        ("dif_displacement", s.dif_displacement),
        ("dif_strain", s.dif_strain),
        ("normalized_acceleration", s.normalized_acceleration),
    ]
}

/// The scenario document's settings a refinement changes.
#[derive(Debug, Clone, Copy)]
struct Setting {
    modes: usize,
    time_step: f64,
    harmonics: Option<usize>,
}

/// The settings a refinement changes, read off the parsed scenario (its defaults resolved),
/// with the time step its simulator uses (s).
fn settings_of(scenario: &crate::scenario::Scenario, time_step: f64) -> Setting {
    Setting {
        modes: scenario.bridge().modes(),
        time_step,
        harmonics: match scenario.road() {
            RoadSpec::Random(r) => Some(r.frequencies()),
            _ => None,
        },
    }
}

/// The member `key` of a scenario document, made an object if it is absent or `null`.
fn member<'a>(doc: &'a mut Value, key: &str) -> &'a mut serde_json::Map<String, Value> {
    let map = doc
        .as_object_mut()
        .expect("a parsed scenario document is an object");
    let entry = map
        .entry(key)
        .or_insert_with(|| Value::Object(Default::default()));
    if !entry.is_object() {
        *entry = Value::Object(Default::default());
    }
    entry.as_object_mut().expect("just made an object")
}

/// A copy of the scenario document refined by `r` (`None` when the refinement does not apply).
fn refined(scenario: &Value, setting: Setting, r: Refinement) -> Option<(Value, f64, f64)> {
    let mut doc = scenario.clone();
    match r {
        Refinement::Modes => {
            let to = (2 * setting.modes).min(MAX_MODES);
            if to == setting.modes {
                return None;
            }
            let bridge = member(&mut doc, "bridge");
            bridge.insert("modes".into(), to.into());
            // A per-mode damping list grows with its last ratio.
            if let Some(Value::Array(z)) = bridge.get_mut("damping_ratio") {
                let last = z.last().cloned().unwrap_or(Value::from(0.02));
                z.resize(to, last);
            }
            Some((doc, setting.modes as f64, to as f64))
        }
        Refinement::TimeStep => {
            let to = setting.time_step / 2.0;
            member(&mut doc, "solver").insert("time_step".into(), to.into());
            Some((doc, setting.time_step, to))
        }
        Refinement::Harmonics => {
            let n = setting.harmonics?;
            let to = (2 * n).min(crate::scenario::bounds::FREQUENCIES.max);
            if to == n {
                return None;
            }
            member(&mut doc, "road").insert("frequencies".into(), to.into());
            Some((doc, n as f64, to as f64))
        }
    }
}

/// Relative change of `to` against `from` (-), 0 when both are 0.
fn relative(from: f64, to: f64) -> f64 {
    let scale = from.abs().max(f64::MIN_POSITIVE);
    if from == to {
        0.0
    } else {
        (to - from).abs() / scale
    }
}

/// Mean and standard error of the mean of `v`.
fn mean_se(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    if v.len() < 2 {
        return (mean, 0.0);
    }
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// Builds the change of one output from its base and refined values over the same runs.
fn paired_change(
    output: &str,
    r: Refinement,
    (from, to): (f64, f64),
    base: &[f64],
    fine: &[f64],
    threshold: f64,
) -> Change {
    let relative_change = base
        .iter()
        .zip(fine)
        .map(|(a, b)| relative(*a, *b))
        .fold(0.0, f64::max);
    Change {
        output: output.to_string(),
        refinement: r,
        from,
        to,
        relative_change,
        standard_error: None,
        converged: relative_change <= threshold,
    }
}

/// Builds the change of one output's mean between two independent sets of realisations.
fn mean_change(
    output: &str,
    (from, to): (f64, f64),
    base: &[f64],
    fine: &[f64],
    threshold: f64,
) -> Change {
    let (m0, se0) = mean_se(base);
    let (m1, se1) = mean_se(fine);
    let scale = m0.abs().max(f64::MIN_POSITIVE);
    let relative_change = relative(m0, m1);
    let standard_error = (se0 * se0 + se1 * se1).sqrt() / scale;
    Change {
        output: output.to_string(),
        refinement: Refinement::Harmonics,
        from,
        to,
        relative_change,
        standard_error: Some(standard_error),
        converged: relative_change <= threshold || relative_change <= 3.0 * standard_error,
    }
}

impl ConvergenceReport {
    fn new(threshold: f64, runs: u64, changes: Vec<Change>, scenario_path: &str) -> Self {
        let warnings: Vec<Warning> = changes
            .iter()
            .filter(|c| !c.converged)
            .map(|c| Warning {
                output: c.output.clone(),
                refinement: c.refinement,
                relative_change: c.relative_change,
                advice: advice(c, scenario_path),
            })
            .collect();
        Self {
            threshold,
            converged: warnings.is_empty(),
            runs,
            changes,
            warnings,
        }
    }
}

/// The setting that would converge a flagged change, in words.
fn advice(c: &Change, path: &str) -> String {
    let field = |f: &str| crate::validation::join_path(path, f);
    match c.refinement {
        Refinement::Modes => format!(
            "{} moved {:.2} % from {} to {} modes: set {} to {} or more (and keep {} true)",
            c.output,
            100.0 * c.relative_change,
            c.from,
            c.to,
            field("bridge.modes"),
            c.to,
            field("bridge.static_correction"),
        ),
        Refinement::TimeStep => format!(
            "{} moved {:.2} % when the time step was halved to {:.3e} s: set {} to {:.3e} or less",
            c.output,
            100.0 * c.relative_change,
            c.to,
            field("solver.time_step"),
            c.to,
        ),
        Refinement::Harmonics => format!(
            "the mean of {} moved {:.2} % (standard error {:.2} %) from {} to {} harmonics: set {} to {} or more",
            c.output,
            100.0 * c.relative_change,
            100.0 * c.standard_error.unwrap_or(0.0),
            c.from,
            c.to,
            field("road.frequencies"),
            c.to,
        ),
    }
}

/// Checks a simulation scenario document: its outputs at its speed under each refinement, the
/// harmonics over `SCENARIO_REALISATIONS` seeded roads.
pub fn check_scenario(
    document: &Value,
    settings: CheckSettings,
) -> Result<ConvergenceReport, CheckError> {
    let scenario = SimulationScenario::from_value(document, "")?;
    let speed = scenario.speed().get();
    let base = Simulator::new(&scenario)?;
    let random = match scenario.scenario().road() {
        RoadSpec::Random(r) => Some(r.clone()),
        _ => None,
    };
    let setting = settings_of(scenario.scenario(), base.time_step());
    let mut runs = 0u64;
    let mut run = |sim: &Simulator, input: RoadInput<'_>| {
        runs += 1;
        sim.simulate(speed, input)
    };
    let reference = run(&base, RoadInput::Scenario)?;
    let mut changes = Vec::new();
    for r in [Refinement::Modes, Refinement::TimeStep] {
        let Some((doc, from, to)) = refined(document, setting, r) else {
            continue;
        };
        let fine = Simulator::new(&SimulationScenario::from_value(&doc, "")?)?;
        let out = run(&fine, RoadInput::Scenario)?;
        for ((name, a), (_, b)) in scenario_outputs(&reference)
            .iter()
            .zip(scenario_outputs(&out))
        {
            changes.push(paired_change(
                name,
                r,
                (from, to),
                &[*a],
                &[b],
                settings.threshold,
            ));
        }
    }
    if let Some((doc, from, to)) = refined(document, setting, Refinement::Harmonics) {
        let fine = Simulator::new(&SimulationScenario::from_value(&doc, "")?)?;
        let amplitudes = random
            .as_ref()
            .map(|r| r.amplitudes())
            .expect("harmonic road");
        // Each grid on roads of its own (seeds 0.. and then the next ones), so the two means
        // are independent as the standard error of their difference assumes.
        let mut sample = |sim: &Simulator, n: usize| -> Result<Vec<[f64; 3]>, SimulationError> {
            let first = if n == from as usize {
                0
            } else {
                SCENARIO_REALISATIONS
            };
            (first..first + SCENARIO_REALISATIONS)
                .map(|seed| {
                    let (rayleigh, phases) = seeded_variates(seed, n, amplitudes);
                    let s = run(
                        sim,
                        RoadInput::Variates {
                            rayleigh: &rayleigh,
                            phases: &phases,
                        },
                    )?;
                    Ok(scenario_outputs(&s).map(|(_, v)| v))
                })
                .collect()
        };
        let (coarse, refined) = (sample(&base, from as usize)?, sample(&fine, to as usize)?);
        for (o, (name, _)) in scenario_outputs(&reference).iter().enumerate() {
            let a: Vec<f64> = coarse.iter().map(|v| v[o]).collect();
            let b: Vec<f64> = refined.iter().map(|v| v[o]).collect();
            changes.push(mean_change(name, (from, to), &a, &b, settings.threshold));
        }
    }
    Ok(ConvergenceReport::new(
        settings.threshold,
        runs,
        changes,
        "",
    ))
}

/// Checks a study document on its pilot runs: the first `pilot_rows` base rows of phase set 0,
/// every run of each row, with the study's own design (the first grid points of a sweep); refined studies run the same batch, so
/// the modes and time-step checks compare the very same runs.
pub fn check_study(
    document: &Value,
    settings: CheckSettings,
) -> Result<ConvergenceReport, CheckError> {
    let study = Study::from_value(document)?;
    // The study's first batch of `pilot_rows` rows: the first base rows of phase set 0, or the
    // first grid points of a sweep.
    let pilot: BatchSpec = study
        .plan(settings.pilot_rows.max(1))
        .into_iter()
        .next()
        .expect("a valid study has at least one batch");
    let outputs = study.output_names().to_vec();
    let mut runs = 0u64;
    let mut evaluate = |s: &Study| -> Result<Vec<f64>, CheckError> {
        let out = s
            .evaluate(&pilot, &mut |_| ControlFlow::Continue(()))?
            .expect("an unobserved batch runs to its end");
        runs += (out.values.len() / outputs.len()) as u64;
        Ok(out.values)
    };
    let column = |values: &[f64], o: usize| -> Vec<f64> {
        values
            .iter()
            .skip(o)
            .step_by(outputs.len())
            .copied()
            .collect()
    };
    let base = evaluate(&study)?;
    let Some(scenario) = document.pointer("/model/scenario") else {
        // Analytic models have no discretisation to refine.
        return Ok(ConvergenceReport::new(settings.threshold, runs, vec![], ""));
    };
    let path = "model.scenario";
    let design_speed = document
        .pointer("/model/speed/max")
        .and_then(Value::as_f64)
        .unwrap_or(f64::NAN);
    let setting = match study.speed_sweep() {
        // A sweep's pilot points lie on its first bridge, whose rigidity the sweep sets; a
        // halved time step is then that bridge's own, halved.
        Some(sweep) => {
            let mut first = scenario.clone();
            member(&mut first, "bridge").insert(
                "flexural_rigidity".into(),
                sweep.bridges()[0].flexural_rigidity.into(),
            );
            let parsed = ScenarioDocument::from_value(&first, path)?.scenario;
            settings_of(&parsed, time_step_of(&parsed, design_speed))
        }
        // The study has validated its scenario (temporal or spatial road) already.
        None => {
            let parsed = ScenarioDocument::from_value(scenario, path)?.scenario;
            settings_of(&parsed, time_step_of(&parsed, design_speed))
        }
    };
    let mut changes = Vec::new();
    let mut road_runs = 0u64;
    for r in [
        Refinement::Modes,
        Refinement::TimeStep,
        Refinement::Harmonics,
    ] {
        let Some((refined_scenario, from, to)) = refined(scenario, setting, r) else {
            continue;
        };
        let mut doc = document.clone();
        *doc.pointer_mut("/model/scenario").expect("checked above") = refined_scenario;
        let refined_study = Study::from_value(&doc)?;
        if let (Refinement::Harmonics, Ok(coarse), Ok(fine)) =
            (r, study.sensitivity(), refined_study.sensitivity())
        {
            let (a, b) = harmonics_on_independent_roads(coarse, fine, &pilot, &mut road_runs)?;
            for (o, name) in outputs.iter().enumerate() {
                changes.push(mean_change(
                    name,
                    (from, to),
                    &column(&a, o),
                    &column(&b, o),
                    settings.threshold,
                ));
            }
            continue;
        }
        let fine = evaluate(&refined_study)?;
        for (o, name) in outputs.iter().enumerate() {
            let (a, b) = (column(&base, o), column(&fine, o));
            changes.push(if r == Refinement::Harmonics {
                mean_change(name, (from, to), &a, &b, settings.threshold)
            } else {
                paired_change(name, r, (from, to), &a, &b, settings.threshold)
            });
        }
    }
    Ok(ConvergenceReport::new(
        settings.threshold,
        runs + road_runs,
        changes,
        path,
    ))
}

/// The outputs (row-major, one row per road) of a sensitivity study's harmonics check at its
/// own grid (`coarse`) and at twice the harmonics (`fine`): [`STUDY_ROADS`] roads or one per
/// pilot run if there are more, road `j` at the speed of pilot run `j mod runs`, each grid on
/// roads of its own. The pilot points' speeds are the study's, not those the refined design
/// would draw (its B matrix takes other Sobol' coordinates when the inputs double), and each
/// road is independent, so the standard error of the change of the mean is right; the pilot
/// runs themselves share their phase set's road.
fn harmonics_on_independent_roads(
    coarse: &SensitivityStudy,
    fine: &SensitivityStudy,
    pilot: &BatchSpec,
    runs: &mut u64,
) -> Result<(Vec<f64>, Vec<f64>), CheckError> {
    let speeds = coarse.run_speeds(pilot);
    let roads = speeds.len().max(STUDY_ROADS);
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for j in 0..roads {
        let speed = speeds[j % speeds.len()];
        for (study, stream, out) in [(coarse, 0, &mut a), (fine, 1, &mut b)] {
            let values = study
                .evaluate_on_road(speed, stream, j as u64)
                .map_err(|ModelError::Simulation(e)| CheckError::Simulation(e))?;
            out.extend(values);
            *runs += 1;
        }
    }
    Ok((a, b))
}

/// Whether a study's outputs converged, as its status and results report it (docs/physics.md
/// §8): the check of its pilot runs, or why there is none (yet).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "status", rename_all = "snake_case")]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub enum StudyConvergence {
    /// The check has not run yet (a running study on the server).
    #[default]
    Pending,
    /// The check ran: its report.
    Checked(ConvergenceReport),
    /// The check could not run (e.g. a refined copy exceeds a bound): why, in words.
    NotChecked {
        /// Why the check could not run.
        reason: String,
    },
}

impl StudyConvergence {
    /// Checks a study document with the default settings, as both `vbi-worker study` and the
    /// server do, so the two publish the same report; a check that cannot run says why.
    pub fn of_study(document: &Value) -> StudyConvergence {
        match check_study(document, CheckSettings::default()) {
            Ok(report) => StudyConvergence::Checked(report),
            Err(e) => StudyConvergence::NotChecked {
                reason: e.to_string(),
            },
        }
    }
}

/// A study's results as they are published: the results document with its convergence check
/// under the key `convergence`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PublishedResults<'a> {
    /// The indices or the sweep.
    #[serde(flatten)]
    pub results: &'a ResultsDocument,
    /// Whether the outputs converged.
    pub convergence: &'a StudyConvergence,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A two-band truck study on a coarse road grid, cheap enough for a debug build.
    fn study(frequencies: usize) -> Study {
        Study::from_value(&serde_json::json!({
            "name": "pilot speeds",
            "model": {
                "kind": "vbi",
                "scenario": {"bridge": {"modes": 3}, "road": {"class": "A", "frequencies": frequencies}},
                "speed": {"min": 20.0, "max": 30.0},
                "bands": [{"name": "low", "min_hz": 0.2, "max_hz": 4.6},
                          {"name": "high", "min_hz": 4.6, "max_hz": 12.5}]
            },
            "samples": 8,
            "outputs": ["dif_displacement"],
            "seed": 5
        }))
        .unwrap()
    }

    #[test]
    fn the_harmonics_check_keeps_the_pilot_speeds_and_draws_independent_roads() {
        let (coarse, fine) = (study(40), study(80));
        let (coarse, fine) = (coarse.sensitivity().unwrap(), fine.sensitivity().unwrap());
        let pilot = BatchSpec {
            phase_set: 0,
            row_start: 0,
            row_end: 1,
        };
        let speeds = coarse.run_speeds(&pilot);
        // A, AB[speed], AB[low], AB[high], B: the speed mix takes B's speed, the bands A's.
        assert_eq!(speeds.len(), 5);
        assert_eq!(speeds[0].to_bits(), speeds[2].to_bits());
        assert_eq!(speeds[1].to_bits(), speeds[4].to_bits());
        assert!(speeds.iter().all(|v| (20.0..=30.0).contains(v)));
        // The refined design would move the B speeds: its B matrix takes other coordinates.
        let refined = fine.run_speeds(&pilot);
        assert_eq!(refined[0], speeds[0]);
        assert_ne!(refined[4], speeds[4]);
        let mut runs = 0;
        let (a, b) = harmonics_on_independent_roads(coarse, fine, &pilot, &mut runs).unwrap();
        assert_eq!(
            (a.len(), b.len(), runs),
            (STUDY_ROADS, STUDY_ROADS, 2 * STUDY_ROADS as u64)
        );
        // Road j runs at pilot speed j mod 5: the same road of the same grid at the same
        // speed gives the same output, another road another one.
        assert_eq!(a[7], coarse.evaluate_on_road(speeds[2], 0, 7).unwrap()[0]);
        assert_ne!(a[7], coarse.evaluate_on_road(speeds[2], 0, 12).unwrap()[0]);
        // The two grids' roads are drawn from streams of their own.
        assert_ne!(b[7], fine.evaluate_on_road(speeds[2], 0, 7).unwrap()[0]);
        assert_eq!(b[7], fine.evaluate_on_road(speeds[2], 1, 7).unwrap()[0]);
        // Independent roads spread: the outputs are not one road's.
        let distinct: std::collections::BTreeSet<u64> = a.iter().map(|v| v.to_bits()).collect();
        assert_eq!(distinct.len(), STUDY_ROADS);
    }
}
