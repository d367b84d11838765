//! A finite-element beam bridge (docs/physics.md §1.1): Euler–Bernoulli elements with Hermite
//! cubic shape functions over one or more spans ([`element`], [`assembly`]), its mass-normalised
//! modes ([`modes`]), the modes tabulated per element so that the time loop interpolates shapes
//! and slopes under the axles with the elements' own shape functions ([`ModeTable`]), the output
//! factors of a section, and the static correction of the truncated modes at a section: the
//! finite-element static response minus its modal part ([`NodalResidual`]).

pub(crate) mod assembly;
pub(crate) mod element;
pub(crate) mod modes;

use crate::scenario::BeamSpec;
use assembly::{Element, Mesh};
use modes::Mode;
use nalgebra::{Cholesky, DVector, Dyn};

/// The modes of a beam tabulated per element: for element `e` and mode `j` the mode's four
/// element DOFs `[w_a, theta_a, w_b, theta_b]`, so that a shape and its slope anywhere are the
/// element's Hermite interpolation (docs/physics.md §1.1).
#[derive(Debug, Clone, PartialEq)]
pub struct ModeTable {
    mesh: Mesh,
    modes: usize,
    /// Element-major: entry `e * modes + j`.
    table: Vec<[f64; 4]>,
}

impl ModeTable {
    /// Calls `each(j, phi_j(x), phi_j'(x))` for the first `nb` modes at `x` (m), shapes in m
    /// per unit modal coordinate and slopes per metre; false (and no call) off the beam.
    #[inline(always)]
    pub fn at(&self, x: f64, nb: usize, mut each: impl FnMut(usize, f64, f64)) -> bool {
        let Some(p) = self.mesh.locate(x) else {
            return false;
        };
        let (n, dn) = (element::shape(p.xi, p.h), element::slope(p.xi, p.h));
        let rows = &self.table[p.element * self.modes..][..nb];
        for (j, d) in rows.iter().enumerate() {
            let phi = n[0] * d[0] + n[1] * d[1] + n[2] * d[2] + n[3] * d[3];
            let dphi = dn[0] * d[0] + dn[1] * d[1] + dn[2] * d[2] + dn[3] * d[3];
            each(j, phi, dphi);
        }
        true
    }
}

/// The static correction of one section's deflection and strain (docs/physics.md §5): per newton
/// of downward load at `x`, the finite-element static response at the section minus the modal
/// part of the kept modes, as nodal values per element interpolated with the shape functions
/// (exact for the element model, no table error).
#[derive(Debug, Clone, PartialEq)]
pub struct NodalResidual {
    mesh: Mesh,
    /// Per element, per element DOF: (deflection m/N, strain 1/N).
    values: Vec<[[f64; 2]; 4]>,
}

impl NodalResidual {
    /// Residual deflection at the section (m/N, positive downward) and strain (1/N) per newton
    /// of downward load at `x` (m; zero off the beam).
    #[inline(always)]
    pub fn at(&self, x: f64) -> (f64, f64) {
        let Some(p) = self.mesh.locate(x) else {
            return (0.0, 0.0);
        };
        let n = element::shape(p.xi, p.h);
        let v = &self.values[p.element];
        let (mut u, mut e) = (0.0, 0.0);
        for k in 0..4 {
            u += n[k] * v[k][0];
            e += n[k] * v[k][1];
        }
        (u, e)
    }
}

/// A beam bridge prepared: mesh, the kept modes, the factorised stiffness for static responses,
/// and the modes tabulated for the time loop.
#[derive(Debug, Clone)]
pub struct BeamModel {
    /// The mesh.
    pub mesh: Mesh,
    /// The kept modes, lowest first, mass-normalised.
    pub modes: Vec<Mode>,
    /// Each kept mode over every global DOF (zero where held).
    full: Vec<Vec<f64>>,
    /// The stiffness over the free DOFs, factorised.
    stiffness: Cholesky<f64, Dyn>,
    /// Every element's matrices and end rigidities.
    elements: Vec<Element>,
    /// The modes per element.
    pub table: ModeTable,
}

impl BeamModel {
    /// The beam of `beam` with its `count` lowest modes; `None` when its matrices are not
    /// positive definite (a mesh the scenario's bounds allow always is).
    pub fn new(beam: &BeamSpec, count: usize) -> Option<Self> {
        let mesh = Mesh::new(beam);
        let (k, m, elements) = assembly::matrices(beam, &mesh);
        let modes = modes::lowest(&k, &m, count)?;
        let stiffness = k.cholesky()?;
        let full: Vec<Vec<f64>> = modes.iter().map(|m| mesh.expand(&m.shape)).collect();
        let mut table = Vec::with_capacity(mesh.elements() * modes.len());
        for e in 0..mesh.elements() {
            for d in &full {
                table.push([d[2 * e], d[2 * e + 1], d[2 * e + 2], d[2 * e + 3]]);
            }
        }
        let table = ModeTable {
            mesh: mesh.clone(),
            modes: modes.len(),
            table,
        };
        Some(Self {
            mesh,
            modes,
            full,
            stiffness,
            elements,
            table,
        })
    }

    /// The curvature operators at node `node` from the end moments of the elements beside it
    /// (docs/physics.md §1.1): with an element's end forces `f = K_e d`, the bending moment is
    /// `-f[1]` at its left end and `f[3]` at its right one (exact for an unloaded element
    /// whose nodal values are exact, as the element solution's are), the curvature that moment
    /// over the end's EI. Each as `(element, operator)`: the left element's (at its right end),
    /// then the right one's (at its left end).
    fn curvature_operators(&self, node: usize) -> [Option<(usize, [f64; 4])>; 2] {
        let row = |e: usize, r: usize, sign: f64, end: usize| {
            let el = &self.elements[e];
            let k = el.stiffness[r];
            let ei = el.rigidity[end];
            (e, std::array::from_fn(|c| sign * k[c] / ei))
        };
        let left = (node > 0).then(|| row(node - 1, 3, 1.0, 1));
        let right = (node < self.mesh.elements()).then(|| row(node, 1, -1.0, 0));
        [left, right]
    }

    /// Curvature of mode `j` at `node` (1/m per unit modal coordinate): the mean of the two
    /// elements' (one at an abutment), each from its end moment under the mode's elastic and
    /// inertia forces, `K_e d - omega_j² M_e d`.
    fn curvature_at(&self, node: usize, j: usize) -> f64 {
        let (d, w2) = (&self.full[j], self.modes[j].omega.powi(2));
        let values: Vec<f64> = self
            .curvature_operators(node)
            .into_iter()
            .flatten()
            .map(|(e, b)| {
                let el = &self.elements[e];
                let (r, sign, end) = if e + 1 == node {
                    (3, 1.0, 1)
                } else {
                    (1, -1.0, 0)
                };
                let inertia: f64 = (0..4).map(|c| el.mass[r][c] * d[2 * e + c]).sum();
                let elastic: f64 = (0..4).map(|k| b[k] * d[2 * e + k]).sum();
                elastic - sign * w2 * inertia / el.rigidity[end]
            })
            .collect();
        values.iter().sum::<f64>() / values.len() as f64
    }

    /// Output factors at node `node` per unit modal coordinate: the deflection `phi_j` (m,
    /// upward) and the bottom-fibre strain `c phi_j''` (1/m·…, tension positive under sagging)
    /// with `fibre` the extreme-fibre distance `c` (m).
    pub fn section(&self, node: usize, fibre: f64) -> (Vec<f64>, Vec<f64>) {
        let phi = self.full.iter().map(|d| d[2 * node]).collect();
        let strain = (0..self.modes.len())
            .map(|j| fibre * self.curvature_at(node, j))
            .collect();
        (phi, strain)
    }

    /// Mode `j`'s deflection at every node (m per unit modal coordinate).
    pub fn node_deflections(&self, j: usize) -> Vec<f64> {
        self.full[j].iter().step_by(2).copied().collect()
    }

    /// `K⁻¹ b` over every global DOF, `b` given on the free DOFs.
    fn solve(&self, b: &DVector<f64>) -> Vec<f64> {
        self.mesh.expand(&self.stiffness.solve(b))
    }

    /// The static correction at node `node` of the section factors `(phi, strain)` of
    /// [`BeamModel::section`] (docs/physics.md §5). By reciprocity the static deflection at the
    /// section under a unit load at `x` is the deflection at `x` under a unit load at the
    /// section, `N(x)ᵀ K⁻¹ e_w`, and its strain `c N(x)ᵀ K⁻¹ B` with `B` an element's curvature
    /// operator at the node; the kept modes' part is `N(x)ᵀ Σ_j phi_j f_j / omega_j²`. The
    /// strain's operator is taken from the element that does not hold the load (its
    /// curvature is exact there, the element solution being nodally exact), so the corrected
    /// static strain is the beam's.
    pub fn residual(&self, node: usize, fibre: f64, phi: &[f64], strain: &[f64]) -> NodalResidual {
        let unit = {
            let mut v = DVector::zeros(self.mesh.free_count());
            if let Some(i) = self.mesh.free_index(2 * node) {
                v[i] = 1.0;
            }
            v
        };
        let g = self.solve(&unit);
        let ops = self.curvature_operators(node);
        let z: Vec<Option<Vec<f64>>> = ops
            .iter()
            .map(|op| op.map(|(e, b)| self.solve(&self.mesh.gather(e, b))))
            .collect();
        let modal = |factors: &[f64], d: usize| -> f64 {
            self.modes
                .iter()
                .zip(&self.full)
                .zip(factors)
                .map(|((m, full), f)| f * full[d] / (m.omega * m.omega))
                .sum()
        };
        let values = (0..self.mesh.elements())
            .map(|e| {
                // The element right of the node holds the load: use the left operator.
                let pick = if Some(e) == ops[1].map(|o| o.0) && z[0].is_some() {
                    0
                } else if z[1].is_some() {
                    1
                } else {
                    0
                };
                let zs = z[pick].as_ref().expect("one side exists");
                std::array::from_fn(|k| {
                    let d = 2 * e + k;
                    [g[d] - modal(phi, d), -(fibre * zs[d] - modal(strain, d))]
                })
            })
            .collect();
        NodalResidual {
            mesh: self.mesh.clone(),
            values,
        }
    }
}

#[cfg(test)]
mod tests;
