//! The automatic time step (paper eq. 12 with its road term made dimensionally right;
//! docs/physics.md §4): `dt = 0.1 min(1 / f_max, L / v, 1 / (v n_max))`.

/// Automatic time step (s) for highest model frequency `f_max` (Hz), span `span` (m), speed `v`
/// (m/s) and highest road spatial frequency `n_max` (cycles/m; `None` for a smooth road).
pub fn automatic(f_max: f64, span: f64, v: f64, n_max: Option<f64>) -> f64 {
    let mut t = (1.0 / f_max).min(span / v);
    if let Some(n) = n_max {
        t = t.min(1.0 / (v * n));
    }
    0.1 * t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_limit_can_govern() {
        // Pirton Lane with 5 modes: f_5 = 25 f_1 = 79.6 Hz governs at 25 m/s.
        let f5 = 25.0 * 3.183;
        assert!(
            (automatic(
                f5,
                40.0,
                25.0,
                Some(75.54 / (2.0 * std::f64::consts::PI * 25.0))
            ) - 0.1 / f5)
                .abs()
                < 1e-15
        );
        // A short span crossed fast: L / v.
        assert_eq!(automatic(10.0, 1.0, 50.0, None), 0.1 * 1.0 / 50.0);
        // A rough short-wave road: 1 / (v n_max).
        assert_eq!(automatic(10.0, 40.0, 20.0, Some(10.0)), 0.1 / 200.0);
    }
}
