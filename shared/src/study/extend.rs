//! Extending a study (docs/statistics.md §4.4): more phase sets and more base rows per set for
//! a study that ran, reusing every run done. A base row's inputs are a function of (seed,
//! phase set, row) alone, for the Sobol' sampler (the row-th point of the set's scrambled
//! sequence) as for the random one (a counter-based stream), and nothing a run computes
//! depends on N or R; the bootstrap and the interval over sets are computed at aggregation
//! from all rows and sets. So the bigger study's batches are the old ones plus the new rows and
//! sets, and its results are those of the bigger study asked for from the start, bit for bit.

use super::definition::{ModelDefinition, StudyDefinition};
use crate::batch::BatchSpec;
use crate::validation::ValidationErrors;

/// The batches that extend a study of `old` to `new` (the same definition but for more
/// `phase_sets` and/or `samples`): rows `old.samples .. new.samples` of each old phase set,
/// then every row of each new one, `rows_per_batch` rows a batch. Refuses, naming the field,
/// a study whose phase sets are not its own (variants, speed maps, a speed sweep), a target
/// study, and anything but a growth.
pub(crate) fn plan(
    old: &StudyDefinition,
    new: &StudyDefinition,
    rows_per_batch: u32,
) -> Result<Vec<BatchSpec>, ValidationErrors> {
    let mut errors = ValidationErrors::new();
    let plain = match &old.model {
        ModelDefinition::SpeedSweep(_) => false,
        ModelDefinition::Vbi(v) => v.variants.is_none() && v.speed_map.is_none(),
        _ => true,
    };
    if !plain {
        errors.push(
            "phase_sets",
            "only a plain sensitivity study can be extended: a speed sweep has no phase sets, \
             and a study of variants or with a speed map lays its sub-studies' sets end to end",
        );
    }
    if old.target.is_some() {
        errors.push(
            "phase_sets",
            "a target study adds its own phase sets until its target is met",
        );
    }
    errors.check(
        new.phase_sets >= old.phase_sets,
        "phase_sets",
        format!(
            "must be at least the study's {} (an extension adds phase sets), got {}",
            old.phase_sets, new.phase_sets
        ),
    );
    errors.check(
        new.samples >= old.samples,
        "samples",
        format!(
            "must be at least the study's {} (an extension adds base rows), got {}",
            old.samples, new.samples
        ),
    );
    errors.check(
        new.phase_sets > old.phase_sets || new.samples > old.samples,
        "phase_sets",
        format!(
            "give more phase_sets than {} or more samples than {}",
            old.phase_sets, old.samples
        ),
    );
    errors.into_result(())?;
    let step = rows_per_batch.max(1);
    let rows = |phase_set: u32, from: u32| {
        (from..new.samples)
            .step_by(step as usize)
            .map(move |row_start| BatchSpec {
                phase_set,
                row_start,
                row_end: (row_start + step).min(new.samples),
            })
    };
    Ok((0..new.phase_sets)
        .flat_map(|r| rows(r, if r < old.phase_sets { old.samples } else { 0 }))
        .collect())
}
