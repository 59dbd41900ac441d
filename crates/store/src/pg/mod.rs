//! The PostgreSQL backend.

use crate::{PgPool, RetryPolicy};

/// Settings of the PostgreSQL backend.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PgStoreConfig {
    /// Backoff of failed and rescued jobs.
    pub retry: RetryPolicy,
    /// Claim looks at this many candidates per batch for each job asked, so that concurrent
    /// claimers that skip each other's locked rows still fill their request.
    pub claim_overfetch: u32,
    /// How new grasp records are stored.
    pub records: RecordStorage,
    /// How completions that store grasps commit.
    pub grasp_commit: GraspCommit,
}

impl Default for PgStoreConfig {
    fn default() -> Self {
        Self {
            retry: RetryPolicy::default(),
            claim_overfetch: 4,
            records: RecordStorage::default(),
            grasp_commit: GraspCommit::default(),
        }
    }
}

/// How new grasp records are stored (migration 0009). Reads serve rows of either kind alike, so
/// the setting can change at any time; it applies to the rows written after.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum RecordStorage {
    /// Packed ([`crate::packed`]): a third of the disk and of the bytes ingestion writes; each
    /// served record's floats are formatted again (~8–9 µs per whole record on a 2-core host).
    #[default]
    Packed,
    /// The record's JSON text: three times the disk, served as stored.
    Text,
}

/// How a completion that stores grasps commits.
///
/// Its transaction holds the job's state change and every result together, so whichever way it
/// commits, a crash of PostgreSQL never leaves half a completion behind.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum GraspCommit {
    /// With `synchronous_commit = off`: the commit returns before its WAL is on disk (the WAL
    /// writer flushes it within 3 × `wal_writer_delay`, 0.6 s by default, and any later
    /// synchronous commit, such as the next claim, flushes it too). A crash of the database
    /// within that window loses the completion whole: the job is running again with its old
    /// attempt, its lease expires, and it is redone, with the same grasps (jobs are
    /// deterministic), so the dataset loses nothing; what readers saw of it meanwhile comes back
    /// under new ids. Saves the WAL flush of the completion's rows (~1.6 µs per validated grasp
    /// on a 2-core host: a fifth of its ingestion).
    #[default]
    Asynchronous,
    /// Waits for the WAL flush, as every other transaction of the store does.
    Synchronous,
}

/// [`Store`](crate::Store) and [`ArtifactStore`](crate::ArtifactStore) on PostgreSQL; artifacts
/// are `bytea` rows. Cheap to clone (the pool is shared).
#[derive(Debug, Clone)]
pub struct PgStore {
    pool: PgPool,
    config: PgStoreConfig,
}

impl PgStore {
    /// A store on `pool` (migrations must have been applied, see [`migrate`](crate::migrate)).
    pub fn new(pool: PgPool, config: PgStoreConfig) -> Self {
        Self { pool, config }
    }

    /// The pool, for read-only queries that live outside the trait (the REST read models).
    pub fn pool(&self) -> &PgPool {
        &self.pool
    }

    /// The settings.
    pub fn config(&self) -> &PgStoreConfig {
        &self.config
    }
}

mod artifacts;
mod batch;
mod claim;
mod complete;
mod enqueue;
mod grasps;
mod lease;
mod query;

use std::time::Duration;

use async_trait::async_trait;
use uuid::Uuid;

use crate::model::*;
use crate::{Store, StoreError};

#[async_trait]
impl Store for PgStore {
    async fn create_batch(&self, batch: NewBatch) -> Result<BatchCreated, StoreError> {
        self.create_batch_impl(batch).await
    }

    async fn batch(&self, batch_id: Uuid) -> Result<Option<BatchInfo>, StoreError> {
        self.batch_impl(batch_id).await
    }

    async fn object(&self, object_id: Uuid) -> Result<Option<ObjectInfo>, StoreError> {
        self.object_impl(object_id).await
    }

    async fn cancel_batch(&self, batch_id: Uuid) -> Result<CancelReport, StoreError> {
        self.cancel_batch_impl(batch_id).await
    }

    async fn claim(&self, request: &ClaimRequest) -> Result<Vec<ClaimedJob>, StoreError> {
        self.claim_impl(request).await
    }

    async fn heartbeat(
        &self,
        leases: &[Lease],
        lease_duration: Duration,
    ) -> Result<Vec<HeartbeatStatus>, StoreError> {
        self.heartbeat_impl(leases, lease_duration).await
    }

    async fn complete(
        &self,
        lease: Lease,
        completion: Completion,
    ) -> Result<CompleteOutcome, StoreError> {
        self.complete_impl(lease, completion).await
    }

    async fn fail(&self, lease: Lease, failure: Failure) -> Result<FailOutcome, StoreError> {
        self.fail_impl(lease, failure).await
    }

    async fn release(&self, lease: Lease) -> Result<ReleaseOutcome, StoreError> {
        self.release_impl(lease).await
    }

    async fn rescue_expired(&self, limit: u32) -> Result<RescueReport, StoreError> {
        self.rescue_expired_impl(limit).await
    }

    async fn requeue_dead(&self, scope: RequeueScope) -> Result<u64, StoreError> {
        self.requeue_dead_impl(scope).await
    }

    async fn job(&self, job_id: JobId) -> Result<Option<JobInfo>, StoreError> {
        self.job_impl(job_id).await
    }

    async fn job_attempts(&self, job_id: JobId) -> Result<Vec<AttemptRecord>, StoreError> {
        self.job_attempts_impl(job_id).await
    }

    async fn batch_jobs(&self, batch_id: Uuid) -> Result<Vec<JobInfo>, StoreError> {
        self.batch_jobs_impl(batch_id).await
    }

    async fn object_grasps(&self, object_id: Uuid) -> Result<Vec<StoredGrasp>, StoreError> {
        self.object_grasps_impl(object_id).await
    }

    async fn object_yields(&self, object_id: Uuid) -> Result<Vec<PartYield>, StoreError> {
        self.object_yields_impl(object_id).await
    }

    async fn queue_stats(&self) -> Result<QueueStats, StoreError> {
        self.queue_stats_impl().await
    }
}
