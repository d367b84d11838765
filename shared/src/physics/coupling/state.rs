//! The state of a crossing at one instant, the contact geometry of a step, the loads of a run and
//! the scratch space of a step.

use super::{VehicleVector, MAX_TYRES};

/// The state of vehicle and bridge at one instant.
#[derive(Debug, Clone)]
pub struct State {
    /// Vehicle displacements (m, rad), padded.
    pub u: VehicleVector,
    /// Vehicle velocities.
    pub ud: VehicleVector,
    /// Vehicle accelerations.
    pub udd: VehicleVector,
    /// Modal displacements (m at an antinode, upward).
    pub q: Vec<f64>,
    /// Modal velocities (m/s).
    pub qd: Vec<f64>,
    /// Modal accelerations (m/s²).
    pub qdd: Vec<f64>,
    /// Downward force of each axle on the road or deck (N).
    pub force: Vec<f64>,
    /// Dynamic tyre force `F_t` of each tyre (N).
    pub tyre_force: [f64; MAX_TYRES],
}

impl State {
    /// True when every vehicle and modal displacement is a finite number.
    pub fn is_finite(&self) -> bool {
        self.q.iter().chain(self.u.iter()).all(|v| v.is_finite())
    }
}

/// Where the axles are at one instant, and what lies under them.
#[derive(Debug, Clone)]
pub struct Geometry {
    /// Speed (m/s).
    pub speed: f64,
    /// Axle positions (m, from the left support).
    pub x: Vec<f64>,
    /// Whether each axle is on the deck.
    pub on: Vec<bool>,
    /// Per mode j, `phi_j` under each tyre (zero off the deck and for padding tyres): mode-major
    /// so that the step's inner loops run over five independent tyres.
    pub tyre_phi: Vec<[f64; MAX_TYRES]>,
    /// Per mode j, `d phi_j / dx` under each tyre (1/m), same layout.
    pub tyre_dphi: Vec<[f64; MAX_TYRES]>,
    /// `phi_j(x_i)` of the axles without a tyre, axle-major (`i * modes + j`); zero elsewhere.
    pub loose_phi: Vec<f64>,
    /// Road height under each tyre (m).
    pub road: [f64; MAX_TYRES],
    /// Road rate under each tyre `v dr/dx` (m/s).
    pub road_rate: [f64; MAX_TYRES],
}

/// Loads of one run: the static axle loads, or zero for the road-only part of the Fig. 2
/// decomposition.
#[derive(Debug, Clone, Copy)]
pub struct Loads<'a> {
    /// Downward static load per axle (N).
    pub weights: &'a [f64],
}

/// Scratch space of a step, allocated once per run.
#[derive(Debug, Clone)]
pub struct Scratch {
    pub(crate) qstar: Vec<f64>,
    pub(crate) qw: Vec<f64>,
    pub(crate) qnew: Vec<f64>,
    pub(crate) qdnew: Vec<f64>,
    pub(crate) qest: Vec<f64>,
    /// `a1 q_n + q'_n` per mode.
    pub(crate) hist: Vec<f64>,
}

impl Scratch {
    /// Scratch for `modes` bridge modes.
    pub fn new(modes: usize) -> Self {
        Self {
            qstar: vec![0.0; modes],
            qw: vec![0.0; modes],
            qnew: vec![0.0; modes],
            qdnew: vec![0.0; modes],
            qest: vec![0.0; modes],
            hist: vec![0.0; modes],
        }
    }
}
