//! A finished design in SALib's layout (docs/statistics.md §7): a problem dictionary and,
//! per complete phase set, the input matrix X and each output's Y in SALib's row order
//! (per base row `A_j, AB_1j .. AB_Gj, [BA_1j .. BA_Gj,] B_j`), so SALib re-analyses it.

use super::sensitivity::SensitivityStudy;
use super::{AggregationError, Study};
use crate::batch::BatchOutput;
use crate::sensitivity::models::Law;
use crate::sensitivity::salib::SalibProblem;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A study's design and outputs in SALib's layout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SalibExport {
    /// SALib's problem dictionary: names, bounds, groups, distributions of X's columns.
    pub problem: SalibProblem,
    /// Whether the rows include BA_g (`calc_second_order=True` in SALib).
    pub second_order: bool,
    /// Output names, the keys of each phase set's `y`.
    pub outputs: Vec<String>,
    /// One SALib design per complete phase set.
    pub phase_sets: Vec<SalibPhaseSet>,
}

/// One phase set's design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SalibPhaseSet {
    /// Phase set index.
    pub phase_set: u32,
    /// The phase set's fixed phases `Phi_k` (rad); empty when there are none.
    pub phases: Vec<f64>,
    /// Inputs, one row per run in SALib's order, one column per problem variable.
    pub x: Vec<Vec<f64>>,
    /// Outputs per output name, one per row of `x`.
    pub y: BTreeMap<String, Vec<f64>>,
}

impl Study {
    /// The problem dictionary of a sensitivity study's inputs (see
    /// [`Study::salib_export`]); a speed sweep has no random inputs, and an empty problem.
    pub fn salib_problem(&self) -> SalibProblem {
        match self.sensitivity() {
            Ok(s) => s.salib_problem(),
            Err(_) => SalibProblem {
                num_vars: 0,
                names: Vec::new(),
                bounds: Vec::new(),
                groups: None,
                dists: None,
                notes: Some("a speed sweep has no random inputs".to_string()),
            },
        }
    }

    /// A sensitivity study's design and outputs in SALib's layout, for every complete phase set
    /// among `outputs` (any order, as for [`Study::aggregate`]); a speed sweep has none.
    /// A study of variants gives every variant's phase sets, numbered as in its plan.
    pub fn salib_export(&self, outputs: &[BatchOutput]) -> Result<SalibExport, AggregationError> {
        match &self.kind {
            super::Kind::Variants(v) => v.salib_export(outputs),
            super::Kind::SpeedMap(m) => m.salib_export(outputs),
            _ => self.sensitivity()?.salib_export(outputs),
        }
    }
}

impl SensitivityStudy {
    /// The problem dictionary of this study's inputs. Uniform inputs are given in their units
    /// with their bounds; a Rayleigh input `U_k` is given as its probability `u_k` in [0, 1]
    /// (`U_k = sqrt(-2 ln(1 - u_k))`), so that every column is SALib's `unif`.
    pub fn salib_problem(&self) -> SalibProblem {
        let inputs = self.model.inputs();
        let mut group_of = vec![String::new(); inputs.len()];
        for g in &self.groups {
            for &i in &g.group.members {
                group_of[i] = g.group.name.clone();
            }
        }
        let bounds = inputs
            .iter()
            .map(|i| match i.law {
                Law::Uniform { min, max } => [min, max],
                Law::Rayleigh => [0.0, 1.0],
            })
            .collect();
        let rayleigh = inputs.iter().any(|i| i.law == Law::Rayleigh);
        SalibProblem {
            num_vars: inputs.len(),
            names: inputs.iter().map(|i| i.name.clone()).collect(),
            bounds,
            groups: Some(group_of),
            dists: Some(vec!["unif".to_string(); inputs.len()]),
            notes: rayleigh.then(|| {
                "Columns U_k hold the probability u_k of the standard Rayleigh variate \
                 U_k = sqrt(-2 ln(1 - u_k)); speed is in m/s; Phi_k in rad."
                    .to_string()
            }),
        }
    }

    /// The design's inputs and outputs in SALib's layout, for every complete phase set among
    /// `outputs` (any order).
    pub fn salib_export(&self, outputs: &[BatchOutput]) -> Result<SalibExport, AggregationError> {
        let complete = self.complete_phase_sets(outputs)?;
        let d = self.design.inputs();
        let runs = self.layout().runs_per_row();
        let names = self.model.outputs();
        let uniform: Vec<bool> = self
            .model
            .inputs()
            .iter()
            .map(|i| matches!(i.law, Law::Uniform { .. }))
            .collect();
        let phase_sets = complete
            .into_iter()
            .map(|(r, values)| {
                let ps = self.design.phase_set(r);
                let (mut a, mut b) = (vec![0.0; d], vec![0.0; d]);
                let (mut u, mut x) = (vec![0.0; d], vec![0.0; d]);
                let mut rows = Vec::with_capacity(self.definition.samples as usize * runs);
                for row in 0..self.definition.samples {
                    ps.base_row(row, &mut a, &mut b);
                    for t in 0..runs {
                        ps.mix(t, &a, &b, &mut u);
                        ps.run_inputs(t, &a, &b, &mut x);
                        rows.push(
                            (0..d)
                                .map(|i| if uniform[i] { x[i] } else { u[i] })
                                .collect(),
                        );
                    }
                }
                let y = names
                    .iter()
                    .enumerate()
                    .map(|(o, name)| {
                        let col = values
                            .iter()
                            .skip(o)
                            .step_by(names.len())
                            .copied()
                            .collect();
                        (name.clone(), col)
                    })
                    .collect();
                SalibPhaseSet {
                    phase_set: r,
                    phases: ps.phases().to_vec(),
                    x: rows,
                    y,
                }
            })
            .collect();
        Ok(SalibExport {
            problem: self.salib_problem(),
            second_order: self.definition.second_order,
            outputs: names.to_vec(),
            phase_sets,
        })
    }
}
