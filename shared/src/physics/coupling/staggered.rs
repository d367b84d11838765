//! The staggered scheme (the paper's non-iterative procedure, after Liu et al.): the deck motion
//! of the last step, under the tyres' new positions, drives the vehicle step (whose effective
//! matrix with tyres is constant and inverted once); the resulting tyre forces drive the
//! decoupled modal steps. With `iterations > 1` the step is repeated with the new deck motion
//! until the tyre forces change by less than the tolerance (the paper's iterative variant),
//! whose fixed point is the coupled solution. Runs at one speed share the geometry of a step, but
//! each iterates its own number of passes: the lanes are stepped one after the other.

// Lane loops index several arrays by the same lane: written as plain index loops they read like
// the arithmetic of one run.
#![allow(clippy::needless_range_loop)]

use super::linalg::{mat_vec, padded, padded_inverse};
use super::{ByTyre, Geometry, Loads, Scratch, Sizes, Square, State, Step, System, TyreRoad};
use super::{VehicleVector, MAX_DOFS, MAX_TYRES};
use crate::vehicle::VehicleError;

/// The staggered scheme, with the matrices it prepared for one system.
#[derive(Debug, Clone)]
pub struct Staggered {
    /// Passes per step (1 = non-iterative).
    iterations: usize,
    /// Convergence threshold on the change of tyre forces (N).
    tolerance: f64,
    /// Vehicle effective matrix with tyres `A_f = K + a1 C + a0 M`: `A_f^-1 M`.
    full_x: Square,
    /// `A_f^-1 C`.
    full_y: Square,
    /// `A_f^-1 E` (E selects the tyre DOFs).
    full_z: ByTyre,
}

impl Staggered {
    /// Prepares the scheme for `sys` (its time step and vehicle), with `iterations` passes per
    /// step (1 = non-iterative) until the tyre forces change by at most `tolerance` (N); a
    /// vehicle whose effective matrix cannot be inverted is refused.
    pub fn new(sys: &System, iterations: usize, tolerance: f64) -> Result<Staggered, VehicleError> {
        let nm = sys.newmark;
        let v = &sys.vehicle;
        let a_full = padded_inverse(&(&v.stiffness + nm.a1 * &v.damping + nm.a0 * &v.mass)).ok_or(
            VehicleError::Singular {
                smallest: 0.0,
                largest: 0.0,
            },
        )?;
        Ok(Staggered {
            iterations,
            tolerance,
            full_x: a_full * padded(&v.mass),
            full_y: a_full * padded(&v.damping),
            full_z: sys.by_tyre(&a_full, &[1.0; MAX_TYRES]),
        })
    }
}

impl Step for Staggered {
    /// Steps each lane in turn, with the operations of the scheme on one run: the lanes share
    /// the geometry, but each iterates its own number of passes.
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
        sys.bridge_predictor(n, loads, geo, st, sc);
        let mut u_new = [[0.0; L]; MAX_DOFS];
        for l in 0..L {
            let lane = self.step_lane(n, sys, geo, road, l, st, sc);
            for d in 0..MAX_DOFS {
                u_new[d][l] = lane[d];
            }
        }
        sys.finish(n, loads, &u_new, st, sc);
    }
}

impl Staggered {
    /// The vehicle displacements at t + dt of lane `l`, its tyre forces (into `st`) and its modal
    /// displacements (into `sc.qnew`), after the bridge predictor.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn step_lane<const L: usize>(
        &self,
        n: Sizes,
        sys: &System,
        geo: &Geometry,
        road: &TyreRoad<L>,
        l: usize,
        st: &mut State<L>,
        sc: &mut Scratch<L>,
    ) -> VehicleVector {
        let nm = sys.newmark;
        let nb = n.modes;
        let lane = |v: &[[f64; L]; MAX_DOFS]| VehicleVector::from_fn(|d, _| v[d][l]);
        let (u, ud, udd) = (lane(&st.u), lane(&st.ud), lane(&st.udd));
        let v1 = u * nm.a0 + ud * nm.a2 + udd;
        let v2 = u * nm.a1 + ud;
        let base = mat_vec(&self.full_x, &v1) + mat_vec(&self.full_y, &v2);
        let tyres = sys.tyres;
        let (qest, qdest) = (&mut sc.q_estimate[..nb], &mut sc.qd_estimate[..nb]);
        let (qw, qnew) = (&sc.qw[..nb], &mut sc.qnew[..nb]);
        let (q_now, qd_now) = (&st.q[..nb], &st.qd[..nb]);
        // Deck motion estimate: the last step's, then each pass's result.
        for j in 0..nb {
            (qdest[j], qest[j]) = (qd_now[j][l], q_now[j][l]);
        }
        let mut tyre_force: [f64; MAX_TYRES] = std::array::from_fn(|t| st.tyre_force[t][l]);
        let mut u_new = base;
        let mut previous = [f64::INFINITY; MAX_TYRES];
        for pass in 0..self.iterations {
            let mut w = [0.0; MAX_TYRES];
            let mut wd = [0.0; MAX_TYRES];
            u_new = base;
            for t in 0..tyres {
                (w[t], wd[t]) = (road.height[t][l], road.rate[t][l]);
            }
            for (((p, dp), q), qd) in geo.tyre_phi[..nb]
                .iter()
                .zip(&geo.tyre_dphi[..nb])
                .zip(&*qest)
                .zip(&*qdest)
            {
                for t in 0..MAX_TYRES {
                    w[t] += p[t] * q;
                    wd[t] += p[t] * qd + geo.speed * dp[t] * q;
                }
            }
            for t in 0..tyres {
                u_new += self.full_z.column(t) * (sys.kt[t] * w[t] + sys.ct[t] * wd[t]);
            }
            let mut change: f64 = 0.0;
            for t in 0..tyres {
                let dof = sys.tyre_dof[t];
                let yd = nm.a1 * (u_new[dof] - u[dof]) - ud[dof];
                let f = sys.kt[t] * (u_new[dof] - w[t]) + sys.ct[t] * (yd - wd[t]);
                change = change.max((f - previous[t]).abs());
                previous[t] = f;
                tyre_force[t] = f;
            }
            for (j, (p, flex)) in geo.tyre_phi[..nb]
                .iter()
                .zip(&sys.modal_flexibility[..nb])
                .enumerate()
            {
                let mut load = 0.0;
                for t in 0..MAX_TYRES {
                    load += p[t] * tyre_force[t];
                }
                qnew[j][l] = qw[j][l] + flex * load;
            }
            if pass + 1 == self.iterations || change <= self.tolerance {
                break;
            }
            for j in 0..nb {
                qest[j] = qnew[j][l];
                qdest[j] = nm.a1 * (qnew[j][l] - q_now[j][l]) - qd_now[j][l];
            }
        }
        for t in 0..MAX_TYRES {
            st.tyre_force[t][l] = tyre_force[t];
        }
        u_new
    }
}
