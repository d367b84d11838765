//! The staggered scheme (the paper's non-iterative procedure, after Liu et al.): the deck motion
//! of the last step, under the tyres' new positions, drives the vehicle step (whose effective
//! matrix with tyres is constant and inverted once); the resulting tyre forces drive the
//! decoupled modal steps. With `iterations > 1` the step is repeated with the new deck motion
//! until the tyre forces change by less than the tolerance (the paper's iterative variant),
//! whose fixed point is the coupled solution.

use super::linalg::{padded, padded_inverse};
use super::{mat_vec, ByTyre, Geometry, Loads, Scheme, Scratch, Square, State, System, MAX_TYRES};
use crate::physics::vehicle::VehicleError;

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

impl Scheme for Staggered {
    #[inline(always)]
    fn step(
        &self,
        sys: &System,
        loads: Loads<'_>,
        geo: &Geometry,
        st: &mut State,
        sc: &mut Scratch,
    ) {
        let nm = sys.newmark;
        sys.bridge_predictor(loads, geo, st, sc);
        let v1 = st.u * nm.a0 + st.ud * nm.a2 + st.udd;
        let v2 = st.u * nm.a1 + st.ud;
        let base = mat_vec(&self.full_x, &v1) + mat_vec(&self.full_y, &v2);
        let n = sys.tyres;
        // Deck motion estimate: the last step's, then each pass's result.
        sc.qdnew.copy_from_slice(&st.qd);
        sc.qest.copy_from_slice(&st.q);
        let mut u_new = base;
        let mut previous = [f64::INFINITY; MAX_TYRES];
        for pass in 0..self.iterations {
            let q = &sc.qest;
            let mut w = [0.0; MAX_TYRES];
            let mut wd = [0.0; MAX_TYRES];
            u_new = base;
            w[..n].copy_from_slice(&geo.road[..n]);
            wd[..n].copy_from_slice(&geo.road_rate[..n]);
            for (((p, dp), q), qd) in geo
                .tyre_phi
                .iter()
                .zip(&geo.tyre_dphi)
                .zip(q)
                .zip(&sc.qdnew)
            {
                for t in 0..MAX_TYRES {
                    w[t] += p[t] * q;
                    wd[t] += p[t] * qd + geo.speed * dp[t] * q;
                }
            }
            for t in 0..n {
                u_new += self.full_z.column(t) * (sys.kt[t] * w[t] + sys.ct[t] * wd[t]);
            }
            let mut change: f64 = 0.0;
            sc.qnew.copy_from_slice(&sc.qw);
            for t in 0..n {
                let dof = sys.tyre_dof[t];
                let yd = nm.a1 * (u_new[dof] - st.u[dof]) - st.ud[dof];
                let f = sys.kt[t] * (u_new[dof] - w[t]) + sys.ct[t] * (yd - wd[t]);
                change = change.max((f - previous[t]).abs());
                previous[t] = f;
                st.tyre_force[t] = f;
            }
            let f = &st.tyre_force;
            for ((q, p), flex) in sc
                .qnew
                .iter_mut()
                .zip(&geo.tyre_phi)
                .zip(&sys.modal_flexibility)
            {
                let mut load = 0.0;
                for t in 0..MAX_TYRES {
                    load += p[t] * f[t];
                }
                *q += flex * load;
            }
            if pass + 1 == self.iterations || change <= self.tolerance {
                break;
            }
            sc.qest.copy_from_slice(&sc.qnew);
            for (((qd_new, q_new), q), qd) in
                sc.qdnew.iter_mut().zip(&sc.qnew).zip(&st.q).zip(&st.qd)
            {
                *qd_new = nm.a1 * (q_new - q) - qd;
            }
        }
        sys.finish(loads, u_new, st, sc);
    }
}
