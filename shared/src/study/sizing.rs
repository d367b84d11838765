//! Batch sizes from a study's own cost, the one model the server and `vbi-worker study` share: a
//! simulator study's batches (a sensitivity study's or a speed sweep's) are cut so that one
//! takes at most [`BatchSizing::batch_seconds`] of one core, in as few batches as that allows,
//! from the work of its slowest run ([`Study::work_per_run`]: time steps × modes × road
//! harmonics) and a measured cost per work unit ([`BatchSizing::work_unit_ns`]). Short batches
//! keep every worker busy to the end of a study and make progress and partial results
//! fine-grained; the lease round trip per batch is small beside them (docs/service.md §3.1).
//! An analytic model's runs cost nanoseconds: its batches are sized by the values they carry.
//! Results do not depend on the batching.

use super::Study;

/// Output values an analytic-model batch holds at most (its runs cost nanoseconds, so the size
/// of the document that carries a batch's outputs sets its size).
const ANALYTIC_BATCH_VALUES: u64 = 50_000;

/// How to size the batches of a study.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatchSizing {
    /// The duration a simulator batch aims at on one core (s).
    pub batch_seconds: f64,
    /// The measured cost of one work unit on one core (ns).
    pub work_unit_ns: f64,
    /// Base rows per batch forced by the user, overriding both.
    pub rows_per_batch: Option<u32>,
}

impl BatchSizing {
    /// The defaults: 0.3 s batches of 0.03 ns work units. A run of the paper's Table IV
    /// (1.77e7 work units) was measured at about 2 100 runs/s a core, 0.027 ns a unit; so a
    /// batch of that study holds 0.25 s of work, and its 1 024 base rows of 5 runs make 120
    /// batches per phase set.
    pub const DEFAULT: BatchSizing = BatchSizing {
        batch_seconds: 0.3,
        work_unit_ns: 0.03,
        rows_per_batch: None,
    };

    /// Base rows per batch for `study`, in [1, rows of a phase set] unless forced: of a
    /// simulator study, the fewest batches per phase set whose runs each take at most the batch
    /// duration, with the rows spread evenly over them (so no phase set ends on a batch of a
    /// row or two, a lease round trip for nearly no work); of an analytic model, as many rows
    /// as carry at most 50 000 output values.
    pub fn rows(&self, study: &Study) -> u32 {
        if let Some(rows) = self.rows_per_batch {
            return rows;
        }
        let rows = study.rows_per_phase_set();
        let runs = f64::from(study.runs_per_row());
        if !study.simulates() {
            let values = runs * study.output_names().len() as f64;
            let most = (ANALYTIC_BATCH_VALUES as f64 / values).floor();
            return (most as u32).clamp(1, rows);
        }
        let row_seconds = study.work_per_run() as f64 * runs * self.work_unit_ns * 1e-9;
        let most = (self.batch_seconds / row_seconds).floor();
        if !most.is_finite() {
            return rows;
        }
        let most = (most as u32).clamp(1, rows);
        rows.div_ceil(rows.div_ceil(most))
    }
}

impl Default for BatchSizing {
    fn default() -> Self {
        Self::DEFAULT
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
    fn the_defaults_are_the_documented_ones() {
        assert_eq!(BatchSizing::default(), SIZING);
    }

    #[test]
    fn a_simulator_batch_takes_about_the_batch_seconds() {
        let study = table_iv(1024);
        let rows = SIZING.rows(&study);
        let seconds = f64::from(rows)
            * f64::from(study.runs_per_row())
            * study.work_per_run() as f64
            * 0.03e-9;
        assert!(seconds <= 0.3, "{rows} rows take {seconds} s");
        // The most rows that fit in 0.3 s, counted independently; as few batches as with them.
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
    fn a_sweeps_batches_are_sized_by_its_grid_points_work() {
        let study = Study::from_value(&serde_json::json!({"name": "t", "model": {
            "kind": "speed_sweep",
            "scenario": {"bridge": {"span": 20.0, "modes": 3},
                         "vehicle": {"kind": "quarter_car", "sprung_mass": 4000.0,
                                     "suspension_stiffness": 4.0e5, "suspension_damping": 1.0e4,
                                     "unsprung_mass": 500.0, "tyre_stiffness": 2.0e6,
                                     "tyre_damping": 0.0},
                         "road": {"class": "B", "frequencies": 30}},
            "speed": {"min": 12.0, "max": 20.0, "count": 50},
            "bridge_frequency": {"min_hz": 3.0, "max_hz": 4.0, "count": 4},
            "realisations": 2}, "seed": 5}))
        .unwrap();
        let point_seconds =
            |sizing: &BatchSizing| 2.0 * study.work_per_run() as f64 * sizing.work_unit_ns * 1e-9;
        // Batches of about 3 grid points: at most 3 fit, and 200 points make 67 batches of 3.
        let sizing = BatchSizing {
            batch_seconds: 3.5 * point_seconds(&SIZING),
            ..SIZING
        };
        assert_eq!(sizing.rows(&study), 3);
        assert_eq!(study.plan(sizing.rows(&study)).len(), 67);
        // The whole grid in one batch when it fits; one point a batch at the least.
        let roomy = BatchSizing {
            batch_seconds: 1e3 * 200.0 * point_seconds(&SIZING),
            ..SIZING
        };
        assert_eq!(roomy.rows(&study), 200);
        let tight = BatchSizing {
            batch_seconds: 0.5 * point_seconds(&SIZING),
            ..SIZING
        };
        assert_eq!(tight.rows(&study), 1);
    }

    #[test]
    fn analytic_models_are_sized_by_the_values_a_batch_carries() {
        let study = Study::from_value(&serde_json::json!({
            "name": "t", "model": {"kind": "ishigami"}, "samples": 8192,
            "phase_sets": 1, "sampler": "sobol", "seed": 1
        }))
        .unwrap();
        // 3 groups, first order: 5 runs of 1 output a row; 50 000 values are 10 000 rows,
        // clamped to the study's 8 192, whatever the simulator's cost.
        assert_eq!(SIZING.rows(&study), 8192);
        let study = Study::from_value(&serde_json::json!({
            "name": "t", "model": {"kind": "g_function", "a": vec![0.0; 20]}, "samples": 8192,
            "phase_sets": 1, "second_order": true, "seed": 1
        }))
        .unwrap();
        // 20 inputs, second order: 42 runs a row; 50 000 / 42 = 1 190.5.
        assert_eq!(SIZING.rows(&study), 1190);
        let slow = BatchSizing {
            work_unit_ns: 1e6,
            ..SIZING
        };
        assert_eq!(slow.rows(&study), 1190);
    }
}
