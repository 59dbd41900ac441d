//! Artifacts as job functions see them: bytes named by their SHA-256.

use std::collections::HashMap;
use std::sync::Arc;

use sha2::{Digest as _, Sha256};

use crate::JobError;

/// Lower-case hex SHA-256 of `data`: the content address of every artifact.
pub fn digest_hex(data: &[u8]) -> String {
    hex::encode(Sha256::digest(data))
}

/// A blob a job produced.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Artifact {
    /// Lower-case hex SHA-256 of `data`.
    pub digest: String,
    /// MIME type, e.g. `application/vnd.dexgrasp.prepared-object`.
    pub media_type: String,
    /// The content.
    pub data: Vec<u8>,
}

impl Artifact {
    /// Names `data` by its digest.
    pub fn new(media_type: impl Into<String>, data: Vec<u8>) -> Self {
        Self { digest: digest_hex(&data), media_type: media_type.into(), data }
    }
}

/// The artifacts a job may read, by digest. Shared bytes, so a worker's cache can hand the same
/// prepared object to many jobs without copying.
#[derive(Debug, Clone, Default)]
pub struct ArtifactSet {
    by_digest: HashMap<String, Arc<Vec<u8>>>,
}

impl ArtifactSet {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds bytes under their digest (which the caller has checked or computed).
    pub fn insert(&mut self, digest: impl Into<String>, data: Arc<Vec<u8>>) {
        self.by_digest.insert(digest.into(), data);
    }

    /// Every digest held, sorted.
    pub fn digests(&self) -> Vec<String> {
        let mut digests: Vec<String> = self.by_digest.keys().cloned().collect();
        digests.sort_unstable();
        digests
    }

    /// Whether the set holds `digest`.
    pub fn contains(&self, digest: &str) -> bool {
        self.by_digest.contains_key(digest)
    }

    /// The bytes of `digest`; a missing artifact is a transient error (the fetch may succeed next
    /// time).
    pub fn get(&self, digest: &str) -> Result<&[u8], JobError> {
        self.by_digest.get(digest).map(|d| d.as_slice()).ok_or_else(|| {
            JobError::transient(format!(
                "artifact {digest} was not fetched (hint: the coordinator may have lost it; requeue the batch's prepare jobs)"
            ))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn digest_of_abc_matches_fips_180_2() {
        // FIPS 180-2, appendix B.1.
        assert_eq!(
            digest_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn missing_artifacts_are_transient_errors() {
        let set = ArtifactSet::new();
        let err = set.get("00").unwrap_err();
        assert!(err.retryable);
    }
}
