//! Parsed studies by id, so a definition is validated once per process rather than once per
//! batch; bounded, the least recently used study is forgotten first.

use crate::study::Study;
use crate::validation::ValidationErrors;
use std::collections::HashMap;
use std::sync::{Arc, Mutex, PoisonError};
use uuid::Uuid;

/// A bounded cache of parsed studies, shared by threads.
#[derive(Debug)]
pub struct StudyCache {
    capacity: usize,
    inner: Mutex<Entries>,
}

#[derive(Debug, Default)]
struct Entries {
    /// Each study with the tick of its last use.
    studies: HashMap<Uuid, (Arc<Study>, u64)>,
    tick: u64,
}

impl StudyCache {
    /// A cache holding at most `capacity` studies (at least one).
    pub fn new(capacity: usize) -> StudyCache {
        StudyCache {
            capacity: capacity.max(1),
            inner: Mutex::default(),
        }
    }

    /// The cached study `id`, or the one `parse` makes (then cached).
    pub fn get_or_parse(
        &self,
        id: Uuid,
        parse: impl FnOnce() -> Result<Study, ValidationErrors>,
    ) -> Result<Arc<Study>, ValidationErrors> {
        if let Some(study) = self.get(id) {
            return Ok(study);
        }
        // Parsed outside the lock: a large definition must not stall other threads.
        let study = Arc::new(parse()?);
        self.insert(id, study.clone());
        Ok(study)
    }

    /// The cached study `id`, marked as just used.
    pub fn get(&self, id: Uuid) -> Option<Arc<Study>> {
        let mut entries = self.lock();
        entries.tick += 1;
        let tick = entries.tick;
        entries.studies.get_mut(&id).map(|(study, used)| {
            *used = tick;
            study.clone()
        })
    }

    /// Caches `study` as `id`, forgetting the least recently used study when full.
    pub fn insert(&self, id: Uuid, study: Arc<Study>) {
        let mut entries = self.lock();
        entries.tick += 1;
        let tick = entries.tick;
        if !entries.studies.contains_key(&id) && entries.studies.len() >= self.capacity {
            let oldest = entries
                .studies
                .iter()
                .min_by_key(|(_, (_, used))| *used)
                .map(|(id, _)| *id);
            if let Some(oldest) = oldest {
                entries.studies.remove(&oldest);
            }
        }
        entries.studies.insert(id, (study, tick));
    }

    /// Forgets study `id` (deleted or finished).
    pub fn forget(&self, id: Uuid) {
        self.lock().studies.remove(&id);
    }

    /// How many studies are cached.
    pub fn len(&self) -> usize {
        self.lock().studies.len()
    }

    /// Whether no study is cached.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Entries> {
        // The map stays consistent even if a holder panicked: every change is one call.
        self.inner.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn study(samples: u32) -> Study {
        Study::from_value(&serde_json::json!({
            "name": "t", "model": {"kind": "ishigami"}, "samples": samples,
            "phase_sets": 1, "sampler": "sobol", "seed": 1
        }))
        .unwrap()
    }

    #[test]
    fn parses_once_and_forgets_the_least_recently_used() {
        let cache = StudyCache::new(2);
        let (a, b, c) = (Uuid::from_u128(1), Uuid::from_u128(2), Uuid::from_u128(3));
        let mut parses = 0;
        for _ in 0..3 {
            cache
                .get_or_parse(a, || {
                    parses += 1;
                    Ok(study(8))
                })
                .unwrap();
        }
        assert_eq!(parses, 1, "a cached study is not parsed again");
        cache.insert(b, Arc::new(study(16)));
        assert!(cache.get(a).is_some()); // a is now more recent than b
        cache.insert(c, Arc::new(study(32)));
        assert_eq!(cache.len(), 2);
        assert!(cache.get(b).is_none(), "b was the least recently used");
        assert_eq!(cache.get(a).unwrap().definition().samples, 8);
        assert_eq!(cache.get(c).unwrap().definition().samples, 32);
        cache.forget(a);
        assert!(cache.get(a).is_none());
    }

    #[test]
    fn a_definition_that_does_not_parse_is_not_cached() {
        let cache = StudyCache::new(4);
        let id = Uuid::from_u128(9);
        let bad = cache.get_or_parse(id, || Err(ValidationErrors::single("samples", "bad")));
        assert!(bad.is_err());
        assert!(cache.is_empty());
    }
}
