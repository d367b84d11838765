//! Tyre envelopment: a moving average of the road over a window of length `a` (docs/physics.md §3).
//!
//! On a harmonic `cos(kappa x + phi)` the centred moving average is exact in the spectral domain:
//! it multiplies the amplitude by `sinc(kappa a / 2) = sin(kappa a / 2) / (kappa a / 2)`. On
//! sampled (measured) roads it is a running mean over the samples in the window.

/// Amplitude factor of the moving average of length `a` (m) on wavenumber `kappa` (rad/m).
pub fn harmonic_factor(kappa: f64, a: f64) -> f64 {
    let x = 0.5 * kappa * a;
    if x.abs() < 1e-8 {
        1.0
    } else {
        x.sin() / x
    }
}

/// Centred moving average over `window` samples spacing `h` apart, of length `a` (m), computed
/// with prefix sums of the trapezoidal integral; the ends are padded with the end values.
pub fn moving_average(samples: &[f64], h: f64, a: f64) -> Vec<f64> {
    let n = samples.len();
    let half = 0.5 * a / h;
    if half < 1e-9 || n < 2 {
        return samples.to_vec();
    }
    // Integral I(s) of the piecewise-linear signal from sample 0 to fractional index s.
    let mut prefix = vec![0.0; n];
    for i in 1..n {
        prefix[i] = prefix[i - 1] + 0.5 * (samples[i - 1] + samples[i]);
    }
    let value = |s: f64| -> f64 {
        // Integral from 0 to s, with level continuation outside [0, n - 1].
        if s <= 0.0 {
            return s * samples[0];
        }
        let last = (n - 1) as f64;
        if s >= last {
            return prefix[n - 1] + (s - last) * samples[n - 1];
        }
        let i = s.floor() as usize;
        let t = s - i as f64;
        let (y0, y1) = (samples[i], samples[i + 1]);
        prefix[i] + t * y0 + 0.5 * t * t * (y1 - y0)
    };
    (0..n)
        .map(|i| {
            let s = i as f64;
            (value(s + half) - value(s - half)) / (2.0 * half)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moving_average_of_a_sampled_cosine_matches_the_sinc_factor() {
        let (kappa, a, h) = (3.0, 0.24, 0.001);
        let xs: Vec<f64> = (0..4000).map(|i| i as f64 * h).collect();
        let r: Vec<f64> = xs.iter().map(|x| (kappa * x + 0.3).cos()).collect();
        let m = moving_average(&r, h, a);
        let f = harmonic_factor(kappa, a);
        for i in (500..3500).step_by(97) {
            let exact = f * (kappa * xs[i] + 0.3).cos();
            assert!((m[i] - exact).abs() < 1e-6, "{} vs {exact}", m[i]);
        }
        assert!((f - (0.36f64.sin() / 0.36)).abs() < 1e-15);
        assert_eq!(harmonic_factor(0.0, 0.24), 1.0);
    }
}
