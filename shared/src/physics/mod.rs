//! Vehicle–bridge interaction over a random road (docs/physics.md): a simply supported modal bridge,
//! vehicle models, roads, Newmark time integration with coupled or staggered coupling, a crossing
//! driver with its one time loop and its recorders.
//!
//! [`Simulator`] is the entry point: it prepares a scenario once (modes, vehicle matrices and
//! their factorisations, the time step for the design speed, the road grid and FFT plan, the
//! quasi-static reference) and then runs crossings at any speed up to the design speed, each
//! allocating only its road profile and a few vectors; runs that share a speed go through the
//! time loop together (docs/physics.md §4.1).

pub(crate) mod beam;
pub(crate) mod bridge;
pub mod cost;
pub(crate) mod coupling;
pub(crate) mod crossing;
pub mod eigen;
mod error;
pub(crate) mod isa;
pub(crate) mod newmark;
pub mod recorder;
pub mod road;
mod simulator;
pub(crate) mod time_step;
pub(crate) mod traffic;

pub use error::SimulationError;
pub use simulator::{steps_of, time_step_of, Simulator};

use serde::Serialize;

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
    /// `Phi_k` (rad); the simulator scales `C_k = beta_k(v) U_k` itself (docs/statistics.md §1).
    Variates {
        /// One standard Rayleigh variate per harmonic.
        rayleigh: &'a [f64],
        /// One phase per harmonic (rad).
        phases: &'a [f64],
    },
}

/// Scalar results of one crossing (docs/physics.md §5).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct RunSummary {
    /// Dynamic increment factor of mid-span deflection: max deflection / max quasi-static
    /// deflection under the static axle loads with the same modes (-).
    pub dif_displacement: f64,
    /// Dynamic increment factor of mid-span bottom-fibre strain (-).
    pub dif_strain: f64,
    /// Max |mid-span acceleration| / g (-), g = 9.81 m/s².
    pub normalized_acceleration: f64,
    /// Largest mid-span deflection (m, positive downward).
    pub max_deflection: f64,
    /// When it occurred (s after the start).
    pub max_deflection_time: f64,
    /// Largest quasi-static mid-span deflection, the DIF reference (m, positive downward).
    pub static_deflection: f64,
    /// Largest mid-span bottom-fibre strain (-, tension positive).
    pub max_strain: f64,
    /// Largest quasi-static mid-span strain (-).
    pub static_strain: f64,
    /// Largest |mid-span acceleration| (m/s²).
    pub max_acceleration: f64,
    /// Time step (s).
    pub time_step: f64,
    /// Number of time steps.
    pub steps: usize,
    /// True when some axle force fell below zero at any time: the wheel would lift off and the
    /// perfect-contact results are not valid there.
    pub lift_off: bool,
    /// Least axle force over the run, approach included (N, downward positive).
    pub min_tyre_force: f64,
    /// Per axle, front first: peak downward force while on the deck (N).
    pub peak_tyre_force: Vec<f64>,
    /// Per axle: least downward force while on the deck (N).
    pub min_axle_force: Vec<f64>,
    /// Per axle: standard deviation of its force on the deck over its static load (-).
    pub dynamic_load_coefficient: Vec<f64>,
    /// Per axle: static load (N).
    pub static_axle_load: Vec<f64>,
    /// A beam bridge's outputs at each of its sections (docs/physics.md §5.2); absent for the
    /// simple span, whose section is the mid-span above.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub sections: Vec<SectionSummary>,
}

/// One crossing's outputs at one output section of a beam bridge (docs/physics.md §5.2). Each
/// extreme is the one of the governing sign, the sign of the larger static extreme: downward
/// deflection and sagging (positive) strain at a mid-span, hogging (negative) strain over a
/// support. Deflection and acceleration are absent where a support holds the section.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SectionSummary {
    /// The section's name (outputs `dif_displacement@<name>`, `dif_strain@<name>`,
    /// `normalized_acceleration@<name>`).
    pub name: String,
    /// Position (m from the left abutment).
    pub x: f64,
    /// Extreme deflection / the static one, both of the governing sign (-).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dif_displacement: Option<f64>,
    /// Extreme bottom-fibre strain / the static one, both of the governing sign (-): the DIF
    /// of the bending moment.
    pub dif_strain: f64,
    /// Max |acceleration| / g (-).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub normalized_acceleration: Option<f64>,
    /// Extreme deflection of the governing sign (m, positive downward).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_deflection: Option<f64>,
    /// Static extreme deflection of the governing sign, the DIF reference (m, downward).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub static_deflection: Option<f64>,
    /// Extreme bottom-fibre strain of the governing sign (-, tension positive).
    pub max_strain: f64,
    /// Static extreme strain of the governing sign, the DIF reference (-).
    pub static_strain: f64,
    /// Max |acceleration| (m/s²).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_acceleration: Option<f64>,
}

/// Most time steps one crossing may take. A slow vehicle on a long approach with a tiny time step
/// could otherwise ask for billions of steps: this bounds the work (and a time history's memory)
/// that one scenario or study can demand of a worker.
pub const MAX_STEPS: usize = 2_000_000;

/// The paper's Fig. 2 decomposition of the mid-span deflection (m, positive downward), by
/// linearity: total = moving weight + deck-motion source (I) + road source (II).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Decomposition {
    /// Time (s).
    pub time: Vec<f64>,
    /// The coupled response to weight and road.
    pub total: Vec<f64>,
    /// Constant moving axle loads, no vehicle dynamics.
    pub moving_weight: Vec<f64>,
    /// Source I: interaction driven by the deck's own deflection (weight on a smooth road, minus
    /// the moving weight).
    pub deck_source: Vec<f64>,
    /// Source II: the coupled response to the road alone (no weight).
    pub road_source: Vec<f64>,
}
