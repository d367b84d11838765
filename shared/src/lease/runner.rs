//! The lease runner: computes one leased batch while heartbeating, and hands back its outputs,
//! a failure or the batch itself (docs/service.md §3).

use super::{Assignment, Beat, StudyCache, WorkSource};
use std::ops::ControlFlow;
use std::time::Duration;

/// Shortest interval between heartbeats, however short the lease.
const MIN_BEAT: Duration = Duration::from_millis(10);

/// What became of one leased batch.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// Its outputs were handed in.
    HandedIn,
    /// It was given back: the worker is stopping, or the study was cancelled.
    Released,
    /// It was reported as failed, with this message.
    Failed(String),
    /// Its lease was lost while computing; nothing was sent back (it would be refused).
    Lost,
}

/// Leases and computes batches until the source says stop. `report` hears what became of each
/// batch (or why handing it back failed); an `Err` of [`WorkSource::lease`] ends the loop.
pub fn run_worker<S: WorkSource>(
    source: &S,
    cache: &StudyCache,
    mut report: impl FnMut(&Assignment, Result<Outcome, S::Error>),
) -> Result<(), S::Error> {
    while let Some(lease) = source.lease()? {
        let outcome = run_lease(source, cache, &lease);
        report(&lease, outcome);
    }
    Ok(())
}

/// Computes one leased batch: heartbeats every third of the lease while it runs; stops on
/// [`Beat::Cancelled`] (and releases), on [`Beat::Lost`] (and sends nothing) or when the worker
/// is stopping (and releases); keeps computing through heartbeat errors; then hands the
/// outputs in, or reports the failure of an evaluation or of the definition.
pub fn run_lease<S: WorkSource>(
    source: &S,
    cache: &StudyCache,
    lease: &Assignment,
) -> Result<Outcome, S::Error> {
    let study = match cache.get_or_parse(lease.study_id, || lease.definition.parse()) {
        Ok(study) => study,
        Err(e) => {
            let message = format!("the study definition does not parse: {e}");
            source.fail(lease, &message)?;
            return Ok(Outcome::Failed(message));
        }
    };
    let beat_every = (lease.lease / 3).max(MIN_BEAT);
    let mut last_beat = source.now();
    let mut stopped = None;
    let mut observer = |runs_done: u64| {
        if source.stopping() {
            stopped = Some(Outcome::Released);
            return ControlFlow::Break(());
        }
        let now = source.now();
        if now.saturating_duration_since(last_beat) >= beat_every {
            last_beat = now;
            match source.heartbeat(lease, runs_done) {
                Ok(Beat::Extended) | Err(_) => {}
                Ok(Beat::Cancelled) => {
                    stopped = Some(Outcome::Released);
                    return ControlFlow::Break(());
                }
                Ok(Beat::Lost) => {
                    stopped = Some(Outcome::Lost);
                    return ControlFlow::Break(());
                }
            }
        }
        ControlFlow::Continue(())
    };
    match study.evaluate(&lease.spec, &mut observer) {
        Ok(Some(output)) => {
            source.hand_in(lease, output)?;
            Ok(Outcome::HandedIn)
        }
        Ok(None) => match stopped {
            Some(Outcome::Released) => {
                source.release(lease)?;
                Ok(Outcome::Released)
            }
            _ => Ok(Outcome::Lost),
        },
        Err(e) => {
            let message = e.to_string();
            source.fail(lease, &message)?;
            Ok(Outcome::Failed(message))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::batch::{BatchOutput, BatchSpec};
    use crate::lease::Definition;
    use crate::study::Study;
    use std::cell::{Cell, RefCell};
    use std::collections::VecDeque;
    use std::time::Instant;
    use uuid::Uuid;

    fn definition(samples: u32) -> serde_json::Value {
        serde_json::json!({
            "name": "t", "model": {"kind": "ishigami"}, "samples": samples,
            "phase_sets": 1, "sampler": "sobol", "seed": 1
        })
    }

    /// Model runs per base row of the test study, as the study counts them.
    fn runs_per_row() -> u64 {
        u64::from(Study::from_value(&definition(16)).unwrap().runs_per_row())
    }

    fn assignment(row_end: u32) -> Assignment {
        Assignment {
            batch_id: 7,
            study_id: Uuid::from_u128(1),
            attempt: 2,
            secret: crate::api::LeaseSecret::new("s"),
            spec: BatchSpec {
                phase_set: 0,
                row_start: 0,
                row_end,
            },
            lease: Duration::from_secs(30),
            definition: Definition::Json(definition(16)),
        }
    }

    #[derive(Debug, PartialEq)]
    enum Call {
        Heartbeat(u64),
        HandIn(BatchOutput),
        Fail(String),
        Release,
    }

    /// A source with a scripted heartbeat answer per beat, a clock that moves a third of the
    /// lease per reading (so every row is followed by a beat), and a stop after some rows.
    struct Fake {
        beats: RefCell<VecDeque<Result<Beat, String>>>,
        leases: RefCell<VecDeque<Assignment>>,
        calls: RefCell<Vec<Call>>,
        clock: Cell<Instant>,
        step: Duration,
        readings: Cell<u32>,
        stop_after_readings: Option<u32>,
    }

    impl Fake {
        fn new(beats: Vec<Result<Beat, String>>) -> Fake {
            Fake {
                beats: RefCell::new(beats.into()),
                leases: RefCell::default(),
                calls: RefCell::default(),
                clock: Cell::new(Instant::now()),
                step: Duration::from_secs(10),
                readings: Cell::new(0),
                stop_after_readings: None,
            }
        }

        fn calls(&self) -> Vec<Call> {
            std::mem::take(&mut self.calls.borrow_mut())
        }
    }

    impl WorkSource for Fake {
        type Error = String;

        fn lease(&self) -> Result<Option<Assignment>, String> {
            Ok(self.leases.borrow_mut().pop_front())
        }

        fn heartbeat(&self, lease: &Assignment, runs_done: u64) -> Result<Beat, String> {
            assert_eq!(
                (lease.batch_id, lease.attempt),
                (7, 2),
                "fenced by the attempt"
            );
            self.calls.borrow_mut().push(Call::Heartbeat(runs_done));
            self.beats
                .borrow_mut()
                .pop_front()
                .unwrap_or(Ok(Beat::Extended))
        }

        fn hand_in(&self, _: &Assignment, output: BatchOutput) -> Result<(), String> {
            self.calls.borrow_mut().push(Call::HandIn(output));
            Ok(())
        }

        fn fail(&self, _: &Assignment, message: &str) -> Result<(), String> {
            self.calls
                .borrow_mut()
                .push(Call::Fail(message.to_string()));
            Ok(())
        }

        fn release(&self, _: &Assignment) -> Result<(), String> {
            self.calls.borrow_mut().push(Call::Release);
            Ok(())
        }

        fn stopping(&self) -> bool {
            self.stop_after_readings
                .is_some_and(|n| self.readings.get() >= n)
        }

        fn now(&self) -> Instant {
            self.readings.set(self.readings.get() + 1);
            self.clock.set(self.clock.get() + self.step);
            self.clock.get()
        }
    }

    /// The batch computed directly, without a runner: the reference for what is handed in.
    fn reference(rows: u32) -> BatchOutput {
        let study = Study::from_value(&definition(16)).unwrap();
        study
            .evaluate(&assignment(rows).spec, &mut |_| ControlFlow::Continue(()))
            .unwrap()
            .unwrap()
    }

    #[test]
    fn heartbeats_every_third_of_the_lease_then_hands_in_the_batch() {
        let fake = Fake::new(vec![]);
        let cache = StudyCache::new(4);
        let outcome = run_lease(&fake, &cache, &assignment(3)).unwrap();
        assert_eq!(outcome, Outcome::HandedIn);
        let expected = vec![
            Call::Heartbeat(runs_per_row()),
            Call::Heartbeat(2 * runs_per_row()),
            Call::Heartbeat(3 * runs_per_row()),
            Call::HandIn(reference(3)),
        ];
        assert_eq!(fake.calls(), expected);
        assert_eq!(cache.len(), 1, "the study is cached for the next batch");
    }

    #[test]
    fn no_heartbeat_before_a_third_of_the_lease_has_passed() {
        let mut fake = Fake::new(vec![]);
        fake.step = Duration::from_secs(4); // 3 readings per 10 s beat
        let outcome = run_lease(&fake, &cache(), &assignment(6)).unwrap();
        assert_eq!(outcome, Outcome::HandedIn);
        let beats: Vec<u64> = fake
            .calls()
            .into_iter()
            .filter_map(|c| match c {
                Call::Heartbeat(n) => Some(n),
                _ => None,
            })
            .collect();
        // A reading every 4 s, the first at the start: a third of the lease (10 s) has
        // passed since the last beat after rows 3 and 6.
        assert_eq!(beats, vec![3 * runs_per_row(), 6 * runs_per_row()]);
    }

    fn cache() -> StudyCache {
        StudyCache::new(4)
    }

    #[test]
    fn a_cancelled_study_stops_the_batch_and_releases_it() {
        let fake = Fake::new(vec![Ok(Beat::Extended), Ok(Beat::Cancelled)]);
        let outcome = run_lease(&fake, &cache(), &assignment(6)).unwrap();
        assert_eq!(outcome, Outcome::Released);
        let expected = vec![
            Call::Heartbeat(runs_per_row()),
            Call::Heartbeat(2 * runs_per_row()),
            Call::Release,
        ];
        assert_eq!(fake.calls(), expected);
    }

    #[test]
    fn a_lost_lease_stops_the_batch_and_sends_nothing_back() {
        let fake = Fake::new(vec![Ok(Beat::Lost)]);
        let outcome = run_lease(&fake, &cache(), &assignment(6)).unwrap();
        assert_eq!(outcome, Outcome::Lost);
        assert_eq!(fake.calls(), vec![Call::Heartbeat(runs_per_row())]);
    }

    #[test]
    fn transient_heartbeat_errors_do_not_stop_the_work() {
        let errors = (0..3).map(|_| Err("server unreachable".to_string()));
        let fake = Fake::new(errors.collect());
        let outcome = run_lease(&fake, &cache(), &assignment(3)).unwrap();
        assert_eq!(outcome, Outcome::HandedIn);
        assert_eq!(fake.calls().pop(), Some(Call::HandIn(reference(3))));
    }

    #[test]
    fn stopping_releases_the_batch_without_another_heartbeat() {
        let mut fake = Fake::new(vec![]);
        // Reading 1 is the start; after row 1 one reading (and a beat); stop before row 2's.
        fake.stop_after_readings = Some(2);
        let outcome = run_lease(&fake, &cache(), &assignment(6)).unwrap();
        assert_eq!(outcome, Outcome::Released);
        assert_eq!(
            fake.calls(),
            vec![Call::Heartbeat(runs_per_row()), Call::Release]
        );
    }

    #[test]
    fn an_evaluation_error_is_reported_as_a_failure() {
        let fake = Fake::new(vec![]);
        // Rows 0..17 of a 16-sample study: the study refuses the batch.
        let outcome = run_lease(&fake, &cache(), &assignment(17)).unwrap();
        let Outcome::Failed(message) = outcome else {
            panic!("not a failure: {outcome:?}");
        };
        assert!(message.contains("17"), "{message}");
        assert_eq!(fake.calls(), vec![Call::Fail(message)]);
    }

    #[test]
    fn a_definition_that_does_not_parse_is_reported_as_a_failure() {
        let fake = Fake::new(vec![]);
        let mut lease = assignment(2);
        lease.definition = Definition::Text(r#"{"name": "t", "samples": 0}"#.into());
        let cache = cache();
        let outcome = run_lease(&fake, &cache, &lease).unwrap();
        assert!(matches!(&outcome, Outcome::Failed(m) if m.contains("does not parse")));
        assert!(matches!(&fake.calls()[..], [Call::Fail(_)]));
        assert!(cache.is_empty());
    }

    #[test]
    fn the_worker_loop_runs_every_lease_until_the_source_has_none() {
        let fake = Fake::new(vec![]);
        let mut second = assignment(1);
        second.spec.row_start = 1;
        second.spec.row_end = 3;
        fake.leases
            .borrow_mut()
            .extend([assignment(2), second.clone()]);
        let mut outcomes = Vec::new();
        run_worker(&fake, &cache(), |lease, outcome| {
            outcomes.push((lease.spec, outcome.unwrap()))
        })
        .unwrap();
        assert_eq!(
            outcomes,
            vec![
                (assignment(2).spec, Outcome::HandedIn),
                (second.spec, Outcome::HandedIn)
            ]
        );
    }
}
