//! The prepared system: bridge modes, the vehicle and the Newmark constants for one time step,
//! and the parts of a step both schemes share (bridge predictor, modal loads, Newmark update,
//! initial state), each over `L` runs at one speed. What only one scheme needs — its effective
//! matrices — each scheme prepares from the system and owns ([`super::Coupled::new`],
//! [`super::Staggered::new`]).

// Lane loops index several arrays by the same lane: written as plain index loops they read like
// the arithmetic of one run, and vectorise over the lanes.
#![allow(clippy::needless_range_loop)]

use super::linalg::{padded, padded_inverse, select_tyres};
use super::state::{Geometry, Loads, Scratch, State, TyreRoad};
use super::{ByTyre, Square, VehicleVector, MAX_DOFS, MAX_TYRES};
use crate::physics::bridge::Bridge;
use crate::physics::newmark::Newmark;
use crate::vehicle::{VehicleError, VehicleModel};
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
    /// Per mode: `1 / k_hat_j` (s²).
    pub modal_compliance: Vec<f64>,
    /// Per mode: `(2 / (mu L)) / k_hat_j` (s²/kg): modal displacement per newton at an antinode.
    pub modal_flexibility: Vec<f64>,
    /// Axle offsets behind the front (m).
    pub offsets: Vec<f64>,
    /// Static axle loads (N).
    pub weights: Vec<f64>,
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
        // Per mode: effective stiffness `omega_j^2 + a1 2 zeta_j omega_j + a0` (1/s²).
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
            modal_compliance,
            modal_flexibility,
            offsets: vehicle.axles.iter().map(|a| a.offset).collect(),
            weights: vehicle.axles.iter().map(|a| a.static_load).collect(),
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

    /// Bridge predictor of every lane, of a system of sizes `n`: `q*_j = (a0 q + a2 q' + q'' +
    /// c_j (a1 q + q')) / k_hat_j`, the modal displacement at t + dt without new loads, and
    /// `q_W = q* - flex_j sum_i W_i phi_j(x_i)`; the static loads' modal share is computed once,
    /// as every run has the same axles at the same places.
    #[inline(always)]
    pub(super) fn bridge_predictor<const L: usize>(
        &self,
        n: Sizes,
        loads: Loads<'_>,
        geo: &Geometry,
        st: &State<L>,
        sc: &mut Scratch<L>,
    ) {
        let (nm, nb) = (&self.newmark, n.modes);
        let flex = &self.modal_flexibility[..nb];
        let weight_load = &mut sc.weight_load[..nb];
        self.modal_load(geo, loads.weights, |j, f| weight_load[j] = flex[j] * f);
        let (c, k) = (&self.modal_damping[..nb], &self.modal_compliance[..nb]);
        let (q, qd, qdd) = (&st.q[..nb], &st.qd[..nb], &st.qdd[..nb]);
        let (hist, qw) = (&mut sc.hist[..nb], &mut sc.qw[..nb]);
        for j in 0..nb {
            for l in 0..L {
                hist[j][l] = nm.a1 * q[j][l] + qd[j][l];
                let qstar =
                    (nm.a0 * q[j][l] + nm.a2 * qd[j][l] + qdd[j][l] + c[j] * hist[j][l]) * k[j];
                qw[j][l] = qstar - weight_load[j];
            }
        }
    }

    /// Newmark update of every lane, of a system of sizes `n`: the bridge to `sc.qnew`, the
    /// vehicle to `u_new`, and the axle forces from the tyre forces.
    #[inline(always)]
    pub(super) fn finish<const L: usize>(
        &self,
        n: Sizes,
        loads: Loads<'_>,
        u_new: &[[f64; L]; MAX_DOFS],
        st: &mut State<L>,
        sc: &Scratch<L>,
    ) {
        let (nm, nb) = (&self.newmark, n.modes);
        let (q, qd, qdd) = (&mut st.q[..nb], &mut st.qd[..nb], &mut st.qdd[..nb]);
        let new = &sc.qnew[..nb];
        for j in 0..nb {
            for l in 0..L {
                let a = nm.acceleration(new[j][l], q[j][l], qd[j][l], qdd[j][l]);
                qd[j][l] = nm.velocity(qd[j][l], qdd[j][l], a);
                qdd[j][l] = a;
                q[j][l] = new[j][l];
            }
        }
        // Padded DOFs stay zero: their rows of every matrix are zero.
        let half_dt = 0.5 * nm.dt;
        for d in 0..MAX_DOFS {
            for l in 0..L {
                let a = (u_new[d][l] - st.u[d][l]) * nm.a0 - st.ud[d][l] * nm.a2 - st.udd[d][l];
                st.ud[d][l] += (st.udd[d][l] + a) * half_dt;
                st.udd[d][l] = a;
                st.u[d][l] = u_new[d][l];
            }
        }
        for (force, &w) in st.force[..n.axles]
            .iter_mut()
            .zip(&loads.weights[..n.axles])
        {
            *force = [w; L];
        }
        for t in 0..n.tyres {
            let force = &mut st.force[self.tyre_axle[t]];
            for l in 0..L {
                force[l] -= st.tyre_force[t][l];
            }
        }
    }

    /// The states at t = 0 of `L` runs over the roads `road` under their tyres: each vehicle at
    /// rest in static equilibrium on its road, the deck at rest (docs/physics.md §4). Kept out of
    /// the time loop it starts, whose unrolling LLVM would otherwise trim.
    #[inline(never)]
    pub(crate) fn initial_state<const L: usize>(
        &self,
        loads: Loads<'_>,
        geo: &Geometry,
        road: &TyreRoad<L>,
    ) -> State<L> {
        let nb = self.modes();
        let mut st = State {
            u: [[0.0; L]; MAX_DOFS],
            ud: [[0.0; L]; MAX_DOFS],
            udd: [[0.0; L]; MAX_DOFS],
            q: vec![[0.0; L]; nb],
            qd: vec![[0.0; L]; nb],
            qdd: vec![[0.0; L]; nb],
            tyre_force: [[0.0; L]; MAX_TYRES],
            force: vec![[0.0; L]; self.axles()],
        };
        for l in 0..L {
            let mut u = VehicleVector::zeros();
            for t in 0..self.tyres {
                u += self.static_road.column(t) * road.height[t][l];
            }
            let mut tyre_force = [0.0; MAX_TYRES];
            let mut ext = VehicleVector::zeros();
            for t in 0..self.tyres {
                // The deck is at rest and undeformed: only the road lies under the tyre.
                let w = road.height[t][l];
                tyre_force[t] =
                    self.kt[t] * (u[self.tyre_dof[t]] - w) - self.ct[t] * road.rate[t][l];
                ext[self.tyre_dof[t]] -= tyre_force[t];
            }
            let udd = self.mass_inv * (ext - self.stiffness_free * u);
            let mut force = loads.weights.to_vec();
            for t in 0..self.tyres {
                force[self.tyre_axle[t]] -= tyre_force[t];
            }
            let qdd = &mut st.qdd;
            self.modal_load(geo, &force, |j, f| {
                qdd[j][l] = -self.bridge.force_factor * f
            });
            for d in 0..MAX_DOFS {
                (st.u[d][l], st.udd[d][l]) = (u[d], udd[d]);
            }
            for t in 0..MAX_TYRES {
                st.tyre_force[t][l] = tyre_force[t];
            }
            for (i, f) in force.iter().enumerate() {
                st.force[i][l] = *f;
            }
        }
        st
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
