//! The staggered scheme (the paper's non-iterative procedure, after Liu et al.): the deck motion
//! of the last step, under the tyres' new positions, drives the vehicle step (whose effective
//! matrix with tyres is constant and inverted once); the resulting tyre forces drive the
//! decoupled modal steps. With `iterations > 1` the step is repeated with the new deck motion
//! until the tyre forces change by less than the tolerance (the paper's iterative variant),
//! whose fixed point is the coupled solution.

use super::{Geometry, Loads, Scheme, Scratch, State, System, MAX_TYRES};

/// The staggered scheme.
#[derive(Debug, Clone, Copy)]
pub struct Staggered {
    /// Passes per step (1 = non-iterative).
    pub iterations: usize,
    /// Convergence threshold on the change of tyre forces (N).
    pub tolerance: f64,
}

impl Scheme for Staggered {
    fn step(
        &self,
        sys: &System,
        loads: Loads<'_>,
        geo: &Geometry,
        st: &mut State,
        sc: &mut Scratch,
    ) {
        let nm = sys.newmark;
        let nb = sys.modes();
        sys.bridge_predictor(loads, geo, st, sc);
        let v1 = st.u * nm.a0 + st.ud * nm.a2 + st.udd;
        let v2 = st.u * nm.a1 + st.ud;
        let base = sys.full_x * v1 + sys.full_y * v2;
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
            for t in 0..n {
                let i = sys.tyre_axle[t];
                w[t] = geo.road[t];
                wd[t] = geo.road_rate[t];
                if geo.on[i] {
                    let phi = &geo.phi[i * nb..(i + 1) * nb];
                    let dphi = &geo.dphi[i * nb..(i + 1) * nb];
                    for j in 0..nb {
                        w[t] += phi[j] * q[j];
                        wd[t] += phi[j] * sc.qdnew[j] + geo.speed * dphi[j] * q[j];
                    }
                }
                u_new += sys.full_z.column(t) * (sys.kt[t] * w[t] + sys.ct[t] * wd[t]);
            }
            let mut change: f64 = 0.0;
            sc.qnew.copy_from_slice(&sc.qw);
            for t in 0..n {
                let (i, dof) = (sys.tyre_axle[t], sys.tyre_dof[t]);
                let yd = nm.a1 * (u_new[dof] - st.u[dof]) - st.ud[dof];
                let f = sys.kt[t] * (u_new[dof] - w[t]) + sys.ct[t] * (yd - wd[t]);
                change = change.max((f - previous[t]).abs());
                previous[t] = f;
                st.tyre_force[t] = f;
                if geo.on[i] {
                    let phi = &geo.phi[i * nb..(i + 1) * nb];
                    for j in 0..nb {
                        sc.qnew[j] += sys.modal_flexibility[j] * phi[j] * f;
                    }
                }
            }
            if pass + 1 == self.iterations || change <= self.tolerance {
                break;
            }
            sc.qest.copy_from_slice(&sc.qnew);
            for j in 0..nb {
                sc.qdnew[j] = nm.a1 * (sc.qnew[j] - st.q[j]) - st.qd[j];
            }
        }
        sys.finish(loads, u_new, st, sc);
    }
}
