//! The prepared system: bridge modes, the vehicle and the Newmark constants for one time step,
//! and the parts of a step both schemes share (bridge predictor, modal loads, Newmark update,
//! initial state). What only one scheme needs — its effective matrices — each scheme prepares
//! from the system and owns ([`super::Coupled::new`], [`super::Staggered::new`]).

use super::linalg::{padded, padded_inverse, select_tyres};
use super::state::{Geometry, Loads, Scratch, State};
use super::{ByTyre, Square, VehicleVector, MAX_DOFS, MAX_TYRES};
use crate::physics::bridge::Bridge;
use crate::physics::newmark::Newmark;
use crate::physics::vehicle::{VehicleError, VehicleModel};
use nalgebra::DMatrix;

/// A system's sizes. The time loops take them as a value so that a caller can give constants for
/// a common system, in a copy of the loop in which every loop over modes, axles and tyres is
/// unrolled; the operations are the same.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sizes {
    /// Bridge modes.
    pub modes: usize,
    /// Axles.
    pub axles: usize,
    /// Tyres.
    pub tyres: usize,
}

impl Sizes {
    /// The paper's tractor–semitrailer (five axles, five tyres) on five bridge modes.
    pub const PAPER: Sizes = Sizes {
        modes: 5,
        axles: 5,
        tyres: 5,
    };
}

/// Everything about vehicle, bridge and time step that does not change during a run.
#[derive(Debug, Clone)]
pub struct System {
    /// Newmark constants.
    pub newmark: Newmark,
    /// Bridge modes.
    pub bridge: Bridge,
    /// The vehicle's matrices and axles.
    pub(crate) vehicle: VehicleModel,
    /// Per mode: `2 zeta_j omega_j` (1/s).
    pub modal_damping: Vec<f64>,
    /// Per mode: effective stiffness `omega_j^2 + a1 2 zeta_j omega_j + a0` (1/s²).
    pub modal_effective: Vec<f64>,
    /// Per mode: `1 / k_hat_j` (s²).
    pub modal_compliance: Vec<f64>,
    /// Per mode: `(2 / (mu L)) / k_hat_j` (s²/kg): modal displacement per newton at an antinode.
    pub modal_flexibility: Vec<f64>,
    /// Axle offsets behind the front (m).
    pub offsets: Vec<f64>,
    /// Static axle loads (N).
    pub weights: Vec<f64>,
    /// Vehicle DOFs.
    pub dofs: usize,
    /// Number of tyres.
    pub tyres: usize,
    /// Axle index of each tyre.
    pub tyre_axle: [usize; MAX_TYRES],
    /// Axles without a tyre (constant moving forces).
    pub loose_axles: Vec<usize>,
    /// DOF carried by each tyre.
    pub tyre_dof: [usize; MAX_TYRES],
    /// Tyre stiffness (N/m).
    pub kt: [f64; MAX_TYRES],
    /// Tyre damping (N s/m).
    pub ct: [f64; MAX_TYRES],
    /// Static response to road heights under the tyres: `K^-1 E K_t` (m per m).
    pub(crate) static_road: ByTyre,
    /// `M^-1` (1/kg).
    pub(crate) mass_inv: Square,
    /// Tyre-free stiffness `K_s` (N/m).
    pub(crate) stiffness_free: Square,
}

impl System {
    /// Prepares `vehicle` on `bridge` for time step `dt` (s); a vehicle whose matrices cannot be
    /// inverted (never one built by `VehicleModel::from_matrices`) is refused.
    pub fn new(bridge: &Bridge, vehicle: &VehicleModel, dt: f64) -> Result<Self, VehicleError> {
        let nm = Newmark::new(dt);
        let modal_damping: Vec<f64> = bridge
            .omega
            .iter()
            .zip(&bridge.zeta)
            .map(|(w, z)| 2.0 * z * w)
            .collect();
        let modal_effective: Vec<f64> = bridge
            .omega
            .iter()
            .zip(&modal_damping)
            .map(|(w, c)| w * w + nm.a1 * c + nm.a0)
            .collect();
        let modal_compliance: Vec<f64> = modal_effective.iter().map(|k| 1.0 / k).collect();
        let modal_flexibility = modal_compliance
            .iter()
            .map(|c| bridge.force_factor * c)
            .collect();
        let n = vehicle.dofs();
        let size = VehicleError::Size {
            dofs: n,
            tyres: vehicle.axles.iter().filter(|a| a.tyre.is_some()).count(),
        };
        if n > MAX_DOFS {
            return Err(size);
        }
        let mut tyres = 0;
        let mut tyre_axle = [0; MAX_TYRES];
        let mut tyre_dof = [0; MAX_TYRES];
        let mut kt = [0.0; MAX_TYRES];
        let mut ct = [0.0; MAX_TYRES];
        for (i, a) in vehicle.axles.iter().enumerate() {
            if let Some(t) = a.tyre {
                if tyres == MAX_TYRES || t.dof >= n {
                    return Err(size);
                }
                (tyre_axle[tyres], tyre_dof[tyres]) = (i, t.dof);
                (kt[tyres], ct[tyres]) = (t.stiffness, t.damping);
                tyres += 1;
            }
        }
        let sys_tyres = Tyres {
            count: tyres,
            dof: tyre_dof,
            kt,
            ct,
        };
        let (_, k_free) = sys_tyres.free_of(vehicle);
        let singular = || VehicleError::Singular {
            smallest: 0.0,
            largest: 0.0,
        };
        let k_inv = padded_inverse(&vehicle.stiffness).ok_or_else(singular)?;
        let mass_inv = padded_inverse(&vehicle.mass).ok_or(VehicleError::Mass)?;
        Ok(Self {
            newmark: nm,
            bridge: bridge.clone(),
            vehicle: vehicle.clone(),
            modal_damping,
            modal_effective,
            modal_compliance,
            modal_flexibility,
            offsets: vehicle.axles.iter().map(|a| a.offset).collect(),
            weights: vehicle.axles.iter().map(|a| a.static_load).collect(),
            dofs: n,
            tyres,
            tyre_axle,
            loose_axles: (0..vehicle.axles.len())
                .filter(|&i| vehicle.axles[i].tyre.is_none())
                .collect(),
            tyre_dof,
            kt,
            ct,
            static_road: select_tyres(&k_inv, &tyre_dof, &kt, tyres),
            mass_inv,
            stiffness_free: padded(&k_free),
        })
    }

    /// Number of bridge modes.
    pub fn modes(&self) -> usize {
        self.bridge.modes()
    }

    /// Number of axles.
    pub fn axles(&self) -> usize {
        self.offsets.len()
    }

    /// Modes, axles and tyres.
    pub fn sizes(&self) -> Sizes {
        Sizes {
            modes: self.modes(),
            axles: self.axles(),
            tyres: self.tyres,
        }
    }

    /// The vehicle's tyre-free damping and stiffness `C_s`, `K_s` (the tyre dampers and springs
    /// taken off their DOFs' diagonals), n x n.
    pub(crate) fn tyre_free(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        Tyres {
            count: self.tyres,
            dof: self.tyre_dof,
            kt: self.kt,
            ct: self.ct,
        }
        .free_of(&self.vehicle)
    }

    /// Column `t` of `a`, scaled by `scale[t]`, at the DOF each tyre carries: `a E` (or
    /// `a E K_t`), padded to [`MAX_TYRES`] columns.
    pub(crate) fn by_tyre(&self, a: &Square, scale: &[f64; MAX_TYRES]) -> ByTyre {
        select_tyres(a, &self.tyre_dof, scale, self.tyres)
    }
}

/// The tyres of a vehicle: how many, the DOF each carries, their springs and dampers.
struct Tyres {
    count: usize,
    dof: [usize; MAX_TYRES],
    kt: [f64; MAX_TYRES],
    ct: [f64; MAX_TYRES],
}

impl Tyres {
    /// `(C_s, K_s)`: the vehicle's damping and stiffness without the tyres.
    fn free_of(&self, vehicle: &VehicleModel) -> (DMatrix<f64>, DMatrix<f64>) {
        let mut c_free = vehicle.damping.clone();
        let mut k_free = vehicle.stiffness.clone();
        for t in 0..self.count {
            c_free[(self.dof[t], self.dof[t])] -= self.ct[t];
            k_free[(self.dof[t], self.dof[t])] -= self.kt[t];
        }
        (c_free, k_free)
    }
}

impl System {
    /// Bridge predictor: `q*_j = (a0 q + a2 q' + q'' + c_j (a1 q + q')) / k_hat_j`, the modal
    /// displacement at t + dt without new loads; and `q_W = q* - flex_j sum_i W_i phi_j(x_i)`.
    #[inline(always)]
    pub(crate) fn bridge_predictor(
        &self,
        loads: Loads<'_>,
        geo: &Geometry,
        st: &State,
        sc: &mut Scratch,
    ) {
        let nm = &self.newmark;
        for (((((q, qd), qdd), (hist, qstar)), qw), (c, k)) in
            st.q.iter()
                .zip(&st.qd)
                .zip(&st.qdd)
                .zip(sc.hist.iter_mut().zip(&mut sc.qstar))
                .zip(&mut sc.qw)
                .zip(self.modal_damping.iter().zip(&self.modal_compliance))
        {
            *hist = nm.a1 * q + qd;
            *qstar = (nm.a0 * q + nm.a2 * qd + qdd + c * *hist) * k;
            *qw = *qstar;
        }
        let flex = &self.modal_flexibility;
        self.modal_load(geo, loads.weights, |j, f| sc.qw[j] -= flex[j] * f);
    }

    /// Calls `apply(j, sum_i P_i phi_j(x_i))` for every mode, for downward axle forces `forces`.
    #[inline(always)]
    pub(crate) fn modal_load(
        &self,
        geo: &Geometry,
        forces: &[f64],
        mut apply: impl FnMut(usize, f64),
    ) {
        let nb = self.modes();
        let mut tyre_load = [0.0; MAX_TYRES];
        for t in 0..self.tyres {
            tyre_load[t] = forces[self.tyre_axle[t]];
        }
        for (j, p) in geo.tyre_phi.iter().enumerate() {
            let mut f = 0.0;
            for t in 0..MAX_TYRES {
                f += p[t] * tyre_load[t];
            }
            for &i in &self.loose_axles {
                f += geo.loose_phi[i * nb + j] * forces[i];
            }
            apply(j, f);
        }
    }

    /// Newmark update of the bridge to `sc.qnew`, and of the axle forces from the tyre forces.
    #[inline(always)]
    pub(crate) fn finish(
        &self,
        loads: Loads<'_>,
        u_new: VehicleVector,
        st: &mut State,
        sc: &Scratch,
    ) {
        let nm = &self.newmark;
        for (((q, qd), qdd), new) in
            st.q.iter_mut()
                .zip(&mut st.qd)
                .zip(&mut st.qdd)
                .zip(&sc.qnew)
        {
            let a = nm.acceleration(*new, *q, *qd, *qdd);
            *qd = nm.velocity(*qd, *qdd, a);
            *qdd = a;
            *q = *new;
        }
        // Padded DOFs stay zero: their rows of every matrix are zero.
        let a = (u_new - st.u) * nm.a0 - st.ud * nm.a2 - st.udd;
        st.ud += (st.udd + a) * (0.5 * nm.dt);
        st.udd = a;
        st.u = u_new;
        st.force.copy_from_slice(loads.weights);
        for t in 0..self.tyres {
            st.force[self.tyre_axle[t]] -= st.tyre_force[t];
        }
    }

    /// The state at t = 0: the vehicle at rest in static equilibrium on the road under its
    /// tyres, the deck at rest (docs/physics.md §4).
    pub fn initial_state(&self, loads: Loads<'_>, geo: &Geometry) -> State {
        let nb = self.modes();
        let mut u = VehicleVector::zeros();
        for t in 0..self.tyres {
            u += self.static_road.column(t) * geo.road[t];
        }
        let mut tyre_force = [0.0; MAX_TYRES];
        let mut ext = VehicleVector::zeros();
        for t in 0..self.tyres {
            // The deck is at rest and undeformed: only the road lies under the tyre.
            let w = geo.road[t];
            tyre_force[t] = self.kt[t] * (u[self.tyre_dof[t]] - w) - self.ct[t] * geo.road_rate[t];
            ext[self.tyre_dof[t]] -= tyre_force[t];
        }
        let udd = self.mass_inv * (ext - self.stiffness_free * u);
        let mut force = loads.weights.to_vec();
        for t in 0..self.tyres {
            force[self.tyre_axle[t]] -= tyre_force[t];
        }
        let mut qdd = vec![0.0; nb];
        self.modal_load(geo, &force, |j, f| qdd[j] = -self.bridge.force_factor * f);
        State {
            u,
            ud: VehicleVector::zeros(),
            udd,
            q: vec![0.0; nb],
            qd: vec![0.0; nb],
            qdd,
            force,
            tyre_force,
        }
    }
}
