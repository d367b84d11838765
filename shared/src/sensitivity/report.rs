//! The index tables of results documents: one row per group with SALib's key names.

use super::bootstrap::Estimate;
use super::estimators::{Indices, RowLayout};
use super::over_sets::{Spread, Spreads};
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
    /// An average over phase sets: the within-set part of `S1_conf`, the bootstrap half-width
    /// over rows of the mean (docs/statistics.md §4.1); absent for one set's own indices.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub S1_conf_within: Option<f64>,
    /// An average over phase sets: the within-set part of `ST_conf`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ST_conf_within: Option<f64>,
    /// An average over phase sets: the spread of the sets' own `S1`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub S1_spread: Option<Spread>,
    /// An average over phase sets: the spread of the sets' own `ST`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ST_spread: Option<Spread>,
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
    /// An average over phase sets: the within-set part of `S2_conf`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "openapi", schema(value_type = Option<Vec<Vec<Option<f64>>>>))]
    pub S2_conf_within: Option<PairMatrix>,
    /// An average over phase sets: the spread of the sets' own `S2`, above the diagonal.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "openapi", schema(value_type = Option<Vec<Vec<Option<Spread>>>>))]
    pub S2_spread: Option<Vec<Vec<Option<Spread>>>>,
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
                S1_conf_within: None,
                ST_conf_within: None,
                S1_spread: None,
                ST_spread: None,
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
            S2_conf_within: None,
            S2_spread: None,
        }
    }

    /// The table of an average over phase sets (docs/statistics.md §4.1): `within` is the
    /// estimate with its bootstrap half-widths over rows, `honest` the half-widths over phase
    /// sets (`None` with one set: the within-set ones stand in) and `spreads` the spread of the
    /// sets' own indices.
    pub(crate) fn averaged(
        names: &[String],
        within: &Estimate,
        honest: Option<&Indices>,
        spreads: &Spreads,
        layout: RowLayout,
    ) -> Self {
        let mut table = Self::new(names, within, layout);
        for (g, row) in table.groups.iter_mut().enumerate() {
            row.S1_conf_within = Some(row.S1_conf);
            row.ST_conf_within = Some(row.ST_conf);
            if let Some(h) = honest {
                row.S1_conf = h.s1[g];
                row.ST_conf = h.st[g];
            }
            row.S1_spread = Some(spreads.s1[g]);
            row.ST_spread = Some(spreads.st[g]);
        }
        if layout.second_order {
            table.S2_conf_within = table.S2_conf.take();
            table.S2_conf = match honest {
                Some(h) => Some(pair_matrix(layout.groups, &h.s2)),
                None => table.S2_conf_within.clone(),
            };
            table.S2_spread = Some(pair_matrix_of(layout.groups, &spreads.s2));
        }
        table
    }
}

/// Spreads row-major pair values `g < h` into a `groups x groups` matrix.
pub(crate) fn pair_matrix(groups: usize, pairs: &[f64]) -> PairMatrix {
    pair_matrix_of(groups, pairs)
}

/// Spreads row-major pair items `g < h` into a `groups x groups` matrix, `None` elsewhere.
fn pair_matrix_of<T: Copy>(groups: usize, pairs: &[T]) -> Vec<Vec<Option<T>>> {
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
