//! Constant axle loads with no dynamics: the paper's "moving weight solution".

use super::{Axle, Vehicle, VehicleModel};
use crate::scenario::MovingForcesSpec;
use nalgebra::DMatrix;

/// A set of constant downward forces travelling together.
#[derive(Debug, Clone, PartialEq)]
pub struct MovingForces {
    /// `(load N, offset m behind the front)` per axle.
    pub axles: Vec<(f64, f64)>,
}

impl From<&MovingForcesSpec> for MovingForces {
    fn from(s: &MovingForcesSpec) -> Self {
        Self {
            axles: s.axles.iter().map(|a| (a.load, a.offset)).collect(),
        }
    }
}

impl Vehicle for MovingForces {
    fn model(&self) -> VehicleModel {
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
