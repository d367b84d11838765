//! The vehicle–bridge simulator as a study model: inputs are the speed and one standard
//! Rayleigh variate `U_k` per road harmonic (and, optionally, the phases `Phi_k`).
//!
//! The model passes `U_k` to the simulator, which scales `C_k = beta_k(v) U_k` with the run's own
//! speed (docs/statistics.md §1): the design's inputs stay independent although the road's
//! amplitudes depend on the speed.

use super::{Input, Law, Model, ModelError};
use crate::physics::{RoadInput, Simulator};
use std::f64::consts::PI;

/// An analysed output of a crossing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Output {
    /// Dynamic increment factor of mid-span deflection (-).
    DifDisplacement,
    /// Dynamic increment factor of mid-span strain (-).
    DifStrain,
    /// Max |mid-span acceleration| / g (-).
    NormalizedAcceleration,
}

impl Output {
    /// Every output, in the order of docs/physics.md §5.
    pub const ALL: [Output; 3] = [
        Output::DifDisplacement,
        Output::DifStrain,
        Output::NormalizedAcceleration,
    ];

    /// The output's name in study documents.
    pub fn name(self) -> &'static str {
        match self {
            Output::DifDisplacement => "dif_displacement",
            Output::DifStrain => "dif_strain",
            Output::NormalizedAcceleration => "normalized_acceleration",
        }
    }

    /// The output of that name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|o| o.name() == name)
    }
}

/// The simulator prepared for a study's runs.
#[derive(Debug)]
pub struct VbiModel {
    simulator: Simulator,
    harmonics: usize,
    phases_are_inputs: bool,
    selected: Vec<Output>,
    inputs: Vec<Input>,
    outputs: Vec<String>,
}

impl VbiModel {
    /// The model over the road's `harmonics` (temporal or spatial grid) with speeds uniform on
    /// `[speed_min, speed_max]` (m/s; one speed when they are equal),
    /// analysing `selected`; with `phases_are_inputs` each run draws its own phases (a group of
    /// their own) instead of sharing its phase set's.
    pub fn new(
        simulator: Simulator,
        harmonics: usize,
        speed_min: f64,
        speed_max: f64,
        phases_are_inputs: bool,
        selected: Vec<Output>,
    ) -> Self {
        let mut inputs = vec![Input {
            name: "speed".to_string(),
            law: Law::Uniform {
                min: speed_min,
                max: speed_max,
            },
        }];
        inputs.extend((0..harmonics).map(|k| Input {
            name: format!("U_{k}"),
            law: Law::Rayleigh,
        }));
        if phases_are_inputs {
            inputs.extend((0..harmonics).map(|k| Input {
                name: format!("Phi_{k}"),
                law: Law::Uniform {
                    min: 0.0,
                    max: 2.0 * PI,
                },
            }));
        }
        let outputs = selected.iter().map(|o| o.name().to_string()).collect();
        Self {
            simulator,
            harmonics,
            phases_are_inputs,
            selected,
            inputs,
            outputs,
        }
    }
}

impl Model for VbiModel {
    fn inputs(&self) -> &[Input] {
        &self.inputs
    }

    fn fixed_phase_count(&self) -> usize {
        if self.phases_are_inputs {
            0
        } else {
            self.harmonics
        }
    }

    fn outputs(&self) -> &[String] {
        &self.outputs
    }

    fn evaluate(&self, x: &[f64], phases: &[f64], out: &mut [f64]) -> Result<(), ModelError> {
        let k = self.harmonics;
        let rayleigh = &x[1..1 + k];
        let phases = if self.phases_are_inputs {
            &x[1 + k..1 + 2 * k]
        } else {
            phases
        };
        let summary = self
            .simulator
            .simulate(x[0], RoadInput::Variates { rayleigh, phases })?;
        for (o, which) in out.iter_mut().zip(&self.selected) {
            *o = match which {
                Output::DifDisplacement => summary.dif_displacement,
                Output::DifStrain => summary.dif_strain,
                Output::NormalizedAcceleration => summary.normalized_acceleration,
            };
        }
        Ok(())
    }
}
