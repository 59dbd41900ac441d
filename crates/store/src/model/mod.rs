//! The values that cross the [`Store`](crate::Store) boundary: what callers submit and what the
//! store reports back. Backend-neutral: nothing here mentions SQL.

mod batch;
mod digest;
mod job;
mod outcome;

pub use batch::{
    BatchCreated, BatchInfo, BatchOptions, NewArtifact, NewBatch, NewObject, NewPart, ObjectInfo,
    StoredArtifact, StoredGrasp,
};
pub use digest::Sha256Digest;
pub use job::{
    AttemptOutcome, AttemptRecord, ClaimRequest, ClaimedJob, JobId, JobInfo, JobState, Lease,
    NewJob,
};
pub use outcome::{
    CancelReport, CompleteOutcome, Completion, FailOutcome, Failure, HeartbeatStatus, JobCount,
    LeaseRejection, ObjectPrepared, PartYield, QueueStats, ReleaseOutcome, RequeueScope,
    RescueReport,
};
