//! Speed sweeps as studies (docs/physics.md §6.1): the grid points are the rows of one phase set,
//! each with one run per realisation, so plan, evaluate and aggregate work as for a sensitivity
//! study.

use super::batches::{check_spec, complete_phase_sets, Shape};
use super::*;
use crate::batch::{BatchOutput, BatchSpec};
use crate::sweep::results::SweepResults;
use crate::sweep::SpeedSweep;
use crate::validation::ValidationErrors;
use std::ops::ControlFlow;

/// A validated speed sweep, prepared to evaluate batches.
#[derive(Debug)]
pub struct SweepStudy {
    pub(super) definition: StudyDefinition,
    pub(super) sweep: SpeedSweep,
}

impl SweepStudy {
    /// Validates a speed sweep's definition and prepares its bridges.
    pub fn new(definition: StudyDefinition) -> Result<Self, ValidationErrors> {
        let ModelDefinition::SpeedSweep(model) = &definition.model else {
            return Err(ValidationErrors::single(
                "model.kind",
                "must be \"speed_sweep\" for a speed study",
            ));
        };
        let mut errors = ValidationErrors::new();
        prepare::check_name(&definition.name, &mut errors);
        let selected = prepare::select_outputs(definition.outputs.as_deref(), &mut errors);
        let sweep = SpeedSweep::prepare(model, selected, definition.seed, &mut errors);
        match sweep {
            Some(sweep) if errors.is_empty() => Ok(Self { definition, sweep }),
            _ => Err(errors),
        }
    }

    /// Phase sets, rows, runs per row and outputs, as batches are checked against them.
    pub fn shape(&self) -> Shape {
        Shape {
            phase_sets: 1,
            rows: self.sweep.points(),
            runs_per_row: self.sweep.runs_per_point(),
            outputs: self.sweep.output_names().len(),
        }
    }

    /// Runs one batch of grid points; `observer` is called after each point.
    pub fn evaluate(
        &self,
        batch: &BatchSpec,
        observer: &mut dyn FnMut(u64) -> ControlFlow<()>,
    ) -> Result<Option<BatchOutput>, EvaluationError> {
        let shape = self.shape();
        check_spec(batch, shape)?;
        let per_row = shape.runs_per_row as usize * shape.outputs;
        let rows = (batch.row_end - batch.row_start) as usize;
        let mut values = Vec::with_capacity(rows * per_row);
        let mut done = 0u64;
        for point in batch.row_start..batch.row_end {
            let start = values.len();
            self.sweep
                .evaluate_point(point, &mut values)
                .map_err(|e| EvaluationError::Model {
                    place: RunPlace {
                        phase_set: 0,
                        row: point,
                        run: e.run.clone(),
                    },
                    source: e.source,
                })?;
            if let Some(i) = values[start..].iter().position(|v| !v.is_finite()) {
                return Err(EvaluationError::NonFiniteOutput {
                    place: RunPlace {
                        phase_set: 0,
                        row: point,
                        run: format!("realisation {}", i / shape.outputs),
                    },
                    output: self.sweep.output_names()[i % shape.outputs].clone(),
                    value: values[start + i],
                });
            }
            done += u64::from(shape.runs_per_row);
            if observer(done).is_break() {
                return Ok(None);
            }
        }
        Ok(Some(BatchOutput {
            batch: *batch,
            values,
        }))
    }

    /// Combines batch outputs given in any order into the sweep's results document; while a
    /// point is missing the results are partial and hold no outputs.
    pub fn aggregate(&self, outputs: &[BatchOutput]) -> Result<SweepResults, AggregationError> {
        let shape = self.shape();
        let complete = complete_phase_sets(outputs, shape)?;
        let runs_completed = outputs
            .iter()
            .map(|b| (b.values.len() / shape.outputs) as u64)
            .sum();
        let mut echo = serde_json::json!({
            "name": self.definition.name,
            "model": self.definition.model,
            "seed": self.definition.seed,
        });
        if let Some(o) = &self.definition.outputs {
            echo["outputs"] = serde_json::json!(o);
        }
        Ok(SweepResults {
            name: self.definition.name.clone(),
            kind: "speed_sweep".to_string(),
            partial: complete.is_empty(),
            points: shape.rows,
            realisations: self.sweep.realisations(),
            runs_completed,
            total_runs: u64::from(shape.rows) * u64::from(shape.runs_per_row),
            span: self.sweep.span(),
            mass_per_length: self.sweep.mass_per_length(),
            speeds: self.sweep.speeds().to_vec(),
            omega_s: self.sweep.omega_s().to_vec(),
            bridges: self.sweep.bridges().to_vec(),
            notes: self.sweep.notes(),
            outputs: complete
                .get(&0)
                .map(|values| self.sweep.outputs(values))
                .unwrap_or_default(),
            definition: echo,
        })
    }
}

#[cfg(test)]
mod tests;
