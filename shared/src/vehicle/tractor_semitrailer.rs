//! The 8-DOF, 5-axle tractor–semitrailer of the paper (Fig. 1, eqs. 5–6; docs/physics.md §2.1).
//!
//! DOFs `q = [y_T, theta_T, theta_S, y_1..y_5]` (m, rad), from static equilibrium, heave upward.
//! Each body's coordinate `xi` runs rearward from its CG and a body point at `xi` moves `y + theta xi`. The fifth wheel
//! (`b_T` behind the tractor CG, `a_S` ahead of the trailer CG) eliminates the trailer heave:
//! `y_S = y_T + b_T theta_T + a_S theta_S`. The suspension top of axle j moves
//! `z_j = L_j . [y_T, theta_T, theta_S]` with `L_j = [1, d_j, 0]` (tractor) or
//! `[1, b_T, a_S + d_j]` (trailer). Lagrange's equations with the kinetic energy of both bodies
//! and the axles, and the suspension and tyre springs and dampers, give `M`, `C` and `K` below.

use super::{Tyre, Vehicle, VehicleError, VehicleModel};
use nalgebra::{DMatrix, Vector3};

/// Every parameter of the tractor–semitrailer (SI units; arrays over axles 1–5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TractorSemitrailer {
    /// Tractor body mass `m_T` (kg).
    pub tractor_mass: f64,
    /// Trailer body mass `m_S` (kg).
    pub trailer_mass: f64,
    /// Tractor pitch inertia `I_T` (kg m²).
    pub tractor_pitch_inertia: f64,
    /// Trailer pitch inertia `I_S` (kg m²).
    pub trailer_pitch_inertia: f64,
    /// Unsprung masses (kg).
    pub axle_masses: [f64; 5],
    /// Suspension stiffnesses (N/m).
    pub suspension_stiffness: [f64; 5],
    /// Suspension dampings (N s/m).
    pub suspension_damping: [f64; 5],
    /// Tyre stiffnesses (N/m).
    pub tyre_stiffness: [f64; 5],
    /// Tyre dampings (N s/m).
    pub tyre_damping: [f64; 5],
    /// Axle positions `d_j` from the CG of their body, positive rearward (m).
    pub axle_positions: [f64; 5],
    /// Fifth wheel behind the tractor CG `b_T` (m).
    pub fifth_wheel_behind_tractor: f64,
    /// Fifth wheel ahead of the trailer CG `a_S` (m).
    pub fifth_wheel_ahead_of_trailer: f64,
}

impl TractorSemitrailer {
    /// The published parameter set (preset `tractor_semitrailer_5axle`, docs/physics.md §2.1): trailer
    /// pitch inertia 16 302 kg m². Its third mode (5.24 Hz) is off the paper's Table II (4.6 Hz).
    pub fn published() -> Self {
        Self {
            tractor_mass: 4_500.0,
            trailer_mass: 31_450.0,
            tractor_pitch_inertia: 4_604.0,
            trailer_pitch_inertia: 16_302.0,
            axle_masses: [700.0, 1_100.0, 750.0, 750.0, 750.0],
            suspension_stiffness: [400e3, 1000e3, 750e3, 750e3, 750e3],
            suspension_damping: [1e3; 5],
            tyre_stiffness: [1750e3, 3500e3, 3500e3, 3500e3, 3500e3],
            tyre_damping: [10e3; 5],
            axle_positions: [-0.5, 2.5, 1.8, 2.9, 4.0],
            fifth_wheel_behind_tractor: 2.15,
            fifth_wheel_ahead_of_trailer: 6.15,
        }
    }

    /// Preset `paper_table2` (the default vehicle): the published set with the trailer pitch
    /// inertia refitted to 31 730 kg m², which reproduces all eight modes of the paper's Table II
    /// within 0.05 Hz. That inertia is a fit made for this project, **not a published number**.
    pub fn paper_table2() -> Self {
        Self {
            trailer_pitch_inertia: 31_730.0,
            ..Self::published()
        }
    }

    /// `L_j`: the suspension top of axle j moves `L_j . [y_T, theta_T, theta_S]` (m per DOF unit).
    fn lever(&self, j: usize) -> Vector3<f64> {
        let d = self.axle_positions[j];
        if j < 2 {
            Vector3::new(1.0, d, 0.0)
        } else {
            Vector3::new(
                1.0,
                self.fifth_wheel_behind_tractor,
                self.fifth_wheel_ahead_of_trailer + d,
            )
        }
    }

    /// Axle positions behind the tractor CG (m).
    pub fn positions_behind_tractor_cg(&self) -> [f64; 5] {
        let d = self.axle_positions;
        let t = self.fifth_wheel_behind_tractor + self.fifth_wheel_ahead_of_trailer;
        [d[0], d[1], t + d[2], t + d[3], t + d[4]]
    }

    /// One of `C` or `K`: suspension elements `s` between `z_j` and `y_j`, tyre elements `t`
    /// between `y_j` and the ground.
    fn assemble(&self, s: &[f64; 5], t: &[f64; 5]) -> DMatrix<f64> {
        let mut k = DMatrix::zeros(8, 8);
        for j in 0..5 {
            let l = self.lever(j);
            for a in 0..3 {
                for b in 0..3 {
                    k[(a, b)] += s[j] * l[a] * l[b];
                }
                k[(a, 3 + j)] -= s[j] * l[a];
                k[(3 + j, a)] -= s[j] * l[a];
            }
            k[(3 + j, 3 + j)] += s[j] + t[j];
        }
        k
    }
}

impl Vehicle for TractorSemitrailer {
    fn model(&self) -> Result<VehicleModel, VehicleError> {
        let (bt, a_s, ms) = (
            self.fifth_wheel_behind_tractor,
            self.fifth_wheel_ahead_of_trailer,
            self.trailer_mass,
        );
        // Kinetic energy: tractor + trailer with y_S = s . [y_T, theta_T, theta_S].
        let s = Vector3::new(1.0, bt, a_s);
        let mut m = DMatrix::zeros(8, 8);
        m[(0, 0)] = self.tractor_mass;
        m[(1, 1)] = self.tractor_pitch_inertia;
        m[(2, 2)] = self.trailer_pitch_inertia;
        for a in 0..3 {
            for b in 0..3 {
                m[(a, b)] += ms * s[a] * s[b];
            }
        }
        for j in 0..5 {
            m[(3 + j, 3 + j)] = self.axle_masses[j];
        }
        let c = self.assemble(&self.suspension_damping, &self.tyre_damping);
        let k = self.assemble(&self.suspension_stiffness, &self.tyre_stiffness);
        let mut gravity = vec![self.tractor_mass + ms, ms * bt, ms * a_s];
        gravity.extend_from_slice(&self.axle_masses);
        let x = self.positions_behind_tractor_cg();
        let axles: Vec<(f64, Tyre)> = (0..5)
            .map(|j| {
                let tyre = Tyre {
                    stiffness: self.tyre_stiffness[j],
                    damping: self.tyre_damping[j],
                    dof: 3 + j,
                };
                (x[j] - x[0], tyre)
            })
            .collect();
        VehicleModel::from_matrices(
            &[
                "y_T", "theta_T", "theta_S", "y_1", "y_2", "y_3", "y_4", "y_5",
            ],
            m,
            c,
            k,
            &gravity,
            &axles,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs().max(1e-12)
    }

    #[test]
    fn mass_matrix_entries_derived_by_hand() {
        // T = 1/2 m_T y_T'^2 + 1/2 I_T th_T'^2 + 1/2 m_S (y_T' + b_T th_T' + a_S th_S')^2
        //   + 1/2 I_S th_S'^2 + sum 1/2 m_j y_j'^2.
        let m = TractorSemitrailer::published().model().unwrap().mass;
        assert!(close(m[(0, 0)], 4_500.0 + 31_450.0, 1e-12));
        assert!(close(m[(0, 1)], 31_450.0 * 2.15, 1e-12));
        assert!(close(m[(0, 2)], 31_450.0 * 6.15, 1e-12));
        assert!(close(m[(1, 1)], 4_604.0 + 31_450.0 * 2.15 * 2.15, 1e-12));
        assert!(close(m[(1, 2)], 31_450.0 * 2.15 * 6.15, 1e-12));
        assert!(close(m[(2, 2)], 16_302.0 + 31_450.0 * 6.15 * 6.15, 1e-12));
        assert!(close(m[(3, 3)], 700.0, 1e-12) && close(m[(4, 4)], 1_100.0, 1e-12));
        assert_eq!(m[(0, 3)], 0.0);
        assert_eq!(m, m.transpose());
    }

    #[test]
    fn stiffness_matrix_entries_derived_by_hand() {
        // V = sum 1/2 k_sj (y_j - z_j)^2 + 1/2 k_tj y_j^2.
        let k = TractorSemitrailer::published().model().unwrap().stiffness;
        assert!(close(k[(0, 0)], 3_650e3, 1e-12));
        // 400e3 (-0.5) + 1000e3 (2.5) + 3 * 750e3 * 2.15
        assert!(close(k[(0, 1)], 7_137.5e3, 1e-12));
        // 400e3 0.25 + 1000e3 6.25 + 2250e3 2.15^2
        assert!(close(k[(1, 1)], 100e3 + 6_250e3 + 2_250e3 * 4.6225, 1e-12));
        // 750e3 (7.95^2 + 9.05^2 + 10.15^2)
        assert!(close(k[(2, 2)], 750e3 * 248.1275, 1e-12));
        assert!(close(k[(0, 3)], -400e3, 1e-12));
        assert!(close(k[(1, 4)], -1000e3 * 2.5, 1e-12));
        assert!(close(k[(2, 7)], -750e3 * 10.15, 1e-12));
        assert!(close(k[(3, 3)], 400e3 + 1750e3, 1e-12));
        assert_eq!(k[(3, 4)], 0.0);
        assert_eq!(k, k.transpose());
        let c = TractorSemitrailer::published().model().unwrap().damping;
        assert!(close(c[(0, 0)], 5e3, 1e-12) && close(c[(5, 5)], 11e3, 1e-12));
    }

    #[test]
    fn axle_spacings_and_static_loads_match_the_published_set() {
        for truck in [
            TractorSemitrailer::published(),
            TractorSemitrailer::paper_table2(),
        ] {
            let model = truck.model().unwrap();
            let offsets: Vec<f64> = model.axles.iter().map(|a| a.offset).collect();
            for (o, e) in offsets.iter().zip([0.0, 3.0, 10.6, 11.7, 12.8]) {
                assert!((o - e).abs() < 1e-12, "{offsets:?}");
            }
            assert!((model.weight() - 392.4e3).abs() < 1e-6);
            for (a, kn) in model.axles.iter().zip([55.2, 105.3, 78.3, 77.3, 76.4]) {
                assert!(
                    (a.static_load / 1e3 - kn).abs() <= 0.05,
                    "{}",
                    a.static_load
                );
            }
        }
    }
}
