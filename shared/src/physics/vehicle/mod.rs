//! Vehicle models (physics.md §2): each supplies constant `M, C, K` (tyres included, as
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

use crate::scenario::{CustomVehicle, VehiclePreset, VehicleSpec};
use nalgebra::{DMatrix, DVector};

/// Gravitational acceleration (m/s²), as in the paper's reference codes (40 t gives 392.4 kN).
pub const GRAVITY: f64 = 9.81;

/// A vehicle kind that can describe itself as a [`VehicleModel`].
pub trait Vehicle {
    /// The constant matrices, axles and static loads of this vehicle.
    fn model(&self) -> VehicleModel;
}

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
    ) -> Self {
        let g = -GRAVITY * DVector::from_column_slice(gravity_masses);
        let qs = stiffness
            .clone()
            .lu()
            .solve(&g)
            .expect("a vehicle on its tyres has a regular stiffness matrix");
        Self {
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
        }
    }

    /// Length from the front axle to the last (m).
    pub fn length(&self) -> f64 {
        self.axles.iter().map(|a| a.offset).fold(0.0, f64::max)
    }

    /// Total static load (N).
    pub fn weight(&self) -> f64 {
        self.axles.iter().map(|a| a.static_load).sum()
    }
}

impl VehicleSpec {
    /// The model of this scenario vehicle.
    pub fn model(&self) -> VehicleModel {
        match self {
            VehicleSpec::Preset(p) => match p.preset {
                VehiclePreset::PaperTable2 => TractorSemitrailer::paper_table2().model(),
                VehiclePreset::TractorSemitrailer5axle => TractorSemitrailer::published().model(),
            },
            VehicleSpec::Custom(c) => match c {
                CustomVehicle::MovingForces(m) => MovingForces::from(m).model(),
                CustomVehicle::SprungMass(s) => SprungMass::from(s).model(),
                CustomVehicle::QuarterCar(q) => QuarterCar::from(q).model(),
                CustomVehicle::TractorSemitrailer(t) => TractorSemitrailer::from(t).model(),
            },
        }
    }

    /// A caveat to show with this vehicle's results, if any.
    pub fn note(&self) -> Option<&'static str> {
        match self {
            VehicleSpec::Preset(p) if p.preset == VehiclePreset::PaperTable2 => Some(
                "paper_table2: the trailer pitch inertia 31 730 kg m^2 is a fit that reproduces \
                 the paper's Table II eigenfrequencies, not a published number (the published set \
                 tractor_semitrailer_5axle has 16 302 kg m^2)",
            ),
            _ => None,
        }
    }
}
