//! The coupled scheme's step (docs/physics.md §4), over `L` runs that share a speed (§4.1); a
//! lone run is one lane.
//!
//! Runs at one speed have the same axle positions, the same mode shapes and slopes under each
//! tyre, and therefore the same contact matrix `I + T G + Q D Phi` at every step: only the road
//! under the tyres and the state differ. The matrix is assembled and eliminated once per step,
//! with one right-hand side per run, and each run's state is kept in structure-of-arrays form
//! (`[f64; L]` per quantity) so that the loops over the runs vectorise. Every lane goes through
//! exactly the floating-point operations of a lone run, in the same order (every sum over modes
//! and tyres entry by entry), so each run's results are bit for bit those of the run alone.

// Lane loops index several arrays by the same lane and quantity: written as plain index loops they
// read like the arithmetic of one run, and vectorise over the lanes.
#![allow(clippy::needless_range_loop)]

use super::{Coupled, Geometry, Loads, Sizes, State, System, MAX_DOFS, MAX_TYRES};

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
    /// Per axle, per run: the downward force (N).
    pub force: Vec<[f64; L]>,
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
            force: (0..runs[0].force.len())
                .map(|i| std::array::from_fn(|l| runs[l].force[i]))
                .collect(),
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
    /// Per mode, per tyre: `Q_j = T phi_j + v c_t phi_j'`, the same for every run.
    q_mode: Vec<[f64; MAX_TYRES]>,
    /// Per mode, per tyre: `c_t phi_j`.
    c_mode: Vec<[f64; MAX_TYRES]>,
    /// Per mode, per tyre: `Q_j D_j`, the mode's row factor in the contact matrix.
    row_mode: Vec<[f64; MAX_TYRES]>,
}

impl<const L: usize> LaneScratch<L> {
    /// Scratch for `modes` bridge modes.
    pub fn new(modes: usize) -> Self {
        Self {
            hist: vec![[0.0; L]; modes],
            qw: vec![[0.0; L]; modes],
            qnew: vec![[0.0; L]; modes],
            weight_load: vec![0.0; modes],
            q_mode: vec![[0.0; MAX_TYRES]; modes],
            c_mode: vec![[0.0; MAX_TYRES]; modes],
            row_mode: vec![[0.0; MAX_TYRES]; modes],
        }
    }
}

/// `m x` for every lane, with [`super::mat_vec`]'s order of operations (nalgebra's bits).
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

/// Solves the `N x N` system `a x = b` in place for every lane of `b` (each becomes its `x`; `a`
/// is overwritten) by Gaussian elimination with partial pivoting, the pivots and eliminations on
/// the shared matrix done once. The operations and their order are those of the textbook loop
/// on each lane, so the result does not depend on how the compiler vectorises it nor on the
/// other lanes.
#[inline(always)]
fn solve_small_lanes<const N: usize, const L: usize>(a: &mut [[f64; N]; N], b: &mut [[f64; L]; N]) {
    if L == 1 && N == 5 {
        // A lone run's columns one by one, each with constant bounds and so unrolled: 1.5 % of
        // a lone crossing. In the loop of several lanes the same unrolling costs 5 % (LLVM
        // then unrolls less of the rest of the step), so there the columns stay a loop.
        eliminate_column(a, b, 0);
        eliminate_column(a, b, 1);
        eliminate_column(a, b, 2);
        eliminate_column(a, b, 3);
        eliminate_column(a, b, 4);
    } else {
        for c in 0..N {
            eliminate_column(a, b, c);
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

/// Column `c` of [`solve_small_lanes`]'s elimination: the row of the largest pivot (the first
/// of equals) swapped up, its inverse kept on the diagonal, and the rows below cleared.
#[inline(always)]
fn eliminate_column<const N: usize, const L: usize>(
    a: &mut [[f64; N]; N],
    b: &mut [[f64; L]; N],
    c: usize,
) {
    let (mut p, mut largest) = (c, a[c][c].abs());
    for r in c + 1..N {
        if a[r][c].abs() > largest {
            (p, largest) = (r, a[r][c].abs());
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

impl Coupled {
    /// Advances `L` runs at one speed from t to t + dt: `geo` is their shared geometry at
    /// t + dt (its road fields unused), `road` the road under each run's tyres; `n` is the
    /// system's sizes, which a caller may give as constants ([`Sizes`]).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn step_lanes<const L: usize>(
        &self,
        n: Sizes,
        sys: &System,
        loads: Loads<'_>,
        geo: &Geometry,
        road: &LaneRoad<L>,
        st: &mut LaneState<L>,
        sc: &mut LaneScratch<L>,
    ) {
        let nm = sys.newmark;
        let nb = n.modes;
        sys.bridge_predictor_lanes(n, loads, geo, st, sc);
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
            sys.finish_lanes(n, loads, &ustar, st, sc);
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
        // one-run step adds them.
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
        // The contact matrix, each entry summed mode after mode as the one-run step sums it.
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
        sys.finish_lanes(n, loads, &u_new, st, sc);
    }
}

impl System {
    /// [`System::bridge_predictor`] of every lane, of a system of sizes `n`; the static loads' modal share is computed
    /// once, as every run has the same axles at the same places.
    #[inline(always)]
    fn bridge_predictor_lanes<const L: usize>(
        &self,
        n: Sizes,
        loads: Loads<'_>,
        geo: &Geometry,
        st: &LaneState<L>,
        sc: &mut LaneScratch<L>,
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

    /// [`System::finish`] of every lane, of a system of sizes `n`.
    #[inline(always)]
    fn finish_lanes<const L: usize>(
        &self,
        n: Sizes,
        loads: Loads<'_>,
        u_new: &[[f64; L]; MAX_DOFS],
        st: &mut LaneState<L>,
        sc: &LaneScratch<L>,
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
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_small_solver_matches_nalgebra_on_every_lane_alike() {
        let m = [
            [0.0, 2.0, 1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0, 3.0, 0.0],
            [4.0, 0.0, 1.0, 0.0, 1.0],
            [0.0, 1.0, 0.0, 1.0, 2.0],
            [1.0, 0.0, 2.0, 0.0, 1.0],
        ];
        let rhs = [1.0, -2.0, 0.5, 3.0, 0.25];
        // Lane 0 the right-hand side, lane 1 its double, lane 2 the right-hand side again.
        let mut b = rhs.map(|r| [r, 2.0 * r, r]);
        let mut a = m;
        solve_small_lanes(&mut a, &mut b);
        let na = nalgebra::Matrix5::from_fn(|r, c| m[r][c]);
        let x = na
            .lu()
            .solve(&nalgebra::Vector5::from_column_slice(&rhs))
            .unwrap();
        for i in 0..5 {
            assert!((b[i][0] - x[i]).abs() < 1e-12);
            assert!((b[i][1] - 2.0 * x[i]).abs() < 2e-12);
            assert_eq!(b[i][0].to_bits(), b[i][2].to_bits());
        }
    }

    #[test]
    fn the_lanes_product_gives_nalgebras_bits_on_every_lane() {
        let m = nalgebra::SMatrix::<f64, 8, 5>::from_fn(|r, c| {
            ((r * 5 + c) as f64 * 0.731).sin() * 10f64.powi((r % 3) as i32 - 1)
        });
        let x = nalgebra::SVector::<f64, 5>::from_fn(|r, _| (r as f64 * 1.37).cos() / 3.0);
        let lanes: [[f64; 3]; 5] = std::array::from_fn(|r| [x[r], -x[r], x[r] * 0.5]);
        let y = mat_vec_lanes(&m, &lanes);
        for (l, scale) in [1.0, -1.0, 0.5].into_iter().enumerate() {
            let z = m * (x * scale);
            for i in 0..8 {
                assert_eq!(y[i][l].to_bits(), z[i].to_bits(), "row {i}, lane {l}");
            }
        }
    }
}
