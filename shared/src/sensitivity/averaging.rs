//! Averaging the indices of several phase sets (docs/statistics.md §4), and the sanity checks
//! reported with every result.
//!
//! - **Mean of ratios** (the paper's): the average over sets of each set's index. Its bootstrap
//!   distribution is the average over sets of each set's resample `b`.
//! - **Pooled**: the sum over sets of each numerator over the sum of the variances, in the
//!   outputs' own units (each set's standardised moments weighted by its variance `std_r^2`;
//!   each set is centred on its own mean, as the phases shift it).
//! - **Between-set standard error**: `sd_r(S^(r)) / sqrt(R)` (ddof 1), which contains both the
//!   Monte Carlo error of each set and the spread the phases cause.

use super::bootstrap::{sample_std, DesignAnalysis};
use super::estimators::{Indices, Moments, RowLayout};

/// Mean of ratios over the designs: point indices and one set of indices per resample.
pub fn mean_of_ratios(sets: &[&DesignAnalysis], layout: RowLayout) -> (Indices, Vec<Indices>) {
    let resamples = sets.first().map_or(0, |s| s.resamples.len());
    let point = average(sets.iter().map(|s| s.indices(layout)), layout);
    let per_resample = (0..resamples)
        .map(|b| average(sets.iter().map(|s| s.resamples[b].indices(layout)), layout))
        .collect();
    (point, per_resample)
}

/// Pooled estimate over the designs: point indices and one set of indices per resample.
pub fn pooled(sets: &[&DesignAnalysis], layout: RowLayout) -> (Indices, Vec<Indices>) {
    let resamples = sets.first().map_or(0, |s| s.resamples.len());
    let point = pool(sets, layout, &|s| &s.point);
    let per_resample = (0..resamples)
        .map(|b| pool(sets, layout, &|s| &s.resamples[b]))
        .collect();
    (point, per_resample)
}

/// Pooled point indices over the designs, without resamples.
pub fn pooled_point(sets: &[&DesignAnalysis], layout: RowLayout) -> Indices {
    pool(sets, layout, &|s| &s.point)
}

/// The moments `pick` of every set, weighted by the set's variance `std_r^2`, as indices.
fn pool(
    sets: &[&DesignAnalysis],
    layout: RowLayout,
    pick: &dyn Fn(&DesignAnalysis) -> &Moments,
) -> Indices {
    let total: f64 = sets.iter().map(|s| s.std * s.std).sum();
    let mut m = Moments::zero(layout);
    if total > 0.0 {
        for s in sets {
            m.add_scaled(pick(s), s.std * s.std / total);
        }
    }
    m.indices(layout)
}

/// Between-set standard error of each index, `None` with fewer than two sets.
pub fn between_set_se(sets: &[&DesignAnalysis], layout: RowLayout) -> Option<Indices> {
    if sets.len() < 2 {
        return None;
    }
    let all: Vec<Indices> = sets.iter().map(|s| s.indices(layout)).collect();
    let root = (sets.len() as f64).sqrt();
    let se = |pick: &dyn Fn(&Indices) -> &Vec<f64>, i: usize| {
        sample_std(all.iter().map(|s| pick(s)[i])) / root
    };
    Some(Indices {
        s1: (0..layout.groups).map(|i| se(&|s| &s.s1, i)).collect(),
        st: (0..layout.groups).map(|i| se(&|s| &s.st, i)).collect(),
        s2: (0..layout.pairs()).map(|i| se(&|s| &s.s2, i)).collect(),
    })
}

/// Element-wise average of index sets.
fn average(items: impl Iterator<Item = Indices>, layout: RowLayout) -> Indices {
    let mut sum = Indices {
        s1: vec![0.0; layout.groups],
        st: vec![0.0; layout.groups],
        s2: vec![0.0; layout.pairs()],
    };
    let mut count = 0usize;
    for s in items {
        count += 1;
        for (x, v) in sum.s1.iter_mut().zip(&s.s1) {
            *x += v;
        }
        for (x, v) in sum.st.iter_mut().zip(&s.st) {
            *x += v;
        }
        for (x, v) in sum.s2.iter_mut().zip(&s.s2) {
            *x += v;
        }
    }
    let scale = if count > 0 { 1.0 / count as f64 } else { 0.0 };
    for x in sum
        .s1
        .iter_mut()
        .chain(sum.st.iter_mut())
        .chain(sum.s2.iter_mut())
    {
        *x *= scale;
    }
    sum
}

/// The sanity checks of a result, each "up to the confidence interval" of the quantity checked,
/// with that interval bootstrapped directly (a sum's interval is not the sum of intervals).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Sanity {
    /// The output was constant: every index is 0 and the checks below do not apply.
    pub constant_output: bool,
    /// `S1 <= ST` for every group, up to the interval of `S1 - ST`.
    pub s1_le_st: bool,
    /// Sum of the first-order indices.
    pub sum_s1: f64,
    /// Half-width of the interval of `sum S1`.
    pub sum_s1_conf: f64,
    /// `sum S1 <= 1`, up to its interval.
    pub sum_s1_le_1: bool,
    /// Sum of the total-effect indices.
    pub sum_st: f64,
    /// Half-width of the interval of `sum ST`.
    pub sum_st_conf: f64,
    /// `sum ST >= 1`, up to its interval.
    pub sum_st_ge_1: bool,
    /// A sentence per failed check, naming the group; empty when all hold.
    pub warnings: Vec<String>,
}

impl Sanity {
    /// Checks `point` (with its bootstrap `resamples`) for groups named `names`.
    pub fn check(
        point: &Indices,
        resamples: &[Indices],
        z: f64,
        names: &[String],
        constant_output: bool,
    ) -> Self {
        let sum = |s: &Indices, pick: fn(&Indices) -> &Vec<f64>| pick(s).iter().sum::<f64>();
        let sum_s1 = sum(point, |s| &s.s1);
        let sum_st = sum(point, |s| &s.st);
        let sum_s1_conf = z * sample_std(resamples.iter().map(|s| sum(s, |s| &s.s1)));
        let sum_st_conf = z * sample_std(resamples.iter().map(|s| sum(s, |s| &s.st)));
        let mut warnings = Vec::new();
        if constant_output {
            warnings.push("the output is constant: every index is 0".to_string());
            return Self {
                constant_output,
                s1_le_st: true,
                sum_s1,
                sum_s1_conf,
                sum_s1_le_1: true,
                sum_st,
                sum_st_conf,
                sum_st_ge_1: true,
                warnings,
            };
        }
        let mut s1_le_st = true;
        for (g, name) in names.iter().enumerate() {
            let diff = point.s1[g] - point.st[g];
            let conf = z * sample_std(resamples.iter().map(|s| s.s1[g] - s.st[g]));
            if diff > conf {
                s1_le_st = false;
                warnings.push(format!(
                    "group `{name}`: S1 = {:.4} exceeds ST = {:.4} by more than the interval \
                     ({conf:.4}); increase the samples",
                    point.s1[g], point.st[g]
                ));
            }
        }
        let sum_s1_le_1 = sum_s1 - 1.0 <= sum_s1_conf;
        if !sum_s1_le_1 {
            warnings.push(format!(
                "sum of S1 = {sum_s1:.4} exceeds 1 by more than its interval ({sum_s1_conf:.4})"
            ));
        }
        let sum_st_ge_1 = 1.0 - sum_st <= sum_st_conf;
        if !sum_st_ge_1 {
            warnings.push(format!(
                "sum of ST = {sum_st:.4} is below 1 by more than its interval ({sum_st_conf:.4})"
            ));
        }
        Self {
            constant_output,
            s1_le_st,
            sum_s1,
            sum_s1_conf,
            sum_s1_le_1,
            sum_st,
            sum_st_conf,
            sum_st_ge_1,
            warnings,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensitivity::bootstrap::BootstrapSettings;

    fn layout() -> RowLayout {
        RowLayout {
            groups: 1,
            second_order: false,
        }
    }

    /// A design with outputs `scale * (base pattern) + shift`.
    fn design(scale: f64, shift: f64, pattern: u64) -> DesignAnalysis {
        let y: Vec<f64> = (0..90u64)
            .map(|i| scale * (((i * pattern) % 13) as f64) + shift)
            .collect();
        let s = BootstrapSettings {
            resamples: 10,
            conf_level: 0.95,
            seed: 1,
        };
        DesignAnalysis::new(&y, layout(), &s, 0)
    }

    #[test]
    fn pooled_weights_sets_by_their_variance_and_mean_of_ratios_does_not() {
        let a = design(1.0, 0.0, 7);
        let b = design(10.0, 5.0, 5);
        let (sa, sb) = (a.indices(layout()), b.indices(layout()));
        let (mor, _) = mean_of_ratios(&[&a, &b], layout());
        assert!((mor.s1[0] - (sa.s1[0] + sb.s1[0]) / 2.0).abs() < 1e-15);
        let (pool, _) = pooled(&[&a, &b], layout());
        // Raw-unit numerators over raw-unit variances.
        let num = a.std.powi(2) * a.point.first[0] + b.std.powi(2) * b.point.first[0];
        let den = a.std.powi(2) * a.point.variance + b.std.powi(2) * b.point.variance;
        assert!((pool.s1[0] - num / den).abs() < 1e-14);
        // A set 10x larger in scale dominates the pooled estimate.
        assert!((pool.s1[0] - sb.s1[0]).abs() < (pool.s1[0] - sa.s1[0]).abs());
    }

    #[test]
    fn between_set_error_is_the_spread_over_root_r() {
        let a = design(1.0, 0.0, 7);
        let b = design(1.0, 0.0, 5);
        let se = between_set_se(&[&a, &b], layout()).unwrap();
        let (x, y) = (a.indices(layout()).st[0], b.indices(layout()).st[0]);
        // sd of two values (ddof 1) = |x - y| / sqrt 2; over sqrt 2 again.
        assert!((se.st[0] - (x - y).abs() / 2.0).abs() < 1e-15);
        assert!(between_set_se(&[&a], layout()).is_none());
    }

    #[test]
    fn sanity_flags_name_the_failing_group() {
        let point = Indices {
            s1: vec![0.6, 0.3],
            st: vec![0.5, 0.4],
            s2: vec![],
        };
        let names = vec!["speed".to_string(), "band".to_string()];
        let s = Sanity::check(&point, &[point.clone(), point.clone()], 1.96, &names, false);
        assert!(!s.s1_le_st && s.sum_s1_le_1 && !s.sum_st_ge_1);
        assert!(s.warnings[0].contains("`speed`"));
    }
}
