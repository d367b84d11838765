//! The results document of a speed study (docs/physics.md §6.1): what `vbi-worker study` prints
//! and the server returns for a `speed_sweep`.

use super::grid::BridgePoint;
use super::ridges::{CriticalRatio, LocalMaximum};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The paper's Table III: the critical frequency ratios it reads off its Fig. 5, per output.
pub const PAPER_TABLE_III: [(&str, [f64; 2]); 2] = [
    ("dif_displacement", [0.090, 0.144]),
    ("dif_strain", [0.092, 0.146]),
];

/// A fitted ratio further than this fraction from a paper value is not matched to it.
pub const PAPER_MATCH: f64 = 0.25;

/// The results of a speed study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct SweepResults {
    /// The study's name.
    pub name: String,
    /// Always `speed_sweep`.
    pub kind: String,
    /// True while some grid points are missing; `outputs` is then empty.
    pub partial: bool,
    /// Grid points (bridges × speeds).
    pub points: u32,
    /// Random roads per point (0: the scenario's road as given).
    pub realisations: u32,
    /// Runs in the batch outputs given.
    pub runs_completed: u64,
    /// Runs of the whole study.
    pub total_runs: u64,
    /// Span L of every bridge (m).
    pub span: f64,
    /// Mass per length mu of every bridge (kg/m).
    pub mass_per_length: f64,
    /// The speeds (m/s).
    pub speeds: Vec<f64>,
    /// Their speed circular frequencies `omega_s = pi v / L` (rad/s; paper eq. 17).
    pub omega_s: Vec<f64>,
    /// The bridges, lowest frequency first.
    pub bridges: Vec<BridgePoint>,
    /// What the numbers mean and do not mean, for a person.
    pub notes: Vec<String>,
    /// Per analysed output.
    pub outputs: BTreeMap<String, SweepOutput>,
    /// The study definition, echoed.
    #[cfg_attr(feature = "openapi", schema(schema_with = definition_ref))]
    pub definition: serde_json::Value,
}

/// A reference to the study definition's component, for `#[schema(schema_with)]`: the echoed
/// definition is a `StudyDefinition`, whose type lives a floor above the sweep.
#[cfg(feature = "openapi")]
fn definition_ref() -> utoipa::openapi::Ref {
    utoipa::openapi::schema::RefBuilder::new()
        .description(Some("The study definition, echoed."))
        .ref_location_from_schema_name("StudyDefinition")
        .build()
}

/// One output over the grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct SweepOutput {
    /// Every grid point, bridge by bridge, speeds ascending within each.
    pub grid: Vec<GridValue>,
    /// Local maxima along the speed, bridge by bridge.
    pub maxima: Vec<LocalMaximum>,
    /// The critical ratios, largest first; absent for the acceleration, which has no
    /// enveloping lines (paper §IV.C).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub critical_ratios: Option<Vec<CriticalRatio>>,
    /// The paper's Table III beside the fitted ratios; for DIF_u and DIF_e only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub paper_table_iii: Option<Vec<PaperRatio>>,
}

/// The output at one grid point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct GridValue {
    /// Speed v (m/s).
    pub speed: f64,
    /// `omega_s = pi v / L` (rad/s).
    pub omega_s: f64,
    /// First bridge frequency (Hz).
    pub f_b: f64,
    /// First bridge circular frequency (rad/s).
    pub omega_b: f64,
    /// The output: the one run's value, or the mean over the realisations.
    pub value: f64,
    /// With realisations: their mean (equal to `value`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean: Option<f64>,
    /// With realisations: their sample standard deviation (n - 1; 0 for one realisation).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub std: Option<f64>,
    /// With realisations: their 95th percentile (linear between order statistics).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p95: Option<f64>,
}

/// One of the paper's Table III ratios beside the nearest fitted one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct PaperRatio {
    /// The paper's `FR_c` (-).
    pub paper: f64,
    /// The fitted slope nearest to it, when one lies within 25 % of it (-).
    pub fitted: Option<f64>,
    /// `fitted / paper`.
    pub ratio: Option<f64>,
}

impl PaperRatio {
    /// Each paper value of `output` beside the nearest of `fitted` (None: not in Table III).
    pub fn table(output: &str, fitted: &[CriticalRatio]) -> Option<Vec<PaperRatio>> {
        let (_, paper) = PAPER_TABLE_III.iter().find(|(name, _)| *name == output)?;
        Some(
            paper
                .iter()
                .map(|&p| {
                    let nearest = fitted
                        .iter()
                        .map(|c| c.slope)
                        .filter(|s| (s / p - 1.0).abs() <= PAPER_MATCH)
                        .min_by(|a, b| (a - p).abs().total_cmp(&(b - p).abs()));
                    PaperRatio {
                        paper: p,
                        fitted: nearest,
                        ratio: nearest.map(|s| s / p),
                    }
                })
                .collect(),
        )
    }
}

/// Mean, sample standard deviation and 95th percentile (linear interpolation between order
/// statistics, numpy's default) of `x`, which is not empty.
pub fn summary(x: &[f64]) -> (f64, f64, f64) {
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n as f64;
    let std = if n > 1 {
        (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
    } else {
        0.0
    };
    let mut sorted = x.to_vec();
    sorted.sort_by(f64::total_cmp);
    let h = 0.95 * (n - 1) as f64;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(n - 1);
    let p95 = sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo]);
    (mean, std, p95)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_matches_numpy() {
        // numpy: mean 3, std(ddof=1) 1.5811388300841898, percentile(95) 4.8.
        let (m, s, p) = summary(&[1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(m, 3.0);
        assert!((s - 1.581_138_830_084_189_8).abs() < 1e-15);
        assert!((p - 4.8).abs() < 1e-12);
        assert_eq!(summary(&[2.5]), (2.5, 0.0, 2.5));
    }

    #[test]
    fn paper_ratios_pair_with_the_nearest_fitted_slope() {
        let c = |slope| CriticalRatio {
            slope,
            maxima: 5,
            scatter: 0.0,
            ratio_range: [slope; 2],
            omega_b_range: [10.0, 20.0],
            f_b_range: None,
            speed_range: None,
            speed_per_hz: None,
        };
        let t = PaperRatio::table("dif_displacement", &[c(0.153), c(0.094), c(0.068)]).unwrap();
        assert_eq!((t[0].paper, t[0].fitted), (0.090, Some(0.094)));
        assert_eq!((t[1].paper, t[1].fitted), (0.144, Some(0.153)));
        let none = PaperRatio::table("dif_strain", &[c(0.3)]).unwrap();
        assert_eq!(none[0].fitted, None);
        assert!(PaperRatio::table("normalized_acceleration", &[]).is_none());
    }
}
