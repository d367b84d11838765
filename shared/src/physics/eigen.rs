//! Eigen-analysis of a vehicle (undamped modes of `K phi = omega^2 M phi`) and of the bridge.

use super::bridge::Bridge;
use crate::scenario::{Scenario, VehicleSpec};
use crate::vehicle::VehicleModel;
use nalgebra::SymmetricEigen;
use serde::Serialize;
use std::f64::consts::PI;

/// One undamped mode of a vehicle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VehicleMode {
    /// Natural frequency (Hz).
    pub frequency_hz: f64,
    /// Name of the DOF holding the largest share of the mode's kinetic energy.
    pub dominant_dof: String,
    /// Per DOF, `phi_i (M phi)_i / phi^T M phi` (-): a split of the mode's kinetic energy that
    /// gives each DOF its own term and its coupling terms with the others. It sums to 1 but is
    /// not a share: where `M` couples DOFs (the tractor–semitrailer's hinge) entries can be
    /// negative or above 1 (docs/physics.md §2). Kept as it was; see `inertia_share`.
    pub energy_share: Vec<f64>,
    /// Per DOF, `M_ii phi_i² / sum_k M_kk phi_k²` (-): each DOF's share of the mode's kinetic
    /// energy counted with each DOF's own inertia alone (the diagonal of `M`, without the
    /// coupling terms). Non-negative and sums to 1 (docs/physics.md §2).
    pub inertia_share: Vec<f64>,
    /// Mode shape, scaled to unit largest component (m or rad per DOF).
    pub shape: Vec<f64>,
}

/// Undamped modes of `model`, lowest first; empty for a vehicle without DOFs.
pub fn vehicle_modes(model: &VehicleModel) -> Vec<VehicleMode> {
    let n = model.dofs();
    if n == 0 {
        return Vec::new();
    }
    // M = L L^T; L^-1 K L^-T is symmetric with the same eigenvalues. A model built by
    // `VehicleModel::from_matrices` has a positive definite M; any other has no modes.
    let Some(chol) = model.mass.clone().cholesky() else {
        return Vec::new();
    };
    let Some(linv) = chol.l().try_inverse() else {
        return Vec::new();
    };
    let a = &linv * &model.stiffness * linv.transpose();
    let a = (&a + a.transpose()) * 0.5;
    let eig = SymmetricEigen::new(a);
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
    order
        .into_iter()
        .map(|i| {
            let y = eig.eigenvectors.column(i);
            let phi = linv.transpose() * y;
            let mphi = &model.mass * &phi;
            let total = phi.dot(&mphi);
            let share: Vec<f64> = (0..n).map(|k| phi[k] * mphi[k] / total).collect();
            let own: Vec<f64> = (0..n)
                .map(|k| model.mass[(k, k)] * phi[k] * phi[k])
                .collect();
            let own_total: f64 = own.iter().sum();
            let inertia_share = own.iter().map(|e| e / own_total).collect();
            let dominant = (0..n)
                .max_by(|&a, &b| share[a].total_cmp(&share[b]))
                .unwrap_or(0);
            let big = phi
                .iter()
                .cloned()
                .fold(0.0, |m: f64, v| if v.abs() > m.abs() { v } else { m });
            VehicleMode {
                frequency_hz: eig.eigenvalues[i].max(0.0).sqrt() / (2.0 * PI),
                dominant_dof: model.dof_names[dominant].clone(),
                energy_share: share,
                inertia_share,
                shape: phi.iter().map(|v| v / big).collect(),
            }
        })
        .collect()
}

/// The highest undamped frequency of a vehicle (Hz), 0 without DOFs.
pub fn highest_frequency_hz(model: &VehicleModel) -> f64 {
    vehicle_modes(model)
        .last()
        .map(|m| m.frequency_hz)
        .unwrap_or(0.0)
}

/// What `vbi-worker eigen` prints: the vehicle's modes and the bridge's frequencies.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EigenReport {
    /// The vehicle (with a traffic, its first vehicle).
    pub vehicle: VehicleEigen,
    /// With a traffic of several vehicles (docs/physics.md §9), each vehicle's modes in the
    /// traffic's order; absent otherwise.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub traffic: Vec<VehicleEigen>,
    /// The bridge.
    pub bridge: BridgeEigen,
}

/// Undamped modes of a vehicle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VehicleEigen {
    /// Natural frequencies, lowest first (Hz).
    pub frequencies_hz: Vec<f64>,
    /// The modes, in the same order.
    pub modes: Vec<VehicleMode>,
    /// A caveat about the parameters (e.g. a fitted, unpublished value).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// Natural frequencies of the bridge.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BridgeEigen {
    /// One per mode in the model (Hz).
    pub frequencies_hz: Vec<f64>,
}

/// One mode of a finite-element beam bridge.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BridgeMode {
    /// Natural frequency (Hz).
    pub frequency_hz: f64,
    /// Node positions (m from the left abutment).
    pub x: Vec<f64>,
    /// Deflection at each node, scaled to unit largest magnitude (-), signed as the model's
    /// mode (its first significant entry positive).
    pub shape: Vec<f64>,
}

/// A finite-element beam bridge's modes with their shapes (docs/physics.md §1.1); `None` for the
/// simply supported span, whose shapes are `sin(j pi x / L)`.
pub fn beam_modes(scenario: &Scenario) -> Option<Vec<BridgeMode>> {
    let spec = scenario.bridge();
    spec.beam().map(|_| {
        let model = Bridge::beam_model(spec);
        let x: Vec<f64> = (0..=model.mesh.elements())
            .map(|i| model.mesh.node_x(i))
            .collect();
        model
            .modes
            .iter()
            .enumerate()
            .map(|(j, m)| {
                let w = model.node_deflections(j);
                let big = w.iter().fold(0.0, |b: f64, v| b.max(v.abs()));
                BridgeMode {
                    frequency_hz: m.omega / (2.0 * PI),
                    x: x.clone(),
                    shape: w.iter().map(|v| v / big).collect(),
                }
            })
            .collect()
    })
}

/// The eigen-analysis of a scenario's vehicle and bridge.
pub fn report(scenario: &Scenario) -> EigenReport {
    EigenReport {
        vehicle: vehicle_eigen(scenario.vehicle()),
        traffic: scenario
            .traffic()
            .iter()
            .map(|t| vehicle_eigen(&t.vehicle))
            .collect(),
        bridge: BridgeEigen {
            frequencies_hz: Bridge::new(scenario.bridge()).frequencies_hz(),
        },
    }
}

/// The undamped modes of one vehicle, with its parameters' caveat.
fn vehicle_eigen(vehicle: &VehicleSpec) -> VehicleEigen {
    let modes = vehicle_modes(vehicle.model());
    VehicleEigen {
        frequencies_hz: modes.iter().map(|m| m.frequency_hz).collect(),
        modes,
        note: vehicle.note().map(str::to_string),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::{QuarterCar, SprungMass, TractorSemitrailer, Vehicle};

    fn freqs(t: TractorSemitrailer) -> Vec<f64> {
        vehicle_modes(&t.model().unwrap())
            .iter()
            .map(|m| m.frequency_hz)
            .collect()
    }

    #[test]
    fn published_truck_eigenfrequencies() {
        // docs/physics.md §2.1: 1.41, 1.59, 5.24, 8.85, 10.54, 11.98, 11.98, 12.13 Hz.
        let f = freqs(TractorSemitrailer::published());
        for (a, b) in f
            .iter()
            .zip([1.41, 1.59, 5.24, 8.85, 10.54, 11.98, 11.98, 12.13])
        {
            assert!((a - b).abs() <= 0.006, "{f:?}");
        }
    }

    #[test]
    fn paper_table2_reproduces_table_two() {
        // Paper Table II: 1.4, 1.6, 4.6, 8.9, 10.4, 12.0, 12.0, 12.1 Hz (within 0.05 Hz + rounding).
        let modes = vehicle_modes(&TractorSemitrailer::paper_table2().model().unwrap());
        for (m, b) in modes
            .iter()
            .zip([1.4, 1.6, 4.6, 8.9, 10.4, 12.0, 12.0, 12.1])
        {
            assert!(
                (m.frequency_hz - b).abs() <= 0.1,
                "{} vs {b}",
                m.frequency_hz
            );
        }
        // Table II names mode 4 "axle hop (tractor-front)" and mode 5 "tractor-rear".
        assert_eq!(modes[3].dominant_dof, "y_1");
        assert_eq!(modes[4].dominant_dof, "y_2");
        let s: f64 = modes[0].energy_share.iter().sum();
        assert!((s - 1.0).abs() < 1e-9);
        // The coupled mass matrix makes energy_share leave [0, 1]; inertia_share does not.
        assert!(modes[0]
            .energy_share
            .iter()
            .any(|e| !(0.0..=1.0).contains(e)));
        for m in &modes {
            let own: f64 = m.inertia_share.iter().sum();
            assert!((own - 1.0).abs() < 1e-12);
            assert!(m.inertia_share.iter().all(|e| (0.0..=1.0).contains(e)));
        }
    }

    #[test]
    fn one_and_two_dof_closed_forms() {
        let s = SprungMass {
            mass: 5_750.0,
            stiffness: 1_595e3,
            damping: 0.0,
        };
        let f = vehicle_modes(&s.model().unwrap())[0].frequency_hz;
        assert!((f - (1_595e3f64 / 5_750.0).sqrt() / (2.0 * PI)).abs() < 1e-12);
        // Quarter car: omega^2 roots of m_s m_u w^4 - (m_s (k_s + k_t) + m_u k_s) w^2 + k_s k_t = 0.
        let q = QuarterCar {
            sprung_mass: 400.0,
            unsprung_mass: 50.0,
            suspension_stiffness: 2e4,
            suspension_damping: 1e3,
            tyre_stiffness: 2e5,
            tyre_damping: 0.0,
        };
        let (ms, mu, ks, kt): (f64, f64, f64, f64) = (400.0, 50.0, 2e4, 2e5);
        let a = ms * mu;
        let b = -(ms * (ks + kt) + mu * ks);
        let c = ks * kt;
        let disc = (b * b - 4.0 * a * c).sqrt();
        let exact = [(-b - disc) / (2.0 * a), (-b + disc) / (2.0 * a)];
        let modes = vehicle_modes(&q.model().unwrap());
        for (m, w2) in modes.iter().zip(exact) {
            assert!((m.frequency_hz - w2.sqrt() / (2.0 * PI)).abs() < 1e-9);
        }
        assert_eq!(modes[0].dominant_dof, "y_s");
        assert_eq!(modes[1].dominant_dof, "y_u");
    }
}
