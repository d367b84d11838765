//! Batch sizes from the scenario's own cost: a simulator study's batches are cut so that one
//! takes at most `--batch-seconds` of one core, in as few batches as that allows, from the work
//! of its slowest run (`Study::work_per_run`: time steps × modes × road harmonics) and a
//! measured cost per work unit (`--work-unit-nanoseconds`). Short batches keep every worker
//! busy to the end of a study and make progress and partial results fine-grained; the lease
//! round trip per batch is small beside seconds of work (docs/service.md §3.1). Analytic models
//! keep the study's own size (their runs cost nanoseconds). Results do not depend on the
//! batching.

use vbi_shared::study::{ModelDefinition, Study};

/// How to size the batches of a submitted study.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BatchSizing {
    /// The duration a batch aims at on one core (s).
    pub(crate) batch_seconds: f64,
    /// The measured cost of one work unit on one core (ns).
    pub(crate) work_unit_ns: f64,
    /// Rows per batch forced by `--rows-per-batch`, overriding both.
    pub(crate) rows_per_batch: Option<u32>,
}

impl BatchSizing {
    /// Base rows per batch for `study`, in [1, samples]: of a simulator study, the fewest
    /// batches per phase set whose runs each take at most the batch duration, with the rows
    /// spread evenly over them (so no phase set ends on a batch of a row or two, a lease round
    /// trip for nearly no work).
    pub(crate) fn rows(&self, study: &Study) -> u32 {
        if let Some(rows) = self.rows_per_batch {
            return rows;
        }
        if !matches!(study.definition().model, ModelDefinition::Vbi(_)) {
            return study.default_rows_per_batch();
        }
        let row_seconds = study.work_per_run() as f64
            * f64::from(study.runs_per_row())
            * self.work_unit_ns
            * 1e-9;
        let most = (self.batch_seconds / row_seconds).floor();
        let samples = study.definition().samples;
        if !most.is_finite() {
            return samples;
        }
        let most = (most as u32).clamp(1, samples);
        samples.div_ceil(samples.div_ceil(most))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table_iv(samples: u32) -> Study {
        let text = include_str!("../../../examples/paper-table-iv.json");
        let mut v: serde_json::Value = serde_json::from_str(text).unwrap();
        v["samples"] = samples.into();
        Study::from_value(&v).unwrap()
    }

    const SIZING: BatchSizing = BatchSizing {
        batch_seconds: 0.3,
        work_unit_ns: 0.03,
        rows_per_batch: None,
    };

    #[test]
    fn a_simulator_batch_takes_about_the_batch_seconds() {
        let study = table_iv(1024);
        let rows = SIZING.rows(&study);
        let seconds = f64::from(rows)
            * f64::from(study.runs_per_row())
            * study.work_per_run() as f64
            * 0.03e-9;
        assert!(seconds <= 0.3, "{rows} rows take {seconds} s");
        // The most rows that fit in 3 s, counted independently; as few batches as with them.
        let row_seconds = seconds / f64::from(rows);
        let most = (1..=1024)
            .take_while(|&r| f64::from(r) * row_seconds <= 0.3)
            .last()
            .unwrap();
        assert!(f64::from(most + 1) * row_seconds > 0.3);
        let plan = study.plan(rows);
        let per_phase_set = plan.iter().filter(|b| b.phase_set == 0).count() as u32;
        assert_eq!(
            per_phase_set,
            1024u32.div_ceil(most),
            "{rows} rows, at most {most}"
        );
        // Spread evenly: no batch is much shorter than the others.
        let shortest = plan.iter().map(|b| b.row_end - b.row_start).min().unwrap();
        assert!(
            shortest + per_phase_set >= rows,
            "{shortest} rows of {rows}"
        );
        // Clamped to the study's rows, and at least one.
        assert_eq!(SIZING.rows(&table_iv(16)), 16);
        let slow = BatchSizing {
            work_unit_ns: 1e6,
            ..SIZING
        };
        assert_eq!(slow.rows(&study), 1);
        let forced = BatchSizing {
            rows_per_batch: Some(7),
            ..SIZING
        };
        assert_eq!(forced.rows(&study), 7);
    }

    #[test]
    fn analytic_models_keep_their_own_size() {
        let study = Study::from_value(&serde_json::json!({
            "name": "t", "model": {"kind": "ishigami"}, "samples": 8192,
            "phase_sets": 1, "sampler": "sobol", "seed": 1
        }))
        .unwrap();
        assert_eq!(SIZING.rows(&study), study.default_rows_per_batch());
    }
}
