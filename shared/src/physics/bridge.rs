//! Simply supported Euler–Bernoulli beam by modal superposition (docs/physics.md §1).
//!
//! Mode j has shape `sin(j pi x / L)`, circular frequency `(j pi / L)^2 sqrt(EI / mu)` and modal
//! mass `mu L / 2`. Displacements are positive upward; a downward axle load `P` at `x` drives
//! mode j with `-(2 / (mu L)) P sin(j pi x / L)` per unit modal mass.

use crate::scenario::BridgeSpec;
use std::f64::consts::PI;

/// A prepared bridge: its modes and the mid-span output factors.
#[derive(Debug, Clone)]
pub struct Bridge {
    /// Span `L` (m).
    pub span: f64,
    /// Circular frequency of each mode (rad/s).
    pub omega: Vec<f64>,
    /// Damping ratio of each mode (-).
    pub zeta: Vec<f64>,
    /// Modal force factor `2 / (mu L)` (1/kg): generalised force per unit modal mass of a unit
    /// load at an antinode.
    pub force_factor: f64,
    /// Mode shapes at mid-span `sin(j pi / 2)` (-).
    pub phi_mid: Vec<f64>,
    /// Bottom-fibre strain at mid-span per unit modal coordinate, `-c (j pi / L)^2 phi_j(L/2)`
    /// (1/m): positive in tension under sagging.
    pub strain_mid: Vec<f64>,
}

impl Bridge {
    /// The bridge of a parsed scenario.
    pub fn new(spec: &BridgeSpec) -> Self {
        let n = spec.modes();
        let l = spec.span();
        let c = (spec.flexural_rigidity() / spec.mass_per_length()).sqrt();
        let wave = |j: usize| (j as f64 + 1.0) * PI / l;
        Self {
            span: l,
            omega: (0..n).map(|j| wave(j).powi(2) * c).collect(),
            zeta: spec.damping_ratios().to_vec(),
            force_factor: 2.0 / (spec.mass_per_length() * l),
            phi_mid: (0..n).map(mid_shape).collect(),
            strain_mid: (0..n)
                .map(|j| -spec.extreme_fibre_distance() * wave(j).powi(2) * mid_shape(j))
                .collect(),
        }
    }

    /// Number of modes.
    pub fn modes(&self) -> usize {
        self.omega.len()
    }

    /// Natural frequencies (Hz).
    pub fn frequencies_hz(&self) -> Vec<f64> {
        self.omega.iter().map(|w| w / (2.0 * PI)).collect()
    }

    /// Quasi-static mid-span deflection (m, positive upward) and bottom-fibre strain (-) under
    /// downward `loads` (N) at `positions` (m), with the same modes as the dynamic model.
    pub fn static_midspan(&self, positions: &[f64], loads: &[f64]) -> (f64, f64) {
        let mut u = 0.0;
        let mut e = 0.0;
        for (j, w) in self.omega.iter().enumerate() {
            let k = (j as f64 + 1.0) * PI / self.span;
            let f: f64 = positions
                .iter()
                .zip(loads)
                .filter(|(x, _)| (0.0..=self.span).contains(*x))
                .map(|(x, p)| p * (k * x).sin())
                .sum();
            let q = -self.force_factor * f / (w * w);
            u += q * self.phi_mid[j];
            e += q * self.strain_mid[j];
        }
        (u, e)
    }

    /// Maxima over every position of the vehicle of the quasi-static mid-span deflection (m,
    /// positive downward) and strain (-): the denominators of the DIFs. Scans the front axle over
    /// the crossing on a fine grid and refines the best point by golden-section search.
    pub fn static_maxima(&self, offsets: &[f64], loads: &[f64]) -> (f64, f64) {
        let length = offsets.iter().cloned().fold(0.0, f64::max);
        let travel = self.span + length;
        let mut positions = vec![0.0; offsets.len()];
        let mut eval = |front: f64, which: usize| {
            for (p, o) in positions.iter_mut().zip(offsets) {
                *p = front - o;
            }
            let (u, e) = self.static_midspan(&positions, loads);
            if which == 0 {
                -u
            } else {
                e
            }
        };
        let grid = 4000;
        let h = travel / grid as f64;
        let mut out = [0.0; 2];
        for (which, best) in out.iter_mut().enumerate() {
            let (mut arg, mut max) = (0.0, f64::NEG_INFINITY);
            for i in 0..=grid {
                let x = i as f64 * h;
                let v = eval(x, which);
                if v > max {
                    (arg, max) = (x, v);
                }
            }
            // Golden-section search on [arg - h, arg + h].
            let g = (5f64.sqrt() - 1.0) / 2.0;
            let (mut a, mut b) = (arg - h, arg + h);
            for _ in 0..60 {
                let c = b - g * (b - a);
                let d = a + g * (b - a);
                if eval(c, which) > eval(d, which) {
                    b = d;
                } else {
                    a = c;
                }
            }
            *best = max.max(eval(0.5 * (a + b), which));
        }
        (out[0], out[1])
    }
}

/// `sin(j pi / 2)` for 0-based mode index j, exactly 0 or ±1.
fn mid_shape(j: usize) -> f64 {
    match j % 4 {
        0 => 1.0,
        2 => -1.0,
        _ => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pirton_lane_matches_table_one() {
        let b = Bridge::new(&BridgeSpec::default());
        // Paper Table I: 20, 80, 180 rad/s; docs/physics.md §1: 20.0, 80.0, 179.9 and f_1 = 3.18 Hz.
        for (w, table) in b.omega.iter().zip([20.0, 80.0, 180.0]) {
            assert!((w - table).abs() / table < 0.002, "{w} vs {table}");
        }
        assert!((b.frequencies_hz()[0] - 3.18).abs() < 0.005);
        assert_eq!(b.modes(), 5);
    }

    #[test]
    fn static_deflection_converges_to_the_beam_formula() {
        // A point load P at mid-span: u = P L^3 / (48 EI), downward. The modal series sums
        // 1/j^4 over odd j; truncated after n modes its relative error is about 1/(6 n^3) / (pi^4/96)
        // = 1.7e-7 for n = 99.
        let spec = BridgeSpec::from_value(&serde_json::json!({"modes": 99}), "").unwrap();
        let b = Bridge::new(&spec);
        let p = 1e5;
        let (u, _) = b.static_midspan(&[20.0], &[p]);
        let exact = p * 40f64.powi(3) / (48.0 * 1.26e11);
        assert!((-u - exact).abs() / exact < 2.5e-7, "{u} vs {exact}");
        let (max_u, _) = b.static_maxima(&[0.0], &[p]);
        assert!((max_u - exact).abs() / exact < 2.5e-7);
    }
}
