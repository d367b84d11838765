//! CONTRACT SKELETON (physics helper replaces the bodies, keeps these names and signatures).

use crate::scenario::Scenario;
use crate::validation::ValidationErrors;

/// The temporal frequency grid of a harmonic road (paper eq. 15–16):
/// `omega_k = omega_min + k (omega_max - omega_min) / count`, k = 0..count.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct HarmonicGrid {
    /// Lower cut-off `omega_l` (rad/s).
    pub omega_min: f64,
    /// Upper cut-off `omega_u` (rad/s).
    pub omega_max: f64,
    /// Number of harmonics `N_d`.
    pub count: usize,
}

impl HarmonicGrid {
    /// Angular frequency of harmonic `k` (rad/s).
    pub fn omega(&self, k: usize) -> f64 {
        self.omega_min + k as f64 * (self.omega_max - self.omega_min) / self.count as f64
    }
    /// Frequency of harmonic `k` (Hz).
    pub fn frequency_hz(&self, k: usize) -> f64 {
        self.omega(k) / (2.0 * std::f64::consts::PI)
    }
}

/// Where a run's road comes from.
#[derive(Debug, Clone, Copy)]
pub enum RoadInput<'a> {
    /// The scenario's own road: smooth, a seeded random realisation, or a measured profile.
    Scenario,
    /// A harmonic road on the scenario's grid from standard Rayleigh variates `U_k` and phases
    /// `Phi_k` (rad); the simulator scales `C_k = beta_k(v) U_k` itself (sensitivity.md §1).
    Variates {
        /// One standard Rayleigh variate per harmonic.
        rayleigh: &'a [f64],
        /// One phase per harmonic (rad).
        phases: &'a [f64],
    },
}

/// Scalar results of one crossing (physics.md §5).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RunSummary {
    /// Dynamic increment factor of mid-span deflection (-).
    pub dif_displacement: f64,
    /// Dynamic increment factor of mid-span strain (-).
    pub dif_strain: f64,
    /// Max |mid-span acceleration| / g (-).
    pub normalized_acceleration: f64,
}

/// Error of a run that could not produce finite results.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct SimulationError(pub String);

/// A scenario prepared for many runs: bridge modes, vehicle matrices, time step, road grid.
#[derive(Debug)]
pub struct Simulator {}

impl Simulator {
    /// Prepares `scenario` for runs at speeds up to `design_speed` (m/s), which fixes the time step
    /// shared by every run (physics.md §4).
    pub fn new(_scenario: &Scenario, _design_speed: f64) -> Result<Self, ValidationErrors> {
        todo!("physics")
    }
    /// The harmonic grid of the scenario's road, when it is a random temporal road.
    pub fn road_grid(&self) -> Option<HarmonicGrid> {
        todo!("physics")
    }
    /// One crossing at `speed` (m/s).
    pub fn simulate(&self, _speed: f64, _road: RoadInput<'_>) -> Result<RunSummary, SimulationError> {
        todo!("physics")
    }
}
