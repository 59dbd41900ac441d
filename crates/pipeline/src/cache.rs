//! Parsed prepared objects by digest: every synthesis and validation job of an object reads the
//! same prepared-object artifact, and decoding it (and rebuilding its acceleration structures)
//! costs more than many a small job. The cache only saves work: a digest names exactly one byte
//! string, so a cached object is the object the bytes would decode to.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, OnceLock};

use dexgrasp_mesh::PreparedObject;

use crate::{ArtifactSet, JobError};

/// Default number of parsed objects kept.
pub const DEFAULT_PREPARED_CAPACITY: usize = 4;

type Slot = Arc<OnceLock<Result<Arc<PreparedObject>, JobError>>>;

/// The most recently used prepared objects, decoded once each even when several jobs ask at the
/// same time (the others wait for the first decode).
#[derive(Debug)]
pub struct PreparedCache {
    slots: Mutex<VecDeque<(String, Slot)>>,
    capacity: usize,
}

impl Default for PreparedCache {
    fn default() -> Self {
        Self::new(DEFAULT_PREPARED_CAPACITY)
    }
}

impl PreparedCache {
    /// A cache of at most `capacity` objects (0 disables caching).
    pub fn new(capacity: usize) -> Self {
        Self { slots: Mutex::new(VecDeque::new()), capacity }
    }

    /// The prepared object of artifact `digest`, decoded from `artifacts` if not cached.
    pub fn get(
        &self,
        digest: &str,
        artifacts: &ArtifactSet,
    ) -> Result<Arc<PreparedObject>, JobError> {
        if self.capacity == 0 {
            return decode(digest, artifacts.get(digest)?);
        }
        let slot = self.slot(digest);
        let result = slot.get_or_init(|| match artifacts.get(digest) {
            Ok(bytes) => decode(digest, bytes),
            Err(missing) => Err(missing),
        });
        if result.as_ref().is_err_and(|e| e.retryable) {
            // A missing artifact may be there next time: do not remember its absence.
            self.forget(digest);
        }
        result.clone()
    }

    /// Objects held.
    pub fn len(&self) -> usize {
        self.lock().len()
    }

    /// Whether nothing is cached.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, VecDeque<(String, Slot)>> {
        self.slots.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn slot(&self, digest: &str) -> Slot {
        let mut slots = self.lock();
        if let Some(at) = slots.iter().position(|(d, _)| d == digest) {
            let entry = slots.remove(at).expect("position is in range");
            let slot = entry.1.clone();
            slots.push_back(entry);
            return slot;
        }
        let slot: Slot = Arc::default();
        slots.push_back((digest.to_owned(), slot.clone()));
        while slots.len() > self.capacity {
            slots.pop_front();
        }
        slot
    }

    fn forget(&self, digest: &str) {
        self.lock().retain(|(d, _)| d != digest);
    }
}

fn decode(digest: &str, bytes: &[u8]) -> Result<Arc<PreparedObject>, JobError> {
    PreparedObject::from_bytes(bytes)
        .map(Arc::new)
        .map_err(|e| JobError::permanent(format!("prepared object {digest}: {e}")))
}
