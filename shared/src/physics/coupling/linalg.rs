//! Small dense products and solves of the vehicle and contact terms (at most `MAX_DOFS` and
//! `MAX_TYRES` unknowns), without allocation; the lanes' versions apply one matrix to every run of
//! a step (docs/physics.md §4.1), each lane with the operations of the one-run product.

// Lane loops index several arrays by the same lane: written as plain index loops they read like
// the arithmetic of one run, and vectorise over the lanes.
#![allow(clippy::needless_range_loop)]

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

/// `m x` for every lane, with [`mat_vec`]'s order of operations (nalgebra's bits).
#[inline(always)]
pub(super) fn mat_vec_lanes<const R: usize, const C: usize, const L: usize>(
    m: &SMatrix<f64, R, C>,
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
pub(super) fn solve_small_lanes<const N: usize, const L: usize>(
    a: &mut [[f64; N]; N],
    b: &mut [[f64; L]; N],
) {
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
