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
//! effective matrix every step, for a fraction of the cost.

use super::{solve_small, Geometry, Loads, Scheme, Scratch, State, System, MAX_TYRES};

/// The coupled (monolithic) Newmark scheme.
#[derive(Debug, Clone, Copy, Default)]
pub struct Coupled;

impl Scheme for Coupled {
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
        let ustar = sys.free_x * v1 + sys.free_y * v2;
        let n = sys.tyres;
        let mut a = [[0.0; MAX_TYRES]; MAX_TYRES];
        let mut b = [0.0; MAX_TYRES];
        for t in 0..n {
            let (i, dof) = (sys.tyre_axle[t], sys.tyre_dof[t]);
            let (kt, ct) = (sys.kt[t], sys.ct[t]);
            let tt = kt + nm.a1 * ct;
            let mut rhs = tt * ustar[dof]
                - ct * (nm.a1 * st.u[dof] + st.ud[dof])
                - kt * geo.road[t]
                - ct * geo.road_rate[t];
            for s in 0..n {
                a[t][s] = tt * sys.free_g[t][s];
            }
            a[t][t] += 1.0;
            if geo.on[i] {
                let phi = &geo.phi[i * nb..(i + 1) * nb];
                let dphi = &geo.dphi[i * nb..(i + 1) * nb];
                let vc = geo.speed * ct;
                for j in 0..nb {
                    let qj = tt * phi[j] + vc * dphi[j];
                    rhs += ct * phi[j] * (nm.a1 * st.q[j] + st.qd[j]) - qj * sc.qw[j];
                    // Reuse qnew as the row Q_t D (scaled by the modal flexibility).
                    sc.qnew[j] = qj * sys.modal_flexibility[j];
                }
                for s in 0..n {
                    let l = sys.tyre_axle[s];
                    if geo.on[l] {
                        let phs = &geo.phi[l * nb..(l + 1) * nb];
                        a[t][s] += sc.qnew.iter().zip(phs).map(|(x, p)| x * p).sum::<f64>();
                    }
                }
            }
            b[t] = rhs;
        }
        solve_small(&mut a, &mut b, n);
        sc.qnew.copy_from_slice(&sc.qw);
        let mut u_new = ustar;
        for t in 0..n {
            let i = sys.tyre_axle[t];
            st.tyre_force[t] = b[t];
            u_new -= sys.free_z.column(t) * b[t];
            if geo.on[i] {
                let phi = &geo.phi[i * nb..(i + 1) * nb];
                for j in 0..nb {
                    sc.qnew[j] += sys.modal_flexibility[j] * phi[j] * b[t];
                }
            }
        }
        sys.finish(loads, u_new, st, sc);
    }
}
