//! The leases this coordinator granted, with what a report on them needs (the job's kind and
//! payload), so that completing or failing a job does not read it back from the database first.
//!
//! Purely a cache: entries are keyed by the lease (job, attempt), which names one claim of one
//! job, and the payload of a job never changes, so an entry is never wrong — at worst it is
//! missing (another replica granted the lease, the coordinator restarted, the cache was full)
//! and the caller reads the job instead. The store's fenced operations stay the only guard
//! against stale reports. Entries leave on the lease's report or release; leases whose worker
//! vanished are purged once past their expiry when the cache fills up.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use dexgrasp_store::Lease;

/// What a report on a lease needs to know about its job.
#[derive(Debug, Clone)]
pub struct Leased {
    /// Job kind.
    pub kind: String,
    /// Job input.
    pub payload: Arc<serde_json::Value>,
}

#[derive(Debug)]
struct Entry {
    leased: Leased,
    expires: Instant,
}

/// Granted leases by `(job_id, attempt)`, at most `capacity` of them.
#[derive(Debug)]
pub struct LeaseCache {
    entries: Mutex<HashMap<(i64, i32), Entry>>,
    capacity: usize,
}

impl LeaseCache {
    /// An empty cache for at most `capacity` leases.
    pub fn new(capacity: usize) -> Self {
        Self { entries: Mutex::new(HashMap::new()), capacity }
    }

    /// Remembers a granted lease (lasting `duration`); skipped when the cache is full of live
    /// leases.
    pub fn insert(&self, lease: Lease, leased: Leased, duration: Duration) {
        let now = Instant::now();
        let mut entries = self.lock();
        if entries.len() >= self.capacity {
            entries.retain(|_, e| e.expires > now);
            if entries.len() >= self.capacity {
                return;
            }
        }
        entries.insert((lease.job_id, lease.attempt), Entry { leased, expires: now + duration });
    }

    /// Takes the lease's entry out, if this coordinator granted it and still holds it.
    pub fn take(&self, lease: Lease) -> Option<Leased> {
        self.lock().remove(&(lease.job_id, lease.attempt)).map(|e| e.leased)
    }

    /// Leases held.
    pub fn len(&self) -> usize {
        self.lock().len()
    }

    /// Whether no lease is held.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<(i64, i32), Entry>> {
        // The map stays consistent even if a holder panicked: every operation is one call.
        self.entries.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn leased(kind: &str) -> Leased {
        Leased { kind: kind.into(), payload: Arc::new(serde_json::json!({"k": kind})) }
    }

    #[test]
    fn an_entry_is_per_attempt_and_taken_once() {
        let cache = LeaseCache::new(10);
        let lease = Lease { job_id: 7, attempt: 2 };
        cache.insert(lease, leased("echo"), Duration::from_secs(60));
        assert!(cache.take(Lease { job_id: 7, attempt: 1 }).is_none(), "another attempt");
        assert_eq!(cache.take(lease).unwrap().kind, "echo");
        assert!(cache.take(lease).is_none(), "taken once");
        assert!(cache.is_empty());
    }

    #[test]
    fn a_full_cache_purges_expired_leases_and_otherwise_skips() {
        let cache = LeaseCache::new(2);
        cache.insert(Lease { job_id: 1, attempt: 1 }, leased("a"), Duration::ZERO);
        cache.insert(Lease { job_id: 2, attempt: 1 }, leased("b"), Duration::from_secs(60));
        cache.insert(Lease { job_id: 3, attempt: 1 }, leased("c"), Duration::from_secs(60));
        assert_eq!(cache.len(), 2, "the expired lease made room");
        assert!(cache.take(Lease { job_id: 1, attempt: 1 }).is_none());
        cache.insert(Lease { job_id: 4, attempt: 1 }, leased("d"), Duration::from_secs(60));
        assert!(cache.take(Lease { job_id: 4, attempt: 1 }).is_none(), "full of live leases");
        assert!(cache.take(Lease { job_id: 3, attempt: 1 }).is_some());
    }
}
