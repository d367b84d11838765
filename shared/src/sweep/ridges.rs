//! Ridges of a speed study (docs/physics.md §6.1): the local maxima of an output along the speed
//! for each bridge, and the critical frequency ratios `FR_c = omega_s / omega_b` (paper eq. 18),
//! the slopes of lines through the origin of the (omega_b, omega_s) plane that follow the ridges
//! of those maxima.

use serde::{Deserialize, Serialize};

/// Consecutive maxima (sorted by ratio) further apart than this fraction of the larger ratio
/// start a new ridge. The single-force ridges of docs/physics.md §6.1 are 25–40 % apart.
pub const RIDGE_GAP: f64 = 0.12;
/// Fewest maxima a ridge needs to be reported as a critical ratio.
pub const MIN_RIDGE_MAXIMA: usize = 3;

/// A local maximum of an output along the speed, for one bridge.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct LocalMaximum {
    /// First bridge frequency (Hz).
    pub f_b: f64,
    /// First bridge circular frequency (rad/s).
    pub omega_b: f64,
    /// The grid speed of the largest sample (m/s).
    pub speed: f64,
    /// Speed circular frequency of the peak, refined between grid speeds by the parabola through
    /// the sample and its two neighbours (rad/s).
    pub omega_s: f64,
    /// The output at the largest sample.
    pub value: f64,
    /// `omega_s / omega_b` of the refined peak (-).
    pub ratio: f64,
}

/// A critical frequency ratio: the line `omega_s = FR_c omega_b` fitted to one ridge of maxima.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct CriticalRatio {
    /// `FR_c`, the least-squares slope of a line through the origin through the ridge's maxima
    /// in the (omega_b, omega_s) plane: `sum(omega_b omega_s) / sum(omega_b²)` (-).
    pub slope: f64,
    /// Maxima on the ridge.
    pub maxima: usize,
    /// Root mean square of `ratio - slope` over the ridge's maxima (-): how far the maxima
    /// scatter about the line.
    pub scatter: f64,
    /// Smallest and largest `omega_s / omega_b` on the ridge (-).
    pub ratio_range: [f64; 2],
    /// Smallest and largest omega_b on the ridge (rad/s).
    pub omega_b_range: [f64; 2],
    /// The first bridge frequencies of those ends, `omega_b_range / 2 pi` (Hz).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f_b_range: Option<[f64; 2]>,
    /// The critical speeds on those bridges, `v_c = FR_c omega_b L / pi` (m/s): where the line
    /// `omega_s = FR_c omega_b` crosses them, with `omega_s = pi v / L` (paper eq. 17).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_range: Option<[f64; 2]>,
    /// The critical speed per Hz of first bridge frequency, `2 FR_c L` (m/s per Hz): a bridge of
    /// this span whose first frequency is f_b has its critical speed at `speed_per_hz f_b`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_per_hz: Option<f64>,
}

impl CriticalRatio {
    /// The ratio with the critical speeds it means on bridges of span `span` (m).
    pub fn on_span(self, span: f64) -> CriticalRatio {
        let [lo, hi] = self.omega_b_range;
        let speed = |omega_b: f64| self.slope * omega_b * span / std::f64::consts::PI;
        CriticalRatio {
            f_b_range: Some([lo, hi].map(|w| w / std::f64::consts::TAU)),
            speed_range: Some([speed(lo), speed(hi)]),
            speed_per_hz: Some(2.0 * self.slope * span),
            ..self
        }
    }
}

/// The local maxima along the speed of one bridge's values `y` at speed circular frequencies
/// `omega_s` (evenly spaced, ascending): interior samples above their left neighbour and at
/// least their right one, each refined by a parabola (its vertex, kept within half a step).
pub fn maxima_along_speed(
    speeds: &[f64],
    omega_s: &[f64],
    y: &[f64],
    f_b: f64,
    omega_b: f64,
) -> Vec<LocalMaximum> {
    let mut out = Vec::new();
    for i in 1..y.len().saturating_sub(1) {
        if !(y[i] > y[i - 1] && y[i] >= y[i + 1]) {
            continue;
        }
        let h = omega_s[i + 1] - omega_s[i];
        let curvature = y[i - 1] - 2.0 * y[i] + y[i + 1];
        let shift = if curvature < 0.0 {
            (0.5 * h * (y[i - 1] - y[i + 1]) / curvature).clamp(-0.5 * h, 0.5 * h)
        } else {
            0.0
        };
        let w = omega_s[i] + shift;
        out.push(LocalMaximum {
            f_b,
            omega_b,
            speed: speeds[i],
            omega_s: w,
            value: y[i],
            ratio: w / omega_b,
        });
    }
    out
}

/// The critical ratios of a set of maxima, largest slope first: the maxima sorted by ratio are
/// cut into ridges wherever two neighbours differ by more than [`RIDGE_GAP`] of the larger, or
/// where a bridge would appear twice on one ridge (a ridge crosses each bridge once), and each
/// ridge of at least [`MIN_RIDGE_MAXIMA`] maxima is fitted by a line through the origin.
pub fn critical_ratios(maxima: &[LocalMaximum]) -> Vec<CriticalRatio> {
    let mut sorted: Vec<&LocalMaximum> = maxima.iter().collect();
    sorted.sort_by(|a, b| {
        b.ratio
            .total_cmp(&a.ratio)
            .then(a.omega_b.total_cmp(&b.omega_b))
    });
    let mut ridges: Vec<Vec<&LocalMaximum>> = Vec::new();
    for m in sorted {
        match ridges.last_mut() {
            Some(ridge)
                if ridge[ridge.len() - 1].ratio - m.ratio
                    <= RIDGE_GAP * ridge[ridge.len() - 1].ratio
                    && ridge.iter().all(|r| r.omega_b != m.omega_b) =>
            {
                ridge.push(m)
            }
            _ => ridges.push(vec![m]),
        }
    }
    ridges
        .into_iter()
        .filter(|r| r.len() >= MIN_RIDGE_MAXIMA)
        .map(|r| fit(&r))
        .collect()
}

/// The line through the origin fitted to one ridge.
fn fit(ridge: &[&LocalMaximum]) -> CriticalRatio {
    let (sxy, sxx) = ridge.iter().fold((0.0, 0.0), |(sxy, sxx), m| {
        (sxy + m.omega_b * m.omega_s, sxx + m.omega_b * m.omega_b)
    });
    let slope = sxy / sxx;
    let ss: f64 = ridge.iter().map(|m| (m.ratio - slope).powi(2)).sum();
    let fold = |f: fn(&LocalMaximum) -> f64| {
        ridge
            .iter()
            .fold([f64::INFINITY, f64::NEG_INFINITY], |[lo, hi], m| {
                [lo.min(f(m)), hi.max(f(m))]
            })
    };
    CriticalRatio {
        slope,
        maxima: ridge.len(),
        scatter: (ss / ridge.len() as f64).sqrt(),
        ratio_range: fold(|m| m.ratio),
        omega_b_range: fold(|m| m.omega_b),
        f_b_range: None,
        speed_range: None,
        speed_per_hz: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::grid::linspace;

    /// A synthetic surface with Gaussian ridges along `omega_s = a_k omega_b` over a rising
    /// trend: the fit must recover the `a_k`.
    fn surface(slopes: &[f64], omega_b: f64, omega_s: f64) -> f64 {
        let ratio = omega_s / omega_b;
        1.0 + 0.2 * ratio
            + slopes
                .iter()
                .map(|a| 0.1 * (-((ratio - a) / (0.08 * a)).powi(2)).exp())
                .sum::<f64>()
    }

    #[test]
    fn recovers_the_slopes_of_a_synthetic_ridge() {
        let slopes = [0.144, 0.090];
        let speeds = linspace(10.0, 36.0, 105);
        let omega_s: Vec<f64> = speeds
            .iter()
            .map(|v| std::f64::consts::PI * v / 40.0)
            .collect();
        let mut maxima = Vec::new();
        for omega_b in linspace(10.0, 40.0, 31) {
            let y: Vec<f64> = omega_s
                .iter()
                .map(|&w| surface(&slopes, omega_b, w))
                .collect();
            maxima.extend(maxima_along_speed(
                &speeds,
                &omega_s,
                &y,
                omega_b / std::f64::consts::TAU,
                omega_b,
            ));
        }
        let ratios = critical_ratios(&maxima);
        assert_eq!(ratios.len(), 2, "{ratios:?}");
        for (r, a) in ratios.iter().zip(slopes) {
            // The parabola's vertex of a sampled Gaussian peak is within 1e-3 of its centre on
            // this grid; the rising trend moves it by 0.2 w² / (2 * 0.1) (the trend's slope over
            // the peak's curvature), about 1.3e-4 relative.
            assert!((r.slope / a - 1.0).abs() < 3e-3, "{} vs {a}", r.slope);
            assert!(r.scatter < 2e-3 * a, "{r:?}");
            assert!(r.maxima >= 10, "{r:?}");
        }
    }

    #[test]
    fn a_ratio_on_a_span_gives_the_speeds_of_its_grid() {
        // On L = 40 m a bridge of omega_b = 20 rad/s and a ratio 0.125 cross at
        // omega_s = 2.5 rad/s, the speed v = omega_s L / pi = 100 / pi m/s.
        let c = CriticalRatio {
            slope: 0.125,
            maxima: 3,
            scatter: 0.0,
            ratio_range: [0.125; 2],
            omega_b_range: [10.0, 20.0],
            f_b_range: None,
            speed_range: None,
            speed_per_hz: None,
        }
        .on_span(40.0);
        let pi = std::f64::consts::PI;
        let [lo, hi] = c.speed_range.unwrap();
        assert!((lo - 50.0 / pi).abs() < 1e-12 && (hi - 100.0 / pi).abs() < 1e-12);
        let [f_lo, f_hi] = c.f_b_range.unwrap();
        assert!((f_lo - 5.0 / pi).abs() < 1e-12 && (f_hi - 10.0 / pi).abs() < 1e-12);
        // v_c = 2 FR_c L f_b: at f_hi, the speed of the ridge's upper end.
        assert!((c.speed_per_hz.unwrap() * f_hi - hi).abs() < 1e-12);
    }

    #[test]
    fn plateaus_and_monotone_curves_have_no_maxima() {
        let s = [1.0, 2.0, 3.0, 4.0];
        assert!(maxima_along_speed(&s, &s, &[1.0, 2.0, 3.0, 4.0], 1.0, 1.0).is_empty());
        assert!(maxima_along_speed(&s, &s, &[1.0, 1.0, 1.0, 1.0], 1.0, 1.0).is_empty());
        let m = maxima_along_speed(&s, &s, &[1.0, 3.0, 2.0, 1.0], 1.0, 1.0);
        assert_eq!(m.len(), 1);
        // The parabola through (1, 1), (2, 3), (3, 2) is 3 + (x - 2) / 2 - 1.5 (x - 2)², whose
        // vertex is at x = 2 + 1/6.
        assert!((m[0].omega_s - (2.0 + 1.0 / 6.0)).abs() < 1e-12);
        // A flat top of two equal samples: the vertex halfway between them.
        let m = maxima_along_speed(&s, &s, &[1.0, 3.0, 3.0, 1.0], 1.0, 1.0);
        assert_eq!(m.len(), 1);
        assert!((m[0].omega_s - 2.5).abs() < 1e-12);
    }

    #[test]
    fn isolated_maxima_make_no_ridge() {
        let m = |ratio: f64, omega_b: f64| LocalMaximum {
            f_b: 1.0,
            omega_b,
            speed: 1.0,
            omega_s: omega_b * ratio,
            value: 1.0,
            ratio,
        };
        assert!(critical_ratios(&[m(0.1, 10.0), m(0.2, 10.0), m(0.3, 10.0)]).is_empty());
        let r = critical_ratios(&[m(0.1, 10.0), m(0.101, 11.0), m(0.099, 12.0), m(0.3, 10.0)]);
        assert_eq!((r.len(), r[0].maxima), (1, 3));
        // Two maxima of one bridge are on two ridges, however close.
        let r = critical_ratios(&[m(0.1, 10.0), m(0.101, 11.0), m(0.099, 10.0), m(0.098, 11.0)]);
        assert!(r.is_empty(), "{r:?}");
    }
}
