//! The Euler–Bernoulli beam element with Hermite cubic shape functions (docs/physics.md §1.1):
//! its shape functions and their derivatives, and its stiffness and consistent mass matrices over
//! a section that may change along the element, integrated exactly by Gauss–Legendre quadrature.
//!
//! An element of length `h` has the DOFs `[w_a, theta_a, w_b, theta_b]` (deflection, m, upward,
//! and slope `dw/dx`) at its ends `a` (left) and `b` (right).

/// Hermite cubic shape functions at `xi` in [0, 1] of an element of length `h` (m): `w(x) = N · d`.
#[inline(always)]
pub fn shape(xi: f64, h: f64) -> [f64; 4] {
    let (x2, x3) = (xi * xi, xi * xi * xi);
    [
        1.0 - 3.0 * x2 + 2.0 * x3,
        h * (xi - 2.0 * x2 + x3),
        3.0 * x2 - 2.0 * x3,
        h * (x3 - x2),
    ]
}

/// First derivatives `dN/dx` (1/m for the deflection DOFs, - for the slopes) at `xi`.
#[inline(always)]
pub fn slope(xi: f64, h: f64) -> [f64; 4] {
    let x2 = xi * xi;
    [
        6.0 * (x2 - xi) / h,
        1.0 - 4.0 * xi + 3.0 * x2,
        6.0 * (xi - x2) / h,
        3.0 * x2 - 2.0 * xi,
    ]
}

/// Second derivatives `d²N/dx²` (1/m², 1/m) at `xi`: the curvature operator.
#[inline(always)]
pub fn curvature(xi: f64, h: f64) -> [f64; 4] {
    [
        (12.0 * xi - 6.0) / (h * h),
        (6.0 * xi - 4.0) / h,
        (6.0 - 12.0 * xi) / (h * h),
        (6.0 * xi - 2.0) / h,
    ]
}

/// Gauss–Legendre points on [0, 1] and weights, four of them: exact for polynomials of degree
/// seven, so for the mass integrand `N Nᵀ` (degree six) and the stiffness integrand (degree two)
/// over any interval where the section is constant.
const GAUSS: [(f64, f64); 4] = [
    (0.069_431_844_202_973_71, 0.173_927_422_568_726_93),
    (0.330_009_478_207_571_87, 0.326_072_577_431_273_07),
    (0.669_990_521_792_428_1, 0.326_072_577_431_273_07),
    (0.930_568_155_797_026_3, 0.173_927_422_568_726_93),
];

/// A 4 × 4 element matrix.
pub type ElementMatrix = [[f64; 4]; 4];

/// Stiffness `∫ EI N''ᵀ N'' dx` (N/m, N, N m) and consistent mass `∫ mu Nᵀ N dx` of an element
/// of length `h` (m) whose section is constant on each of `pieces`: `(from, to, EI, mu)` with
/// `from`, `to` fractions of the element in [0, 1] (covering it), EI in N m², mu in kg/m.
pub fn matrices(h: f64, pieces: &[(f64, f64, f64, f64)]) -> (ElementMatrix, ElementMatrix) {
    let mut k = [[0.0; 4]; 4];
    let mut m = [[0.0; 4]; 4];
    for &(from, to, ei, mu) in pieces {
        let len = to - from;
        for (g, w) in GAUSS {
            let xi = from + g * len;
            let weight = w * len * h;
            let (n, b) = (shape(xi, h), curvature(xi, h));
            for r in 0..4 {
                for c in 0..4 {
                    k[r][c] += weight * ei * b[r] * b[c];
                    m[r][c] += weight * mu * n[r] * n[c];
                }
            }
        }
    }
    (k, m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_element_has_the_textbook_matrices() {
        // Clough & Penzien: K = EI/h³ [12 6h -12 6h; 6h 4h² -6h 2h²; ...],
        // M = mu h / 420 [156 22h 54 -13h; 22h 4h² 13h -3h²; ...].
        let (h, ei, mu) = (2.5, 3.0e9, 1.2e4);
        let k_ref = [
            [12.0, 6.0 * h, -12.0, 6.0 * h],
            [6.0 * h, 4.0 * h * h, -6.0 * h, 2.0 * h * h],
            [-12.0, -6.0 * h, 12.0, -6.0 * h],
            [6.0 * h, 2.0 * h * h, -6.0 * h, 4.0 * h * h],
        ];
        let m_ref = [
            [156.0, 22.0 * h, 54.0, -13.0 * h],
            [22.0 * h, 4.0 * h * h, 13.0 * h, -3.0 * h * h],
            [54.0, 13.0 * h, 156.0, -22.0 * h],
            [-13.0 * h, -3.0 * h * h, -22.0 * h, 4.0 * h * h],
        ];
        // Two pieces of the same section integrate to the one-piece matrices.
        let (k, m) = matrices(h, &[(0.0, 0.3, ei, mu), (0.3, 1.0, ei, mu)]);
        for r in 0..4 {
            for c in 0..4 {
                let (kr, mr) = (ei / h.powi(3) * k_ref[r][c], mu * h / 420.0 * m_ref[r][c]);
                assert!((k[r][c] - kr).abs() < 1e-9 * ei / h.powi(3), "K {r}{c}");
                assert!((m[r][c] - mr).abs() < 1e-12 * mu * h, "M {r}{c}");
            }
        }
    }

    #[test]
    fn shape_functions_interpolate_their_dofs() {
        let h = 1.7;
        let (a, b) = (shape(0.0, h), shape(1.0, h));
        assert_eq!(a, [1.0, 0.0, 0.0, 0.0]);
        assert_eq!(b, [0.0, 0.0, 1.0, 0.0]);
        assert_eq!(slope(0.0, h), [0.0, 1.0, 0.0, 0.0]);
        assert!(slope(1.0, h)
            .iter()
            .zip([0.0, 0.0, 0.0, 1.0])
            .all(|(s, e)| (s - e).abs() < 1e-15));
        // Central differences of the shape give the slope, of the slope the curvature.
        let (xi, d) = (0.37, 1e-6);
        for i in 0..4 {
            let ds = (shape(xi + d, h)[i] - shape(xi - d, h)[i]) / (2.0 * d * h);
            let dd = (slope(xi + d, h)[i] - slope(xi - d, h)[i]) / (2.0 * d * h);
            assert!((ds - slope(xi, h)[i]).abs() < 1e-8);
            assert!((dd - curvature(xi, h)[i]).abs() < 1e-7);
        }
    }
}
