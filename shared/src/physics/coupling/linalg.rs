//! Small dense solves of the contact forces (at most [`MAX_TYRES`] unknowns), without allocation.

use super::MAX_TYRES;

/// Solves the n x n system `a x = b` in place (`b` becomes `x`, `a` is overwritten) by Gaussian
/// elimination with partial pivoting; n <= [`MAX_TYRES`].
pub(crate) fn solve_small(
    a: &mut [[f64; MAX_TYRES]; MAX_TYRES],
    b: &mut [f64; MAX_TYRES],
    n: usize,
) {
    for c in 0..n {
        let mut p = c;
        for r in c + 1..n {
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
        for r in c + 1..n {
            let f = a[r][c] * inv;
            if f != 0.0 {
                let pivot = a[c];
                for (x, p) in a[r][c + 1..n].iter_mut().zip(&pivot[c + 1..n]) {
                    *x -= f * p;
                }
                b[r] -= f * b[c];
            }
        }
    }
    for c in (0..n).rev() {
        let mut s = b[c];
        for k in c + 1..n {
            s -= a[c][k] * b[k];
        }
        b[c] = s * a[c][c];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        solve_small(&mut a, &mut b, 5);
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
