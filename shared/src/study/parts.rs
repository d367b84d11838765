//! A study made of parts (docs/statistics.md §1.2, §1.4): sub-studies that each number their
//! phase sets `0..R`, laid end to end so that part `p` owns the study's phase sets
//! `p R .. (p + 1) R`. A batch stays a phase set and a row range, so the queue and the workers
//! need nothing new; variants and speed maps both plan this way.

use crate::batch::{BatchOutput, BatchSpec};

/// The part of a study's batch `b` among `parts` parts of `per_part` phase sets each, and the
/// batch as that part numbers it; a phase set past the last part's is given to the last, whose
/// own check refuses it.
pub(super) fn local(b: &BatchSpec, per_part: u32, parts: usize) -> (usize, BatchSpec) {
    let p = (b.phase_set / per_part).min(parts as u32 - 1);
    (
        p as usize,
        BatchSpec {
            phase_set: b.phase_set - p * per_part,
            ..*b
        },
    )
}

/// The outputs of part `p` among `outputs`, renumbered as that part numbers them.
pub(super) fn outputs_of(
    p: usize,
    outputs: &[BatchOutput],
    per_part: u32,
    parts: usize,
) -> Vec<BatchOutput> {
    outputs
        .iter()
        .filter_map(|o| {
            let (q, batch) = local(&o.batch, per_part, parts);
            (q == p).then(|| BatchOutput {
                batch,
                values: o.values.clone(),
            })
        })
        .collect()
}
