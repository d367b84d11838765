//! Sensitivity studies: grouped Sobol' indices of the simulator or an analytic model by the
//! Saltelli design, averaged over phase sets (docs/statistics.md §2, §4).

use super::batches::{check_spec, complete_phase_sets, done_rows, DoneRows, Shape};
use super::prepare::{self, GroupInfo};
use super::target::TargetProgress;
use super::*;
use crate::batch::{BatchOutput, BatchSpec};
use crate::sensitivity::averaging::{between_set_se, mean_of_ratios, pooled, Sanity};
use crate::sensitivity::bootstrap::{BootstrapSettings, DesignAnalysis, Estimate};
use crate::sensitivity::design::{Design, Run};
use crate::sensitivity::estimators::RowLayout;
use crate::sensitivity::models::Model;
use crate::sensitivity::over_sets;
use crate::sensitivity::report::{pair_matrix, IndexTable};
use crate::validation::ValidationErrors;
use std::collections::BTreeMap;
use std::ops::{ControlFlow, Range};

/// One phase set's analysis of one output.
struct SetAnalysis {
    phase_set: u32,
    /// Base rows done, for a phase set still running.
    rows_done: Option<u32>,
    analysis: DesignAnalysis,
}

/// A validated sensitivity study, prepared to evaluate batches (docs/statistics.md §2, §4).
#[derive(Debug)]
pub struct SensitivityStudy {
    pub(super) definition: StudyDefinition,
    pub(super) model: Box<dyn Model>,
    pub(super) groups: Vec<GroupInfo>,
    work_per_run: u64,
    pub(super) design: Design,
    settings: BootstrapSettings,
}

impl SensitivityStudy {
    /// Validates an already parsed definition and prepares the study.
    pub fn new(definition: StudyDefinition) -> Result<Self, ValidationErrors> {
        let prepared = prepare::prepare(&definition)?;
        if definition.target.is_some() {
            let groups: Vec<String> = prepared
                .groups
                .iter()
                .map(|g| g.group.name.clone())
                .collect();
            let g = groups.len() as u64;
            let runs_per_row = if definition.second_order {
                2 * g + 2
            } else {
                g + 2
            };
            let mut errors = ValidationErrors::new();
            super::target::check(
                &definition,
                prepared.model.outputs(),
                &groups,
                u64::from(definition.samples) * runs_per_row,
                &mut errors,
            );
            errors.into_result(())?;
        }
        let laws = prepared.model.inputs().iter().map(|i| i.law).collect();
        let groups: Vec<_> = prepared.groups.iter().map(|g| g.group.clone()).collect();
        let design = Design::new(
            laws,
            &groups,
            definition.second_order,
            definition.sampler,
            definition.seed,
            prepared.model.fixed_phase_count(),
        );
        let settings = BootstrapSettings {
            resamples: definition.resamples as usize,
            conf_level: definition.conf_level,
            seed: definition.seed,
        };
        Ok(Self {
            definition,
            model: prepared.model,
            groups: prepared.groups,
            work_per_run: prepared.work_per_run,
            design,
            settings,
        })
    }

    /// The definition this study was built from.
    pub fn definition(&self) -> &StudyDefinition {
        &self.definition
    }

    /// Names of the groups, in the order of every index table (`speed`, bands, `rest`, ...).
    pub fn group_names(&self) -> Vec<String> {
        self.groups.iter().map(|g| g.group.name.clone()).collect()
    }

    /// Names of the analysed outputs, in the order of a batch's values.
    pub fn output_names(&self) -> &[String] {
        self.model.outputs()
    }

    /// Model runs per base row (G + 2, or 2G + 2 with second-order indices).
    pub fn runs_per_row(&self) -> u32 {
        self.layout().runs_per_row() as u32
    }

    /// Total model runs of the study.
    pub fn total_runs(&self) -> u64 {
        u64::from(self.definition.phase_sets)
            * u64::from(self.definition.samples)
            * u64::from(self.runs_per_row())
    }

    /// Model runs of one phase set (`N` rows of runs).
    fn runs_per_set(&self) -> u64 {
        u64::from(self.definition.samples) * u64::from(self.runs_per_row())
    }

    /// Most phase sets the study may run: `phase_sets`, or a target study's cap
    /// (docs/statistics.md §4.3).
    pub fn most_phase_sets(&self) -> u32 {
        match &self.definition.target {
            Some(t) => t.cap(self.runs_per_set()).max(self.definition.phase_sets),
            None => self.definition.phase_sets,
        }
    }

    /// Most model runs the study may take: [`SensitivityStudy::total_runs`], or a target
    /// study's at its cap.
    pub fn most_runs(&self) -> u64 {
        u64::from(self.most_phase_sets()) * self.runs_per_set()
    }

    /// Work units of one run, at most: for the simulator `steps × modes × harmonics` of a
    /// crossing at the lowest speed (the longest) with the study's time step (see
    /// [`crate::physics::cost::work`]); for an analytic model its number of inputs.
    pub fn work_per_run(&self) -> u64 {
        self.work_per_run
    }

    /// Every batch of the study, in order (phase set, then rows): a target study's up to its
    /// first checkpoint.
    pub fn plan(&self, rows_per_batch: u32) -> Vec<BatchSpec> {
        self.plan_range(rows_per_batch, 0..self.definition.phase_sets)
    }

    /// The batches of the phase sets `sets`, in order (phase set, then rows).
    pub fn plan_range(&self, rows_per_batch: u32, sets: Range<u32>) -> Vec<BatchSpec> {
        let shape = Shape {
            phase_sets: sets.end.min(self.most_phase_sets()),
            ..self.shape()
        };
        let mut batches = super::batches::plan(shape, rows_per_batch);
        batches.retain(|b| b.phase_set >= sets.start);
        batches
    }

    /// Runs one batch. `observer` is called after each base row with the runs done so far in
    /// this batch; `ControlFlow::Break` stops early and returns `Ok(None)`.
    pub fn evaluate(
        &self,
        batch: &BatchSpec,
        observer: &mut dyn FnMut(u64) -> ControlFlow<()>,
    ) -> Result<Option<BatchOutput>, EvaluationError> {
        self.check_spec(batch)?;
        let ps = self.design.phase_set(batch.phase_set);
        let d = self.design.inputs();
        let runs = self.layout().runs_per_row();
        let n_out = self.model.outputs().len();
        let rows = (batch.row_end - batch.row_start) as usize;
        let mut values = Vec::with_capacity(rows * runs * n_out);
        let (mut a, mut b) = (vec![0.0; d], vec![0.0; d]);
        // The row's runs, one after the other, handed to the model at once (runs that share a
        // speed cross together, docs/physics.md §4.1).
        let (mut xs, mut out) = (vec![0.0; runs * d], vec![0.0; runs * n_out]);
        let mut done = 0u64;
        for row in batch.row_start..batch.row_end {
            ps.base_row(row, &mut a, &mut b);
            ps.to_inputs(&mut a);
            ps.to_inputs(&mut b);
            for (t, x) in xs.chunks_exact_mut(d).enumerate() {
                ps.mix(t, &a, &b, x);
            }
            let failed = self.model.evaluate_many(&xs, ps.phases(), &mut out).err();
            for (t, out) in out.chunks_exact(n_out).enumerate() {
                let place = || RunPlace {
                    phase_set: batch.phase_set,
                    row,
                    run: self.run_label(t),
                };
                if let Some(failed) = failed.as_ref().filter(|f| f.run == t) {
                    return Err(EvaluationError::Model {
                        place: place(),
                        source: failed.error.clone(),
                    });
                }
                for (o, v) in out.iter().enumerate() {
                    if !v.is_finite() {
                        return Err(EvaluationError::NonFiniteOutput {
                            place: place(),
                            output: self.model.outputs()[o].clone(),
                            value: *v,
                        });
                    }
                }
                values.extend_from_slice(out);
                done += 1;
            }
            if observer(done).is_break() {
                return Ok(None);
            }
        }
        Ok(Some(BatchOutput {
            batch: *batch,
            values,
        }))
    }

    /// The speed (m/s, the first input) of every run of `batch`, in SALib's order: the
    /// convergence check's pilot points (docs/physics.md §8).
    pub(crate) fn run_speeds(&self, batch: &BatchSpec) -> Vec<f64> {
        let ps = self.design.phase_set(batch.phase_set);
        let d = self.design.inputs();
        let (mut a, mut b, mut x) = (vec![0.0; d], vec![0.0; d], vec![0.0; d]);
        let mut speeds = Vec::new();
        for row in batch.row_start..batch.row_end {
            ps.base_row(row, &mut a, &mut b);
            ps.to_inputs(&mut a);
            ps.to_inputs(&mut b);
            for t in 0..self.layout().runs_per_row() {
                ps.mix(t, &a, &b, &mut x);
                speeds.push(x[0]);
            }
        }
        speeds
    }

    /// The outputs of one run at `speed` (m/s) on road `road` of the convergence check's
    /// stream `stream`: every input but the speed, and every fixed phase, drawn independently
    /// from `(seed, CheckRoad, stream, road)` by its law (docs/physics.md §8).
    pub(crate) fn evaluate_on_road(
        &self,
        speed: f64,
        stream: u32,
        road: u64,
    ) -> Result<Vec<f64>, crate::sensitivity::models::ModelError> {
        use crate::sensitivity::counter_rng::{CounterRng, Purpose};
        let mut rng = CounterRng::new(self.definition.seed, Purpose::CheckRoad, stream, road);
        let mut x: Vec<f64> = self
            .model
            .inputs()
            .iter()
            .map(|i| i.law.from_unit(rng.next_open01()))
            .collect();
        x[0] = speed;
        let phases: Vec<f64> = (0..self.model.fixed_phase_count())
            .map(|_| 2.0 * std::f64::consts::PI * rng.next_open01())
            .collect();
        let mut out = vec![0.0; self.model.outputs().len()];
        self.model.evaluate(&x, &phases, &mut out)?;
        Ok(out)
    }

    /// Combines batch outputs given in any order into the results document; phase sets whose
    /// batches are not all present are left out and the results marked partial. A target
    /// study's results are those at the checkpoint it stopped at (the fixed study of that many
    /// phase sets, bit for bit), or while it runs those toward its next checkpoint, with its
    /// progress (docs/statistics.md §4.3).
    pub fn aggregate(&self, outputs: &[BatchOutput]) -> Result<StudyResults, AggregationError> {
        let Some(progress) = self.target_progress(outputs)? else {
            return self.aggregate_at(outputs, self.definition.phase_sets);
        };
        let r = progress.phase_sets;
        let kept: Vec<BatchOutput> = outputs
            .iter()
            .filter(|b| b.batch.phase_set < r)
            .cloned()
            .collect();
        let mut results = self.aggregate_at(&kept, r)?;
        results.target = Some(progress);
        Ok(results)
    }

    /// A target study's progress from its batch outputs (any order): the decision at each
    /// checkpoint whose phase sets are all complete, in order (docs/statistics.md §4.3);
    /// `None` for a fixed study.
    pub fn target_progress(
        &self,
        outputs: &[BatchOutput],
    ) -> Result<Option<TargetProgress>, AggregationError> {
        let Some(target) = &self.definition.target else {
            return Ok(None);
        };
        let shape = self.shape();
        let done = done_rows(outputs, shape)?;
        // The complete sets from set 0 on, without a gap.
        let complete = (0..shape.phase_sets)
            .take_while(|r| done.get(r).is_some_and(|set| set.rows == shape.rows))
            .count();
        let layout = self.layout();
        let n_out = shape.outputs;
        let point_only = BootstrapSettings {
            resamples: 0,
            ..self.settings
        };
        let per_set: Vec<Vec<DesignAnalysis>> = (0..n_out)
            .map(|o| {
                (0..complete as u32)
                    .map(|r| {
                        let y: Vec<f64> = done[&r]
                            .values
                            .iter()
                            .skip(o)
                            .step_by(n_out)
                            .copied()
                            .collect();
                        DesignAnalysis::new(&y, layout, &point_only, r)
                    })
                    .collect()
            })
            .collect();
        let groups = self.group_names();
        Ok(Some(super::target::progress(
            target,
            &super::target::Decision {
                first: self.definition.phase_sets,
                runs_per_set: self.runs_per_set(),
                conf_level: self.definition.conf_level,
                outputs: self.model.outputs(),
                groups: &groups,
                layout,
                per_set: &per_set,
            },
        )))
    }

    /// The results document of the first `phase_sets` phase sets from `outputs`.
    fn aggregate_at(
        &self,
        outputs: &[BatchOutput],
        phase_sets: u32,
    ) -> Result<StudyResults, AggregationError> {
        let done = done_rows(outputs, self.shape())?;
        let rows = self.definition.samples;
        // A phase set still running contributes the base rows done so far, as soon as there are
        // enough for a variance (docs/statistics.md §4).
        let used: BTreeMap<u32, &DoneRows> = done
            .iter()
            .filter(|(_, set)| set.rows >= MIN_SAMPLES)
            .map(|(&r, set)| (r, set))
            .collect();
        let layout = self.layout();
        let names = self.group_names();
        let z = self.settings.z();
        let n_out = self.model.outputs().len();
        let mut per_output = BTreeMap::new();
        if !used.is_empty() {
            for (o, output) in self.model.outputs().iter().enumerate() {
                let analyses: Vec<SetAnalysis> = used
                    .iter()
                    .map(|(&r, set)| {
                        let y: Vec<f64> =
                            set.values.iter().skip(o).step_by(n_out).copied().collect();
                        SetAnalysis {
                            phase_set: r,
                            rows_done: (set.rows < rows).then_some(set.rows),
                            analysis: DesignAnalysis::new(&y, layout, &self.settings, r),
                        }
                    })
                    .collect();
                per_output.insert(output.clone(), self.output_results(&analyses, &names, z));
            }
        }
        let complete: Vec<u32> = done
            .iter()
            .filter(|(_, set)| set.rows == rows)
            .map(|(&r, _)| r)
            .collect();
        let runs_completed = outputs
            .iter()
            .map(|b| (b.values.len() / n_out) as u64)
            .sum();
        Ok(StudyResults {
            name: self.definition.name.clone(),
            partial: complete.len() < phase_sets as usize,
            phase_sets,
            phase_sets_complete: complete,
            samples: self.definition.samples,
            runs_per_row: self.runs_per_row(),
            runs_completed,
            total_runs: u64::from(phase_sets) * self.runs_per_set(),
            conf_level: self.definition.conf_level,
            resamples: self.definition.resamples,
            groups: self.groups.iter().map(|g| g.description.clone()).collect(),
            notes: self.notes(),
            intervals: (!used.is_empty()).then(|| self.intervals(used.len())),
            outputs: per_output,
            variants: None,
            speed_map: None,
            target: None,
            definition: self.definition.clone(),
        })
    }

    /// The indices of one output from the analyses of its phase sets.
    fn output_results(&self, analyses: &[SetAnalysis], names: &[String], z: f64) -> OutputResults {
        let layout = self.layout();
        let sets: Vec<&DesignAnalysis> = analyses.iter().map(|s| &s.analysis).collect();
        let constant = sets.iter().all(|s| s.std == 0.0);
        // The headline intervals are over phase sets, the bootstrap ones their within-set part
        // (docs/statistics.md §4.1).
        let per_set: Vec<_> = sets.iter().map(|s| s.indices(layout)).collect();
        let spreads = over_sets::spreads(&per_set);
        let t = over_sets::t_quantile(sets.len(), self.definition.conf_level);
        let (mor_point, mor_resamples) = mean_of_ratios(&sets, layout);
        let sanity = Sanity::check(&mor_point, &mor_resamples, z, names, constant);
        let mean_of_ratios = IndexTable::averaged(
            names,
            &Estimate::new(mor_point, &mor_resamples, z),
            t.map(|t| over_sets::mean_half_widths(&per_set, t)).as_ref(),
            &spreads,
            layout,
        );
        let (pool_point, pool_resamples) = pooled(&sets, layout);
        let pooled = IndexTable::averaged(
            names,
            &Estimate::new(pool_point, &pool_resamples, z),
            t.map(|t| over_sets::pooled_half_widths(&sets, layout, t))
                .as_ref(),
            &spreads,
            layout,
        );
        let between_set = between_set_se(&sets, layout).map(|se| BetweenSet {
            groups: names
                .iter()
                .enumerate()
                .map(|(g, name)| GroupSpread {
                    name: name.clone(),
                    S1_se: se.s1[g],
                    ST_se: se.st[g],
                })
                .collect(),
            S2_se: layout
                .second_order
                .then(|| pair_matrix(layout.groups, &se.s2)),
        });
        let per_phase_set = analyses
            .iter()
            .map(|set| {
                let a = &set.analysis;
                let point = a.indices(layout);
                let resamples = a.resampled_indices(layout);
                let sanity = Sanity::check(&point, &resamples, z, names, a.std == 0.0);
                PhaseSetIndices {
                    phase_set: set.phase_set,
                    rows_done: set.rows_done,
                    mean: a.mean,
                    std: a.std,
                    indices: IndexTable::new(names, &Estimate::new(point, &resamples, z), layout),
                    sanity,
                }
            })
            .collect();
        let ranking = self.is_scan().then(|| self.ranking(&mean_of_ratios));
        OutputResults {
            mean_of_ratios,
            pooled,
            between_set,
            sanity,
            per_phase_set,
            ranking,
        }
    }

    /// Whether the study's bands come from a scan.
    fn is_scan(&self) -> bool {
        matches!(
            &self.definition.model,
            ModelDefinition::Vbi(VbiDefinition {
                bands: Bands::Scan(_),
                ..
            })
        )
    }

    /// The bands of `table` by decreasing `ST`, ties in report order.
    fn ranking(&self, table: &IndexTable) -> Vec<BandRank> {
        let mut bands: Vec<_> = table
            .groups
            .iter()
            .zip(&self.groups)
            .filter(|(_, g)| g.description.kind == GroupKind::Band)
            .map(|(i, _)| i)
            .collect();
        bands.sort_by(|a, b| b.ST.total_cmp(&a.ST));
        bands
            .into_iter()
            .enumerate()
            .map(|(r, g)| BandRank {
                rank: r + 1,
                name: g.name.clone(),
                S1: g.S1,
                S1_conf: g.S1_conf,
                ST: g.ST,
                ST_conf: g.ST_conf,
            })
            .collect()
    }

    /// The values of every complete phase set, rows in order; checks every batch output.
    pub fn complete_phase_sets(
        &self,
        outputs: &[BatchOutput],
    ) -> Result<BTreeMap<u32, Vec<f64>>, AggregationError> {
        complete_phase_sets(outputs, self.shape())
    }

    /// Checks that a batch lies within the study.
    fn check_spec(&self, b: &BatchSpec) -> Result<(), BatchRangeError> {
        check_spec(b, self.shape())
    }

    /// Phase sets, rows, runs per row and outputs, as batches are checked against them.
    fn shape(&self) -> Shape {
        Shape {
            phase_sets: self.most_phase_sets(),
            rows: self.definition.samples,
            runs_per_row: self.runs_per_row(),
            outputs: self.model.outputs().len(),
        }
    }

    /// Where runs sit in a row.
    pub fn layout(&self) -> RowLayout {
        self.design.layout()
    }

    /// `A`, `AB[speed]`, `BA[rest]`, `B` for messages.
    fn run_label(&self, t: usize) -> String {
        match self.design.run(t) {
            Run::A => "A".to_string(),
            Run::B => "B".to_string(),
            Run::Ab(g) => format!("AB[{}]", self.groups[g].group.name),
            Run::Ba(g) => format!("BA[{}]", self.groups[g].group.name),
        }
    }

    /// Which `±` is which, for averages over `sets` phase sets (docs/statistics.md §4.1).
    fn intervals(&self, sets: usize) -> Intervals {
        let conf = self.definition.conf_level;
        let percent = format!("{} %", (1000.0 * conf).round() / 10.0);
        let t = over_sets::t_quantile(sets, conf);
        let mut warnings = Vec::new();
        let headline = match t {
            Some(t) => format!(
                "`S1_conf`, `ST_conf` (and `S2_conf`) of `groups` and `pooled` are {percent} \
                 half-widths over the {sets} phase sets (roads): Student's t = {t:.4} with {} \
                 degrees of freedom times the standard error of the mean of the sets' own \
                 indices (a delete-one-set jackknife for `pooled`). They hold both how the \
                 indices change from road to road and each set's sampling noise.",
                sets - 1
            ),
            None => {
                warnings.push(
                    "One phase set: there is no interval over roads. `S1_conf` and `ST_conf` are \
                     the within-set bootstrap half-widths, which leave out how the indices \
                     change with the road; run more phase sets (at least 5) for an honest \
                     interval."
                        .to_string(),
                );
                format!(
                    "`S1_conf`, `ST_conf` (and `S2_conf`) are {percent} bootstrap half-widths \
                     over the rows of the single phase set (equal to `_conf_within`): with one \
                     road there is no interval over roads."
                )
            }
        };
        if (2..5).contains(&sets) {
            warnings.push(format!(
                "Only {sets} phase sets: the interval over roads rests on a standard deviation \
                 of {sets} values (t = {:.2}), so its own width is uncertain; 5 or more phase \
                 sets make it mean more.",
                t.unwrap_or_default()
            ));
        }
        Intervals {
            phase_sets: sets as u32,
            degrees_of_freedom: t.map(|_| sets as u32 - 1),
            t_quantile: t,
            conf: headline,
            conf_within: format!(
                "`S1_conf_within`, `ST_conf_within` (and `S2_conf_within`) are {percent} \
                 bootstrap half-widths over rows (SALib's procedure) of the average over phase \
                 sets, resample by resample: the sampling noise within the roads drawn, \
                 without the road-to-road spread."
            ),
            spread: "`S1_spread`, `ST_spread` (and `S2_spread`) are the minimum, quartiles and \
                     maximum of the phase sets' own indices: the spread over roads."
                .to_string(),
            per_phase_set: format!(
                "`_conf` of each `per_phase_set` entry are {percent} bootstrap half-widths over \
                 that set's rows."
            ),
            warnings,
        }
    }

    /// Notes that go with every results document.
    fn notes(&self) -> Vec<String> {
        let mut notes = vec![
            "`groups` (and `S2`) are the paper's mean over phase sets of each set's indices; \
             `pooled` divides the summed numerators by the summed variances; `intervals` says \
             which `_conf` is which, `between_set` is the standard error over phase sets."
                .to_string(),
        ];
        match &self.definition.model {
            ModelDefinition::Vbi(v) if !v.phases_as_group => notes.push(
                "The phases are fixed within each phase set, so band indices are conditional on \
                 the road's shape: given its phase, only 21.5 % of a harmonic's mean square is \
                 random (the Rayleigh amplitude's variance 2 - pi/2 over its mean square 2)."
                    .to_string(),
            ),
            ModelDefinition::Vbi(_) => notes.push(
                "The phases are inputs of every run (group `phases`), so the indices are \
                 unconditional; phase sets are independent replicates of the design."
                    .to_string(),
            ),
            _ => notes.push(
                "An analytic model has no phases: its phase sets are independent replicates of \
                 the design (independent scrambles or streams)."
                    .to_string(),
            ),
        }
        notes
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensitivity::models::{Input, Law, ModelError};
    use std::f64::consts::PI;

    /// `f = x1 + c x2 + 0 x3` with `x_i ~ U(-pi, pi)` and a per-phase-set effect
    /// `c = exp(sigma u)`, `u = Phi_0 / pi - 1 ~ U[-1, 1)` from the set's first fixed phase.
    /// Given the set, `S1 = ST = 1 / (1 + c^2)` for `x1` and `c^2 / (1 + c^2)` for `x2`; averaged
    /// over sets both are exactly 1/2 (the logistic function of a symmetric variable).
    #[derive(Debug)]
    struct RandomEffect {
        sigma: f64,
        inputs: Vec<Input>,
        outputs: Vec<String>,
    }

    impl Model for RandomEffect {
        fn inputs(&self) -> &[Input] {
            &self.inputs
        }
        fn fixed_phase_count(&self) -> usize {
            1
        }
        fn outputs(&self) -> &[String] {
            &self.outputs
        }
        fn evaluate(&self, x: &[f64], phases: &[f64], out: &mut [f64]) -> Result<(), ModelError> {
            let c = (self.sigma * (phases[0] / PI - 1.0)).exp();
            out[0] = x[0] + c * x[1] + 0.0 * x[2];
            Ok(())
        }
    }

    /// The Ishigami study's groups `x1, x2, x3` over the random-effect model.
    fn random_effect_study(seed: u64, samples: u32, phase_sets: u32) -> SensitivityStudy {
        let definition: StudyDefinition = serde_json::from_value(serde_json::json!({
            "name": "random effect", "model": {"kind": "ishigami"}, "samples": samples,
            "phase_sets": phase_sets, "seed": seed, "resamples": 20}))
        .unwrap();
        let mut study = SensitivityStudy::new(definition).unwrap();
        let model = RandomEffect {
            sigma: 1.5,
            inputs: study.model.inputs().to_vec(),
            outputs: study.model.outputs().to_vec(),
        };
        assert!(model
            .inputs
            .iter()
            .all(|i| i.law == Law::Uniform { min: -PI, max: PI }));
        let groups: Vec<_> = study.groups.iter().map(|g| g.group.clone()).collect();
        study.design = Design::new(
            model.inputs.iter().map(|i| i.law).collect(),
            &groups,
            false,
            study.definition.sampler,
            seed,
            model.fixed_phase_count(),
        );
        study.model = Box::new(model);
        study
    }

    fn run(study: &SensitivityStudy) -> StudyResults {
        let outputs: Vec<_> = study
            .plan(1 << 20)
            .iter()
            .map(|b| {
                study
                    .evaluate(b, &mut |_| ControlFlow::Continue(()))
                    .unwrap()
                    .unwrap()
            })
            .collect();
        study.aggregate(&outputs).unwrap()
    }

    #[test]
    fn the_interval_over_phase_sets_covers_the_averaged_truth_and_the_within_one_does_not() {
        // 100 replications (seeds 0..100) of R = 10 phase sets of N = 64 rows; the true
        // averaged S1 and ST of x1 and x2 are 1/2. Counted: how often |estimate - 1/2| is
        // within the headline half-width, and within the within-set one.
        let (mut honest, mut within) = ([0u32; 4], [0u32; 4]);
        for seed in 0..100 {
            let r = run(&random_effect_study(seed, 64, 10));
            let groups = &r.outputs["y"].mean_of_ratios.groups;
            let checks = [
                (groups[0].S1, groups[0].S1_conf, groups[0].S1_conf_within),
                (groups[0].ST, groups[0].ST_conf, groups[0].ST_conf_within),
                (groups[1].S1, groups[1].S1_conf, groups[1].S1_conf_within),
                (groups[1].ST, groups[1].ST_conf, groups[1].ST_conf_within),
            ];
            for (i, (value, conf, conf_within)) in checks.into_iter().enumerate() {
                honest[i] += u32::from((value - 0.5).abs() <= conf);
                within[i] += u32::from((value - 0.5).abs() <= conf_within.unwrap());
            }
        }
        for i in 0..4 {
            assert!(honest[i] >= 90, "honest coverage {honest:?} of 100");
            assert!(within[i] < 90, "within-set coverage {within:?} of 100");
        }
    }

    #[test]
    fn averaged_tables_carry_the_interval_over_sets_its_within_part_and_the_spread() {
        let r = run(&random_effect_study(7, 32, 6));
        let y = &r.outputs["y"];
        let t = 2.570_581_835_636_314; // scipy.stats.t.ppf(0.975, 5)
        let intervals = r.intervals.as_ref().unwrap();
        assert_eq!(intervals.phase_sets, 6);
        assert_eq!(intervals.degrees_of_freedom, Some(5));
        assert!((intervals.t_quantile.unwrap() - t).abs() < 1e-12);
        assert!(intervals.warnings.is_empty(), "{:?}", intervals.warnings);
        for (g, row) in y.mean_of_ratios.groups.iter().enumerate() {
            let sets: Vec<f64> = y
                .per_phase_set
                .iter()
                .map(|p| p.indices.groups[g].ST)
                .collect();
            let mean = sets.iter().sum::<f64>() / 6.0;
            let sd = (sets.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 5.0).sqrt();
            assert!(
                (row.ST_conf - t * sd / 6f64.sqrt()).abs() <= 1e-12,
                "{}",
                row.name
            );
            let spread = row.ST_spread.unwrap();
            let (lo, hi) = sets
                .iter()
                .fold((1e9f64, -1e9f64), |(a, b), &v| (a.min(v), b.max(v)));
            assert_eq!((spread.min, spread.max), (lo, hi));
            assert!(spread.q1 <= spread.median && spread.median <= spread.q3);
            // x3 does not enter: its every index and half-width is exactly 0.
            assert_eq!(row.ST_conf_within.unwrap() > 0.0, g < 2, "{}", row.name);
            assert!(row.S1_conf_within.is_some());
            // The pooled table has its own intervals and the same spread over sets.
            assert_eq!(y.pooled.groups[g].ST_spread, row.ST_spread);
            assert!(y.pooled.groups[g].ST_conf_within.is_some());
        }
        // One set's own table has only its bootstrap intervals.
        assert!(y.per_phase_set[0].indices.groups[0]
            .ST_conf_within
            .is_none());
    }

    #[test]
    fn one_phase_set_has_no_road_interval_and_says_so() {
        let r = run(&random_effect_study(3, 32, 1));
        let intervals = r.intervals.as_ref().unwrap();
        assert_eq!(
            (intervals.phase_sets, intervals.degrees_of_freedom),
            (1, None)
        );
        assert!(intervals.warnings[0].contains("no interval over roads"));
        for row in &r.outputs["y"].mean_of_ratios.groups {
            assert_eq!(Some(row.S1_conf), row.S1_conf_within);
            assert_eq!(Some(row.ST_conf), row.ST_conf_within);
            let s = row.ST_spread.unwrap();
            assert_eq!([s.min, s.q1, s.median, s.q3], [s.max; 4]);
        }
        let few = run(&random_effect_study(3, 32, 3));
        let warnings = &few.intervals.as_ref().unwrap().warnings;
        assert!(warnings.len() == 1 && warnings[0].contains("Only 3 phase sets"));
    }

    #[test]
    fn second_order_tables_follow_the_same_rule() {
        let definition: StudyDefinition = serde_json::from_value(serde_json::json!({
            "name": "s2", "model": {"kind": "ishigami"}, "samples": 32, "phase_sets": 4,
            "second_order": true, "resamples": 10}))
        .unwrap();
        let r = run(&SensitivityStudy::new(definition).unwrap());
        let y = &r.outputs["y"];
        let t = 3.182_446_305_283_708; // scipy.stats.t.ppf(0.975, 3)
        let s2: Vec<f64> = y
            .per_phase_set
            .iter()
            .map(|p| p.indices.S2.as_ref().unwrap()[0][2].unwrap())
            .collect();
        let mean = s2.iter().sum::<f64>() / 4.0;
        let sd = (s2.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 3.0).sqrt();
        let table = &y.mean_of_ratios;
        let conf = table.S2_conf.as_ref().unwrap()[0][2].unwrap();
        assert!((conf - t * sd / 2.0).abs() < 1e-12);
        assert!(table.S2_conf_within.as_ref().unwrap()[0][2].is_some());
        assert!(table.S2_conf_within.as_ref().unwrap()[2][0].is_none());
        let spread = table.S2_spread.as_ref().unwrap()[0][2].unwrap();
        assert_eq!(spread.max, s2.iter().copied().fold(f64::MIN, f64::max));
    }

    #[test]
    fn a_plan_estimates_the_road_variance_and_predicts_the_half_width_it_gets() {
        use crate::study::plan::{plan, PlanRequest};
        // The road effect's variance of S1(x1) = 1 / (1 + e^(3u)), u ~ U[-1, 1), by the
        // midpoint rule: E[L^2] - 1/4.
        let m = 100_000;
        let second: f64 = (0..m)
            .map(|i| {
                let u = -1.0 + 2.0 * (i as f64 + 0.5) / m as f64;
                (1.0 / (1.0 + (3.0 * u).exp())).powi(2)
            })
            .sum::<f64>()
            / m as f64;
        let between = second - 0.25;
        let pilot = run(&random_effect_study(1, 32, 40));
        let request = PlanRequest {
            runs: Some(64 * 20 * 5),
            half_width: None,
            min_samples: None,
        };
        let p = plan(&pilot, &request).unwrap();
        let x1 = &p.components["y"][0];
        // 40 sets estimate a variance to about 22 %.
        assert!(
            (0.6..1.5).contains(&(x1.S1.between / between)),
            "{x1:?} vs {between}"
        );
        // The fewest rows and as many sets as the budget buys.
        assert_eq!((p.recommended.samples, p.recommended.phase_sets), (64, 20));
        assert_eq!(p.recommended.runs, 6400);
        let at_pilot = p.at_pilot_samples.as_ref().unwrap();
        assert_eq!((at_pilot.samples, at_pilot.phase_sets), (32, 40));
        // 30 independent studies at the recommended split: the spread of their mean is what
        // the plan predicted (half-width / t).
        let predicted = p.recommended.half_widths["y"][0].S1;
        let t = crate::sensitivity::over_sets::t_quantile(20, 0.95).unwrap();
        let means: Vec<f64> = (100..130)
            .map(|seed| {
                run(&random_effect_study(seed, 64, 20)).outputs["y"]
                    .mean_of_ratios
                    .groups[0]
                    .S1
            })
            .collect();
        let mean = means.iter().sum::<f64>() / 30.0;
        let sd = (means.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 29.0).sqrt();
        assert!(
            (0.6..1.6).contains(&(sd / (predicted / t))),
            "sd {sd}, predicted {predicted}"
        );
    }

    #[test]
    fn a_plan_refuses_what_it_cannot_plan_and_names_the_field() {
        use crate::study::plan::{plan, PlanRequest};
        let one = run(&random_effect_study(1, 32, 1));
        let nothing = PlanRequest {
            runs: None,
            half_width: None,
            min_samples: None,
        };
        let text = plan(&one, &nothing).unwrap_err().to_string();
        assert!(text.contains("runs") && text.contains("results"), "{text}");
        let pilot = run(&random_effect_study(1, 32, 4));
        // 100 runs are 20 rows, fewer than 5 sets of 64.
        let bad = PlanRequest {
            runs: Some(100),
            half_width: Some(1.5),
            min_samples: None,
        };
        let text = plan(&pilot, &bad).unwrap_err().to_string();
        for field in ["runs", "half_width"] {
            assert!(text.contains(field), "{field}: {text}");
        }
        let too_few_rows = PlanRequest {
            min_samples: Some(1),
            ..nothing
        };
        let text = plan(&pilot, &too_few_rows).unwrap_err().to_string();
        assert!(text.contains("min_samples"), "{text}");
        // A target: the fewest phase sets of 64 rows that meet it.
        let target = PlanRequest {
            runs: None,
            half_width: Some(0.05),
            min_samples: None,
        };
        let p = plan(&pilot, &target).unwrap();
        assert_eq!(p.meets_target, Some(true));
        assert!(p.recommended.largest_half_width <= 0.05);
        // One set fewer would not.
        let fewer = PlanRequest {
            runs: Some(u64::from(p.recommended.phase_sets - 1) * 64 * 5),
            half_width: None,
            min_samples: None,
        };
        let q = plan(&pilot, &fewer).unwrap();
        assert_eq!(q.recommended.phase_sets, p.recommended.phase_sets - 1);
        assert!(q.recommended.largest_half_width > 0.05);
    }
}
