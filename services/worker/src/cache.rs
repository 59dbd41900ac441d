//! A byte-bounded cache of artifacts by digest (prepared objects are reused by every synthesis
//! and validation job of their object).

use std::collections::{HashMap, VecDeque};
use std::sync::{Arc, Mutex};

/// Artifacts by digest, least recently inserted evicted first once over capacity.
#[derive(Debug)]
pub struct ArtifactCache {
    inner: Mutex<Inner>,
    capacity: usize,
}

#[derive(Debug, Default)]
struct Inner {
    map: HashMap<String, Arc<Vec<u8>>>,
    order: VecDeque<String>,
    bytes: usize,
}

impl ArtifactCache {
    /// A cache holding at most `capacity` bytes (one larger artifact is still kept alone).
    pub fn new(capacity: usize) -> Self {
        Self { inner: Mutex::new(Inner::default()), capacity }
    }

    /// The cached bytes of `digest`.
    pub fn get(&self, digest: &str) -> Option<Arc<Vec<u8>>> {
        let inner = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        inner.map.get(digest).cloned()
    }

    /// Caches `data` under `digest`, evicting the oldest entries beyond capacity.
    pub fn insert(&self, digest: String, data: Arc<Vec<u8>>) {
        let mut inner = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        if inner.map.contains_key(&digest) {
            return;
        }
        inner.bytes += data.len();
        inner.map.insert(digest.clone(), data);
        inner.order.push_back(digest);
        while inner.bytes > self.capacity && inner.order.len() > 1 {
            if let Some(old) = inner.order.pop_front() {
                if let Some(bytes) = inner.map.remove(&old) {
                    inner.bytes -= bytes.len();
                }
            }
        }
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        self.inner.lock().unwrap_or_else(|p| p.into_inner()).bytes
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn oldest_entries_are_evicted_beyond_capacity() {
        let cache = ArtifactCache::new(10);
        cache.insert("a".into(), Arc::new(vec![0; 6]));
        cache.insert("b".into(), Arc::new(vec![0; 4]));
        assert_eq!(cache.bytes(), 10);
        cache.insert("c".into(), Arc::new(vec![0; 3]));
        assert!(cache.get("a").is_none());
        assert!(cache.get("b").is_some() && cache.get("c").is_some());
        assert_eq!(cache.bytes(), 7);
        // A single artifact larger than the cache is still kept.
        cache.insert("big".into(), Arc::new(vec![0; 50]));
        assert!(cache.get("big").is_some());
        assert_eq!(cache.bytes(), 50);
    }
}
