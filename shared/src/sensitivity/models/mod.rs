//! Models a study can run: the vehicle–bridge simulator and two analytic benchmarks whose
//! indices are known in closed form, so the whole pipeline (design, batches, workers,
//! aggregation, estimators) is checked against exact answers.
//!
//! A model declares its random inputs with their laws; the design draws uniforms, maps them
//! through the laws, and hands the model one row of inputs per run.

pub mod g_function;
pub mod ishigami;
pub mod vbi;

use crate::physics::SimulationError;
use std::fmt::Debug;

/// Why one model run failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// The simulator could not produce results for this run.
    #[error(transparent)]
    Simulation(#[from] SimulationError),
}

impl ModelError {
    /// Path in the study document of the field a person would change (`model.speed.max`,
    /// `model.scenario.solver.time_step`), when there is one.
    pub fn field(&self) -> Option<String> {
        match self {
            ModelError::Simulation(SimulationError::SpeedOutOfRange { .. }) => {
                Some("model.speed.max".to_string())
            }
            ModelError::Simulation(SimulationError::TooManySteps { .. }) => {
                Some("model.speed.min".to_string())
            }
            ModelError::Simulation(e) => e.field().map(|f| format!("model.scenario.{f}")),
        }
    }
}

/// The probability law of one random input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Law {
    /// Uniform on `[min, max]` (in the input's units).
    Uniform {
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// Standard Rayleigh (scale 1): `U = sqrt(-2 ln(1 - u))` for uniform `u`.
    Rayleigh,
}

impl Law {
    /// The input value at probability `u` in (0, 1) (inverse CDF).
    pub fn from_unit(&self, u: f64) -> f64 {
        match *self {
            Law::Uniform { min, max } => min + u * (max - min),
            Law::Rayleigh => (-2.0 * (-u).ln_1p()).sqrt(),
        }
    }
}

/// One random input of a model.
#[derive(Debug, Clone, PartialEq)]
pub struct Input {
    /// Name shown in exports (`speed`, `U_12`, `x1`).
    pub name: String,
    /// Its law.
    pub law: Law,
}

/// A model the Saltelli design can evaluate; shared by every worker thread.
pub trait Model: Send + Sync + Debug {
    /// The random inputs of one run, in design order (speed first for the simulator).
    fn inputs(&self) -> &[Input];
    /// Phases fixed for a whole phase set (rad) that each run needs; 0 for models without a
    /// random road, or when the phases are inputs.
    fn fixed_phase_count(&self) -> usize {
        0
    }
    /// Names of the analysed outputs, in the order [`Model::evaluate`] writes them.
    fn outputs(&self) -> &[String];
    /// Runs the model on inputs `x` (one per [`Model::inputs`], in their units) with the phase
    /// set's fixed `phases` (rad), writing one value per output to `out`.
    fn evaluate(&self, x: &[f64], phases: &[f64], out: &mut [f64]) -> Result<(), ModelError>;
    /// Runs the model on several runs' inputs at once: `xs` holds one run after the other
    /// ([`Model::inputs`] values each), `out` their outputs the same way. The outputs are those
    /// of [`Model::evaluate`] of each run, bit for bit; on failure, the error is that of the
    /// first run (in order) that fails, and the outputs of the runs before it are written.
    /// A model overrides it when runs evaluated together cost less (the simulator steps runs
    /// that share a speed together, docs/physics.md §4.1).
    fn evaluate_many(&self, xs: &[f64], phases: &[f64], out: &mut [f64]) -> Result<(), FailedRun> {
        let (d, n) = (self.inputs().len(), self.outputs().len());
        for (run, (x, o)) in xs.chunks_exact(d).zip(out.chunks_exact_mut(n)).enumerate() {
            self.evaluate(x, phases, o)
                .map_err(|error| FailedRun { run, error })?;
        }
        Ok(())
    }
}

/// The first failing run of a [`Model::evaluate_many`] call.
#[derive(Debug, Clone, PartialEq)]
pub struct FailedRun {
    /// Its position among the runs handed in (0-based).
    pub run: usize,
    /// Why it failed.
    pub error: ModelError,
}

#[cfg(test)]
mod tests {
    use super::Law;

    #[test]
    fn rayleigh_transform_has_the_standard_moments() {
        // E[U] = sqrt(pi/2), E[U^2] = 2 for the standard Rayleigh law; midpoint rule in u.
        let n = 200_000;
        let (mut m1, mut m2) = (0.0, 0.0);
        for i in 0..n {
            let x = Law::Rayleigh.from_unit((i as f64 + 0.5) / n as f64);
            m1 += x;
            m2 += x * x;
        }
        assert!((m1 / n as f64 - (std::f64::consts::PI / 2.0).sqrt()).abs() < 1e-4);
        assert!((m2 / n as f64 - 2.0).abs() < 1e-3);
    }
}
