//! The staggered scheme (the paper's non-iterative procedure, after Liu et al.): the deck motion
//! of the last step, under the tyres' new positions, drives the vehicle step (whose effective
//! matrix with tyres is constant and inverted once); the resulting tyre forces drive the
//! decoupled modal steps. With `iterations > 1` the step is repeated with the new deck motion
//! until the tyre forces change by less than the tolerance (the paper's iterative variant),
//! whose fixed point is the coupled solution.

use super::{mat_vec, Geometry, Loads, Scheme, Scratch, State, System, MAX_TYRES};

/// The staggered scheme.
#[derive(Debug, Clone, Copy)]
pub struct Staggered {
    /// Passes per step (1 = non-iterative).
    pub iterations: usize,
    /// Convergence threshold on the change of tyre forces (N).
    pub tolerance: f64,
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
        let base = mat_vec(&sys.full_x, &v1) + mat_vec(&sys.full_y, &v2);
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
                u_new += sys.full_z.column(t) * (sys.kt[t] * w[t] + sys.ct[t] * wd[t]);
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
