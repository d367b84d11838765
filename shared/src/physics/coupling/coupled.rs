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
//! The step runs over `L` runs that share a speed (docs/physics.md §4.1); a lone run is one lane.
//! Runs at one speed have the same axle positions, the same mode shapes and slopes under each
//! tyre, and therefore the same contact matrix `I + T G + Q D Phi` at every step: only the road
//! under the tyres and the state differ. The matrix is assembled and eliminated once per step,
//! with one right-hand side per run. Every lane goes through exactly the floating-point
//! operations of a lone run, in the same order (every sum over modes and tyres entry by entry),
//! so each run's results are bit for bit those of the run alone.

// Lane loops index several arrays by the same lane and quantity: written as plain index loops they
// read like the arithmetic of one run, and vectorise over the lanes.
#![allow(clippy::needless_range_loop)]

use super::linalg::{mat_vec_lanes, padded, padded_inverse, solve_small_lanes};
use super::{ByTyre, Geometry, Loads, Scratch, Sizes, Square, State, Step, System, TyreRoad};
use super::{MAX_DOFS, MAX_TYRES};
use crate::vehicle::VehicleError;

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

impl Step for Coupled {
    #[inline(always)]
    fn step<const L: usize>(
        &self,
        n: Sizes,
        sys: &System,
        loads: Loads<'_>,
        geo: &Geometry,
        road: &TyreRoad<L>,
        st: &mut State<L>,
        sc: &mut Scratch<L>,
    ) {
        let nm = sys.newmark;
        let nb = n.modes;
        sys.bridge_predictor(n, loads, geo, st, sc);
        let mut v1 = [[0.0; L]; MAX_DOFS];
        let mut v2 = [[0.0; L]; MAX_DOFS];
        for d in 0..MAX_DOFS {
            for l in 0..L {
                v1[d][l] = st.u[d][l] * nm.a0 + st.ud[d][l] * nm.a2 + st.udd[d][l];
                v2[d][l] = st.u[d][l] * nm.a1 + st.ud[d][l];
            }
        }
        let x = mat_vec_lanes(&self.free_x, &v1);
        let y = mat_vec_lanes(&self.free_y, &v2);
        let mut ustar = [[0.0; L]; MAX_DOFS];
        for d in 0..MAX_DOFS {
            for l in 0..L {
                ustar[d][l] = x[d][l] + y[d][l];
            }
        }
        if n.tyres == 0 {
            sc.qnew.copy_from_slice(&sc.qw);
            sys.finish(n, loads, &ustar, st, sc);
            return;
        }
        let (kt, ct, tt) = (&sys.kt, &sys.ct, &self.contact_stiffness);
        // The contact terms of each mode, shared by every run.
        let (phi, dphi, flex) = (
            &geo.tyre_phi[..nb],
            &geo.tyre_dphi[..nb],
            &sys.modal_flexibility[..nb],
        );
        let (q_mode, c_mode, row_mode) = (
            &mut sc.q_mode[..nb],
            &mut sc.c_mode[..nb],
            &mut sc.row_mode[..nb],
        );
        let mut vc = [0.0; MAX_TYRES];
        for t in 0..MAX_TYRES {
            vc[t] = geo.speed * ct[t];
        }
        for j in 0..nb {
            // Formed in registers, then stored whole.
            let (mut qj, mut cj, mut rj) = ([0.0; MAX_TYRES], [0.0; MAX_TYRES], [0.0; MAX_TYRES]);
            for t in 0..MAX_TYRES {
                qj[t] = tt[t] * phi[j][t] + vc[t] * dphi[j][t];
                cj[t] = ct[t] * phi[j][t];
                rj[t] = qj[t] * flex[j];
            }
            (q_mode[j], c_mode[j], row_mode[j]) = (qj, cj, rj);
        }
        // Per tyre, per run: the right-hand side, its mode terms added mode after mode as the
        // arithmetic of one run adds them.
        let (hist, qw) = (&sc.hist[..nb], &sc.qw[..nb]);
        let mut b = [[0.0; L]; MAX_TYRES];
        for (t, b) in b.iter_mut().enumerate() {
            let dof = sys.tyre_dof[t];
            for l in 0..L {
                b[l] = tt[t] * ustar[dof][l]
                    - ct[t] * (nm.a1 * st.u[dof][l] + st.ud[dof][l])
                    - kt[t] * road.height[t][l]
                    - ct[t] * road.rate[t][l];
            }
            for j in 0..nb {
                let (cp, qj) = (c_mode[j][t], q_mode[j][t]);
                for l in 0..L {
                    b[l] += cp * hist[j][l] - qj * qw[j][l];
                }
            }
        }
        // The contact matrix, each entry summed mode after mode as the arithmetic of one run sums it.
        let mut a = self.contact_base;
        for (t, out) in a.iter_mut().enumerate() {
            // Summed in a copy of the row, which stays in registers.
            let mut row = *out;
            for j in 0..nb {
                let r = row_mode[j][t];
                for s in 0..MAX_TYRES {
                    row[s] += r * phi[j][s];
                }
            }
            *out = row;
        }
        solve_small_lanes(&mut a, &mut b);
        st.tyre_force = b;
        let z = mat_vec_lanes(&self.free_z, &b);
        let mut u_new = [[0.0; L]; MAX_DOFS];
        for d in 0..MAX_DOFS {
            for l in 0..L {
                u_new[d][l] = ustar[d][l] - z[d][l];
            }
        }
        let qnew = &mut sc.qnew[..nb];
        for j in 0..nb {
            let mut load = [0.0; L];
            for t in 0..MAX_TYRES {
                for l in 0..L {
                    load[l] += phi[j][t] * b[t][l];
                }
            }
            for l in 0..L {
                qnew[j][l] = qw[j][l] + flex[j] * load[l];
            }
        }
        sys.finish(n, loads, &u_new, st, sc);
    }
}
