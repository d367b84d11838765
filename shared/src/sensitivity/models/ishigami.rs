//! The Ishigami function, `f = sin x1 + a sin^2 x2 + b x3^4 sin x1` with `x_i ~ U(-pi, pi)`:
//! the standard test of Sobol' estimators (closed-form indices below).

use super::{Input, Law, Model, ModelError};
use std::f64::consts::PI;

/// The Ishigami model with its two coefficients.
#[derive(Debug, Clone)]
pub struct Ishigami {
    a: f64,
    b: f64,
    inputs: Vec<Input>,
    outputs: Vec<String>,
}

impl Ishigami {
    /// The function with coefficients `a` and `b` (classically 7 and 0.1).
    pub fn new(a: f64, b: f64) -> Self {
        let inputs = (1..=3)
            .map(|i| Input {
                name: format!("x{i}"),
                law: Law::Uniform { min: -PI, max: PI },
            })
            .collect();
        Self {
            a,
            b,
            inputs,
            outputs: vec!["y".to_string()],
        }
    }

    /// Closed-form `(S1, ST)` of `x1, x2, x3`.
    pub fn exact_indices(&self) -> ([f64; 3], [f64; 3]) {
        let (a, b) = (self.a, self.b);
        let v1 = 0.5 * (1.0 + b * PI.powi(4) / 5.0).powi(2);
        let v2 = a * a / 8.0;
        let v13 = b * b * PI.powi(8) * (1.0 / 18.0 - 1.0 / 50.0);
        let v = v1 + v2 + v13;
        ([v1 / v, v2 / v, 0.0], [(v1 + v13) / v, v2 / v, v13 / v])
    }
}

impl Model for Ishigami {
    fn inputs(&self) -> &[Input] {
        &self.inputs
    }

    fn outputs(&self) -> &[String] {
        &self.outputs
    }

    fn evaluate(&self, x: &[f64], _phases: &[f64], out: &mut [f64]) -> Result<(), ModelError> {
        out[0] = x[0].sin() + self.a * x[1].sin().powi(2) + self.b * x[2].powi(4) * x[0].sin();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_indices_are_the_published_ones() {
        // Published values for a = 7, b = 0.1 (docs/statistics.md §6; Saltelli et al. 2008).
        let (s1, st) = Ishigami::new(7.0, 0.1).exact_indices();
        for (x, e) in s1.iter().zip([0.3139, 0.4424, 0.0]) {
            assert!((x - e).abs() < 5e-5, "{s1:?}");
        }
        for (x, e) in st.iter().zip([0.5576, 0.4424, 0.2437]) {
            assert!((x - e).abs() < 5e-5, "{st:?}");
        }
    }
}
