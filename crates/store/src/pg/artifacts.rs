//! Artifacts as `bytea` rows keyed by their SHA-256.

use std::collections::BTreeMap;

use async_trait::async_trait;
use sqlx::{PgExecutor, Row};

use super::PgStore;
use crate::{ArtifactStore, NewArtifact, Sha256Digest, StoreError, StoredArtifact};

/// Inserts the artifacts that are not stored yet (in one statement) and returns how many were new.
pub(super) async fn put_many<'e, E: PgExecutor<'e>>(
    executor: E,
    artifacts: &[NewArtifact],
) -> Result<u64, StoreError> {
    if artifacts.is_empty() {
        return Ok(0);
    }
    // Deduplicate in memory first: the same blob twice in one request is common (shared labels).
    let mut unique: BTreeMap<Sha256Digest, &NewArtifact> = BTreeMap::new();
    for artifact in artifacts {
        unique.entry(artifact.digest()).or_insert(artifact);
    }
    let keys: Vec<String> = unique.keys().map(Sha256Digest::to_hex).collect();
    let media: Vec<&str> = unique.values().map(|a| a.media_type.as_str()).collect();
    let sizes: Vec<i64> = unique.values().map(|a| a.data.len() as i64).collect();
    let data: Vec<&[u8]> = unique.values().map(|a| a.data.as_slice()).collect();
    let done = sqlx::query(
        "INSERT INTO artifacts (sha256, media_type, size_bytes, data)
         SELECT * FROM UNNEST($1::text[], $2::text[], $3::bigint[], $4::bytea[])
         ON CONFLICT (sha256) DO NOTHING",
    )
    .bind(&keys)
    .bind(&media)
    .bind(&sizes)
    .bind(&data)
    .execute(executor)
    .await?;
    Ok(done.rows_affected())
}

#[async_trait]
impl ArtifactStore for PgStore {
    async fn put_artifact(&self, artifact: NewArtifact) -> Result<Sha256Digest, StoreError> {
        let digest = artifact.digest();
        put_many(&self.pool, std::slice::from_ref(&artifact)).await?;
        Ok(digest)
    }

    async fn get_artifact(
        &self,
        digest: Sha256Digest,
    ) -> Result<Option<StoredArtifact>, StoreError> {
        let row = sqlx::query("SELECT media_type, data FROM artifacts WHERE sha256 = $1")
            .bind(digest.to_hex())
            .fetch_optional(&self.pool)
            .await?;
        row.map(|row| {
            Ok(StoredArtifact { digest, media_type: row.try_get(0)?, data: row.try_get(1)? })
        })
        .transpose()
    }

    async fn has_artifact(&self, digest: Sha256Digest) -> Result<bool, StoreError> {
        let found = sqlx::query_scalar::<_, bool>(
            "SELECT EXISTS (SELECT 1 FROM artifacts WHERE sha256 = $1)",
        )
        .bind(digest.to_hex())
        .fetch_one(&self.pool)
        .await?;
        Ok(found)
    }
}
