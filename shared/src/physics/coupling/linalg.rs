//! Small dense solves of the contact forces (at most `MAX_TYRES` unknowns), without allocation.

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
