//! Constant axle loads with no dynamics: the paper's "moving weight solution".

use super::{Axle, Vehicle, VehicleError, VehicleModel};
use nalgebra::DMatrix;

/// A set of constant downward forces travelling together.
#[derive(Debug, Clone, PartialEq)]
pub struct MovingForces {
    /// `(load N, offset m behind the front)` per axle.
    pub axles: Vec<(f64, f64)>,
}

impl Vehicle for MovingForces {
    fn model(&self) -> Result<VehicleModel, VehicleError> {
        Ok(self.forces_model())
    }
}

impl MovingForces {
    /// The model of constant moving forces: no DOF, so nothing can be singular.
    pub fn forces_model(&self) -> VehicleModel {
        VehicleModel {
            dof_names: Vec::new(),
            mass: DMatrix::zeros(0, 0),
            damping: DMatrix::zeros(0, 0),
            stiffness: DMatrix::zeros(0, 0),
            axles: self
                .axles
                .iter()
                .map(|&(load, offset)| Axle {
                    offset,
                    static_load: load,
                    tyre: None,
                })
                .collect(),
        }
    }
}
