//! The library API to submit batches and wait for them (what tests, benchmarks and the REST
//! upload build on).

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use dexgrasp_pipeline::echo::{self, EchoInput};
use dexgrasp_pipeline::FollowUp;
use dexgrasp_store::{BatchOptions, JobState, NewArtifact, NewBatch, NewJob, NewObject, Store};
use uuid::Uuid;

use crate::CoordinatorError;

/// Jobs of a batch by state.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct BatchProgress {
    /// Job counts by state.
    pub jobs: BTreeMap<JobState, u64>,
}

impl BatchProgress {
    /// Jobs in `state`.
    pub fn count(&self, state: JobState) -> u64 {
        self.jobs.get(&state).copied().unwrap_or(0)
    }

    /// All jobs.
    pub fn total(&self) -> u64 {
        self.jobs.values().sum()
    }

    /// No job is available or running any more (every job is completed, dead or cancelled).
    pub fn is_finished(&self) -> bool {
        self.count(JobState::Available) == 0 && self.count(JobState::Running) == 0
    }
}

/// The batch's jobs by state.
pub async fn progress(
    store: &dyn Store,
    batch_id: Uuid,
) -> Result<BatchProgress, CoordinatorError> {
    let mut progress = BatchProgress::default();
    for job in store.batch_jobs(batch_id).await? {
        *progress.jobs.entry(job.state).or_default() += 1;
    }
    Ok(progress)
}

/// Polls the batch every `poll` until it is finished, or fails after `timeout`.
pub async fn wait_for_batch(
    store: &dyn Store,
    batch_id: Uuid,
    timeout: Duration,
    poll: Duration,
) -> Result<BatchProgress, CoordinatorError> {
    let deadline = Instant::now() + timeout;
    loop {
        let now = progress(store, batch_id).await?;
        if now.is_finished() {
            return Ok(now);
        }
        if Instant::now() >= deadline {
            return Err(CoordinatorError::Timeout { batch: batch_id, seconds: timeout.as_secs() });
        }
        tokio::time::sleep(poll).await;
    }
}

/// One object of an echo batch: a name and the echo jobs to start with.
#[derive(Debug, Clone, PartialEq)]
pub struct EchoObject {
    /// Object name within the batch.
    pub name: String,
    /// Initial jobs of this object (their children follow on completion).
    pub jobs: Vec<EchoInput>,
}

/// A batch of echo-job objects (the engine's test workload): each object gets a small
/// placeholder mesh artifact (its name) so that grasp rows have an object to belong to.
/// Returns the batch and the objects' ids in order.
pub fn echo_batch(
    name: &str,
    options: BatchOptions,
    objects: Vec<EchoObject>,
) -> (NewBatch, Vec<Uuid>) {
    let batch_id = Uuid::new_v4();
    let mut batch = NewBatch {
        id: batch_id,
        name: name.to_owned(),
        options,
        artifacts: Vec::new(),
        objects: Vec::new(),
        jobs: Vec::new(),
    };
    let mut ids = Vec::new();
    for object in objects {
        let id = Uuid::new_v4();
        let mesh =
            NewArtifact::new("text/plain", format!("echo object {}", object.name).into_bytes());
        batch.objects.push(NewObject {
            id,
            name: object.name.clone(),
            category: object.name.clone(),
            mesh: mesh.digest(),
            labels: None,
            part_names: Vec::new(),
            parts: Vec::new(),
        });
        batch.artifacts.push(mesh);
        for input in &object.jobs {
            batch.jobs.push(new_job(echo::job(input), Some(id)));
        }
        ids.push(id);
    }
    (batch, ids)
}

/// A pipeline job as a store job for `object`.
pub fn new_job(job: FollowUp, object: Option<Uuid>) -> NewJob {
    let mut new = NewJob::new(job.kind.as_str(), job.dedupe_key, job.payload);
    new.object_id = object;
    new
}
