//! SALib's Sobol' estimators (SALib 1.6 `sobol.analyze`), on outputs in SALib's row order.
//!
//! Per base row `j` a design holds `A_j, AB_1j .. AB_Gj, [BA_1j .. BA_Gj,] B_j`. The estimators
//! are written as *moments* — a variance and one numerator per index — because averaging over
//! phase sets needs the numerators (the pooled estimate) as well as the ratios:
//! - `V` = population variance of the `2N` values `f(A), f(B)`;
//! - first order (Saltelli 2010): `mean_j[f(B)_j (f(AB_g)_j - f(A)_j)]`;
//! - total (Jansen 1999): `mean_j[(f(A)_j - f(AB_g)_j)^2] / 2`;
//! - second order (Saltelli 2002): `mean_j[f(BA_g)_j f(AB_h)_j - f(A)_j f(B)_j]`, from which
//!   `S2_gh = that / V - S1_g - S1_h`.
//!
//! A variance at or below machine epsilon gives indices of 0, as in SALib (constant outputs).

/// Where the runs of one base row sit in a design's outputs (SALib's order).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RowLayout {
    /// Number of groups `G`.
    pub groups: usize,
    /// Whether the BA_g runs are present (second-order indices).
    pub second_order: bool,
}

impl RowLayout {
    /// Runs per base row: `G + 2`, or `2G + 2` with second-order runs.
    pub fn runs_per_row(&self) -> usize {
        if self.second_order {
            2 * self.groups + 2
        } else {
            self.groups + 2
        }
    }

    /// Position of run A within a row.
    pub fn a(&self) -> usize {
        0
    }

    /// Position of run AB_g within a row.
    pub fn ab(&self, g: usize) -> usize {
        1 + g
    }

    /// Position of run BA_g within a row (second-order designs only).
    pub fn ba(&self, g: usize) -> usize {
        1 + self.groups + g
    }

    /// Position of run B within a row.
    pub fn b(&self) -> usize {
        self.runs_per_row() - 1
    }

    /// Number of second-order pairs `g < h`.
    pub fn pairs(&self) -> usize {
        if self.second_order {
            self.groups * (self.groups.saturating_sub(1)) / 2
        } else {
            0
        }
    }
}

/// The variance and index numerators of one design (or of one bootstrap resample of it), in
/// the units of the outputs squared.
#[derive(Debug, Clone, PartialEq)]
pub struct Moments {
    /// Population variance of `f(A), f(B)`.
    pub variance: f64,
    /// First-order numerators, one per group.
    pub first: Vec<f64>,
    /// Total-effect numerators, one per group.
    pub total: Vec<f64>,
    /// Second-order numerators for pairs `g < h` in row-major order (empty without them).
    pub second: Vec<f64>,
}

/// Sensitivity indices of one design or of an average of designs.
#[derive(Debug, Clone, PartialEq)]
pub struct Indices {
    /// First-order indices, one per group.
    pub s1: Vec<f64>,
    /// Total-effect indices, one per group.
    pub st: Vec<f64>,
    /// Second-order indices for pairs `g < h`, row-major (empty without them).
    pub s2: Vec<f64>,
}

impl Moments {
    /// All-zero moments of a layout: the neutral element of [`Moments::add_scaled`].
    pub fn zero(layout: RowLayout) -> Self {
        Self {
            variance: 0.0,
            first: vec![0.0; layout.groups],
            total: vec![0.0; layout.groups],
            second: vec![0.0; layout.pairs()],
        }
    }

    /// Moments of the rows `rows` (indices of base rows, repeats allowed) of standardised
    /// outputs `y` in SALib's order.
    pub fn of_rows(y: &[f64], layout: RowLayout, rows: &[usize]) -> Self {
        let step = layout.runs_per_row();
        let n = rows.len() as f64;
        let (a, b) = (layout.a(), layout.b());
        let mean = rows
            .iter()
            .map(|&j| y[j * step + a] + y[j * step + b])
            .sum::<f64>()
            / (2.0 * n);
        let mut m = Self::zero(layout);
        for &j in rows {
            let r = &y[j * step..(j + 1) * step];
            let (ya, yb) = (r[a], r[b]);
            m.variance += (ya - mean).powi(2) + (yb - mean).powi(2);
            for g in 0..layout.groups {
                let yab = r[layout.ab(g)];
                m.first[g] += yb * (yab - ya);
                m.total[g] += (ya - yab).powi(2);
            }
            if layout.second_order {
                let mut p = 0;
                for g in 0..layout.groups {
                    let yba = r[layout.ba(g)];
                    for h in g + 1..layout.groups {
                        m.second[p] += yba * r[layout.ab(h)] - ya * yb;
                        p += 1;
                    }
                }
            }
        }
        m.variance /= 2.0 * n;
        m.first.iter_mut().for_each(|x| *x /= n);
        m.total.iter_mut().for_each(|x| *x /= 2.0 * n);
        m.second.iter_mut().for_each(|x| *x /= n);
        m
    }

    /// Adds `weight * other` to these moments (pooling over phase sets).
    pub fn add_scaled(&mut self, other: &Moments, weight: f64) {
        self.variance += weight * other.variance;
        for (x, o) in self.first.iter_mut().zip(&other.first) {
            *x += weight * o;
        }
        for (x, o) in self.total.iter_mut().zip(&other.total) {
            *x += weight * o;
        }
        for (x, o) in self.second.iter_mut().zip(&other.second) {
            *x += weight * o;
        }
    }

    /// The indices: numerators over `V`, and 0 when `V <= epsilon` (SALib's rule).
    pub fn indices(&self, layout: RowLayout) -> Indices {
        let v = self.variance;
        let ratio = |x: f64| if v > f64::EPSILON { x / v } else { 0.0 };
        let s1: Vec<f64> = self.first.iter().map(|&x| ratio(x)).collect();
        let st = self.total.iter().map(|&x| ratio(x)).collect();
        let mut s2 = Vec::with_capacity(self.second.len());
        let mut p = 0;
        for g in 0..layout.groups {
            for h in g + 1..layout.groups {
                if layout.second_order {
                    s2.push(ratio(self.second[p]) - s1[g] - s1[h]);
                    p += 1;
                }
            }
        }
        Indices { s1, st, s2 }
    }
}

/// Outputs centred by their mean and divided by their population standard deviation, as SALib
/// does before estimating. Outputs that are all equal are constant: their standard deviation is
/// taken as exactly 0 (rounding in the mean would otherwise leave ~1e-16 and blow the rounding
/// noise up to unit variance) and the standardised outputs are all 0. Returns `(mean, std, z)`.
pub fn standardise(y: &[f64]) -> (f64, f64, Vec<f64>) {
    let n = y.len() as f64;
    let mean = y.iter().sum::<f64>() / n;
    let constant = y.iter().all(|&v| v == y[0]);
    let std = if constant {
        0.0
    } else {
        (y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt()
    };
    let z = if std > 0.0 {
        y.iter().map(|v| (v - mean) / std).collect()
    } else {
        vec![0.0; y.len()]
    };
    (mean, std, z)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tiny design (G = 2, second order, N = 3) whose numbers are easy to check by hand.
    fn tiny() -> (Vec<f64>, RowLayout) {
        let layout = RowLayout {
            groups: 2,
            second_order: true,
        };
        // Row: A, AB1, AB2, BA1, BA2, B
        let y = vec![
            1.0, 2.0, 0.0, 3.0, 1.0, 2.0, //
            0.0, 1.0, 1.0, 2.0, 0.0, 1.0, //
            2.0, 2.0, 1.0, 0.0, 2.0, 0.0,
        ];
        (y, layout)
    }

    #[test]
    fn moments_follow_the_textbook_formulas() {
        let (y, layout) = tiny();
        let m = Moments::of_rows(&y, layout, &[0, 1, 2]);
        // A = [1, 0, 2], B = [2, 1, 0]: mean 1, population variance (0+1+1+1+0+1)/6.
        assert!((m.variance - 4.0 / 6.0).abs() < 1e-15);
        // first_1 = mean(B (AB1 - A)) = (2*1 + 1*1 + 0*0)/3
        assert!((m.first[0] - 1.0).abs() < 1e-15);
        // total_2 = mean((A - AB2)^2)/2 = (1 + 1 + 1)/6
        assert!((m.total[1] - 0.5).abs() < 1e-15);
        // second_12 = mean(BA1 AB2 - A B) = ((0 - 2) + (2 - 0) + (0 - 0))/3 = 0
        assert!(m.second[0].abs() < 1e-15);
        let s = m.indices(layout);
        assert!((s.s1[0] - 1.5).abs() < 1e-14);
        assert!((s.s2[0] - (0.0 - s.s1[0] - s.s1[1])).abs() < 1e-14);
    }

    #[test]
    fn constant_outputs_give_zero_indices_not_nan() {
        let layout = RowLayout {
            groups: 3,
            second_order: true,
        };
        let (_, std, z) = standardise(&vec![4.2; 8 * 5]);
        assert_eq!(std, 0.0);
        let s = Moments::of_rows(&z, layout, &[0, 1, 2, 3, 4]).indices(layout);
        assert!(s.s1.iter().chain(&s.st).chain(&s.s2).all(|&x| x == 0.0));
    }

    #[test]
    fn repeated_rows_weigh_as_often_as_they_occur() {
        let (y, layout) = tiny();
        let twice = Moments::of_rows(&y, layout, &[0, 0, 1, 1, 2, 2]);
        let once = Moments::of_rows(&y, layout, &[0, 1, 2]);
        assert!((twice.variance - once.variance).abs() < 1e-15);
        assert!((twice.first[1] - once.first[1]).abs() < 1e-15);
    }
}
