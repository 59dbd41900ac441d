//! Jobs, leases and attempts.

use std::fmt;
use std::str::FromStr;
use std::time::Duration;

use chrono::{DateTime, Utc};
use uuid::Uuid;

use crate::StoreError;

/// A job's id (a database identity; increasing in creation order).
pub type JobId = i64;

/// Where a job is in its life.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum JobState {
    /// Waiting to be claimed once its scheduled time has passed.
    Available,
    /// Leased by a worker.
    Running,
    /// Done; results committed with the state change.
    Completed,
    /// Failed for good (too many failures or a non-retryable error); operators may requeue.
    Dead,
    /// Its batch was cancelled.
    Cancelled,
}

impl JobState {
    /// Every state, in life order.
    pub const ALL: [JobState; 5] =
        [Self::Available, Self::Running, Self::Completed, Self::Dead, Self::Cancelled];

    /// The name stored in the database and shown in metrics.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Available => "available",
            Self::Running => "running",
            Self::Completed => "completed",
            Self::Dead => "dead",
            Self::Cancelled => "cancelled",
        }
    }

    /// No transition leaves this state (except an operator's requeue of `dead`).
    pub fn is_terminal(self) -> bool {
        matches!(self, Self::Completed | Self::Dead | Self::Cancelled)
    }
}

impl fmt::Display for JobState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for JobState {
    type Err = StoreError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|st| st.as_str() == s)
            .ok_or_else(|| StoreError::Corrupt(format!("unknown job state `{s}` in the database")))
    }
}

/// The right to work on one attempt of one job. `(job_id, attempt)` is the fencing token: every
/// heartbeat, completion, failure and release is checked against it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Lease {
    /// The job.
    pub job_id: JobId,
    /// The attempt this lease was granted for (1 for the first claim).
    pub attempt: i32,
}

/// A job to enqueue, at batch creation or as a follow-up of a completed job.
#[derive(Debug, Clone, PartialEq)]
pub struct NewJob {
    /// Job kind (e.g. `prepare_object`), matched by workers' claims.
    pub kind: String,
    /// Unique per logical job; enqueueing an existing key creates nothing.
    pub dedupe_key: String,
    /// Input for the job function, opaque to the store.
    pub payload: serde_json::Value,
    /// Priority; `None` inherits the batch's (for follow-ups, the parent's).
    pub priority: Option<i32>,
    /// The object the job works on, if any (`None` for follow-ups inherits the parent's).
    pub object_id: Option<Uuid>,
    /// Failures allowed before `dead`; `None` takes the batch's (for follow-ups, the parent's).
    pub max_attempts: Option<u32>,
}

impl NewJob {
    /// A job with inherited priority, object and attempt limit.
    pub fn new(
        kind: impl Into<String>,
        dedupe_key: impl Into<String>,
        payload: serde_json::Value,
    ) -> Self {
        Self {
            kind: kind.into(),
            dedupe_key: dedupe_key.into(),
            payload,
            priority: None,
            object_id: None,
            max_attempts: None,
        }
    }
}

/// A worker's request for work.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ClaimRequest {
    /// Who asks (recorded on the job and its attempt).
    pub worker_id: String,
    /// Kinds it runs; empty means any kind.
    pub kinds: Vec<String>,
    /// At most this many jobs.
    pub limit: u32,
    /// How long the lease lasts without a heartbeat.
    pub lease_duration: Duration,
}

/// A job handed to a worker.
#[derive(Debug, Clone, PartialEq)]
pub struct ClaimedJob {
    /// The fencing token.
    pub lease: Lease,
    /// Kind.
    pub kind: String,
    /// Its batch.
    pub batch_id: Uuid,
    /// Its object, if any.
    pub object_id: Option<Uuid>,
    /// Input for the job function.
    pub payload: serde_json::Value,
    /// Priority it was claimed at.
    pub priority: i32,
    /// The lease ends then unless renewed.
    pub lease_expires_at: DateTime<Utc>,
}

/// A stored job.
#[derive(Debug, Clone, PartialEq)]
pub struct JobInfo {
    /// Id.
    pub id: JobId,
    /// Batch.
    pub batch_id: Uuid,
    /// Object.
    pub object_id: Option<Uuid>,
    /// Kind.
    pub kind: String,
    /// Unique key.
    pub dedupe_key: String,
    /// Input.
    pub payload: serde_json::Value,
    /// Priority.
    pub priority: i32,
    /// State.
    pub state: JobState,
    /// Claims so far (the current fencing attempt).
    pub attempt: i32,
    /// Failures so far (errors and expired leases).
    pub failures: i32,
    /// Failures allowed.
    pub max_attempts: i32,
    /// Expired leases rescued so far.
    pub rescues: i32,
    /// Not claimable before.
    pub scheduled_at: DateTime<Utc>,
    /// End of the current lease (running jobs).
    pub lease_expires_at: Option<DateTime<Utc>>,
    /// Holder of the current lease.
    pub worker_id: Option<String>,
    /// Result summary (completed jobs).
    pub result: Option<serde_json::Value>,
    /// Latest error message.
    pub last_error: Option<String>,
    /// Parent job (follow-ups).
    pub parent_job_id: Option<JobId>,
    /// Creation time.
    pub created_at: DateTime<Utc>,
    /// Start of the latest attempt.
    pub started_at: Option<DateTime<Utc>>,
    /// When it reached a terminal state.
    pub finished_at: Option<DateTime<Utc>>,
}

/// How an attempt ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AttemptOutcome {
    /// Completed.
    Completed,
    /// The worker reported an error.
    Failed,
    /// The lease expired and the job was rescued.
    LeaseExpired,
    /// The worker gave the job back unfinished.
    Released,
    /// The batch was cancelled while the attempt ran.
    Cancelled,
}

impl AttemptOutcome {
    /// The name stored in the database.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Completed => "completed",
            Self::Failed => "failed",
            Self::LeaseExpired => "lease_expired",
            Self::Released => "released",
            Self::Cancelled => "cancelled",
        }
    }
}

impl FromStr for AttemptOutcome {
    type Err = StoreError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        [Self::Completed, Self::Failed, Self::LeaseExpired, Self::Released, Self::Cancelled]
            .into_iter()
            .find(|o| o.as_str() == s)
            .ok_or_else(|| StoreError::Corrupt(format!("unknown attempt outcome `{s}`")))
    }
}

/// One finished attempt in a job's history.
#[derive(Debug, Clone, PartialEq)]
pub struct AttemptRecord {
    /// Attempt number.
    pub attempt: i32,
    /// Worker that held it.
    pub worker_id: Option<String>,
    /// How it ended.
    pub outcome: AttemptOutcome,
    /// Error message (failures, expired leases).
    pub error: Option<String>,
    /// Whether the worker called the error retryable.
    pub retryable: Option<bool>,
    /// When it was claimed.
    pub started_at: Option<DateTime<Utc>>,
    /// When it ended.
    pub finished_at: DateTime<Utc>,
}
