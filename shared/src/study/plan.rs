//! The best split of a run budget between base rows N and phase sets R (docs/statistics.md
//! §4.2), from a pilot study's per-phase-set estimates.
//!
//! Each set's estimate of an index is `S_r = S + b_r + e_r`: a road effect `b_r` of variance
//! `sigma_b^2` and a sampling error `e_r` of variance `c / N` (Monte Carlo). The mean over R sets
//! has variance `(sigma_b^2 + c / N) / R`; for a budget of `M = R N` base rows that is
//! `(sigma_b^2 N + c) / M`, which grows with N whatever the two components. So a budget is best
//! spent on as many phase sets as allowed, each with the fewest rows the estimators stand
//! (`min_samples`). From the pilot: `c = N_p mean_r (conf_r / z)^2` from the sets' bootstrap
//! half-widths, and `sigma_b^2 = max(s^2 - c / N_p, 0)` with `s^2` the sample variance of the
//! sets' estimates (ddof 1). The predicted half-width of a split is
//! `t(0.5 + conf/2; R - 1) sqrt((sigma_b^2 + c / N) / R)`.

use super::results::StudyResults;
use crate::sensitivity::normal;
use crate::sensitivity::over_sets::t_quantile;
use crate::validation::ValidationErrors;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Fewest base rows per phase set a plan recommends, unless asked otherwise.
pub const DEFAULT_MIN_SAMPLES: u32 = 64;
/// Most phase sets a study may have (the definition's bound).
const MAX_PHASE_SETS: u32 = 1000;
/// Fewest phase sets a plan recommends: fewer make the interval over roads mean little.
const MIN_PHASE_SETS: u32 = 5;

/// What a plan is asked for: a budget of runs, a target half-width, or both (the target within
/// the budget).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct PlanRequest {
    /// Model runs to spend, at most.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub runs: Option<u64>,
    /// Largest honest half-width wanted for every S1 and ST of every output (index units).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub half_width: Option<f64>,
    /// Fewest base rows per phase set (default 64).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_samples: Option<u32>,
}

/// A recommended or compared split of runs, with its predicted half-widths.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Split {
    /// Base rows N per phase set.
    pub samples: u32,
    /// Phase sets R.
    pub phase_sets: u32,
    /// Model runs `R N runs_per_row`.
    pub runs: u64,
    /// Predicted honest half-width of every index, per output.
    pub half_widths: BTreeMap<String, Vec<PredictedGroup>>,
    /// The largest of them (index units).
    pub largest_half_width: f64,
}

/// Predicted honest half-widths of one group's indices.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[allow(non_snake_case)]
pub struct PredictedGroup {
    /// Group name.
    pub name: String,
    /// Half-width of the mean of `S1`.
    pub S1: f64,
    /// Half-width of the mean of `ST`.
    pub ST: f64,
}

/// The variance components of one index, estimated from the pilot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Components {
    /// Variance of the road effect `sigma_b^2` (index units squared).
    pub between: f64,
    /// Sampling variance of one set times its rows, `c` (a set of N rows has `c / N`).
    pub within_per_row: f64,
}

/// One group's variance components.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[allow(non_snake_case)]
pub struct GroupComponents {
    /// Group name.
    pub name: String,
    /// Of `S1`.
    pub S1: Components,
    /// Of `ST`.
    pub ST: Components,
}

/// The plan: the recommended split, the pilot's own split scaled to the same budget for
/// comparison, and the variance components behind both.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Plan {
    /// Model runs per base row of the study.
    pub runs_per_row: u32,
    /// Confidence level of the half-widths.
    pub conf_level: f64,
    /// The pilot's base rows and phase sets.
    pub pilot_samples: u32,
    /// Phase sets of the pilot.
    pub pilot_phase_sets: u32,
    /// The recommendation.
    pub recommended: Split,
    /// The same runs with the pilot's base rows per set (N fixed, R scaled), for comparison;
    /// absent when the request gives no budget.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub at_pilot_samples: Option<Split>,
    /// Whether the recommendation meets the target half-width (absent without a target).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub meets_target: Option<bool>,
    /// Variance components per output and group.
    pub components: BTreeMap<String, Vec<GroupComponents>>,
    /// How the plan was made, in words.
    pub notes: Vec<String>,
}

/// The plan for `request` from a pilot's results (at least two phase sets, none partial).
pub fn plan(pilot: &StudyResults, request: &PlanRequest) -> Result<Plan, ValidationErrors> {
    let mut errors = ValidationErrors::new();
    if request.runs.is_none() && request.half_width.is_none() {
        errors.push(
            "runs",
            "give a budget of runs, a target half_width, or both",
        );
    }
    if let Some(h) = request.half_width {
        if !(h > 0.0 && h < 1.0) {
            errors.push("half_width", format!("must lie in (0, 1), got {h}"));
        }
    }
    let min_samples = request.min_samples.unwrap_or(DEFAULT_MIN_SAMPLES);
    if !(2..=1 << 24).contains(&min_samples) {
        errors.push(
            "min_samples",
            format!("must lie in [2, 2^24], got {min_samples}"),
        );
    }
    let sets = pilot
        .outputs
        .values()
        .next()
        .map_or(0, |o| o.per_phase_set.len());
    if pilot.variants.is_some() {
        errors.push(
            "results",
            "a study of variants: plan one variant's results (under `variants`)",
        );
    } else if sets < 2 || pilot.partial {
        errors.push(
            "results",
            format!(
                "the pilot must be a finished study with at least 2 phase sets (it has {sets} \
                 of {}, partial: {})",
                pilot.phase_sets, pilot.partial
            ),
        );
    }
    // The pilot's confidence level sets the quantiles of every predicted interval: a
    // probability strictly between 0 and 1, as a study's `conf_level` is.
    errors.check(
        pilot.conf_level > 0.0 && pilot.conf_level < 1.0,
        "results.conf_level",
        format!(
            "must lie in the open interval (0, 1), got {}",
            pilot.conf_level
        ),
    );
    let runs_per_row = u64::from(pilot.runs_per_row);
    let budget_rows = request.runs.map(|b| b / runs_per_row.max(1));
    if let Some(rows) = budget_rows {
        if rows < u64::from(min_samples) * u64::from(MIN_PHASE_SETS) {
            errors.push(
                "runs",
                format!(
                    "{} runs buy {rows} base rows, fewer than {MIN_PHASE_SETS} phase sets of \
                     {min_samples} rows ({} runs)",
                    request.runs.unwrap_or(0),
                    u64::from(min_samples) * u64::from(MIN_PHASE_SETS) * runs_per_row
                ),
            );
        }
    }
    errors.into_result(())?;
    let components = estimate_components(pilot);
    let conf = pilot.conf_level;
    let power_of_two = matches!(
        pilot.definition.sampler,
        crate::sensitivity::design::SamplerKind::Sobol
    );
    // N: the fewest rows allowed, more only when R would exceed its bound; a power of two for
    // the Sobol' sampler (its nets are balanced there).
    let round = |n: u64| -> u32 {
        let n = n.max(u64::from(min_samples)).min(1 << 24);
        (if power_of_two {
            n.next_power_of_two()
        } else {
            n
        }) as u32
    };
    let split = |samples: u32, phase_sets: u32| {
        predict(&components, samples, phase_sets, conf, pilot.runs_per_row)
    };
    let mut notes = vec![format!(
        "Per index, the mean over R sets of N rows has variance (between + within_per_row / N) \
         / R; for a fixed budget R N that grows with N, so the plan takes the fewest rows per \
         set ({min_samples}, a power of two for the Sobol' sampler) and as many phase sets as \
         the budget buys (at most {MAX_PHASE_SETS})."
    )];
    let by_budget = budget_rows.map(|rows| {
        let n = round(rows.div_ceil(u64::from(MAX_PHASE_SETS)));
        let r = (rows / u64::from(n)).min(u64::from(MAX_PHASE_SETS)) as u32;
        split(n, r.max(2))
    });
    let (recommended, meets_target) = match request.half_width {
        Some(target) => {
            let n = round(u64::from(min_samples));
            let limit = budget_rows.map_or(u64::from(MAX_PHASE_SETS), |rows| {
                (rows / u64::from(n)).min(u64::from(MAX_PHASE_SETS))
            }) as u32;
            let mut r = MIN_PHASE_SETS.min(limit.max(2));
            let mut best = split(n, r);
            while best.largest_half_width > target && r < limit {
                r += 1;
                best = split(n, r);
            }
            let meets = best.largest_half_width <= target;
            if !meets {
                notes.push(format!(
                    "The target ±{target} is not met within {}: the widest index stays at ±{:.4} \
                     with {r} phase sets of {n} rows.",
                    if budget_rows.is_some() {
                        "the budget"
                    } else {
                        "1000 phase sets"
                    },
                    best.largest_half_width
                ));
            }
            (best, Some(meets))
        }
        None => (
            by_budget.clone().expect("a budget when there is no target"),
            None,
        ),
    };
    let at_pilot_samples = budget_rows.map(|rows| {
        let r = (rows / u64::from(pilot.samples)).clamp(2, u64::from(MAX_PHASE_SETS)) as u32;
        split(pilot.samples, r)
    });
    Ok(Plan {
        runs_per_row: pilot.runs_per_row,
        conf_level: conf,
        pilot_samples: pilot.samples,
        pilot_phase_sets: sets as u32,
        recommended,
        at_pilot_samples,
        meets_target,
        components,
        notes,
    })
}

/// The variance components of every index of every output of the pilot.
fn estimate_components(pilot: &StudyResults) -> BTreeMap<String, Vec<GroupComponents>> {
    let z = normal::quantile(0.5 + pilot.conf_level / 2.0);
    pilot
        .outputs
        .iter()
        .map(|(name, o)| {
            let sets = &o.per_phase_set;
            let n = f64::from(pilot.samples);
            let of =
                |g: usize, pick: fn(&crate::sensitivity::report::GroupIndices) -> (f64, f64)| {
                    let values: Vec<(f64, f64)> =
                        sets.iter().map(|p| pick(&p.indices.groups[g])).collect();
                    let r = values.len() as f64;
                    let within = values.iter().map(|(_, c)| (c / z).powi(2)).sum::<f64>() / r;
                    let mean = values.iter().map(|(v, _)| v).sum::<f64>() / r;
                    let spread =
                        values.iter().map(|(v, _)| (v - mean).powi(2)).sum::<f64>() / (r - 1.0);
                    Components {
                        between: (spread - within).max(0.0),
                        within_per_row: within * n,
                    }
                };
            let groups = o
                .mean_of_ratios
                .groups
                .iter()
                .enumerate()
                .map(|(g, row)| GroupComponents {
                    name: row.name.clone(),
                    S1: of(g, |i| (i.S1, i.S1_conf)),
                    ST: of(g, |i| (i.ST, i.ST_conf)),
                })
                .collect();
            (name.clone(), groups)
        })
        .collect()
}

/// The predicted half-widths of `phase_sets` sets of `samples` rows.
fn predict(
    components: &BTreeMap<String, Vec<GroupComponents>>,
    samples: u32,
    phase_sets: u32,
    conf: f64,
    runs_per_row: u32,
) -> Split {
    let t = t_quantile(phase_sets as usize, conf).unwrap_or(f64::INFINITY);
    let half = |c: Components| {
        t * ((c.between + c.within_per_row / f64::from(samples)) / f64::from(phase_sets)).sqrt()
    };
    let half_widths: BTreeMap<String, Vec<PredictedGroup>> = components
        .iter()
        .map(|(name, groups)| {
            let predicted = groups
                .iter()
                .map(|g| PredictedGroup {
                    name: g.name.clone(),
                    S1: half(g.S1),
                    ST: half(g.ST),
                })
                .collect();
            (name.clone(), predicted)
        })
        .collect();
    let largest_half_width = half_widths
        .values()
        .flatten()
        .flat_map(|g| [g.S1, g.ST])
        .fold(0.0, f64::max);
    Split {
        samples,
        phase_sets,
        runs: u64::from(samples) * u64::from(phase_sets) * u64::from(runs_per_row),
        half_widths,
        largest_half_width,
    }
}
