//! ISO 8608 displacement PSD of a road and its temporal form at constant speed (paper eqs. 13–14).

use std::f64::consts::PI;

/// Reference spatial frequency `n_0` of ISO 8608 (cycles/m).
pub const N0: f64 = 0.1;

/// One-sided spatial displacement PSD `G_d(n) = G_d(n_0) (n / n_0)^(-w)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadPsd {
    /// `G_d(n_0)` (m³).
    pub gd_n0: f64,
    /// Waviness `w` (-).
    pub waviness: f64,
}

impl RoadPsd {
    /// `G_d(n)` (m³) at spatial frequency `n` (cycles/m).
    pub fn spatial(&self, n: f64) -> f64 {
        self.gd_n0 * (n / N0).powf(-self.waviness)
    }

    /// One-sided temporal PSD `S_FF(omega) = G_d(omega / (2 pi v)) / (2 pi v)` (m² s/rad) seen at
    /// speed `v` (m/s) at circular frequency `omega` (rad/s).
    pub fn temporal(&self, omega: f64, v: f64) -> f64 {
        let c = 2.0 * PI * v;
        self.spatial(omega / c) / c
    }

    /// `∫ S_FF(omega) d omega` over `[lo, hi]` (m²), in closed form; independent of the speed.
    pub fn temporal_variance(&self, lo: f64, hi: f64, v: f64) -> f64 {
        // S_FF = G0 (2 pi v n0)^w omega^-w / (2 pi v).
        let c = 2.0 * PI * v;
        let k = self.gd_n0 * (c * N0).powf(self.waviness) / c;
        let w = self.waviness;
        if (w - 1.0).abs() < 1e-12 {
            k * (hi / lo).ln()
        } else {
            k * (hi.powf(1.0 - w) - lo.powf(1.0 - w)) / (1.0 - w)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporal_psd_carries_the_same_variance_at_any_speed() {
        let psd = RoadPsd {
            gd_n0: 16e-6,
            waviness: 2.0,
        };
        assert_eq!(psd.spatial(N0), 16e-6);
        // ∫ S_FF d omega over [2 pi v n1, 2 pi v n2] = ∫ G_d dn over [n1, n2] = G0 n0^2 (1/n1 - 1/n2).
        let (n1, n2) = (0.05, 0.5);
        let spatial = 16e-6 * N0 * N0 * (1.0 / n1 - 1.0 / n2);
        for v in [5.0, 25.0] {
            let c = 2.0 * PI * v;
            let var = psd.temporal_variance(c * n1, c * n2, v);
            assert!((var - spatial).abs() / spatial < 1e-12);
        }
        // w = 1 uses the log branch; check it against a midpoint sum.
        let psd = RoadPsd {
            gd_n0: 1e-4,
            waviness: 1.0,
        };
        let m = 200_000;
        let h = (40.0 - 2.0) / m as f64;
        let sum: f64 = (0..m)
            .map(|i| psd.temporal(2.0 + (i as f64 + 0.5) * h, 10.0) * h)
            .sum();
        assert!((sum - psd.temporal_variance(2.0, 40.0, 10.0)).abs() / sum < 1e-8);
    }
}
