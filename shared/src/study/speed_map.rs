//! Speed maps (docs/statistics.md §1.4): besides the speed-averaged indices, every band's
//! indices at each of K fixed speeds. Speed `k` is a sensitivity sub-study of its own: the
//! study's definition with `speed = {v_k, v_k}` and no map, the same seed, samples, phase sets,
//! sampler and bootstrap, hence the same design, base rows and phases as the headline study
//! (common random numbers: the speeds differ by the speed alone). Its speed group stays, with
//! indices exactly 0, so every sub-study has the headline's runs per row; all its runs share a
//! speed and cross together in lanes. In the plan the headline study keeps phase sets `0..R`
//! and speed `k` has `(k + 1) R .. (k + 2) R`, so a batch stays a phase set and a row range and
//! the queue and workers need nothing new. Each sub-study is aggregated by its own
//! [`SensitivityStudy::aggregate`], exactly as a study of that speed alone.

use super::sensitivity::SensitivityStudy;
use super::*;
use crate::batch::{BatchOutput, BatchSpec};
use crate::limits::MAX_TOTAL_RUNS;
use crate::validation::ValidationErrors;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::ops::ControlFlow;

/// Most fixed speeds of a speed map.
pub const MAX_MAP_SPEEDS: usize = 16;

/// `"speed_map"` of a simulator study: the fixed speeds, as a list or a count evenly spaced
/// over the speed range (docs/statistics.md §1.4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct SpeedMapDefinition {
    /// The speeds (m/s), increasing, each within `model.speed`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speeds: Option<Vec<f64>>,
    /// K speeds `v_min + i (v_max - v_min) / (K - 1)`, `i = 0..K` (one: the range's middle).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "openapi", schema(minimum = 1, maximum = 16))]
    pub count: Option<u32>,
}

/// A speed map's results: one entry per fixed speed, in increasing speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SpeedMapResults {
    /// What the map is and how its studies were drawn.
    pub note: String,
    /// The fixed speeds' results.
    pub speeds: Vec<SpeedPoint>,
}

/// The indices of every group at one fixed speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SpeedPoint {
    /// The speed (m/s).
    pub speed: f64,
    /// True while some of this speed's phase sets are missing.
    pub partial: bool,
    /// This speed's complete phase sets, numbered as in a study of this speed alone.
    pub phase_sets_complete: Vec<u32>,
    /// Runs of this speed done.
    pub runs_completed: u64,
    /// Indices per analysed output, as a study of this speed alone gives them (the speed's
    /// own are exactly 0).
    pub outputs: BTreeMap<String, OutputResults>,
}

/// One cell of the speed × band table, for tables and CSV.
#[derive(Debug, Clone, PartialEq)]
#[allow(non_snake_case)]
pub struct SpeedMapRow {
    /// The speed (m/s).
    pub speed: f64,
    /// The analysed output.
    pub output: String,
    /// The group (a band or `rest`).
    pub group: String,
    /// First-order index (mean of ratios).
    pub S1: f64,
    /// Its half-width.
    pub S1_conf: f64,
    /// Total index (mean of ratios).
    pub ST: f64,
    /// Its half-width.
    pub ST_conf: f64,
}

impl SpeedMapResults {
    /// The table's cells, speed by speed, output by output, groups in report order, without
    /// the speed group (whose indices at a fixed speed are 0).
    pub fn rows(&self) -> Vec<SpeedMapRow> {
        let mut rows = Vec::new();
        for point in &self.speeds {
            for (output, o) in &point.outputs {
                for g in o.mean_of_ratios.groups.iter().filter(|g| g.name != "speed") {
                    rows.push(SpeedMapRow {
                        speed: point.speed,
                        output: output.clone(),
                        group: g.name.clone(),
                        S1: g.S1,
                        S1_conf: g.S1_conf,
                        ST: g.ST,
                        ST_conf: g.ST_conf,
                    });
                }
            }
        }
        rows
    }
}

/// A study with a speed map, prepared to evaluate batches.
#[derive(Debug)]
pub struct SpeedMapStudy {
    pub(super) definition: StudyDefinition,
    /// The headline study: the definition without its map.
    pub(super) main: SensitivityStudy,
    /// The fixed speeds (m/s).
    speeds: Vec<f64>,
    /// One sub-study per fixed speed.
    studies: Vec<SensitivityStudy>,
}

/// The study's definition with `speed_map` removed and, when given, the speed fixed at `v`.
fn without_map(definition: &StudyDefinition, v: Option<f64>) -> StudyDefinition {
    let mut sub = definition.clone();
    if let ModelDefinition::Vbi(m) = &mut sub.model {
        m.speed_map = None;
        if let Some(v) = v {
            m.speed = SpeedRange { min: v, max: v };
        }
    }
    sub
}

/// The definition of the study of speed `v` alone that the map's speed `v` equals: `definition`
/// without its map, `speed = {v, v}`.
pub fn single_speed_definition(definition: &StudyDefinition, v: f64) -> StudyDefinition {
    without_map(definition, Some(v))
}

impl SpeedMapStudy {
    /// Validates a simulator study with `model.speed_map` and prepares the headline study and
    /// one sub-study per fixed speed.
    pub fn new(definition: StudyDefinition) -> Result<Self, ValidationErrors> {
        let ModelDefinition::Vbi(model) = &definition.model else {
            return Err(ValidationErrors::single(
                "model.speed_map",
                "only a vbi study has a speed map",
            ));
        };
        if model.variants.is_some() {
            return Err(ValidationErrors::single(
                "model.speed_map",
                "cannot be combined with model.variants: run one study per variant",
            ));
        }
        let main = SensitivityStudy::new(without_map(&definition, None))?;
        let map = model.speed_map.clone().unwrap_or(SpeedMapDefinition {
            speeds: None,
            count: None,
        });
        let speeds = resolve(&map, model.speed)?;
        let mut studies = Vec::with_capacity(speeds.len());
        for &v in &speeds {
            let study =
                SensitivityStudy::new(single_speed_definition(&definition, v)).map_err(|e| {
                    let mut out = ValidationErrors::new();
                    for err in e.errors {
                        out.push(err.field, format!("{} (speed map at {v} m/s)", err.message));
                    }
                    out
                })?;
            studies.push(study);
        }
        let runs = main.total_runs() + studies.iter().map(|s| s.total_runs()).sum::<u64>();
        if runs > MAX_TOTAL_RUNS {
            return Err(ValidationErrors::single(
                "model.speed_map",
                format!(
                    "the study and its {} fixed speeds need {runs} runs together; at most \
                     {MAX_TOTAL_RUNS} are allowed: lower samples, phase_sets or the number of \
                     speeds",
                    speeds.len()
                ),
            ));
        }
        Ok(Self {
            definition,
            main,
            speeds,
            studies,
        })
    }

    /// Total model runs of the headline study and every fixed speed.
    pub fn total_runs(&self) -> u64 {
        self.main.total_runs() + self.studies.iter().map(|s| s.total_runs()).sum::<u64>()
    }

    /// Work units of one run, at most: the largest of the headline study's and the fixed
    /// speeds' (each has the time step of its own design speed).
    pub fn work_per_run(&self) -> u64 {
        self.studies
            .iter()
            .map(|s| s.work_per_run())
            .fold(self.main.work_per_run(), u64::max)
    }

    /// Phase sets in the plan: R for the headline study and R per fixed speed.
    pub fn plan_phase_sets(&self) -> u32 {
        self.definition.phase_sets * (1 + self.studies.len() as u32)
    }

    /// The sub-study of part `p`: 0 the headline study, `k + 1` fixed speed `k`.
    fn part(&self, p: usize) -> &SensitivityStudy {
        match p {
            0 => &self.main,
            _ => &self.studies[p - 1],
        }
    }

    /// Every batch: the headline study's, then each fixed speed's, renumbered.
    pub fn plan(&self, rows_per_batch: u32) -> Vec<BatchSpec> {
        let r = self.definition.phase_sets;
        (0..=self.studies.len())
            .flat_map(|p| {
                self.part(p)
                    .plan(rows_per_batch)
                    .into_iter()
                    .map(move |b| BatchSpec {
                        phase_set: p as u32 * r + b.phase_set,
                        ..b
                    })
            })
            .collect()
    }

    /// The part of a study's batch (0 the headline study, `k + 1` speed `k`) and the batch as
    /// that part numbers it.
    fn local(&self, b: &BatchSpec) -> (usize, BatchSpec) {
        parts::local(b, self.definition.phase_sets, self.studies.len() + 1)
    }

    /// The outputs of part `p` among `outputs`, renumbered as that part numbers them.
    fn outputs_of(&self, p: usize, outputs: &[BatchOutput]) -> Vec<BatchOutput> {
        parts::outputs_of(
            p,
            outputs,
            self.definition.phase_sets,
            self.studies.len() + 1,
        )
    }

    /// Runs one batch of the part it belongs to.
    pub fn evaluate(
        &self,
        batch: &BatchSpec,
        observer: &mut dyn FnMut(u64) -> ControlFlow<()>,
    ) -> Result<Option<BatchOutput>, EvaluationError> {
        let (p, local) = self.local(batch);
        let out = self.part(p).evaluate(&local, observer)?;
        Ok(out.map(|o| BatchOutput {
            batch: *batch,
            values: o.values,
        }))
    }

    /// The headline study's results with the map under `speed_map`.
    pub fn aggregate(&self, outputs: &[BatchOutput]) -> Result<StudyResults, AggregationError> {
        let r = self.definition.phase_sets;
        let mut results = self.main.aggregate(&self.outputs_of(0, outputs))?;
        let mut points = Vec::with_capacity(self.studies.len());
        for (k, study) in self.studies.iter().enumerate() {
            let at = study.aggregate(&self.outputs_of(k + 1, outputs))?;
            results.partial |= at.partial;
            results.runs_completed += at.runs_completed;
            let first = (k as u32 + 1) * r;
            results
                .phase_sets_complete
                .extend(at.phase_sets_complete.iter().map(|p| first + p));
            points.push(SpeedPoint {
                speed: self.speeds[k],
                partial: at.partial,
                phase_sets_complete: at.phase_sets_complete,
                runs_completed: at.runs_completed,
                outputs: at.outputs,
            });
        }
        results.total_runs = self.total_runs();
        results.definition = self.definition.clone();
        results.notes.push(format!(
            "`speed_map` holds every group's indices at {} fixed speeds, each a study of that \
             speed alone with this study's seed, samples and phase sets (the same design and \
             phases); its phase set r is the study's phase set (k + 1) x {r} + r for speed k.",
            self.speeds.len()
        ));
        results.speed_map = Some(SpeedMapResults {
            note: "Each speed's indices are a Sobol' study of the bands at that one speed: the \
                   speed's own indices are exactly 0, and the bands share the whole variance \
                   of the output at that speed."
                .to_string(),
            speeds: points,
        });
        Ok(results)
    }

    /// The headline study's SALib design: every fixed speed is a study of its own, exported by
    /// running it alone.
    pub fn salib_export(&self, outputs: &[BatchOutput]) -> Result<SalibExport, AggregationError> {
        self.main.salib_export(&self.outputs_of(0, outputs))
    }
}

/// The fixed speeds of `map` over `range`, each checked.
fn resolve(map: &SpeedMapDefinition, range: SpeedRange) -> Result<Vec<f64>, ValidationErrors> {
    let (lo, hi) = (range.min, range.max);
    match (&map.speeds, map.count) {
        (Some(speeds), None) => {
            let mut errors = ValidationErrors::new();
            errors.check(
                (1..=MAX_MAP_SPEEDS).contains(&speeds.len()),
                "model.speed_map.speeds",
                format!(
                    "must list between 1 and {MAX_MAP_SPEEDS} speeds, got {}",
                    speeds.len()
                ),
            );
            for (i, &v) in speeds.iter().enumerate() {
                let at = format!("model.speed_map.speeds[{i}]");
                if !(v >= lo && v <= hi) {
                    errors.push(
                        at,
                        format!("must lie in model.speed [{lo}, {hi}] m/s, got {v} m/s"),
                    );
                } else if i > 0 && v <= speeds[i - 1] {
                    errors.push(
                        at,
                        format!(
                            "must exceed the speed before it, {} m/s, got {v} m/s",
                            speeds[i - 1]
                        ),
                    );
                }
            }
            errors.into_result(speeds.clone())
        }
        (None, Some(k)) if (1..=MAX_MAP_SPEEDS as u32).contains(&k) => Ok(if k == 1 {
            vec![0.5 * (lo + hi)]
        } else {
            (0..k)
                .map(|i| lo + f64::from(i) * (hi - lo) / f64::from(k - 1))
                .collect()
        }),
        (None, Some(k)) => Err(ValidationErrors::single(
            "model.speed_map.count",
            format!("must be an integer in [1, {MAX_MAP_SPEEDS}], got {k}"),
        )),
        _ => Err(ValidationErrors::single(
            "model.speed_map",
            "must give either `speeds` (a list of m/s) or `count` (evenly spaced over \
             model.speed), not both",
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fields(r: Result<Vec<f64>, ValidationErrors>) -> Vec<String> {
        r.unwrap_err().errors.into_iter().map(|e| e.field).collect()
    }

    #[test]
    fn speeds_are_given_or_evenly_spaced_and_checked() {
        let range = SpeedRange {
            min: 10.0,
            max: 36.0,
        };
        let count = |k| SpeedMapDefinition {
            speeds: None,
            count: Some(k),
        };
        assert_eq!(resolve(&count(3), range).unwrap(), [10.0, 23.0, 36.0]);
        assert_eq!(resolve(&count(1), range).unwrap(), [23.0]);
        assert_eq!(
            fields(resolve(&count(17), range)),
            ["model.speed_map.count"]
        );
        let list = |speeds: Vec<f64>| SpeedMapDefinition {
            speeds: Some(speeds),
            count: None,
        };
        assert_eq!(
            resolve(&list(vec![12.0, 30.0]), range).unwrap(),
            [12.0, 30.0]
        );
        assert_eq!(
            fields(resolve(&list(vec![12.0, 12.0, 40.0]), range)),
            ["model.speed_map.speeds[1]", "model.speed_map.speeds[2]"]
        );
        assert_eq!(
            fields(resolve(&list(vec![]), range)),
            ["model.speed_map.speeds"]
        );
        let both = SpeedMapDefinition {
            speeds: Some(vec![12.0]),
            count: Some(2),
        };
        assert_eq!(fields(resolve(&both, range)), ["model.speed_map"]);
    }
}
