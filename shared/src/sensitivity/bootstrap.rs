//! Bootstrap confidence intervals over the base rows of a design (SALib's procedure with a
//! deterministic resampler).
//!
//! Resample `b` of phase set `r` draws `N` row indices with replacement from the counter-based
//! stream `(seed, Bootstrap, r, b)`; the moments (and so `V`) are recomputed on the resampled
//! rows of the already standardised outputs. The half-width of an interval is
//! `z(conf) x sample standard deviation (ddof 1)` of the resampled index, with
//! `z = Phi^-1(0.5 + conf / 2)`. SALib draws its rows from NumPy's generator, so its intervals
//! agree with these in distribution, not digit for digit.

use super::counter_rng::{CounterRng, Purpose};
use super::estimators::{standardise, Indices, Moments, RowLayout};
use super::normal;

/// The bootstrap settings of an analysis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BootstrapSettings {
    /// Number of resamples (at least 2).
    pub resamples: usize,
    /// Confidence level of the intervals, in (0, 1).
    pub conf_level: f64,
    /// Seed of the resampling streams.
    pub seed: u64,
}

impl BootstrapSettings {
    /// `z = Phi^-1(0.5 + conf / 2)`, the interval's half-width in standard deviations.
    pub fn z(&self) -> f64 {
        normal::quantile(0.5 + self.conf_level / 2.0)
    }
}

/// One design (one phase set, one output) analysed: its standardisation, point moments and the
/// moments of every bootstrap resample.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignAnalysis {
    /// Mean of all the design's outputs (output units).
    pub mean: f64,
    /// Population standard deviation of all the design's outputs (output units).
    pub std: f64,
    /// Moments of the standardised outputs over all rows.
    pub point: Moments,
    /// Moments of each bootstrap resample, in resample order.
    pub resamples: Vec<Moments>,
}

impl DesignAnalysis {
    /// Analyses raw outputs `y` (SALib order, `N` whole rows) of the design of `phase_set`.
    pub fn new(y: &[f64], layout: RowLayout, settings: &BootstrapSettings, phase_set: u32) -> Self {
        let n = y.len() / layout.runs_per_row();
        let (mean, std, z) = standardise(y);
        let all: Vec<usize> = (0..n).collect();
        let point = Moments::of_rows(&z, layout, &all);
        let mut rows = vec![0usize; n];
        let resamples = (0..settings.resamples)
            .map(|b| {
                let mut rng =
                    CounterRng::new(settings.seed, Purpose::Bootstrap, phase_set, b as u64);
                for r in rows.iter_mut() {
                    *r = rng.next_below(n as u64) as usize;
                }
                Moments::of_rows(&z, layout, &rows)
            })
            .collect();
        Self {
            mean,
            std,
            point,
            resamples,
        }
    }

    /// Point indices.
    pub fn indices(&self, layout: RowLayout) -> Indices {
        self.point.indices(layout)
    }

    /// Indices of each resample.
    pub(crate) fn resampled_indices(&self, layout: RowLayout) -> Vec<Indices> {
        self.resamples.iter().map(|m| m.indices(layout)).collect()
    }
}

/// Indices with their confidence half-widths.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// Point indices.
    pub value: Indices,
    /// Half-widths of the confidence intervals, same shape as `value`.
    pub conf: Indices,
}

impl Estimate {
    /// Point indices with half-widths `z x sd(resamples)`.
    pub fn new(value: Indices, resamples: &[Indices], z: f64) -> Self {
        let half = |pick: &dyn Fn(&Indices) -> &Vec<f64>, i: usize| {
            z * sample_std(resamples.iter().map(|s| pick(s)[i]))
        };
        let conf = Indices {
            s1: (0..value.s1.len()).map(|i| half(&|s| &s.s1, i)).collect(),
            st: (0..value.st.len()).map(|i| half(&|s| &s.st, i)).collect(),
            s2: (0..value.s2.len()).map(|i| half(&|s| &s.s2, i)).collect(),
        };
        Self { value, conf }
    }
}

/// Sample standard deviation (ddof 1) of `values`; 0 for fewer than two values.
pub(crate) fn sample_std(values: impl Iterator<Item = f64> + Clone) -> f64 {
    let n = values.clone().count();
    if n < 2 {
        return 0.0;
    }
    let mean = values.clone().sum::<f64>() / n as f64;
    (values.map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_std_uses_n_minus_one() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert!((sample_std(v.iter().copied()) - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert_eq!(sample_std([3.0].iter().copied()), 0.0);
    }

    #[test]
    fn resamples_are_reproducible_and_seed_dependent() {
        let layout = RowLayout {
            groups: 1,
            second_order: false,
        };
        let y: Vec<f64> = (0..60).map(|i| ((i * 37) % 11) as f64).collect();
        let s = BootstrapSettings {
            resamples: 20,
            conf_level: 0.95,
            seed: 3,
        };
        let a = DesignAnalysis::new(&y, layout, &s, 0);
        assert_eq!(a, DesignAnalysis::new(&y, layout, &s, 0));
        let b = DesignAnalysis::new(&y, layout, &BootstrapSettings { seed: 4, ..s }, 0);
        assert_eq!(a.point, b.point);
        assert_ne!(a.resamples, b.resamples);
    }
}
