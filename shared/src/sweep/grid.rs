//! The grid of a speed study (docs/physics.md §6.1): evenly spaced speeds and first bridge
//! frequencies, the rigidity that gives each frequency, and the speed circular frequency.

use std::f64::consts::PI;

/// `count` evenly spaced values from `min` to `max` (`min` alone when `count` is 1); the ends
/// are exact.
pub fn linspace(min: f64, max: f64, count: u32) -> Vec<f64> {
    match count {
        0 => Vec::new(),
        1 => vec![min],
        n => (0..n)
            .map(|i| {
                if i == n - 1 {
                    max
                } else {
                    min + f64::from(i) * (max - min) / f64::from(n - 1)
                }
            })
            .collect(),
    }
}

/// The speed circular frequency `omega_s = pi v / L` (rad/s; paper eq. 17) of speed `v` (m/s)
/// on a span `L` (m): the circular frequency of the first mode's load `sin(pi v t / L)`.
pub fn omega_s(speed: f64, span: f64) -> f64 {
    PI * speed / span
}

/// The flexural rigidity EI (N m²) that gives a simply supported uniform beam of span `L` (m)
/// and mass per length `mu` (kg/m) the first natural frequency `f` (Hz):
/// `f = (pi / (2 L²)) sqrt(EI / mu)` (docs/physics.md §1), so `EI = mu (2 L² f / pi)²`.
pub fn rigidity_for(f: f64, span: f64, mass_per_length: f64) -> f64 {
    let root = 2.0 * span * span * f / PI;
    mass_per_length * root * root
}

/// The first natural frequency (Hz) of that beam with rigidity `ei` (N m²), the inverse of
/// [`rigidity_for`].
pub fn frequency_for(ei: f64, span: f64, mass_per_length: f64) -> f64 {
    PI / (2.0 * span * span) * (ei / mass_per_length).sqrt()
}

/// One bridge of the sweep.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct BridgePoint {
    /// First natural frequency f_b (Hz).
    pub f_b: f64,
    /// First circular frequency omega_b = 2 pi f_b (rad/s).
    pub omega_b: f64,
    /// The flexural rigidity that gives it at the scenario's mass and span (N m²).
    pub flexural_rigidity: f64,
}

impl BridgePoint {
    /// The bridge of first frequency `f_b` (Hz) at the given span (m) and mass (kg/m).
    pub fn new(f_b: f64, span: f64, mass_per_length: f64) -> Self {
        Self {
            f_b,
            omega_b: 2.0 * PI * f_b,
            flexural_rigidity: rigidity_for(f_b, span, mass_per_length),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linspace_ends_are_exact_and_steps_even() {
        let v = linspace(10.0, 36.0, 27);
        assert_eq!((v[0], v[26], v.len()), (10.0, 36.0, 27));
        for w in v.windows(2) {
            assert!((w[1] - w[0] - 1.0).abs() < 1e-12);
        }
        assert_eq!(linspace(3.0, 9.0, 1), vec![3.0]);
    }

    #[test]
    fn pirton_lane_rigidity_gives_its_published_frequency() {
        // docs/physics.md §1: EI = 1.26e11 N m², mu = 12 000 kg/m, L = 40 m give omega_1 =
        // 20.0 rad/s (paper Table I: 20 rad/s), f_1 = 3.18 Hz.
        let f = frequency_for(1.26e11, 40.0, 12_000.0);
        assert!((2.0 * PI * f - 20.0).abs() < 0.05, "{f}");
        let b = BridgePoint::new(f, 40.0, 12_000.0);
        assert!((b.flexural_rigidity / 1.26e11 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn omega_s_is_pi_v_over_l() {
        // 36 m/s on 40 m: half a sine period of the first mode's load in 40/36 s.
        assert!((omega_s(36.0, 40.0) - PI / (40.0 / 36.0)).abs() < 1e-12);
    }
}
