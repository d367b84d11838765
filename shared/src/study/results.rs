//! The results document of a study: what `vbi-worker study` prints and the server returns.

use super::definition::StudyDefinition;
use crate::sensitivity::averaging::Sanity;
use crate::sensitivity::report::{GroupIndices, IndexTable, PairMatrix};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The results document of a study (what `vbi-worker study` prints and the server returns).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct StudyResults {
    /// The study's name.
    pub name: String,
    /// True while some phase sets are still missing: the indices average the complete ones.
    pub partial: bool,
    /// Phase sets R of the study.
    pub phase_sets: u32,
    /// The phase sets whose every row is in, which the indices average.
    pub phase_sets_complete: Vec<u32>,
    /// Base rows N per phase set.
    pub samples: u32,
    /// Model runs per base row.
    pub runs_per_row: u32,
    /// Runs in the batch outputs given (complete phase sets or not).
    pub runs_completed: u64,
    /// Runs of the whole study.
    pub total_runs: u64,
    /// Confidence level of every `_conf` half-width.
    pub conf_level: f64,
    /// Bootstrap resamples behind every `_conf`.
    pub resamples: u32,
    /// The groups, in the order of every index table.
    pub groups: Vec<GroupDescription>,
    /// What the numbers mean and do not mean, for a person.
    pub notes: Vec<String>,
    /// Indices per analysed output; empty while no phase set is complete.
    pub outputs: BTreeMap<String, OutputResults>,
    /// The study definition, echoed.
    pub definition: StudyDefinition,
}

/// What one group holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct GroupDescription {
    /// Group name.
    pub name: String,
    /// `speed`, `band`, `rest`, `phases`, `input` (an analytic model's own input) or `group`.
    pub kind: String,
    /// Number of inputs in the group.
    pub inputs: usize,
    /// A band's lower edge (Hz).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_hz: Option<f64>,
    /// A band's upper edge (Hz).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_hz: Option<f64>,
}

/// The indices of one output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct OutputResults {
    /// The paper's estimate, the mean over phase sets of each set's indices, with bootstrap
    /// half-widths of that mean (`groups`, and `S2`, `S2_conf` with second-order runs).
    #[serde(flatten)]
    pub mean_of_ratios: IndexTable,
    /// Sum over phase sets of each numerator over the sum of the variances.
    pub pooled: IndexTable,
    /// Between-set standard error `sd_r(S^(r)) / sqrt(R)`; absent with one phase set.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub between_set: Option<BetweenSet>,
    /// Sanity checks of the mean of ratios.
    pub sanity: Sanity,
    /// Each complete phase set's own indices.
    pub per_phase_set: Vec<PhaseSetIndices>,
}

/// The spread of the indices over phase sets.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[allow(non_snake_case)]
pub struct BetweenSet {
    /// Standard errors per group.
    pub groups: Vec<GroupSpread>,
    /// Standard errors of the second-order indices.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "openapi", schema(value_type = Option<Vec<Vec<Option<f64>>>>))]
    pub S2_se: Option<PairMatrix>,
}

/// Between-set standard errors of one group's indices.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[allow(non_snake_case)]
pub struct GroupSpread {
    /// Group name.
    pub name: String,
    /// Standard error of the mean of `S1` over phase sets.
    pub S1_se: f64,
    /// Standard error of the mean of `ST` over phase sets.
    pub ST_se: f64,
}

/// One phase set's indices.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct PhaseSetIndices {
    /// Phase set index.
    pub phase_set: u32,
    /// Mean of all the set's outputs (output units).
    pub mean: f64,
    /// Population standard deviation of all the set's outputs (output units).
    pub std: f64,
    /// Indices with bootstrap half-widths.
    #[serde(flatten)]
    pub indices: IndexTable,
    /// Sanity checks of this set.
    pub sanity: Sanity,
}

impl GroupIndices {
    /// Looks a group up by name in a table.
    pub fn find<'a>(groups: &'a [GroupIndices], name: &str) -> Option<&'a GroupIndices> {
        groups.iter().find(|g| g.name == name)
    }
}
