//! Coupling of vehicle and bridge in time (docs/physics.md §4): the shared system description, the
//! state, the per-step contact geometry, and the [`Scheme`] trait the two schemes implement.
//!
//! Vehicle DOFs are measured from static equilibrium on a rigid flat road and stored padded to
//! [`MAX_DOFS`] in fixed-size nalgebra types, so a step allocates nothing and the compiler can
//! unroll the small products. Tyre `t` carries vehicle DOF `y_t`; its dynamic force
//! `F_t = k_t (y_t - w_t) + c_t (y_t' - w_t')` (positive when the tyre unloads) with
//! `w_t = y_b(x_t) + r(x_t)` the deck plus road under it, so the downward force on the deck is
//! `P_t = W_t - F_t` (perfect contact, paper eqs. 7, 10, 11).

pub mod coupled;
pub mod lanes;
mod linalg;
pub mod staggered;
mod state;
mod system;

use nalgebra::{SMatrix, SVector};

pub use coupled::Coupled;
pub use lanes::{LaneRoad, LaneScratch, LaneState, MAX_LANES};
pub(crate) use linalg::mat_vec;
pub use staggered::Staggered;
pub use state::{Geometry, Loads, Scratch, State};
pub use system::{Sizes, System};

/// Most vehicle DOFs of any model (the tractor–semitrailer's 8).
pub const MAX_DOFS: usize = 8;
/// Most tyres of any model (the tractor–semitrailer's 5).
pub const MAX_TYRES: usize = 5;

/// A vehicle state vector, padded.
pub type VehicleVector = SVector<f64, MAX_DOFS>;
pub(crate) type Square = SMatrix<f64, MAX_DOFS, MAX_DOFS>;
pub(crate) type ByTyre = SMatrix<f64, MAX_DOFS, MAX_TYRES>;

/// A way of advancing vehicle and bridge by one Newmark step.
pub trait Scheme {
    /// Advances `state` from t to t + dt, with `geo` the geometry at t + dt.
    fn step(
        &self,
        sys: &System,
        loads: Loads<'_>,
        geo: &Geometry,
        state: &mut State,
        scratch: &mut Scratch,
    );
}
