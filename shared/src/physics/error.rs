//! Why a run could not produce results: each cause carries the values its message needs, and
//! names the scenario field a person would change.

use crate::vehicle::VehicleError;

/// Error of a run that could not produce finite results, or was asked something the prepared
/// scenario cannot do.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimulationError {
    /// The run's speed lies outside `(0, max]`, `max` being the design speed the simulator was
    /// prepared for.
    #[error(
        "speed must be in (0, {max}] m/s (the design speed this simulator was prepared for), \
         got {speed}"
    )]
    SpeedOutOfRange {
        /// The speed asked for (m/s).
        speed: f64,
        /// The design speed (m/s).
        max: f64,
    },
    /// The crossing would take more than `max` time steps.
    #[error(
        "a crossing at {speed} m/s with a time step of {time_step} s takes {steps} steps; at most \
         {max} are allowed: raise the speed or solver.time_step, or shorten the approach or the \
         free-vibration tail"
    )]
    TooManySteps {
        /// The speed (m/s).
        speed: f64,
        /// The time step (s).
        time_step: f64,
        /// Steps the crossing would take.
        steps: usize,
        /// Most steps allowed.
        max: usize,
    },
    /// Road variates were given whose count does not match the road's harmonics.
    #[error(
        "the road has {harmonics} harmonics; got {rayleigh} Rayleigh variates and {phases} phases"
    )]
    VariatesMismatch {
        /// Harmonics of the scenario's road.
        harmonics: usize,
        /// Rayleigh variates given.
        rayleigh: usize,
        /// Phases given.
        phases: usize,
    },
    /// Road variates were given but the scenario's road is not a random harmonic road.
    #[error("road variates were given but the scenario's road is not a random harmonic road")]
    NotHarmonicRoad,
    /// The state became non-finite during the integration.
    #[error(
        "the integration diverged (non-finite state at step {step}, t = {time} s); use a smaller \
         solver.time_step or the coupled scheme"
    )]
    Diverged {
        /// The step at which the divergence was detected.
        step: usize,
        /// Its time (s).
        time: f64,
    },
    /// The caller stopped the run (its cancellation flag was set), for example because the
    /// client that asked for it has gone.
    #[error("the simulation was cancelled")]
    Cancelled,
    /// The vehicle's matrices cannot be prepared for the time integration.
    #[error("vehicle: {0}")]
    Vehicle(#[from] VehicleError),
    /// The Fig. 2 decomposition was asked of a scenario with a traffic of several vehicles.
    #[error("the Fig. 2 decomposition is of one vehicle; this scenario has a traffic")]
    Traffic,
    /// The run finished but some result is not a finite number.
    #[error(
        "the run produced non-finite results (DIF_u {dif_displacement}, DIF_e {dif_strain}, \
         a/g {normalized_acceleration})"
    )]
    NonFiniteOutput {
        /// DIF of the deflection (-).
        dif_displacement: f64,
        /// DIF of the strain (-).
        dif_strain: f64,
        /// Normalised acceleration (-).
        normalized_acceleration: f64,
    },
}

impl SimulationError {
    /// Path of the scenario field a person would change (`speed`, `solver.time_step`), or `None`
    /// when the caller, not the document, asked something the simulator cannot do.
    pub fn field(&self) -> Option<&'static str> {
        match self {
            SimulationError::SpeedOutOfRange { .. } | SimulationError::TooManySteps { .. } => {
                Some("speed")
            }
            SimulationError::Diverged { .. } | SimulationError::NonFiniteOutput { .. } => {
                Some("solver.time_step")
            }
            SimulationError::Vehicle(_) => Some("vehicle"),
            SimulationError::Traffic => Some("traffic"),
            SimulationError::VariatesMismatch { .. }
            | SimulationError::NotHarmonicRoad
            | SimulationError::Cancelled => None,
        }
    }
}
