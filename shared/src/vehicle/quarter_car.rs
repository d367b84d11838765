//! Quarter car: sprung mass on a suspension over an unsprung mass on a tyre (the paper's 2-DOF
//! vehicle of Fig. 3). DOFs `[y_s, y_u]`, upward from static equilibrium.

use super::{Tyre, Vehicle, VehicleError, VehicleModel};
use nalgebra::DMatrix;

/// A 2-DOF quarter car.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuarterCar {
    /// Sprung mass (kg).
    pub sprung_mass: f64,
    /// Unsprung mass (kg).
    pub unsprung_mass: f64,
    /// Suspension stiffness (N/m).
    pub suspension_stiffness: f64,
    /// Suspension damping (N s/m).
    pub suspension_damping: f64,
    /// Tyre stiffness (N/m).
    pub tyre_stiffness: f64,
    /// Tyre damping (N s/m).
    pub tyre_damping: f64,
}

impl Vehicle for QuarterCar {
    fn model(&self) -> Result<VehicleModel, VehicleError> {
        let pair = |s: f64, t: f64| DMatrix::from_row_slice(2, 2, &[s, -s, -s, s + t]);
        let tyre = Tyre {
            stiffness: self.tyre_stiffness,
            damping: self.tyre_damping,
            dof: 1,
        };
        VehicleModel::from_matrices(
            &["y_s", "y_u"],
            DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![
                self.sprung_mass,
                self.unsprung_mass,
            ])),
            pair(self.suspension_damping, self.tyre_damping),
            pair(self.suspension_stiffness, self.tyre_stiffness),
            &[self.sprung_mass, self.unsprung_mass],
            &[(0.0, tyre)],
        )
    }
}
