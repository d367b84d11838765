//! The coupled scheme: vehicle and bridge modes advanced as one Newmark system per step.
//!
//! Only the contact terms vary in time, so the monolithic effective system is condensed exactly
//! onto the dynamic tyre forces `F` (at most 5 unknowns). With the tyre-free vehicle effective
//! matrix `A_s` (constant, inverted once) the tyre DOFs are `y = y* - G F` (`G = E^T A_s^-1 E`);
//! the decoupled modal equations give `q = q_W + D Phi F` (`D_j = (2/(mu L)) / k_hat_j`); and the
//! tyre law at t + dt, `F = k_t (y - w) + c_t (y' - w')` with `w = Phi^T q + r` and
//! `w' = Phi^T q' + v Phi'^T q + v r'` (the total time derivative under a moving tyre), becomes
//! `(I + T G + Q D Phi) F = T y* - c_t (a1 y_n + y'_n) - Q q_W - k_t r - c_t s`, with
//! `T = k_t + a1 c_t`, `Q = T Phi^T + v c_t Phi'^T` and `s = v r' - Phi^T (a1 q_n + q'_n)`.
//! This is the same solution as assembling and factoring the full `(n_v + n) x (n_v + n)`
//! effective matrix every step, for a fraction of the cost: `I + T G` is constant, and only the
//! rows of tyres on the deck get the `Q D Phi` term.
//!
//! The step itself is [`Coupled::step_lanes`] (`lanes.rs`): a lone run is a lane loop of one
//! lane, and runs at one speed share one matrix (docs/physics.md §4.1).

use super::linalg::{padded, padded_inverse};
use super::MAX_TYRES;
use super::{ByTyre, Square, System};
use crate::physics::vehicle::VehicleError;

/// The coupled (monolithic) Newmark scheme, with the matrices it prepared for one system.
#[derive(Debug, Clone)]
pub struct Coupled {
    /// Tyre-free vehicle effective matrix `A_s = K_s + a1 C_s + a0 M`: `A_s^-1 M`.
    pub(super) free_x: Square,
    /// `A_s^-1 C_s`.
    pub(super) free_y: Square,
    /// `A_s^-1 E` (E selects the tyre DOFs).
    pub(super) free_z: ByTyre,
    /// The constant part of the contact matrix, `I + T E^T A_s^-1 E` with `T = k_t + a1 c_t`;
    /// padding tyres get an identity row, so a fixed 5 x 5 solve gives them F = 0.
    pub(super) contact_base: [[f64; MAX_TYRES]; MAX_TYRES],
    /// `T = k_t + a1 c_t` per tyre (N/m).
    pub(super) contact_stiffness: [f64; MAX_TYRES],
}

impl Coupled {
    /// Prepares the scheme for `sys` (its time step and vehicle); a vehicle whose tyre-free
    /// effective matrix cannot be inverted is refused.
    pub fn new(sys: &System) -> Result<Coupled, VehicleError> {
        let nm = sys.newmark;
        let m = &sys.vehicle.mass;
        let (c_free, k_free) = sys.tyre_free();
        let a_free = padded_inverse(&(&k_free + nm.a1 * &c_free + nm.a0 * m)).ok_or(
            VehicleError::Singular {
                smallest: 0.0,
                largest: 0.0,
            },
        )?;
        let free_z = sys.by_tyre(&a_free, &[1.0; MAX_TYRES]);
        let mut contact_stiffness = [0.0; MAX_TYRES];
        let mut contact_base = [[0.0; MAX_TYRES]; MAX_TYRES];
        for (t, row) in contact_base.iter_mut().enumerate().skip(sys.tyres) {
            row[t] = 1.0;
        }
        for t in 0..sys.tyres {
            contact_stiffness[t] = sys.kt[t] + nm.a1 * sys.ct[t];
            for s in 0..sys.tyres {
                contact_base[t][s] = contact_stiffness[t] * free_z[(sys.tyre_dof[t], s)];
            }
            contact_base[t][t] += 1.0;
        }
        Ok(Coupled {
            free_x: a_free * padded(m),
            free_y: a_free * padded(&c_free),
            free_z,
            contact_base,
            contact_stiffness,
        })
    }
}
