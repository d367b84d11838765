//! Studies that stop when precise enough (docs/statistics.md §4.3): a definition's `target`
//! names a half-width, the indices that must meet it and a budget; the study runs its phase
//! sets checkpoint by checkpoint and stops at the first checkpoint where every named index's
//! honest half-width (the interval over phase sets, §4.1) meets the target, or when the budget
//! is spent.
//!
//! A decision at checkpoint `R` reads the phase sets `0 .. R` alone, in phase-set order, and
//! checkpoints are fixed by the definition (`phase_sets`, then every `checkpoint_every` sets,
//! up to the budget), so where a study stops is a function of its definition: the same on any
//! number of workers, through kills and restarts, and its results are those of the fixed study
//! of `R` phase sets, bit for bit.

use super::definition::{StudyDefinition, MAX_PHASE_SETS};
use crate::limits::MAX_TOTAL_RUNS;
use crate::sensitivity::averaging::mean_of_ratios;
use crate::sensitivity::bootstrap::DesignAnalysis;
use crate::sensitivity::estimators::{Indices, RowLayout};
use crate::sensitivity::over_sets;
use crate::validation::{join_path, ValidationErrors};
use serde::{Deserialize, Serialize};

/// Default phase sets between two checkpoints.
pub const DEFAULT_CHECKPOINT_EVERY: u32 = 5;

/// A study's precision target (`"target"` of the definition; docs/statistics.md §4.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Target {
    /// Largest honest half-width wanted (index units), in (0, 1).
    #[cfg_attr(
        feature = "openapi",
        schema(exclusive_minimum = 0.0, exclusive_maximum = 1.0)
    )]
    pub half_width: f64,
    /// The indices that must meet it; absent or empty: every `S1` and `ST` of every analysed
    /// output.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub indices: Vec<TargetIndex>,
    /// The run budget: most model runs the study may take, in [the runs of its first
    /// checkpoint (`phase_sets x samples x runs per row`), 2e7]; absent: up to
    /// `max_phase_sets`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "openapi", schema(minimum = 1, maximum = 20000000))]
    pub max_runs: Option<u64>,
    /// Most phase sets, in [`phase_sets`, 1000] (default 1000).
    #[serde(default = "default_max_phase_sets")]
    #[cfg_attr(feature = "openapi", schema(minimum = 2, maximum = 1000, default = default_max_phase_sets))]
    pub max_phase_sets: u32,
    /// Phase sets between two checkpoints, in [1, 1000] (default 5).
    #[serde(default = "default_checkpoint_every")]
    #[cfg_attr(feature = "openapi", schema(minimum = 1, maximum = 1000, default = default_checkpoint_every))]
    pub checkpoint_every: u32,
}

fn default_max_phase_sets() -> u32 {
    MAX_PHASE_SETS
}
fn default_checkpoint_every() -> u32 {
    DEFAULT_CHECKPOINT_EVERY
}

/// One index a target names, in the names the results use.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct TargetIndex {
    /// An analysed output (`DIF_u`, `y`).
    pub output: String,
    /// A group of the results (`speed`, a band's name, `rest`, `x1`).
    pub group: String,
    /// `S1` or `ST`.
    pub index: IndexKind,
}

/// Which index of a group.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub enum IndexKind {
    /// The first-order index.
    S1,
    /// The total-effect index.
    ST,
}

/// Where a target study is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum TargetState {
    /// Running toward its next checkpoint.
    Running,
    /// Stopped: every named index met the target at `phase_sets`.
    TargetMet,
    /// Stopped: the budget (`max_runs` or `max_phase_sets`) was spent before the target was
    /// met.
    BudgetSpent,
}

/// A named index's estimate and honest half-width at a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct IndexWidth {
    /// The output.
    pub output: String,
    /// The group.
    pub group: String,
    /// `S1` or `ST`.
    pub index: IndexKind,
    /// The index (mean of ratios over the checkpoint's phase sets).
    pub value: f64,
    /// Its honest half-width (index units): `S1_conf` or `ST_conf` of the results at the
    /// checkpoint.
    pub half_width: f64,
}

/// How far a target study is (in its results and its status; docs/statistics.md §4.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct TargetProgress {
    /// Running, or which way it stopped.
    pub state: TargetState,
    /// The target half-width.
    pub half_width: f64,
    /// Phase sets the study runs to: the checkpoint it is running toward, or the one it stopped
    /// at (whose results these are).
    pub phase_sets: u32,
    /// The last checkpoint decided (phase sets); absent before the first.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint: Option<u32>,
    /// Every checkpoint the definition allows, in order (phase sets).
    pub checkpoints: Vec<u32>,
    /// The named indices at the last checkpoint decided, with their half-widths; empty before
    /// the first.
    pub indices: Vec<IndexWidth>,
    /// Phase sets the widest named index would need to meet the target, by Student's interval
    /// `t(R - 1) sd / sqrt(R)` with its standard deviation at the last checkpoint; absent
    /// before the first checkpoint and once met.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub projected_phase_sets: Option<u32>,
    /// The model runs of `projected_phase_sets`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub projected_runs: Option<u64>,
}

impl Target {
    /// The most phase sets the study may run: `max_phase_sets`, what `max_runs` buys and the
    /// runs any study may take, for `runs_per_set` runs per phase set.
    pub fn cap(&self, runs_per_set: u64) -> u32 {
        let per_set = runs_per_set.max(1);
        let budget = self.max_runs.unwrap_or(u64::MAX).min(MAX_TOTAL_RUNS) / per_set;
        u64::from(self.max_phase_sets).min(budget) as u32
    }

    /// The checkpoints from `first` phase sets: every `checkpoint_every` sets up to the cap, and
    /// the cap itself.
    pub fn checkpoints(&self, first: u32, runs_per_set: u64) -> Vec<u32> {
        let cap = self.cap(runs_per_set).max(first);
        let step = self.checkpoint_every.max(1) as usize;
        let mut points: Vec<u32> = (first..cap).step_by(step).collect();
        points.push(cap);
        points
    }

    /// The named indices: those given, or every `S1` and `ST` of every output.
    fn named(&self, outputs: &[String], groups: &[String]) -> Vec<TargetIndex> {
        if !self.indices.is_empty() {
            return self.indices.clone();
        }
        outputs
            .iter()
            .flat_map(|o| {
                groups.iter().flat_map(move |g| {
                    [IndexKind::S1, IndexKind::ST].map(|index| TargetIndex {
                        output: o.clone(),
                        group: g.clone(),
                        index,
                    })
                })
            })
            .collect()
    }
}

/// Checks a definition's target against its study (outputs, groups, runs per phase set),
/// naming each bad field with its allowed range.
pub(crate) fn check(
    def: &StudyDefinition,
    outputs: &[String],
    groups: &[String],
    runs_per_set: u64,
    errors: &mut ValidationErrors,
) {
    let Some(t) = &def.target else {
        return;
    };
    errors.check(
        t.half_width > 0.0 && t.half_width < 1.0,
        "target.half_width",
        format!("must lie in the open interval (0, 1), got {}", t.half_width),
    );
    errors.check(
        def.phase_sets >= 2,
        "phase_sets",
        format!(
            "a target study's first checkpoint must be in [2, {MAX_PHASE_SETS}] phase sets \
             (an interval over roads needs two), got {}",
            def.phase_sets
        ),
    );
    errors.check(
        (def.phase_sets.max(2)..=MAX_PHASE_SETS).contains(&t.max_phase_sets),
        "target.max_phase_sets",
        format!(
            "must be an integer in [{}, {MAX_PHASE_SETS}] (from phase_sets on), got {}",
            def.phase_sets.max(2),
            t.max_phase_sets
        ),
    );
    errors.check(
        (1..=MAX_PHASE_SETS).contains(&t.checkpoint_every),
        "target.checkpoint_every",
        format!(
            "must be an integer in [1, {MAX_PHASE_SETS}] phase sets, got {}",
            t.checkpoint_every
        ),
    );
    let first = u64::from(def.phase_sets).saturating_mul(runs_per_set);
    if let Some(budget) = t.max_runs {
        errors.check(
            (first..=MAX_TOTAL_RUNS).contains(&budget),
            "target.max_runs",
            format!(
                "must be at least the runs of the first checkpoint (phase_sets x samples x \
                 runs per row = {first}) and at most {MAX_TOTAL_RUNS}, got {budget}"
            ),
        );
    }
    for (i, index) in t.indices.iter().enumerate() {
        let at = join_path("target", &format!("indices[{i}]"));
        if !outputs.contains(&index.output) {
            errors.push(
                join_path(&at, "output"),
                format!(
                    "`{}` is not an analysed output; one of: {}",
                    index.output,
                    outputs.join(", ")
                ),
            );
        }
        if !groups.contains(&index.group) {
            errors.push(
                join_path(&at, "group"),
                format!(
                    "`{}` is not a group of the study; one of: {}",
                    index.group,
                    groups.join(", ")
                ),
            );
        }
    }
}

/// What a decision reads: the study's shape and its complete phase sets' analyses.
#[derive(Clone, Copy)]
pub(crate) struct Decision<'a> {
    /// The first checkpoint (the definition's `phase_sets`).
    pub first: u32,
    /// Model runs per phase set.
    pub runs_per_set: u64,
    /// Confidence level of the intervals.
    pub conf_level: f64,
    /// Analysed outputs, in the order of `per_set`.
    pub outputs: &'a [String],
    /// Group names, in report order.
    pub groups: &'a [String],
    /// Where runs sit in a row.
    pub layout: RowLayout,
    /// Per output, the analyses of the phase sets `0 .. n` in order, as many as are complete
    /// from set 0 on.
    pub per_set: &'a [Vec<DesignAnalysis>],
}

/// The decision of a target study: the first checkpoint all of whose sets are complete and
/// whose named indices meet the target stops the study, as does the last checkpoint. The
/// numbers are those of the results at the checkpoint, computed the same way (mean of ratios
/// and its interval over sets, docs/statistics.md §4.1).
pub(crate) fn progress(t: &Target, d: &Decision<'_>) -> TargetProgress {
    let Decision {
        first,
        runs_per_set,
        conf_level,
        outputs,
        groups,
        layout,
        per_set,
    } = *d;
    let checkpoints = t.checkpoints(first, runs_per_set);
    let complete = per_set.first().map_or(0, Vec::len) as u32;
    let named = t.named(outputs, groups);
    let mut report = TargetProgress {
        state: TargetState::Running,
        half_width: t.half_width,
        phase_sets: checkpoints[0],
        checkpoint: None,
        checkpoints: checkpoints.clone(),
        indices: Vec::new(),
        projected_phase_sets: None,
        projected_runs: None,
    };
    for (k, &r) in checkpoints.iter().enumerate() {
        if r > complete {
            report.phase_sets = r;
            break;
        }
        let tq = over_sets::t_quantile(r as usize, conf_level).unwrap_or(f64::INFINITY);
        let halves: Vec<(Indices, Indices)> = per_set
            .iter()
            .map(|sets| {
                let sets: Vec<&DesignAnalysis> = sets[..r as usize].iter().collect();
                let own: Vec<Indices> = sets.iter().map(|s| s.indices(layout)).collect();
                (
                    mean_of_ratios(&sets, layout).0,
                    over_sets::mean_half_widths(&own, tq),
                )
            })
            .collect();
        report.checkpoint = Some(r);
        report.phase_sets = r;
        report.indices = named
            .iter()
            .map(|n| {
                let o = outputs.iter().position(|x| *x == n.output).unwrap_or(0);
                let g = groups.iter().position(|x| *x == n.group).unwrap_or(0);
                let (value, half) = &halves[o];
                let pick = |i: &Indices| match n.index {
                    IndexKind::S1 => i.s1[g],
                    IndexKind::ST => i.st[g],
                };
                IndexWidth {
                    output: n.output.clone(),
                    group: n.group.clone(),
                    index: n.index,
                    value: pick(value),
                    half_width: pick(half),
                }
            })
            .collect();
        let met = report.indices.iter().all(|i| i.half_width <= t.half_width);
        if met {
            report.state = TargetState::TargetMet;
            report.projected_phase_sets = None;
            report.projected_runs = None;
            break;
        }
        let projected = project(&report.indices, r, t.half_width, conf_level);
        report.projected_phase_sets = projected;
        report.projected_runs = projected.map(|p| u64::from(p) * runs_per_set);
        if k + 1 == checkpoints.len() {
            report.state = TargetState::BudgetSpent;
            break;
        }
    }
    report
}

/// Phase sets the widest index needs: the fewest `R` (up to 100 000) with
/// `t(R - 1) sd / sqrt(R) <= target`, `sd = h sqrt(r) / t(r - 1)` from its half-width `h` at
/// `r` sets (the 1/sqrt(R) law of the t-interval).
fn project(indices: &[IndexWidth], r: u32, target: f64, conf_level: f64) -> Option<u32> {
    let t_at = |n: u32| over_sets::t_quantile(n as usize, conf_level).unwrap_or(f64::INFINITY);
    let widest = indices.iter().map(|i| i.half_width).fold(0.0, f64::max);
    if !widest.is_finite() {
        return None;
    }
    let sd = widest * f64::from(r).sqrt() / t_at(r);
    let fits = |n: u32| t_at(n) * sd / f64::from(n).sqrt() <= target;
    // The half-width falls with n: double to a bound, then bisect.
    let (mut lo, mut hi) = (r, r.max(2));
    while !fits(hi) {
        lo = hi;
        hi = hi.checked_mul(2)?;
        if hi > 100_000 {
            return None;
        }
    }
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if fits(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn target(max_runs: Option<u64>, max_phase_sets: u32, every: u32) -> Target {
        Target {
            half_width: 0.05,
            indices: Vec::new(),
            max_runs,
            max_phase_sets,
            checkpoint_every: every,
        }
    }

    #[test]
    fn checkpoints_step_from_the_first_to_the_cap() {
        assert_eq!(
            target(None, 22, 5).checkpoints(5, 100),
            vec![5, 10, 15, 20, 22]
        );
        assert_eq!(target(None, 20, 5).checkpoints(5, 100), vec![5, 10, 15, 20]);
        // 1234 runs of 100 a set buy 12 sets.
        assert_eq!(
            target(Some(1234), 1000, 4).checkpoints(4, 100),
            vec![4, 8, 12]
        );
        // The runs any study may take cap it too.
        assert_eq!(target(None, 1000, 1).cap(MAX_TOTAL_RUNS / 7), 7);
    }

    #[test]
    fn the_projection_is_the_fewest_sets_whose_t_interval_meets_the_target() {
        // At r = 10 a half-width of 0.1: sd = 0.1 sqrt(10) / t(9).
        let at = |h: f64| IndexWidth {
            output: "y".into(),
            group: "x1".into(),
            index: IndexKind::ST,
            value: 0.5,
            half_width: h,
        };
        let p = project(&[at(0.1), at(0.02)], 10, 0.05, 0.95).unwrap();
        let t = |n: u32| over_sets::t_quantile(n as usize, 0.95).unwrap();
        let sd = 0.1 * 10f64.sqrt() / t(10);
        assert!(t(p) * sd / f64::from(p).sqrt() <= 0.05);
        assert!(t(p - 1) * sd / f64::from(p - 1).sqrt() > 0.05);
        // Fewer than four times the sets for half the width: t(R - 1) falls too, 2.26 -> 2.04.
        assert!((30..40).contains(&p), "{p}");
    }
}
