//! Completion payloads and the outcomes of lease operations.

use std::collections::BTreeMap;
use std::time::Duration;

use chrono::{DateTime, Utc};
use dexgrasp_format::packed::PackedGrasp;
use uuid::Uuid;

use super::{JobId, JobState, NewArtifact, NewJob, NewPart, Sha256Digest};

/// What a job produced, committed together with its state change.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Completion {
    /// Small summary kept on the job row.
    pub result: Option<serde_json::Value>,
    /// Blobs the result refers to (prepared object, candidate shards).
    pub artifacts: Vec<NewArtifact>,
    /// Grasps of the job's object, packed (a worker sends them so; [`PackedGrasp::pack`] packs
    /// a record); ingestion is idempotent on `(object, part, style, seed, index)`.
    pub grasps: Vec<PackedGrasp>,
    /// Validation yield and rejection counts per part and style, added to the running totals.
    pub yields: Vec<PartYield>,
    /// Follow-up jobs (DAG expansion); existing dedupe keys are skipped.
    pub follow_ups: Vec<NewJob>,
    /// The prepare job's findings about its object.
    pub object_prepared: Option<ObjectPrepared>,
}

/// Counts of one validation shard for one part and style.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct PartYield {
    /// Part name.
    pub part: String,
    /// Style.
    pub style: String,
    /// Candidates validated.
    pub candidates: u64,
    /// Candidates that passed.
    pub valid: u64,
    /// Candidates removed, by rejection reason code.
    pub rejections: BTreeMap<String, u64>,
}

/// What preparing an object found.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ObjectPrepared {
    /// The prepared object artifact (must be stored, e.g. among the completion's artifacts).
    pub prepared: Option<Sha256Digest>,
    /// Normalising transform (`dexgrasp_format::ObjectTransform` as JSON).
    pub transform: Option<serde_json::Value>,
    /// Object category, when found or confirmed; `None` keeps the stored one.
    pub category: Option<String>,
    /// Summary (principal direction, convex piece count, …).
    pub info: serde_json::Value,
    /// Parts with OBB and category; upserted by name.
    pub parts: Vec<NewPart>,
}

/// Why a lease operation changed nothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LeaseRejection {
    /// No such job.
    NotFound,
    /// The job was already completed (by this attempt or another).
    AlreadyCompleted,
    /// The lease is not the current running attempt: the job was rescued, released, re-claimed,
    /// cancelled or is dead. Carries what the job is now.
    Stale {
        /// The job's current state.
        state: JobState,
        /// The job's current attempt.
        attempt: i32,
    },
}

/// Result of [`complete`](crate::Store::complete).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CompleteOutcome {
    /// Committed.
    Completed {
        /// Grasp rows inserted.
        grasps_inserted: u64,
        /// Grasp rows skipped because they were already stored.
        grasps_existing: u64,
        /// Follow-up jobs inserted.
        jobs_created: u64,
        /// Follow-up jobs skipped because their dedupe key existed.
        jobs_existing: u64,
    },
    /// Nothing changed.
    Rejected(LeaseRejection),
}

/// A worker's error report.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Failure {
    /// What went wrong.
    pub message: String,
    /// Whether trying again may help; `false` sends the job to `dead` at once.
    pub retryable: bool,
}

/// Result of [`fail`](crate::Store::fail).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FailOutcome {
    /// Back to `available`, claimable from `retry_at`.
    Retrying {
        /// Earliest next claim.
        retry_at: DateTime<Utc>,
        /// Failures so far.
        failures: i32,
    },
    /// Now `dead`.
    Dead,
    /// Nothing changed.
    Rejected(LeaseRejection),
}

/// Result of [`release`](crate::Store::release).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReleaseOutcome {
    /// Available again at once.
    Released,
    /// Nothing changed.
    Rejected(LeaseRejection),
}

/// Reply to a heartbeat for one lease.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeartbeatStatus {
    /// Still yours; the lease now runs until the given time.
    Ok {
        /// New lease end.
        lease_expires_at: DateTime<Utc>,
    },
    /// The batch was cancelled: stop and drop the work.
    Cancelled,
    /// No longer yours (expired and rescued, or finished): stop and drop the work.
    Lost,
}

/// What a rescue pass did with expired leases.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RescueReport {
    /// Sent back to `available` with backoff.
    pub retried: u64,
    /// Sent to `dead` (no attempts left).
    pub dead: u64,
}

/// What cancelling a batch did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CancelReport {
    /// Queued jobs cancelled.
    pub queued: u64,
    /// Running jobs cancelled (their workers learn it on the next heartbeat).
    pub running: u64,
}

/// Which dead jobs to requeue.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RequeueScope {
    /// One job.
    Job(JobId),
    /// Every dead job of a batch.
    Batch(Uuid),
}

/// Jobs of one kind in one state.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JobCount {
    /// Kind.
    pub kind: String,
    /// State.
    pub state: JobState,
    /// How many.
    pub count: u64,
}

/// Queue figures for metrics.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct QueueStats {
    /// Jobs by kind and state.
    pub by_kind_state: Vec<JobCount>,
    /// Available jobs whose scheduled time has passed (claimable now).
    pub ready: u64,
    /// Available jobs still waiting for their backoff.
    pub scheduled: u64,
    /// How long the oldest claimable job has waited since its scheduled time.
    pub oldest_ready_age: Option<Duration>,
    /// Running jobs whose lease has expired and awaits rescue.
    pub expired_leases: u64,
    /// Expired leases rescued, summed over all jobs.
    pub rescues_total: u64,
    /// Failures (errors and expired leases) summed over all jobs: each led to a retry or to `dead`.
    pub failures_total: u64,
}
