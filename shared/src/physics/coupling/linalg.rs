//! Small dense products and solves of the vehicle and contact terms (at most `MAX_DOFS` and
//! `MAX_TYRES` unknowns), without allocation.

use super::{ByTyre, Square, MAX_DOFS, MAX_TYRES};
use nalgebra::{DMatrix, SMatrix, SVector};

/// The inverse of an n x n matrix, padded with zeros to [`MAX_DOFS`] x [`MAX_DOFS`]; `None` when
/// it is singular. Inverted at its own size, so the padding never makes it singular.
pub(crate) fn padded_inverse(a: &DMatrix<f64>) -> Option<Square> {
    let n = a.nrows();
    let mut out = Square::zeros();
    if n > 0 {
        let inv = a.clone().try_inverse()?;
        out.view_mut((0, 0), (n, n)).copy_from(&inv);
    }
    Some(out)
}

/// An n x n matrix padded with zeros to [`MAX_DOFS`] x [`MAX_DOFS`].
pub(crate) fn padded(a: &DMatrix<f64>) -> Square {
    let n = a.nrows();
    let mut out = Square::zeros();
    out.view_mut((0, 0), (n, n)).copy_from(a);
    out
}

/// The columns of `a` at the DOFs the first `tyres` tyres carry (`dof`), each scaled by its
/// tyre's `scale`: `a E diag(scale)`, padded to [`MAX_TYRES`] columns.
pub(crate) fn select_tyres(
    a: &Square,
    dof: &[usize; MAX_TYRES],
    scale: &[f64; MAX_TYRES],
    tyres: usize,
) -> ByTyre {
    let mut z = ByTyre::zeros();
    for t in 0..tyres {
        for r in 0..MAX_DOFS {
            z[(r, t)] = a[(r, dof[t])] * scale[t];
        }
    }
    z
}

/// `m x` for fixed sizes, inlined and unrolled, with nalgebra's order of operations (column by
/// column: `y = m_0 x_0`, then `y += m_j x_j`), so it gives the same bits as `m * x`.
#[inline(always)]
pub(crate) fn mat_vec<const R: usize, const C: usize>(
    m: &SMatrix<f64, R, C>,
    x: &SVector<f64, C>,
) -> SVector<f64, R> {
    let (m, x) = (m.as_slice(), x.as_slice());
    let mut y = [0.0; R];
    for (i, y) in y.iter_mut().enumerate() {
        *y = m[i] * x[0];
    }
    for j in 1..C {
        for (i, y) in y.iter_mut().enumerate() {
            *y += m[j * R + i] * x[j];
        }
    }
    SVector::from(y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_product_gives_nalgebras_bits() {
        let m = nalgebra::SMatrix::<f64, 8, 5>::from_fn(|r, c| {
            ((r * 5 + c) as f64 * 0.731).sin() * 10f64.powi((r % 3) as i32 - 1)
        });
        let x = nalgebra::SVector::<f64, 5>::from_fn(|r, _| (r as f64 * 1.37).cos() / 3.0);
        let y = mat_vec(&m, &x);
        let z = m * x;
        for i in 0..8 {
            assert_eq!(
                y[i].to_bits(),
                z[i].to_bits(),
                "row {i}: {} vs {}",
                y[i],
                z[i]
            );
        }
    }
}
