//! Vehicle models (docs/physics.md §2): each supplies constant `M, C, K` (tyres included, as
//! Lagrange's equations give them on a rigid flat road), its axles, and its generalised gravity
//! loads. The coupling code is generic over [`VehicleModel`]; no solver knows a vehicle by name.

mod moving_forces;
mod quarter_car;
mod sprung_mass;
mod tractor_semitrailer;

pub use moving_forces::MovingForces;
pub use quarter_car::QuarterCar;
pub use sprung_mass::SprungMass;
pub use tractor_semitrailer::TractorSemitrailer;

use nalgebra::{DMatrix, DVector};

/// Gravitational acceleration (m/s²), as in the paper's reference codes (40 t gives 392.4 kN).
pub const GRAVITY: f64 = 9.81;

/// A vehicle kind that can describe itself as a [`VehicleModel`].
pub trait Vehicle {
    /// The constant matrices, axles and static loads of this vehicle, or why its parameters do
    /// not make a vehicle that stands on its tyres.
    fn model(&self) -> Result<VehicleModel, VehicleError>;
}

/// Parameters that do not make a vehicle standing on its tyres.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VehicleError {
    /// The mass matrix is not positive definite.
    #[error("the mass matrix is not positive definite: every mass and inertia must be positive")]
    Mass,
    /// The stiffness matrix is (numerically) singular: some motion of the bodies meets no
    /// spring, so the static position under gravity is undetermined.
    #[error(
        "the stiffness matrix is singular (smallest eigenvalue {smallest:e} against {largest:e}):          some motion of the bodies meets no spring; place the axles of each body apart and give          every spring a stiffness"
    )]
    Singular {
        /// Smallest eigenvalue of `K` (SI per DOF).
        smallest: f64,
        /// Largest eigenvalue of `K`.
        largest: f64,
    },
    /// More DOFs or tyres than the coupling's fixed-size storage holds.
    #[error("the vehicle has {dofs} DOFs and {tyres} tyres; at most 8 and 5 are supported")]
    Size {
        /// Its DOFs.
        dofs: usize,
        /// Its tyres.
        tyres: usize,
    },
    /// Some axle would not carry a positive static load.
    #[error(
        "axle {axle} would carry a static load of {load} N; every axle must carry a positive          load: place the axles around the centres of gravity"
    )]
    Unloaded {
        /// The axle (0-based, front first).
        axle: usize,
        /// Its static load (N).
        load: f64,
    },
}

/// Smallest eigenvalue of a regular stiffness matrix relative to its largest: below it, the
/// static solution is dominated by round-off.
const REGULAR: f64 = 1e-12;

/// The tyre under one axle: a spring and a damper between a vehicle DOF and the road surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tyre {
    /// Tyre stiffness `k_t` (N/m).
    pub stiffness: f64,
    /// Tyre damping `c_t` (N s/m).
    pub damping: f64,
    /// Index of the vehicle DOF the tyre carries.
    pub dof: usize,
}

/// One axle of a vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axle {
    /// Distance behind the front of the vehicle (m).
    pub offset: f64,
    /// Static downward load on a rigid flat road (N).
    pub static_load: f64,
    /// The tyre, or `None` for a constant moving force.
    pub tyre: Option<Tyre>,
}

/// A linear vehicle, measured from static equilibrium on a rigid flat road.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleModel {
    /// A short name for each DOF (`y_T`, `theta_S`, `y_1`, ...).
    pub dof_names: Vec<String>,
    /// Mass matrix `M` (kg, kg m² on rotations).
    pub mass: DMatrix<f64>,
    /// Damping matrix `C` including the tyre dampers (N s/m, SI per DOF).
    pub damping: DMatrix<f64>,
    /// Stiffness matrix `K` including the tyre springs (N/m, SI per DOF).
    pub stiffness: DMatrix<f64>,
    /// The axles, front first.
    pub axles: Vec<Axle>,
}

impl VehicleModel {
    /// Number of DOFs.
    pub fn dofs(&self) -> usize {
        self.mass.nrows()
    }

    /// Builds a model whose tyre loads follow from `K q_s = -g m_g` (rigid flat road), with
    /// `gravity_masses` the generalised gravity vector divided by `g` (kg, kg m).
    fn from_matrices(
        dof_names: &[&str],
        mass: DMatrix<f64>,
        damping: DMatrix<f64>,
        stiffness: DMatrix<f64>,
        gravity_masses: &[f64],
        axles: &[(f64, Tyre)],
    ) -> Result<Self, VehicleError> {
        if mass.clone().cholesky().is_none() {
            return Err(VehicleError::Mass);
        }
        let eigen = stiffness.clone().symmetric_eigenvalues();
        let smallest = eigen.iter().cloned().fold(f64::INFINITY, f64::min);
        let largest = eigen.iter().cloned().fold(0.0, f64::max);
        let singular = VehicleError::Singular { smallest, largest };
        if smallest.is_nan() || smallest <= REGULAR * largest {
            return Err(singular);
        }
        let g = -GRAVITY * DVector::from_column_slice(gravity_masses);
        let qs = stiffness.clone().lu().solve(&g).ok_or(singular)?;
        let model = Self {
            dof_names: dof_names.iter().map(|s| s.to_string()).collect(),
            mass,
            damping,
            stiffness,
            axles: axles
                .iter()
                .map(|&(offset, tyre)| Axle {
                    offset,
                    static_load: -tyre.stiffness * qs[tyre.dof],
                    tyre: Some(tyre),
                })
                .collect(),
        };
        for (axle, a) in model.axles.iter().enumerate() {
            if !(a.static_load > 0.0 && a.static_load.is_finite()) {
                return Err(VehicleError::Unloaded {
                    axle,
                    load: a.static_load,
                });
            }
        }
        Ok(model)
    }

    /// Total static load (N).
    pub fn weight(&self) -> f64 {
        self.axles.iter().map(|a| a.static_load).sum()
    }
}
