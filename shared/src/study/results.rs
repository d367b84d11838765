//! The results document of a study: what `vbi-worker study` prints and the server returns.

use super::definition::StudyDefinition;
use super::speed_map::SpeedMapResults;
use super::target::TargetProgress;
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
    /// Which `±` is which: the headline intervals over phase sets, their within-set part and
    /// the spread over roads (docs/statistics.md §4.1); absent before any phase set has entered.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub intervals: Option<Intervals>,
    /// Indices per analysed output; empty while no phase set is complete, and for a study of
    /// variants, whose indices are each variant's.
    pub outputs: BTreeMap<String, OutputResults>,
    /// A study of variants: each variant's own results, in the order of its values
    /// (docs/statistics.md §1.2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variants: Option<Vec<VariantResults>>,
    /// A study with a speed map: every group's indices at each fixed speed
    /// (docs/statistics.md §1.4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_map: Option<SpeedMapResults>,
    /// A target study (docs/statistics.md §4.3): which way it stopped (or that it runs), the
    /// named indices' half-widths at its last checkpoint and the runs projected to the target.
    /// Its indices are those of the phase sets up to `target.phase_sets`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target: Option<TargetProgress>,
    /// The study definition, echoed.
    pub definition: StudyDefinition,
}

/// Which `±` of a results document is which (docs/statistics.md §4.1), in words and numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Intervals {
    /// Phase sets R the averages are over (the complete ones and any running one that entered).
    pub phase_sets: u32,
    /// Degrees of freedom `R - 1` of the interval over phase sets; absent with one set.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub degrees_of_freedom: Option<u32>,
    /// Student's quantile `t(0.5 + conf/2; R - 1)` the half-widths over phase sets use; absent
    /// with one set.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_quantile: Option<f64>,
    /// What `S1_conf`, `ST_conf` (and `S2_conf`) of the averaged tables are.
    pub conf: String,
    /// What `S1_conf_within`, `ST_conf_within` (and `S2_conf_within`) are.
    pub conf_within: String,
    /// What `S1_spread`, `ST_spread` (and `S2_spread`) are.
    pub spread: String,
    /// What the `_conf` of each `per_phase_set` entry are.
    pub per_phase_set: String,
    /// When the interval over phase sets is missing (one set) or means little (few sets).
    pub warnings: Vec<String>,
}

/// One variant of a study of variants.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct VariantResults {
    /// The scenario field that varies (`road.class`).
    pub field: String,
    /// Its value in this variant.
    pub value: serde_json::Value,
    /// The variant's results, as a study of that value alone would give them.
    #[cfg_attr(feature = "openapi", schema(no_recursion))]
    pub results: StudyResults,
}

/// What one group holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct GroupDescription {
    /// Group name.
    pub name: String,
    /// What the group's inputs are.
    pub kind: GroupKind,
    /// Number of inputs in the group.
    pub inputs: usize,
    /// A band's lower edge (Hz).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_hz: Option<f64>,
    /// A band's upper edge (Hz).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_hz: Option<f64>,
    /// A wavelength band's shortest wavelength (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_wavelength_m: Option<f64>,
    /// A wavelength band's longest wavelength (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_wavelength_m: Option<f64>,
    /// A spatial band's lower spatial frequency (cycles/m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_cycles_per_m: Option<f64>,
    /// A spatial band's upper spatial frequency (cycles/m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_cycles_per_m: Option<f64>,
    /// What a group of road harmonics (a band or `rest`) covers in both units over the study's
    /// speeds, and the modes inside it (docs/statistics.md §1.1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coverage: Option<Coverage>,
}

/// What a group's inputs are, named in the results as `speed`, `band`, `rest`, `phases`,
/// `input` or `group`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum GroupKind {
    /// The vehicle's speed.
    Speed,
    /// A band of the road's harmonics.
    Band,
    /// The road's harmonics that no band covers.
    Rest,
    /// The phases, drawn per run (`phases_as_group`).
    Phases,
    /// An analytic model's own input.
    Input,
    /// A group of a G-function's inputs.
    Group,
}

/// The temporal frequencies (Hz) and wavelengths (m) a group's harmonics cover over the speed
/// range, `lambda = v / f`; each harmonic stands for its grid cell `[x_k, x_k + step)`
/// (docs/statistics.md §1.1).
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Coverage {
    /// Harmonics in the group.
    pub harmonics: usize,
    /// Lowest temporal frequency at any speed of the range (Hz).
    pub min_hz: f64,
    /// Highest temporal frequency at any speed of the range (Hz).
    pub max_hz: f64,
    /// Shortest wavelength at any speed of the range (m).
    pub min_wavelength_m: f64,
    /// Longest wavelength at any speed of the range (m).
    pub max_wavelength_m: f64,
    /// At the slowest speed.
    pub slowest: CoverageAtSpeed,
    /// At the fastest speed.
    pub fastest: CoverageAtSpeed,
    /// Every vehicle and bridge mode the group's harmonics excite at some speed of the range,
    /// with those speeds (`lambda = v / f` over the whole range; docs/statistics.md §1.3).
    #[serde(default)]
    pub mode_speeds: Vec<ModeSpeeds>,
    /// The same in one sentence: `8-16 m: body bounce 1.41 Hz from 11.3 to 22.6 m/s, ...`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub explanation: Option<String>,
}

/// A mode a group of harmonics excites, and the speeds at which it does (docs/statistics.md
/// §1.3).
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeSpeeds {
    /// `vehicle` or `bridge`.
    pub body: String,
    /// Mode number, 1 for the lowest.
    pub mode: usize,
    /// A readable name: `body bounce`, `pitch`, `axle 2 hop`, `bridge mode 1`.
    pub name: String,
    /// Undamped natural frequency (Hz).
    pub frequency_hz: f64,
    /// A vehicle mode's dominant degree of freedom (`y_T`, ...).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dof: Option<String>,
    /// Lowest speed at which the group excites the mode (m/s).
    pub min_speed: f64,
    /// Highest speed at which the group excites the mode (m/s).
    pub max_speed: f64,
    /// The road wavelength that excites the mode at `min_speed`, `min_speed / f` (m).
    pub min_wavelength_m: f64,
    /// The road wavelength that excites the mode at `max_speed`, `max_speed / f` (m).
    pub max_wavelength_m: f64,
}

/// What a group's harmonics cover at one speed.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoverageAtSpeed {
    /// The speed (m/s).
    pub speed: f64,
    /// Lowest temporal frequency (Hz).
    pub min_hz: f64,
    /// Highest temporal frequency (Hz).
    pub max_hz: f64,
    /// Shortest wavelength (m).
    pub min_wavelength_m: f64,
    /// Longest wavelength (m).
    pub max_wavelength_m: f64,
    /// The vehicle's and the bridge's natural frequencies that lie in the group's cells at
    /// this speed (from the eigen-analysis, `vbi-worker eigen`).
    pub modes: Vec<ModeInBand>,
}

/// A natural frequency that a band excites.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeInBand {
    /// `vehicle` or `bridge`.
    pub body: String,
    /// Mode number, 1 for the lowest.
    pub mode: usize,
    /// Undamped natural frequency (Hz).
    pub frequency_hz: f64,
    /// A vehicle mode's dominant degree of freedom (`body_bounce`, ...).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dof: Option<String>,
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
    /// A band scan's bands by decreasing `ST` (mean of ratios): which bands carry the variance
    /// (docs/statistics.md §1.1); absent for bands given as a list.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ranking: Option<Vec<BandRank>>,
}

/// One band of a scan in the ranking.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[allow(non_snake_case)]
pub struct BandRank {
    /// 1 for the band with the largest `ST`.
    pub rank: usize,
    /// The band's name.
    pub name: String,
    /// First-order index (mean of ratios).
    pub S1: f64,
    /// Its bootstrap half-width.
    pub S1_conf: f64,
    /// Total index (mean of ratios).
    pub ST: f64,
    /// Its bootstrap half-width.
    pub ST_conf: f64,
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
    /// Base rows done so far, for a phase set still running (its indices are the estimator on
    /// those rows); absent once the set is complete.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rows_done: Option<u32>,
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

#[cfg(test)]
mod tests {
    use super::GroupKind;

    #[test]
    fn group_kinds_are_written_and_read_by_their_names() {
        let names = [
            (GroupKind::Speed, "speed"),
            (GroupKind::Band, "band"),
            (GroupKind::Rest, "rest"),
            (GroupKind::Phases, "phases"),
            (GroupKind::Input, "input"),
            (GroupKind::Group, "group"),
        ];
        for (kind, name) in names {
            assert_eq!(serde_json::to_value(kind).unwrap(), name);
            assert_eq!(
                serde_json::from_value::<GroupKind>(name.into()).unwrap(),
                kind
            );
        }
        assert!(serde_json::from_value::<GroupKind>("bands".into()).is_err());
    }
}
