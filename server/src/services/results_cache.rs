//! Partial results cached per study version, so polling `GET /v1/studies/{id}/results` of a
//! running study does not aggregate every done batch again on every call (docs/service.md §3.5).
//!
//! A study's version is the number of its done batches and the latest time one was committed:
//! a new result changes it, and so does a re-queue followed by a new commit (the count may come
//! back, the time does not), and so does the convergence check arriving. One slot per study, the least recently used dropped beyond the
//! capacity; concurrent readers of the same version share one computation.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, PoisonError};
use tokio::sync::OnceCell;
use uuid::Uuid;

use crate::queue::views::Version;

/// The partial results document of one version of a study, computed at most once.
pub(crate) type Slot = Arc<OnceCell<Arc<String>>>;

/// The cache: a bounded list of (study, version, slot), most recently used last.
#[derive(Debug)]
pub(crate) struct ResultsCache {
    capacity: usize,
    slots: Mutex<VecDeque<(Uuid, Version, Slot)>>,
}

impl ResultsCache {
    /// A cache of the partial results of at most `capacity` studies.
    pub(crate) fn new(capacity: usize) -> ResultsCache {
        ResultsCache {
            capacity: capacity.max(1),
            slots: Mutex::new(VecDeque::new()),
        }
    }

    /// The slot of `study` at `version`: the cached one if the version is the same, else a
    /// fresh one that replaces it (the older version's document is dropped).
    pub(crate) fn slot(&self, study: Uuid, version: Version) -> Slot {
        let mut slots = self.slots.lock().unwrap_or_else(PoisonError::into_inner);
        let slot = match slots.iter().position(|(id, _, _)| *id == study) {
            Some(i) => {
                let (_, v, slot) = slots.remove(i).expect("index in range");
                if v == version {
                    slot
                } else {
                    Slot::default()
                }
            }
            None => Slot::default(),
        };
        slots.push_back((study, version, slot.clone()));
        while slots.len() > self.capacity {
            slots.pop_front();
        }
        slot
    }

    /// Drops the slot of a study (deleted or finished: its results are stored).
    pub(crate) fn forget(&self, study: Uuid) {
        let mut slots = self.slots.lock().unwrap_or_else(PoisonError::into_inner);
        slots.retain(|(id, _, _)| *id != study);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(done: i64, last_commit: i64) -> Version {
        Version {
            done,
            last_commit,
            checked: false,
        }
    }

    #[test]
    fn a_slot_is_shared_while_the_version_stays_and_replaced_when_it_moves() {
        let cache = ResultsCache::new(2);
        let (a, b, c) = (Uuid::from_u128(1), Uuid::from_u128(2), Uuid::from_u128(3));
        let first = cache.slot(a, v(1, 10));
        first.set(Arc::new("one".into())).unwrap();
        assert_eq!(
            cache.slot(a, v(1, 10)).get().map(|s| s.as_str()),
            Some("one")
        );
        // A new batch, or the same count after a re-queue and a later commit: recomputed.
        assert!(cache.slot(a, v(2, 11)).get().is_none());
        assert!(cache.slot(a, v(2, 12)).get().is_none());
        // The convergence check arriving: recomputed too.
        cache
            .slot(a, v(2, 12))
            .set(Arc::new("unchecked".into()))
            .unwrap();
        let checked = Version {
            checked: true,
            ..v(2, 12)
        };
        assert!(cache.slot(a, checked).get().is_none());
        // Bounded: a third study evicts the least recently used.
        cache.slot(a, v(2, 12)).set(Arc::new("two".into())).unwrap();
        cache.slot(b, v(1, 1));
        cache.slot(c, v(1, 1));
        assert!(cache.slot(a, v(2, 12)).get().is_none(), "evicted");
        cache.slot(a, v(2, 12)).set(Arc::new("two".into())).unwrap();
        cache.forget(a);
        assert!(cache.slot(a, v(2, 12)).get().is_none(), "forgotten");
    }
}
