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

/// Solves the `N x N` system `a x = b` in place (`b` becomes `x`, `a` is overwritten) by Gaussian
/// elimination with partial pivoting. `N` is a constant, so every loop is unrolled and free of
/// bounds checks; the operations and their order are those of the textbook loop, so the result
/// does not depend on how the compiler vectorises it.
#[inline(always)]
pub(crate) fn solve_small<const N: usize>(a: &mut [[f64; N]; N], b: &mut [f64; N]) {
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
        for r in c + 1..N {
            let f = a[r][c] * inv;
            if f != 0.0 {
                for k in c + 1..N {
                    a[r][k] -= f * pivot[k];
                }
                b[r] -= f * b[c];
            }
        }
    }
    for c in (0..N).rev() {
        let mut s = b[c];
        for k in c + 1..N {
            s -= a[c][k] * b[k];
        }
        b[c] = s * a[c][c];
    }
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

    #[test]
    fn small_solver_matches_nalgebra() {
        let m = [
            [0.0, 2.0, 1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0, 3.0, 0.0],
            [4.0, 0.0, 1.0, 0.0, 1.0],
            [0.0, 1.0, 0.0, 1.0, 2.0],
            [1.0, 0.0, 2.0, 0.0, 1.0],
        ];
        let rhs = [1.0, -2.0, 0.5, 3.0, 0.25];
        let (mut a, mut b) = (m, rhs);
        solve_small(&mut a, &mut b);
        let na = nalgebra::Matrix5::from_fn(|r, c| m[r][c]);
        let x = na
            .lu()
            .solve(&nalgebra::Vector5::from_column_slice(&rhs))
            .unwrap();
        for i in 0..5 {
            assert!((b[i] - x[i]).abs() < 1e-12);
        }
    }
}
