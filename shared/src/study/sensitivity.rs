//! Sensitivity studies: grouped Sobol' indices of the simulator or an analytic model by the
//! Saltelli design, averaged over phase sets (docs/statistics.md §2, §4).

use super::batches::{check_spec, complete_phase_sets, done_rows, DoneRows, Shape};
use super::prepare::{self, GroupInfo};
use super::*;
use crate::batch::{BatchOutput, BatchSpec};
use crate::sensitivity::averaging::{between_set_se, mean_of_ratios, pooled, Sanity};
use crate::sensitivity::bootstrap::{BootstrapSettings, DesignAnalysis, Estimate};
use crate::sensitivity::design::{Design, Run};
use crate::sensitivity::estimators::RowLayout;
use crate::sensitivity::models::Model;
use crate::sensitivity::report::{pair_matrix, IndexTable};
use crate::validation::ValidationErrors;
use std::collections::BTreeMap;
use std::ops::ControlFlow;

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

    /// Work units of one run, at most: for the simulator `steps × modes × harmonics` of a
    /// crossing at the lowest speed (the longest) with the study's time step (see
    /// [`crate::physics::cost::work`]); for an analytic model its number of inputs.
    pub fn work_per_run(&self) -> u64 {
        self.work_per_run
    }

    /// Every batch of the study, in order (phase set, then rows).
    pub fn plan(&self, rows_per_batch: u32) -> Vec<BatchSpec> {
        super::batches::plan(self.shape(), rows_per_batch)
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

    /// Combines batch outputs given in any order into the results document; phase sets whose
    /// batches are not all present are left out and the results marked partial.
    pub fn aggregate(&self, outputs: &[BatchOutput]) -> Result<StudyResults, AggregationError> {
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
            partial: complete.len() < self.definition.phase_sets as usize,
            phase_sets: self.definition.phase_sets,
            phase_sets_complete: complete,
            samples: self.definition.samples,
            runs_per_row: self.runs_per_row(),
            runs_completed,
            total_runs: self.total_runs(),
            conf_level: self.definition.conf_level,
            resamples: self.definition.resamples,
            groups: self.groups.iter().map(|g| g.description.clone()).collect(),
            notes: self.notes(),
            outputs: per_output,
            variants: None,
            speed_map: None,
            definition: self.definition.clone(),
        })
    }

    /// The indices of one output from the analyses of its phase sets.
    fn output_results(&self, analyses: &[SetAnalysis], names: &[String], z: f64) -> OutputResults {
        let layout = self.layout();
        let sets: Vec<&DesignAnalysis> = analyses.iter().map(|s| &s.analysis).collect();
        let constant = sets.iter().all(|s| s.std == 0.0);
        let (mor_point, mor_resamples) = mean_of_ratios(&sets, layout);
        let sanity = Sanity::check(&mor_point, &mor_resamples, z, names, constant);
        let mean_of_ratios =
            IndexTable::new(names, &Estimate::new(mor_point, &mor_resamples, z), layout);
        let (pool_point, pool_resamples) = pooled(&sets, layout);
        let pooled = IndexTable::new(
            names,
            &Estimate::new(pool_point, &pool_resamples, z),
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
            phase_sets: self.definition.phase_sets,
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

    /// Notes that go with every results document.
    fn notes(&self) -> Vec<String> {
        let mut notes = vec![
            "`groups` (and `S2`) are the paper's mean over phase sets of each set's indices; \
             `pooled` divides the summed numerators by the summed variances; `_conf` are \
             bootstrap half-widths over rows (SALib's procedure), `between_set` the standard \
             error over phase sets."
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
