//! Helpers the study integration tests share: a study from its definition, and the outputs of
//! a plan's batches computed in one process.

use serde_json::Value;
use std::ops::ControlFlow;
use vbi_shared::batch::{BatchOutput, BatchSpec};
use vbi_shared::study::Study;

/// The study of `def`; panics with the validation errors of a bad one.
pub fn study(def: &Value) -> Study {
    Study::from_value(def).unwrap_or_else(|e| panic!("{e}"))
}

/// Every batch of `plan` evaluated in order, as a worker would.
pub fn evaluate(study: &Study, plan: &[BatchSpec]) -> Vec<BatchOutput> {
    plan.iter()
        .map(|b| {
            study
                .evaluate(b, &mut |_| ControlFlow::Continue(()))
                .unwrap()
                .unwrap()
        })
        .collect()
}
