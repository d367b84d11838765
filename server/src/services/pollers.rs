//! The worker names that asked for work and found none, kept in memory (docs/service.md §6.1).
//! The store records a worker when it is given a lease, not when it asks (docs/service.md §3.9):
//! thousands of idle long polls write nothing. Yet a farm idle between studies is the crowd the
//! next study must be cut for. Counted from the store alone it would be cut for one worker, and
//! ten thousand threads would hand in its short batches many times faster than the server's
//! ceiling.

use std::collections::HashMap;
use std::hash::{BuildHasher, RandomState};
use std::sync::{Mutex, PoisonError};

/// The most names kept. A name is kept as a 64-bit keyed hash (two names of a farm share one
/// with a chance of about n² / 2⁶⁵, 3 × 10⁻¹⁰ for 100 000), so an entry costs the same
/// whatever the name's length: a `HashMap<u64, i64>` of 100 000 entries holds 2.2 MB (3.3 MB
/// while it last grows), counted by an allocator (docs/service.md §3.9). Past it, names not
/// yet kept are not recorded until the names older than the window are dropped.
pub const MOST_POLLERS: usize = 100_000;

/// When each worker name last asked for work and found none (Unix ms).
#[derive(Debug)]
pub struct Pollers {
    record: Mutex<Record>,
    /// The key of the names' hashes, random per process.
    keys: RandomState,
    most: usize,
    window_ms: i64,
}

/// The names' hashes and when the full record was last swept of the names past the window.
#[derive(Debug, Default)]
struct Record {
    last_asked: HashMap<u64, i64>,
    swept_at: Option<i64>,
}

impl Pollers {
    /// An empty record of at most `most` names, counting a name as recent for `window_ms`.
    pub fn new(most: usize, window_ms: i64) -> Pollers {
        Pollers {
            record: Mutex::default(),
            keys: RandomState::new(),
            most,
            window_ms,
        }
    }

    /// Records that `name` asked for work at `now` (Unix ms) and was given none. When the record
    /// is full, the names older than the window are dropped, at most once a tenth of the window
    /// (so a flood of new names costs one pass over the record that often, not one a name); a
    /// new name that does not fit is not recorded.
    pub fn asked(&self, name: &str, now: i64) {
        let name = self.keys.hash_one(name);
        let mut record = self.record.lock().unwrap_or_else(PoisonError::into_inner);
        let Record {
            last_asked,
            swept_at,
        } = &mut *record;
        if let Some(at) = last_asked.get_mut(&name) {
            *at = (*at).max(now);
            return;
        }
        if last_asked.len() >= self.most {
            if swept_at.is_some_and(|at| now - at < self.window_ms / 10) {
                return;
            }
            *swept_at = Some(now);
            let since = now - self.window_ms;
            last_asked.retain(|_, at| *at >= since);
            if last_asked.len() >= self.most {
                return;
            }
        }
        last_asked.insert(name, now);
    }

    /// How many names asked at `since` (Unix ms) or later.
    pub fn since(&self, since: i64) -> u32 {
        let record = self.record.lock().unwrap_or_else(PoisonError::into_inner);
        let n = record
            .last_asked
            .values()
            .filter(|at| **at >= since)
            .count();
        u32::try_from(n).unwrap_or(u32::MAX)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_counted_once_within_the_window() {
        let pollers = Pollers::new(10, 1_000);
        for (name, at) in [("a", 0), ("b", 100), ("a", 500), ("c", 900)] {
            pollers.asked(name, at);
        }
        assert_eq!(pollers.since(0), 3);
        // "a" asked again at 500: still counted from 200 on; "b" (100) is not.
        assert_eq!(pollers.since(200), 2);
        assert_eq!(pollers.since(901), 0);
        // A late report of an older ask does not move a name back.
        pollers.asked("c", 50);
        assert_eq!(pollers.since(900), 1);
    }

    #[test]
    fn a_full_record_drops_the_names_past_the_window_at_most_once_a_tenth_of_it() {
        let pollers = Pollers::new(3, 1_000);
        for (name, at) in [("a", 0), ("b", 10), ("c", 2_000)] {
            pollers.asked(name, at);
        }
        // Full: "d" at 2 500 drops "a" and "b" (older than 1 500) and is kept.
        pollers.asked("d", 2_500);
        assert_eq!(pollers.since(0), 2);
        pollers.asked("e", 2_550);
        assert_eq!(pollers.since(0), 3);
        // Full of recent names: "f" is not recorded, and a kept name still is.
        pollers.asked("f", 2_560);
        pollers.asked("c", 2_570);
        assert_eq!(pollers.since(0), 3);
        assert_eq!(pollers.since(2_570), 1);
        // A flood of new names costs no memory past the bound and one sweep (at 2 600, every
        // name still recent), none again within a tenth of the window.
        for i in 0..10_000 {
            pollers.asked(&format!("flood-{i}"), 2_600);
        }
        pollers.asked("g", 2_655);
        assert_eq!(pollers.since(0), 3);
        // A tenth of the window after the last sweep, the next new name sweeps again:
        // "d" (2 500) is past the window at 3 510 and "g" takes its place.
        pollers.asked("g", 3_510);
        assert_eq!(pollers.since(0), 3);
        assert_eq!(pollers.since(3_510), 1);
    }
}
