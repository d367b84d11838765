//! Batch sizes from a study's own cost, the one model the server and `vbi-worker study` share: a
//! simulator study's batches (a sensitivity study's or a speed sweep's) are cut so that one
//! takes at most [`BatchSizing::batch_seconds`] of one core, in as few batches as that allows,
//! from the work of its slowest run ([`Study::work_per_run`]: time steps × modes × road
//! harmonics) and a measured cost per work unit ([`BatchSizing::work_unit_ns`]). Short batches
//! keep every worker busy to the end of a study and make progress and partial results
//! fine-grained; the lease round trip per batch is small beside them (docs/service.md §3.1).
//! An analytic model's runs cost nanoseconds: its batches are sized by the values they carry.
//! Results do not depend on the batching.
//!
//! Sized for a crowd ([`Crowd`]: the workers that will share the study and the hand-ins a
//! second the server sustains), no batch is shorter than `2 × workers / ceiling` seconds, so even
//! with every worker on the shortest batches the hand-ins stay at most half the server's ceiling
//! (the workers counted are at most the study's batches: a small study keeps only that many
//! busy); and the study's tail shrinks ([`BatchSizing::plan`]): the batches before the last ones
//! are split in two, the very last in four, so the workers' last batches end close together
//! instead of a whole batch apart (docs/service.md §6.1). Forced rows and an analytic model's
//! batches are cut as sized, tail and all. The server sizes for its active workers and its
//! `--hand-in-ceiling`, `vbi-worker study` for its threads and no ceiling ([`Crowd::local`]).

use super::Study;
use crate::batch::BatchSpec;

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
    /// batch of that study holds 86 base rows of 5 runs, 0.25 s of work, and its 1 024 rows
    /// make 12 batches per phase set, 120 in its 10 phase sets.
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

/// The crowd a study is sized for: how many workers share it and how many hand-ins a second
/// the server sustains at most (its measured ceiling, docs/service.md §6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crowd {
    /// Workers (threads) expected to compute the study at once.
    pub workers: u32,
    /// The server's ceiling of lease-and-hand-in pairs a second.
    pub ceiling_per_second: f64,
}

impl Crowd {
    /// The threads of one process computing a study alone (`vbi-worker study`): no server, so
    /// no ceiling; only the tail follows the threads.
    pub fn local(threads: u32) -> Crowd {
        Crowd {
            workers: threads.max(1),
            ceiling_per_second: f64::INFINITY,
        }
    }

    /// The shortest batch (s) that keeps the crowd's hand-ins at most half the ceiling: with
    /// every worker on batches this short, `workers / seconds <= ceiling / 2`.
    pub fn shortest_batch_seconds(&self) -> f64 {
        2.0 * f64::from(self.workers) / self.ceiling_per_second.max(f64::MIN_POSITIVE)
    }
}

/// How many pieces the last batches of a plan are cut into, from the end: the last
/// `workers` pieces are quarters of a batch, the `workers` before them halves.
const TAIL: [u32; 2] = [4, 2];

impl BatchSizing {
    /// Base rows per batch of `study` for `crowd`: as [`BatchSizing::rows`], but at least the
    /// rows that take `TAIL[0]` times the shortest batch of the workers the study keeps busy,
    /// spread evenly over a phase set, so even the tail's quarters keep the hand-ins under half
    /// the ceiling. Forced rows are kept as given; an analytic model's batches are sized by
    /// their values alone.
    pub fn rows_for(&self, study: &Study, crowd: &Crowd) -> u32 {
        let rows = self.rows(study);
        if !self.follows_crowd(study) {
            return rows;
        }
        let crowd = &self.busy(study, crowd);
        let least = TAIL[0].saturating_mul(self.shortest_rows(study, crowd));
        if rows >= least {
            return rows;
        }
        // As many batches per phase set as hold `least` rows each, the rows spread evenly
        // over them (the whole phase set when it has fewer).
        let per_set = study.rows_per_phase_set();
        per_set.div_ceil((per_set / least).max(1))
    }

    /// Every batch of `study` for `crowd`, in the order they are claimed: batches of
    /// [`BatchSizing::rows_for`] rows, then a shrinking tail (see `shrink_tail`). The same
    /// rows as `study.plan`, so the same results.
    pub fn plan(&self, study: &Study, crowd: &Crowd) -> Vec<BatchSpec> {
        self.tail(study, crowd, study.plan(self.rows_for(study, crowd)))
    }

    /// The batches that extend a study of definition `old` to `study` (see
    /// [`Study::extension_plan`]) for `crowd`: [`BatchSizing::rows_for`] rows a batch, then a
    /// shrinking tail.
    pub fn extension_plan(
        &self,
        study: &Study,
        old: &super::StudyDefinition,
        crowd: &Crowd,
    ) -> Result<Vec<BatchSpec>, crate::validation::ValidationErrors> {
        let plan = study.extension_plan(old, self.rows_for(study, crowd))?;
        Ok(self.tail(study, crowd, plan))
    }

    /// The batches of a target study's next checkpoint, the phase sets `sets`, of `rows` a
    /// batch (its first batches' rows, so every checkpoint is cut alike) for `crowd`, with a
    /// shrinking tail: each checkpoint ends on the batches its crowd finishes together.
    pub fn checkpoint_plan(
        &self,
        study: &Study,
        rows: u32,
        sets: std::ops::Range<u32>,
        crowd: &Crowd,
    ) -> Vec<BatchSpec> {
        self.tail(study, crowd, study.plan_range(rows, sets))
    }

    /// `plan` with its tail shrunk for `crowd` when the study's batches follow the crowd
    /// (sized by cost, not forced, not an analytic model's); as given otherwise.
    fn tail(&self, study: &Study, crowd: &Crowd, plan: Vec<BatchSpec>) -> Vec<BatchSpec> {
        if !self.follows_crowd(study) {
            return plan;
        }
        let crowd = &self.busy(study, crowd);
        shrink_tail(plan, crowd.workers, self.shortest_rows(study, crowd))
    }

    /// The part of `crowd` that `study` can keep busy: at most one worker per batch of
    /// [`BatchSizing::rows`] rows, so a study too small for the crowd is not cut into batches
    /// longer than its own workers' hand-ins need (fewer workers on it, fewer hand-ins).
    fn busy(&self, study: &Study, crowd: &Crowd) -> Crowd {
        let batches = study.plan(self.rows(study)).len();
        Crowd {
            workers: crowd
                .workers
                .min(u32::try_from(batches).unwrap_or(u32::MAX))
                .max(1),
            ..*crowd
        }
    }

    /// Whether `study`'s batches are sized for a crowd: a simulator study's whose rows per
    /// batch are not forced. An analytic model's runs cost nanoseconds, so its batches are
    /// sized by the values they carry, and forced rows are the user's.
    fn follows_crowd(&self, study: &Study) -> bool {
        self.rows_per_batch.is_none() && study.simulates()
    }

    /// The fewest rows of `study` that take the crowd's shortest batch, at least 1.
    fn shortest_rows(&self, study: &Study, crowd: &Crowd) -> u32 {
        let row_seconds = study.work_per_run() as f64
            * f64::from(study.runs_per_row())
            * self.work_unit_ns
            * 1e-9;
        let least = (crowd.shortest_batch_seconds() / row_seconds).ceil();
        if least.is_finite() {
            least.clamp(1.0, f64::from(u32::MAX)) as u32
        } else {
            1
        }
    }
}

/// Cuts the last batches of `plan` so its tail shrinks: going back from the end, enough
/// batches to make `workers` pieces are each cut into `TAIL[0]` pieces, then enough before
/// them into `TAIL[1]`; a batch is cut only into pieces of at least `least_rows` rows (the
/// crowd's shortest batch), fewer or none where it has not the rows. The rows covered, and
/// their order, are unchanged.
pub fn shrink_tail(plan: Vec<BatchSpec>, workers: u32, least_rows: u32) -> Vec<BatchSpec> {
    let mut out: Vec<Vec<BatchSpec>> = Vec::with_capacity(plan.len());
    let mut batches = plan.into_iter().rev();
    for pieces in TAIL {
        let wanted = workers.max(1).div_ceil(pieces);
        for batch in batches.by_ref().take(wanted as usize) {
            let fit = (batch.row_end - batch.row_start) / least_rows.max(1);
            out.push(split(batch, pieces.min(fit)));
        }
    }
    out.extend(batches.map(|b| vec![b]));
    out.into_iter().rev().flatten().collect()
}

/// `batch` cut into at most `pieces` batches of rows as even as can be.
fn split(batch: BatchSpec, pieces: u32) -> Vec<BatchSpec> {
    let rows = batch.row_end - batch.row_start;
    let pieces = pieces.min(rows).max(1);
    (0..pieces)
        .map(|i| BatchSpec {
            phase_set: batch.phase_set,
            row_start: batch.row_start + rows * i / pieces,
            row_end: batch.row_start + rows * (i + 1) / pieces,
        })
        .collect()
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

    /// A discrete-event simulation of `workers` workers of mixed speeds (worker i takes
    /// 0.8 to 1.2 times `row_seconds` a row, spread by the golden ratio) that each claim the
    /// next batch of `plan` in order as soon as they are free: the time each batch is handed
    /// in, in order of hand-in.
    fn simulate(plan: &[BatchSpec], workers: u32, row_seconds: f64) -> Vec<f64> {
        use std::cmp::Reverse;
        use std::collections::BinaryHeap;
        let pace = |i: u32| 0.8 + 0.4 * (f64::from(i) * 0.618_033_988_749_895).fract();
        // Free times of the workers, as integer nanoseconds so the heap orders them exactly.
        let mut free: BinaryHeap<Reverse<(u64, u32)>> =
            (0..workers).map(|i| Reverse((0, i))).collect();
        let mut done = Vec::with_capacity(plan.len());
        for b in plan {
            let Reverse((at, i)) = free.pop().unwrap();
            let seconds = f64::from(b.row_end - b.row_start) * row_seconds * pace(i);
            let end = at + (seconds * 1e9) as u64;
            done.push(end as f64 * 1e-9);
            free.push(Reverse((end, i)));
        }
        done.sort_by(f64::total_cmp);
        done
    }

    /// The most hand-ins in any window of `window` seconds, over `window` (a rate, 1/s).
    fn peak_rate(done: &[f64], window: f64) -> f64 {
        let mut most = 0usize;
        let mut first = 0usize;
        for (i, &t) in done.iter().enumerate() {
            while done[first] < t - window {
                first += 1;
            }
            most = most.max(i + 1 - first);
        }
        most as f64 / window
    }

    #[test]
    fn a_crowds_hand_ins_stay_under_half_the_ceiling_and_its_tail_is_short() {
        let study = table_iv(16384);
        let row_seconds = f64::from(study.runs_per_row()) * study.work_per_run() as f64 * 0.03e-9;
        let mut tails = 0;
        for (workers, ceiling) in [
            (16u32, 1000.0),
            (64, 400.0),
            (200, 4000.0),
            (10_000, 4000.0),
        ] {
            let crowd = Crowd {
                workers,
                ceiling_per_second: ceiling,
            };
            let plan = SIZING.plan(&study, &crowd);
            // The same rows as the plain plan, in the same order.
            let rows: Vec<(u32, u32)> = plan
                .iter()
                .flat_map(|b| (b.row_start..b.row_end).map(move |r| (b.phase_set, r)))
                .collect();
            let plain: Vec<(u32, u32)> = study
                .plan(1)
                .iter()
                .map(|b| (b.phase_set, b.row_start))
                .collect();
            assert_eq!(rows, plain, "{workers} workers: every row once, in order");
            let done = simulate(&plan, workers, row_seconds);
            let shortest = plan
                .iter()
                .map(|b| f64::from(b.row_end - b.row_start) * row_seconds)
                .fold(f64::INFINITY, f64::min);
            // No batch is shorter than the crowd's shortest (the phase sets have the rows).
            let busy = SIZING.busy(&study, &crowd);
            assert!(
                shortest >= busy.shortest_batch_seconds(),
                "{workers} workers: a batch of {shortest:.3} s under {:.3} s",
                busy.shortest_batch_seconds()
            );
            // The bound, over windows of the shortest batch: at most half the ceiling (over
            // the fastest pace, 0.8, and one batch of slack for the window's edge).
            let bound = ceiling / 2.0 / 0.8 + 1.0 / shortest;
            let peak = peak_rate(&done, shortest.max(busy.shortest_batch_seconds()));
            assert!(
                peak <= bound,
                "{workers} workers: {peak:.0} hand-ins/s over a bound of {bound:.0}"
            );
            // The tail: the last wave (one batch a worker) is handed in within 1.5 times a
            // quarter of a body batch at the slowest pace, where an even plan's last wave
            // spreads over about a whole one.
            if plan.len() as u32 >= 4 * workers {
                tails += 1;
                let wave = workers as usize;
                let last = &done[done.len() - wave..];
                let spread = last[last.len() - 1] - last[0];
                let body = f64::from(SIZING.rows_for(&study, &crowd)) * row_seconds;
                let quarter = (body / 4.0).max(row_seconds);
                assert!(
                    spread <= 1.5 * 1.2 * quarter + row_seconds,
                    "{workers} workers: the last wave over {spread:.3} s, quarters {quarter:.3} s"
                );
                // The last 5 % of the batches are handed in within the time the crowd takes
                // to compute them as body batches at the slowest pace plus one quarter: no
                // batch is left to end alone after the others.
                let k = plan.len().div_ceil(20);
                let last5 = done[done.len() - 1] - done[done.len() - k];
                let window = (k as f64 / f64::from(workers)).ceil() * 1.2 * body + quarter;
                assert!(
                    last5 <= window,
                    "{workers} workers: the last {k} batches over {last5:.3} s, window {window:.3} s"
                );
                let even = simulate(
                    &study.plan(SIZING.rows_for(&study, &crowd)),
                    workers,
                    row_seconds,
                );
                let last = &even[even.len() - wave..];
                assert!(
                    last[last.len() - 1] - last[0] > spread,
                    "the shrinking tail ends closer together than an even plan"
                );
            }
        }
        assert!(tails >= 2, "{tails} crowds had a tail to test");
    }

    #[test]
    fn table_iv_is_cut_for_two_and_for_a_thousand_workers() {
        // The paper's Table IV (10 phase sets of 1 024 rows) at a ceiling of 700
        // hand-ins a second: the counts docs/service.md §6.1 gives, derived here by hand.
        let study = table_iv(1024);
        let row_seconds = f64::from(study.runs_per_row()) * study.work_per_run() as f64 * 0.03e-9;
        let rows = SIZING.rows(&study);
        assert_eq!(rows, 86, "the most rows in 0.3 s, spread evenly");
        let before = study.plan(rows).len() as u32;
        assert_eq!(before, 10 * 1024u32.div_ceil(86));
        let crowd = |workers| Crowd {
            workers,
            ceiling_per_second: 700.0,
        };
        // 2 workers: batches of 4/700 s are 2 rows, so the body keeps its 86 rows; the last
        // batch (78 rows) is cut in quarters and the one before in halves: 3 + 1 more.
        let two = SIZING.plan(&study, &crowd(2));
        assert_eq!(SIZING.rows_for(&study, &crowd(2)), 86);
        assert_eq!(two.len() as u32, before + 3 + 1);
        let sizes: Vec<u32> = two[two.len() - 7..]
            .iter()
            .map(|b| b.row_end - b.row_start)
            .collect();
        assert_eq!(sizes, [86, 43, 43, 19, 20, 19, 20]);
        // 1 000 workers: the study keeps at most its 120 batches' workers busy, whose shortest
        // batch is 240/700 s; four of those per batch, spread evenly over a phase set; every
        // batch then lies in the tail and is cut into as many pieces (at most 4) as keep the
        // shortest batch.
        let least = (240.0 / 700.0 / row_seconds).ceil() as u32;
        let per_set = 1024 / (4 * least);
        let body = 1024u32.div_ceil(per_set);
        assert_eq!(SIZING.rows_for(&study, &crowd(1000)), body);
        let pieces = 4.min(body / least);
        let many = SIZING.plan(&study, &crowd(1000));
        assert_eq!(many.len() as u32, 10 * per_set * pieces);
        assert_eq!((least, body, many.len()), (108, 512, 80));
        assert!(many
            .iter()
            .all(|b| f64::from(b.row_end - b.row_start) * row_seconds >= 240.0 / 700.0));
        // The 1 000 workers all start at once on the 80 batches: their hand-ins stay at most
        // half the ceiling (at the fastest pace, one batch of slack).
        let shortest = f64::from(1024 / 8) * row_seconds;
        let peak = peak_rate(&simulate(&many, 1000, row_seconds), shortest);
        assert!(peak <= 350.0 / 0.8 + 1.0 / shortest, "{peak:.0} hand-ins/s");
    }

    #[test]
    fn forced_rows_and_analytic_models_keep_their_batches() {
        let study = table_iv(1024);
        let crowd = Crowd {
            workers: 1000,
            ceiling_per_second: 700.0,
        };
        let forced = BatchSizing {
            rows_per_batch: Some(7),
            ..SIZING
        };
        assert_eq!(forced.plan(&study, &crowd), study.plan(7));
        let ishigami = Study::from_value(&serde_json::json!({
            "name": "t", "model": {"kind": "ishigami"}, "samples": 8192,
            "phase_sets": 3, "sampler": "sobol", "seed": 1
        }))
        .unwrap();
        assert_eq!(
            SIZING.plan(&ishigami, &crowd),
            ishigami.plan(SIZING.rows(&ishigami))
        );
        // Alone on a machine there is no ceiling: only the tail follows the threads.
        let local = Crowd::local(4);
        assert_eq!(SIZING.rows_for(&study, &local), SIZING.rows(&study));
        // 4 threads: the last batch in quarters, the two before it in halves.
        assert_eq!(SIZING.plan(&study, &local).len(), 120 + 3 + 2);
    }

    #[test]
    fn a_batch_is_split_into_even_pieces_and_a_short_one_into_its_rows() {
        let b = BatchSpec {
            phase_set: 2,
            row_start: 10,
            row_end: 20,
        };
        let rows: Vec<(u32, u32)> = split(b, 4)
            .iter()
            .map(|p| (p.row_start, p.row_end))
            .collect();
        assert_eq!(rows, [(10, 12), (12, 15), (15, 17), (17, 20)]);
        let short = BatchSpec { row_end: 12, ..b };
        assert_eq!(split(short, 4).len(), 2);
        // 6 batches for 8 workers: the last 2 in quarters (8 pieces), the 4 before in halves.
        let plan: Vec<BatchSpec> = (0..6)
            .map(|i| BatchSpec {
                phase_set: 0,
                row_start: 8 * i,
                row_end: 8 * (i + 1),
            })
            .collect();
        let tail = shrink_tail(plan, 8, 1);
        let sizes: Vec<u32> = tail.iter().map(|b| b.row_end - b.row_start).collect();
        assert_eq!(sizes, [4, 4, 4, 4, 4, 4, 4, 4, 2, 2, 2, 2, 2, 2, 2, 2]);
    }
}
