//! Undamped modes of a beam bridge (docs/physics.md §1.1): the generalized symmetric eigenproblem
//! `K phi = omega² M phi` over the free DOFs, reduced with the Cholesky factor of the mass matrix
//! (`M = L Lᵀ`, then the symmetric `L⁻¹ K L⁻ᵀ`), its modes mass-normalised (`phiᵀ M phi = 1`).

use nalgebra::{DMatrix, DVector};

/// One mode: circular frequency (rad/s) and shape over the free DOFs, `phiᵀ M phi = 1`
/// (deflections in m per unit modal coordinate, which is in m·√kg).
#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    /// Circular frequency (rad/s).
    pub omega: f64,
    /// Mass-normalised shape over the free DOFs.
    pub shape: DVector<f64>,
}

/// The `count` lowest modes of `(K, M)`, lowest first, each signed so that its first entry of
/// magnitude above 1e-6 of its largest is positive (a simply supported span's sine modes thus
/// start with a positive slope, as `sin(j pi x / L)` does). `None` when `M` is not positive
/// definite (never for a mesh with a positive mass everywhere).
pub fn lowest(k: &DMatrix<f64>, m: &DMatrix<f64>, count: usize) -> Option<Vec<Mode>> {
    let l = m.clone().cholesky()?.l();
    let l_inv = l.clone().try_inverse()?;
    let mut a = &l_inv * k * l_inv.transpose();
    // Symmetric to the last bit, as the eigen-solver assumes.
    let a_t = a.transpose();
    a = (a + a_t) * 0.5;
    let eigen = a.symmetric_eigen();
    let mut order: Vec<usize> = (0..eigen.eigenvalues.len()).collect();
    order.sort_by(|&i, &j| eigen.eigenvalues[i].total_cmp(&eigen.eigenvalues[j]));
    let lt_inv = l_inv.transpose();
    Some(
        order
            .into_iter()
            .take(count)
            .map(|i| {
                let mut shape = &lt_inv * eigen.eigenvectors.column(i);
                let big = shape.amax();
                if let Some(first) = shape.iter().find(|v| v.abs() > 1e-6 * big) {
                    if *first < 0.0 {
                        shape = -shape;
                    }
                }
                Mode {
                    omega: eigen.eigenvalues[i].max(0.0).sqrt(),
                    shape,
                }
            })
            .collect(),
    )
}
