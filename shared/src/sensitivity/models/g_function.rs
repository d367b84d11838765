//! Sobol's G-function, `f = prod_i (|4 x_i - 2| + a_i) / (1 + a_i)` with `x_i ~ U(0, 1)`:
//! a product model whose grouped indices have closed forms, for testing grouped designs.

use super::{Input, Law, Model, ModelError};

/// The G-function with its coefficients `a_i >= 0` (small `a_i` = important input).
#[derive(Debug, Clone)]
pub struct GFunction {
    a: Vec<f64>,
    inputs: Vec<Input>,
    outputs: Vec<String>,
}

impl GFunction {
    /// The function of `a.len()` inputs.
    pub fn new(a: Vec<f64>) -> Self {
        let inputs = (1..=a.len())
            .map(|i| Input {
                name: format!("x{i}"),
                law: Law::Uniform { min: 0.0, max: 1.0 },
            })
            .collect();
        Self {
            a,
            inputs,
            outputs: vec!["y".to_string()],
        }
    }

    /// Closed-form `(S_u, ST_u)` of the group of inputs `members` (0-based):
    /// `V_i = 1 / (3 (1 + a_i)^2)`, `V = prod(1 + V_i) - 1`, `P_u = prod_{i in u}(1 + V_i)`,
    /// `S_u = (P_u - 1) / V`, `ST_u = prod_{i not in u}(1 + V_i) (P_u - 1) / V`.
    pub fn exact_group_indices(&self, members: &[usize]) -> (f64, f64) {
        let vi: Vec<f64> = self
            .a
            .iter()
            .map(|a| 1.0 / (3.0 * (1.0 + a).powi(2)))
            .collect();
        let v = vi.iter().map(|v| 1.0 + v).product::<f64>() - 1.0;
        let pu: f64 = members.iter().map(|&i| 1.0 + vi[i]).product();
        let rest: f64 = (0..vi.len())
            .filter(|i| !members.contains(i))
            .map(|i| 1.0 + vi[i])
            .product();
        ((pu - 1.0) / v, rest * (pu - 1.0) / v)
    }
}

impl Model for GFunction {
    fn inputs(&self) -> &[Input] {
        &self.inputs
    }

    fn outputs(&self) -> &[String] {
        &self.outputs
    }

    fn evaluate(&self, x: &[f64], _phases: &[f64], out: &mut [f64]) -> Result<(), ModelError> {
        out[0] = x
            .iter()
            .zip(&self.a)
            .map(|(x, a)| ((4.0 * x - 2.0).abs() + a) / (1.0 + a))
            .product();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_form_matches_a_brute_force_variance_decomposition() {
        // Second method: for a product of independent factors g_i, Var(E[f | x_u]) = P_u - 1 on
        // the factors' second moments; check V_i by quadrature of g_i^2.
        let a = [0.0, 1.0, 9.0];
        let g = GFunction::new(a.to_vec());
        let n = 100_000;
        for (i, ai) in a.iter().enumerate() {
            let m2: f64 = (0..n)
                .map(|k| {
                    let x = (k as f64 + 0.5) / n as f64;
                    (((4.0 * x - 2.0f64).abs() + ai) / (1.0 + ai)).powi(2)
                })
                .sum::<f64>()
                / n as f64;
            let vi = 1.0 / (3.0 * (1.0 + ai).powi(2));
            assert!((m2 - 1.0 - vi).abs() < 1e-8, "input {i}");
        }
        // The group of all inputs explains everything; singletons sum below 1.
        let (s_all, st_all) = g.exact_group_indices(&[0, 1, 2]);
        assert!((s_all - 1.0).abs() < 1e-14 && (st_all - 1.0).abs() < 1e-14);
        let sum: f64 = (0..3).map(|i| g.exact_group_indices(&[i]).0).sum();
        assert!(sum < 1.0);
    }
}
