//! The coupled scheme over `L` runs that share a speed (docs/physics.md §4.1).
//!
//! Runs at one speed have the same axle positions, the same mode shapes and slopes under each
//! tyre, and therefore the same contact matrix `I + T G + Q D Phi` at every step: only the road
//! under the tyres and the state differ. The matrix is assembled and eliminated once per step,
//! with one right-hand side per run, and each run's state is kept in structure-of-arrays form
//! (`[f64; L]` per quantity) so that the loops over the runs vectorise. Every run goes through
//! exactly the floating-point operations of [`Coupled`]'s own step, in the same order, so each
//! one's results are bit for bit those of the run alone.

// Lane loops index several arrays by the same lane and quantity: written as plain index loops they
// read like the one-run step they mirror, and vectorise over the lanes.
#![allow(clippy::needless_range_loop)]

use super::{Coupled, Geometry, Loads, State, System, MAX_DOFS, MAX_TYRES};

/// Most runs stepped together: four `f64` fill one AVX2 register.
pub const MAX_LANES: usize = 4;

/// Road height (m) and rate `v dr/dx` (m/s) under each tyre, per run.
#[derive(Debug, Clone)]
pub struct LaneRoad<const L: usize> {
    /// Per tyre, per run: height (m).
    pub height: [[f64; L]; MAX_TYRES],
    /// Per tyre, per run: rate (m/s).
    pub rate: [[f64; L]; MAX_TYRES],
}

impl<const L: usize> Default for LaneRoad<L> {
    fn default() -> Self {
        Self {
            height: [[0.0; L]; MAX_TYRES],
            rate: [[0.0; L]; MAX_TYRES],
        }
    }
}

/// The states of `L` runs: [`State`] with one lane per run in every quantity.
#[derive(Debug, Clone)]
pub struct LaneState<const L: usize> {
    /// Vehicle displacements, per DOF (padded), per run.
    pub u: [[f64; L]; MAX_DOFS],
    /// Vehicle velocities.
    pub ud: [[f64; L]; MAX_DOFS],
    /// Vehicle accelerations.
    pub udd: [[f64; L]; MAX_DOFS],
    /// Modal displacements, per mode, per run (m at an antinode).
    pub q: Vec<[f64; L]>,
    /// Modal velocities (m/s).
    pub qd: Vec<[f64; L]>,
    /// Modal accelerations (m/s²).
    pub qdd: Vec<[f64; L]>,
    /// Dynamic tyre force per tyre, per run (N).
    pub tyre_force: [[f64; L]; MAX_TYRES],
    /// Per run: the downward force of each axle (N), axle after axle, as a recorder reads it.
    pub force: [Vec<f64>; L],
}

impl<const L: usize> LaneState<L> {
    /// The lanes of the runs' own states `runs` (one per lane, all of one system).
    pub fn new(runs: &[State; L]) -> Self {
        let modes = runs[0].q.len();
        let mut s = Self {
            u: [[0.0; L]; MAX_DOFS],
            ud: [[0.0; L]; MAX_DOFS],
            udd: [[0.0; L]; MAX_DOFS],
            q: vec![[0.0; L]; modes],
            qd: vec![[0.0; L]; modes],
            qdd: vec![[0.0; L]; modes],
            tyre_force: [[0.0; L]; MAX_TYRES],
            force: std::array::from_fn(|l| runs[l].force.clone()),
        };
        for (l, run) in runs.iter().enumerate() {
            for d in 0..MAX_DOFS {
                (s.u[d][l], s.ud[d][l], s.udd[d][l]) = (run.u[d], run.ud[d], run.udd[d]);
            }
            for j in 0..modes {
                (s.q[j][l], s.qd[j][l], s.qdd[j][l]) = (run.q[j], run.qd[j], run.qdd[j]);
            }
            for t in 0..MAX_TYRES {
                s.tyre_force[t][l] = run.tyre_force[t];
            }
        }
        s
    }

    /// True when every vehicle and modal displacement of run `l` is a finite number.
    pub fn is_finite(&self, l: usize) -> bool {
        self.q.iter().chain(self.u.iter()).all(|v| v[l].is_finite())
    }
}

/// Scratch space of a step of `L` runs, allocated once per group.
#[derive(Debug, Clone)]
pub struct LaneScratch<const L: usize> {
    /// `a1 q_n + q'_n` per mode.
    hist: Vec<[f64; L]>,
    /// The bridge predictor less the static loads' share, per mode.
    qw: Vec<[f64; L]>,
    /// Modal displacements at t + dt.
    qnew: Vec<[f64; L]>,
    /// `flex_j sum_i W_i phi_j(x_i)` per mode: the same for every run.
    weight_load: Vec<f64>,
}

impl<const L: usize> LaneScratch<L> {
    /// Scratch for `modes` bridge modes.
    pub fn new(modes: usize) -> Self {
        Self {
            hist: vec![[0.0; L]; modes],
            qw: vec![[0.0; L]; modes],
            qnew: vec![[0.0; L]; modes],
            weight_load: vec![0.0; modes],
        }
    }
}

/// `m x` for every lane, with [`super::mat_vec`]'s order of operations.
#[inline(always)]
fn mat_vec_lanes<const R: usize, const C: usize, const L: usize>(
    m: &nalgebra::SMatrix<f64, R, C>,
    x: &[[f64; L]; C],
) -> [[f64; L]; R] {
    let m = m.as_slice();
    let mut y = [[0.0; L]; R];
    for (i, y) in y.iter_mut().enumerate() {
        for l in 0..L {
            y[l] = m[i] * x[0][l];
        }
    }
    for (j, x) in x.iter().enumerate().skip(1) {
        for (i, y) in y.iter_mut().enumerate() {
            for l in 0..L {
                y[l] += m[j * R + i] * x[l];
            }
        }
    }
    y
}

/// [`super::solve_small`] with one right-hand side per lane: the same pivots and eliminations on
/// the shared matrix `a`, and on each lane of `b` the operations of the one-run solve.
#[inline(always)]
fn solve_small_lanes<const N: usize, const L: usize>(a: &mut [[f64; N]; N], b: &mut [[f64; L]; N]) {
    for c in 0..N {
        let mut p = c;
        for r in c + 1..N {
            if a[r][c].abs() > a[p][c].abs() {
                p = r;
            }
        }
        if p != c {
            a.swap(p, c);
            b.swap(p, c);
        }
        let inv = 1.0 / a[c][c];
        a[c][c] = inv;
        let pivot = a[c];
        let bc = b[c];
        for r in c + 1..N {
            let f = a[r][c] * inv;
            if f != 0.0 {
                for k in c + 1..N {
                    a[r][k] -= f * pivot[k];
                }
                for l in 0..L {
                    b[r][l] -= f * bc[l];
                }
            }
        }
    }
    for c in (0..N).rev() {
        let mut s = b[c];
        for k in c + 1..N {
            for l in 0..L {
                s[l] -= a[c][k] * b[k][l];
            }
        }
        for l in 0..L {
            b[c][l] = s[l] * a[c][c];
        }
    }
}

impl Coupled {
    /// [`super::Scheme::step`] of `L` runs at one speed: `geo` is their shared geometry at
    /// t + dt (its road fields unused), `road` the road under each run's tyres.
    #[inline(always)]
    pub fn step_lanes<const L: usize>(
        &self,
        sys: &System,
        loads: Loads<'_>,
        geo: &Geometry,
        road: &LaneRoad<L>,
        st: &mut LaneState<L>,
        sc: &mut LaneScratch<L>,
    ) {
        let nm = sys.newmark;
        sys.bridge_predictor_lanes(loads, geo, st, sc);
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
        if sys.tyres == 0 {
            sc.qnew.copy_from_slice(&sc.qw);
            sys.finish_lanes(loads, &ustar, st, sc);
            return;
        }
        let (kt, ct, tt) = (&sys.kt, &sys.ct, &self.contact_stiffness);
        let mut b = [[0.0; L]; MAX_TYRES];
        let mut vc = [0.0; MAX_TYRES];
        for t in 0..MAX_TYRES {
            let dof = sys.tyre_dof[t];
            for l in 0..L {
                b[t][l] = tt[t] * ustar[dof][l]
                    - ct[t] * (nm.a1 * st.u[dof][l] + st.ud[dof][l])
                    - kt[t] * road.height[t][l]
                    - ct[t] * road.rate[t][l];
            }
            vc[t] = geo.speed * ct[t];
        }
        let mut a = self.contact_base;
        for ((((p, dp), h), qw), f) in geo
            .tyre_phi
            .iter()
            .zip(&geo.tyre_dphi)
            .zip(&sc.hist)
            .zip(&sc.qw)
            .zip(&sys.modal_flexibility)
        {
            let mut row = [0.0; MAX_TYRES];
            for t in 0..MAX_TYRES {
                let qj = tt[t] * p[t] + vc[t] * dp[t];
                let cp = ct[t] * p[t];
                for l in 0..L {
                    b[t][l] += cp * h[l] - qj * qw[l];
                }
                row[t] = qj * f;
            }
            for t in 0..MAX_TYRES {
                for s in 0..MAX_TYRES {
                    a[t][s] += row[t] * p[s];
                }
            }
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
        for (((q, qw), p), f) in sc
            .qnew
            .iter_mut()
            .zip(&sc.qw)
            .zip(&geo.tyre_phi)
            .zip(&sys.modal_flexibility)
        {
            let mut load = [0.0; L];
            for t in 0..MAX_TYRES {
                for l in 0..L {
                    load[l] += p[t] * b[t][l];
                }
            }
            for l in 0..L {
                q[l] = qw[l] + f * load[l];
            }
        }
        sys.finish_lanes(loads, &u_new, st, sc);
    }
}

impl System {
    /// [`System::bridge_predictor`] of every lane; the static loads' modal share is computed
    /// once, as every run has the same axles at the same places.
    #[inline(always)]
    fn bridge_predictor_lanes<const L: usize>(
        &self,
        loads: Loads<'_>,
        geo: &Geometry,
        st: &LaneState<L>,
        sc: &mut LaneScratch<L>,
    ) {
        let nm = &self.newmark;
        let flex = &self.modal_flexibility;
        let weight_load = &mut sc.weight_load;
        self.modal_load(geo, loads.weights, |j, f| weight_load[j] = flex[j] * f);
        for j in 0..self.modes() {
            let (c, k, w) = (
                self.modal_damping[j],
                self.modal_compliance[j],
                sc.weight_load[j],
            );
            let (q, qd, qdd) = (&st.q[j], &st.qd[j], &st.qdd[j]);
            let (hist, qw) = (&mut sc.hist[j], &mut sc.qw[j]);
            for l in 0..L {
                hist[l] = nm.a1 * q[l] + qd[l];
                let qstar = (nm.a0 * q[l] + nm.a2 * qd[l] + qdd[l] + c * hist[l]) * k;
                qw[l] = qstar - w;
            }
        }
    }

    /// [`System::finish`] of every lane.
    #[inline(always)]
    fn finish_lanes<const L: usize>(
        &self,
        loads: Loads<'_>,
        u_new: &[[f64; L]; MAX_DOFS],
        st: &mut LaneState<L>,
        sc: &LaneScratch<L>,
    ) {
        let nm = &self.newmark;
        for (((q, qd), qdd), new) in
            st.q.iter_mut()
                .zip(&mut st.qd)
                .zip(&mut st.qdd)
                .zip(&sc.qnew)
        {
            for l in 0..L {
                let a = nm.acceleration(new[l], q[l], qd[l], qdd[l]);
                qd[l] = nm.velocity(qd[l], qdd[l], a);
                qdd[l] = a;
                q[l] = new[l];
            }
        }
        let half_dt = 0.5 * nm.dt;
        for d in 0..MAX_DOFS {
            for l in 0..L {
                let a = (u_new[d][l] - st.u[d][l]) * nm.a0 - st.ud[d][l] * nm.a2 - st.udd[d][l];
                st.ud[d][l] += (st.udd[d][l] + a) * half_dt;
                st.udd[d][l] = a;
                st.u[d][l] = u_new[d][l];
            }
        }
        for (l, force) in st.force.iter_mut().enumerate() {
            force.copy_from_slice(loads.weights);
            for t in 0..self.tyres {
                force[self.tyre_axle[t]] -= st.tyre_force[t][l];
            }
        }
    }
}
