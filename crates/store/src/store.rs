//! The storage traits. The coordinator talks only to these; `PgStore` implements them on
//! PostgreSQL and the shared test suite (`test_suite`) checks any implementation.

use std::time::Duration;

use async_trait::async_trait;
use uuid::Uuid;

use crate::model::*;
use crate::StoreError;

/// Content-addressed blob storage. Kept apart so that an object store can replace the database
/// for blobs; keys are SHA-256 digests of the content, so `put` is idempotent.
#[async_trait]
pub trait ArtifactStore: Send + Sync {
    /// Stores `artifact` unless already present and returns its digest. The media type of the
    /// first put wins.
    async fn put_artifact(&self, artifact: NewArtifact) -> Result<Sha256Digest, StoreError>;

    /// The artifact with this digest, if stored.
    async fn get_artifact(
        &self,
        digest: Sha256Digest,
    ) -> Result<Option<StoredArtifact>, StoreError>;

    /// Whether an artifact with this digest is stored.
    async fn has_artifact(&self, digest: Sha256Digest) -> Result<bool, StoreError>;
}

/// Batches, the job queue with leases, and the results jobs commit.
///
/// Lease operations (`heartbeat`, `complete`, `fail`, `release`) are fenced by
/// `(job, state = running, attempt)`: a lease that is not the job's current running attempt
/// changes nothing and is answered with a [`LeaseRejection`] (or `Lost`). All of them are safe to
/// call from several coordinator replicas against one database.
#[async_trait]
pub trait Store: ArtifactStore {
    /// Creates a batch, its artifacts, objects, parts and initial jobs in one transaction: either
    /// all of it is stored or none of it. An existing batch id is a [`StoreError::Conflict`].
    async fn create_batch(&self, batch: NewBatch) -> Result<BatchCreated, StoreError>;

    /// The batch, if it exists.
    async fn batch(&self, batch_id: Uuid) -> Result<Option<BatchInfo>, StoreError>;

    /// The object, with its parts, if it exists.
    async fn object(&self, object_id: Uuid) -> Result<Option<ObjectInfo>, StoreError>;

    /// Cancels a batch: its available jobs become `cancelled` at once, and so do its running
    /// ones, whose workers are told on their next heartbeat. Cancelling twice is harmless.
    async fn cancel_batch(&self, batch_id: Uuid) -> Result<CancelReport, StoreError>;

    /// Leases up to `request.limit` claimable jobs, highest priority first and round-robin across
    /// batches of equal priority, so that a big batch cannot starve a small one. Each claim bumps
    /// the job's attempt, which becomes the lease's fencing token.
    async fn claim(&self, request: &ClaimRequest) -> Result<Vec<ClaimedJob>, StoreError>;

    /// Renews each lease that is still the job's running attempt for `lease_duration`, and reports
    /// the others as `Cancelled` or `Lost`. Replies are in the order of `leases`.
    async fn heartbeat(
        &self,
        leases: &[Lease],
        lease_duration: Duration,
    ) -> Result<Vec<HeartbeatStatus>, StoreError>;

    /// Completes a job: state change, artifacts, grasps, yields, object findings and follow-up
    /// jobs commit in one transaction. A stale or repeated completion changes nothing.
    async fn complete(
        &self,
        lease: Lease,
        completion: Completion,
    ) -> Result<CompleteOutcome, StoreError>;

    /// Records a failure: retryable failures go back to `available` after a backoff until
    /// `max_attempts` failures, then `dead`; non-retryable ones go to `dead` at once. The error is
    /// kept in the job's attempt history.
    async fn fail(&self, lease: Lease, failure: Failure) -> Result<FailOutcome, StoreError>;

    /// Gives a job back unfinished: available again at once, not counted as a failure.
    async fn release(&self, lease: Lease) -> Result<ReleaseOutcome, StoreError>;

    /// Rescues up to `limit` running jobs whose lease has expired, through the retry path (each
    /// counts as a failure).
    async fn rescue_expired(&self, limit: u32) -> Result<RescueReport, StoreError>;

    /// Requeues dead jobs (operator action): available at once with their failure count reset;
    /// the attempt history is kept. Returns how many were requeued.
    async fn requeue_dead(&self, scope: RequeueScope) -> Result<u64, StoreError>;

    /// The job, if it exists.
    async fn job(&self, job_id: JobId) -> Result<Option<JobInfo>, StoreError>;

    /// The job's finished attempts, oldest first.
    async fn job_attempts(&self, job_id: JobId) -> Result<Vec<AttemptRecord>, StoreError>;

    /// Jobs of a batch in id order (for progress views and tests).
    async fn batch_jobs(&self, batch_id: Uuid) -> Result<Vec<JobInfo>, StoreError>;

    /// The object's grasps in insertion order.
    async fn object_grasps(&self, object_id: Uuid) -> Result<Vec<StoredGrasp>, StoreError>;

    /// The object's validation yields and rejection counts, by part and style.
    async fn object_yields(&self, object_id: Uuid) -> Result<Vec<PartYield>, StoreError>;

    /// Queue figures for metrics.
    async fn queue_stats(&self) -> Result<QueueStats, StoreError>;
}
