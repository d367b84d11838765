//! The state of `L` runs at one speed at one instant, the contact geometry they share at a step,
//! the road under each run's tyres, the loads of a run and the scratch space of a step
//! (docs/physics.md §4.1). Every per-run quantity is kept as `[f64; L]`, one lane per run, so that
//! the loops over the runs vectorise; a lone run is one lane.

use super::{MAX_DOFS, MAX_TYRES};

/// Most runs stepped together: four `f64` fill one AVX2 register.
pub const MAX_LANES: usize = 4;

/// The states of vehicle and bridge of `L` runs at one instant, one lane per run.
#[derive(Debug, Clone)]
pub struct State<const L: usize> {
    /// Vehicle displacements (m, rad), per DOF (padded to [`MAX_DOFS`]), per run.
    pub u: [[f64; L]; MAX_DOFS],
    /// Vehicle velocities.
    pub ud: [[f64; L]; MAX_DOFS],
    /// Vehicle accelerations.
    pub udd: [[f64; L]; MAX_DOFS],
    /// Modal displacements, per mode, per run (m at an antinode, upward).
    pub q: Vec<[f64; L]>,
    /// Modal velocities (m/s).
    pub qd: Vec<[f64; L]>,
    /// Modal accelerations (m/s²).
    pub qdd: Vec<[f64; L]>,
    /// Dynamic tyre force `F_t` per tyre, per run (N).
    pub tyre_force: [[f64; L]; MAX_TYRES],
    /// Per axle, per run: the downward force on the road or deck (N).
    pub force: Vec<[f64; L]>,
}

impl<const L: usize> State<L> {
    /// True when every vehicle and modal displacement of run `l` is a finite number.
    pub fn is_finite(&self, l: usize) -> bool {
        self.q.iter().chain(self.u.iter()).all(|v| v[l].is_finite())
    }
}

/// Where the axles are at one instant, and the mode shapes under them: the same for every run at
/// one speed.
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
}

/// Road height (m) and rate `v dr/dx` (m/s) under each tyre, per run; zero under padding tyres.
#[derive(Debug, Clone)]
pub struct TyreRoad<const L: usize> {
    /// Per tyre, per run: height (m).
    pub height: [[f64; L]; MAX_TYRES],
    /// Per tyre, per run: rate (m/s).
    pub rate: [[f64; L]; MAX_TYRES],
}

impl<const L: usize> Default for TyreRoad<L> {
    fn default() -> Self {
        Self {
            height: [[0.0; L]; MAX_TYRES],
            rate: [[0.0; L]; MAX_TYRES],
        }
    }
}

/// Loads of one run: the static axle loads, or zero for the road-only part of the Fig. 2
/// decomposition.
#[derive(Debug, Clone, Copy)]
pub struct Loads<'a> {
    /// Downward static load per axle (N).
    pub weights: &'a [f64],
}

/// Scratch space of a step of `L` runs, allocated once per crossing: what every scheme uses, and
/// what each scheme alone uses.
#[derive(Debug, Clone)]
pub struct Scratch<const L: usize> {
    /// `a1 q_n + q'_n` per mode.
    pub(super) hist: Vec<[f64; L]>,
    /// The bridge predictor less the static loads' share, per mode.
    pub(super) qw: Vec<[f64; L]>,
    /// Modal displacements at t + dt.
    pub(super) qnew: Vec<[f64; L]>,
    /// `flex_j sum_i W_i phi_j(x_i)` per mode: the same for every run.
    pub(super) weight_load: Vec<f64>,
    /// Coupled scheme, per mode, per tyre: `Q_j = T phi_j + v c_t phi_j'`, the same for every run.
    pub(super) q_mode: Vec<[f64; MAX_TYRES]>,
    /// Coupled scheme, per mode, per tyre: `c_t phi_j`.
    pub(super) c_mode: Vec<[f64; MAX_TYRES]>,
    /// Coupled scheme, per mode, per tyre: `Q_j D_j`, the mode's row factor in the contact matrix.
    pub(super) row_mode: Vec<[f64; MAX_TYRES]>,
    /// Staggered scheme, per mode: the deck displacement a pass assumes.
    pub(super) q_estimate: Vec<f64>,
    /// Staggered scheme, per mode: the deck velocity a pass assumes.
    pub(super) qd_estimate: Vec<f64>,
}

impl<const L: usize> Scratch<L> {
    /// Scratch for `modes` bridge modes.
    pub fn new(modes: usize) -> Self {
        Self {
            hist: vec![[0.0; L]; modes],
            qw: vec![[0.0; L]; modes],
            qnew: vec![[0.0; L]; modes],
            weight_load: vec![0.0; modes],
            q_mode: vec![[0.0; MAX_TYRES]; modes],
            c_mode: vec![[0.0; MAX_TYRES]; modes],
            row_mode: vec![[0.0; MAX_TYRES]; modes],
            q_estimate: vec![0.0; modes],
            qd_estimate: vec![0.0; modes],
        }
    }
}
