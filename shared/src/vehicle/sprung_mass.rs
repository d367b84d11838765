//! One mass on a spring and damper that touch the deck: the classic benchmark vehicle.

use super::{Tyre, Vehicle, VehicleError, VehicleModel};
use nalgebra::DMatrix;

/// A single-DOF sprung mass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SprungMass {
    /// Mass (kg).
    pub mass: f64,
    /// Spring stiffness (N/m).
    pub stiffness: f64,
    /// Damping (N s/m).
    pub damping: f64,
}

impl Vehicle for SprungMass {
    fn model(&self) -> Result<VehicleModel, VehicleError> {
        let tyre = Tyre {
            stiffness: self.stiffness,
            damping: self.damping,
            dof: 0,
        };
        VehicleModel::from_matrices(
            &["y"],
            DMatrix::from_element(1, 1, self.mass),
            DMatrix::from_element(1, 1, self.damping),
            DMatrix::from_element(1, 1, self.stiffness),
            &[self.mass],
            &[(0.0, tyre)],
        )
    }
}
