//! The uncertainty of an average over phase sets (docs/statistics.md §4.1): the honest interval,
//! which holds both the road-to-road spread and each set's sampling noise, and the spread of
//! the sets' own indices.
//!
//! - **Mean of ratios.** Its phase sets are independent replicates of one random quantity (each
//!   set's indices), so its interval is Student's: `t(0.5 + conf/2; R - 1) sd_r(S^(r)) / sqrt R`
//!   (ddof 1).
//! - **Pooled.** A ratio of sums over sets, not a mean: its standard error is the delete-one-set
//!   jackknife's, `sqrt((R - 1)/R sum_r (P_(-r) - mean P_(-))^2)`, with the same `t` quantile
//!   (for a mean, the jackknife gives exactly `sd / sqrt R`).
//! - **Spread.** Minimum, quartiles (linear interpolation, NumPy's default) and maximum of the
//!   sets' own indices: on some roads a band carries much more of the variance than on others.
//!
//! With one phase set there is no interval over roads: the caller keeps the within-set one.

use super::bootstrap::{sample_std, DesignAnalysis};
use super::estimators::{Indices, RowLayout};
use super::student_t;
use serde::{Deserialize, Serialize};

/// Five-number summary of an index over the phase sets.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Spread {
    /// Smallest value over the phase sets.
    pub min: f64,
    /// First quartile.
    pub q1: f64,
    /// Median.
    pub median: f64,
    /// Third quartile.
    pub q3: f64,
    /// Largest value over the phase sets.
    pub max: f64,
}

impl Spread {
    /// The summary of `values` (at least one), quartiles by linear interpolation between order
    /// statistics (`numpy.quantile`'s default).
    pub fn of(values: &[f64]) -> Self {
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let at = |q: f64| {
            let h = q * (v.len() - 1) as f64;
            let (i, frac) = (h.floor() as usize, h - h.floor());
            match v.get(i + 1) {
                Some(next) if frac > 0.0 => v[i] + frac * (next - v[i]),
                _ => v[i],
            }
        };
        Self {
            min: v[0],
            q1: at(0.25),
            median: at(0.5),
            q3: at(0.75),
            max: v[v.len() - 1],
        }
    }
}

/// One spread per index, in the shape of `Indices`.
#[derive(Debug, Clone, PartialEq)]
pub struct Spreads {
    /// Per group, of the first-order index.
    pub s1: Vec<Spread>,
    /// Per group, of the total-effect index.
    pub st: Vec<Spread>,
    /// Per pair `g < h`, of the second-order index.
    pub s2: Vec<Spread>,
}

/// The spread of every index over the sets' own indices `per_set` (at least one).
pub fn spreads(per_set: &[Indices]) -> Spreads {
    let of = |pick: &dyn Fn(&Indices) -> &Vec<f64>, i: usize| {
        Spread::of(&per_set.iter().map(|s| pick(s)[i]).collect::<Vec<_>>())
    };
    let first = &per_set[0];
    Spreads {
        s1: (0..first.s1.len()).map(|i| of(&|s| &s.s1, i)).collect(),
        st: (0..first.st.len()).map(|i| of(&|s| &s.st, i)).collect(),
        s2: (0..first.s2.len()).map(|i| of(&|s| &s.s2, i)).collect(),
    }
}

/// The `t` quantile of an interval at `conf_level` over `sets` phase sets; `None` for one set.
pub fn t_quantile(sets: usize, conf_level: f64) -> Option<f64> {
    (sets >= 2).then(|| student_t::quantile(0.5 + conf_level / 2.0, sets as u32 - 1))
}

/// Half-widths of the mean over sets of `per_set` (Student's, with quantile `t`).
pub fn mean_half_widths(per_set: &[Indices], t: f64) -> Indices {
    let root = (per_set.len() as f64).sqrt();
    map_indices(per_set, |values| {
        t * sample_std(values.iter().copied()) / root
    })
}

/// Half-widths of the pooled estimate over `sets` (delete-one-set jackknife, quantile `t`).
pub fn pooled_half_widths(sets: &[&DesignAnalysis], layout: RowLayout, t: f64) -> Indices {
    let r = sets.len();
    let leave_one_out: Vec<Indices> = (0..r)
        .map(|out| {
            let rest: Vec<&DesignAnalysis> = sets
                .iter()
                .enumerate()
                .filter(|&(i, _)| i != out)
                .map(|(_, s)| *s)
                .collect();
            super::averaging::pooled_point(&rest, layout)
        })
        .collect();
    let scale = ((r - 1) as f64 / r as f64).sqrt();
    map_indices(&leave_one_out, |values| {
        let mean = values.iter().sum::<f64>() / r as f64;
        t * scale
            * values
                .iter()
                .map(|v| (v - mean).powi(2))
                .sum::<f64>()
                .sqrt()
    })
}

/// `f` of each index's values over `items`, in the shape of [`Indices`].
fn map_indices(items: &[Indices], f: impl Fn(&[f64]) -> f64) -> Indices {
    let of = |pick: &dyn Fn(&Indices) -> &Vec<f64>, i: usize| {
        f(&items.iter().map(|s| pick(s)[i]).collect::<Vec<_>>())
    };
    let first = &items[0];
    Indices {
        s1: (0..first.s1.len()).map(|i| of(&|s| &s.s1, i)).collect(),
        st: (0..first.st.len()).map(|i| of(&|s| &s.st, i)).collect(),
        s2: (0..first.s2.len()).map(|i| of(&|s| &s.s2, i)).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensitivity::bootstrap::BootstrapSettings;

    fn indices(s1: f64) -> Indices {
        Indices {
            s1: vec![s1],
            st: vec![2.0 * s1],
            s2: vec![],
        }
    }

    #[test]
    fn spread_quartiles_interpolate_as_numpy() {
        // numpy.quantile([3, 1, 4, 1, 5, 9, 2], [0, .25, .5, .75, 1]) = [1, 1.5, 3, 4.5, 9].
        let s = Spread::of(&[3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0]);
        assert_eq!(
            [s.min, s.q1, s.median, s.q3, s.max],
            [1.0, 1.5, 3.0, 4.5, 9.0]
        );
        // numpy.quantile([0, 1, 2, 10], [.25, .5, .75]) = [0.75, 1.5, 4].
        let s = Spread::of(&[10.0, 0.0, 2.0, 1.0]);
        assert_eq!([s.q1, s.median, s.q3], [0.75, 1.5, 4.0]);
        let one = Spread::of(&[0.3]);
        assert_eq!([one.min, one.q1, one.median, one.q3, one.max], [0.3; 5]);
    }

    #[test]
    fn mean_interval_is_students_on_the_sets() {
        // Values 1, 2, 3, 6: sd = sqrt(14/3); t(0.975, 3) = 3.182446305283708 (SciPy).
        let sets: Vec<Indices> = [1.0, 2.0, 3.0, 6.0].into_iter().map(indices).collect();
        let t = t_quantile(4, 0.95).unwrap();
        assert!((t - 3.182_446_305_283_708).abs() < 1e-12);
        let h = mean_half_widths(&sets, t);
        let want = t * (14.0f64 / 3.0).sqrt() / 2.0;
        assert!((h.s1[0] - want).abs() < 1e-14);
        assert!((h.st[0] - 2.0 * want).abs() < 1e-14);
        assert!(t_quantile(1, 0.95).is_none());
    }

    #[test]
    fn pooled_jackknife_of_equal_weight_sets_is_the_mean_interval() {
        // Sets with the same standard deviation and variance pool to the mean of their indices,
        // and the jackknife of a mean is sd / sqrt R exactly.
        let layout = RowLayout {
            groups: 1,
            second_order: false,
        };
        let s = BootstrapSettings {
            resamples: 2,
            conf_level: 0.95,
            seed: 1,
        };
        let designs: Vec<DesignAnalysis> = [5u64, 7, 11]
            .iter()
            .map(|&k| {
                let y: Vec<f64> = (0..60u64).map(|i| ((i * k) % 13) as f64).collect();
                let mut d = DesignAnalysis::new(&y, layout, &s, 0);
                // Same weight and variance in every set: only the numerators differ.
                d.std = 1.0;
                d.point.first[0] /= d.point.variance;
                d.point.total[0] /= d.point.variance;
                d.point.variance = 1.0;
                d
            })
            .collect();
        let refs: Vec<&DesignAnalysis> = designs.iter().collect();
        let per_set: Vec<Indices> = refs.iter().map(|d| d.indices(layout)).collect();
        let t = t_quantile(3, 0.95).unwrap();
        let jack = pooled_half_widths(&refs, layout, t);
        let mean = mean_half_widths(&per_set, t);
        assert!((jack.s1[0] - mean.s1[0]).abs() < 1e-12 * mean.s1[0]);
        assert!((jack.st[0] - mean.st[0]).abs() < 1e-12 * mean.st[0]);
    }
}
