//! Coupling of vehicle and bridge in time (docs/physics.md §4): the shared system description,
//! the states of the runs at one speed stepped together (§4.1), the per-step contact geometry, and
//! the [`Scheme`] that advances them, coupled or staggered, each a [`Step`].
//!
//! Vehicle DOFs are measured from static equilibrium on a rigid flat road and stored padded to
//! [`MAX_DOFS`] in fixed-size arrays, so a step allocates nothing and the compiler can unroll the
//! small products. Tyre `t` carries vehicle DOF `y_t`; its dynamic force
//! `F_t = k_t (y_t - w_t) + c_t (y_t' - w_t')` (positive when the tyre unloads) with
//! `w_t = y_b(x_t) + r(x_t)` the deck plus road under it, so the downward force on the deck is
//! `P_t = W_t - F_t` (perfect contact, paper eqs. 7, 10, 11).

mod coupled;
mod linalg;
mod staggered;
mod state;
mod system;

use crate::vehicle::VehicleError;
use nalgebra::{SMatrix, SVector};

pub use coupled::Coupled;
pub use staggered::Staggered;
pub use state::{Geometry, Loads, Scratch, State, TyreRoad, MAX_LANES};
pub use system::{Sizes, System};

/// Most vehicle DOFs of any model (the tractor–semitrailer's 8).
pub const MAX_DOFS: usize = 8;
/// Most tyres of any model (the tractor–semitrailer's 5).
pub const MAX_TYRES: usize = 5;

/// A vehicle state vector, padded.
pub type VehicleVector = SVector<f64, MAX_DOFS>;
pub(crate) type Square = SMatrix<f64, MAX_DOFS, MAX_DOFS>;
pub(crate) type ByTyre = SMatrix<f64, MAX_DOFS, MAX_TYRES>;

/// The scenario's coupling scheme ([`crate::scenario::Scheme`]) prepared for one system, with
/// the effective matrices it needs. Boxed: the matrices are kilobytes, and live once per
/// simulator.
#[derive(Debug, Clone)]
pub enum Scheme {
    /// Vehicle and bridge solved as one system per step.
    Coupled(Box<Coupled>),
    /// The deck motion of the last step drives the vehicle, iterated or not.
    Staggered(Box<Staggered>),
}

impl Scheme {
    /// Prepares the scenario's scheme `spec` for `system`; a vehicle whose effective matrix
    /// cannot be inverted is refused.
    pub fn prepare(spec: crate::scenario::Scheme, system: &System) -> Result<Scheme, VehicleError> {
        Ok(match spec {
            crate::scenario::Scheme::Coupled => Scheme::Coupled(Box::new(Coupled::new(system)?)),
            crate::scenario::Scheme::Staggered {
                iterations,
                tolerance,
            } => Scheme::Staggered(Box::new(Staggered::new(
                system,
                iterations,
                tolerance * system.weights.iter().cloned().fold(0.0, f64::max),
            )?)),
        })
    }
}

/// One Newmark step of `L` runs at one speed, as each scheme takes it.
pub trait Step {
    /// Advances the runs' states `st` from t to t + dt: `geo` is their shared geometry at
    /// t + dt, `road` the road under each run's tyres then; `n` is the system's sizes, which a
    /// caller may give as constants ([`Sizes`]).
    #[allow(clippy::too_many_arguments)]
    fn step<const L: usize>(
        &self,
        n: Sizes,
        sys: &System,
        loads: Loads<'_>,
        geo: &Geometry,
        road: &TyreRoad<L>,
        st: &mut State<L>,
        sc: &mut Scratch<L>,
    );
}
