//! The index tables of results documents: one row per group with SALib's key names.

use super::bootstrap::Estimate;
use super::estimators::RowLayout;
use serde::{Deserialize, Serialize};

/// First-order and total-effect indices of one group, with their interval half-widths.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[allow(non_snake_case)]
pub struct GroupIndices {
    /// Group name.
    pub name: String,
    /// First-order index.
    pub S1: f64,
    /// Half-width of its confidence interval.
    pub S1_conf: f64,
    /// Total-effect index.
    pub ST: f64,
    /// Half-width of its confidence interval.
    pub ST_conf: f64,
}

/// A square matrix over groups with values above the diagonal only (`null` elsewhere), as
/// SALib's `S2` (which holds NaN there).
pub type PairMatrix = Vec<Vec<Option<f64>>>;

/// Indices of every group, with second-order indices when the design has them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[allow(non_snake_case)]
pub struct IndexTable {
    /// One entry per group, in definition order.
    pub groups: Vec<GroupIndices>,
    /// Second-order indices `S2[g][h]`, `g < h`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "openapi", schema(value_type = Option<Vec<Vec<Option<f64>>>>))]
    pub S2: Option<PairMatrix>,
    /// Half-widths of their intervals.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "openapi", schema(value_type = Option<Vec<Vec<Option<f64>>>>))]
    pub S2_conf: Option<PairMatrix>,
}

impl IndexTable {
    /// The table of `estimate` for groups `names`.
    pub fn new(names: &[String], estimate: &Estimate, layout: RowLayout) -> Self {
        let groups = names
            .iter()
            .enumerate()
            .map(|(g, name)| GroupIndices {
                name: name.clone(),
                S1: estimate.value.s1[g],
                S1_conf: estimate.conf.s1[g],
                ST: estimate.value.st[g],
                ST_conf: estimate.conf.st[g],
            })
            .collect();
        let (s2, s2_conf) = if layout.second_order {
            (
                Some(pair_matrix(layout.groups, &estimate.value.s2)),
                Some(pair_matrix(layout.groups, &estimate.conf.s2)),
            )
        } else {
            (None, None)
        };
        Self {
            groups,
            S2: s2,
            S2_conf: s2_conf,
        }
    }
}

/// Spreads row-major pair values `g < h` into a `groups x groups` matrix.
pub(crate) fn pair_matrix(groups: usize, pairs: &[f64]) -> PairMatrix {
    let mut m = vec![vec![None; groups]; groups];
    let mut p = 0;
    for (g, row) in m.iter_mut().enumerate() {
        for cell in row.iter_mut().skip(g + 1) {
            *cell = Some(pairs[p]);
            p += 1;
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::pair_matrix;

    #[test]
    fn pairs_fill_the_upper_triangle_row_by_row() {
        let m = pair_matrix(3, &[1.0, 2.0, 3.0]);
        assert_eq!(m[0], vec![None, Some(1.0), Some(2.0)]);
        assert_eq!(m[1], vec![None, None, Some(3.0)]);
        assert_eq!(m[2], vec![None, None, None]);
    }
}
