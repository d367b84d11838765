//! Partial results cached per study version, so polling `GET /v1/studies/{id}/results` of a
//! running study does not aggregate every done batch again on every call, and recomputed
//! within a CPU budget, so reading them costs the server a bounded share of one core however
//! big the study and however often it is read (docs/service.md §3.5).
//!
//! A study's version is the number of its done batches and the latest time one was committed:
//! a new result changes it, and so does a re-queue followed by a new commit (the count may come
//! back, the time does not), and so does the convergence check arriving. One entry per study,
//! the least recently used dropped beyond the capacity; concurrent readers of the same version
//! share one computation.
//!
//! A read of a newer version than the entry's recomputes only if the budget (a [`Bucket`] of
//! `--partial-results-cpu-share`) admits it, paying the cost the last aggregations measured per
//! done batch; otherwise it is served the study's last computed document, of an older version.
//! A study with no document computed yet is always computed (and charged), so a first read
//! gets an answer.

use super::cpu_budget::{Bucket, Priority};
use crate::queue::views::Version;
use std::collections::VecDeque;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};
use tokio::sync::OnceCell;
use uuid::Uuid;

/// A partial results document as computed: its JSON text, and when it was computed.
#[derive(Debug)]
pub(crate) struct Document {
    /// The JSON text.
    pub(crate) text: Arc<String>,
    /// When the computation ended.
    pub(crate) computed: Instant,
}

/// The computation of one version's document: done at most once, and the estimate the budget
/// was paid for it in advance (taken by the computation that settles it).
#[derive(Debug, Default)]
pub(crate) struct Computation {
    /// The document, once computed.
    pub(crate) document: OnceCell<Arc<Document>>,
    estimate: Mutex<Option<f64>>,
    units: u32,
}

/// One version's computation, shared by its readers.
pub(crate) type Slot = Arc<Computation>;

/// What a read of a study at a version is given.
#[derive(Debug)]
pub(crate) enum Read {
    /// The computation of this version (or, for a study with no document yet, the one in
    /// flight): compute it, or wait for it, or take its document.
    Compute(Slot),
    /// The study's last computed document, of an older version: the budget refused a new
    /// computation.
    Stale(Arc<Document>),
}

/// A study's entry: the version of its latest computation, that computation, and the last
/// document computed (kept while a newer one is refused or in flight).
#[derive(Debug)]
struct Entry {
    study: Uuid,
    version: Version,
    slot: Slot,
    last: Option<Arc<Document>>,
}

/// The entries, most recently used last, and the budget.
#[derive(Debug)]
struct State {
    entries: VecDeque<Entry>,
    bucket: Bucket,
}

/// The cache: a bounded list of study entries, and the CPU budget of their computations.
#[derive(Debug)]
pub(crate) struct ResultsCache {
    capacity: usize,
    origin: Instant,
    state: Mutex<State>,
}

impl ResultsCache {
    /// A cache of the partial results of at most `capacity` studies, recomputed within `share`
    /// of one core.
    pub(crate) fn new(capacity: usize, share: f64) -> ResultsCache {
        ResultsCache {
            capacity: capacity.max(1),
            origin: Instant::now(),
            state: Mutex::new(State {
                entries: VecDeque::new(),
                bucket: Bucket::new(share),
            }),
        }
    }

    /// What a read of `study` at `version` is given, now.
    pub(crate) fn read(&self, study: Uuid, version: Version) -> Read {
        self.read_at(self.origin.elapsed().as_secs_f64(), study, version)
    }

    /// What a read of `study` at `version` is given at `now` (s on the budget's clock): the
    /// cached computation if the version is the same; else a new one if the budget admits it
    /// (always for a study with no document yet and none in flight), which replaces it; else
    /// the last document, or for a study with none the computation in flight.
    fn read_at(&self, now: f64, study: Uuid, version: Version) -> Read {
        let mut state = self.state.lock().unwrap_or_else(PoisonError::into_inner);
        let State { entries, bucket } = &mut *state;
        let entry = entries
            .iter()
            .position(|e| e.study == study)
            .and_then(|i| entries.remove(i));
        let units = u32::try_from(version.done).unwrap_or(u32::MAX);
        let fresh = |estimate: f64| {
            Arc::new(Computation {
                estimate: Mutex::new(Some(estimate)),
                units,
                ..Computation::default()
            })
        };
        let (entry, read) = match entry {
            Some(e) if e.version == version => {
                let slot = e.slot.clone();
                (e, Read::Compute(slot))
            }
            Some(mut e) => {
                if let Some(done) = e.slot.document.get() {
                    e.last = Some(done.clone());
                }
                match (&e.last, bucket.admit(now, units, Priority::Sampled)) {
                    (_, Some(estimate)) => {
                        e.version = version;
                        e.slot = fresh(estimate);
                        let slot = e.slot.clone();
                        (e, Read::Compute(slot))
                    }
                    (Some(last), None) => {
                        let last = last.clone();
                        (e, Read::Stale(last))
                    }
                    (None, None) => {
                        let slot = e.slot.clone();
                        (e, Read::Compute(slot))
                    }
                }
            }
            None => {
                let estimate = bucket
                    .admit(now, units, Priority::Always)
                    .expect("always admitted");
                let slot = fresh(estimate);
                let entry = Entry {
                    study,
                    version,
                    slot: slot.clone(),
                    last: None,
                };
                (entry, Read::Compute(slot))
            }
        };
        entries.push_back(entry);
        while entries.len() > self.capacity {
            entries.pop_front();
        }
        read
    }

    /// A computation of `slot` took `took` (the outputs' read and the aggregation, whether it
    /// succeeded or not): the budget is paid the difference from its estimate, or the whole
    /// cost for a computation taken over from one that failed.
    pub(crate) fn settle(&self, slot: &Computation, took: Duration) {
        let estimate = slot
            .estimate
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .take();
        let mut state = self.state.lock().unwrap_or_else(PoisonError::into_inner);
        match estimate {
            Some(e) => state.bucket.settle(e, took.as_secs_f64(), slot.units),
            None => state.bucket.charge(took.as_secs_f64()),
        }
    }

    /// Drops the entry of a study (deleted or finished: its results are stored).
    pub(crate) fn forget(&self, study: Uuid) {
        let mut state = self.state.lock().unwrap_or_else(PoisonError::into_inner);
        state.entries.retain(|e| e.study != study);
    }
}

#[cfg(test)]
mod tests {
    use super::super::cpu_budget::{most_in_window, BURST_SECONDS};
    use super::*;

    fn v(done: i64, last_commit: i64) -> Version {
        Version {
            done,
            last_commit,
            checked: false,
        }
    }

    /// A document of `text`.
    fn doc(text: &str) -> Arc<Document> {
        Arc::new(Document {
            text: Arc::new(text.into()),
            computed: Instant::now(),
        })
    }

    /// The slot of a read that must compute.
    fn computes(read: Read) -> Slot {
        match read {
            Read::Compute(slot) => slot,
            Read::Stale(d) => panic!("served stale {}", d.text),
        }
    }

    /// The text a read is served, computing `text` (in no time) if it must.
    fn served(cache: &ResultsCache, now: f64, study: Uuid, version: Version, text: &str) -> String {
        match cache.read_at(now, study, version) {
            Read::Compute(slot) => {
                if slot.document.get().is_none() {
                    slot.document.set(doc(text)).unwrap();
                    cache.settle(&slot, Duration::ZERO);
                }
                slot.document.get().unwrap().text.to_string()
            }
            Read::Stale(d) => d.text.to_string(),
        }
    }

    #[test]
    fn a_slot_is_shared_while_the_version_stays_and_replaced_when_it_moves() {
        let cache = ResultsCache::new(2, 1.0);
        let (a, b, c) = (Uuid::from_u128(1), Uuid::from_u128(2), Uuid::from_u128(3));
        let slot = |study, version| computes(cache.read_at(0.0, study, version));
        let first = slot(a, v(1, 10));
        first.document.set(doc("one")).unwrap();
        cache.settle(&first, Duration::ZERO);
        let again = slot(a, v(1, 10));
        assert_eq!(again.document.get().map(|d| d.text.as_str()), Some("one"));
        // A new batch, or the same count after a re-queue and a later commit: recomputed.
        assert!(slot(a, v(2, 11)).document.get().is_none());
        assert!(slot(a, v(2, 12)).document.get().is_none());
        // The convergence check arriving: recomputed too.
        slot(a, v(2, 12)).document.set(doc("unchecked")).unwrap();
        let checked = Version {
            checked: true,
            ..v(2, 12)
        };
        assert!(slot(a, checked).document.get().is_none());
        // Bounded: a third study evicts the least recently used.
        slot(a, v(2, 12)).document.set(doc("two")).unwrap();
        slot(b, v(1, 1));
        slot(c, v(1, 1));
        assert!(slot(a, v(2, 12)).document.get().is_none(), "evicted");
        slot(a, v(2, 12)).document.set(doc("two")).unwrap();
        cache.forget(a);
        assert!(slot(a, v(2, 12)).document.get().is_none(), "forgotten");
    }

    /// A study of `batches` done batches whose aggregation costs `per_batch` s a batch, read
    /// every `every` s for `seconds`, one batch more done before each read, on a budget of
    /// `share`: the CPU spent, the most spent in any window of 10 s, the reads that computed
    /// and the reads served an older version.
    fn tight_loop(
        share: f64,
        batches: i64,
        per_batch: f64,
        every: f64,
        seconds: f64,
    ) -> (f64, f64, u64, u64) {
        let cache = ResultsCache::new(32, share);
        let study = Uuid::from_u128(7);
        let (mut spent, mut computed, mut stale) = (Vec::new(), 0u64, 0u64);
        let reads = (seconds / every).round() as i64;
        for i in 0..reads {
            let (t, done) = (i as f64 * every, batches + i);
            match cache.read_at(t, study, v(done, i + 1)) {
                Read::Compute(slot) => {
                    // The cost varies ±50 % around its mean, deterministically.
                    let took =
                        per_batch * done as f64 * (0.5 + (computed as f64 * 0.618_034).fract());
                    slot.document.set(doc(&done.to_string())).unwrap();
                    cache.settle(&slot, Duration::from_secs_f64(took));
                    spent.push((t, took));
                    computed += 1;
                }
                Read::Stale(_) => stale += 1,
            }
        }
        assert_eq!(computed + stale, reads as u64, "every read is served");
        let total: f64 = spent.iter().map(|(_, c)| c).sum();
        (total, most_in_window(&spent, 10.0), computed, stale)
    }

    #[test]
    fn a_huge_study_read_in_a_tight_loop_costs_at_most_the_share() {
        // The crowd's study: 30 000 done batches at 6.7 µs a batch is 0.2 s an aggregation
        // (the cost measured at 10 000 simulated workers), read every 10 ms for 120 s while a
        // batch is done every 10 ms. Unbudgeted it would take a whole core; at 0.1 of one it
        // costs at most 0.1 × 120 s, the 1 s bank and one aggregation's overshoot (at most
        // 42 000 batches by then, +50 %).
        let share = 0.1;
        let (total, most, computed, stale) = tight_loop(share, 30_000, 6.7e-6, 0.01, 120.0);
        let overshoot = 1.5 * 6.7e-6 * 45_000.0;
        assert!(
            total <= share * (120.0 + BURST_SECONDS) + overshoot,
            "{total:.3} s over 120 s"
        );
        assert!(
            most <= share * (10.0 + BURST_SECONDS) + overshoot,
            "{most:.3} s in a 10 s window"
        );
        // The budget is spent, not wasted: at least 80 % of the share went on aggregations,
        // and every other read was served the older document at once.
        assert!(total >= 0.8 * share * 120.0, "{total:.3} s");
        assert!(stale > 10 * computed, "{computed} computed, {stale} stale");
    }

    #[test]
    fn a_small_study_is_never_served_stale() {
        // 200 batches at 6.7 µs a batch is 1.3 ms an aggregation, read every 200 ms while a
        // batch is done every 200 ms: 0.7 % of a core, well under the default share.
        let (_, _, computed, stale) = tight_loop(0.1, 200, 6.7e-6, 0.2, 120.0);
        assert_eq!((computed, stale), (600, 0));
    }

    #[test]
    fn a_first_read_is_always_computed_and_a_refused_one_gets_the_last_document() {
        let cache = ResultsCache::new(32, 1e-6);
        let (a, b) = (Uuid::from_u128(1), Uuid::from_u128(2));
        // The first aggregation overdraws the tiny bank (1e-5 s) by far.
        let first = computes(cache.read_at(0.0, a, v(1, 1)));
        first.document.set(doc("a1")).unwrap();
        cache.settle(&first, Duration::from_millis(10));
        // A newer version is refused: the last document, older.
        assert_eq!(served(&cache, 1.0, a, v(2, 2), "a2"), "a1");
        assert_eq!(served(&cache, 2.0, a, v(3, 3), "a3"), "a1");
        // Another study's first read is computed all the same, and so is a new version of a
        // study whose first computation is still in flight: its readers share that one.
        let other = computes(cache.read_at(2.0, b, v(1, 1)));
        let joined = computes(cache.read_at(2.0, b, v(2, 2)));
        assert!(Arc::ptr_eq(&other, &joined));
        other.document.set(doc("b1")).unwrap();
        cache.settle(&other, Duration::from_millis(10));
        assert_eq!(served(&cache, 3.0, b, v(2, 2), "b2"), "b1");
        // The bank refills at the share: 20 ms spent is paid back after 20 000 s, and then the
        // next version of a is computed again.
        assert_eq!(served(&cache, 19_000.0, a, v(4, 4), "a4"), "a1");
        assert_eq!(served(&cache, 21_000.0, a, v(5, 5), "a5"), "a5");
        // A forgotten study starts again.
        cache.forget(a);
        assert_eq!(served(&cache, 21_000.0, a, v(6, 6), "a6"), "a6");
    }
}
